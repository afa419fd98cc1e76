//! Rigid poses in the z-up world frame (metres, unit quaternions `(x, y, z, w)`).

use glam::{DAffine3, DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// How far a quaternion's norm may stray from 1 before a pose is refused.
pub const UNIT_QUAT_TOLERANCE: f64 = 1e-6;

/// A rigid transform: rotate by `rotation`, then translate by `translation` (metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position in metres.
    pub translation: DVec3,
    /// Orientation as a unit quaternion, serialised as `[x, y, z, w]`.
    pub rotation: DQuat,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Why a pose is not acceptable.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A coordinate is NaN or infinite.
    #[error("the pose has a non-finite value (NaN or infinity)")]
    NonFinite,
    /// The quaternion is far from unit length.
    #[error("the rotation quaternion has norm {0}, not 1")]
    NotUnit(f64),
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose { translation: DVec3::ZERO, rotation: DQuat::IDENTITY };

    /// A pure translation.
    pub fn from_translation(translation: DVec3) -> Self {
        Self { translation, rotation: DQuat::IDENTITY }
    }

    /// A pose from a translation and a rotation.
    pub fn new(translation: DVec3, rotation: DQuat) -> Self {
        Self { translation, rotation }
    }

    /// Checks that every value is finite and the quaternion is unit length (within
    /// [`UNIT_QUAT_TOLERANCE`]), and returns the pose with its quaternion renormalised.
    pub fn try_normalized(self) -> Result<Pose, PoseError> {
        let t = self.translation;
        let q = self.rotation;
        if !(t.is_finite() && q.is_finite()) {
            return Err(PoseError::NonFinite);
        }
        let n = q.length();
        if (n - 1.0).abs() > UNIT_QUAT_TOLERANCE {
            return Err(PoseError::NotUnit(n));
        }
        Ok(Pose { translation: t, rotation: q / n })
    }

    /// Whether the pose is finite with a unit quaternion.
    pub fn is_valid(&self) -> bool {
        self.try_normalized().is_ok()
    }

    /// `self * other`: applies `other` first, then `self`.
    pub fn mul_pose(&self, other: &Pose) -> Pose {
        Pose {
            translation: self.translation + self.rotation * other.translation,
            rotation: (self.rotation * other.rotation).normalize(),
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let r = self.rotation.inverse();
        Pose { translation: -(r * self.translation), rotation: r }
    }

    /// Transforms a point.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.translation + self.rotation * p
    }

    /// A planar pose: `translation` plus a rotation about world z by `yaw_rad`.
    pub fn from_xyz_yaw(translation: DVec3, yaw_rad: f64) -> Self {
        Self::new(translation, DQuat::from_rotation_z(yaw_rad))
    }

    /// The rotation about world z of this pose's x axis projected on the xy plane, in radians.
    pub fn yaw_rad(&self) -> f64 {
        let x = self.rotation * DVec3::X;
        x.y.atan2(x.x)
    }

    /// Whether every component is finite (the quaternion need not be unit: see
    /// [`Pose::is_valid`]).
    pub fn is_finite(&self) -> bool {
        self.translation.is_finite() && self.rotation.is_finite()
    }

    /// Translation distance (metres) and rotation angle (radians) between two poses.
    pub fn distance(&self, other: &Pose) -> (f64, f64) {
        let d = (self.translation - other.translation).length();
        let dot = self.rotation.dot(other.rotation).abs().min(1.0);
        (d, 2.0 * dot.acos())
    }

    /// As an affine transform.
    pub fn to_affine(&self) -> DAffine3 {
        DAffine3::from_rotation_translation(self.rotation, self.translation)
    }

    /// From an affine transform whose linear part is a rotation.
    pub fn from_affine(a: &DAffine3) -> Pose {
        let m = DMat3::from_cols(a.matrix3.x_axis, a.matrix3.y_axis, a.matrix3.z_axis);
        Pose { translation: a.translation, rotation: DQuat::from_mat3(&m).normalize() }
    }
}
