//! Group frames: poses relative to a group's frame rounded to a grid (so that a group moved as
//! a whole keeps them bit for bit), the error bounds that rounding and float transforms add,
//! and a hull moved rigidly into the world.

use std::sync::Arc;

use glam::{DQuat, DVec3};
use tandem_journal::Pose;

use crate::quickhull::Hull;

/// Grid of relative poses: 2⁻⁴⁰ (metres for translations, units for quaternion components).
pub(super) const POSE_GRID: f64 = 1.0 / 1_099_511_627_776.0;

fn on_grid(x: f64) -> f64 {
    // Division and multiplication by a power of two are exact; `round` is exact. Adding +0
    // turns -0 into +0: a coordinate that drifts around zero has one representation.
    (x / POSE_GRID).round() * POSE_GRID + 0.0
}

/// `pose` rounded to [`POSE_GRID`]: the quaternion with `w ≥ 0` (the same rotation), each
/// component rounded, renormalised; each translation coordinate rounded. A pure function of
/// its input, so equal relative poses give equal hulls however the cache was filled.
pub(super) fn on_pose_grid(pose: &Pose) -> Pose {
    let q = if pose.rotation.w < 0.0 { -pose.rotation } else { pose.rotation };
    let r = DQuat::from_xyzw(on_grid(q.x), on_grid(q.y), on_grid(q.z), on_grid(q.w)).normalize();
    let r = DQuat::from_xyzw(r.x + 0.0, r.y + 0.0, r.z + 0.0, r.w + 0.0);
    let t = pose.translation;
    Pose { translation: DVec3::new(on_grid(t.x), on_grid(t.y), on_grid(t.z)), rotation: r }
}

/// The bits of a pose, for fingerprints.
pub(super) fn pose_bits(pose: &Pose) -> [u64; 7] {
    let (r, t) = (pose.rotation, pose.translation);
    [r.x, r.y, r.z, r.w, t.x, t.y, t.z].map(f64::to_bits)
}

/// The smallest power of two ≥ `max(1, x)` (metres): error bounds computed from it stay the
/// same while a group is dragged, so a dragged group's padded hulls keep their cache keys.
pub(super) fn extent_bound_m(x: f64) -> f64 {
    let mut e = 1.0f64;
    while e < x && e < f64::MAX / 2.0 {
        e *= 2.0;
    }
    e
}

/// A bound, in metres, on what one rigid step of the construction can move a point whose
/// coordinates and translations are at most `extent_m` in magnitude: composing two float poses
/// and applying the result (a few ulps per operation, taken generously), plus rounding the
/// relative pose to [`POSE_GRID`] (at most a grid step per quaternion component, so about
/// `4·grid` radians of rotation after renormalising, and half a step per coordinate).
pub(super) fn rigid_margin_m(extent_m: f64) -> f64 {
    64.0 * f64::EPSILON * 16.0 * extent_m + POSE_GRID * (8.0 * extent_m + 2.0)
}

/// Whether a pose is exactly the identity (no transform needs to be applied).
pub(super) fn is_identity(pose: &Pose) -> bool {
    pose.rotation == DQuat::IDENTITY && pose.translation == DVec3::ZERO
}

/// `local` moved by `frame` into the world (see [`Hull::moved`]: the same triangles, which a
/// rotation keeps outward, over the moved vertices); the same `Arc` for the identity.
pub(super) fn moved_hull(local: &Arc<Hull>, frame: &Pose) -> Arc<Hull> {
    if is_identity(frame) {
        return local.clone();
    }
    Arc::new(local.moved(frame.rotation, frame.translation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_on_the_grid_are_close_to_their_input_and_drift_rounds_away() {
        let p = Pose {
            translation: DVec3::new(0.123456789, -0.5, 1e-15),
            rotation: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 2.5),
        };
        let g = on_pose_grid(&p);
        assert!((g.translation - p.translation).abs().max_element() <= POSE_GRID);
        assert!(g.rotation.dot(p.rotation).abs() > 1.0 - 1e-20 - 16.0 * POSE_GRID);
        // the same rotation whatever the quaternion's sign
        let flipped = Pose { rotation: -p.rotation, ..p };
        assert_eq!(pose_bits(&on_pose_grid(&flipped)), pose_bits(&g));
        // ulps of drift (what a set_group_pose leaves in a member's relative pose) round away
        let drift = Pose { translation: p.translation + DVec3::splat(1e-17), ..p };
        assert_eq!(pose_bits(&on_pose_grid(&drift)), pose_bits(&g));
        // and so does the sign of a zero (a component that drifts around 0)
        let zero = Pose { translation: DVec3::new(-1e-30, 0.0, 0.5), rotation: DQuat::from_xyzw(-0.0, 1e-35, 0.0, 1.0) };
        let plus = Pose { translation: DVec3::new(0.0, 0.0, 0.5), rotation: DQuat::IDENTITY };
        assert_eq!(pose_bits(&on_pose_grid(&zero)), pose_bits(&on_pose_grid(&plus)));
        assert_eq!((extent_bound_m(0.3), extent_bound_m(1.0), extent_bound_m(2.5)), (1.0, 1.0, 4.0));
    }
}
