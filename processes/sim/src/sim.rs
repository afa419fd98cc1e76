//! The pure core: settling and plan execution.

use std::time::Instant;

use mujoco_rs::prelude::*;
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::problem::SettledPoses;
use tandem_robot::{Kinematics, RobotModel};
use tandem_journal::Pose;

use crate::driver::{execute_plan, JointState, RobotDriver, SimDriver, SimDriverOptions};
use crate::mjcf::{try_to_mjcf, InitialPoses, ModelOptions};
use tandem_robot::report::{ObjectError, SettleEntry, SimReport};
use crate::scene::{SimScene, Symmetry};
use crate::SimError;

/// Settings of settling and execution.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// The simulated robot.
    pub driver: SimDriverOptions,
    /// Longest settling (simulated seconds).
    pub settle_max_s: f64,
    /// Settling ends once every object is slower than this (metres or radians per second)...
    pub settle_rest_speed: f64,
    /// ...for this long (seconds).
    pub settle_rest_s: f64,
    /// Time the scene runs with the arm holding still before the plan starts (seconds).
    pub preroll_s: f64,
    /// Time the scene runs after the plan before the poses are measured (seconds).
    pub postroll_s: f64,
    /// Largest accepted position error (metres).
    pub position_tolerance_m: f64,
    /// Largest accepted angle error (radians).
    pub angle_tolerance_rad: f64,
    /// Measure execution against the planned arrangement at rest (the plan's final poses,
    /// settled like an export, no robot) instead of the planned poses themselves, and report
    /// each target's shift. Off by default: the planner rests parts on their own hulls (a mesh
    /// plans as its vertices), so its arrangement is where they rest; on, it shows a planned
    /// arrangement that does not stay (a part stacked where it falls).
    pub rest_targets: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            driver: SimDriverOptions::default(),
            settle_max_s: 5.0,
            settle_rest_speed: 1e-3,
            settle_rest_s: 0.2,
            preroll_s: 0.2,
            postroll_s: 0.5,
            position_tolerance_m: 0.005,
            angle_tolerance_rad: 5f64.to_radians(),
            rest_targets: false,
        }
    }
}

/// What settling produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SettleResult {
    /// Settled world pose of each object from its authored pose, in scene order: the planner's
    /// new targets.
    pub poses: Vec<Pose>,
    /// Settled world pose of each object from its start pose, in scene order: where the plan
    /// picks it up (and where execution starts it).
    pub start_poses: Vec<Pose>,
    /// Displacement of each object, for the report.
    pub entries: Vec<SettleEntry>,
    /// Simulated settling time, both settles together (seconds).
    pub time_s: f64,
    /// Whether every object came to rest before `settle_max_s`, in both settles.
    pub rested: bool,
}

impl SettleResult {
    /// The settled starts and targets, for [`tandem_robot::problem::PlanningProblem::try_set_settled`].
    pub fn settled_poses(&self) -> SettledPoses {
        SettledPoses { starts: self.start_poses.clone(), targets: self.poses.clone() }
    }
}

fn body_pose(data: &MjData<&MjModel>, body: usize) -> Pose {
    let p = data.xpos()[body];
    let q = data.xquat()[body];
    Pose::new(
        glam::DVec3::from_array(p),
        glam::DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize(),
    )
}

/// Settles `scene` twice under gravity and contact (no robot), each time until every object is
/// at rest (or `settle_max_s` has passed): from its authored poses (the planner's targets) and
/// from its start poses (where the plan picks the parts up).
pub fn try_settle(scene: &SimScene, opts: &SimOptions) -> Result<SettleResult, SimError> {
    let targets = settle_from(scene, InitialPoses::Authored, opts)?;
    let starts = settle_from(scene, InitialPoses::Start, opts)?;
    let entries = scene
        .objects
        .iter()
        .zip(targets.poses.iter().zip(&starts.poses))
        .map(|(o, (t, s))| SettleEntry {
            name: o.name.clone(),
            displacement_mm: (t.translation - o.authored_pose.translation).length() * 1e3,
            start_displacement_mm: (s.translation - o.start_pose.translation).length() * 1e3,
        })
        .collect();
    Ok(SettleResult {
        poses: targets.poses,
        start_poses: starts.poses,
        entries,
        time_s: targets.time_s + starts.time_s,
        rested: targets.rested && starts.rested,
    })
}

/// One settle's outcome.
struct Settled {
    poses: Vec<Pose>,
    time_s: f64,
    rested: bool,
}

/// Settles `scene` from `initial` until every object is at rest (or `settle_max_s` has passed).
fn settle_from(scene: &SimScene, initial: InitialPoses, opts: &SimOptions) -> Result<Settled, SimError> {
    let mopts: &ModelOptions = &opts.driver.model;
    let xml = try_to_mjcf(scene, None, initial, mopts)?;
    let model = MjModel::from_xml_string(&xml).map_err(|e| SimError::Model(e.to_string()))?;
    let mut data = MjData::new(&model);
    data.forward();
    let mut bodies = Vec::new();
    let mut dofs = Vec::new();
    for i in 0..scene.objects.len() {
        bodies.push(
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, &format!("obj{i}"))
                .ok_or_else(|| SimError::Model(format!("no body obj{i}")))?,
        );
        let j = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("obj{i}"))
            .ok_or_else(|| SimError::Model(format!("no joint obj{i}")))?;
        dofs.push(model.jnt_dofadr()[j] as usize);
    }
    let dt = mopts.timestep_s;
    let max_steps = (opts.settle_max_s / dt).ceil() as usize;
    let rest_steps = (opts.settle_rest_s / dt).ceil() as usize;
    let mut calm = 0usize;
    let mut rested = false;
    for _ in 0..max_steps {
        data.step();
        if !data.qpos().iter().all(|v| v.is_finite() && v.abs() < 1e6) {
            return Err(SimError::Diverged {
                time_s: data.time(),
            });
        }
        let qv = data.qvel();
        let fast = scene.objects.iter().zip(&dofs).any(|(o, &d)| {
            rest_speed(o.symmetry, qv.get(d..d + 6).unwrap_or(&[])) > opts.settle_rest_speed
        });
        calm = if fast { 0 } else { calm + 1 };
        if calm >= rest_steps {
            rested = true;
            break;
        }
    }
    Ok(Settled {
        poses: bodies.iter().map(|&b| body_pose(&data, b)).collect(),
        time_s: data.time(),
        rested,
    })
}

/// The speed settling compares with `settle_rest_speed`: the largest component of a free
/// body's linear velocity (world frame) and of its angular velocity (body frame, MuJoCo's
/// free-joint convention), without the turn about its own axis for a round part
/// ([`Symmetry::Axial`]) and without any turn for a sphere: the same rule as the angle error,
/// so a gear still turning slowly on its shaft (soft contacts let a stack creep at a few
/// mrad/s) is at rest.
pub fn rest_speed(symmetry: Symmetry, qvel: &[f64]) -> f64 {
    let lin = qvel.iter().take(3).fold(0.0f64, |m, v| m.max(v.abs()));
    let w = |k: usize| qvel.get(3 + k).copied().unwrap_or(0.0).abs();
    let ang = match symmetry {
        Symmetry::None => w(0).max(w(1)).max(w(2)),
        Symmetry::Axial => w(0).max(w(1)),
        Symmetry::Spherical => 0.0,
    };
    lin.max(ang)
}

/// Angle of the rotation between two orientations (radians).
pub fn angle_between_rad(a: &glam::DQuat, b: &glam::DQuat) -> f64 {
    let d = (a.conjugate() * *b).normalize();
    2.0 * d.w.abs().clamp(0.0, 1.0).acos()
}

/// Executes `plan` in `scene` (objects at their start poses, the arm at the plan's home) and
/// reports each object's final error against its target (the plan's final pose, or the start
/// pose for objects the plan does not move), robot collisions and success. `settled` (from
/// [`try_settle`]) goes into the report's `settle` list.
pub fn try_simulate(
    scene: &SimScene,
    robot: &RobotModel,
    plan: &Plan,
    settled: Option<&SettleResult>,
    opts: &SimOptions,
) -> Result<SimReport, SimError> {
    try_simulate_observed(scene, robot, plan, settled, opts, &mut |_, _| {})
}

/// [`try_simulate`], calling `observe` with every streamed joint state (at
/// `opts.driver.state_rate_hz` in simulated time) and the object poses (scene order) at the
/// same instant.
pub fn try_simulate_observed(
    scene: &SimScene,
    robot: &RobotModel,
    plan: &Plan,
    settled: Option<&SettleResult>,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&JointState, &[Pose]),
) -> Result<SimReport, SimError> {
    try_simulate_profiled(scene, robot, plan, settled, opts, observe).map(|(r, _)| r)
}

/// [`try_simulate_observed`], also returning the driver after the run, for its
/// [`SimDriver::stats`] (and, with the `bench` feature, `SimDriver::mujoco_timers`).
pub fn try_simulate_profiled(
    scene: &SimScene,
    robot: &RobotModel,
    plan: &Plan,
    settled: Option<&SettleResult>,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&JointState, &[Pose]),
) -> Result<(SimReport, SimDriver), SimError> {
    for op in &plan.object_poses {
        if scene.object_index(&op.object).is_none() {
            return Err(SimError::InvalidPlan(format!(
                "the plan places {:?}, which is not in the scene",
                op.object
            )));
        }
    }
    let targets = planned_targets(scene, plan);
    let planned = targets.clone();
    let targets = if opts.rest_targets {
        rested_targets(scene, &targets, opts)?
    } else {
        targets
    };
    let grasps = planned_grasps(scene, robot, plan)?;
    let mut driver = SimDriver::try_new(scene, robot, &plan.home_rad, &grasps, &opts.driver)?;
    let tap = driver.tap_object_poses();
    let wall = Instant::now();
    driver.hold(opts.preroll_s)?;
    let t0 = driver.time_s();
    execute_plan(&mut driver, plan, &mut |state| {
        if let Ok(poses) = tap.lock() {
            observe(state, &poses);
        }
    })?;
    driver.expect_contact_with(&[]);
    driver.hold(opts.postroll_s)?;
    let sim_time_s = driver.time_s() - t0;
    let wall_s = wall.elapsed().as_secs_f64();
    let finals = driver.object_poses();
    let objects: Vec<ObjectError> = scene
        .objects
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let (f, t, p) = (&finals[i], &targets[i], &planned[i]);
            ObjectError {
                name: o.name.clone(),
                position_error_mm: (f.translation - t.translation).length() * 1e3,
                angle_error_deg: o
                    .symmetry
                    .angle_error_rad(&f.rotation, &t.rotation)
                    .to_degrees(),
                target_rest_shift_mm: (t.translation - p.translation).length() * 1e3,
                target_rest_shift_deg: o
                    .symmetry
                    .angle_error_rad(&t.rotation, &p.rotation)
                    .to_degrees(),
            }
        })
        .collect();
    let (robot_collisions, listed) = driver.collisions();
    let (unintended_contacts, unintended) = driver.unintended_contacts();
    let success = robot_collisions == 0
        && unintended_contacts == 0
        && objects.iter().all(|e| {
            e.position_error_mm <= opts.position_tolerance_m * 1e3
                && e.angle_error_deg <= opts.angle_tolerance_rad.to_degrees()
        });
    let report = SimReport {
        settle: settled.map(|s| s.entries.clone()).unwrap_or_default(),
        objects,
        robot_collisions,
        collisions: listed.to_vec(),
        grasp_mode: driver.grasp_mode(),
        grasps: driver.grasp_entries().to_vec(),
        unintended_contacts,
        unintended_contact_list: unintended.to_vec(),
        success,
        sim_time_s,
        real_time_factor: if wall_s > 0.0 {
            sim_time_s / wall_s
        } else {
            0.0
        },
    };
    Ok((report, driver))
}

/// Each object's target: the plan's final pose, or its start pose where the plan does not
/// move it.
pub fn planned_targets(scene: &SimScene, plan: &Plan) -> Vec<Pose> {
    scene
        .objects
        .iter()
        .map(|o| {
            plan.object_poses
                .iter()
                .find(|p| p.object == o.name)
                .map_or(o.start_pose, |p| p.pose)
        })
        .collect()
}

/// The planned arrangement at rest: every object at its target ([`planned_targets`]),
/// settled as [`try_settle`] settles authored poses (no robot). What execution is measured
/// against with [`SimOptions::rest_targets`].
pub fn rested_targets(
    scene: &SimScene,
    targets: &[Pose],
    opts: &SimOptions,
) -> Result<Vec<Pose>, SimError> {
    let mut at_targets = scene.clone();
    for (o, t) in at_targets.objects.iter_mut().zip(targets) {
        o.authored_pose = *t;
    }
    Ok(settle_from(&at_targets, InitialPoses::Authored, opts)?.poses)
}

/// Pose of each object in the TCP frame while the plan carries it: the TCP at the end of the
/// object's transit (planner FK) against the object's start pose.
pub fn planned_grasps(
    scene: &SimScene,
    robot: &RobotModel,
    plan: &Plan,
) -> Result<Vec<Option<Pose>>, SimError> {
    let kin = Kinematics::try_new(robot).map_err(|e| SimError::Model(format!("robot: {e}")))?;
    let mut out = vec![None; scene.objects.len()];
    for seg in plan
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Transit)
    {
        let i = scene.object_index(&seg.object).ok_or_else(|| {
            SimError::InvalidPlan(format!(
                "the plan handles {:?}, which is not in the scene",
                seg.object
            ))
        })?;
        let q = seg.trajectory.waypoints.last().ok_or_else(|| {
            SimError::InvalidPlan(format!("the transit to {:?} is empty", seg.object))
        })?;
        let tcp = scene.robot_base.mul_pose(&kin.fk_tcp_pose(q));
        out[i] = Some(tcp.inverse().mul_pose(&scene.objects[i].start_pose));
    }
    Ok(out)
}
