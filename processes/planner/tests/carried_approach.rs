//! The part the gripper carries is part of the robot on the set-down (issue 22): a plate set
//! down with one end under a bar, where the gripper and the arm stay clear of the bar and only
//! the plate would hit it on the way straight down. The check without the part (the first
//! release's) passes the straight descent; the planner's check with the part refuses it and
//! comes in slanted, under the bar, and the plan passes the fine recheck holding the part.
#![allow(clippy::unwrap_used)]

mod common;

use glam::{DVec2, DVec3};
use tandem_journal::Pose;
use tandem_planner::collision::{Carried, RobotCollision};
use tandem_planner::motion::edge_free;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::plan::SegmentKind;
use tandem_robot::problem::{GroupInput, GroupMode, ObjectInput, ObstacleInput, PlanningProblem, Table};
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::{Kinematics, RobotModel};

/// The plate's final pose: on the table, long side along x.
const FINAL_XY: DVec2 = DVec2::new(0.45, 0.15);
/// The plate's half extents (25 × 8 × 1 cm).
const PLATE_HALF_M: DVec3 = DVec3::new(0.125, 0.04, 0.005);
/// How far the plate's +x end reaches under the bar, and the bar's clearance above the plate.
const UNDER_M: f64 = 0.01;
const CLEARANCE_M: f64 = 0.02;

fn problem() -> PlanningProblem {
    let plate = vec![ShapePart::at_origin(Shape::Box { half_extents_m: PLATE_HALF_M })];
    let z = PLATE_HALF_M.z;
    let plate_end_x = FINAL_XY.x + PLATE_HALF_M.x;
    // The bar: 4 cm along x from `UNDER_M` inside the plate's end, across the plate, 2 cm thick.
    let bar_half = DVec3::new(0.02, 0.12, 0.01);
    let bar_at = DVec3::new(
        plate_end_x - UNDER_M + bar_half.x,
        FINAL_XY.y,
        2.0 * z + CLEARANCE_M + bar_half.z,
    );
    PlanningProblem {
        objects: vec![ObjectInput {
            name: "plate".into(),
            parts: plate,
            start_pose: Pose::from_xyz_yaw(DVec3::new(0.45, -0.2, z), 0.0),
            authored_pose: Pose::from_xyz_yaw(DVec3::new(FINAL_XY.x, FINAL_XY.y, z), 0.0),
            grasp: None,
        }],
        // Absolute: its pose is the authored one, so the set-down is where the bar is.
        groups: vec![GroupInput {
            id: "G".into(),
            mode: GroupMode::Absolute,
            parent: None,
            objects: vec!["plate".into()],
            children: vec![],
        }],
        table: Table {
            center_m: DVec2::new(0.45, 0.0),
            half_extents_m: DVec2::new(0.35, 0.45),
            thickness_m: 0.05,
        },
        obstacles: vec![ObstacleInput {
            name: "bar".into(),
            parts: vec![ShapePart::at_origin(Shape::Box { half_extents_m: bar_half })],
            pose: Pose::from_translation(bar_at),
        }],
        robot_base: Pose::IDENTITY,
    }
}

#[test]
fn only_the_carried_part_would_hit_the_bar_and_the_set_down_goes_around_it() {
    let p = problem();
    let robot = RobotModel::try_ur5().unwrap();
    let opts = PlanOptions::default();
    let plan = try_plan(&p, &robot, &opts).unwrap();
    common::check_plan(&p, &plan, &robot, &opts);
    let transfer = plan.segments.iter().find(|s| s.kind == SegmentKind::Transfer).unwrap();
    let w = &transfer.trajectory.waypoints;
    let (place, pre_place) = (w[w.len() - 1], w[w.len() - 2]);
    let kin = Kinematics::try_new(&robot).unwrap();
    let coll = RobotCollision::new(&robot, kin.clone(), &p.robot_base, opts.collision_margin_m)
        .with_finger_table_margin(&robot, opts.finger_table_margin_m);
    let tcp_place = coll.tcp_world(&place);
    let tcp_pre = coll.tcp_world(&pre_place);
    let slant = (tcp_pre.translation - tcp_place.translation).truncate().length();
    assert!(
        slant > 0.03,
        "the set-down comes straight down ({slant} m sideways), through the bar"
    );
    // The straight descent from above the release: free for the arm and the gripper alone...
    let above = Pose::new(tcp_place.translation + DVec3::Z * opts.approach_m, tcp_place.rotation);
    let straight = kin
        .ik_tcp(&above.to_affine())
        .into_iter()
        .min_by(|a, b| {
            let d = |q: &tandem_robot::Joints| tandem_robot::kinematics::joint_l2_rad(q, &place);
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let env = common::scene_env(&p, &[plan.object_poses[0].pose], Some(0), &[]);
    let res = opts.rrt.check_resolution_m;
    assert!(
        edge_free(&straight, &place, res, &coll.check(&env, None)),
        "the arm alone should clear the bar on the straight descent"
    );
    // ...and blocked for the plate it holds.
    let held = Carried::new(p.objects[0].parts.clone(), tcp_place.inverse().mul_pose(&plan.object_poses[0].pose));
    assert!(
        !edge_free(&straight, &place, res, &coll.check(&env, Some(&held.resting()))),
        "the plate should hit the bar on the straight descent"
    );
    assert!(
        !edge_free(&straight, &place, res, &coll.exact(&env, Some(&held.resting()))),
        "the exact check agrees"
    );
}
