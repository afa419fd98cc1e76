//! The gear-train journal end to end: replay, the planner's adapter, settle, plan (fixed seed),
//! simulate; every object within 5 mm and 5° of its target, and two runs alike.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use tandem_journal::Journal;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::spec::try_problem;
use tandem_robot::RobotModel;
use tandem_sim::{try_execute_export, try_export_problem, try_settle, try_settle_export, SimOptions, SimReport, SimScene};

fn journal() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap")
}

/// Replays the journal, settles its authored poses, plans to the settled poses and simulates:
/// the export pipeline as tandem-sim and `tandem replay` run it (tandem_sim::export).
fn run() -> SimReport {
    let j = Journal::open(&journal()).unwrap();
    let state = j.replay().unwrap();
    let opts = SimOptions::default();
    let settled = try_settle_export(&j.scene, &state, &opts).unwrap();
    // The settled poses are the planner's targets.
    let problem = try_export_problem(&j.scene, &state, Some(&settled.settled_poses())).unwrap();
    let robot = RobotModel::try_ur5().unwrap();
    let plan = try_plan(&problem, &robot, &PlanOptions { seed: 7, ..PlanOptions::default() }).unwrap();
    try_execute_export(&j.scene, &state, Some(&settled), &plan, &opts, &mut |_, _| {}).unwrap()
}

#[test]
fn the_gear_train_settles_with_the_gears_on_the_table_or_on_each_other() {
    let j = Journal::open(&journal()).unwrap();
    let state = j.replay().unwrap();
    let problem = try_problem(&j.scene, &state).unwrap();
    let scene = SimScene::try_from_problem_and_scene(&problem, &j.scene).unwrap();
    let a = try_settle(&scene, &SimOptions::default()).unwrap();
    let b = try_settle(&scene, &SimOptions::default()).unwrap();
    assert_eq!(a, b, "settling is deterministic");
    assert!(
        a.rested,
        "the gear train did not come to rest within {} s",
        SimOptions::default().settle_max_s
    );
    for (o, p) in scene.objects.iter().zip(&a.poses) {
        assert!(
            p.translation.z > 0.0,
            "{} fell through the table: {p:?}",
            o.name
        );
        let tilt = (p.rotation * glam::DVec3::Z).dot(o.authored_pose.rotation * glam::DVec3::Z);
        assert!(tilt > 0.99, "{} tipped over while settling: {p:?}", o.name);
    }
}

#[test]
fn the_gear_train_plan_executes_within_tolerance_and_twice_alike() {
    let r1 = run();
    eprintln!("{}", serde_json::to_string_pretty(&r1).unwrap());
    assert!(r1.success, "{r1:?}");
    for e in &r1.objects {
        assert!(
            e.position_error_mm <= 5.0 && e.angle_error_deg <= 5.0,
            "{e:?}"
        );
    }
    let r2 = run();
    assert_eq!(r1.without_timing(), r2.without_timing());
}
