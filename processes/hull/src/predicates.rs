//! Exact geometric predicates: a fast floating-point filter in front of Shewchuk's adaptive
//! predicates (the `robust` crate), so every sign that the hull depends on is exact.

use glam::DVec3;
use std::cmp::Ordering;

/// Unit roundoff of f64.
const EPS: f64 = f64::EPSILON * 0.5;

fn c3(p: DVec3) -> robust::Coord3D<f64> {
    robust::Coord3D {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

/// Exact sign of `((b - a) × (c - a)) · (p - a)`: `Greater` when `p` lies above the plane of the
/// triangle `a b c` (the side its counter-clockwise normal points to), `Equal` when coplanar.
pub fn orient3d(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> Ordering {
    // Exactly coplanar in an axis-aligned plane (common in CAD geometry): the adaptive
    // predicate's slowest path is proving an exact zero, so answer it directly.
    for k in 0..3 {
        if a[k] == b[k] && a[k] == c[k] && a[k] == p[k] {
            return Ordering::Equal;
        }
    }
    // Shewchuk's orient3d is positive when `p` lies *below*; flip it.
    let det = robust::orient3d(c3(a), c3(b), c3(c), c3(p));
    0.0_f64.partial_cmp(&det).unwrap_or(Ordering::Equal)
}

/// Exact test whether three points lie on one line (including coincident points).
pub fn collinear(a: DVec3, b: DVec3, c: DVec3) -> bool {
    let xy = |p: DVec3| robust::Coord { x: p.x, y: p.y };
    let yz = |p: DVec3| robust::Coord { x: p.y, y: p.z };
    let zx = |p: DVec3| robust::Coord { x: p.z, y: p.x };
    robust::orient2d(xy(a), xy(b), xy(c)) == 0.0
        && robust::orient2d(yz(a), yz(b), yz(c)) == 0.0
        && robust::orient2d(zx(a), zx(b), zx(c)) == 0.0
}

fn l1(v: DVec3) -> f64 {
    v.x.abs() + v.y.abs() + v.z.abs()
}

/// A triangle's plane prepared for many orientation queries: a float normal plus an error
/// bound below which the float result is not trusted and the exact predicate decides.
#[derive(Debug, Clone, Copy)]
pub struct PlaneFilter {
    /// First vertex of the triangle.
    pub a: DVec3,
    /// Unnormalised normal `(b - a) × (c - a)` in floating point.
    pub normal: DVec3,
    /// Bound on the absolute error of `normal · (p - a)` for any point `p` in the bounding box.
    pub err: f64,
    /// Error bound per unit of `|p - a|₁` (a tighter bound for points near `a`).
    pub err_per_l1: f64,
}

impl PlaneFilter {
    /// Prepares the plane of `a b c`; `extent_l1` bounds `|p - a|₁` for every queried point
    /// (the L1 size of the input's bounding box).
    pub fn new(a: DVec3, b: DVec3, c: DVec3, extent_l1: f64) -> Self {
        let u = b - a;
        let v = c - a;
        let normal = u.cross(v);
        // |fl(n·(p-a)) - exact| <= ~8 eps * |u|₁ |v|₁ |p-a|₁; use 32 for margin (also covers
        // the rounding of this bound itself and of the differences).
        let err_per_l1 = 32.0 * EPS * l1(u) * l1(v) * (1.0 + 1e-9);
        let err = err_per_l1 * extent_l1 + f64::MIN_POSITIVE;
        Self {
            a,
            normal,
            err,
            err_per_l1,
        }
    }

    /// Float distance proxy `normal · (p - a)` (positive above), not exact.
    #[inline]
    pub fn eval(&self, p: DVec3) -> f64 {
        self.normal.dot(p - self.a)
    }

    /// The float value `normal · (p - a)` and whether its sign is certain (the exact
    /// orientation has the same sign; never certain for a zero).
    #[inline]
    pub fn filtered(&self, p: DVec3) -> (f64, bool) {
        let w = p - self.a;
        let d = self.normal.dot(w);
        // The bound scales with |p - a|₁; `MIN_POSITIVE` keeps it nonzero for underflow safety.
        let err = self.err_per_l1 * l1(w) + f64::MIN_POSITIVE;
        (d, d.abs() > err)
    }
}

/// Exact sign of the orientation of `p` against the triangle `a b c` whose filter is `f`,
/// together with the float value (for ranking distances).
#[inline]
pub fn side(f: &PlaneFilter, b: DVec3, c: DVec3, p: DVec3) -> (Ordering, f64) {
    match f.filtered(p) {
        (d, true) if d > 0.0 => (Ordering::Greater, d),
        (d, true) => (Ordering::Less, d),
        (d, false) => (orient3d(f.a, b, c, p), d),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_convention() {
        let a = DVec3::ZERO;
        let b = DVec3::X;
        let c = DVec3::Y;
        assert_eq!(orient3d(a, b, c, DVec3::Z), Ordering::Greater);
        assert_eq!(orient3d(a, b, c, -DVec3::Z), Ordering::Less);
        assert_eq!(
            orient3d(a, b, c, DVec3::new(5.0, 7.0, 0.0)),
            Ordering::Equal
        );
    }

    #[test]
    fn filter_defers_to_exact_near_plane() {
        let a = DVec3::new(0.1, 0.2, 0.3);
        let b = DVec3::new(1.1, 0.7, 0.3);
        let c = DVec3::new(0.4, 1.9, 0.3);
        let f = PlaneFilter::new(a, b, c, 10.0);
        let p = DVec3::new(0.5, 0.5, 0.3);
        assert_eq!(side(&f, b, c, p).0, Ordering::Equal);
        let q = DVec3::new(0.5, 0.5, f64::from_bits(0.3f64.to_bits() + 1));
        assert_eq!(side(&f, b, c, q).0, Ordering::Greater);
    }

    #[test]
    fn collinear_exact() {
        assert!(collinear(DVec3::ZERO, DVec3::ONE, DVec3::splat(3.0)));
        assert!(!collinear(
            DVec3::ZERO,
            DVec3::ONE,
            DVec3::new(3.0, 3.0, 3.0000000000000004)
        ));
    }
}
