//! Settling, the MuJoCo arm against the planner's kinematics, and plan execution.
#![allow(clippy::unwrap_used)]

use glam::{DQuat, DVec2, DVec3};
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::{Kinematics, RobotModel};
use tandem_journal::Pose;
use tandem_sim::driver::{SimDriver, SimDriverOptions};
use tandem_sim::mjcf::{try_to_mjcf, InitialPoses, ModelOptions};
use tandem_robot::shape::{Shape, ShapePart};
use tandem_sim::scene::{SimObject, SimTable, Symmetry};
use tandem_sim::{try_settle, try_simulate, SimError, SimOptions, SimScene};

fn table() -> SimTable {
    SimTable {
        center_m: DVec2::new(0.4, 0.0),
        half_extents_m: DVec2::new(0.5, 0.5),
        thickness_m: 0.05,
        friction: 0.6,
    }
}

fn boxed(name: &str, h: DVec3, pose: Pose) -> SimObject {
    SimObject {
        name: name.into(),
        parts: vec![ShapePart {
            shape: Shape::Box { half_extents_m: h },
            pose: Pose::IDENTITY,
        }],
        mass_kg: 0.2,
        friction: 0.6,
        start_pose: pose,
        authored_pose: pose,
        symmetry: Symmetry::None,
    }
}

fn scene(objects: Vec<SimObject>) -> SimScene {
    SimScene {
        table: table(),
        objects,
        obstacles: vec![],
        robot_base: Pose::IDENTITY,
    }
}

#[test]
fn a_dropped_box_comes_to_rest_on_the_table() {
    let h = DVec3::new(0.03, 0.02, 0.01);
    let start = Pose::new(DVec3::new(0.4, 0.1, 0.2), DQuat::from_rotation_z(0.3));
    let s = scene(vec![boxed("box", h, start)]);
    let r = try_settle(&s, &SimOptions::default()).unwrap();
    let p = r.poses[0];
    assert!(
        r.time_s < SimOptions::default().settle_max_s,
        "did not come to rest"
    );
    assert!(
        (p.translation.z - h.z).abs() < 1e-3,
        "rests at z = {}",
        p.translation.z
    );
    assert!((p.translation.truncate() - DVec2::new(0.4, 0.1)).length() < 1e-3);
    // Flat on its face: its z axis stays vertical.
    assert!((p.rotation * DVec3::Z).z > 0.9999);
    assert!((r.entries[0].displacement_mm - (200.0 - 10.0)).abs() < 1.5);
}

#[test]
fn settling_separates_two_interpenetrating_objects() {
    let h = DVec3::splat(0.02);
    // Two cubes 3 cm apart (4 cm wide): 1 cm of overlap, both resting on the table.
    let a = boxed("a", h, Pose::from_translation(DVec3::new(0.4, 0.0, 0.02)));
    let b = boxed("b", h, Pose::from_translation(DVec3::new(0.43, 0.0, 0.02)));
    let s = scene(vec![a, b]);
    let r = try_settle(&s, &SimOptions::default()).unwrap();
    let gap = (r.poses[1].translation - r.poses[0].translation).x;
    assert!(
        gap > 0.04 - 1e-3,
        "still overlapping: centres {gap} m apart"
    );
    assert!(
        r.entries.iter().all(|e| e.displacement_mm > 1.0),
        "{:?}",
        r.entries
    );
    for p in &r.poses {
        assert!((p.translation.z - 0.02).abs() < 1e-3);
    }
}

#[test]
fn mujoco_tool_pose_equals_the_planner_fk() {
    let robot = RobotModel::try_ur5().unwrap();
    let kin = Kinematics::try_new(&robot).unwrap();
    let mut s = scene(vec![]);
    s.robot_base = Pose::new(DVec3::new(0.01, -0.02, 0.0), DQuat::from_rotation_z(0.2));
    let xml = try_to_mjcf(
        &s,
        Some((&robot, &[])),
        InitialPoses::Start,
        &ModelOptions::default(),
    )
    .unwrap();
    let model = MjModel::from_xml_string(&xml).unwrap();
    let mut data = MjData::new(&model);
    let tcp = model.name_to_id(MjtObjBase::mjOBJ_SITE, "ur5_tcp").unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let q: [f64; 6] =
            std::array::from_fn(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI));
        for (i, v) in q.iter().enumerate() {
            data.qpos_mut()[i] = *v;
        }
        data.forward_kinematics();
        let want = s.robot_base.mul_pose(&kin.fk_tcp_pose(&q));
        let got = DVec3::from_array(data.site_xpos()[tcp]);
        worst = worst.max((got - want.translation).length());
        let m = data.site_xmat()[tcp];
        let x = DVec3::new(m[0], m[3], m[6]);
        let want_x = want.rotation * DVec3::X;
        worst = worst.max((x - want_x).length() * 0.1);
    }
    assert!(worst < 1e-6, "largest TCP difference {worst} m");
}

fn problem(seed: u64) -> tandem_robot::problem::PlanningProblem {
    random_problem(
        seed,
        &SynthOptions {
            relative_groups: 2,
            nested: false,
            absolute_groups: 0,
            obstacles: 0,
        },
    )
}

#[test]
fn a_synthetic_plan_executes_within_tolerance_and_twice_alike() {
    let robot = RobotModel::try_ur5().unwrap();
    let p = problem(3);
    let plan = try_plan(&p, &robot, &PlanOptions::default()).unwrap();
    let s = SimScene::try_from_problem(&p).unwrap();
    let opts = SimOptions::default();
    let r1 = try_simulate(&s, &robot, &plan, None, &opts).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r1).unwrap());
    assert!(r1.success, "{r1:?}");
    let r2 = try_simulate(&s, &robot, &plan, None, &opts).unwrap();
    assert_eq!(r1.without_timing(), r2.without_timing());
    // watching the run changes nothing; it streams joint states at 60 Hz with every object's pose
    let mut seen: Vec<(f64, usize)> = Vec::new();
    let r3 = tandem_sim::try_simulate_observed(&s, &robot, &plan, None, &opts, &mut |j, poses| {
        seen.push((j.time_s, poses.len()))
    })
    .unwrap();
    assert_eq!(r1.without_timing(), r3.without_timing());
    assert!(seen.iter().all(|&(_, n)| n == s.objects.len()));
    assert!(seen.windows(2).all(|w| w[1].0 > w[0].0));
    // a state every k physics steps (k = the rate rounded to whole steps); every segment
    // streams floor(steps / k) states; the post-roll streams none
    let dt = opts.driver.model.timestep_s;
    let k = (1.0 / (opts.driver.state_rate_hz * dt)).round().max(1.0);
    let expected = (r1.sim_time_s - opts.postroll_s) / (k * dt);
    let n = seen.len() as f64;
    assert!(n >= expected - plan.segments.len() as f64 - 1.0 && n <= expected + 1.0, "{n} states for {expected}");
}

#[test]
fn a_weld_holds_the_object_where_it_was_grasped() {
    use tandem_sim::driver::RobotDriver;
    let robot = RobotModel::try_ur5().unwrap();
    let kin = Kinematics::try_new(&robot).unwrap();
    // A box under the TCP of a configuration reaching down, grasped and lifted.
    let h = DVec3::new(0.015, 0.015, 0.02);
    let tcp = Pose::new(
        DVec3::new(0.45, 0.1, 0.03),
        DQuat::from_rotation_x(std::f64::consts::PI),
    );
    let q = kin.ik_tcp(&tcp.to_affine())[0];
    let up = kin.ik_tcp(&Pose::new(tcp.translation + DVec3::Z * 0.1, tcp.rotation).to_affine());
    let q_up = *up
        .iter()
        .min_by(|a, b| {
            let d = |x: &[f64; 6]| x.iter().zip(&q).map(|(u, v)| (u - v).abs()).sum::<f64>();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let s = scene(vec![boxed(
        "b",
        h,
        Pose::from_translation(DVec3::new(0.45, 0.1, 0.02)),
    )]);
    let grasp = tcp.inverse().mul_pose(&s.objects[0].start_pose);
    let mut d =
        SimDriver::try_new(&s, &robot, &q, &[Some(grasp)], &SimDriverOptions::default()).unwrap();
    d.hold(0.2).unwrap();
    let far = d.grasp("nothing");
    assert!(matches!(far, Err(SimError::InvalidPlan(_))));
    d.grasp("b").unwrap();
    let rel0 = d.tcp_pose().inverse().mul_pose(&d.object_pose(0));
    let traj = tandem_robot::trajectory::Trajectory::from_path(
        &[q, q_up],
        &robot.max_velocity_rad_per_s(),
        &robot.max_acceleration_rad_per_s2(),
    );
    d.send_trajectory(&traj, &mut |_| {}).unwrap();
    let rel1 = d.tcp_pose().inverse().mul_pose(&d.object_pose(0));
    assert!(
        (rel1.translation - rel0.translation).length() < 1e-3,
        "{rel0:?} {rel1:?}"
    );
    assert!(d.object_pose(0).translation.z > 0.1);
    d.release().unwrap();
    d.hold(1.0).unwrap();
    assert!(
        (d.object_pose(0).translation.z - 0.02).abs() < 2e-3,
        "fell back onto the table"
    );
    assert!(d.release().is_err());
}

#[test]
fn bad_scenes_get_clear_errors() {
    let mut s = scene(vec![boxed("a", DVec3::splat(0.01), Pose::IDENTITY)]);
    s.objects[0].mass_kg = -1.0;
    let e = try_settle(&s, &SimOptions::default()).unwrap_err();
    assert!(e.to_string().contains("positive mass"), "{e}");
    let mut s = scene(vec![boxed("a", DVec3::splat(0.01), Pose::IDENTITY)]);
    s.objects.push(s.objects[0].clone());
    assert!(try_settle(&s, &SimOptions::default())
        .unwrap_err()
        .to_string()
        .contains("used twice"));
    let mut s = scene(vec![boxed(
        "a",
        DVec3::new(0.0, 0.01, 0.01),
        Pose::IDENTITY,
    )]);
    s.objects[0].start_pose.translation.x = f64::NAN;
    assert!(matches!(
        try_settle(&s, &SimOptions::default()),
        Err(SimError::InvalidScene(_))
    ));
}

#[test]
fn the_angle_rule_ignores_a_round_part_turning_about_its_axis() {
    let deg = |r: f64| r.to_degrees();
    let id = DQuat::IDENTITY;
    let spin = DQuat::from_rotation_z(30f64.to_radians());
    let tilt = DQuat::from_rotation_x(3f64.to_radians());
    let flip = DQuat::from_rotation_x(std::f64::consts::PI);
    // A cylinder, capsule or gear: a turn about its axis is no error, a tilt is, and so is
    // nothing when it lies end over end.
    assert!(deg(Symmetry::Axial.angle_error_rad(&id, &spin)) < 1e-9);
    assert!((deg(Symmetry::Axial.angle_error_rad(&id, &(spin * tilt))) - 3.0).abs() < 1e-9);
    assert!(deg(Symmetry::Axial.angle_error_rad(&id, &(flip * spin))) < 1e-6);
    // A box: the whole rotation counts.
    assert!((deg(Symmetry::None.angle_error_rad(&id, &spin)) - 30.0).abs() < 1e-9);
    assert!((deg(Symmetry::None.angle_error_rad(&id, &flip)) - 180.0).abs() < 1e-9);
    // A sphere: nothing counts.
    assert_eq!(
        Symmetry::Spherical.angle_error_rad(&id, &(flip * tilt)),
        0.0
    );
    // The journal's shapes get their symmetry.
    use tandem_journal::Geometry;
    let gear = Geometry::SpurGear {
        module_m: 0.002,
        teeth: 20,
        face_width_m: 0.01,
        pressure_angle_deg: 20.0,
        bore_radius_m: 0.006,
    };
    assert_eq!(Symmetry::of_geometry(&gear), Symmetry::Axial);
    assert_eq!(
        Symmetry::of_geometry(&Geometry::Box {
            half_extents_m: [0.1, 0.1, 0.1]
        }),
        Symmetry::None
    );
}
