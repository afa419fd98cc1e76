//! Placement of relative groups by sequential convex programming (SCP) with Clarabel.
//!
//! Each relative group gets a planar pose (x, y, yaw) in its parent's frame; gravity fixes z and
//! tilt: a root relative group rests on the table on a stable face of its hull (`rest`: as
//! authored where it was built standing on one, else turned onto the nearest face on which it
//! and each of its parts stand); a nested one keeps its authored height in its parent. Absolute
//! groups keep their authored pose in relation to their parent. Each object covers its convex
//! outline seen from above (`crate::outline`, exact under yaw); outlines of different groups
//! whose vertical extents meet keep [`PlacementOptions::part_gap_m`] apart, and each object's
//! finger zone (where the gripper's fingers are at its grasp, with the collision margin) keeps
//! clear of the others' outlines, so the gripper's clearance is kept only on the sides a grasp
//! needs it; [`Footprints::Circles`] keeps the first release's bounding circles with a 3 cm
//! clearance all round, for comparison. Each SCP iteration solves a convex QP/SOCP in Clarabel:
//! a Gauss–Newton model of `Σ |c − start|² + λ Σ (|c − base| − r_comfort)²` (the comfort term
//! majorised by the distance to the comfort circle; the positive part of each yaw's curvature
//! added), each separation's signed distance linearised at its witness points along its normal
//! with the exact Jacobian of the points through the chain of group motions, table bounds per
//! outline vertex (hard where met, with an L1 slack where violated), reach and containment as
//! second-order cones on the linearised centres, and a box trust region. A subproblem holds only
//! the rows and cones that can become active within its trust region, and slacks only for those
//! violated where it is linearised; the merit and the final check see every constraint.
//! Accepted steps on which the model undershoots are extended along the step while the true
//! merit falls; after a step inside it, the trust region follows the motion. A start that stays
//! hopelessly infeasible is given up early ([`PLATEAU_STEPS`]). Objects the motion planner
//! found out of reach where an earlier placement put them come with cuts ([`PlacementCut`]).
//!
//! Modules: `rest` turns tilted groups onto a resting face, `model` builds the program from a
//! problem ([`try_build_model`]), `scp` solves it from a start, `guesses` makes the starts
//! ([`start_guess`]), `assembly` turns the solution into group and object poses; [`try_place`]
//! runs them in turn.

#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays read more clearly here

mod assembly;
mod guesses;
mod model;
pub mod rest;
mod scp;
#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};
use tandem_journal::Pose;
use tandem_robot::plan::GroupPlacement;
use tandem_robot::problem::{PlanningProblem, ProblemError};

use assembly::{assemble, precheck};
pub use guesses::{start_guess, START_GUESSES};
pub use model::{
    apply_chain, try_build_model, Body, Circle, Containment, MovingObject, PlacementModel, Rigid2,
    Separation,
};
use scp::solve_from;
pub use scp::{try_solve_model, PLATEAU_STEPS};

/// How far a nested part's bottom may be from the top of a part of an ancestor group (above it
/// or sunk into it) for that part to count as its support (metres).
pub const SUPPORT_TOLERANCE_M: f64 = 0.005;

/// Gap between parts of different groups that a parallel gripper needs to close on either of
/// them from any side (metres). Rule: the fingers reach 0.025 + 0.007 = 0.032 m from the tool
/// axis (assets/robots/ur5.toml), the planner inflates every robot capsule by a 0.01 m collision
/// margin, so 0.042 m around the axis must be free at the fingertips' height; a part as thin as
/// a 0.012 m peg leaves 0.042 − 0.012 = 0.030 m of that beyond its own circle.
pub const GRIPPER_CLEARANCE_M: f64 = 0.03;

/// How the placement models what each object covers on the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Footprints {
    /// The convex outline of its parts seen from above, exact under yaw; outlines of different
    /// groups keep [`PlacementOptions::part_gap_m`] apart, and the gripper's finger zone of
    /// each object keeps clear of the others' outlines.
    #[default]
    Outlines,
    /// The first release's model: the horizontal bounding circle, kept
    /// [`PlacementOptions::clearance_m`] from every other (for comparison).
    Circles,
}

/// The gripper's fingers as the placement sees them: discs in the tool frame's xy plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fingers {
    /// Finger centres in the tool (TCP) frame (metres; only x and y count).
    pub centers_m: Vec<glam::DVec3>,
    /// Disc radius: the finger's plus the collision margin (metres).
    pub radius_m: f64,
}

impl Fingers {
    /// The fingers of `robot`'s tool (its capsules marked `finger`) with `margin_m` added; none
    /// if it has no fingers.
    pub fn of_robot(robot: &tandem_robot::RobotModel, margin_m: f64) -> Option<Self> {
        let fingers: Vec<_> = robot.tool.capsules.iter().filter(|c| c.finger).collect();
        let radius_m = fingers.iter().map(|c| c.radius_m).fold(0.0, f64::max) + margin_m;
        (!fingers.is_empty()).then(|| Fingers {
            centers_m: fingers
                .iter()
                .map(|c| glam::DVec3::new(c.a_m[0], c.a_m[1], 0.0))
                .collect(),
            radius_m,
        })
    }
}

/// Tuning and tolerances of the placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementOptions {
    /// What an object covers (default: its convex outline).
    #[serde(default)]
    pub footprints: Footprints,
    /// Distance between the outlines of parts of different groups (metres).
    #[serde(default = "default_part_gap_m")]
    pub part_gap_m: f64,
    /// The gripper's fingers, kept clear of other groups' outlines at each object's grasp;
    /// none: not modelled ([`crate::plan::try_plan`] fills them in from the robot).
    #[serde(default)]
    pub fingers: Option<Fingers>,
    /// The circle model's clearance between object circles of different groups, and between a
    /// moving object and fixed circles (metres). The default is [`GRIPPER_CLEARANCE_M`].
    pub clearance_m: f64,
    /// Object centres must lie within this distance of the robot base axis (metres).
    pub reach_max_m: f64,
    /// Object circles must stay this far from the robot base axis (metres): the UR5 shoulder
    /// sweeps a cylinder of about 0.2 m radius around it at table height.
    pub base_keepout_m: f64,
    /// Preferred distance of objects from the base axis (metres).
    pub comfort_radius_m: f64,
    /// Weight of the comfort term relative to travel.
    pub comfort_weight: f64,
    /// Avoid the start footprints of all other objects (they may still be waiting there).
    pub avoid_start_footprints: bool,
    /// Cuts from the motion planner: objects it found out of reach where an earlier placement
    /// put them (see [`PlacementCut`]).
    #[serde(default)]
    pub cuts: Vec<PlacementCut>,
    /// Largest accepted constraint violation (metres).
    pub tolerance_m: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

fn default_part_gap_m() -> f64 {
    DEFAULT_PART_GAP_M
}

/// The default [`PlacementOptions::part_gap_m`]: 5 mm, what MuJoCo's settling and the
/// controller's tracking error together stay within.
pub const DEFAULT_PART_GAP_M: f64 = 0.005;

impl Default for PlacementOptions {
    fn default() -> Self {
        Self {
            footprints: Footprints::Outlines,
            part_gap_m: DEFAULT_PART_GAP_M,
            fingers: None,
            clearance_m: GRIPPER_CLEARANCE_M,
            reach_max_m: 0.7,
            base_keepout_m: 0.25,
            comfort_radius_m: 0.5,
            comfort_weight: 0.1,
            avoid_start_footprints: true,
            cuts: Vec::new(),
            tolerance_m: 1e-3,
            max_iterations: 200,
        }
    }
}

/// A cut on one object's region after the motion planner found no inverse-kinematics solution
/// (or no free approach) at its final pose: its reference centre stays within `reach_max_m` of
/// the robot base axis, and its outline `base_keepout_m` away from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementCut {
    /// The object's name.
    pub object: String,
    /// Largest distance of its centre from the base axis (metres).
    pub reach_max_m: f64,
    /// Smallest distance of its outline from the base axis (metres).
    pub base_keepout_m: f64,
}

/// Why placement failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// The problem is malformed.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The spec cannot fit; the reason names what does not fit.
    #[error("the spec cannot be placed: {0}")]
    Infeasible(String),
    /// The convex solver failed.
    #[error("convex subproblem failed: {0}")]
    Solver(String),
}

/// Result of placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// One entry per group, in input order.
    pub groups: Vec<GroupPlacement>,
    /// Final world pose per object (input order); ungrouped objects stay at their start pose.
    pub object_poses: Vec<Pose>,
    /// SCP iterations.
    pub iterations: usize,
    /// Objective at the solution (m²).
    pub objective: f64,
    /// Largest violation of any placement constraint (metres).
    pub max_violation_m: f64,
    /// Variables (x, y, yaw per relative group, in group input order).
    pub variables: Vec<f64>,
}

/// Places the relative groups of `problem`.
pub fn try_place(
    problem: &PlanningProblem,
    opts: &PlacementOptions,
) -> Result<Placement, PlacementError> {
    // Gravity first: a root relative group authored tilted is turned onto its nearest stable
    // resting face (see `rest`); everything after places the turned arrangement.
    let (rested, tilts) = rest::rest_root_groups(problem, &problem.try_index()?);
    let problem = &rested;
    let model = try_build_model(problem, opts)?;
    precheck(problem, &model, opts)?;
    // SCP is local: if it stalls infeasible from the Procrustes guess, it restarts from a
    // greedy overlap-free arrangement, then from the guess turned around the base (all
    // deterministic), and keeps the least violating result.
    let (mut v, mut viol) = (model.initial.clone(), f64::INFINITY);
    let (mut label, mut iterations) = (String::new(), 0);
    for k in 0..START_GUESSES {
        let (v2, it2) = solve_from(&model, start_guess(&model, k), opts)?;
        iterations += it2;
        let (viol2, label2) = model.max_violation(&v2);
        if viol2 < viol {
            (v, viol, label) = (v2, viol2, label2);
        }
        if viol <= opts.tolerance_m {
            break;
        }
    }
    if viol > opts.tolerance_m {
        return Err(PlacementError::Infeasible(format!(
            "no overlap-free placement within reach found after {iterations} iterations: \
             {label} is violated by {:.1} mm",
            viol * 1e3
        )));
    }
    Ok(assemble(problem, &model, v, iterations, viol, &tilts))
}
