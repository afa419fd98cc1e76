//! The robot as data: DH chain, joint limits, collision capsules and tool, read from TOML
//! (`assets/robots/ur5.toml`).

use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Number of joints of the arms this planner supports (6R, UR geometry).
pub const DOF: usize = 6;

/// A joint configuration in radians.
pub type Joints = [f64; DOF];

/// Errors reading a robot description.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The file could not be read.
    #[error("cannot read robot description {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The TOML did not parse or did not match the schema.
    #[error("robot description is not valid TOML for the schema: {0}")]
    Parse(#[from] toml::de::Error),
    /// The description parsed but is inconsistent.
    #[error("robot description is invalid: {0}")]
    Invalid(String),
}

/// One revolute joint: standard DH parameters and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    /// Joint name.
    pub name: String,
    /// DH link length a (metres).
    pub a_m: f64,
    /// DH link offset d (metres).
    pub d_m: f64,
    /// DH link twist alpha (radians).
    pub alpha_rad: f64,
    /// Added to the joint variable before the DH rotation (radians).
    pub theta_offset_rad: f64,
    /// Lower position limit (radians).
    pub min_position_rad: f64,
    /// Upper position limit (radians).
    pub max_position_rad: f64,
    /// Velocity limit (rad/s).
    pub max_velocity_rad_per_s: f64,
    /// Acceleration limit (rad/s²).
    pub max_acceleration_rad_per_s2: f64,
}

/// A collision capsule fixed in one DH frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CapsuleSpec {
    /// Name, used by `self_collision_pairs`.
    pub name: String,
    /// DH frame: 0 = base, i = after joint i, 6 = flange.
    pub frame: usize,
    /// Segment start in that frame (metres).
    pub a_m: [f64; 3],
    /// Segment end in that frame (metres).
    pub b_m: [f64; 3],
    /// Radius (metres).
    pub radius_m: f64,
    /// Whether the capsule is checked against the environment (table, objects, obstacles).
    pub environment: bool,
    /// Whether the capsule is a gripper finger. Fingers close on a part just above the table,
    /// so the planner checks them against the table with its smaller finger-to-table margin
    /// (`PlanOptions::finger_table_margin_m`) instead of the full collision margin; against
    /// everything else they keep the full margin.
    #[serde(default)]
    pub finger: bool,
}

impl CapsuleSpec {
    /// Segment start as a vector.
    pub fn a(&self) -> DVec3 {
        DVec3::from_array(self.a_m)
    }
    /// Segment end as a vector.
    pub fn b(&self) -> DVec3 {
        DVec3::from_array(self.b_m)
    }
}

/// The kind of end effector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToolKind {
    /// Two-finger parallel gripper.
    ParallelGripper,
    /// Suction cup.
    Suction,
}

/// The tool on the flange.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToolSpec {
    /// Name.
    pub name: String,
    /// Gripper or suction.
    pub kind: ToolKind,
    /// Distance of the tool centre point along the flange z axis (metres).
    pub tcp_offset_m: f64,
    /// Largest finger opening (metres); 0 for suction.
    #[serde(default)]
    pub max_opening_m: f64,
    /// Mass (kilograms), for the simulator.
    #[serde(default)]
    pub mass_kg: f64,
    /// Collision capsules of the tool, in frame 6.
    pub capsules: Vec<CapsuleSpec>,
}

/// A 6R serial arm with a tool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotModel {
    /// Robot name.
    pub name: String,
    /// The six joints, base to flange.
    pub joints: Vec<JointSpec>,
    /// A collision-free configuration to start and end at.
    pub home_rad: Joints,
    /// Link capsules.
    pub capsules: Vec<CapsuleSpec>,
    /// Pairs of capsule names checked for self-collision.
    #[serde(default)]
    pub self_collision_pairs: Vec<[String; 2]>,
    /// The tool.
    pub tool: ToolSpec,
}

/// The bundled UR5 description, embedded at compile time.
pub const UR5_TOML: &str = include_str!("../../assets/robots/ur5.toml");

impl RobotModel {
    /// Parses and validates a robot description.
    pub fn try_from_toml_str(text: &str) -> Result<Self, RobotError> {
        let model: RobotModel = toml::from_str(text)?;
        model.try_validate()?;
        Ok(model)
    }

    /// Reads, parses and validates a robot description file.
    pub fn try_from_path(path: &Path) -> Result<Self, RobotError> {
        let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::try_from_toml_str(&text)
    }

    /// The bundled UR5.
    pub fn try_ur5() -> Result<Self, RobotError> {
        Self::try_from_toml_str(UR5_TOML)
    }

    /// Checks the description for consistency.
    pub fn try_validate(&self) -> Result<(), RobotError> {
        let bad = |m: String| Err(RobotError::Invalid(m));
        if self.joints.len() != DOF {
            return bad(format!(
                "expected {DOF} joints, found {}",
                self.joints.len()
            ));
        }
        for j in &self.joints {
            let nums = [
                j.a_m,
                j.d_m,
                j.alpha_rad,
                j.theta_offset_rad,
                j.min_position_rad,
                j.max_position_rad,
                j.max_velocity_rad_per_s,
                j.max_acceleration_rad_per_s2,
            ];
            if nums.iter().any(|v| !v.is_finite()) {
                return bad(format!("joint {} has a non-finite parameter", j.name));
            }
            if j.min_position_rad >= j.max_position_rad {
                return bad(format!("joint {} has min position >= max position", j.name));
            }
            if j.max_velocity_rad_per_s <= 0.0 || j.max_acceleration_rad_per_s2 <= 0.0 {
                return bad(format!(
                    "joint {} needs positive velocity and acceleration limits",
                    j.name
                ));
            }
        }
        // The closed-form IK assumes the UR geometry.
        let (j, pi2) = (&self.joints, std::f64::consts::FRAC_PI_2);
        let geometry_ok = (j[0].alpha_rad - pi2).abs() < 1e-12
            && j[1].alpha_rad.abs() < 1e-12
            && j[2].alpha_rad.abs() < 1e-12
            && (j[3].alpha_rad - pi2).abs() < 1e-12
            && (j[4].alpha_rad + pi2).abs() < 1e-12
            && j[5].alpha_rad.abs() < 1e-12
            && j[0].a_m == 0.0
            && j[3].a_m == 0.0
            && j[4].a_m == 0.0
            && j[5].a_m == 0.0
            && j[1].d_m == 0.0
            && j[2].d_m == 0.0
            && j[1].a_m != 0.0
            && j[2].a_m != 0.0
            && j[5].d_m != 0.0;
        if !geometry_ok {
            return bad(
                "the DH table does not have the UR arm geometry the closed-form IK needs".into(),
            );
        }
        if !self.home_rad.iter().all(|v| v.is_finite()) {
            return bad("home_rad is not finite".into());
        }
        for c in self.capsules.iter().chain(&self.tool.capsules) {
            if c.frame > DOF {
                return bad(format!(
                    "capsule {} names frame {} (> {DOF})",
                    c.name, c.frame
                ));
            }
            if !(c.radius_m > 0.0 && c.radius_m.is_finite()) {
                return bad(format!("capsule {} needs a positive radius", c.name));
            }
            if c.a_m.iter().chain(&c.b_m).any(|v| !v.is_finite()) {
                return bad(format!("capsule {} has a non-finite end point", c.name));
            }
        }
        let names: Vec<&str> = self.all_capsules().map(|c| c.name.as_str()).collect();
        for (i, n) in names.iter().enumerate() {
            if names[..i].contains(n) {
                return bad(format!("capsule name {n} is used twice"));
            }
        }
        for [a, b] in &self.self_collision_pairs {
            for n in [a, b] {
                if !names.contains(&n.as_str()) {
                    return bad(format!("self_collision_pairs names unknown capsule {n}"));
                }
            }
        }
        if !(self.tool.tcp_offset_m.is_finite() && self.tool.tcp_offset_m >= 0.0) {
            return bad("tool.tcp_offset_m must be finite and >= 0".into());
        }
        Ok(())
    }

    /// Link capsules followed by tool capsules.
    pub fn all_capsules(&self) -> impl Iterator<Item = &CapsuleSpec> {
        self.capsules.iter().chain(&self.tool.capsules)
    }

    /// Index pairs into `all_capsules()` checked for self-collision.
    pub fn self_collision_index_pairs(&self) -> Vec<(usize, usize)> {
        let names: Vec<&str> = self.all_capsules().map(|c| c.name.as_str()).collect();
        let idx = |n: &str| names.iter().position(|m| *m == n);
        self.self_collision_pairs
            .iter()
            .filter_map(|[a, b]| Some((idx(a)?, idx(b)?)))
            .collect()
    }

    /// True if `q` is within the position limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        self.joints
            .iter()
            .zip(q)
            .all(|(j, v)| *v >= j.min_position_rad && *v <= j.max_position_rad)
    }

    /// Velocity limits (rad/s).
    pub fn max_velocity_rad_per_s(&self) -> Joints {
        std::array::from_fn(|i| self.joints[i].max_velocity_rad_per_s)
    }

    /// Acceleration limits (rad/s²).
    pub fn max_acceleration_rad_per_s2(&self) -> Joints {
        std::array::from_fn(|i| self.joints[i].max_acceleration_rad_per_s2)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn bundled_ur5_loads() {
        let m = RobotModel::try_ur5().unwrap();
        assert_eq!(m.joints.len(), 6);
        assert_eq!(m.joints[1].a_m, -0.425);
        assert_eq!(m.tool.kind, ToolKind::ParallelGripper);
        assert!(!m.self_collision_index_pairs().is_empty());
    }

    #[test]
    fn bad_descriptions_give_clear_errors() {
        let e = RobotModel::try_from_toml_str("name = 3").unwrap_err();
        assert!(e.to_string().contains("not valid TOML"), "{e}");
        let broken = UR5_TOML.replace("a_m = -0.425", "a_m = -0.425\nbogus = 1");
        // unknown keys are ignored by serde by default; a removed joint is an error
        assert!(RobotModel::try_from_toml_str(&broken).is_ok());
        let five = UR5_TOML.replacen(
            "[[joints]]\nname = \"shoulder_pan\"",
            "[[nope]]\nname = \"x\"",
            1,
        );
        assert!(RobotModel::try_from_toml_str(&five).is_err());
        let e = RobotModel::try_from_path(Path::new("/nonexistent/ur5.toml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/ur5.toml"));
    }
}
