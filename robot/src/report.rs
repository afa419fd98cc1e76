//! The simulator's report of a plan's execution (`report.json` under `sim`): data the
//! simulator writes and the visualisation and the CLI read, with its one summary line.

use serde::{Deserialize, Serialize};

/// How far settling moved one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettleEntry {
    /// Object name.
    pub name: String,
    /// Distance between the authored and the settled position (millimetres).
    pub displacement_mm: f64,
    /// Distance between the start and the settled start position (millimetres).
    #[serde(default)]
    pub start_displacement_mm: f64,
}

/// One object's final error against its target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectError {
    /// Object name.
    pub name: String,
    /// Distance between the final and the target position (millimetres).
    pub position_error_mm: f64,
    /// Rotation angle between the final and the target orientation (degrees).
    pub angle_error_deg: f64,
    /// How far the planned pose moved when the simulator let the planned arrangement come to
    /// rest, the target the errors above are measured against (millimetres; 0 where the
    /// targets were not rested).
    #[serde(default)]
    pub target_rest_shift_mm: f64,
    /// The same turn (degrees, under the part's symmetry).
    #[serde(default)]
    pub target_rest_shift_deg: f64,
}

/// One contact of the robot with something other than the object it handles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotCollision {
    /// The robot geom (capsule name).
    pub robot_part: String,
    /// What it touched: an object name, `table` or an obstacle name.
    pub other: String,
    /// Simulated time at the onset (seconds).
    pub time_s: f64,
    /// Deepest penetration seen at the onset (millimetres).
    pub depth_mm: f64,
}

/// How the simulated gripper held the parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspMode {
    /// A weld constraint ties the part to the tool (the model before issue 22; reports
    /// without the field were made this way).
    #[default]
    Weld,
    /// Two finger bodies close on the part and hold it by contact friction alone.
    Fingers,
}

/// How one part was held (see `docs/sim.md`, Grasp).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspEntry {
    /// Object name.
    pub name: String,
    /// What held it: `fingers`, or `weld` (the weld model, or a part wider than the gripper
    /// opens across its planned finger axis).
    pub held_by: GraspMode,
    /// The part's width across the fingers at the planned grasp (millimetres).
    pub width_mm: f64,
    /// The fingers' opening once they closed on it (millimetres; the last grasp of it; none
    /// when welded): what they hold, where `width_mm` is the whole part's (a screw held by its
    /// 5 mm shaft under its 10.4 mm head).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closed_mm: Option<f64>,
    /// Why a part was welded in the finger model (empty otherwise).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// A contact of the robot that the plan did not intend: an arm or tool geom other than a
/// finger touching anything, or a finger touching anything but the handled part and the
/// surfaces that part touches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnintendedContact {
    /// The robot geom (capsule or finger name).
    pub robot_part: String,
    /// What it touched: an object name, `table` or an obstacle name.
    pub other: String,
    /// Simulated time of the first step in contact (seconds).
    pub start_s: f64,
    /// Simulated time of the last step in contact (seconds).
    pub end_s: f64,
    /// Deepest penetration during the contact (millimetres).
    pub max_depth_mm: f64,
}

/// The simulator's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimReport {
    /// Settling: displacement of each object (empty when settling was not run).
    pub settle: Vec<SettleEntry>,
    /// Execution: each object's final error against its target.
    pub objects: Vec<ObjectError>,
    /// Number of collision onsets of the robot with anything but the handled object.
    pub robot_collisions: usize,
    /// The first collisions (at most [`MAX_LISTED_COLLISIONS`]).
    pub collisions: Vec<RobotCollision>,
    /// How the gripper held the parts (reports from before issue 22: the weld).
    #[serde(default)]
    pub grasp_mode: GraspMode,
    /// Per grasped part: what held it and its width across the fingers.
    #[serde(default)]
    pub grasps: Vec<GraspEntry>,
    /// Number of unintended robot contacts (onsets; see [`UnintendedContact`]).
    #[serde(default)]
    pub unintended_contacts: usize,
    /// The first unintended contacts (at most [`MAX_LISTED_COLLISIONS`]).
    #[serde(default)]
    pub unintended_contact_list: Vec<UnintendedContact>,
    /// Every object within the tolerances, no robot collision and no unintended contact.
    pub success: bool,
    /// Simulated seconds of execution.
    pub sim_time_s: f64,
    /// Simulated time per wall-clock time of the execution; a measurement, not part of the
    /// deterministic content (see [`SimReport::without_timing`]).
    pub real_time_factor: f64,
}

/// Collisions listed in [`SimReport::collisions`].
pub const MAX_LISTED_COLLISIONS: usize = 32;

impl SimReport {
    /// The report with the wall-clock measurement zeroed: equal for equal inputs.
    pub fn without_timing(&self) -> SimReport {
        SimReport {
            real_time_factor: 0.0,
            ..self.clone()
        }
    }
}

impl SimReport {
    /// The outcome in words: `succeeded`, or why not.
    pub fn outcome(&self) -> &'static str {
        if self.success {
            "succeeded"
        } else {
            "FAILED (objects off target or collisions)"
        }
    }

    /// The worst placement error over the objects: (position in mm, angle in degrees), each
    /// the largest of its own kind (0 for no objects).
    pub fn worst_error(&self) -> (f64, f64) {
        self.objects.iter().fold((0.0, 0.0), |(mm, deg), e| (f64::max(mm, e.position_error_mm), f64::max(deg, e.angle_error_deg)))
    }

    /// The one summary line of the report, as the recording, `tandem demo` and `tandem replay`
    /// show it: `succeeded: 12.34 s simulated, 0 robot collisions`.
    pub fn summary(&self) -> String {
        format!("{}: {:.2} s simulated, {} robot collisions", self.outcome(), self.sim_time_s, self.robot_collisions)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(success: bool) -> SimReport {
        SimReport {
            settle: Vec::new(),
            objects: Vec::new(),
            robot_collisions: 2,
            collisions: Vec::new(),
            grasp_mode: GraspMode::Fingers,
            grasps: Vec::new(),
            unintended_contacts: 0,
            unintended_contact_list: Vec::new(),
            success,
            sim_time_s: 12.345,
            real_time_factor: 80.0,
        }
    }

    #[test]
    fn the_worst_error_takes_each_kind_from_its_own_worst_object() {
        let mut r = report(true);
        assert_eq!(r.worst_error(), (0.0, 0.0));
        let e = |position_error_mm, angle_error_deg| ObjectError { name: "o".into(), position_error_mm, angle_error_deg, target_rest_shift_mm: 0.0, target_rest_shift_deg: 0.0 };
        r.objects = vec![e(1.5, 0.2), e(0.3, 4.0), e(0.9, 1.0)];
        assert_eq!(r.worst_error(), (1.5, 4.0));
    }

    #[test]
    fn the_summary_says_the_outcome_time_and_collisions() {
        assert_eq!(report(true).summary(), "succeeded: 12.35 s simulated, 2 robot collisions");
        assert_eq!(report(false).summary(), "FAILED (objects off target or collisions): 12.35 s simulated, 2 robot collisions");
    }
}
