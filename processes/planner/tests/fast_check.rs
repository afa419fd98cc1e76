//! The fast collision check (`collision::fast`, eight configurations at once) against the exact
//! one (parry3d, one at a time) on the three bundled scenes: random configurations with the
//! gripper empty and holding each object, and the same answer on each except within 3 mm of
//! contact. That band is parry's: its capsule-against-cylinder and capsule-against-box tests
//! report contact up to ~2.6 mm before it happens (a finger capsule of radius 16 mm whose axis
//! is 18.6 mm from a gear's cylinder, by the analytic distance, "intersects" it), while the fast
//! check's segment-to-solid distances agree with analytic point distances to 0.15 mm (the unit
//! tests in `collision::fast`).
#![allow(clippy::unwrap_used)]

mod common;

use std::path::PathBuf;

use common::scene_env;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem_journal::Pose;
use tandem_planner::collision::{Carried, RobotCollision};
use tandem_planner::motion::ConfigCheck;
use tandem_robot::spec::try_problem_from_journal;
use tandem_robot::{Joints, Kinematics, RobotModel};

fn journal(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../tests/journals/{name}.mcap"))
}

/// The band around contact where either answer is right (metres).
const BAND_M: f64 = 3e-3;

#[test]
fn the_fast_check_answers_as_the_exact_one_on_the_bundled_scenes() {
    let robot = RobotModel::try_ur5().unwrap();
    let margin_m = 0.01;
    let kin = Kinematics::try_new(&robot).unwrap();
    // The collision margin and the fingers' margin against the table, shifted by `m`.
    let coll = |m: f64, p: &tandem_robot::problem::PlanningProblem| {
        RobotCollision::new(&robot, kin.clone(), &p.robot_base, margin_m + m)
            .with_finger_table_margin(&robot, 0.004 + m)
    };
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let (mut free, mut hit, mut banded) = (0usize, 0usize, 0usize);
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let p = try_problem_from_journal(&journal(name)).unwrap();
        let (tight, at, loose) = (coll(-BAND_M, &p), coll(0.0, &p), coll(BAND_M, &p));
        let poses: Vec<Pose> = p.objects.iter().map(|o| o.start_pose).collect();
        // Empty-handed, then holding each object 3 cm below the TCP.
        let mut cases: Vec<(Option<usize>, Option<Carried>)> = vec![(None, None)];
        for (o, obj) in p.objects.iter().enumerate() {
            let grasp = Pose::from_translation(glam::DVec3::new(0.0, 0.0, -0.03));
            cases.push((Some(o), Some(Carried::new(obj.parts.clone(), grasp))));
        }
        for (skip, carried) in &cases {
            let env = scene_env(&p, &poses, *skip, &[]);
            let fast = at.check(&env, carried.as_ref());
            let mut qs: Vec<Joints> = Vec::new();
            // Near each object: the tool pointing down a few centimetres around it (every IK
            // solution), where fingers and tool come close to the parts.
            let base_inv = p.robot_base.inverse();
            for obj in &p.objects {
                for _ in 0..30 {
                    let c = obj.start_pose.translation;
                    let at = glam::DVec3::new(
                        c.x + rng.random_range(-0.08..0.08),
                        c.y + rng.random_range(-0.08..0.08),
                        c.z + rng.random_range(-0.02..0.1),
                    );
                    let down = glam::DQuat::from_rotation_z(rng.random_range(-3.1..3.1))
                        * glam::DQuat::from_rotation_x(std::f64::consts::PI);
                    let tcp = base_inv.mul_pose(&Pose::new(at, down));
                    qs.extend(kin.ik_tcp(&tcp.to_affine()));
                }
            }
            for k in 0..400 {
                // Half anywhere, half near home (mostly free).
                let spread = if k % 2 == 0 {
                    std::f64::consts::PI
                } else {
                    0.6
                };
                qs.push(std::array::from_fn(|i| {
                    robot.home_rad[i] + rng.random_range(-spread..spread)
                }));
            }
            for batch in qs.chunks(8) {
                // Each configuration alone and in its batch of eight: the same answer.
                let together = fast.all_free(batch);
                let alone: Vec<bool> = batch.iter().map(|q| fast.free(q)).collect();
                assert_eq!(
                    together,
                    alone.iter().all(|&f| f),
                    "{name}: batch and single differ"
                );
                for (q, &fast_free) in batch.iter().zip(&alone) {
                    let exact_free = !at.in_collision(q, &env, carried.as_ref());
                    if fast_free == exact_free {
                        if fast_free {
                            free += 1;
                        } else {
                            hit += 1;
                        }
                        continue;
                    }
                    // They differ: only within the band around contact.
                    let tight_free = !tight.in_collision(q, &env, carried.as_ref());
                    let loose_free = !loose.in_collision(q, &env, carried.as_ref());
                    assert!(
                        if fast_free { tight_free } else { !loose_free },
                        "{name}, skip {skip:?}: fast says {}, exact {} at {q:?}, beyond {BAND_M} m of contact",
                        if fast_free { "free" } else { "collision" },
                        if exact_free { "free" } else { "collision" },
                    );
                    banded += 1;
                }
            }
        }
    }
    eprintln!("{free} free, {hit} colliding, {banded} within {BAND_M} m of contact");
    assert!(free > 5_000 && hit > 5_000, "{free} free, {hit} colliding");
    assert!(
        banded * 100 < free + hit,
        "{banded} answers differ near contact"
    );
}

/// The edge sampling's bound (`ConfigCheck::sweep_m` with the robot's levers) is sound: along
/// random straight joint-space edges, no capsule end of the robot and no corner of a carried
/// part travels farther than it says (path lengths from 2,000 steps per edge).
#[test]
fn no_point_moves_farther_than_the_sweep_bound() {
    let robot = RobotModel::try_ur5().unwrap();
    let kin = Kinematics::try_new(&robot).unwrap();
    let coll = RobotCollision::new(&robot, kin.clone(), &Pose::IDENTITY, 0.01);
    let env = tandem_planner::collision::Environment::default();
    // A 24 cm column held at one end, sideways: the longest lever a part adds here.
    let column = tandem_robot::shape::ShapePart::at_origin(tandem_robot::shape::Shape::Box {
        half_extents_m: glam::DVec3::new(0.02, 0.02, 0.12),
    });
    let grip = Pose::new(
        glam::DVec3::new(0.0, 0.0, -0.1),
        glam::DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
    );
    let carried = Carried::new(vec![column], grip);
    let corners: Vec<glam::DVec3> = (0..8)
        .map(|k| glam::DVec3::new(if k & 1 == 0 { -0.02 } else { 0.02 }, if k & 2 == 0 { -0.02 } else { 0.02 }, if k & 4 == 0 { -0.12 } else { 0.12 }))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut tightest: f64 = 0.0;
    for k in 0..300 {
        let a: Joints = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        // Every joint at once, then one joint at a time (where the bound is tightest).
        let one = k % 2 == 1;
        let j = rng.random_range(0..6);
        let b: Joints = std::array::from_fn(|i| {
            if one && i != j { a[i] } else { a[i] + rng.random_range(-1.0..1.0) }
        });
        let bound_m = coll.check(&env, Some(&carried)).sweep_m(&a, &b);
        let points = |q: &Joints| -> Vec<glam::DVec3> {
            let frames = kin.fk_frames(q);
            let mut out: Vec<glam::DVec3> = robot
                .all_capsules()
                .flat_map(|c| [frames[c.frame].transform_point3(c.a()), frames[c.frame].transform_point3(c.b())])
                .collect();
            let part = coll.tcp_world(q).mul_pose(&carried.tcp_to_object);
            out.extend(corners.iter().map(|&c| part.transform_point(c)));
            out
        };
        let steps = 2000;
        let mut travelled = vec![0.0; points(&a).len()];
        let mut prev = points(&a);
        for k in 1..=steps {
            let q = tandem_robot::trajectory::lerp(&a, &b, f64::from(k) / f64::from(steps));
            let now = points(&q);
            for (t, (p, n)) in travelled.iter_mut().zip(prev.iter().zip(&now)) {
                *t += p.distance(*n);
            }
            prev = now;
        }
        let most = travelled.iter().copied().fold(0.0, f64::max);
        assert!(most <= bound_m, "a point travels {most} m along an edge bounded by {bound_m} m");
        tightest = tightest.max(most / bound_m);
    }
    eprintln!("the farthest-travelling point reaches {:.0} % of the bound", tightest * 100.0);
    assert!(tightest > 0.8, "the bound is loose everywhere ({tightest})");
}
