//! MJCF (MuJoCo's XML) from a [`SimScene`] and, optionally, the robot description.
#![allow(clippy::needless_range_loop)] // index loops over the parallel joint arrays read more clearly here
//!
//! Names: object `i` is body `obj{i}` with free joint `obj{i}`, its parts are geoms `obj{i}_{k}`;
//! the robot's bodies are `ur5_link1..6`, `ur5_flange` and `ur5_tcp` (site `ur5_tcp`); the grasp
//! of object `i` is the weld `grasp{i}` between `ur5_tcp` and `obj{i}`, inactive at the start.

use std::fmt::Write as _;

use glam::{DAffine3, DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};
use tandem_robot::robot::CapsuleSpec;
use tandem_robot::{RobotModel, DOF};
use tandem_journal::Pose;

use crate::scene::SimScene;
use tandem_robot::shape::{Shape, ShapePart};
use crate::SimError;

/// Link masses of the UR5 (kilograms), links 1..6: Universal Robots' published dynamics
/// parameters for the CB-series UR5.
pub const UR5_LINK_MASSES_KG: [f64; DOF] = [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879];

/// Physics settings of the generated model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelOptions {
    /// Integration time step (seconds); 3 ms by default (5 ms failed the synthetic-plan
    /// execution test, 2 ms costs 1.5× the CPU: docs/benchmarks.md).
    pub timestep_s: f64,
    /// Position gain of every joint's drive (newton-metres per radian).
    pub kp_nm_per_rad: f64,
    /// Velocity gain of every joint's drive (newton-metre-seconds per radian).
    pub kv_nm_s_per_rad: f64,
    /// Reflected rotor inertia added to each joint (kilogram square metres).
    pub armature_kg_m2: f64,
    /// Iterations of MuJoCo's no-slip post-pass (0: off). It removes creep too, but one
    /// iteration costs about 6× on the gear-train scene; the tight solver tolerance below does
    /// the same there at almost no cost.
    #[serde(default = "default_noslip_iterations")]
    pub noslip_iterations: u32,
    /// Tolerance of MuJoCo's constraint solver. MuJoCo's default (1e-8) stops the solver
    /// while a stack of two gears on a shaft still rocks at ~3 mrad/s, so settling never comes
    /// to rest; 1e-12 brings it below 0.3 mrad/s for about 4% more time.
    #[serde(default = "default_solver_tolerance")]
    pub solver_tolerance: f64,
    /// Largest number of solver iterations per step.
    #[serde(default = "default_solver_iterations")]
    pub solver_iterations: u32,
    /// Contact margin of the robot's geoms (metres). MuJoCo detects a pair closer than
    /// margin + gap and lets it push only closer than margin − gap; with the margin at
    /// −[`ROBOT_CONTACT_GAP_M`] a robot contact is detected only when the surfaces
    /// interpenetrate and never pushes. With 0 (the first version) every robot capsule was
    /// paired with every object geom within 10 m and MuJoCo ran narrow-phase collision for
    /// ~300 far-apart pairs per step, listing them as excluded contacts.
    #[serde(default = "default_robot_contact_margin_m")]
    pub robot_contact_margin_m: f64,
    /// MuJoCo's sleeping (`mjENBL_SLEEP`, on by default): an object (a free body's tree)
    /// that stays slower than `sleep_tolerance` for 10 steps is frozen, skipped by collision
    /// and the solver, until an awake body touches it or an active equality (the grasp weld)
    /// ties it to one. The actuated arm never sleeps (MuJoCo's automatic policy). Robot
    /// contacts with a sleeping object are still detected (collision monitoring).
    #[serde(default = "default_sleep")]
    pub sleep: bool,
    /// Speed below which an object may fall asleep (MuJoCo's `sleep_tolerance`, metres per
    /// second: MuJoCo weighs each angular velocity by the body's length scale `dof_length`);
    /// ten times below the settling rest speed.
    #[serde(default = "default_sleep_tolerance")]
    pub sleep_tolerance: f64,
    /// How the gripper holds a part: two finger bodies closing on it (friction only, robot
    /// contacts pushing for real) or the weld of the model before issue 22 (finger capsules
    /// fixed in the tool, robot contacts detected but never pushing).
    #[serde(default)]
    pub grasp: GraspMode,
    /// Whether robot contacts push (MuJoCo's ordinary contacts, margin and gap 0): every robot
    /// geom but the weld model's fixed finger capsules, which stand inside the parts they
    /// hold and stay detected-only. Off: every robot contact is detected and never pushes
    /// (the model before issue 22).
    #[serde(default = "default_robot_contact_forces")]
    pub robot_contact_forces: bool,
    /// The fingers of [`GraspMode::Fingers`].
    #[serde(default)]
    pub fingers: FingerOptions,
    /// MuJoCo's integrator (see [`Integrator`]).
    #[serde(default)]
    pub integrator: Integrator,
}

/// MuJoCo's numerical integrator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Semi-implicit Euler (the default): the arm's PD damping is integrated explicitly (stable
    /// here: step × kv / joint inertia ≤ 1.2 < 2), so the velocities that come out of a step
    /// are the ones the constraint solver solved for.
    #[default]
    Euler,
    /// MuJoCo's `implicitfast` (the model before issue 22): damping and the actuators'
    /// velocity gains integrated implicitly. MuJoCo solves the constraints with the plain mass
    /// matrix and then changes the arm's accelerations by the implicit damping term (step × kv,
    /// 1.2 × the wrist's inertia here), which the part in the fingers does not share: a carried
    /// part slid through the pads at up to 18 mm/s (docs/sim.md, Grasp models).
    ImplicitFast,
}

impl Integrator {
    /// MuJoCo's name of the integrator.
    pub fn mujoco_name(self) -> &'static str {
        match self {
            Self::Euler => "Euler",
            Self::ImplicitFast => "implicitfast",
        }
    }
}

pub use tandem_robot::report::GraspMode;

/// The simulated parallel gripper of [`GraspMode::Fingers`] (see `docs/sim.md`, Grasp).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FingerOptions {
    /// Largest force of the finger drive (newtons). A Robotiq 2F-85 grips with 20 to 235 N.
    pub grip_force_n: f64,
    /// The squeeze on a part: this many times its weight, between [`Self::grip_force_min_n`]
    /// and [`Self::grip_force_n`]. Two pads at μ 1 then hold 2 × 20 = 40 times the weight
    /// against slipping (the arm's accelerations stay under 1 g). MuJoCo's contacts are soft
    /// in proportion to the lighter body's mass, so a fixed 40 N squeezes a 5 g screw right
    /// through the pads; 20 × its weight (1 N) sinks it 0.1 mm.
    pub grip_weight_factor: f64,
    /// Smallest squeeze (newtons).
    pub grip_force_min_n: f64,
    /// Position gain of the finger drive (newtons per metre): force = gain × (target − q),
    /// within the force limit (the squeeze, or [`Self::grip_force_n`] when opening).
    pub kp_n_per_m: f64,
    /// Damping of each finger's slide joint (newton-seconds per metre).
    pub damping_n_s_per_m: f64,
    /// Mass of each finger (kilograms), taken out of the tool's mass.
    pub mass_kg: f64,
    /// Reflected inertia of each finger's drive (kilograms, MuJoCo `armature` of the slide
    /// joint): a geared drive's. MuJoCo's contacts are soft in proportion to the lighter
    /// body's effective mass; with a bare 50 g finger squeezing a part with 35 N the pads
    /// chattered by ±3 mm and never settled.
    pub armature_kg: f64,
    /// Sliding friction of the finger pads (rubber on plastic, about 1); a contact takes the
    /// pad's parameters (the pads have the higher MuJoCo `priority`).
    pub friction: f64,
    /// Torsional friction of the pads (metres: the radius of the contact patch MuJoCo's
    /// `condim` 4 assumes), which resists a part pivoting about the finger axis.
    pub torsional_friction_m: f64,
    /// MuJoCo `solref` time constant of pad contacts (seconds, critically damped): 6 ms, the
    /// smallest MuJoCo allows at the 3 ms step (2 × the step). MuJoCo's friction holds a
    /// velocity, not a position: its reference acceleration is −b·(slip velocity), with
    /// b = 2 / time constant, and it leaves out the part of the pads' acceleration that comes
    /// from the arm's joint speeds (their centripetal and Coriolis terms), so a carried part
    /// slips at (that acceleration) / b, whatever the friction coefficient, the cone or the
    /// no-slip pass. 6 ms slips 0.6 × as fast as the 10 ms before (docs/sim.md).
    pub solref_time_s: f64,
    /// Thickness of each pad across the finger axis (metres): 4 mm. The planner models the
    /// fingers as the tool's fixed capsules, which stand inside a part wider than their
    /// 36 mm; what keeps the fingers off a neighbouring part is then the carried part's own
    /// collision margin (10 mm), so the pads' outer faces must stay within it, open by
    /// [`FINGER_CLEARANCE_M`] included (4 + 3 = 7 mm). The capsules' 14 mm pads, 5 mm open,
    /// hit parts set 10 mm beside the carried one (3 of 23 random specs).
    pub pad_thickness_m: f64,
    /// Width of each pad along the finger faces (flange x; metres): 10 mm. The capsules' 14 mm
    /// put a pad's lower corner 5.7 mm below the TCP when the tool is tilted 45° about the
    /// finger axis (the planner's grasp that stands plates-and-screw's screw up), and it stuck
    /// in the table 5.5 mm below instead of closing.
    pub pad_width_m: f64,
    /// MuJoCo `solimp` of pad contacts (d0, dwidth, width in metres): impedance 0.99 rising to
    /// 0.999 over 1 mm of penetration: a hard pad (a light part is held with less sinking).
    pub solimp: [f64; 3],
}

impl Default for FingerOptions {
    fn default() -> Self {
        Self {
            grip_force_n: 40.0,
            grip_weight_factor: 20.0,
            grip_force_min_n: 0.5,
            kp_n_per_m: 4000.0,
            damping_n_s_per_m: 40.0,
            mass_kg: 0.05,
            armature_kg: 1.0,
            friction: 1.0,
            torsional_friction_m: 0.01,
            solref_time_s: 0.006,
            pad_thickness_m: 0.004,
            pad_width_m: 0.010,
            solimp: [0.99, 0.999, 0.001],
        }
    }
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self {
            timestep_s: 0.003,
            kp_nm_per_rad: 20_000.0,
            kv_nm_s_per_rad: 400.0,
            armature_kg_m2: 1.0,
            noslip_iterations: 0,
            solver_tolerance: default_solver_tolerance(),
            solver_iterations: default_solver_iterations(),
            robot_contact_margin_m: default_robot_contact_margin_m(),
            sleep: true,
            sleep_tolerance: default_sleep_tolerance(),
            grasp: GraspMode::Weld,
            robot_contact_forces: true,
            fingers: FingerOptions::default(),
            integrator: Integrator::Euler,
        }
    }
}

impl ModelOptions {
    /// The settings before the speed work of issue 8 (docs/benchmarks.md compares both).
    pub fn issue8_baseline() -> Self {
        Self {
            robot_contact_margin_m: 0.0,
            sleep: false,
            solver_tolerance: 1e-12,
            grasp: GraspMode::Weld,
            robot_contact_forces: false,
            integrator: Integrator::ImplicitFast,
            ..Self::default()
        }
    }
}

fn default_robot_contact_margin_m() -> f64 {
    -ROBOT_CONTACT_GAP_M
}

fn default_robot_contact_forces() -> bool {
    true
}

fn default_sleep() -> bool {
    true
}

fn default_sleep_tolerance() -> f64 {
    1e-4
}

fn default_solver_tolerance() -> f64 {
    1e-12
}

fn default_solver_iterations() -> u32 {
    300
}

fn default_noslip_iterations() -> u32 {
    0
}

fn fmt_v(v: DVec3) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

/// MuJoCo quaternion order is w x y z.
fn fmt_q(q: DQuat) -> String {
    let q = q.normalize();
    format!("{} {} {} {}", q.w, q.x, q.y, q.z)
}

fn pose_attrs(p: &Pose) -> String {
    format!(
        r#"pos="{}" quat="{}""#,
        fmt_v(p.translation),
        fmt_q(p.rotation)
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes one part as a geom (and its mesh asset into `assets`).
fn write_part(
    out: &mut String,
    assets: &mut String,
    name: &str,
    part: &ShapePart,
    extra: &str,
) -> Result<(), SimError> {
    let pose = pose_attrs(&part.pose);
    let geom = match &part.shape {
        Shape::Box { half_extents_m } => {
            format!(r#"type="box" size="{}""#, fmt_v(*half_extents_m))
        }
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => format!(r#"type="cylinder" size="{radius_m} {half_height_m}""#),
        Shape::Sphere { radius_m } => format!(r#"type="sphere" size="{radius_m}""#),
        Shape::Capsule {
            radius_m,
            half_height_m,
        } => format!(r#"type="capsule" size="{radius_m} {half_height_m}""#),
        Shape::ConvexMesh { vertices_m, .. } => {
            let mut v = String::new();
            for p in vertices_m {
                write!(v, "{} ", fmt_v(*p)).map_err(fmt_err)?;
            }
            writeln!(
                assets,
                r#"    <mesh name="{name}" vertex="{}"/>"#,
                v.trim_end()
            )
            .map_err(fmt_err)?;
            format!(r#"type="mesh" mesh="{name}""#)
        }
    };
    writeln!(out, r#"      <geom name="{name}" {geom} {pose} {extra}/>"#).map_err(fmt_err)
}

fn fmt_err(_: std::fmt::Error) -> SimError {
    SimError::Model("formatting the MJCF failed".into())
}

/// DH transform of joint `i` at θ = 0 without the rotation about z: Tz(d)·Tx(a)·Rx(α).
fn dh_fixed(robot: &RobotModel, i: usize) -> DAffine3 {
    let j = &robot.joints[i];
    DAffine3 {
        matrix3: DMat3::from_rotation_x(j.alpha_rad),
        translation: DVec3::new(j.a_m, 0.0, j.d_m),
    }
}

fn capsule_geom(
    out: &mut String,
    c: &CapsuleSpec,
    to_body: &DAffine3,
    mass_kg: f64,
    (margin, gap): (f64, f64),
) -> Result<(), SimError> {
    let (a, b) = (
        to_body.transform_point3(c.a()),
        to_body.transform_point3(c.b()),
    );
    let shape = if (a - b).length() < 1e-9 {
        format!(r#"type="sphere" size="{}" pos="{}""#, c.radius_m, fmt_v(a))
    } else {
        format!(
            r#"type="capsule" size="{}" fromto="{} {}""#,
            c.radius_m,
            fmt_v(a),
            fmt_v(b)
        )
    };
    writeln!(
        out,
        r#"      <geom name="ur5_{}" {shape} mass="{mass_kg}" contype="{ROBOT_CONTYPE}" conaffinity="0" margin="{margin}" gap="{gap}" group="1"/>"#,
        xml_escape(&c.name)
    )
    .map_err(fmt_err)
}

/// Contact type bits of the robot's geoms: they meet the table, obstacles and objects (all
/// `conaffinity` 1) but not each other (`conaffinity` 0), so MuJoCo's own collision detection
/// finds every robot contact and the driver reads them from `mjData.contact`.
pub const ROBOT_CONTYPE: u32 = 1;

/// Contact gap of the robot's detected-only geoms (metres; see `robot_margin_gap`): MuJoCo
/// detects a pair closer than `margin + gap` and makes it active (pushing) only closer than
/// `margin − gap`; with the margin at minus this gap ([`ModelOptions::robot_contact_margin_m`])
/// a robot contact is detected and listed with its penetration depth exactly when the surfaces
/// interpenetrate, and never pushes anything.
pub const ROBOT_CONTACT_GAP_M: f64 = 10.0;

fn capsule_volume(c: &CapsuleSpec) -> f64 {
    let r = c.radius_m;
    std::f64::consts::PI * r * r * ((c.b() - c.a()).length() + 4.0 / 3.0 * r)
}

/// Margin and gap of a robot geom: MuJoCo's ordinary contacts (margin and gap 0), which push,
/// where [`ModelOptions::robot_contact_forces`] is on (always with the finger grasp), but for
/// the weld model's finger capsules; otherwise detected and never pushing (see
/// [`ROBOT_CONTACT_GAP_M`]).
fn robot_margin_gap(opts: &ModelOptions, finger: bool) -> (f64, f64) {
    let push = match opts.grasp {
        GraspMode::Weld => opts.robot_contact_forces && !finger,
        GraspMode::Fingers => true,
    };
    if push {
        (0.0, 0.0)
    } else {
        (opts.robot_contact_margin_m, ROBOT_CONTACT_GAP_M)
    }
}

/// Name of finger `side`'s slide joint (and body: `ur5_{capsule name}`).
pub fn finger_joint_name(capsule: &str) -> String {
    format!("ur5_{capsule}_slide")
}

/// Name stem of the finger drives (`ur5_gripper_left`, `ur5_gripper_right`).
pub const GRIPPER_ACTUATOR: &str = "ur5_gripper";

/// The tool's two finger capsules (left, +y; right, −y), if it has them.
pub fn finger_capsules(robot: &RobotModel) -> Option<(&CapsuleSpec, &CapsuleSpec)> {
    let mut f = robot.tool.capsules.iter().filter(|c| c.finger);
    let (a, b) = (f.next()?, f.next()?);
    if a.a().y > 0.0 {
        Some((a, b))
    } else {
        Some((b, a))
    }
}

/// Writes the two finger bodies into the flange body and returns (the actuator, the equality
/// coupling the right finger to the left). Each finger is a box pad
/// [`FingerOptions::pad_width_m`] wide (flange x) and [`FingerOptions::pad_thickness_m`]
/// thick (flange y), from the capsule's upper
/// end to [`FINGER_TIP_BEYOND_TCP_M`] past the TCP,
/// on a slide joint along flange ±y whose position is the pad's inner face's distance from
/// the tool axis (0 closed, half the opening at most).
fn write_fingers(
    out: &mut String,
    robot: &RobotModel,
    opts: &ModelOptions,
) -> Result<(String, String), SimError> {
    let Some((left, right)) = finger_capsules(robot) else {
        return Err(SimError::Model(
            "the finger grasp needs a tool with two finger capsules".into(),
        ));
    };
    let f = &opts.fingers;
    let half_open = robot.tool.max_opening_m / 2.0;
    if !(half_open > 0.0 && half_open.is_finite()) {
        return Err(SimError::Model(
            "the finger grasp needs a tool with a positive max_opening_m".into(),
        ));
    }
    let solref = format!("{} 1", f.solref_time_s);
    let solimp = format!("{} {} {}", f.solimp[0], f.solimp[1], f.solimp[2]);
    let half_thick = f.pad_thickness_m / 2.0;
    if !(half_thick > 0.0 && half_thick.is_finite() && f.pad_width_m > 0.0) {
        return Err(SimError::Model("the finger pads need a positive thickness and width".into()));
    }
    for (c, sign) in [(left, 1.0), (right, -1.0)] {
        let r = c.radius_m;
        let z_top = c.a().z.min(c.b().z) - r;
        let z_bottom = robot.tool.tcp_offset_m + FINGER_TIP_BEYOND_TCP_M;
        let name = xml_escape(&c.name);
        writeln!(
            out,
            r#"      <body name="ur5_{name}" gravcomp="1">
        <joint name="{}" type="slide" axis="0 {sign} 0" range="0 {half_open}" damping="{}" armature="{}"/>
        <geom name="ur5_{name}" {} mass="{}" contype="{ROBOT_CONTYPE}" conaffinity="0" condim="4" priority="1" friction="{} {} 0.0001" solref="{solref}" solimp="{solimp}" group="1"/>
      </body>"#,
            finger_joint_name(&c.name),
            f.damping_n_s_per_m,
            f.armature_kg,
            format_args!(
                r#"type="box" size="{} {half_thick} {}" pos="{} {} {}""#,
                f.pad_width_m / 2.0,
                (z_bottom - z_top) / 2.0,
                c.a().x,
                sign * half_thick,
                (z_top + z_bottom) / 2.0
            ),
            f.mass_kg,
            f.friction,
            f.torsional_friction_m,
        )
        .map_err(fmt_err)?;
    }
    // One force actuator per finger: the driver closes the position loop with the squeeze as
    // the limit (the joints' damping, implicit in MuJoCo, keeps it stable). A joint equality
    // couples the fingers as a parallel gripper's linkage does: without it, both drives
    // saturated at the squeeze leave the pair and the part free to float along the finger
    // axis, and the part walked out of the fingers as the arm moved.
    let mut actuator = String::new();
    for (c, side) in [(left, "left"), (right, "right")] {
        writeln!(
            actuator,
            r#"    <general name="{GRIPPER_ACTUATOR}_{side}" joint="{}" gaintype="fixed" gainprm="1" biastype="none" ctrlrange="{} {}"/>"#,
            finger_joint_name(&c.name),
            -f.grip_force_n,
            f.grip_force_n
        )
        .map_err(fmt_err)?;
    }
    let equality = format!(
        r#"    <joint name="ur5_fingers_coupled" joint1="{}" joint2="{}" polycoef="0 1 0 0 0" solref="0.01 1"/>
"#,
        finger_joint_name(&right.name),
        finger_joint_name(&left.name)
    );
    Ok((actuator, equality))
}

/// How far beyond the TCP the finger pads reach (metres, along the tool axis): 1 mm, 4 mm
/// farther than the planner's finger capsules (which end 3 mm short of the TCP). The planner
/// grasps a lying shaft through its axis (`tandem_planner::grasp::grasp_candidates`), so the
/// pads close below its widest section; pads ending above it squeezed it out downwards (it
/// stayed on the table). 2 mm touched the table under the fixture's plate, whose grasp puts
/// the TCP 2 mm above the table.
pub const FINGER_TIP_BEYOND_TCP_M: f64 = 0.001;

/// Writes the robot's bodies (nested, into `out`) and returns the actuator and equality
/// sections.
fn write_robot(
    out: &mut String,
    robot: &RobotModel,
    base: &Pose,
    opts: &ModelOptions,
) -> Result<(String, String), SimError> {
    robot
        .try_validate()
        .map_err(|e| SimError::Model(format!("robot: {e}")))?;

    let caps_in = |frame: usize| -> Vec<&CapsuleSpec> {
        robot.all_capsules().filter(|c| c.frame == frame).collect()
    };
    let spread = |caps: &[&CapsuleSpec], mass: f64| -> Vec<f64> {
        let total: f64 = caps.iter().map(|c| capsule_volume(c)).sum();
        caps.iter()
            .map(|c| mass * capsule_volume(c) / total)
            .collect()
    };
    writeln!(
        out,
        r#"    <body name="ur5_base" {} gravcomp="1">"#,
        pose_attrs(base)
    )
    .map_err(fmt_err)?;
    for c in caps_in(0) {
        capsule_geom(
            out,
            c,
            &DAffine3::IDENTITY,
            1.0,
            robot_margin_gap(opts, c.finger),
        )?;
    }
    let mut actuators = String::new();
    for i in 0..DOF {
        let j = &robot.joints[i];
        let parent = if i == 0 {
            DAffine3::IDENTITY
        } else {
            dh_fixed(robot, i - 1)
        };
        let rel = parent * DAffine3::from_rotation_z(j.theta_offset_rad);
        let rel = Pose::from_affine(&rel);
        writeln!(
            out,
            r#"    <body name="ur5_link{}" {} gravcomp="1">"#,
            i + 1,
            pose_attrs(&rel)
        )
        .map_err(fmt_err)?;
        writeln!(
            out,
            r#"      <joint name="ur5_{}" type="hinge" axis="0 0 1" range="{} {}" armature="{}"/>"#,
            xml_escape(&j.name),
            j.min_position_rad,
            j.max_position_rad,
            opts.armature_kg_m2
        )
        .map_err(fmt_err)?;
        // Link i carries the capsules of DH frame i (frame i = this body · Tz(d)Tx(a)Rx(α));
        // the tool's capsules (frame 6) go into the flange body below.
        let link_caps: Vec<&CapsuleSpec> =
            robot.capsules.iter().filter(|c| c.frame == i + 1).collect();
        let fixed = dh_fixed(robot, i);
        if link_caps.is_empty() {
            writeln!(
                out,
                r#"      <inertial pos="0 0 0" mass="{}" diaginertia="0.01 0.01 0.01"/>"#,
                UR5_LINK_MASSES_KG[i]
            )
            .map_err(fmt_err)?;
        } else {
            for (c, m) in link_caps
                .iter()
                .zip(spread(&link_caps, UR5_LINK_MASSES_KG[i]))
            {
                capsule_geom(out, c, &fixed, m, robot_margin_gap(opts, c.finger))?;
            }
        }
        let kp = opts.kp_nm_per_rad;
        let kv = opts.kv_nm_s_per_rad;
        // force = kp·ctrl − kp·q − kv·q̇; the driver sends ctrl = q_ref + (kv/kp)·q̇_ref, which
        // makes this a PD law with velocity feed-forward: kp(q_ref − q) + kv(q̇_ref − q̇).
        writeln!(
            actuators,
            r#"    <general name="ur5_{}" joint="ur5_{}" gaintype="fixed" gainprm="{kp}" biastype="affine" biasprm="0 {} {}"/>"#,
            xml_escape(&j.name),
            xml_escape(&j.name),
            -kp,
            -kv
        )
        .map_err(fmt_err)?;
    }
    let flange = Pose::from_affine(&dh_fixed(robot, DOF - 1));
    writeln!(
        out,
        r#"    <body name="ur5_flange" {} gravcomp="1">"#,
        pose_attrs(&flange)
    )
    .map_err(fmt_err)?;
    let fingers = opts.grasp == GraspMode::Fingers;
    // With the finger grasp the finger capsules become finger bodies (below).
    let tool_caps: Vec<&CapsuleSpec> = robot
        .tool
        .capsules
        .iter()
        .filter(|c| !(fingers && c.finger))
        .collect();
    let tool_mass = if robot.tool.mass_kg > 0.0 {
        robot.tool.mass_kg
    } else {
        0.5
    };
    let tool_mass = if fingers {
        (tool_mass - 2.0 * opts.fingers.mass_kg).max(0.1)
    } else {
        tool_mass
    };
    if tool_caps.is_empty() {
        writeln!(
            out,
            r#"      <inertial pos="0 0 0" mass="{tool_mass}" diaginertia="0.001 0.001 0.001"/>"#
        )
        .map_err(fmt_err)?;
    }
    for (c, m) in tool_caps.iter().zip(spread(&tool_caps, tool_mass)) {
        capsule_geom(out, c, &DAffine3::IDENTITY, m, robot_margin_gap(opts, c.finger))?;
    }
    let mut equality = String::new();
    if fingers {
        let (act, eq) = write_fingers(out, robot, opts)?;
        actuators.push_str(&act);
        equality.push_str(&eq);
    }
    writeln!(
        out,
        r#"    <body name="ur5_tcp" pos="0 0 {}">"#,
        robot.tool.tcp_offset_m
    )
    .map_err(fmt_err)?;
    writeln!(out, r#"      <site name="ur5_tcp" size="0.005"/>"#).map_err(fmt_err)?;
    writeln!(out, "    </body>").map_err(fmt_err)?;
    writeln!(out, "    </body>").map_err(fmt_err)?; // flange
    for _ in 0..DOF {
        writeln!(out, "    </body>").map_err(fmt_err)?;
    }
    writeln!(out, "    </body>").map_err(fmt_err)?; // base
    Ok((actuators, equality))
}

/// Which poses the objects start at in the generated model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialPoses {
    /// The authored poses (settling).
    Authored,
    /// The start poses (execution).
    Start,
}

/// Generates MJCF for `scene`, with the robot when `robot` is given: the robot and, per object,
/// its pose in the TCP frame while grasped (`None`: it is never grasped). The scene is validated.
pub fn try_to_mjcf(
    scene: &SimScene,
    robot: Option<(&RobotModel, &[Option<Pose>])>,
    initial: InitialPoses,
    opts: &ModelOptions,
) -> Result<String, SimError> {
    scene.try_validate()?;
    if !(opts.timestep_s.is_finite() && opts.timestep_s > 0.0) {
        return Err(SimError::Model(format!(
            "timestep must be positive, got {} s",
            opts.timestep_s
        )));
    }
    let mut assets = String::new();
    let mut world = String::new();
    let t = &scene.table;
    writeln!(
        world,
        r#"    <geom name="table" type="plane" pos="{} {} 0" size="{} {} 0.01" friction="{} 0.005 0.0001" condim="4" rgba="0.6 0.5 0.4 1"/>"#,
        t.center_m.x,
        t.center_m.y,
        t.half_extents_m.x,
        t.half_extents_m.y,
        t.friction
    )
    .map_err(fmt_err)?;
    for (i, ob) in scene.obstacles.iter().enumerate() {
        writeln!(
            world,
            r#"    <body name="obstacle{i}" {}>"#,
            pose_attrs(&ob.pose)
        )
        .map_err(fmt_err)?;
        for (k, p) in ob.parts.iter().enumerate() {
            write_part(&mut world, &mut assets, &format!("obstacle{i}_{k}"), p, "")?;
        }
        writeln!(world, "    </body>").map_err(fmt_err)?;
    }
    for (i, o) in scene.objects.iter().enumerate() {
        let pose = match initial {
            InitialPoses::Authored => o.authored_pose,
            InitialPoses::Start => o.start_pose,
        };
        writeln!(world, r#"    <body name="obj{i}" {}>"#, pose_attrs(&pose)).map_err(fmt_err)?;
        writeln!(world, r#"      <freejoint name="obj{i}"/>"#).map_err(fmt_err)?;
        let volume: f64 = o.parts.iter().map(|p| p.shape.volume_m3()).sum();
        for (k, p) in o.parts.iter().enumerate() {
            let mass = o.mass_kg * p.shape.volume_m3() / volume;
            let extra = format!(
                r#"mass="{mass}" friction="{} 0.005 0.0001" condim="4""#,
                o.friction
            );
            write_part(&mut world, &mut assets, &format!("obj{i}_{k}"), p, &extra)?;
        }
        writeln!(world, "    </body>").map_err(fmt_err)?;
    }
    let mut actuators = String::new();
    let mut equality = String::new();
    let mut excludes = String::new();
    if let Some((robot, grasps)) = robot {
        let (act, eq) = write_robot(&mut world, robot, &scene.robot_base, opts)?;
        actuators = act;
        equality = eq;
        for (i, g) in grasps.iter().enumerate().take(scene.objects.len()) {
            let Some(g) = g else { continue };
            if !g.is_finite() {
                return Err(SimError::InvalidPlan(format!(
                    "the grasp of object {i} is not finite"
                )));
            }
            let (t, q) = (g.translation, g.rotation.normalize());
            if opts.grasp == GraspMode::Fingers
                && !fits_fingers(&scene.objects[i].parts, g, robot)
            {
                // Welded because it is wider than the gripper opens: the fingers pass
                // through it (the planner's fingers stand inside the parts they hold).
                if let Some((l, r)) = finger_capsules(robot) {
                    for c in [l, r] {
                        writeln!(
                            excludes,
                            r#"    <exclude body1="ur5_{}" body2="obj{i}"/>"#,
                            xml_escape(&c.name)
                        )
                        .map_err(fmt_err)?;
                    }
                }
            }
            writeln!(
                equality,
                r#"    <weld name="grasp{i}" body1="ur5_tcp" body2="obj{i}" relpose="{} {} {} {} {} {} {}" active="false" solref="0.005 1"/>"#,
                t.x, t.y, t.z, q.w, q.x, q.y, q.z
            )
            .map_err(fmt_err)?;
        }
    }
    let mut xml = String::new();
    writeln!(xml, r#"<mujoco model="tandem">"#).map_err(fmt_err)?;
    writeln!(xml, r#"  <compiler angle="radian" autolimits="true"/>"#).map_err(fmt_err)?;
    writeln!(
        xml,
        r#"  <option timestep="{}" integrator="{}" noslip_iterations="{}" tolerance="{}" iterations="{}" sleep_tolerance="{}" gravity="0 0 -9.81">"#,
        opts.timestep_s,
        opts.integrator.mujoco_name(),
        opts.noslip_iterations,
        opts.solver_tolerance,
        opts.solver_iterations,
        opts.sleep_tolerance
    )
    .map_err(fmt_err)?;
    let sleep = if opts.sleep { "enable" } else { "disable" };
    writeln!(xml, r#"    <flag sleep="{sleep}"/>"#).map_err(fmt_err)?;
    writeln!(xml, "  </option>").map_err(fmt_err)?;
    writeln!(xml, r#"  <size memory="64M"/>"#).map_err(fmt_err)?;
    writeln!(xml, "  <asset>\n{assets}  </asset>").map_err(fmt_err)?;
    writeln!(xml, "  <worldbody>\n{world}  </worldbody>").map_err(fmt_err)?;
    if !actuators.is_empty() {
        writeln!(xml, "  <actuator>\n{actuators}  </actuator>").map_err(fmt_err)?;
    }
    if !equality.is_empty() {
        writeln!(xml, "  <equality>\n{equality}  </equality>").map_err(fmt_err)?;
    }
    if !excludes.is_empty() {
        writeln!(xml, "  <contact>\n{excludes}  </contact>").map_err(fmt_err)?;
    }
    writeln!(xml, "</mujoco>").map_err(fmt_err)?;
    Ok(xml)
}

pub use tandem_robot::shape::finger_reach_m;

/// Clearance the fingers open beyond the part on each side before a grasp and when they let
/// go (metres).
pub const FINGER_CLEARANCE_M: f64 = 0.003;

/// Whether the gripper opens wide enough for the part at this grasp: the fingers close
/// symmetrically about the tool axis, so the farther side plus a millimetre must be within
/// half the opening.
pub fn fits_fingers(parts: &[ShapePart], obj_in_tcp: &Pose, robot: &RobotModel) -> bool {
    let (a, b) = finger_reach_m(parts, obj_in_tcp);
    a.max(b) + 0.001 <= robot.tool.max_opening_m / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate(hx: f64, hy: f64) -> Vec<ShapePart> {
        vec![ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::new(hx, hy, 0.004) })]
    }

    #[test]
    fn a_part_fits_the_fingers_across_its_planned_finger_axis_only() {
        let robot = RobotModel::try_ur5().expect("the UR5 loads");
        assert!((robot.tool.max_opening_m - 0.085).abs() < 1e-12);
        // The tool's y (the finger axis) along the plate's y: 80 mm across.
        let along_y = Pose::IDENTITY;
        let (a, b) = finger_reach_m(&plate(0.06, 0.04), &along_y);
        assert!((a - 0.04).abs() < 1e-12 && (b - 0.04).abs() < 1e-12, "{a} {b}");
        assert!(fits_fingers(&plate(0.06, 0.04), &along_y, &robot));
        // Turned a quarter about the tool axis: 120 mm across.
        let along_x = Pose::new(DVec3::ZERO, DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2));
        let (a, b) = finger_reach_m(&plate(0.06, 0.04), &along_x);
        assert!((a - 0.06).abs() < 1e-12 && (b - 0.06).abs() < 1e-12, "{a} {b}");
        assert!(!fits_fingers(&plate(0.06, 0.04), &along_x, &robot));
        // Held 30 mm off centre: the farther side decides (the fingers close about the axis).
        let off = Pose::from_translation(DVec3::new(0.0, 0.03, 0.0));
        let (a, b) = finger_reach_m(&plate(0.06, 0.02), &off);
        assert!((a - 0.05).abs() < 1e-12 && (b + 0.01).abs() < 1e-12, "{a} {b}");
        assert!(!fits_fingers(&plate(0.06, 0.02), &off, &robot));
    }
}
