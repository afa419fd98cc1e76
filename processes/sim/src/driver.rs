//! The robot-driver interface and the simulator's implementation of it.
#![allow(clippy::needless_range_loop)] // index loops over the parallel joint arrays read more clearly here
//!
//! A [`RobotDriver`] takes a timed joint trajectory, streams joint states while it runs it, and
//! opens and closes the gripper. [`execute_plan`] runs a planner `Plan` through any driver; the
//! simulator's [`SimDriver`] is one implementation, a UR5 driver (RTDE) can be another.

use std::collections::BTreeSet;

use glam::{DQuat, DVec3};
use mujoco_rs::prelude::*;
use tandem_robot::trajectory::Trajectory;
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::{Joints, RobotModel, DOF};
use tandem_journal::Pose;

use crate::mjcf::{try_to_mjcf, InitialPoses, ModelOptions};
use tandem_robot::report::{RobotCollision, MAX_LISTED_COLLISIONS};
use crate::scene::SimScene;
use crate::SimError;

/// One sample of the robot's joint state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Driver time (seconds; simulated time for the simulator).
    pub time_s: f64,
    /// Joint positions (radians).
    pub positions_rad: Joints,
    /// Joint velocities (radians per second).
    pub velocities_rad_per_s: Joints,
}

/// What a robot must do to execute a plan.
pub trait RobotDriver {
    /// The driver's error.
    type Error: std::error::Error;
    /// The current joint state.
    fn joint_state(&self) -> JointState;
    /// Follows `trajectory` (which must start at the current configuration) and returns once the
    /// robot is at rest at its last point, calling `on_state` with the joint state as it goes.
    fn send_trajectory(
        &mut self,
        trajectory: &Trajectory,
        on_state: &mut dyn FnMut(&JointState),
    ) -> Result<(), Self::Error>;
    /// Closes the gripper on `object` (the robot is at its grasp).
    fn grasp(&mut self, object: &str) -> Result<(), Self::Error>;
    /// Opens the gripper.
    fn release(&mut self) -> Result<(), Self::Error>;
    /// The objects the next motions may touch by design (the one being approached or left);
    /// a driver may relax its collision monitoring for them. The default ignores the hint.
    fn expect_contact_with(&mut self, _objects: &[&str]) {}
}

/// Runs every segment of `plan`: grasp after each transit, release after each transfer.
pub fn execute_plan<D: RobotDriver>(
    driver: &mut D,
    plan: &Plan,
    on_state: &mut dyn FnMut(&JointState),
) -> Result<(), D::Error> {
    let mut previous: Option<&str> = None;
    for seg in &plan.segments {
        let mut handled = vec![seg.object.as_str()];
        handled.extend(previous.filter(|p| *p != seg.object));
        driver.expect_contact_with(&handled);
        driver.send_trajectory(&seg.trajectory, on_state)?;
        match seg.kind {
            SegmentKind::Transit => driver.grasp(&seg.object)?,
            SegmentKind::Transfer => driver.release()?,
            SegmentKind::Return => {}
        }
        previous = Some(seg.object.as_str());
    }
    Ok(())
}

/// Settings of the simulated robot.
#[derive(Debug, Clone, PartialEq)]
pub struct SimDriverOptions {
    /// Physics of the model.
    pub model: ModelOptions,
    /// Time held at the end of each trajectory before returning (seconds).
    pub dwell_s: f64,
    /// Joint states streamed per simulated second.
    pub state_rate_hz: f64,
    /// Largest distance between the tool and an object for a grasp (metres).
    pub grasp_reach_m: f64,
    /// Penetration depth above which a robot contact counts as a collision (metres).
    pub collision_depth_m: f64,
}

impl Default for SimDriverOptions {
    fn default() -> Self {
        Self {
            model: ModelOptions::default(),
            dwell_s: 0.25,
            state_rate_hz: 60.0,
            grasp_reach_m: 0.02,
            collision_depth_m: 1e-4,
        }
    }
}

/// MuJoCo's `tree_asleep` value of a fully awake tree: −(1 + mjMINAWAKE).
const FULLY_AWAKE: i32 = -(1 + mujoco_rs::mujoco_c::mjMINAWAKE as i32);

/// What MuJoCo did per step, summed over the steps a driver took (deterministic).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    /// Physics steps.
    pub steps: u64,
    /// Contacts MuJoCo detected (`mjData.ncon`), summed over the steps.
    pub contacts: u64,
    /// Most contacts in one step.
    pub contacts_max: u32,
    /// Constraint rows (`mjData.nefc`), summed over the steps.
    pub constraint_rows: u64,
    /// Solver iterations (`mjData.solver_niter`, summed over the constraint islands), summed
    /// over the steps.
    pub solver_iterations: u64,
    /// Most solver iterations in one step.
    pub solver_iterations_max: u32,
}

impl StepStats {
    /// Mean contacts per step.
    pub fn contacts_per_step(&self) -> f64 {
        self.contacts as f64 / self.steps.max(1) as f64
    }

    /// Mean solver iterations per step.
    pub fn solver_iterations_per_step(&self) -> f64 {
        self.solver_iterations as f64 / self.steps.max(1) as f64
    }

    /// Adds what one step of `data` reports.
    pub(crate) fn record<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(
        &mut self,
        data: &MjData<M>,
    ) {
        let d = data.ffi();
        let ncon = u32::try_from(d.ncon).unwrap_or(0);
        let islands = usize::try_from(d.nisland).unwrap_or(0).max(1);
        let iters: u32 = data
            .solver_niter()
            .iter()
            .take(islands)
            .map(|&n| u32::try_from(n).unwrap_or(0))
            .sum();
        self.steps += 1;
        self.contacts += u64::from(ncon);
        self.contacts_max = self.contacts_max.max(ncon);
        self.constraint_rows += u64::try_from(d.nefc).unwrap_or(0);
        self.solver_iterations += u64::from(iters);
        self.solver_iterations_max = self.solver_iterations_max.max(iters);
    }
}

/// What a non-robot geom belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    Table,
    Obstacle(usize),
    Object(usize),
}

/// What a MuJoCo geom is to the collision monitor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GeomRole {
    Robot(usize),
    Other(usize),
    Untracked,
}

/// The simulated UR5 and scene (MuJoCo).
#[derive(Debug)]
pub struct SimDriver {
    data: MjData<Box<MjModel>>,
    names: Vec<String>,
    obstacle_names: Vec<String>,
    obj_body: Vec<usize>,
    joint_qpos: [usize; DOF],
    joint_dof: [usize; DOF],
    tcp_body: usize,
    /// Robot geoms: (geom id, capsule name, checked against the table, is a tool geom).
    robot_geoms: Vec<(usize, String, bool, bool)>,
    other_geoms: Vec<(usize, Owner)>,
    /// Per MuJoCo geom id: its index in `robot_geoms`, or in `other_geoms`.
    geom_role: Vec<GeomRole>,
    grasped: Option<usize>,
    has_weld: Vec<bool>,
    handled: Vec<usize>,
    touching: BTreeSet<(usize, usize)>,
    collision_count: usize,
    collisions: Vec<RobotCollision>,
    kp: f64,
    kv: f64,
    opts: SimDriverOptions,
    state_every_steps: usize,
    steps: u64,
    stats: StepStats,
    /// Object poses at the latest streamed joint state (see [`SimDriver::tap_object_poses`]).
    pose_tap: Option<PoseTap>,
}

/// The object poses (scene order) at the time of the latest joint state the driver streamed,
/// shared with whoever watches the run (the sim process publishes them with the joint state).
pub type PoseTap = std::sync::Arc<std::sync::Mutex<Vec<Pose>>>;

fn id_of(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, SimError> {
    model
        .name_to_id(kind, name)
        .ok_or_else(|| SimError::Model(format!("the model has no {kind:?} named {name}")))
}

impl SimDriver {
    /// Builds the model of `scene` with `robot`, objects at their start poses, the arm at `q0`.
    ///
    /// `grasps[i]` is the pose of object `i` in the TCP frame while it is held (the planned
    /// grasp, inverted); an object without one cannot be grasped.
    pub fn try_new(
        scene: &SimScene,
        robot: &RobotModel,
        q0: &Joints,
        grasps: &[Option<Pose>],
        opts: &SimDriverOptions,
    ) -> Result<Self, SimError> {
        let xml = try_to_mjcf(
            scene,
            Some((robot, grasps)),
            InitialPoses::Start,
            &opts.model,
        )?;
        let model = MjModel::from_xml_string(&xml).map_err(|e| SimError::Model(e.to_string()))?;
        let model = Box::new(model);
        let mut joint_qpos = [0; DOF];
        let mut joint_dof = [0; DOF];
        for (i, j) in robot.joints.iter().enumerate() {
            let jid = id_of(&model, MjtObjBase::mjOBJ_JOINT, &format!("ur5_{}", j.name))?;
            joint_qpos[i] = model.jnt_qposadr()[jid] as usize;
            joint_dof[i] = model.jnt_dofadr()[jid] as usize;
        }
        let mut obj_body = Vec::new();
        for i in 0..scene.objects.len() {
            obj_body.push(id_of(&model, MjtObjBase::mjOBJ_BODY, &format!("obj{i}"))?);
        }
        let tcp_body = id_of(&model, MjtObjBase::mjOBJ_BODY, "ur5_tcp")?;
        let mut robot_geoms = Vec::new();
        for c in robot.all_capsules() {
            let g = id_of(&model, MjtObjBase::mjOBJ_GEOM, &format!("ur5_{}", c.name))?;
            let is_tool = robot.tool.capsules.iter().any(|t| t.name == c.name);
            robot_geoms.push((g, c.name.clone(), c.environment, is_tool));
        }
        let mut other_geoms = vec![(
            id_of(&model, MjtObjBase::mjOBJ_GEOM, "table")?,
            Owner::Table,
        )];
        for (i, ob) in scene.obstacles.iter().enumerate() {
            for k in 0..ob.parts.len() {
                let g = id_of(&model, MjtObjBase::mjOBJ_GEOM, &format!("obstacle{i}_{k}"))?;
                other_geoms.push((g, Owner::Obstacle(i)));
            }
        }
        for (i, o) in scene.objects.iter().enumerate() {
            for k in 0..o.parts.len() {
                let g = id_of(&model, MjtObjBase::mjOBJ_GEOM, &format!("obj{i}_{k}"))?;
                other_geoms.push((g, Owner::Object(i)));
            }
        }
        let mut geom_role = vec![GeomRole::Untracked; model.ffi().ngeom.max(0) as usize];
        for (k, r) in robot_geoms.iter().enumerate() {
            if let Some(x) = geom_role.get_mut(r.0) {
                *x = GeomRole::Robot(k);
            }
        }
        for (k, o) in other_geoms.iter().enumerate() {
            if let Some(x) = geom_role.get_mut(o.0) {
                *x = GeomRole::Other(k);
            }
        }
        let dt = opts.model.timestep_s;
        let mut data = MjData::new(model);
        for i in 0..DOF {
            data.qpos_mut()[joint_qpos[i]] = q0[i];
        }
        data.forward();
        let mut d = SimDriver {
            data,
            names: scene.objects.iter().map(|o| o.name.clone()).collect(),
            obstacle_names: scene.obstacles.iter().map(|o| o.name.clone()).collect(),
            obj_body,
            joint_qpos,
            joint_dof,
            tcp_body,
            robot_geoms,
            other_geoms,
            geom_role,
            grasped: None,
            has_weld: (0..scene.objects.len())
                .map(|i| grasps.get(i).is_some_and(|g| g.is_some()))
                .collect(),
            handled: Vec::new(),
            touching: BTreeSet::new(),
            collision_count: 0,
            collisions: Vec::new(),
            kp: opts.model.kp_nm_per_rad,
            kv: opts.model.kv_nm_s_per_rad,
            opts: opts.clone(),
            state_every_steps: ((1.0 / (opts.state_rate_hz.max(1e-9) * dt)).round() as usize)
                .max(1),
            pose_tap: None,
            steps: 0,
            stats: StepStats::default(),
        };
        d.set_reference(q0, &[0.0; DOF]);
        Ok(d)
    }

    fn set_reference(&mut self, q: &Joints, qd: &Joints) {
        let ratio = self.kv / self.kp;
        let ctrl = self.data.ctrl_mut();
        for i in 0..DOF {
            ctrl[i] = q[i] + ratio * qd[i];
        }
    }

    /// Simulated time (seconds).
    pub fn time_s(&self) -> f64 {
        self.data.time()
    }

    /// One physics step, then the collision check.
    fn step(&mut self) -> Result<(), SimError> {
        self.data.step();
        self.steps += 1;
        self.stats.record(&self.data);
        if !self
            .data
            .qpos()
            .iter()
            .all(|v| v.is_finite() && v.abs() < 1e6)
        {
            return Err(SimError::Diverged {
                time_s: self.data.time(),
            });
        }
        self.check_collisions();
        Ok(())
    }

    /// Robot collisions from MuJoCo's own contact list (`mjData.contact`, filled by the step's
    /// collision detection; robot contacts never push, see `mjcf::ROBOT_CONTACT_GAP_M`): a pair
    /// (robot capsule, other geom) deeper than `collision_depth_m` counts once per onset.
    fn check_collisions(&mut self) {
        let mut now: BTreeSet<(usize, usize)> = BTreeSet::new();
        let mut deepest: Vec<((usize, usize), f64)> = Vec::new();
        for c in self.data.contact() {
            let role = |g: i32| {
                usize::try_from(g)
                    .ok()
                    .and_then(|g| self.geom_role.get(g).copied())
                    .unwrap_or(GeomRole::Untracked)
            };
            let (ri, oi) = match (role(c.geom1), role(c.geom2)) {
                (GeomRole::Robot(r), GeomRole::Other(o))
                | (GeomRole::Other(o), GeomRole::Robot(r)) => (r, o),
                _ => continue,
            };
            if c.dist >= -self.opts.collision_depth_m {
                continue;
            }
            let env = self.robot_geoms[ri].2;
            let skip = match self.other_geoms[oi].1 {
                Owner::Table => !env,
                Owner::Object(o) => self.grasped == Some(o) || self.handled.contains(&o),
                Owner::Obstacle(_) => false,
            };
            if skip {
                continue;
            }
            if now.insert((ri, oi)) {
                deepest.push(((ri, oi), -c.dist));
            } else if let Some(d) = deepest.iter_mut().find(|d| d.0 == (ri, oi)) {
                d.1 = d.1.max(-c.dist);
            }
        }
        for ((ri, oi), depth) in deepest {
            if self.touching.contains(&(ri, oi)) {
                continue;
            }
            self.collision_count += 1;
            if self.collisions.len() < MAX_LISTED_COLLISIONS {
                let other = match self.other_geoms[oi].1 {
                    Owner::Table => "table".to_string(),
                    Owner::Obstacle(i) => self.obstacle_names[i].clone(),
                    Owner::Object(i) => self.names[i].clone(),
                };
                self.collisions.push(RobotCollision {
                    robot_part: self.robot_geoms[ri].1.clone(),
                    other,
                    time_s: self.data.time(),
                    depth_mm: depth * 1e3,
                });
            }
        }
        self.touching = now;
    }

    /// Holds the current reference for `duration_s`.
    pub fn hold(&mut self, duration_s: f64) -> Result<(), SimError> {
        let q = self.joint_state().positions_rad;
        let q_ref: Joints = std::array::from_fn(|i| {
            let c = self.data.ctrl()[i];
            if c.is_finite() {
                c
            } else {
                q[i]
            }
        });
        self.set_reference(&q_ref, &[0.0; DOF]);
        let n = (duration_s / self.opts.model.timestep_s).round() as usize;
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// World pose of object `i`.
    pub fn object_pose(&self, i: usize) -> Pose {
        let p = self.data.xpos()[self.obj_body[i]];
        let q = self.data.xquat()[self.obj_body[i]];
        Pose::new(
            DVec3::from_array(p),
            DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize(),
        )
    }

    /// World pose of every object, in scene order.
    pub fn object_poses(&self) -> Vec<Pose> {
        (0..self.obj_body.len())
            .map(|i| self.object_pose(i))
            .collect()
    }

    /// World pose of the tool centre point.
    pub fn tcp_pose(&self) -> Pose {
        let p = self.data.xpos()[self.tcp_body];
        let q = self.data.xquat()[self.tcp_body];
        Pose::new(
            DVec3::from_array(p),
            DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize(),
        )
    }

    /// Sets the arm's joints (and zero velocity) directly and recomputes positions.
    pub fn set_joints(&mut self, q: &Joints) {
        for i in 0..DOF {
            self.data.qpos_mut()[self.joint_qpos[i]] = q[i];
            self.data.qvel_mut()[self.joint_dof[i]] = 0.0;
        }
        self.set_reference(q, &[0.0; DOF]);
        self.data.forward();
    }

    /// Collision onsets so far and the first ones.
    pub fn collisions(&self) -> (usize, &[RobotCollision]) {
        (self.collision_count, &self.collisions)
    }

    /// From now on, writes the object poses into the returned tap just before each streamed
    /// joint state, so that a watcher of the run sees both at the same simulated time.
    pub fn tap_object_poses(&mut self) -> PoseTap {
        let tap: PoseTap = std::sync::Arc::new(std::sync::Mutex::new(self.object_poses()));
        self.pose_tap = Some(tap.clone());
        tap
    }

    /// Physics steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// MuJoCo's data (read-only), for diagnostics.
    pub fn mujoco_data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// Contacts and solver iterations of the steps taken.
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    /// MuJoCo's own timers for the steps taken (`mjData.timer`; zero unless
    /// [`crate::profile::install_mujoco_clock`] ran first).
    #[cfg(feature = "bench")]
    pub fn mujoco_timers(&self) -> crate::profile::MujocoTimers {
        crate::profile::MujocoTimers::of(&self.data)
    }

    /// Marks object `i` fully awake (MuJoCo sleeping), as MuJoCo itself does on a
    /// perturbation. Needed at release: while welded to the never-sleeping arm the object's own
    /// sleep counter runs down (its island cannot sleep), so without this it would fall asleep
    /// at the first step after the weld opens and hang where it was let go.
    #[allow(unsafe_code)] // mujoco-rs marks writes to mjData.tree_asleep unsafe (sleep cycles).
    fn wake_object(&mut self, i: usize) {
        let Some(&body) = self.obj_body.get(i) else {
            return;
        };
        let tree = self
            .data
            .model()
            .body_treeid()
            .get(body)
            .copied()
            .unwrap_or(-1);
        let Ok(tree) = usize::try_from(tree) else {
            return;
        };
        // SAFETY: an awake tree (value < 0) is in no sleep cycle, so giving it another
        // negative value (MuJoCo's "fully awake", −(1 + mjMINAWAKE)) keeps every cycle intact;
        // a sleeping tree (value ≥ 0) is left alone. The index is in bounds (checked by get_mut).
        let asleep = unsafe { self.data.tree_asleep_mut() };
        if let Some(v) = asleep.get_mut(tree) {
            if *v < 0 {
                *v = FULLY_AWAKE;
            }
        }
    }

    fn weld_index(&self, i: usize) -> Result<usize, SimError> {
        id_of(
            self.data.model(),
            MjtObjBase::mjOBJ_EQUALITY,
            &format!("grasp{i}"),
        )
    }

    fn object_named(&self, name: &str) -> Result<usize, SimError> {
        self.names.iter().position(|n| n == name).ok_or_else(|| {
            SimError::InvalidPlan(format!(
                "the plan handles {name:?}, which is not in the scene"
            ))
        })
    }
}

impl RobotDriver for SimDriver {
    type Error = SimError;

    fn joint_state(&self) -> JointState {
        let (qp, qv) = (self.data.qpos(), self.data.qvel());
        JointState {
            time_s: self.data.time(),
            positions_rad: std::array::from_fn(|i| qp[self.joint_qpos[i]]),
            velocities_rad_per_s: std::array::from_fn(|i| qv[self.joint_dof[i]]),
        }
    }

    fn send_trajectory(
        &mut self,
        trajectory: &Trajectory,
        on_state: &mut dyn FnMut(&JointState),
    ) -> Result<(), SimError> {
        let dt = self.opts.model.timestep_s;
        let t_end = trajectory.duration_secs();
        if !t_end.is_finite() || trajectory.waypoints.is_empty() {
            return Err(SimError::InvalidPlan(
                "a trajectory is empty or has a non-finite duration".into(),
            ));
        }
        let n = (t_end / dt).ceil() as usize + (self.opts.dwell_s / dt).round() as usize;
        let h = 1e-4;
        for k in 1..=n {
            let t = k as f64 * dt;
            let q = trajectory.sample(t);
            let qd: Joints = if t < t_end {
                let (a, b) = (
                    trajectory.sample((t - h).max(0.0)),
                    trajectory.sample(t + h),
                );
                std::array::from_fn(|i| (b[i] - a[i]) / (t + h - (t - h).max(0.0)))
            } else {
                [0.0; DOF]
            };
            self.set_reference(&q, &qd);
            self.step()?;
            if k % self.state_every_steps == 0 {
                if let Some(tap) = &self.pose_tap {
                    let poses = self.object_poses();
                    if let Ok(mut t) = tap.lock() {
                        *t = poses;
                    }
                }
                on_state(&self.joint_state());
            }
        }
        Ok(())
    }

    fn grasp(&mut self, object: &str) -> Result<(), SimError> {
        let i = self.object_named(object)?;
        if let Some(g) = self.grasped {
            return Err(SimError::Gripper(format!(
                "already holding {:?}",
                self.names[g]
            )));
        }
        // "At contact": some tool geom must be within reach of the object.
        let reach = self.opts.grasp_reach_m;
        let tool: Vec<usize> = self
            .robot_geoms
            .iter()
            .filter(|r| r.3)
            .map(|r| r.0)
            .collect();
        let parts: Vec<usize> = self
            .other_geoms
            .iter()
            .filter(|(_, o)| *o == Owner::Object(i))
            .map(|(g, _)| *g)
            .collect();
        let mut best = f64::INFINITY;
        for &tg in &tool {
            for &og in &parts {
                best = best.min(self.data.geom_distance(tg, og, reach * 10.0, None));
            }
        }
        if best > reach {
            return Err(SimError::Gripper(format!(
                "{object:?} is {:.1} mm from the gripper (at most {:.1} mm to grasp)",
                best * 1e3,
                reach * 1e3
            )));
        }
        if !self.has_weld[i] {
            return Err(SimError::Gripper(format!(
                "no grasp of {object:?} was given to the model"
            )));
        }
        let eq = self.weld_index(i)?;
        self.data.eq_active_mut()[eq] = true;
        self.grasped = Some(i);
        Ok(())
    }

    fn release(&mut self) -> Result<(), SimError> {
        let Some(i) = self.grasped.take() else {
            return Err(SimError::Gripper("release without a grasped object".into()));
        };
        let eq = self.weld_index(i)?;
        self.data.eq_active_mut()[eq] = false;
        self.wake_object(i);
        Ok(())
    }

    fn expect_contact_with(&mut self, objects: &[&str]) {
        self.handled = objects
            .iter()
            .filter_map(|n| self.names.iter().position(|m| m == n))
            .collect();
    }
}
