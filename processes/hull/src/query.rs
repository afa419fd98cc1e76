//! Queries against a hull: ray entry and exit, point inside, objects inside.

use crate::quickhull::Hull;
use glam::DVec3;

/// The tolerance of point-inside tests of selection, visibility and the empty-region flag
/// (xr and viz alike), in metres.
pub const INSIDE_TOLERANCE_M: f64 = 1e-9;

/// Where a ray crosses a hull, as ray parameters `t` (point = origin + t·direction; metres
/// when the direction is a unit vector).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Parameter where the ray enters the hull; negative when the origin is inside.
    pub entry_m: f64,
    /// Parameter where the ray leaves the hull (≥ 0).
    pub exit_m: f64,
}

/// Intersects the ray `origin + t·direction`, `t ≥ 0`, with the hull (clipping against every
/// face plane). `None` when the ray misses, or the direction is zero or not finite.
pub fn ray_hull(hull: &Hull, origin: DVec3, direction: DVec3) -> Option<RayHit> {
    if !origin.is_finite() || !direction.is_finite() || direction == DVec3::ZERO {
        return None;
    }
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for pl in &hull.planes {
        let denom = pl.normal.dot(direction);
        let dist = pl.distance_m(origin);
        if denom == 0.0 {
            if dist > 0.0 {
                return None;
            }
            continue;
        }
        let t = -dist / denom;
        if denom < 0.0 {
            t0 = t0.max(t);
        } else {
            t1 = t1.min(t);
        }
        if t0 > t1 {
            return None;
        }
    }
    if t1 < 0.0 || hull.planes.is_empty() {
        return None;
    }
    Some(RayHit {
        entry_m: t0,
        exit_m: t1,
    })
}

/// Whether `p` lies inside the hull or within `tolerance_m` outside its boundary.
pub fn contains_point(hull: &Hull, p: DVec3, tolerance_m: f64) -> bool {
    !hull.planes.is_empty() && hull.planes.iter().all(|pl| pl.distance_m(p) <= tolerance_m)
}

/// How much of an object must lie inside a hull for it to count as inside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inside {
    /// Every point of the object.
    AllPoints,
    /// At least one point of the object.
    AnyPoint,
}

/// An object for [`objects_inside`]: its id and world-frame points (tessellated geometry).
#[derive(Debug, Clone, Copy)]
pub struct ObjectPoints<'a> {
    /// The object's id.
    pub object: u32,
    /// Its points, in metres.
    pub points: &'a [DVec3],
}

/// Ids (ascending) of the objects that lie inside the hull by `rule` (objects without points
/// never do), e.g. the ungrouped objects inside a group's hull.
pub fn objects_inside(
    hull: &Hull,
    objects: &[ObjectPoints<'_>],
    rule: Inside,
    tolerance_m: f64,
) -> Vec<u32> {
    let mut ids: Vec<u32> = objects
        .iter()
        .filter(|o| {
            !o.points.is_empty()
                && match rule {
                    Inside::AllPoints => o
                        .points
                        .iter()
                        .all(|&p| contains_point(hull, p, tolerance_m)),
                    Inside::AnyPoint => o
                        .points
                        .iter()
                        .any(|&p| contains_point(hull, p, tolerance_m)),
                }
        })
        .map(|o| o.object)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}
