//! Exact validity checks of a hull mesh, used by tests and the oracle comparison.

use crate::predicates::orient3d;
use crate::quickhull::Hull;
use glam::DVec3;
use std::cmp::Ordering;

/// Checks that the mesh is a closed, consistently oriented 2-manifold of Euler characteristic 2
/// without degenerate triangles, and that it is convex with outward faces: every vertex lies on
/// or below every face's plane (exactly). Returns a description of the first violation.
pub fn check_mesh(hull: &Hull) -> Result<(), String> {
    let nv = hull.vertices.len();
    if hull.faces.len() < 4 || nv < 4 {
        return Err(format!(
            "too small: {} vertices, {} faces",
            nv,
            hull.faces.len()
        ));
    }
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(hull.faces.len() * 3);
    for (fi, f) in hull.faces.iter().enumerate() {
        for k in 0..3 {
            if f[k] as usize >= nv {
                return Err(format!("face {fi} has vertex {} out of range", f[k]));
            }
            edges.push((f[k], f[(k + 1) % 3]));
        }
        let [a, b, c] = f.map(|i| hull.vertices[i as usize]);
        if crate::predicates::collinear(a, b, c) {
            return Err(format!("face {fi} is degenerate"));
        }
    }
    edges.sort_unstable();
    for w in edges.windows(2) {
        if w[0] == w[1] {
            return Err(format!("directed edge {:?} used twice", w[0]));
        }
    }
    for &(a, b) in &edges {
        if edges.binary_search(&(b, a)).is_err() {
            return Err(format!("edge {a}->{b} has no twin: mesh is open"));
        }
    }
    let euler = nv as i64 - (edges.len() / 2) as i64 + hull.faces.len() as i64;
    if euler != 2 {
        return Err(format!("Euler characteristic {euler}, expected 2"));
    }
    let mut used = vec![false; nv];
    for f in &hull.faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    if let Some(v) = used.iter().position(|u| !u) {
        return Err(format!("vertex {v} is in no face"));
    }
    check_contains(hull, &hull.vertices)
}

/// Checks exactly that every point lies inside or on the hull (on or below every face plane).
pub fn check_contains(hull: &Hull, points: &[DVec3]) -> Result<(), String> {
    for (fi, f) in hull.faces.iter().enumerate() {
        let [a, b, c] = f.map(|i| hull.vertices[i as usize]);
        let plane = &hull.planes[fi];
        for (i, &p) in points.iter().enumerate() {
            // Cheap float rejection first; only near-plane points go to the exact predicate.
            let d = plane.distance_m(p);
            let scale = p.abs().max_element().max(a.abs().max_element());
            if d < -1e-9 * scale.max(1e-300) {
                continue;
            }
            if orient3d(a, b, c, p) == Ordering::Greater {
                return Err(format!("point {i} {p:?} is outside face {fi}"));
            }
        }
    }
    Ok(())
}
