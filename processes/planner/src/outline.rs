//! Convex outlines in the table plane: the convex footprint of a set of collision parts seen
//! from above, and the exact signed distance between two outlines with its witness points (the
//! placement's separations and their gradients).
//!
//! An outline is a convex polygon, counter-clockwise, without repeated or collinear vertices; a
//! single point (the robot base axis) is an outline too.

use glam::{DVec2, DVec3};
use tandem_journal::Pose;
pub use tandem_robot::polygon::{area_m2, convex_hull};
use tandem_robot::shape::{Shape, ShapePart};

/// Sides of the polygon that stands for a circle (a cylinder's cap, a sphere): circumscribed, so
/// the outline contains the circle (16 sides: at most 2 % of the radius outside it).
pub const CIRCLE_SIDES: usize = 16;

/// Points of one part placed at `pose` whose convex hull holds the part, with its shadow on the
/// table plane held exactly up to the polygons standing for circles: a box's corners, a convex
/// mesh's vertices, circumscribed [`CIRCLE_SIDES`]-gons around a cylinder's caps, and around a
/// sphere's (or each capsule end sphere's) horizontal great circle with its top and bottom
/// points. The outlines of placement and the resting faces of `placement::rest` both use them.
pub fn hull_points(part: &ShapePart, pose: &Pose, out: &mut Vec<DVec3>) {
    let w = pose.mul_pose(&part.pose);
    let at = |v: DVec3| w.translation + w.rotation * v;
    let scale = 1.0 / (std::f64::consts::PI / CIRCLE_SIDES as f64).cos();
    let ring = |k: usize| {
        let t = std::f64::consts::TAU * k as f64 / CIRCLE_SIDES as f64;
        DVec3::new(t.cos(), t.sin(), 0.0) * scale
    };
    // A sphere of radius `r` about the part point `c`: its horizontal ring (in the world) and
    // its poles.
    let sphere = |out: &mut Vec<DVec3>, c: DVec3, r: f64| {
        let c = at(c);
        out.extend((0..CIRCLE_SIDES).map(|k| c + ring(k) * r));
        out.extend([c + DVec3::Z * r, c - DVec3::Z * r]);
    };
    match &part.shape {
        Shape::Box { half_extents_m: h } => {
            for k in 0..8 {
                let s = |b: usize| if k & b == 0 { -1.0 } else { 1.0 };
                out.push(at(*h * DVec3::new(s(1), s(2), s(4))));
            }
        }
        Shape::ConvexMesh { vertices_m, .. } => out.extend(vertices_m.iter().map(|&v| at(v))),
        &Shape::Sphere { radius_m } => sphere(out, DVec3::ZERO, radius_m),
        &Shape::Cylinder { radius_m, half_height_m } => {
            for z in [-half_height_m, half_height_m] {
                out.extend((0..CIRCLE_SIDES).map(|k| at(DVec3::Z * z + ring(k) * radius_m)));
            }
        }
        &Shape::Capsule { radius_m, half_height_m } => {
            for z in [-half_height_m, half_height_m] {
                sphere(out, DVec3::Z * z, radius_m);
            }
        }
    }
}

/// The convex outline of `parts` at `pose`: the hull of their shadows on the table plane.
pub fn outline(parts: &[ShapePart], pose: &Pose) -> Vec<DVec2> {
    let mut pts = Vec::new();
    for p in parts {
        hull_points(p, pose, &mut pts);
    }
    convex_hull(&pts.iter().map(|p| p.truncate()).collect::<Vec<_>>())
}

/// The outline of the discs of radius `radius_m` at `centers_m` (points in the tool frame's
/// xy plane) for a tool at `tool` in the frame `pose`: the shadow of a gripper's fingers.
pub fn discs_outline(centers_m: &[DVec3], radius_m: f64, tool: &Pose, pose: &Pose) -> Vec<DVec2> {
    let w = pose.mul_pose(tool);
    let scale = 1.0 / (std::f64::consts::PI / CIRCLE_SIDES as f64).cos();
    let mut pts = Vec::new();
    for &c in centers_m {
        let p = (w.translation + w.rotation * c).truncate();
        for k in 0..CIRCLE_SIDES {
            let t = std::f64::consts::TAU * k as f64 / CIRCLE_SIDES as f64;
            pts.push(p + DVec2::new(t.cos(), t.sin()) * radius_m * scale);
        }
    }
    convex_hull(&pts)
}

/// The smallest width of an outline over all directions, and the extent across that direction
/// (metres): the narrowest way it can lie.
pub fn min_width_m(poly: &[DVec2]) -> (f64, f64) {
    let n = poly.len();
    if n < 3 {
        let len = if n == 2 { (poly[1] - poly[0]).length() } else { 0.0 };
        return (0.0, len);
    }
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let e = (poly[(i + 1) % n] - poly[i]).normalize_or_zero();
        let nrm = e.perp();
        let (mut lo, mut hi, mut elo, mut ehi) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in poly {
            lo = lo.min(nrm.dot(*p));
            hi = hi.max(nrm.dot(*p));
            elo = elo.min(e.dot(*p));
            ehi = ehi.max(e.dot(*p));
        }
        if hi - lo < best.0 {
            best = (hi - lo, ehi - elo);
        }
    }
    best
}

/// Whether `p` lies inside (or on) the outline `poly` (at least three vertices).
pub fn contains(poly: &[DVec2], p: DVec2) -> bool {
    let n = poly.len();
    n >= 3 && (0..n).all(|i| (poly[(i + 1) % n] - poly[i]).perp_dot(p - poly[i]) >= -1e-12)
}

/// Whether every vertex of `inner` lies inside `outer`.
pub fn contains_outline(outer: &[DVec2], inner: &[DVec2]) -> bool {
    inner.iter().all(|&p| contains(outer, p))
}

/// The signed distance between two outlines and where it is attained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Distance between the outlines (metres); negative: the depth of their overlap (the
    /// shortest translation that separates them).
    pub distance_m: f64,
    /// Witness point on (or in) the first outline (metres).
    pub point_a: DVec2,
    /// Witness point on (or in) the second outline (metres).
    pub point_b: DVec2,
    /// Unit direction from the first outline to the second: `distance_m = normal · (point_b −
    /// point_a)`.
    pub normal: DVec2,
}

/// Closest point to `p` on the segment `a`–`b`.
fn closest_on_segment(p: DVec2, a: DVec2, b: DVec2) -> DVec2 {
    let ab = b - a;
    let l2 = ab.length_squared();
    if l2 <= 1e-30 {
        return a;
    }
    a + ab * ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
}

/// The separating-axis gap of `b` beyond each edge of `a` (outward normal `n`: `min_q n·q −
/// max_p n·p`), the largest one: (gap, normal from a to b, the edge's first vertex, the vertex
/// of `b` that attains it).
fn largest_edge_gap(a: &[DVec2], b: &[DVec2]) -> Option<(f64, DVec2, DVec2, DVec2)> {
    let n = a.len();
    if n < 3 {
        return None;
    }
    let mut best: Option<(f64, DVec2, DVec2, DVec2)> = None;
    for i in 0..n {
        let (p, q) = (a[i], a[(i + 1) % n]);
        let e = q - p;
        let len = e.length();
        if len <= 1e-15 {
            continue;
        }
        let nrm = DVec2::new(e.y, -e.x) / len;
        let (mut gap, mut vb) = (f64::INFINITY, DVec2::ZERO);
        for &v in b {
            let g = nrm.dot(v - p);
            if g < gap {
                (gap, vb) = (g, v);
            }
        }
        if best.is_none_or(|bst| gap > bst.0) {
            best = Some((gap, nrm, p, vb));
        }
    }
    best
}

/// The exact signed distance between the outlines `a` and `b` (neither empty): the Euclidean
/// distance between them where they are apart, minus the penetration depth (the separating-axis
/// minimum over both outlines' edge normals, exact for convex polygons) where they overlap.
pub fn signed_distance(a: &[DVec2], b: &[DVec2]) -> Contact {
    let from_a = largest_edge_gap(a, b);
    let from_b = largest_edge_gap(b, a);
    let sat = match (from_a, from_b) {
        (Some(x), Some(y)) => Some(if x.0 >= y.0 { (x, true) } else { (y, false) }),
        (Some(x), None) => Some((x, true)),
        (None, Some(y)) => Some((y, false)),
        (None, None) => None,
    };
    if let Some(((gap, nrm, _, vertex), on_a)) = sat {
        if gap <= 0.0 {
            // Overlap: the vertex of the other outline deepest behind the best edge, and its
            // projection onto that edge's line.
            return if on_a {
                Contact { distance_m: gap, point_a: vertex - gap * nrm, point_b: vertex, normal: nrm }
            } else {
                Contact { distance_m: gap, point_a: vertex, point_b: vertex - gap * nrm, normal: -nrm }
            };
        }
    }
    // Apart: the nearest pair among vertex–edge (and vertex–vertex) pairs.
    let mut best = (f64::INFINITY, DVec2::ZERO, DVec2::ZERO);
    let mut consider = |pa: DVec2, pb: DVec2| {
        let d2 = (pb - pa).length_squared();
        if d2 < best.0 {
            best = (d2, pa, pb);
        }
    };
    let edges = |poly: &[DVec2]| -> Vec<(DVec2, DVec2)> {
        match poly.len() {
            0 => vec![],
            1 => vec![(poly[0], poly[0])],
            2 => vec![(poly[0], poly[1])],
            n => (0..n).map(|i| (poly[i], poly[(i + 1) % n])).collect(),
        }
    };
    for (p, q) in edges(b) {
        for &v in a {
            consider(v, closest_on_segment(v, p, q));
        }
    }
    for (p, q) in edges(a) {
        for &v in b {
            consider(closest_on_segment(v, p, q), v);
        }
    }
    let d = best.0.sqrt();
    let normal = if d > 1e-15 {
        (best.2 - best.1) / d
    } else {
        sat.map(|((_, n, _, _), on_a)| if on_a { n } else { -n }).unwrap_or(DVec2::X)
    };
    Contact { distance_m: d, point_a: best.1, point_b: best.2, normal }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn square(c: DVec2, h: f64) -> Vec<DVec2> {
        convex_hull(&[c + DVec2::new(-h, -h), c + DVec2::new(h, -h), c + DVec2::new(h, h), c + DVec2::new(-h, h)])
    }

    #[test]
    fn the_hull_is_counter_clockwise_without_inner_or_collinear_points() {
        let pts = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(0.5, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
            DVec2::new(0.5, 0.5),
        ];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4, "{h:?}");
        assert!((area_m2(&h) - 1.0).abs() < 1e-12);
        for i in 0..4 {
            let (a, b, c) = (h[i], h[(i + 1) % 4], h[(i + 2) % 4]);
            assert!((b - a).perp_dot(c - b) > 0.0, "counter-clockwise");
        }
    }

    #[test]
    fn signed_distance_is_exact_apart_and_the_penetration_depth_in_overlap() {
        // Apart along x: the gap between the faces.
        let (a, b) = (square(DVec2::ZERO, 1.0), square(DVec2::new(3.5, 0.2), 1.0));
        let c = signed_distance(&a, &b);
        assert!((c.distance_m - 1.5).abs() < 1e-12, "{c:?}");
        assert!((c.normal - DVec2::X).length() < 1e-12);
        // Apart diagonally: corner to corner.
        let b = square(DVec2::new(3.0, 3.0), 1.0);
        let c = signed_distance(&a, &b);
        assert!((c.distance_m - 2f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!((c.point_a - DVec2::new(1.0, 1.0)).length() < 1e-12);
        // Overlap by 0.25 in x (0.5 in y would take longer): depth 0.25.
        let b = square(DVec2::new(1.75, 0.5), 1.0);
        let c = signed_distance(&a, &b);
        assert!((c.distance_m + 0.25).abs() < 1e-12, "{c:?}");
        assert!((c.normal.dot(c.point_b - c.point_a) - c.distance_m).abs() < 1e-12);
        // Symmetric.
        let d = signed_distance(&b, &a);
        assert!((d.distance_m - c.distance_m).abs() < 1e-12);
        // A point against a polygon, outside and inside.
        let c = signed_distance(&a, &[DVec2::new(0.0, 4.0)]);
        assert!((c.distance_m - 3.0).abs() < 1e-12, "{c:?}");
        let c = signed_distance(&a, &[DVec2::new(0.0, 0.6)]);
        assert!((c.distance_m + 0.4).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn signed_distance_matches_a_dense_sampling_of_the_boundaries() {
        // Random convex polygons: the apart distance is the least distance between densely
        // sampled boundary points (within the sampling step).
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let mut poly = |cx: f64| {
                let pts: Vec<DVec2> = (0..7).map(|_| DVec2::new(cx + rnd() - 0.5, rnd() - 0.5)).collect();
                convex_hull(&pts)
            };
            let (a, b) = (poly(0.0), poly(1.2));
            let c = signed_distance(&a, &b);
            let sample = |p: &[DVec2]| -> Vec<DVec2> {
                let n = p.len();
                (0..n).flat_map(|i| (0..400).map(move |k| p[i].lerp(p[(i + 1) % n], k as f64 / 400.0))).collect()
            };
            let (sa, sb) = (sample(&a), sample(&b));
            let overlap = sa.iter().any(|&p| contains(&b, p)) || sb.iter().any(|&p| contains(&a, p));
            if overlap {
                assert!(c.distance_m <= 1e-9, "{c:?}");
                continue;
            }
            let dense = sa.iter().flat_map(|p| sb.iter().map(move |q| (*p - *q).length())).fold(f64::INFINITY, f64::min);
            assert!(c.distance_m <= dense + 1e-12 && c.distance_m >= dense - 0.01, "{} vs {dense}", c.distance_m);
        }
    }

    #[test]
    fn a_cylinder_outline_contains_its_circle_and_a_box_outline_is_its_rectangle() {
        let cyl = ShapePart::at_origin(Shape::Cylinder { radius_m: 0.02, half_height_m: 0.05 });
        let o = outline(std::slice::from_ref(&cyl), &Pose::IDENTITY);
        assert_eq!(o.len(), CIRCLE_SIDES);
        for k in 0..360 {
            let t = (k as f64).to_radians();
            assert!(contains(&o, DVec2::new(t.cos(), t.sin()) * 0.02));
        }
        // On its side (axis along x): a 0.1 × ~0.04 rectangle-like outline.
        let side = Pose::new(DVec3::ZERO, DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2));
        let o = outline(std::slice::from_ref(&cyl), &side);
        let (w, l) = min_width_m(&o);
        assert!((w - 0.04 * 1.0).abs() < 0.002 && (l - 0.1).abs() < 1e-9, "{w} {l}");
        let bx = ShapePart::at_origin(Shape::Box { half_extents_m: DVec3::new(0.125, 0.04, 0.005) });
        let o = outline(std::slice::from_ref(&bx), &Pose::from_xyz_yaw(DVec3::new(1.0, 0.0, 0.0), 0.3));
        assert_eq!(o.len(), 4);
        assert!((area_m2(&o) - 0.25 * 0.08).abs() < 1e-9);
        assert!((min_width_m(&o).0 - 0.08).abs() < 1e-8);
    }
}
