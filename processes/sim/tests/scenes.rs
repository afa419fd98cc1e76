//! The plates-and-screw and fixture journals (the demo scripts' sessions) end to end: replay,
//! settle, plan (the planner's default seed, as `tandem demo` plans), execute: every object
//! within 5 mm and 5° of its planned pose, no robot collision and no unintended robot contact.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::PathBuf;

use tandem_journal::{Journal, Pose};
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::problem::PlanningProblem;
use tandem_robot::{Kinematics, RobotModel};
use tandem_sim::driver::JointState;
use tandem_sim::mjcf::GraspMode;
use tandem_sim::{ExportError, try_execute_export, try_export_problem, try_settle_export, SimOptions, SimReport};

fn run(scene: &str) -> SimReport {
    run_with(scene, &SimOptions::default())
}

fn run_with(scene: &str, opts: &SimOptions) -> SimReport {
    run_observed(scene, opts, &mut |_, _, _| {}).unwrap()
}

/// Sees the planning problem, the plan and one simulator state (joints, object poses).
type Observer<'a> = dyn FnMut(&PlanningProblem, &Plan, (&JointState, &[Pose])) + 'a;

/// Settles, plans and executes `scene`'s journal as `tandem demo` does; `observe` sees the
/// planning problem (the settled starts and targets), the plan and every simulator state.
fn run_observed(
    scene: &str,
    opts: &SimOptions,
    observe: &mut Observer,
) -> Result<SimReport, ExportError> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../../tests/journals/script-{scene}.mcap"));
    let j = Journal::open(&path).unwrap();
    let state = j.replay().unwrap();
    let settled = try_settle_export(&j.scene, &state, opts).unwrap();
    let problem = try_export_problem(&j.scene, &state, Some(&settled.settled_poses())).unwrap();
    let robot = RobotModel::try_ur5().unwrap();
    let plan = try_plan(&problem, &robot, &PlanOptions::default()).unwrap();
    try_execute_export(&j.scene, &state, Some(&settled), &plan, opts, &mut |js, poses| {
        observe(&problem, &plan, (js, poses))
    })
}

fn check(r: &SimReport) {
    check_mode(r, GraspMode::Weld);
}

fn check_mode(r: &SimReport, mode: GraspMode) {
    eprintln!("{}", serde_json::to_string_pretty(&r.objects).unwrap());
    assert_eq!(r.grasp_mode, mode);
    if let Some(why) = common::off_target(r) {
        panic!("{why}");
    }
}

fn fingers() -> SimOptions {
    let mut opts = SimOptions::default();
    opts.driver.model.grasp = GraspMode::Fingers;
    opts
}

#[test]
fn plates_and_screw_executes_within_tolerance_without_unintended_contact() {
    let r = run("plates-and-screw");
    check(&r);
}

#[test]
fn the_planned_screw_is_where_its_hull_rests() {
    // The screw counts as round about its shaft (its mesh is turned: a hexagonal head on a
    // 16-sided shaft), and the planner rests it on its hull (head and tip, 9.1° from level),
    // not on its bounding box: the planned arrangement, settled, stays where it is.
    let r = run_with(
        "plates-and-screw",
        &SimOptions {
            rest_targets: true,
            ..SimOptions::default()
        },
    );
    check(&r);
    let screw = r.objects.iter().find(|e| e.name == "screw").unwrap();
    assert!(
        screw.target_rest_shift_mm < 0.5 && screw.target_rest_shift_deg < 0.5,
        "{screw:?}"
    );
}

#[test]
fn plates_and_screw_executes_with_finger_grasps_within_tolerance_without_unintended_contact() {
    let r = run_with("plates-and-screw", &fingers());
    check_mode(&r, GraspMode::Fingers);
    // All three in the fingers: the 120 mm plates across their 80 mm width, the screw picked
    // lying by its shaft and stood on its tip.
    assert!(r.grasps.iter().all(|g| g.held_by == GraspMode::Fingers), "{:?}", r.grasps);
    // The fingers hold the screw's 5 mm shaft: MuJoCo collides it as its head and its shaft
    // (`tandem_robot::slabs`), not as the hull from head to tip (8.5 mm where they hold it).
    let screw = r.grasps.iter().find(|g| g.name == "screw").unwrap();
    let closed = screw.closed_mm.unwrap();
    assert!((closed - 5.0).abs() < 0.5, "the fingers closed to {closed:.2} mm on the screw");
}

#[test]
fn the_fingers_hold_the_screw_as_planned_because_the_plan_picks_it_where_it_lies() {
    // The screw is authored level; it comes to rest on its head and tip, 9.8° from level. The
    // plan picks it up where it lies (the settled start), so once lifted it sits in the
    // fingers as planned: the pose in the tool frame at the planned grasp.
    let k = Kinematics::try_ur5().unwrap();
    let mut lifted: Option<(Pose, Pose)> = None;
    run_observed("plates-and-screw", &fingers(), &mut |problem, plan, (js, poses)| {
        let i = problem.objects.iter().position(|o| o.name == "screw").unwrap();
        let start = problem.objects[i].start_pose;
        if lifted.is_some() || poses[i].translation.z < start.translation.z + 0.02 {
            return;
        }
        let pick = plan
            .segments
            .iter()
            .find(|s| s.kind == SegmentKind::Transit && s.object == "screw")
            .and_then(|s| s.trajectory.waypoints.last())
            .unwrap();
        let planned = k.fk_tcp_pose(pick).inverse().mul_pose(&start);
        let held = k.fk_tcp_pose(&js.positions_rad).inverse().mul_pose(&poses[i]);
        lifted = Some((planned, held));
    })
    .unwrap();
    let (planned, held) = lifted.expect("the screw was never lifted 2 cm");
    let (d_mm, d_deg) = (
        (planned.translation - held.translation).length() * 1e3,
        tandem_sim::angle_between_rad(&planned.rotation, &held.rotation).to_degrees(),
    );
    eprintln!("held {d_mm:.2} mm and {d_deg:.2} deg from the planned grasp");
    assert!(d_mm < 2.0 && d_deg < 2.0, "the screw is held {d_mm:.1} mm and {d_deg:.1} deg off the planned grasp");
}

#[test]
fn the_fixture_executes_within_tolerance_without_unintended_contact() {
    check(&run("fixture"));
}

#[test]
fn the_fixture_executes_with_finger_grasps_within_tolerance_without_unintended_contact() {
    let r = run_with("fixture", &fingers());
    check_mode(&r, GraspMode::Fingers);
    // The shafts and gears are held by the fingers; the 200 mm plate and the 100 mm-wide cover
    // are wider than the gripper opens on every side and stay welded (and say so).
    for g in &r.grasps {
        let wide = g.name == "fixture_plate" || g.name == "cover";
        let expected = if wide { GraspMode::Weld } else { GraspMode::Fingers };
        assert_eq!(g.held_by, expected, "{g:?}");
    }
}
