//! Rigid poses: translation plus unit quaternion, f64, SI units.

use glam::{DAffine3, DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid pose: `translation_m` plus `rotation` (glam's `(x, y, z, w)` quaternion).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Translation in metres.
    pub translation_m: DVec3,
    /// Unit rotation quaternion.
    pub rotation: DQuat,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity pose.
    pub const IDENTITY: Pose = Pose {
        translation_m: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };

    /// A pose from a translation and a rotation.
    pub fn new(translation_m: DVec3, rotation: DQuat) -> Self {
        Self {
            translation_m,
            rotation,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation_m: DVec3) -> Self {
        Self::new(translation_m, DQuat::IDENTITY)
    }

    /// A planar pose: translation plus a rotation about world z by `yaw_rad`.
    pub fn from_xyz_yaw(translation_m: DVec3, yaw_rad: f64) -> Self {
        Self::new(translation_m, DQuat::from_rotation_z(yaw_rad))
    }

    /// `self * other` (apply `other` first, then `self`).
    pub fn mul(&self, other: &Pose) -> Pose {
        Pose {
            translation_m: self.translation_m + self.rotation * other.translation_m,
            rotation: (self.rotation * other.rotation).normalize(),
        }
    }

    /// The inverse pose.
    pub fn inverse(&self) -> Pose {
        let inv = self.rotation.conjugate();
        Pose {
            translation_m: -(inv * self.translation_m),
            rotation: inv,
        }
    }

    /// Maps a point from this pose's frame to the outer frame.
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.translation_m + self.rotation * p
    }

    /// As an affine transform.
    pub fn to_affine(&self) -> DAffine3 {
        DAffine3::from_rotation_translation(self.rotation, self.translation_m)
    }

    /// From an affine transform whose linear part is a rotation.
    pub fn from_affine(a: &DAffine3) -> Pose {
        let m = DMat3::from_cols(a.matrix3.x_axis, a.matrix3.y_axis, a.matrix3.z_axis);
        Pose {
            translation_m: a.translation,
            rotation: DQuat::from_mat3(&m).normalize(),
        }
    }

    /// The rotation about world z of this pose's x axis projected on the xy plane.
    pub fn yaw_rad(&self) -> f64 {
        let x = self.rotation * DVec3::X;
        x.y.atan2(x.x)
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.translation_m.is_finite() && self.rotation.is_finite()
    }

    /// Translation distance and rotation angle between two poses.
    pub fn distance(&self, other: &Pose) -> (f64, f64) {
        let d = (self.translation_m - other.translation_m).length();
        let dot = self.rotation.dot(other.rotation).abs().min(1.0);
        (d, 2.0 * dot.acos())
    }
}
