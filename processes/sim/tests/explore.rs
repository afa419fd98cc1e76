#![allow(clippy::unwrap_used, clippy::expect_used)]
use std::path::PathBuf;
use tandem_journal::Journal;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::RobotModel;
use tandem_sim::{try_execute_export, try_export_problem, try_settle_export, SimOptions};

fn run(name: &str) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/journals/script-{name}.mcap"));
    let j = Journal::open(&p).unwrap();
    let state = j.replay().unwrap();
    let opts = SimOptions::default();
    let settled = try_settle_export(&j.scene, &state, &opts).unwrap();
    let problem = try_export_problem(&j.scene, &state, Some(&settled.poses)).unwrap();
    let robot = RobotModel::try_ur5().unwrap();
    let plan = try_plan(&problem, &robot, &PlanOptions::default()).unwrap();
    if name == "gear-train" {}
    for s in &plan.segments { eprintln!("{:?} {} {:.2}s", s.kind, s.object, s.trajectory.duration_secs()); }
    for o in problem.objects.iter().take(0) { eprintln!("{} start {:?} final {:?}", o.name, o.start_pose, plan.object_poses.iter().find(|p| p.object == o.name).map(|p| p.pose)); }
    let g = tandem_sim::planned_grasps(&tandem_sim::SimScene::try_from_problem_and_scene(&problem, &j.scene).unwrap(), &robot, &plan).unwrap();
    let _ = g;
    let r = try_execute_export(&j.scene, &state, Some(&settled), &plan, &opts, &mut |_, _| {});
    match r { Ok(mut r) => { r.settle.clear(); eprintln!("{}", serde_json::to_string_pretty(&r).unwrap()) }, Err(e) => eprintln!("ERROR {e}") }
}
#[test] fn plates() { run("plates-and-screw"); }
#[test] fn fixture() { run("fixture"); }
#[test] fn gears() { run("gear-train"); }
