//! What every step of planning reads: the problem with its final poses, the robot's collision
//! model, and the collision worlds built from them.

use glam::DVec3;
use tandem_journal::Pose;
use tandem_robot::problem::{PlanningProblem, ProblemIndex};
use tandem_robot::{Joints, Kinematics, RobotModel};

use super::precedence::surfaces_of;
use super::PlanOptions;
use crate::collision::{Body, Environment, RobotCollision};
use crate::footprint::{footprint, Footprint};
use crate::grasp::FingerPads;
use crate::motion::ConfigCheck;

/// The problem at its placement and the robot that handles it.
pub(super) struct Context<'a> {
    /// The problem.
    pub problem: &'a PlanningProblem,
    /// The settings.
    pub opts: &'a PlanOptions,
    /// The robot's kinematics.
    pub kin: Kinematics,
    /// The robot's collision model (with the finger-to-table margin).
    pub coll: RobotCollision,
    /// Final world pose per object.
    pub finals: &'a [Pose],
    /// Footprint per object at its final pose.
    pub fin_fp: Vec<Footprint>,
    /// The table and the obstacles, without objects.
    pub bare_env: Environment,
    /// Home configuration: the start and end of the plan.
    pub home: Joints,
    /// Lower joint limits (radians).
    pub lo: Joints,
    /// Upper joint limits (radians).
    pub hi: Joints,
    /// Joint velocity limits (radians per second).
    pub vmax: Joints,
    /// Joint acceleration limits (radians per second squared).
    pub amax: Joints,
    /// The approach and retreat offset along world z (metres).
    pub up: DVec3,
    /// The gripper's real fingers, for choosing grasps (`None`: no parallel gripper).
    pub finger_pads: Option<FingerPads>,
    /// The inverse of the robot base pose.
    base_inv: Pose,
}

/// Approach heights tried in turn (multiples of `approach_m`): a carried part must clear taller
/// neighbours before the straight descent.
pub(super) const APPROACH_HEIGHTS: [f64; 4] = [1.0, 1.5, 2.0, 3.0];

/// Largest share of a slanted approach's horizontal direction along a parallel gripper's
/// finger axis (the cosine of its angle from it): the open fingers, 3 mm off the part, rise
/// about 12 mm along the part's side, so a 45° retreat may drift 3 mm across them.
pub(super) const SLANT_ACROSS_FINGERS_MAX: f64 = 0.25;

/// Horizontal directions of the slanted approaches (see [`Context::approach_offsets`]).
const SLANTED_DIRECTIONS: usize = 8;

impl<'a> Context<'a> {
    /// The context of `problem` placed at `finals` for `robot`.
    pub fn new(
        problem: &'a PlanningProblem,
        robot: &RobotModel,
        kin: Kinematics,
        opts: &'a PlanOptions,
        finals: &'a [Pose],
    ) -> Self {
        let fin_fp: Vec<Footprint> = (0..problem.objects.len())
            .map(|o| footprint(&problem.objects[o].parts, &finals[o]))
            .collect();
        let coll = RobotCollision::new(
            robot,
            kin.clone(),
            &problem.robot_base,
            opts.collision_margin_m,
        )
        .with_finger_table_margin(robot, opts.finger_table_margin_m);
        let all: Vec<usize> = (0..problem.objects.len()).collect();
        let starts: Vec<Pose> = problem.objects.iter().map(|o| o.start_pose).collect();
        let bare_env = Environment::of_scene(problem, &starts, &all, &[]);
        Context {
            problem,
            opts,
            kin,
            coll,
            finals,
            fin_fp,
            bare_env,
            home: robot.home_rad,
            lo: std::array::from_fn(|i| robot.joints[i].min_position_rad),
            hi: std::array::from_fn(|i| robot.joints[i].max_position_rad),
            vmax: robot.max_velocity_rad_per_s(),
            amax: robot.max_acceleration_rad_per_s2(),
            up: DVec3::new(0.0, 0.0, opts.approach_m),
            finger_pads: FingerPads::of_robot(robot),
            base_inv: problem.robot_base.inverse(),
        }
    }

    /// Name of object `o`.
    pub fn name(&self, o: usize) -> String {
        self.problem.objects[o].name.clone()
    }

    /// The objects the robot handles: grouped ones not already at their final pose (a part that
    /// lies where it must end up, such as a base plate left in place, is not picked up).
    pub fn grouped(&self, ix: &ProblemIndex) -> Vec<usize> {
        let at_final = |o: usize| {
            let (dt, dr) = self.problem.objects[o].start_pose.distance(&self.finals[o]);
            dt <= 1e-6 && dr <= 1e-6
        };
        (0..self.problem.objects.len())
            .filter(|&o| ix.owner[o].is_some() && !at_final(o))
            .collect()
    }

    /// IK solutions for a TCP pose in the world.
    pub fn ik_world(&self, tcp: &Pose) -> Vec<Joints> {
        self.kin.ik_tcp(&self.base_inv.mul_pose(tcp).to_affine())
    }

    /// [`Kinematics::nearest_equivalent`] restricted to the wrapping joints of the options.
    pub fn nearest_masked(&self, q: &Joints, seed: &Joints) -> Joints {
        let e = self.kin.nearest_equivalent(q, seed);
        let mask = self.opts.wrap_joints;
        std::array::from_fn(|i| if mask[i] { e[i] } else { q[i] })
    }

    /// The configuration above `tcp` by `up` nearest to `at` that is free, if any.
    pub fn pre_config(
        &self,
        tcp: &Pose,
        up: DVec3,
        at: &Joints,
        free: &dyn ConfigCheck,
    ) -> Option<Joints> {
        let pre = Pose::new(tcp.translation + up, tcp.rotation);
        let mut best: Option<(f64, Joints)> = None;
        for s in self.ik_world(&pre) {
            let s = self.nearest_masked(&s, at);
            if !free.free(&s) {
                continue;
            }
            let d = tandem_robot::kinematics::joint_l2_rad(&s, at);
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, s));
            }
        }
        best.map(|(_, s)| s)
    }

    /// The offsets (world, metres) from a grasp or release to the configuration above it, in the
    /// order tried: straight up at each of [`APPROACH_HEIGHTS`], then slanted 45° from the
    /// vertical towards each of [`SLANTED_DIRECTIONS`] horizontal directions (at the first
    /// height), for a carried part that a straight descent would drive into a neighbour or an
    /// overhang. With a parallel gripper at `tcp`, only the slanted directions that move the
    /// fingers along their faces (within [`SLANT_ACROSS_FINGERS_MAX`] of them): each approach
    /// line is also travelled with the fingers open beside the part (the descent to the pick,
    /// the retreat from the place), 3 mm off it, and a retreat across them dragged a 75 mm
    /// cylinder just let go of 28 mm along the table (random spec 20, where they were tried
    /// after the others).
    pub fn approach_offsets(&self, tcp: &Pose) -> impl Iterator<Item = DVec3> + '_ {
        let h = self.up.length();
        let straight = APPROACH_HEIGHTS.iter().map(move |&k| self.up * k);
        let finger_axis = tcp.rotation * DVec3::Y;
        let parallel_gripper = self.finger_pads.is_some();
        let slant = move |k: usize| {
            let phi = std::f64::consts::TAU * k as f64 / SLANTED_DIRECTIONS as f64;
            let s = std::f64::consts::FRAC_1_SQRT_2;
            DVec3::new(phi.cos() * s, phi.sin() * s, s) * h
        };
        let along = move |d: &DVec3| {
            let across = DVec3::new(d.x, d.y, 0.0).normalize_or_zero().dot(finger_axis);
            !parallel_gripper || across.abs() <= SLANT_ACROSS_FINGERS_MAX
        };
        straight.chain((0..SLANTED_DIRECTIONS).map(slant).filter(along))
    }

    /// The objects that `o` at its final pose rests on or reaches into: their circles overlap,
    /// their centres lie lower and their vertical extents overlap or touch within the contact
    /// tolerance.
    pub fn surfaces_of(&self, o: usize) -> Vec<usize> {
        surfaces_of(&self.fin_fp, o, self.opts.contact_tolerance_m)
    }

    /// [`Self::surfaces_of`] with the objects at `poses` (at their start poses: what `o` lies
    /// on before it is picked up).
    pub fn surfaces_at(&self, o: usize, poses: &[Pose]) -> Vec<usize> {
        let fps: Vec<Footprint> = (0..self.problem.objects.len())
            .map(|k| footprint(&self.problem.objects[k].parts, &poses[k]))
            .collect();
        surfaces_of(&fps, o, self.opts.contact_tolerance_m)
    }

    /// Static environment plus each object at a pose (skipping `skip`).
    pub fn environment(&self, poses: &[Pose], skip: &[usize]) -> Environment {
        self.environment_with_surfaces(poses, skip, &[])
    }

    /// [`Self::environment`] where the objects in `surfaces` count as surfaces for the fingers
    /// (they keep the finger-to-table margin against them, like against the table): the parts a
    /// handled object is set on or into, so fingers holding a screw by its head may come as
    /// close to the plate it goes into as to the table.
    pub fn environment_with_surfaces(
        &self,
        poses: &[Pose],
        skip: &[usize],
        surfaces: &[usize],
    ) -> Environment {
        Environment::of_scene(self.problem, poses, skip, surfaces)
    }

    /// Object `b` alone at its final pose (as a surface for the fingers if it is in `surf`).
    pub fn only_object(&self, b: usize, surf: &[usize]) -> Environment {
        let bodies: Vec<Body> = self.problem.objects[b]
            .parts
            .iter()
            .map(|part| Body::from_part(part, &self.finals[b], 0.0))
            .collect();
        if surf.contains(&b) {
            Environment {
                table: bodies,
                bodies: vec![],
            }
        } else {
            Environment {
                table: vec![],
                bodies,
            }
        }
    }
}
