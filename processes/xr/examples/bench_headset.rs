//! The cost of a stereo frame into an OpenXR swapchain: the headset renderer (wgpu over the
//! Vulkan device the runtime created) against the test runtime, on whatever Vulkan device the
//! runtime picks (lavapipe in CI). Per frame: xrWaitFrame, xrBeginFrame, xrLocateViews, the
//! draw list of the gear-train scene at that frame, both eyes rendered into the swapchain
//! image (4× MSAA, resolved), xrReleaseSwapchainImage (the runtime waits for the queue to go
//! idle) and xrEndFrame with the projection layer.
//!
//! `cargo run --release -p tandem-xr --example bench_headset -- [EYE_WxH ...]`
//! (default 512x384 and 1024x1024; 200 frames each, from 4.8 s into the gear-train script).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use tandem_openxr_test_runtime::session_file::SESSION_ENV;
use tandem_openxr_test_runtime::vulkan::VIEW_SIZE_ENV;
use tandem_xr::render::headset::{FrameStep, HeadsetRenderer, HeadsetSettings};
use tandem_xr::render::{draw_list, Moment};
use tandem_xr::script::Script;
use tandem_xr::session::{record_openxr_session, run_script_with};
use tandem_xr::{GrammarSettings, SceneGeometry};

const FROM_NS: u64 = 4_800_000_000;
/// How far the head looks down, radians.
const LOOK_DOWN_RAD: f32 = 0.5;
const FRAMES: usize = 200;


fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(k).copied().unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let sizes: Vec<String> = std::env::args().skip(1).collect();
    let sizes = if sizes.is_empty() {
        vec!["512x384".to_string(), "1024x1024".to_string()]
    } else {
        sizes
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let script = Script::try_load(&root.join("tests/scripts/gear-train.script"))?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let dir = tempfile::tempdir()?;
    let (_, mut session) = record_openxr_session(&script, &dir.path().join("rec.mcap"))?;
    let mut moments: Vec<Moment> = Vec::new();
    run_script_with(
        &script,
        &dir.path().join("run.mcap"),
        GrammarSettings::default(),
        |rec, out, state| {
            moments.push(Moment {
                frame: rec.frame,
                output: out.clone(),
                state: state.clone(),
            });
        },
    )?;
    let first = moments
        .iter()
        .position(|m| m.frame.time_ns >= FROM_NS)
        .context("script too short")?;
    let n = FRAMES.min(moments.len() - first);
    let moments: Vec<Moment> = moments.drain(first..first + n).collect();
    session.frames = session.frames[first..first + n].to_vec();
    // the operator looks down at the table (the scripts' head looks level): pitch each head
    // pose down by LOOK_DOWN_RAD about its own x axis
    for f in &mut session.frames {
        let [x, y, z, w] = f.head.orientation;
        let q = glam::Quat::from_xyzw(x, y, z, w) * glam::Quat::from_rotation_x(-LOOK_DOWN_RAD);
        f.head.orientation = q.to_array();
    }
    let file = dir.path().join("session.json");
    session.write(&file)?;
    let manifest = tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(dir.path()).map_err(anyhow::Error::msg)?;
    std::env::set_var("XR_RUNTIME_JSON", &manifest);
    std::env::set_var(SESSION_ENV, &file);
    println!(
        "bench_headset: {n} frames of the gear-train scene from {:.1} s",
        FROM_NS as f64 * 1e-9
    );
    for size in sizes {
        std::env::set_var(VIEW_SIZE_ENV, &size);
        let mut headset = HeadsetRenderer::connect(&HeadsetSettings::default())?;
        let mut frame_ms = Vec::new();
        let mut list_ms = Vec::new();
        for _ in 0..10 * n {
            let start = Instant::now();
            let mut list_time = 0.0;
            let step = headset.frame(|t, _| {
                let s = Instant::now();
                let k = session
                    .frames
                    .iter()
                    .position(|f| f.display_time_ns == t)
                    .unwrap_or(0);
                let m = &moments[k];
                // as the live app does: the hulls the grammar used for the frame
                let list = draw_list(&geometry, &m.state, &m.output, &m.frame);
                list_time = s.elapsed().as_secs_f64() * 1e3;
                list
            })?;
            match step {
                FrameStep::Rendered { .. } => {
                    frame_ms.push(start.elapsed().as_secs_f64() * 1e3);
                    list_ms.push(list_time);
                }
                FrameStep::Finished => break,
                _ => {}
            }
        }
        let [w, h] = headset.eye_size();
        let adapter = headset.adapter();
        drop(headset);
        // the first frame builds pipelines' driver state: reported apart
        let first_ms = frame_ms.first().copied().unwrap_or(f64::NAN);
        let mut rest: Vec<f64> = frame_ms.iter().skip(1).copied().collect();
        rest.sort_by(f64::total_cmp);
        let mut lists: Vec<f64> = list_ms.iter().skip(1).copied().collect();
        lists.sort_by(f64::total_cmp);
        let frame_median = percentile(&rest, 0.5);
        let list_median = percentile(&lists, 0.5);
        println!(
            "eye {w}x{h} (swapchain {}x{h}), {adapter}: {} frames; first {first_ms:.1} ms; then median {frame_median:.2} ms, p95 {:.2} ms, max {:.2} ms per stereo frame (of which draw list median {list_median:.2} ms); {:.1} frames/s",
            2 * w,
            frame_ms.len(),
            percentile(&rest, 0.95),
            rest.last().copied().unwrap_or(f64::NAN),
            1e3 / frame_median,
        );
    }
    Ok(())
}
