//! Offscreen stereo renders of the gear-train scene (Figure 1) before grouping, after grouping
//! and after nesting, compared with the reference images in docs/images/ within a tolerance.
//! Set TANDEM_BLESS=1 to rewrite the references (then look at them).
#![allow(clippy::unwrap_used)]

mod common;

use common::repo_root;
use tandem_journal::GroupId;
use tandem_xr::render::gpu::{Image, StereoRenderer};
use tandem_xr::render::{frame_view, script_moments};
use tandem_xr::script::Script;
use tandem_xr::SceneGeometry;

/// (file stem, script time in seconds): no group yet; group 1 relative and group 2 absolute;
/// group 2 nested in group 1, the right hand inside hull 1 gripping hull 2; seq 6 (group 2's
/// pose adjusted, the right hand back out of hull 1: hull 2 hidden; the state of the README's
/// Rerun view viz-2-nested.png).
pub const MOMENTS: [(&str, f64); 4] =
    [("gear-train-before-grouping", 0.3), ("gear-train-grouped", 4.8), ("gear-train-nested", 6.65), ("gear-train-seq-6", 8.1)];
const EYE_WIDTH: u32 = 512;
const HEIGHT: u32 = 384;

#[test]
fn gear_train_renders_match_the_reference_images() {
    let bless = std::env::var_os("TANDEM_BLESS").is_some();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let times: Vec<f64> = MOMENTS.iter().map(|m| m.1).collect();
    let moments = script_moments(&script, &dir.path().join("j.mcap"), &times).unwrap();
    assert_eq!(moments.len(), MOMENTS.len());
    let renderer = StereoRenderer::try_new(EYE_WIDTH, HEIGHT).unwrap();
    eprintln!("adapter: {}", renderer.adapter());
    let aspect = EYE_WIDTH as f32 / HEIGHT as f32;
    let mut drawn = Vec::new();
    for ((stem, _), m) in MOMENTS.iter().zip(&moments) {
        let (list, eyes) = frame_view(&geometry, m, 32f32.to_radians(), aspect);
        drawn.push(list.hulls.clone());
        let image = renderer.render_image(&list, &eyes).unwrap();
        let path = repo_root().join(format!("docs/images/{stem}.png"));
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            image.write_png(&path).unwrap();
        }
        let reference = Image::read_png(&path).unwrap();
        let (over, mean) = image.difference(&reference, 16);
        assert!(over < 0.01 && mean < 1.0, "{stem}: {:.2}% of pixels differ by more than 16, mean difference {mean:.2} (TANDEM_BLESS=1 rewrites {})", over * 100.0, path.display());
        // the two eyes see the scene from different places
        let half = (EYE_WIDTH * 4) as usize;
        let rows = image.rgba.chunks_exact(half * 2);
        assert!(rows.clone().any(|r| r[..half] != r[half..]), "{stem}: both eyes are identical");
    }
    // what each render shows: no hull; a relative and an absolute hull; the nested child
    // (visible because the right hand is inside its parent) and its parent
    assert_eq!(drawn[0], vec![]);
    let sorted = |mut v: Vec<(GroupId, bool)>| {
        v.sort();
        v
    };
    assert_eq!(sorted(drawn[1].clone()), vec![(GroupId(1), true), (GroupId(2), false)]);
    assert_eq!(sorted(drawn[2].clone()), vec![(GroupId(1), true), (GroupId(2), false)]);
    let nested = &moments[2].state;
    assert_eq!(nested.group(GroupId(2)).unwrap().parent, Some(GroupId(1)));
    assert_eq!(moments[3].state.seq, 6);
    assert_eq!(sorted(drawn[3].clone()), vec![(GroupId(1), true)]);
    // each render draws the hull library's group hulls of its moment's state, as selection used
    for m in &moments {
        let padding = tandem_hull::scene_padding(&script.scene, &Default::default());
        let mut fresh = tandem_hull::process::StateHulls::try_new(&script.scene, padding).unwrap();
        let want = tandem_hull::HullDigest::of_set(&fresh.try_hull_set(&m.state).unwrap());
        let at_s = m.frame.time_ns as f64 * 1e-9;
        // selection always uses the state's hulls; the render draws them unless a grab-move
        // preview (the moved group's hulls following the hand) is shown instead
        assert_eq!(m.output.hulls.selection_digest(), want, "selection at {at_s} s");
        if m.output.hulls.preview.is_none() {
            assert_eq!(m.output.hulls.drawn_digest(), want, "drawn at {at_s} s");
        }
    }
    assert!(!bless, "blessed docs/images/gear-train-*.png (look at them); re-run without TANDEM_BLESS");
}

#[test]
fn a_render_differs_from_an_empty_frame_where_the_hulls_are() {
    // the orange of a relative hull is in the image: some pixels are clearly orange
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let m = script_moments(&script, &dir.path().join("j.mcap"), &[4.8]).unwrap().remove(0);
    let renderer = StereoRenderer::try_new(256, 192).unwrap();
    let (list, eyes) = frame_view(&geometry, &m, 32f32.to_radians(), 256.0 / 192.0);
    let img = renderer.render_image(&list, &eyes).unwrap();
    let orange = img.rgba.chunks_exact(4).filter(|p| p[0] > p[2].saturating_add(60) && p[1] > p[2]).count();
    let blue = img.rgba.chunks_exact(4).filter(|p| p[2] > p[0].saturating_add(80)).count();
    assert!(orange > 200, "{orange} orange pixels");
    assert!(blue > 50, "{blue} blue pixels");
    let mut no_hulls = list.clone();
    no_hulls.translucent.clear();
    no_hulls.lines.clear();
    let plain = renderer.render_image(&no_hulls, &eyes).unwrap();
    assert!(plain.difference(&img, 16).0 > 0.01);
}
