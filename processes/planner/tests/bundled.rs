//! The three bundled scenes' recorded journals plan end to end (seeded, deterministic), and
//! every plan passes the same checks as the random specs: no overlaps, within reach, absolute
//! poses kept, precedence respected, collision-free paths on a fine recheck (the exact check
//! every 5 mm of motion, no margin).
#![allow(clippy::unwrap_used)]

mod common;

use std::path::PathBuf;

use common::check_plan;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::footprint::footprint;
use tandem_robot::spec::try_problem_from_journal;
use tandem_robot::RobotModel;

fn journal(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/journals/{name}.mcap"))
}

#[test]
fn bundled_journals_plan_and_recheck_collision_free() {
    let robot = RobotModel::try_ur5().unwrap();
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let p = try_problem_from_journal(&journal(name)).unwrap();
        for seed in [0, 7] {
            let opts = PlanOptions {
                seed,
                ..PlanOptions::default()
            };
            let plan = try_plan(&p, &robot, &opts)
                .unwrap_or_else(|e| panic!("{name} (seed {seed}) does not plan: {e}"));
            check_plan(&p, &plan, &robot, &opts);
            // Every grouped object that is not already in place is handled exactly once.
            let mut handled = plan.order.clone();
            handled.sort();
            handled.dedup();
            assert_eq!(
                handled.len(),
                plan.order.len(),
                "{name}: an object handled twice"
            );
            let mut again = try_plan(&p, &robot, &opts).unwrap();
            let mut first = plan.clone();
            for pl in [&mut first, &mut again] {
                pl.total_planning_ms = 0.0;
                for s in &mut pl.segments {
                    s.planning_ms = 0.0;
                }
            }
            assert_eq!(first, again, "{name}: the same seed gave another plan");
        }
    }
}

#[test]
fn lying_shafts_are_stood_up_and_gears_go_on_first() {
    let robot = RobotModel::try_ur5().unwrap();
    let p = try_problem_from_journal(&journal("gear-train")).unwrap();
    let plan = try_plan(&p, &robot, &PlanOptions::default()).unwrap();
    let pos = |s: &str| plan.order.iter().position(|x| x == s).unwrap();
    // A gear cannot be slid down a standing shaft with the tool above it: it goes first.
    assert!(pos("gear_a") < pos("shaft_in"), "{:?}", plan.order);
    assert!(pos("gear_b") < pos("shaft_out"), "{:?}", plan.order);
    for o in ["shaft_in", "shaft_out"] {
        let obj = p.objects.iter().find(|x| x.name == o).unwrap();
        let fin = plan
            .object_poses
            .iter()
            .find(|x| x.object == o)
            .unwrap()
            .pose;
        // Upright at the end (its axis within 1e-9 of world z), lying at the start.
        assert!((fin.rotation * glam::DVec3::Z).z.abs() > 1.0 - 1e-9);
        assert!((obj.start_pose.rotation * glam::DVec3::Z).z.abs() < 1e-6);
    }
}

#[test]
fn a_nested_relative_group_rests_on_its_support() {
    let robot = RobotModel::try_ur5().unwrap();
    let p = try_problem_from_journal(&journal("fixture")).unwrap();
    let plan = try_plan(&p, &robot, &PlanOptions::default()).unwrap();
    let fp = |name: &str| {
        let o = p.objects.iter().find(|x| x.name == name).unwrap();
        let fin = plan
            .object_poses
            .iter()
            .find(|x| x.object == name)
            .unwrap()
            .pose;
        footprint(&o.parts, &fin)
    };
    // The shafts were authored 2 mm into the fixture plate; their groups (relative in G3,
    // relative in the absolute G4) are lifted to stand on it.
    let plate_top = fp("fixture_plate").z_max_m;
    for shaft in ["shaft_1", "shaft_2"] {
        let z = fp(shaft).z_min_m;
        assert!(
            (z - plate_top).abs() < 1e-9,
            "{shaft} bottom {z} vs plate top {plate_top}"
        );
    }
}
