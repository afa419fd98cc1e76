//! Convex polygons in a plane: the hull of a point set and its area, for the planner's outlines
//! and the simulator's mesh slabs ([`crate::slabs`]). A polygon is counter-clockwise, without
//! repeated or collinear vertices.

use glam::DVec2;

/// The convex hull of `points` (counter-clockwise, collinear and repeated points dropped);
/// Andrew's monotone chain. Fewer than three distinct points give those points.
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    // Rounded to a nanometre first, so that points on one line (a cylinder's cap seen edge-on)
    // are collinear exactly rather than up to rounding noise, which the chain's turn test
    // would misread.
    let snap = |v: f64| (v * 1e9).round() / 1e9;
    let mut p: Vec<DVec2> = points
        .iter()
        .filter(|q| q.is_finite())
        .map(|q| DVec2::new(snap(q.x), snap(q.y)))
        .collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (*a - *b).length_squared() < 1e-24);
    if p.len() < 3 {
        return p;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Area of a polygon (square metres; 0 for a point or a segment).
pub fn area_m2(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum::<f64>().abs() / 2.0
}
