//! Exact geometric predicates: a fast floating-point filter in front of Shewchuk's adaptive
//! predicates (the `robust` crate), so every sign that the hull depends on is exact. Between
//! the two, [`orient3d`] settles the cases that Minkowski sums are full of without the
//! adaptive expansions: exact parallelograms (zero, shown by equal exact differences) and
//! nearly coplanar points (a double-double evaluation with a proven error bound).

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
    // Callers get here when the float filter failed: mostly exact parallelograms (zero), else
    // nearly coplanar points that twice the precision settles.
    if exact_parallelogram(a, b, c, p) {
        return Ordering::Equal;
    }
    if let Some(o) = orient3d_double_double(a, b, c, p) {
        return o;
    }
    // Shewchuk's orient3d is positive when `p` lies *below*; flip it.
    let det = robust::orient3d(c3(a), c3(b), c3(c), c3(p));
    0.0_f64.partial_cmp(&det).unwrap_or(Ordering::Equal)
}

/// `a - b` and its rounding error (Knuth's two-sum on `a + (-b)`; exact).
#[inline]
fn two_diff(a: f64, b: f64) -> (f64, f64) {
    let x = a - b;
    let bv = a - x;
    let av = x + bv;
    (x, (a - av) + (bv - b))
}

/// `a + b` and its rounding error (exact).
#[inline]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    (x, (a - av) + (b - bv))
}

/// Dekker's split of `a` into two halves of at most 26 significant bits.
#[inline]
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let big = c - a;
    let hi = c - big;
    (hi, a - hi)
}

/// `a · b` and its rounding error (exact without overflow or underflow).
#[inline]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    let err = x - ah * bh - al * bh - ah * bl;
    (x, al * bl - err)
}

/// The sign of [`orient3d`] from a double-double evaluation, when it is certain: the common
/// case of nearly coplanar points, where the float filter fails but about twice the precision
/// settles the sign without the adaptive expansions. `None` when the magnitudes are out of the
/// range where the error bound holds or the value is within that bound (the caller then
/// decides exactly).
///
/// The differences `u = b - a`, `v = c - a`, `w = p - a` are split into their rounded values
/// and exact rounding errors (tails, at most ε = 2⁻⁵³ times the value). The determinant of the
/// rounded differences, `u · (v × w)`, is evaluated with exact products and sums for its
/// leading parts and rounded low-order parts; the tails enter to first order in floating
/// point. With `P = Σ |u_i| (|v_j w_k| + |v_k w_j|)`, the absolute error (low-order sums,
/// the first-order tail terms' rounding, and the neglected higher-order tail terms) is below
/// `110 ε² · P`; the sign is taken only when the value exceeds `256 ε² · P`.
fn orient3d_double_double(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> Option<Ordering> {
    let (ux, utx) = two_diff(b.x, a.x);
    let (uy, uty) = two_diff(b.y, a.y);
    let (uz, utz) = two_diff(b.z, a.z);
    let (vx, vtx) = two_diff(c.x, a.x);
    let (vy, vty) = two_diff(c.y, a.y);
    let (vz, vtz) = two_diff(c.z, a.z);
    let (wx, wtx) = two_diff(p.x, a.x);
    let (wy, wty) = two_diff(p.y, a.y);
    let (wz, wtz) = two_diff(p.z, a.z);
    let perm = ux.abs() * ((vy * wz).abs() + (vz * wy).abs())
        + uy.abs() * ((vz * wx).abs() + (vx * wz).abs())
        + uz.abs() * ((vx * wy).abs() + (vy * wx).abs());
    // Below this the low-order parts may underflow; above it the splits may overflow.
    if !(perm > 2f64.powi(-900) && perm < 2f64.powi(900)) {
        return None;
    }
    // Minor `m = s·t - q·r` as an exact leading part and a rounded low part.
    let minor = |s: f64, t: f64, q: f64, r: f64| {
        let (p1, e1) = two_product(s, t);
        let (p2, e2) = two_product(q, r);
        let (hi, lo) = two_diff(p1, p2);
        (hi, lo + (e1 - e2))
    };
    let (mxh, mxl) = minor(vy, wz, vz, wy);
    let (myh, myl) = minor(vz, wx, vx, wz);
    let (mzh, mzl) = minor(vx, wy, vy, wx);
    let (q1, f1) = two_product(ux, mxh);
    let (q2, f2) = two_product(uy, myh);
    let (q3, f3) = two_product(uz, mzh);
    let (s1, t1) = two_sum(q1, q2);
    let (hi, t2) = two_sum(s1, q3);
    // First-order tail terms: det(u_t, v, w) + det(u, v_t, w) + det(u, v, w_t).
    let tail_u = utx * mxh + uty * myh + utz * mzh;
    let cx = (vty * wz - vtz * wy) + (vy * wtz - vz * wty);
    let cy = (vtz * wx - vtx * wz) + (vz * wtx - vx * wtz);
    let cz = (vtx * wy - vty * wx) + (vx * wty - vy * wtx);
    let tail_vw = ux * cx + uy * cy + uz * cz;
    let lo = t1 + t2 + f1 + f2 + f3 + ux * mxl + uy * myl + uz * mzl + tail_u + tail_vw;
    let det = hi + lo;
    let bound = 256.0 * EPS * EPS * perm;
    if !det.is_finite() || det.abs() <= bound {
        return None;
    }
    Some(if det > 0.0 {
        Ordering::Greater
    } else {
        Ordering::Less
    })
}

/// `a - b` when it is exact (no rounding), else `None`.
#[inline]
fn exact_diff(a: DVec3, b: DVec3) -> Option<DVec3> {
    let (x, ex) = two_diff(a.x, b.x);
    let (y, ey) = two_diff(a.y, b.y);
    let (z, ez) = two_diff(a.z, b.z);
    (ex == 0.0 && ey == 0.0 && ez == 0.0).then_some(DVec3::new(x, y, z))
}

/// Whether `a b c p` are, exactly, the corners of a parallelogram (one point is the sum of
/// its two neighbours minus the opposite one), shown by two equal exact differences: such
/// points are coplanar. Minkowski sums of hulls with a polyhedron are full of them, and
/// proving their zero orientation is the adaptive predicate's slowest path.
fn exact_parallelogram(a: DVec3, b: DVec3, c: DVec3, p: DVec3) -> bool {
    let same = |x: Option<DVec3>, y: Option<DVec3>| matches!((x, y), (Some(x), Some(y)) if x == y);
    // p opposite a: p - c = b - a; p opposite b: p - c = a - b; p opposite c: p - a = b - c.
    let pc = exact_diff(p, c);
    same(pc, exact_diff(b, a))
        || same(pc, exact_diff(a, b))
        || same(exact_diff(p, a), exact_diff(b, c))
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
    #[inline(always)]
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
    fn double_double_sign_agrees_with_the_adaptive_predicate() {
        // Nearly coplanar points (a parallelogram's corners moved by rounding, tilted planes)
        // and generic ones: whenever the fast path answers, it agrees with `robust`.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut next = || rng.random_range(-0.5..0.5);
        let mut answered = 0;
        for k in 0..20_000 {
            let o = DVec3::new(0.3 * next(), -0.1 + next(), 0.01 * next());
            let e1 = DVec3::new(next(), next(), next()) * 0.02;
            let e2 = DVec3::new(next(), next(), next()) * 0.02;
            let a = o;
            let b = o + e1;
            let c = o + e2;
            // On the plane up to rounding, or off it by a few ulps, or generic.
            let p = match k % 3 {
                0 => o + e1 + e2,
                1 => o + e1 * next() + e2 * next(),
                _ => o + DVec3::new(next(), next(), next()) * 0.02,
            };
            let reference = {
                let det = robust::orient3d(c3(a), c3(b), c3(c), c3(p));
                0.0_f64.partial_cmp(&det).unwrap_or(Ordering::Equal)
            };
            if let Some(s) = orient3d_double_double(a, b, c, p) {
                answered += 1;
                assert_eq!(s, reference, "{a} {b} {c} {p}");
            }
        }
        assert!(
            answered > 10_000,
            "fast path answered only {answered} times"
        );
    }

    #[test]
    fn exact_parallelograms_are_coplanar() {
        let a = DVec3::new(0.25, -0.125, 0.5);
        let b = DVec3::new(0.375, 0.0625, 0.4375);
        let c = DVec3::new(0.3125, -0.25, 0.625);
        let p = b + (c - a); // exact with these binary fractions
        for (q, r, s, t) in [(a, b, c, p), (b, a, p, c), (a, p, c, b)] {
            assert!(exact_parallelogram(q, r, s, t));
            let det = robust::orient3d(c3(q), c3(r), c3(s), c3(t));
            assert_eq!(det, 0.0);
            assert_eq!(orient3d(q, r, s, t), Ordering::Equal);
        }
        let off = DVec3::new(p.x, p.y, f64::from_bits(p.z.to_bits() + 1));
        assert!(!exact_parallelogram(a, b, c, off));
        assert_ne!(orient3d(a, b, c, off), Ordering::Equal);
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
