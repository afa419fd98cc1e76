//! The journal adapter on the recorded journals of the three bundled scenes.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use tandem_journal::{Journal, State};
use tandem_robot::problem::GroupMode;
use tandem_robot::shape::Shape;
use tandem_robot::spec::{try_problem, try_problem_from_journal, SpecError};

fn journal(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/journals/{name}.mcap"))
}

#[test]
fn bundled_journals_convert() {
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let j = Journal::open(&journal(name)).unwrap();
        let state = j.replay().unwrap();
        let p = try_problem_from_journal(&journal(name)).unwrap();
        p.try_index().unwrap();
        assert_eq!(p.objects.len(), j.scene.objects.len());
        assert_eq!(p.groups.len(), state.groups().count());
        for (g, jg) in p.groups.iter().zip(state.groups()) {
            assert_eq!(g.id, format!("G{}", jg.id.0));
            assert_eq!(
                g.mode == GroupMode::Absolute,
                jg.mode == tandem_journal::Mode::Absolute
            );
            assert_eq!(g.objects.len(), jg.objects.len());
        }
        for (o, st) in p.objects.iter().zip(state.objects()) {
            assert_eq!(o.authored_pose.translation, st.pose.translation);
        }
    }
}

#[test]
fn gears_become_tip_cylinders_and_meshes_their_centred_vertices() {
    let p = try_problem_from_journal(&journal("gear-train")).unwrap();
    let gear_a = p.objects.iter().find(|o| o.name == "gear_a").unwrap();
    // module 2 mm, 30 teeth: tip radius 2 mm · 32 / 2 = 32 mm; face width 10 mm.
    match &gear_a.parts[0].shape {
        &Shape::Cylinder {
            radius_m,
            half_height_m,
        } => {
            assert!((radius_m - 0.032).abs() < 1e-12);
            assert!((half_height_m - 0.005).abs() < 1e-12);
        }
        s => panic!("{s:?}"),
    }
    let p = try_problem_from_journal(&journal("plates-and-screw")).unwrap();
    let screw = p.objects.iter().find(|o| o.name == "screw").unwrap();
    // A mesh plans as its own vertices about the centre of its box (its hull rests, not its box).
    match &screw.parts[0].shape {
        Shape::ConvexMesh { vertices_m, .. } => {
            let lo = vertices_m.iter().fold(glam::DVec3::INFINITY, |a, v| a.min(*v));
            let hi = vertices_m.iter().fold(glam::DVec3::NEG_INFINITY, |a, v| a.max(*v));
            assert!((lo + hi).length() < 1e-9, "not centred: {lo:?} {hi:?}");
        }
        s => panic!("{s:?}"),
    }
}

#[test]
fn a_journal_that_was_not_exported_is_refused() {
    let j = Journal::open(&journal("gear-train")).unwrap();
    let fresh = State::new(&j.scene);
    assert!(matches!(
        try_problem(&j.scene, &fresh),
        Err(SpecError::NotExported)
    ));
}
