//! The whole pipeline: placement → grasps → precedence and order → paths → timed plan.
//!
//! Grasps (`grasps`): the four default top grasps first ([`crate::grasp::default_grasp`]
//! turned about the tool axis); a part for which none works at both its start and its final
//! pose (a shaft or screw lying on its side that must stand up) gets the grasps across it of
//! [`crate::grasp::grasp_candidates`] (side and 45°
//! tilted grasps, held near one end), picked from above and turned over in the hand; the same
//! set is the fallback where the scene blocks every default grasp at planning time.
//!
//! Precedence (`precedence`): supports before what rests on them; parts another reaches into at its final
//! pose first ("insertion": the plate before the screw, the gear before the shaft); children
//! before parents, except where the gripper's clearance demands an ancestor's part before a
//! descendant's (every release of a gear would hit a standing shaft): the two groups then
//! share a visit and their parts interleave, the dropped edge is reported; "gripper_clearance"
//! edges inside a visit where they keep the order acyclic. Fingers keep the small
//! finger-to-table margin against the parts a handled part is set on or into.
//!
//! Segments (`segments`): transit, transfer per object, and the return home, each a
//! collision-free path timed into a trajectory.

#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays read more clearly here

mod context;
mod grasps;
mod precedence;
mod segments;

use serde::{Deserialize, Serialize};
use tandem_journal::fault::Fault;
use tandem_robot::plan::{ObjectPlacement, Plan, SegmentKind};
use tandem_robot::problem::{PlanningProblem, ProblemError};
use tandem_robot::{Kinematics, RobotError, RobotModel};

use crate::motion::{MotionError, RrtOptions};
use crate::order::OrderError;
use crate::placement::{try_place, PlacementError, PlacementOptions};
use context::Context;
use grasps::Grasps;

pub use precedence::rests_on;

/// Settings of the whole pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanOptions {
    /// Placement settings.
    pub placement: PlacementOptions,
    /// Path planner settings.
    pub rrt: RrtOptions,
    /// Seed of every random choice.
    pub seed: u64,
    /// Collision margin added to every robot capsule and carried part (metres).
    pub collision_margin_m: f64,
    /// Margin of the gripper fingers against the table (metres), in place of
    /// `collision_margin_m` there (clamped to it). The default grasp closes at most 1 cm below a
    /// part's top (half its height for thinner parts), and the fingertips end 3 mm above the TCP
    /// (assets/robots/ur5.toml), so with the full 1 cm margin they would always reach into the
    /// table under a part thinner than about 2 cm; 2 mm keeps a 4 mm plate graspable (fingertips
    /// 5 mm above the table) while still requiring a real gap. Against the robot, obstacles,
    /// objects and a carried part the fingers keep the full margin.
    #[serde(default = "default_finger_table_margin_m")]
    pub finger_table_margin_m: f64,
    /// Approach and retreat distance along world z above pick and place (metres).
    pub approach_m: f64,
    /// Vertical tolerance for "rests on" contact (metres).
    pub contact_tolerance_m: f64,
    /// Joints that may turn by a full revolution to reach an equivalent angle; the shoulder lift
    /// and the elbow keep their canonical (−π, π] values (a 2π turn there folds the arm through
    /// itself).
    pub wrap_joints: [bool; 6],
}

fn default_finger_table_margin_m() -> f64 {
    0.002
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            placement: PlacementOptions::default(),
            rrt: RrtOptions::default(),
            seed: 0,
            collision_margin_m: 0.01,
            finger_table_margin_m: default_finger_table_margin_m(),
            approach_m: 0.08,
            contact_tolerance_m: 0.005,
            wrap_joints: [true, false, false, true, true, true],
        }
    }
}

/// Why planning failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A test turned on the fault switch `planner-fails` (`tandem_journal::fault`).
    #[error("the fault switch TANDEM_FAULT={0} is on: planning fails on purpose")]
    FaultInjected(&'static str),
    /// Malformed input.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// Robot description problem.
    #[error("robot: {0}")]
    Robot(String),
    /// Placement failed.
    #[error(transparent)]
    Placement(#[from] PlacementError),
    /// No order exists.
    #[error(transparent)]
    Order(#[from] OrderError),
    /// An object cannot be picked or placed.
    #[error("object {object:?}: {reason}")]
    Unreachable {
        /// The object.
        object: String,
        /// Why.
        reason: String,
    },
    /// No path for a segment.
    #[error("object {object:?}, {kind:?} segment: {source}")]
    Motion {
        /// The object.
        object: String,
        /// Which segment.
        kind: SegmentKind,
        /// The cause.
        source: MotionError,
    },
}

impl From<RobotError> for PlanError {
    fn from(e: RobotError) -> Self {
        PlanError::Robot(e.to_string())
    }
}

/// Plans `problem` for the UR5 with the default options and `seed`: what tandem-planner,
/// `tandem replay` and `tandem journal foxglove` plan.
pub fn try_plan_ur5(problem: &PlanningProblem, seed: u64) -> Result<Plan, PlanError> {
    let robot = RobotModel::try_ur5()?;
    try_plan(problem, &robot, &PlanOptions { seed, ..PlanOptions::default() })
}

/// Plans `problem` for `robot`.
pub fn try_plan(
    problem: &PlanningProblem,
    robot: &RobotModel,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    if Fault::PlannerFails.is_set() {
        return Err(PlanError::FaultInjected(Fault::PlannerFails.name()));
    }
    let ix = problem.try_index()?;
    let kin = Kinematics::try_new(robot)?;
    let placement = try_place(problem, &opts.placement)?;
    let finals = &placement.object_poses;
    let cx = Context::new(problem, robot, kin, opts, finals);
    let grouped = cx.grouped(&ix);
    let grasps = Grasps::try_new(&cx, &grouped)?;
    let seq = precedence::try_sequence(&cx, &ix, &grouped, &grasps)?;
    let segments = segments::try_segments(&cx, &grasps, &seq.order)?;
    Ok(Plan {
        placements: placement.groups.clone(),
        object_poses: (0..problem.objects.len())
            .map(|o| ObjectPlacement {
                object: cx.name(o),
                pose: finals[o],
            })
            .collect(),
        placement_iterations: placement.iterations,
        placement_objective: placement.objective,
        max_violation_m: placement.max_violation_m,
        group_order: seq.group_order(problem),
        order: seq.order.iter().map(|&(o, _)| cx.name(o)).collect(),
        precedence: seq.precedence(&cx),
        dropped_precedence: seq.dropped.clone(),
        total_joint_travel_rad: segments.iter().map(|s| s.path_length_rad).sum(),
        total_duration_secs: segments.iter().map(|s| s.trajectory.duration_secs()).sum(),
        total_planning_ms: segments.iter().map(|s| s.planning_ms).sum(),
        segments,
        home_rad: cx.home,
    })
}
