//! A mesh's contact pieces as a stack of convex slabs along its own z: between every two
//! neighbouring heights at which the mesh has vertices, the convex hull of its side faces there.
//!
//! MuJoCo collides a mesh as its convex hull. For a part made of stacked prisms (a screw: a
//! hexagonal head on a round shaft; a pin, a stepped shaft) the hull is a frustum from the head
//! to the tip: fingers closing on the shaft meet a slanted face that pushes the part out of
//! their grip, and it rests on the hull's edge. The slabs are the head and the shaft themselves.
//!
//! Each slab lies inside the mesh's hull, and together they contain the solid (within a slab,
//! every cross-section of the solid is bounded by the side faces that cross it), so they are
//! never a worse approximation than the hull: a slab whose cross-section is not convex is
//! filled in, as the hull is.

use glam::{DVec2, DVec3};
use tandem_journal::geometry::TriMesh;

use crate::polygon::{area_m2, convex_hull};
use crate::shape::{Shape, ShapePart};

/// Most slabs a mesh is cut into; a mesh with vertices at more heights than this (a rotated
/// or free-form mesh) keeps its hull.
pub const MAX_SLABS: usize = 8;

/// The convex slabs of `mesh` along its z (see the module docs), or `None` when it has vertices
/// at fewer than three heights (the hull is already one slab) or at more than
/// [`MAX_SLABS`]` + 1`.
pub fn convex_slabs(mesh: &TriMesh) -> Option<Vec<ShapePart>> {
    if mesh.vertices.is_empty() || !mesh.vertices.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eps = tolerance_m(&mesh.vertices);
    let levels = heights(&mesh.vertices, eps);
    if levels.len() < 3 || levels.len() > MAX_SLABS + 1 {
        return None;
    }
    let mut rims: Vec<(Vec<DVec2>, Vec<DVec2>)> = vec![(Vec::new(), Vec::new()); levels.len() - 1];
    for t in &mesh.triangles {
        let tri = t.map(|i| mesh.vertices.get(i as usize).copied());
        let [Some(a), Some(b), Some(c)] = tri else { return None };
        let (lo, hi) = (a.z.min(b.z).min(c.z), a.z.max(b.z).max(c.z));
        if hi - lo < eps {
            continue; // a horizontal face: a cap or a shoulder, not a side
        }
        for (k, rim) in rims.iter_mut().enumerate() {
            let (z0, z1) = (levels[k], levels[k + 1]);
            if z0 < lo - eps || z1 > hi + eps {
                continue;
            }
            for p in clip_to_slab(&[a, b, c], z0, z1) {
                if (p.z - z0).abs() < eps {
                    rim.0.push(p.truncate());
                } else {
                    rim.1.push(p.truncate());
                }
            }
        }
    }
    rims.iter()
        .enumerate()
        .map(|(k, (bottom, top))| slab(hull_2d(bottom)?, hull_2d(top)?, levels[k], levels[k + 1]))
        .collect()
}

/// The slab between `bottom` at `z0` and `top` at `z1` (convex polygons): its vertices and its
/// volume by the prismatoid rule (exact for the hull of two parallel polygons, whose middle
/// section is their Minkowski average).
fn slab(bottom: Vec<DVec2>, top: Vec<DVec2>, z0: f64, z1: f64) -> Option<ShapePart> {
    let mid: Vec<DVec2> = bottom.iter().flat_map(|&b| top.iter().map(move |&t| (b + t) / 2.0)).collect();
    let volume_m3 = (z1 - z0) / 6.0 * (area_m2(&bottom) + 4.0 * area_m2(&hull_2d(&mid)?) + area_m2(&top));
    let vertices_m = bottom
        .iter()
        .map(|p| p.extend(z0))
        .chain(top.iter().map(|p| p.extend(z1)))
        .collect();
    Some(ShapePart::at_origin(Shape::ConvexMesh { vertices_m, volume_m3 }))
}

/// A tolerance for "the same height": a millionth of the mesh's size, at least a nanometre.
fn tolerance_m(vertices: &[DVec3]) -> f64 {
    let (lo, hi) = vertices.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    ((hi - lo).length() * 1e-6).max(1e-9)
}

/// The distinct heights of `vertices`, ascending (heights within `eps` merged).
fn heights(vertices: &[DVec3], eps: f64) -> Vec<f64> {
    let mut z: Vec<f64> = vertices.iter().map(|v| v.z).collect();
    z.sort_by(f64::total_cmp);
    let mut levels: Vec<f64> = Vec::new();
    for v in z {
        if levels.last().is_none_or(|&l| v - l >= eps) {
            levels.push(v);
        }
    }
    levels
}

/// The polygon `poly` clipped to `z0 <= z <= z1` (Sutherland–Hodgman on the two planes).
fn clip_to_slab(poly: &[DVec3], z0: f64, z1: f64) -> Vec<DVec3> {
    let above = clip(poly, |p| p.z - z0);
    clip(&above, |p| z1 - p.z)
}

/// The part of `poly` where `side` is not negative.
fn clip(poly: &[DVec3], side: impl Fn(DVec3) -> f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(poly.len() + 1);
    for (i, &p) in poly.iter().enumerate() {
        let q = poly[(i + 1) % poly.len()];
        let (sp, sq) = (side(p), side(q));
        if sp >= 0.0 {
            out.push(p);
        }
        if (sp >= 0.0) != (sq >= 0.0) {
            out.push(p + (q - p) * (sp / (sp - sq)));
        }
    }
    out
}

/// The convex hull of `points` ([`convex_hull`]); `None` when it has no area.
fn hull_2d(points: &[DVec2]) -> Option<Vec<DVec2>> {
    let hull = convex_hull(points);
    (hull.len() >= 3 && area_m2(&hull) > 0.0).then_some(hull)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn screw() -> TriMesh {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/meshes/screw.obj");
        TriMesh::try_load(&path, 1.0).expect("the bundled screw mesh loads")
    }

    fn piece(p: &ShapePart) -> (&[DVec3], f64) {
        match &p.shape {
            Shape::ConvexMesh { vertices_m, volume_m3 } => (vertices_m, *volume_m3),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_screw_is_its_shaft_and_its_head() {
        let mesh = screw();
        let slabs = convex_slabs(&mesh).expect("the screw is cut into slabs");
        assert_eq!(slabs.len(), 2);
        let radius = |vs: &[DVec3]| vs.iter().map(|v| v.truncate().length()).fold(0.0, f64::max);
        let (shaft, v_shaft) = piece(&slabs[0]);
        let (head, v_head) = piece(&slabs[1]);
        // the shaft: 16 sides of radius 2.5 mm from the tip (z −20 mm) to the head (z 0)
        assert!((radius(shaft) - 0.0025).abs() < 1e-6, "{}", radius(shaft));
        assert_eq!(shaft.len(), 32);
        assert!(shaft.iter().all(|v| v.z <= 1e-9));
        // the head: a hexagon 6 mm to its corners, 4 mm thick
        assert!((radius(head) - 0.006).abs() < 1e-6, "{}", radius(head));
        assert_eq!(head.len(), 12);
        // prisms: the slabs' volumes add up to the mesh's
        let total = v_shaft + v_head;
        let v_mesh = mesh.volume_m3().abs();
        assert!((total - v_mesh).abs() < 1e-6 * v_mesh, "{total} vs {v_mesh}");
    }

    #[test]
    fn a_frustum_slab_has_the_prismatoid_volume() {
        // a square frustum (2 × 2 at the bottom, 1 × 1 at the top, height 1) on a 2 × 2 × 1 box
        let sq = |h: f64, z: f64| [DVec3::new(-h, -h, z), DVec3::new(h, -h, z), DVec3::new(h, h, z), DVec3::new(-h, h, z)];
        let (b, m, t) = (sq(1.0, 0.0), sq(1.0, 1.0), sq(0.5, 2.0));
        let vertices: Vec<DVec3> = b.iter().chain(&m).chain(&t).copied().collect();
        let mut triangles = Vec::new();
        for (lo, hi) in [(0u32, 4u32), (4, 8)] {
            for i in 0..4 {
                let j = (i + 1) % 4;
                triangles.push([lo + i, lo + j, hi + j]);
                triangles.push([lo + i, hi + j, hi + i]);
            }
        }
        triangles.push([0, 2, 1]);
        triangles.push([0, 3, 2]);
        triangles.push([8, 9, 10]);
        triangles.push([8, 10, 11]);
        let slabs = convex_slabs(&TriMesh { vertices, triangles }).expect("the box and frustum are cut into slabs");
        let (_, v_box) = piece(&slabs[0]);
        let (_, v_frustum) = piece(&slabs[1]);
        assert!((v_box - 4.0).abs() < 1e-12, "{v_box}");
        assert!((v_frustum - 7.0 / 3.0).abs() < 1e-12, "{v_frustum}");
    }

    #[test]
    fn a_mesh_at_two_heights_or_at_many_keeps_its_hull() {
        let mesh = screw();
        let flat = TriMesh {
            vertices: mesh.vertices.iter().map(|v| DVec3::new(v.x, v.y, v.z.max(0.0))).collect(),
            triangles: mesh.triangles.clone(),
        };
        assert!(convex_slabs(&flat).is_none());
        // turned about x, every vertex at its own height
        let q = glam::DQuat::from_rotation_x(0.3);
        let turned = TriMesh { vertices: mesh.vertices.iter().map(|v| q * *v).collect(), triangles: mesh.triangles.clone() };
        assert!(convex_slabs(&turned).is_none());
    }
}
