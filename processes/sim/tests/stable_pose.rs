//! Gravity in placement (issue 21): a relative group authored tilted is placed on its nearest
//! stable resting face, and MuJoCo executes the plan to it and leaves it there.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use glam::{DQuat, DVec2, DVec3};
use tandem_journal::Pose;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::problem::{GroupInput, GroupMode, ObjectInput, PlanningProblem, Table};
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::RobotModel;
use tandem_sim::{try_settle, try_simulate, SimOptions, SimScene};

/// Two 12 × 4 × 2 cm bars side by side, touching, one relative group, authored off the table
/// tilted `tilt_deg` about their long axis (x); both start lying flat on the table in front of
/// the robot.
fn tilted_group(tilt_deg: f64) -> PlanningProblem {
    let bar = vec![ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::new(0.06, 0.02, 0.01) })];
    let bar_b = bar.clone();
    let tilt = DQuat::from_rotation_x(tilt_deg.to_radians());
    // Built flat about the origin, then tilted: both bars' bottoms on z = 0.
    let at = |p: DVec3| Pose::new(DVec3::new(3.0, 3.0, 0.3) + tilt * p, tilt);
    PlanningProblem {
        objects: vec![
            ObjectInput {
                name: "bar".into(),
                parts: bar,
                start_pose: Pose::from_xyz_yaw(DVec3::new(0.35, -0.25, 0.01), 0.4),
                authored_pose: at(DVec3::new(0.0, 0.0, 0.01)),
                grasp: None,
            },
            ObjectInput {
                name: "bar_b".into(),
                parts: bar_b,
                start_pose: Pose::from_xyz_yaw(DVec3::new(0.5, -0.3, 0.01), -0.2),
                authored_pose: at(DVec3::new(0.0, 0.04, 0.01)),
                grasp: None,
            },
        ],
        groups: vec![GroupInput {
            id: "G".into(),
            mode: GroupMode::Relative,
            parent: None,
            objects: vec!["bar".into(), "bar_b".into()],
            children: vec![],
        }],
        table: Table { center_m: DVec2::new(0.45, 0.0), half_extents_m: DVec2::new(0.35, 0.45), thickness_m: 0.05 },
        obstacles: vec![],
        robot_base: Pose::IDENTITY,
    }
}

fn up_of(p: &Pose) -> DVec3 {
    p.rotation * DVec3::Z
}

#[test]
fn a_group_authored_tilted_is_placed_resting_and_mujoco_keeps_it_there() {
    let robot = RobotModel::try_ur5().unwrap();
    for tilt_deg in [30.0, 70.0] {
        let problem = tilted_group(tilt_deg);
        let plan = try_plan(&problem, &robot, &PlanOptions::default()).unwrap_or_else(|e| panic!("tilt {tilt_deg}°: {e}"));
        let fin: Vec<Pose> = plan.object_poses.iter().map(|o| o.pose).collect();
        // Resting on a face: every part's box axes are vertical or horizontal, its bottom on the
        // table or on the other part's top. Tilted 30° the group goes back onto its bottom;
        // tilted 70°, onto the side the tilt brought nearest to the table (the bar on its
        // 12 × 2 cm side, 4 cm high, the other bar on top of it).
        let mut spans = Vec::new();
        for (o, p) in problem.objects.iter().zip(&fin) {
            let Shape::Box { half_extents_m: h } = o.parts[0].shape else { unreachable!() };
            let m = glam::DMat3::from_quat(p.rotation);
            let mut half_z = 0.0;
            for (axis, half) in [(m.x_axis, h.x), (m.y_axis, h.y), (m.z_axis, h.z)] {
                assert!(axis.z.abs() < 1e-6 || axis.z.abs() > 1.0 - 1e-6, "tilt {tilt_deg}°: {} not resting: {p:?}", o.name);
                half_z += axis.z.abs() * half;
            }
            spans.push((p.translation.z - half_z, p.translation.z + half_z));
        }
        for (k, (lo, _)) in spans.iter().enumerate() {
            let on = lo.abs() < 1e-6 || spans.iter().any(|(_, hi)| (lo - hi).abs() < 1e-6);
            assert!(on, "tilt {tilt_deg}°: {} rests on nothing: {:?}", problem.objects[k].name, fin[k]);
        }
        let bar_height = 2.0 * {
            let m = glam::DMat3::from_quat(fin[0].rotation);
            m.x_axis.z.abs() * 0.06 + m.y_axis.z.abs() * 0.02 + m.z_axis.z.abs() * 0.01
        };
        let expected = if tilt_deg < 45.0 { 0.02 } else { 0.04 };
        assert!((bar_height - expected).abs() < 1e-6, "tilt {tilt_deg}°: the bar is {bar_height} m high");
        // The group's turn keeps the parts' arrangement: their relative pose is the authored one.
        let rel = |a: &Pose, b: &Pose| a.inverse().mul_pose(b);
        let (dt, dr) = rel(&fin[0], &fin[1]).distance(&rel(&problem.objects[0].authored_pose, &problem.objects[1].authored_pose));
        assert!(dt < 1e-9 && dr < 1e-9, "tilt {tilt_deg}°: arrangement changed by {dt} m, {dr} rad");
        eprintln!("tilt {tilt_deg}°: bar up {:?}, cuts {:?}", up_of(&fin[0]), plan.reachability_cuts);

        // MuJoCo: the plan executes within 5 mm / 5°, and the placed arrangement, left alone,
        // settles by less than 2 mm.
        let scene = SimScene::try_from_problem(&problem).unwrap();
        let opts = SimOptions::default();
        let report = try_simulate(&scene, &robot, &plan, None, &opts).unwrap();
        eprintln!("tilt {tilt_deg}°: {}", serde_json::to_string(&report.without_timing()).unwrap());
        for e in &report.objects {
            assert!(e.position_error_mm <= 5.0 && e.angle_error_deg <= 5.0, "tilt {tilt_deg}°: {e:?}");
        }
        assert!(report.success, "tilt {tilt_deg}°: {report:?}");
        let mut placed = problem.clone();
        for (o, p) in placed.objects.iter_mut().zip(&fin) {
            o.authored_pose = *p;
            o.start_pose = *p;
        }
        let settled = try_settle(&SimScene::try_from_problem(&placed).unwrap(), &opts).unwrap();
        assert!(settled.rested, "tilt {tilt_deg}°: did not come to rest");
        for e in &settled.entries {
            assert!(e.displacement_mm < 2.0, "tilt {tilt_deg}°: {} settled by {:.2} mm", e.name, e.displacement_mm);
        }
    }
}
