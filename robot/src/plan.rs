//! The plan as data: what the planner writes and the simulator and the visualisation read
//! (group placements, final object poses, precedence, timed segments).

use serde::{Deserialize, Serialize};
use tandem_journal::Pose;

use crate::problem::GroupMode;
use crate::robot::Joints;
use crate::trajectory::Trajectory;

/// The pose chosen (or kept) for one group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupPlacement {
    /// Group id.
    pub group: String,
    /// Relative or absolute.
    pub mode: GroupMode,
    /// The group frame in its parent's frame (the world for a root group).
    pub pose: Pose,
    /// The group frame in the world.
    pub world_pose: Pose,
}

/// What a segment does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentKind {
    /// From the previous configuration to the object's grasp (empty gripper).
    Transit,
    /// From the grasp to the release at the final pose (carrying the object).
    Transfer,
    /// From the last release back home.
    Return,
}

/// One planned segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// Object handled (for `return`, the last one).
    pub object: String,
    /// Kind of segment.
    pub kind: SegmentKind,
    /// Wall-clock planning time (milliseconds); a statistic, not part of the plan's content.
    pub planning_ms: f64,
    /// RRT-Connect iterations (0: the straight edge was free).
    pub rrt_iterations: usize,
    /// Joint-space path length including approach and retreat (radians).
    pub path_length_rad: f64,
    /// The timed trajectory.
    pub trajectory: Trajectory,
    /// Waypoint range `[first, last]` planned in free space against the full scene (the carried
    /// object included); the edges before and after it are the straight retreat and approach
    /// (vertical, or slanted where a vertical one is blocked), which touch the handled object by
    /// design: the gripper's are checked without it, and while the object is held it is checked
    /// too, allowed to touch only what it rests on.
    pub free_space: (usize, usize),
}

/// An object's final pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectPlacement {
    /// Object name.
    pub object: String,
    /// Final world pose.
    pub pose: Pose,
}

/// A precedence edge, by name.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Precedence {
    /// Handled first.
    pub before: String,
    /// Handled later.
    pub after: String,
    /// "child_before_parent", "support", "insertion", "gripper_clearance" or "group".
    pub reason: String,
}

/// The plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Pose of each group in its parent's frame.
    pub placements: Vec<GroupPlacement>,
    /// Final object poses.
    pub object_poses: Vec<ObjectPlacement>,
    /// SCP iterations.
    pub placement_iterations: usize,
    /// Placement objective (m²).
    pub placement_objective: f64,
    /// Largest placement constraint violation (metres).
    pub max_violation_m: f64,
    /// The cuts placement was given, in order, where the motion planner found an object out of
    /// reach at its final pose and placement ran again (empty: the first placement planned).
    #[serde(default)]
    pub reachability_cuts: Vec<String>,
    /// Group ids in visiting order; a visit shared by an ancestor and a descendant (see the
    /// module documentation) is written with its ids joined by `+`, e.g. `"G1+G2"`.
    pub group_order: Vec<String>,
    /// Object names in the order the robot handles them.
    pub order: Vec<String>,
    /// Object-level precedence edges that were enforced.
    pub precedence: Vec<Precedence>,
    /// Hierarchy edges dropped because a support relation required the opposite order.
    pub dropped_precedence: Vec<Precedence>,
    /// Segments in execution order.
    pub segments: Vec<Segment>,
    /// Sum of segment path lengths (radians).
    pub total_joint_travel_rad: f64,
    /// Sum of segment durations (seconds).
    pub total_duration_secs: f64,
    /// Sum of planning times (milliseconds).
    pub total_planning_ms: f64,
    /// Start and end configuration.
    pub home_rad: Joints,
}
