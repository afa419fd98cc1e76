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
use crate::placement::{try_place, Fingers, PlacementCut, PlacementError, PlacementOptions};
use context::Context;
use grasps::Grasps;

pub use precedence::{rests_on, surfaces_of};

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
        /// Whether it is its final pose that cannot be reached (placement can then move it).
        at_final_pose: bool,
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
    try_plan(
        problem,
        &robot,
        &PlanOptions {
            seed,
            ..PlanOptions::default()
        },
    )
}

/// Placements after the first that [`try_plan`] tries when the motion planner finds an object
/// out of reach at its final pose.
pub const REPLACEMENTS_MAX: usize = 6;

/// How far each reachability cut moves an object's allowed region towards (or away from) the
/// robot base (metres).
pub const CUT_STEP_M: f64 = 0.03;

/// Plans `problem` for `robot`: placement, then grasps, order and paths. Where an object's
/// final pose turns out out of reach (no collision-free IK solution within the joint limits
/// for any grasp, or no free approach), placement runs again with a cut on that object (see
/// [`reachability_cut`]), up to [`REPLACEMENTS_MAX`] times; then the error names the object and
/// the cuts tried.
pub fn try_plan(
    problem: &PlanningProblem,
    robot: &RobotModel,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    if Fault::PlannerFails.is_set() {
        return Err(PlanError::FaultInjected(Fault::PlannerFails.name()));
    }
    let mut placement_opts = opts.placement.clone();
    if placement_opts.fingers.is_none() {
        placement_opts.fingers = Fingers::of_robot(robot, opts.collision_margin_m);
    }
    let mut cuts: Vec<String> = Vec::new();
    loop {
        let placement =
            try_place(problem, &placement_opts).map_err(|e| match (&e, cuts.is_empty()) {
                (PlacementError::Infeasible(why), false) => PlacementError::Infeasible(format!(
                    "{why}, after the motion planner found objects out of reach where earlier \
                 placements put them ({} reachability cuts: {})",
                    cuts.len(),
                    cuts.join("; ")
                ))
                .into(),
                _ => PlanError::from(e),
            })?;
        match try_plan_placed(problem, robot, opts, &placement) {
            Ok(mut plan) => {
                plan.reachability_cuts = cuts;
                return Ok(plan);
            }
            Err(PlanError::Unreachable {
                object,
                reason,
                at_final_pose: true,
            }) if cuts.len() < REPLACEMENTS_MAX => {
                let Some(cut) =
                    reachability_cut(problem, &placement_opts, &placement.object_poses, &object)
                else {
                    return Err(PlanError::Unreachable {
                        object,
                        reason,
                        at_final_pose: true,
                    });
                };
                let bound = if cut.reach_max_m.is_finite() {
                    format!(
                        "its centre within {:.3} m of the base axis",
                        cut.reach_max_m
                    )
                } else {
                    String::new()
                };
                let keep = if cut.base_keepout_m > 0.0 {
                    format!(
                        "its outline at least {:.3} m from the base axis",
                        cut.base_keepout_m
                    )
                } else {
                    String::new()
                };
                let both = [bound, keep]
                    .into_iter()
                    .filter(|x| !x.is_empty())
                    .collect::<Vec<_>>();
                cuts.push(format!(
                    "{:?} ({reason}): {}",
                    cut.object,
                    both.join(" and ")
                ));
                match placement_opts
                    .cuts
                    .iter_mut()
                    .find(|c| c.object == cut.object)
                {
                    Some(c) => *c = cut,
                    None => placement_opts.cuts.push(cut),
                }
            }
            Err(PlanError::Unreachable {
                object,
                reason,
                at_final_pose: true,
            }) => {
                return Err(PlanError::Unreachable {
                    object,
                    reason: if cuts.is_empty() {
                        reason
                    } else {
                        format!(
                            "{reason}, at each of {} placements (reachability cuts: {})",
                            cuts.len() + 1,
                            cuts.join("; ")
                        )
                    },
                    at_final_pose: true,
                })
            }
            Err(e) => return Err(e),
        }
    }
}

/// The cut for `object`, found out of reach at its final pose in `poses`: nearer the base than
/// the comfort radius, its outline keeps [`CUT_STEP_M`] more from the base axis; farther, its
/// centre comes [`CUT_STEP_M`] nearer. `None` where placement cannot move the object.
pub fn reachability_cut(
    problem: &PlanningProblem,
    opts: &PlacementOptions,
    poses: &[tandem_journal::Pose],
    object: &str,
) -> Option<PlacementCut> {
    let o = problem.objects.iter().position(|x| x.name == object)?;
    let base = problem.robot_base.translation.truncate();
    let f = crate::footprint::footprint(&problem.objects[o].parts, poses.get(o)?);
    let centre_m = (f.center_m - base).length();
    let outline = crate::outline::outline(&problem.objects[o].parts, &poses[o]);
    let outline_m = crate::outline::signed_distance(&outline, &[base]).distance_m;
    let old = opts.cuts.iter().find(|c| c.object == object);
    let (mut reach, mut keepout) =
        old.map_or((f64::INFINITY, 0.0), |c| (c.reach_max_m, c.base_keepout_m));
    if centre_m < opts.comfort_radius_m {
        keepout = keepout.max(outline_m + CUT_STEP_M);
    } else {
        reach = reach.min(centre_m - CUT_STEP_M);
    }
    Some(PlacementCut {
        object: object.to_string(),
        reach_max_m: reach,
        base_keepout_m: keepout,
    })
}

/// Grasps, order and paths for `problem` placed as `placement`.
fn try_plan_placed(
    problem: &PlanningProblem,
    robot: &RobotModel,
    opts: &PlanOptions,
    placement: &crate::placement::Placement,
) -> Result<Plan, PlanError> {
    let ix = problem.try_index()?;
    let kin = Kinematics::try_new(robot)?;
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
        reachability_cuts: Vec::new(),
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
