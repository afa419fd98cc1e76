//! The robot-driver interface and the simulator's implementation of it.
#![allow(clippy::needless_range_loop)] // index loops over the parallel joint arrays read more clearly here
//!
//! A [`RobotDriver`] takes a timed joint trajectory, streams joint states while it runs it, and
//! opens and closes the gripper. [`execute_plan`] runs a planner `Plan` through any driver; the
//! simulator's [`SimDriver`] is one implementation, a UR5 driver (RTDE) can be another.

use std::collections::{BTreeMap, BTreeSet};

use glam::{DQuat, DVec3};
use mujoco_rs::prelude::*;
use tandem_robot::trajectory::Trajectory;
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::{Joints, RobotModel, DOF};
use tandem_journal::Pose;

use crate::mjcf::{
    finger_capsules, finger_joint_name, finger_reach_m, fits_fingers, try_to_mjcf, GraspMode,
    InitialPoses, ModelOptions, FINGER_CLEARANCE_M, GRIPPER_ACTUATOR,
};
use tandem_robot::report::{GraspEntry, RobotCollision, UnintendedContact, MAX_LISTED_COLLISIONS};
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
    /// Opens the gripper for `object` (wide enough to pass around it) before the transit to
    /// it. The default does nothing (a gripper that is always open).
    fn prepare_grasp(&mut self, _object: &str) -> Result<(), Self::Error> {
        Ok(())
    }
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
        if seg.kind == SegmentKind::Transit {
            driver.prepare_grasp(&seg.object)?;
        }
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
    /// The fingers count as settled (closed on a part, or open) once both are slower than
    /// this (metres per second)...
    pub finger_settle_speed_m_per_s: f64,
    /// ...for this long (seconds).
    pub finger_settle_s: f64,
    /// Longest a close or an open may take (seconds) before it is a gripper error.
    pub finger_settle_max_s: f64,
    /// Largest drift of a carried part against the tool (metres) before it counts as slipped
    /// out (a gripper error).
    pub slip_limit_m: f64,
    /// Largest turn of a carried part against the tool (radians) before it counts as slipped.
    pub slip_limit_rad: f64,
}

impl Default for SimDriverOptions {
    fn default() -> Self {
        Self {
            model: ModelOptions::default(),
            dwell_s: 0.25,
            state_rate_hz: 60.0,
            grasp_reach_m: 0.02,
            collision_depth_m: 1e-4,
            finger_settle_speed_m_per_s: 1e-3,
            finger_settle_s: 0.03,
            finger_settle_max_s: 2.0,
            slip_limit_m: 0.005,
            slip_limit_rad: 5f64.to_radians(),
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

/// One robot geom the collision monitor watches.
#[derive(Debug, Clone)]
struct RobotGeom {
    id: usize,
    name: String,
    /// Checked against the table (`environment` in the robot description).
    environment: bool,
    /// A tool geom (for the grasp's reach check).
    tool: bool,
    /// A finger: it may touch the handled part and the surfaces that part touches.
    finger: bool,
}

/// Stiffness of the pull that keeps the two fingers at the same opening (newtons per metre).
const FINGER_CENTRING_N_PER_M: f64 = 20_000.0;

/// The finger joints and actuator of [`GraspMode::Fingers`].
#[derive(Debug, Clone, Copy)]
struct FingerIds {
    qpos: [usize; 2],
    dof: [usize; 2],
    geom: [usize; 2],
    actuator: [usize; 2],
    /// Half the largest opening (metres).
    half_open_m: f64,
    /// Half the opening of the planner's fixed finger capsules (inner faces; metres).
    half_planned_m: f64,
}

/// An unintended contact in progress.
#[derive(Debug, Clone, Copy)]
struct OpenContact {
    /// Its entry in the listed contacts, if it was listed.
    listed: Option<usize>,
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
    robot_geoms: Vec<RobotGeom>,
    other_geoms: Vec<(usize, Owner)>,
    /// Per MuJoCo geom id: its index in `robot_geoms`, or in `other_geoms`.
    geom_role: Vec<GeomRole>,
    grasped: Option<usize>,
    symmetry: Vec<crate::scene::Symmetry>,
    has_weld: Vec<bool>,
    /// Per object: its reach from the tool axis along ±y at its grasp, where the fingers hold it.
    finger_reach: Vec<Option<(f64, f64)>>,
    fingers: Option<FingerIds>,
    /// The fingers' target half opening (metres) and force limit (newtons).
    finger_target: (f64, f64),
    /// The half opening to take halfway through the current transit.
    pending_opening: Option<f64>,
    /// Per object: the squeeze the fingers hold it with (newtons).
    grip_force_n: Vec<f64>,
    /// The carried part and its pose in the TCP frame when the fingers closed.
    carried: Option<(usize, Pose)>,
    grasp_entries: Vec<GraspEntry>,
    open_contacts: BTreeMap<(usize, usize), OpenContact>,
    unintended_count: usize,
    unintended: Vec<UnintendedContact>,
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

/// The finger joints, geoms and actuator of the model.
fn finger_ids(model: &MjModel, robot: &RobotModel) -> Result<FingerIds, SimError> {
    let (l, r) = finger_capsules(robot)
        .ok_or_else(|| SimError::Model("the tool has no two finger capsules".into()))?;
    let mut qpos = [0; 2];
    let mut dof = [0; 2];
    let mut geom = [0; 2];
    for (k, c) in [l, r].iter().enumerate() {
        let j = id_of(model, MjtObjBase::mjOBJ_JOINT, &finger_joint_name(&c.name))?;
        qpos[k] = model.jnt_qposadr()[j] as usize;
        dof[k] = model.jnt_dofadr()[j] as usize;
        geom[k] = id_of(model, MjtObjBase::mjOBJ_GEOM, &format!("ur5_{}", c.name))?;
    }
    Ok(FingerIds {
        qpos,
        dof,
        geom,
        actuator: [
            id_of(model, MjtObjBase::mjOBJ_ACTUATOR, &format!("{GRIPPER_ACTUATOR}_left"))?,
            id_of(model, MjtObjBase::mjOBJ_ACTUATOR, &format!("{GRIPPER_ACTUATOR}_right"))?,
        ],
        half_open_m: robot.tool.max_opening_m / 2.0,
        half_planned_m: (l.a().y - l.radius_m).max(0.0),
    })
}

/// Per object: its reach from the tool axis along the tool's ±y where the fingers hold it
/// (`None`: never grasped, the weld model, or too wide), and the report's grasp entries.
fn grasp_plan(
    scene: &SimScene,
    robot: &RobotModel,
    grasps: &[Option<Pose>],
    mode: GraspMode,
) -> (Vec<Option<(f64, f64)>>, Vec<GraspEntry>) {
    let mut reach = vec![None; scene.objects.len()];
    let mut entries = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let Some(Some(g)) = grasps.get(i) else {
            continue;
        };
        let (a, b) = finger_reach_m(&o.parts, g);
        let fits = fits_fingers(&o.parts, g, robot);
        let held_by = if mode == GraspMode::Fingers && fits {
            reach[i] = Some((a, b));
            GraspMode::Fingers
        } else {
            GraspMode::Weld
        };
        let note = if mode == GraspMode::Fingers && !fits {
            format!(
                "{:.1} mm across the planned finger axis (farther side {:.1} mm from the tool axis): the gripper opens {:.1} mm",
                (a + b) * 1e3,
                a.max(b) * 1e3,
                robot.tool.max_opening_m * 1e3
            )
        } else {
            String::new()
        };
        entries.push(GraspEntry {
            name: o.name.clone(),
            held_by,
            width_mm: (a + b) * 1e3,
            closed_mm: None,
            note,
        });
    }
    (reach, entries)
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
            let tool = robot.tool.capsules.iter().any(|t| t.name == c.name);
            robot_geoms.push(RobotGeom {
                id: g,
                name: c.name.clone(),
                environment: c.environment,
                tool,
                finger: c.finger,
            });
        }
        let fingers = if opts.model.grasp == GraspMode::Fingers {
            Some(finger_ids(&model, robot)?)
        } else {
            None
        };
        let (finger_reach, grasp_entries) = grasp_plan(scene, robot, grasps, opts.model.grasp);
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
            if let Some(x) = geom_role.get_mut(r.id) {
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
        if let Some(f) = &fingers {
            for k in 0..2 {
                data.qpos_mut()[f.qpos[k]] = f.half_planned_m;
            }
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
            symmetry: scene.objects.iter().map(|o| o.symmetry).collect(),
            has_weld: (0..scene.objects.len())
                .map(|i| grasps.get(i).is_some_and(|g| g.is_some()))
                .collect(),
            finger_reach,
            fingers,
            finger_target: (
                fingers.map_or(0.0, |f| f.half_planned_m),
                opts.model.fingers.grip_force_n,
            ),
            pending_opening: None,
            grip_force_n: scene
                .objects
                .iter()
                .map(|o| {
                    let f = &opts.model.fingers;
                    (f.grip_weight_factor * o.mass_kg * 9.81)
                        .clamp(f.grip_force_min_n, f.grip_force_n.max(f.grip_force_min_n))
                })
                .collect(),
            carried: None,
            grasp_entries,
            open_contacts: BTreeMap::new(),
            unintended_count: 0,
            unintended: Vec::new(),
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

    /// The finger drive's force: the position loop to the target within the force limit.
    fn drive_fingers(&mut self) {
        let Some(f) = self.fingers else {
            return;
        };
        let (target, limit) = self.finger_target;
        let kp = self.opts.model.fingers.kp_n_per_m;
        let q = [self.data.qpos()[f.qpos[0]], self.data.qpos()[f.qpos[1]]];
        for k in 0..2 {
            // The position loop, and a weak pull towards the other finger's opening that keeps
            // the pair centred on the tool axis (a parallel gripper's linkage).
            let centre = FINGER_CENTRING_N_PER_M * (q[1 - k] - q[k]);
            let force = (kp * (target - q[k]) + centre).clamp(-limit, limit);
            self.data.ctrl_mut()[f.actuator[k]] = force;
        }
    }

    /// One physics step, then the collision check.
    fn step(&mut self) -> Result<(), SimError> {
        self.drive_fingers();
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
        self.check_slip()
    }

    /// A part carried by the fingers must stay where they closed on it (within the slip
    /// limits) in the TCP frame while nothing but the fingers touches it; while it touches
    /// something else (it is being set down, and pressing it onto a surface may push it up in
    /// the fingers) the reference moves with it.
    fn check_slip(&mut self) -> Result<(), SimError> {
        let Some((i, held)) = self.carried else {
            return Ok(());
        };
        let now = self.tcp_pose().inverse().mul_pose(&self.object_pose(i));
        if self.touches_non_robot(i) {
            self.carried = Some((i, now));
            return Ok(());
        }
        let drift = (now.translation - held.translation).length();
        // Under the part's symmetry: a shaft turning about its own axis in the fingers has
        // not slipped out.
        let turn = self.symmetry[i].angle_error_rad(&now.rotation, &held.rotation);
        if drift > self.opts.slip_limit_m || turn > self.opts.slip_limit_rad {
            return Err(SimError::Gripper(format!(
                "{:?} slipped in the fingers at t = {:.3} s: {:.1} mm and {:.1} deg from where they closed on it (limits {:.1} mm, {:.1} deg)",
                self.names[i],
                self.data.time(),
                drift * 1e3,
                turn.to_degrees(),
                self.opts.slip_limit_m * 1e3,
                self.opts.slip_limit_rad.to_degrees()
            )));
        }
        Ok(())
    }

    /// Robot collisions from MuJoCo's own contact list (`mjData.contact`, filled by the step's
    /// collision detection; whether robot contacts push: `ModelOptions::robot_contact_forces`):
    /// a pair (robot capsule, other geom) deeper than `collision_depth_m` with anything but a
    /// handled object counts once per onset.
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
            let env = self.robot_geoms[ri].environment;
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
                    robot_part: self.robot_geoms[ri].name.clone(),
                    other,
                    time_s: self.data.time(),
                    depth_mm: depth * 1e3,
                });
            }
        }
        self.touching = now;
        self.check_unintended();
    }

    /// Whether object `o` is handled now (carried, or the hint's objects).
    fn is_handled(&self, o: usize) -> bool {
        self.grasped == Some(o) || self.handled.contains(&o)
    }

    /// Unintended contacts from MuJoCo's contact list: an arm or tool geom touching anything
    /// (but a capsule that sits on the mounting surface by design, against the table), a
    /// finger touching anything but a handled part and what a handled part touches now (the
    /// surfaces it is set on). Each pair counts once per onset; its end and deepest
    /// penetration are kept.
    fn check_unintended(&mut self) {
        let owner = |g: i32| -> Option<GeomRole> {
            usize::try_from(g).ok().and_then(|g| self.geom_role.get(g).copied())
        };
        // What the handled parts touch: the surfaces the fingers may touch too.
        let mut surfaces: BTreeSet<usize> = BTreeSet::new();
        for c in self.data.contact() {
            if let (Some(GeomRole::Other(a)), Some(GeomRole::Other(b))) = (owner(c.geom1), owner(c.geom2)) {
                for (x, y) in [(a, b), (b, a)] {
                    if let Owner::Object(o) = self.other_geoms[x].1 {
                        if self.is_handled(o) {
                            surfaces.insert(y);
                        }
                    }
                }
            }
        }
        let mut now: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for c in self.data.contact() {
            let (ri, oi) = match (owner(c.geom1), owner(c.geom2)) {
                (Some(GeomRole::Robot(r)), Some(GeomRole::Other(o)))
                | (Some(GeomRole::Other(o)), Some(GeomRole::Robot(r))) => (r, o),
                _ => continue,
            };
            if c.dist >= 0.0 {
                continue;
            }
            let rg = &self.robot_geoms[ri];
            let intended = match self.other_geoms[oi].1 {
                Owner::Table if !rg.environment => true,
                Owner::Object(o) if rg.finger && self.is_handled(o) => true,
                _ => rg.finger && surfaces.contains(&oi),
            };
            if !intended {
                let d = now.entry((ri, oi)).or_insert(0.0);
                *d = d.max(-c.dist);
            }
        }
        let t = self.data.time();
        self.open_contacts.retain(|k, _| now.contains_key(k));
        for (&(ri, oi), &depth) in &now {
            let open = match self.open_contacts.get(&(ri, oi)) {
                Some(o) => *o,
                None => {
                    self.unintended_count += 1;
                    let listed = (self.unintended.len() < MAX_LISTED_COLLISIONS).then(|| {
                        self.unintended.push(UnintendedContact {
                            robot_part: self.robot_geoms[ri].name.clone(),
                            other: self.owner_name(self.other_geoms[oi].1),
                            start_s: t,
                            end_s: t,
                            max_depth_mm: 0.0,
                        });
                        self.unintended.len() - 1
                    });
                    let o = OpenContact { listed };
                    self.open_contacts.insert((ri, oi), o);
                    o
                }
            };
            if let Some(e) = open.listed.and_then(|k| self.unintended.get_mut(k)) {
                e.end_s = t;
                e.max_depth_mm = e.max_depth_mm.max(depth * 1e3);
            }
        }
    }

    fn owner_name(&self, o: Owner) -> String {
        match o {
            Owner::Table => "table".to_string(),
            Owner::Obstacle(i) => self.obstacle_names[i].clone(),
            Owner::Object(i) => self.names[i].clone(),
        }
    }

    /// Holds the current reference for `duration_s`.
    pub fn hold(&mut self, duration_s: f64) -> Result<(), SimError> {
        self.freeze_arm_reference();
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

    /// Unintended contact onsets so far and the first ones.
    pub fn unintended_contacts(&self) -> (usize, &[UnintendedContact]) {
        (self.unintended_count, &self.unintended)
    }

    /// How each grasped part is held (the report's `grasps`).
    pub fn grasp_entries(&self) -> &[GraspEntry] {
        &self.grasp_entries
    }

    /// The gripper model.
    pub fn grasp_mode(&self) -> GraspMode {
        if self.fingers.is_some() {
            GraspMode::Fingers
        } else {
            GraspMode::Weld
        }
    }

    /// The fingers' opening (distance between the pad faces, metres; `None` with the weld).
    pub fn finger_opening_m(&self) -> Option<f64> {
        let f = self.fingers?;
        let q = self.data.qpos();
        Some(q[f.qpos[0]] + q[f.qpos[1]])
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

    /// "At contact": some tool geom must be within the grasp reach of object `i`.
    fn check_reach(&mut self, i: usize) -> Result<(), SimError> {
        let reach = self.opts.grasp_reach_m;
        let tool: Vec<usize> = self
            .robot_geoms
            .iter()
            .filter(|r| r.tool)
            .map(|r| r.id)
            .collect();
        let parts = self.geoms_of(i);
        let mut best = f64::INFINITY;
        for &tg in &tool {
            for &og in &parts {
                best = best.min(self.data.geom_distance(tg, og, reach * 10.0, None));
            }
        }
        if best > reach {
            return Err(SimError::Gripper(format!(
                "{:?} is {:.1} mm from the gripper (at most {:.1} mm to grasp)",
                self.names[i],
                best * 1e3,
                reach * 1e3
            )));
        }
        Ok(())
    }

    /// The MuJoCo geoms of object `i`.
    fn geoms_of(&self, i: usize) -> Vec<usize> {
        self.other_geoms
            .iter()
            .filter(|(_, o)| *o == Owner::Object(i))
            .map(|(g, _)| *g)
            .collect()
    }

    /// Whether object `i` touches anything but the robot now.
    fn touches_non_robot(&self, i: usize) -> bool {
        let role = |g: i32| {
            usize::try_from(g)
                .ok()
                .and_then(|g| self.geom_role.get(g).copied())
                .unwrap_or(GeomRole::Untracked)
        };
        let mine = |r: GeomRole| matches!(r, GeomRole::Other(k) if self.other_geoms[k].1 == Owner::Object(i));
        self.data.contact().iter().any(|c| {
            let (a, b) = (role(c.geom1), role(c.geom2));
            (mine(a) && matches!(b, GeomRole::Other(_))) || (mine(b) && matches!(a, GeomRole::Other(_)))
        })
    }

    /// Whether both finger pads touch object `i` now.
    fn both_pads_touch(&self, f: &FingerIds, i: usize) -> bool {
        let parts = self.geoms_of(i);
        let touches = |pad: usize| {
            self.data.contact().iter().any(|c| {
                let (a, b) = (c.geom1 as usize, c.geom2 as usize);
                (a == pad && parts.contains(&b)) || (b == pad && parts.contains(&a))
            })
        };
        touches(f.geom[0]) && touches(f.geom[1])
    }

    /// Drives the fingers to `target_m` (the half opening, at most `force_n`) with the arm
    /// holding still, until
    /// both are slower than `finger_settle_speed_m_per_s` for `finger_settle_s` and, when
    /// closing on `part`, both pads touch it (or, when opening, the fingers are within 0.5 mm of
    /// the target). A close that ends on nothing, or either that takes longer than
    /// `finger_settle_max_s`, is a gripper error.
    fn settle_fingers(
        &mut self,
        target_m: f64,
        force_n: f64,
        part: Option<usize>,
    ) -> Result<(), SimError> {
        let Some(f) = self.fingers else {
            return Ok(());
        };
        self.freeze_arm_reference();
        self.finger_target = (target_m, force_n);
        let dt = self.opts.model.timestep_s;
        let calm_steps = ((self.opts.finger_settle_s / dt).ceil() as usize).max(1);
        let max_steps = (self.opts.finger_settle_max_s / dt).ceil() as usize;
        let mut calm = 0usize;
        for _ in 0..max_steps {
            self.step()?;
            let (q, v) = (self.data.qpos(), self.data.qvel());
            let slow = f
                .dof
                .iter()
                .all(|&d| v[d].abs() < self.opts.finger_settle_speed_m_per_s);
            let opening = q[f.qpos[0]];
            let done = match part {
                Some(i) => {
                    if opening < 1e-4 {
                        return Err(SimError::Gripper(format!(
                            "the fingers closed on nothing: {:?} is not between them",
                            self.names[i]
                        )));
                    }
                    self.both_pads_touch(&f, i)
                }
                None => (opening - target_m).abs() < 5e-4,
            };
            calm = if slow && done { calm + 1 } else { 0 };
            if calm >= calm_steps {
                return Ok(());
            }
        }
        let what = match part {
            Some(i) => format!("close on {:?}", self.names[i]),
            None => "open".to_string(),
        };
        Err(SimError::Gripper(format!(
            "the fingers did not {what} within {} s (opening {:.1} mm)",
            self.opts.finger_settle_max_s,
            self.finger_opening_m().unwrap_or(0.0) * 1e3
        )))
    }

    /// The fingers' half opening for coming in around part `i` (and for letting go of it): its
    /// farther side across the planned finger axis plus [`FINGER_CLEARANCE_M`]; `None` for a
    /// part the fingers do not hold.
    fn approach_half_opening_m(&self, i: usize) -> Option<f64> {
        self.finger_reach[i].map(|(a, b)| a.max(b) + FINGER_CLEARANCE_M)
    }

    /// Keeps the arm's current position reference, with no velocity feed-forward.
    fn freeze_arm_reference(&mut self) {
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
            if t >= 0.5 * t_end {
                if let Some(h) = self.pending_opening.take() {
                    self.finger_target.0 = h;
                }
            }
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
        self.check_reach(i)?;
        if self.fingers.is_some() && self.finger_reach[i].is_some() {
            self.grasped = Some(i);
            self.settle_fingers(0.0, self.grip_force_n[i], Some(i))?;
            let closed_mm = self.finger_opening_m().map(|m| m * 1e3);
            if let Some(e) = self.grasp_entries.iter_mut().find(|e| e.name == self.names[i]) {
                e.closed_mm = closed_mm;
            }
            let held = self.tcp_pose().inverse().mul_pose(&self.object_pose(i));
            self.carried = Some((i, held));
            return Ok(());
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
        let Some(i) = self.grasped else {
            return Err(SimError::Gripper("release without a grasped object".into()));
        };
        if let (Some(f), Some(_)) = (self.fingers, self.carried) {
            self.carried = None;
            // Open by the clearance, and at least as wide as the fingers came in: a part held
            // under a wider end (a screw upright, held by its shaft under its head) would
            // otherwise ride up on the retreating pads.
            let q = self.data.qpos()[f.qpos[0]];
            let came_in = self.approach_half_opening_m(i).unwrap_or(0.0);
            let force = self.opts.model.fingers.grip_force_n;
            self.settle_fingers((q + FINGER_CLEARANCE_M).max(came_in).min(f.half_open_m), force, None)?;
        } else {
            let eq = self.weld_index(i)?;
            self.data.eq_active_mut()[eq] = false;
        }
        self.grasped = None;
        self.wake_object(i);
        Ok(())
    }

    fn prepare_grasp(&mut self, object: &str) -> Result<(), SimError> {
        let i = self.object_named(object)?;
        let Some(f) = self.fingers else {
            return Ok(());
        };
        // Wide enough to pass around the part with the clearance on its farther side; a part
        // welded for its width keeps the planner's finger opening.
        let half = self.approach_half_opening_m(i).map_or(f.half_planned_m, |h| h.min(f.half_open_m));
        // Never narrower than now while the arm may still be beside the part it let go of: the
        // opening for this part is taken halfway through the transit (see send_trajectory).
        let now = self.finger_target.0;
        self.finger_target = (now.max(half), self.opts.model.fingers.grip_force_n);
        self.pending_opening = Some(half);
        Ok(())
    }

    fn expect_contact_with(&mut self, objects: &[&str]) {
        self.handled = objects
            .iter()
            .filter_map(|n| self.names.iter().position(|m| m == n))
            .collect();
    }
}
