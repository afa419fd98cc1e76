//! Robot contacts: an obstacle the plan did not know of, in the arm's path, stops the arm
//! (robot contacts push), and with contacts detected only it is listed as an unintended contact
//! (robot geom, what it touched, when, how deep) and fails the run.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::DVec3;
use tandem_journal::Pose;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::plan::SegmentKind;
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::{Kinematics, RobotModel};
use tandem_sim::mjcf::GraspMode;
use tandem_sim::scene::SimObstacle;
use tandem_sim::{try_simulate, SimOptions, SimScene};

/// The single-part plan and its scene with a box where the TCP is halfway through the first
/// transit.
fn scene_with_intruder() -> (SimScene, tandem_robot::plan::Plan, RobotModel) {
    let seed = 6;
    let problem = random_problem(
        seed,
        &SynthOptions { relative_groups: 1, nested: false, absolute_groups: 0, obstacles: 0 },
    );
    let robot = RobotModel::try_ur5().unwrap();
    let plan = try_plan(&problem, &robot, &PlanOptions { seed, ..PlanOptions::default() }).unwrap();
    let mut scene = SimScene::try_from_problem(&problem).unwrap();
    // A box where the TCP is halfway through the first transit: in the arm's path.
    let transit = plan.segments.iter().find(|s| s.kind == SegmentKind::Transit).unwrap();
    let q = transit.trajectory.sample(transit.trajectory.duration_secs() / 2.0);
    let kin = Kinematics::try_new(&robot).unwrap();
    let tcp = scene.robot_base.mul_pose(&kin.fk_tcp_pose(&q));
    assert!(tcp.translation.z > 0.1, "{tcp:?}");
    scene.obstacles.push(SimObstacle {
        name: "intruder".into(),
        parts: vec![ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::splat(0.03) })],
        pose: Pose::from_translation(tcp.translation),
    });
    (scene, plan, robot)
}

#[test]
fn an_obstacle_in_the_arms_path_is_listed_as_an_unintended_contact() {
    let (scene, plan, robot) = scene_with_intruder();
    let mut opts = SimOptions::default();
    // Detected only: the arm passes through, so the run goes on to the end and reports it.
    opts.driver.model.robot_contact_forces = false;
    let r = try_simulate(&scene, &robot, &plan, None, &opts).unwrap();
    eprintln!("{:?}", r.unintended_contact_list);
    assert!(r.unintended_contacts >= 1, "{r:?}");
    let c = r.unintended_contact_list.iter().find(|c| c.other == "intruder").unwrap();
    assert!(!c.robot_part.is_empty());
    assert!(c.max_depth_mm > 0.0 && c.end_s >= c.start_s, "{c:?}");
    assert!(!r.success);
}

#[test]
fn robot_contacts_push_an_obstacle_in_the_path_stops_the_arm() {
    let (scene, plan, robot) = scene_with_intruder();
    for grasp in [GraspMode::Weld, GraspMode::Fingers] {
        let mut opts = SimOptions::default();
        opts.driver.model.grasp = grasp;
        match try_simulate(&scene, &robot, &plan, None, &opts) {
            Err(tandem_sim::SimError::Gripper(m)) => {
                assert!(m.contains("from the gripper"), "{grasp:?}: {m}")
            }
            other => panic!("{grasp:?}: the arm went through the obstacle: {other:?}"),
        }
    }
}
