//! The finger grasp (`GraspMode::Fingers`): two pads on slide joints close on the part and hold
//! it by friction alone; a part that slips out of them is a gripper error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::plan::Plan;
use tandem_robot::RobotModel;
use tandem_sim::mjcf::GraspMode;
use tandem_sim::{try_simulate_observed, SimError, SimOptions, SimReport, SimScene};

/// Random specs of one part (one relative group of one part, no obstacle).
const ONE_PART_SEEDS: [u64; 4] = [6, 12, 18, 24];

fn spec(seed: u64) -> (SimScene, Plan) {
    let problem = common::spec(seed);
    let robot = RobotModel::try_ur5().unwrap();
    let plan = try_plan(&problem, &robot, &PlanOptions { seed, ..PlanOptions::default() }).unwrap();
    (SimScene::try_from_problem(&problem).unwrap(), plan)
}

fn finger_opts() -> SimOptions {
    let mut opts = SimOptions::default();
    opts.driver.model.grasp = GraspMode::Fingers;
    opts
}

/// Runs the plan, returning the report and the highest the part rose above its start (metres).
fn run(scene: &SimScene, plan: &Plan, opts: &SimOptions) -> Result<(SimReport, f64), SimError> {
    let robot = RobotModel::try_ur5().unwrap();
    let z0 = scene.objects[0].start_pose.translation.z;
    let mut rise = 0.0f64;
    let r = try_simulate_observed(scene, &robot, plan, None, opts, &mut |_, poses| {
        rise = rise.max(poses[0].translation.z - z0);
    })?;
    Ok((r, rise))
}

#[test]
fn the_fingers_lift_carry_and_set_down_a_part_by_friction() {
    for seed in ONE_PART_SEEDS {
        let (scene, plan) = spec(seed);
        assert_eq!(scene.objects.len(), 1, "seed {seed}");
        let (r, rise) = run(&scene, &plan, &finger_opts()).unwrap();
        eprintln!("seed {seed}: rose {:.0} mm, {:?}", rise * 1e3, r.objects);
        assert_eq!(r.grasp_mode, GraspMode::Fingers);
        assert!(
            r.grasps.iter().all(|g| g.held_by == GraspMode::Fingers),
            "seed {seed}: {:?}",
            r.grasps
        );
        // Carried through the air, with no weld: the plan's approach and retreat lift it.
        assert!(rise > 0.05, "seed {seed}: the part rose only {:.1} mm", rise * 1e3);
        if let Some(why) = common::off_target(&r) {
            panic!("seed {seed}: {why}");
        }
    }
}

#[test]
fn a_part_that_slips_out_of_the_fingers_is_a_gripper_error() {
    let (scene, plan) = spec(ONE_PART_SEEDS[0]);
    let mut opts = finger_opts();
    // Pads of ice: the squeeze cannot hold the part's weight.
    opts.driver.model.fingers.friction = 0.02;
    match run(&scene, &plan, &opts) {
        Err(SimError::Gripper(m)) => assert!(m.contains("slipped"), "{m}"),
        other => panic!("expected a slip, got {other:?}"),
    }
}
