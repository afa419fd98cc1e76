//! Axis-aligned bounding boxes: the one bounding-box routine of the workspace (geometry
//! preparation in xr, the planner's shapes, the hull's coordinate ranges).

use glam::DVec3;

/// An axis-aligned box in metres: the points `p` with `lo ≤ p ≤ hi` componentwise. The empty
/// box ([`Aabb::EMPTY`], what [`Aabb::from_points`] gives for no points) has `lo = +∞` and
/// `hi = −∞`, so that including a point or another box needs no special case.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest coordinates.
    pub lo: DVec3,
    /// Largest coordinates.
    pub hi: DVec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The box that contains nothing.
    pub const EMPTY: Aabb = Aabb { lo: DVec3::splat(f64::INFINITY), hi: DVec3::splat(f64::NEG_INFINITY) };

    /// The smallest box around `points` (empty for none).
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a DVec3>) -> Aabb {
        points.into_iter().fold(Aabb::EMPTY, |b, &p| b.including(p))
    }

    /// The box grown to contain `p`.
    #[inline]
    pub fn including(self, p: DVec3) -> Aabb {
        Aabb { lo: self.lo.min(p), hi: self.hi.max(p) }
    }

    /// The smallest box around both.
    #[inline]
    pub fn union(self, other: Aabb) -> Aabb {
        Aabb { lo: self.lo.min(other.lo), hi: self.hi.max(other.hi) }
    }

    /// Whether the box contains no point (also when a coordinate is NaN).
    pub fn is_empty(&self) -> bool {
        !(self.lo.cmple(self.hi).all())
    }

    /// The centre, in metres.
    pub fn center(&self) -> DVec3 {
        (self.lo + self.hi) / 2.0
    }

    /// Half the size along each axis, in metres.
    pub fn half_extents(&self) -> DVec3 {
        (self.hi - self.lo) / 2.0
    }

    /// The size along each axis, in metres.
    pub fn size(&self) -> DVec3 {
        self.hi - self.lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_contains_its_points_and_nothing_is_empty() {
        assert!(Aabb::from_points(&[]).is_empty());
        let b = Aabb::from_points(&[DVec3::new(1.0, -2.0, 0.5), DVec3::new(-1.0, 3.0, 0.0)]);
        assert!(!b.is_empty());
        assert_eq!((b.lo, b.hi), (DVec3::new(-1.0, -2.0, 0.0), DVec3::new(1.0, 3.0, 0.5)));
        assert_eq!(b.center(), DVec3::new(0.0, 0.5, 0.25));
        assert_eq!(b.half_extents(), DVec3::new(1.0, 2.5, 0.25));
        assert_eq!(Aabb::EMPTY.union(b), b);
        assert_eq!(b.including(DVec3::ZERO), b);
        assert!(Aabb { lo: DVec3::NAN, hi: DVec3::ONE }.is_empty());
    }
}
