//! Where a set of collision parts sits: its horizontal bounding circle and vertical extent at a
//! pose, and its box in the object frame.

use glam::{DVec2, DVec3};
use tandem_journal::{Aabb, Pose};
use tandem_robot::shape::{Shape, ShapePart};

/// Horizontal bounding circle and vertical extent of a set of parts at a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Circle centre in the world xy plane (metres).
    pub center_m: DVec2,
    /// Circle radius (metres); invariant under rotation about z.
    pub radius_m: f64,
    /// Lowest point (metres).
    pub z_min_m: f64,
    /// Highest point (metres).
    pub z_max_m: f64,
}

/// Footprint of `parts` placed at `pose`.
pub fn footprint(parts: &[ShapePart], pose: &Pose) -> Footprint {
    let mut circles = Vec::with_capacity(parts.len());
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in parts {
        let w = pose.mul_pose(&p.pose);
        let c = w.translation;
        let axis = w.rotation * DVec3::Z;
        let (r, hz) = match &p.shape {
            Shape::ConvexMesh { vertices_m, .. } => vertices_m.iter().fold((0.0f64, 0.0f64), |(rx, hz), v| {
                let v = w.rotation * *v;
                (rx.max(v.truncate().length()), hz.max(v.z.abs()))
            }),
            &Shape::Box { half_extents_m: h } => {
                let (mut rx, mut hz) = (0.0f64, 0.0f64);
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            let v = w.rotation * (h * DVec3::new(sx, sy, sz));
                            rx = rx.max(v.truncate().length());
                            hz = hz.max(v.z.abs());
                        }
                    }
                }
                (rx, hz)
            }
            &Shape::Sphere { radius_m } => (radius_m, radius_m),
            &Shape::Cylinder {
                radius_m,
                half_height_m,
            } => {
                let axy = axis.truncate().length();
                (
                    half_height_m * axy + radius_m,
                    half_height_m * axis.z.abs() + radius_m * axy.min(1.0),
                )
            }
            &Shape::Capsule {
                radius_m,
                half_height_m,
            } => (
                half_height_m * axis.truncate().length() + radius_m,
                half_height_m * axis.z.abs() + radius_m,
            ),
        };
        circles.push((c.truncate(), r));
        zlo = zlo.min(c.z - hz);
        zhi = zhi.max(c.z + hz);
    }
    let n = circles.len().max(1) as f64;
    let center = circles.iter().map(|(c, _)| *c).sum::<DVec2>() / n;
    let radius = circles
        .iter()
        .map(|(c, r)| (*c - center).length() + r)
        .fold(0.0, f64::max);
    Footprint {
        center_m: center,
        radius_m: radius,
        z_min_m: zlo,
        z_max_m: zhi,
    }
}

/// Centre and half extents of the object-frame axis-aligned box around `parts`.
pub fn local_aabb(parts: &[ShapePart]) -> (DVec3, DVec3) {
    let b = parts.iter().fold(Aabb::EMPTY, |b, p| {
        let h = p.shape.local_half_extents_m();
        let m = glam::DMat3::from_quat(p.pose.rotation);
        let abs = glam::DMat3::from_cols(m.x_axis.abs(), m.y_axis.abs(), m.z_axis.abs());
        let e = abs * h;
        b.union(Aabb { lo: p.pose.translation - e, hi: p.pose.translation + e })
    });
    if !(b.lo.is_finite() && b.hi.is_finite()) {
        return (DVec3::ZERO, DVec3::ZERO);
    }
    (b.center(), b.half_extents())
}
