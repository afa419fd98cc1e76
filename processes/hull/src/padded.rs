//! Padded hulls: spatial-hash clustering, an exact hull of the cluster extremes, and a
//! Minkowski sum with a polyhedron that circumscribes a sphere.
//!
//! # Guarantee
//! For every input point `p` and the requested radius `r`, the closed ball `B(p, r)` lies inside
//! the returned hull. How:
//! 1. The points are hashed into a grid of cubic cells of edge `cell_m`. Each cell keeps its
//!    extreme points along ±x, ±y, ±z (at most six). A second pass measures `δ`, the largest
//!    distance from any input point to the nearest point its cell kept (`δ ≤ √3·cell_m`).
//! 2. The exact hull `H` of the kept points is computed; its vertices `V` are what matters.
//! 3. `S` is a polyhedron that *circumscribes* the unit sphere (a Fibonacci point set scaled by
//!    the inverse of its hull's inradius, so every face of `conv(S)` lies outside the sphere).
//!    The result is the exact hull of `v + R·s` for `v ∈ V`, `s ∈ S`, with
//!    `R = (r + δ)·(1 + 1e-9)` plus a rounding margin: `conv(V) ⊕ R·conv(S) ⊇ conv(V) ⊕ B(R)`,
//!    and every `B(p, r)` lies in `B(v_p, r + δ)` for the kept point `v_p` nearest to `p`.
//!
//! Directions `s` that cannot contribute a vertex at `v` (their normal cone in `conv(S)` misses
//! the normal cone of `v` in `H`, tested conservatively: a boundary plane of one cone separates
//! them with a margin) are skipped; this keeps the padded point count near the number of
//! vertices of the sum (on the gear-train groups, every candidate kept is a vertex).
//!
//! The result is over-padded by at most `δ` plus the polyhedron's excess
//! (`R·(circumradius/inradius - 1)` at the polyhedron's corners).

use crate::error::{Degeneracy, HullError};
use crate::quickhull::{check_finite, try_convex_hull, Hull};
use glam::DVec3;

const NONE: u32 = u32::MAX;

/// Parameters of a padded hull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaddingParams {
    /// Padding radius around every input point, in metres (> 0).
    pub radius_m: f64,
    /// Edge of the spatial-hash cells, in metres; `None` means `radius_m / 2`.
    pub cell_m: Option<f64>,
    /// Number of directions of the sphere polyhedron (at least 12).
    pub sphere_directions: usize,
}

impl PaddingParams {
    /// Padding `radius_m` with the default cell size and 48 sphere directions.
    pub fn new(radius_m: f64) -> Self {
        Self {
            radius_m,
            cell_m: None,
            sphere_directions: 48,
        }
    }

    /// The cell edge actually used, in metres.
    pub fn effective_cell_m(&self) -> f64 {
        self.cell_m.unwrap_or(self.radius_m * 0.5)
    }
}

/// A padded hull and the figures of its construction.
#[derive(Debug, Clone, PartialEq)]
pub struct PaddedHull {
    /// The hull; contains `B(p, radius_m)` for every input point `p`.
    pub hull: Hull,
    /// The requested radius, in metres.
    pub radius_m: f64,
    /// `radius_m + δ` (δ: clustering offset), before the polyhedron's scaling, in metres.
    pub effective_radius_m: f64,
    /// Largest distance from an input point to the nearest point its cell kept, in metres.
    pub cluster_offset_m: f64,
    /// Number of occupied cells.
    pub cells: usize,
    /// Number of points kept by the clustering.
    pub kept_points: usize,
}

/// Unit directions of a polyhedron circumscribing the unit sphere, and the largest angle
/// between a direction and the normal of a face it belongs to (bounds its normal cone).
#[derive(Debug, Clone)]
pub struct SpherePolyhedron {
    /// Vertices, scaled so that every face of their hull lies at distance ≥ 1 from the origin.
    pub vertices: Vec<DVec3>,
    /// Upper bound on the angular radius of each vertex's normal cone, in radians.
    pub cone_radius_rad: f64,
    /// The normal fan of the polyhedron, for the exact-cone pruning of Minkowski candidates
    /// (`None` when its hull has sliver faces, whose float normals are unreliable).
    fan: Option<NormalFan>,
}

/// Per vertex `s` of the sphere polyhedron: the unit normals of its faces (they span its
/// normal cone) and the unit edge directions `s - s'` to its neighbours (the cone lies in
/// `d·(s - s') ≥ 0` for each).
#[derive(Debug, Clone)]
struct NormalFan {
    corners: Vec<Vec<DVec3>>,
    edges: Vec<Vec<DVec3>>,
}

impl NormalFan {
    fn of(hull: &Hull) -> Option<Self> {
        if hull.sliver.iter().any(|&s| s) {
            return None;
        }
        let n = hull.vertices.len();
        let mut corners = vec![Vec::new(); n];
        let mut edges = vec![Vec::new(); n];
        for (f, pl) in hull.faces.iter().zip(&hull.planes) {
            for k in 0..3 {
                let (a, b) = (f[k] as usize, f[(k + 1) % 3] as usize);
                corners[a].push(pl.normal);
                // Each edge a→b appears once per orientation over the closed mesh.
                edges[a].push((hull.vertices[a] - hull.vertices[b]).try_normalize()?);
            }
        }
        Some(Self { corners, edges })
    }
}

impl SpherePolyhedron {
    /// A Fibonacci-lattice polyhedron with `n ≥ 12` vertices that circumscribes the unit sphere.
    pub fn try_new(n: usize) -> Result<Self, HullError> {
        if !(12..=100_000).contains(&n) {
            return Err(HullError::InvalidParameter(format!(
                "sphere directions must be in 12..=100000, got {n}"
            )));
        }
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let dirs: Vec<DVec3> = (0..n)
            .map(|i| {
                let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let t = golden * i as f64;
                DVec3::new(r * t.cos(), r * t.sin(), z)
            })
            .collect();
        let hull = try_convex_hull(&dirs)?;
        // Inradius: smallest distance of a face plane from the origin (computed per face
        // from its vertices; the plane offsets are conservative maxima, so use the minimum
        // over vertices for a safe under-estimate).
        let mut inradius = f64::INFINITY;
        let mut cone = 0.0f64;
        for (f, pl) in hull.faces.iter().zip(&hull.planes) {
            let d = f
                .iter()
                .map(|&v| pl.normal.dot(hull.vertices[v as usize]))
                .fold(f64::INFINITY, f64::min);
            inradius = inradius.min(d);
            for &v in f {
                let s = hull.vertices[v as usize];
                cone = cone.max(s.dot(pl.normal).clamp(-1.0, 1.0).acos());
            }
        }
        if inradius.is_nan() || inradius <= 0.5 || hull.vertices.len() != n {
            return Err(HullError::Internal("sphere polyhedron is degenerate"));
        }
        let scale = (1.0 + 1e-12) / inradius;
        // Vertex `i` of the hull is `dirs[i]` (all are vertices, in input order).
        let fan = (hull
            .input_index
            .iter()
            .enumerate()
            .all(|(i, &k)| k as usize == i))
        .then(|| NormalFan::of(&hull))
        .flatten();
        Ok(Self {
            vertices: dirs.iter().map(|&d| d * scale).collect(),
            cone_radius_rad: cone + 1e-9,
            fan,
        })
    }
}

/// Open-addressing grid hash from cell coordinates to cluster ids (deterministic).
struct CellTable {
    keys: Vec<[i64; 3]>,
    slots: Vec<u32>,
    mask: usize,
}

impl CellTable {
    fn with_capacity(n: usize) -> Self {
        let cap = (2 * n.max(8)).next_power_of_two();
        Self {
            keys: Vec::new(),
            slots: vec![NONE; cap],
            mask: cap - 1,
        }
    }

    #[inline]
    fn hash(k: [i64; 3]) -> u64 {
        let h = (k[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (k[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ (k[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
        h ^ (h >> 29)
    }

    /// The cluster id of `k`, inserting it when new; second value: whether it was new.
    #[inline]
    fn get_or_insert(&mut self, k: [i64; 3]) -> (u32, bool) {
        let mut i = Self::hash(k) as usize & self.mask;
        loop {
            let s = self.slots[i];
            if s == NONE {
                let id = self.keys.len() as u32;
                self.slots[i] = id;
                self.keys.push(k);
                return (id, true);
            }
            if self.keys[s as usize] == k {
                return (s, false);
            }
            i = (i + 1) & self.mask;
        }
    }
}

/// Result of spatial-hash clustering.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// Kept input indices, ascending, without repeats.
    pub kept: Vec<u32>,
    /// Largest distance from an input point to the nearest kept point of its cell, in metres.
    pub offset_m: f64,
    /// Number of occupied cells.
    pub cells: usize,
}

/// Spatial-hash clustering with cells of edge `cell_m`: per cell the extreme points along
/// ±x, ±y, ±z are kept, and the largest distance of a dropped point to its cell's nearest
/// kept point is measured. O(n).
pub fn try_cluster(points: &[DVec3], cell_m: f64) -> Result<Clustering, HullError> {
    let cells = try_assign_cells(points, cell_m)?;
    let mut extremes: Vec<[u32; 6]> = vec![[NONE; 6]; cells.count];
    for (i, (p, &c)) in points.iter().zip(&cells.cell_of).enumerate() {
        let i = i as u32;
        let e = &mut extremes[c as usize];
        if e[0] == NONE {
            *e = [i; 6];
            continue;
        }
        for axis in 0..3 {
            if p[axis] < points[e[2 * axis] as usize][axis] {
                e[2 * axis] = i;
            }
            if p[axis] > points[e[2 * axis + 1] as usize][axis] {
                e[2 * axis + 1] = i;
            }
        }
    }
    Ok(finish_clustering(points, &cells.cell_of, &extremes))
}

/// Cell of every point, as dense ids in order of first occurrence.
pub(crate) struct CellAssignment {
    pub(crate) cell_of: Vec<u32>,
    pub(crate) count: usize,
}

/// Hashes every point into its grid cell (checks the input and the cell size).
pub(crate) fn try_assign_cells(points: &[DVec3], cell_m: f64) -> Result<CellAssignment, HullError> {
    check_finite(points)?;
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return Err(HullError::InvalidParameter(format!(
            "cell size must be positive and finite, got {cell_m}"
        )));
    }
    let inv = 1.0 / cell_m;
    let mut table = CellTable::with_capacity(points.len() / 4);
    let mut cell_of = Vec::with_capacity(points.len());
    for p in points {
        let q = (*p * inv).floor();
        if q.abs().max_element() > 9.0e15 {
            return Err(HullError::InvalidParameter(format!(
                "cell size {cell_m} m is too small for coordinates of {:e} m",
                p.abs().max_element()
            )));
        }
        let key = [q.x as i64, q.y as i64, q.z as i64];
        if table.keys.len() * 2 >= table.slots.len() {
            // Grow: rehash all keys (ids are unchanged, so the result stays deterministic).
            let mut bigger = CellTable::with_capacity(table.slots.len());
            for &k in &table.keys {
                bigger.get_or_insert(k);
            }
            table = bigger;
        }
        cell_of.push(table.get_or_insert(key).0);
    }
    Ok(CellAssignment {
        count: table.keys.len(),
        cell_of,
    })
}

/// Kept points and the measured offset, from each cell's extremes (`[-x, +x, -y, +y, -z, +z]`
/// input indices; the smallest index among equal extremes).
pub(crate) fn finish_clustering(
    points: &[DVec3],
    cell_of: &[u32],
    extremes: &[[u32; 6]],
) -> Clustering {
    let mut offset2 = 0.0f64;
    for (p, &c) in points.iter().zip(cell_of) {
        let e = &extremes[c as usize];
        let d2 = e
            .iter()
            .map(|&k| p.distance_squared(points[k as usize]))
            .fold(f64::INFINITY, f64::min);
        offset2 = offset2.max(d2);
    }
    let mut kept: Vec<u32> = extremes.iter().flatten().copied().collect();
    kept.sort_unstable();
    kept.dedup();
    Clustering {
        kept,
        // Round up: a tiny relative margin covers the rounding of the distance itself.
        offset_m: offset2.sqrt() * (1.0 + 1e-12),
        cells: extremes.len(),
    }
}

/// The padded hull of `points`: contains the ball of radius `params.radius_m` around every
/// input point (see the module documentation for the exact guarantee). Degenerate inputs
/// (a single point, a line, a plane) still give a full 3D hull.
pub fn try_padded_hull(points: &[DVec3], params: &PaddingParams) -> Result<PaddedHull, HullError> {
    padded_hull_with(points, params, try_cluster, try_convex_hull)
}

/// [`try_padded_hull`] with the clustering step and the exact hull supplied (CPU or GPU).
pub(crate) fn padded_hull_with(
    points: &[DVec3],
    params: &PaddingParams,
    cluster: impl FnOnce(&[DVec3], f64) -> Result<Clustering, HullError>,
    hull_of: impl Fn(&[DVec3]) -> Result<Hull, HullError>,
) -> Result<PaddedHull, HullError> {
    check_finite(points)?;
    if points.is_empty() {
        return Err(HullError::Degenerate(Degeneracy::Empty));
    }
    let r = params.radius_m;
    if !(r.is_finite() && r > 0.0) {
        return Err(HullError::InvalidParameter(format!(
            "padding radius must be positive and finite, got {r}"
        )));
    }
    let sphere = SpherePolyhedron::try_new(params.sphere_directions)?;
    let clustering = cluster(points, params.effective_cell_m())?;
    let kept: Vec<DVec3> = clustering
        .kept
        .iter()
        .map(|&i| points[i as usize])
        .collect();
    let effective = r + clustering.offset_m;
    let max_abs = kept
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
    // Margin for the rounding of `v + R·s` (each coordinate off by at most ~2 ulps).
    let radius = effective * (1.0 + 1e-9) + 8.0 * f64::EPSILON * max_abs;
    let padded = minkowski_points(&kept, &sphere, radius, &hull_of)?;
    let hull = hull_of(&padded)?;
    Ok(PaddedHull {
        hull,
        radius_m: r,
        effective_radius_m: effective,
        cluster_offset_m: clustering.offset_m,
        cells: clustering.cells,
        kept_points: kept.len(),
    })
}

/// Points whose hull is `conv(points) ⊕ radius·conv(S)`: each hull vertex of `points` plus the
/// directions of `S` whose normal cone can meet the vertex's normal cone.
/// `hull_of` computes exact hulls (CPU or GPU).
fn minkowski_points(
    points: &[DVec3],
    sphere: &SpherePolyhedron,
    radius: f64,
    hull_of: impl Fn(&[DVec3]) -> Result<Hull, HullError>,
) -> Result<Vec<DVec3>, HullError> {
    let mut out = Vec::new();
    let base = match hull_of(points) {
        Ok(h) => h,
        Err(HullError::Degenerate(_)) => {
            // No 3D hull: every point with every direction (such inputs are small after
            // clustering in practice).
            let mut uniq = points.to_vec();
            uniq.sort_unstable_by(|a, b| {
                a.to_array()
                    .partial_cmp(&b.to_array())
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
            uniq.dedup();
            for v in uniq {
                out.extend(sphere.vertices.iter().map(|&s| v + s * radius));
            }
            return Ok(out);
        }
        Err(e) => return Err(e),
    };
    Ok(minkowski_of_hull(&base, sphere, radius))
}

/// Points whose hull is `hull ⊕ radius·conv(S)` (see [`minkowski_points`]): each vertex `v`
/// takes the directions whose normal cone can meet `v`'s normal cone (the cone spanned by its
/// faces' normals): not separated by a boundary plane of either cone with a margin, or, when
/// the polyhedron's normal fan is unavailable, within a cap around the direction.
pub(crate) fn minkowski_of_hull(base: &Hull, sphere: &SpherePolyhedron, radius: f64) -> Vec<DVec3> {
    minkowski_pairs(base, sphere)
        .into_iter()
        .map(|(v, s)| base.vertices[v as usize] + sphere.vertices[s as usize] * radius)
        .collect()
}

/// Sine of the angle by which two normal cones must be apart for a Minkowski pair to be
/// dropped (covers the rounding of the float normals and edge directions with a wide margin).
const CONE_MARGIN: f64 = 1e-6;

/// The `(vertex of base, vertex of S)` pairs that [`minkowski_of_hull`] keeps, in the order
/// it emits them. The pairs do not depend on the radius: the normal fan of
/// `base ⊕ λ·conv(S)` is the same for every `λ > 0`.
pub(crate) fn minkowski_pairs(base: &Hull, sphere: &SpherePolyhedron) -> Vec<(u32, u32)> {
    let mut out = Vec::with_capacity(base.vertices.len() * 4);
    // Incident face normals per vertex.
    let nv = base.vertices.len();
    let mut start = vec![0usize; nv + 1];
    for f in &base.faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..nv {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut inc = vec![0u32; base.faces.len() * 3];
    for (fi, f) in base.faces.iter().enumerate() {
        for &v in f {
            inc[fill[v as usize]] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    let dirs: Vec<DVec3> = sphere.vertices.iter().map(|s| s.normalize()).collect();
    // A direction's normal cone lies in the cap of angular radius `cone` around it; slack
    // covers the rounding of the float normals.
    let cone = sphere.cone_radius_rad + 1e-6;
    let (cos_cone, sin_cone) = (cone.cos(), cone.sin());
    let mut normals: Vec<DVec3> = Vec::new();
    let mut arcs: Vec<(DVec3, DVec3, DVec3)> = Vec::new();
    let mut edges: Vec<DVec3> = Vec::new();
    for v in 0..nv {
        let incident = &inc[start[v]..start[v + 1]];
        // A sliver's normal is only approximate: such vertices take every direction.
        let near_sliver = incident.iter().any(|&f| base.sliver[f as usize]);
        normals.clear();
        arcs.clear();
        edges.clear();
        let p = base.vertices[v];
        for &f in incident {
            normals.push(base.planes[f as usize].normal);
            // The edge leaving `v` in this face: every neighbour once over the closed mesh.
            let face = base.faces[f as usize];
            if let Some(k) = face.iter().position(|&x| x as usize == v) {
                let w = base.vertices[face[(k + 1) % 3] as usize];
                if let Some(e) = (p - w).try_normalize() {
                    edges.push(e);
                }
            }
        }
        // The vertex's normal cone is spanned by its faces' normals; its boundary arcs join
        // the normals of faces that share an edge at the vertex. With the polyhedron's normal
        // fan only whether there is an arc matters (the exact-cone test decides), so the
        // search stops at the first.
        let only_any = sphere.fan.is_some();
        'arcs: for (i, &f) in incident.iter().enumerate() {
            let face = base.faces[f as usize];
            let Some(k) = face.iter().position(|&x| x as usize == v) else {
                continue;
            };
            let next = face[(k + 1) % 3];
            for (j, &g) in incident.iter().enumerate() {
                let other = base.faces[g as usize];
                let shares = (0..3).any(|m| other[m] == next && other[(m + 1) % 3] as usize == v);
                if j != i && shares {
                    let (a, b) = (normals[i], normals[j]);
                    let n = a.cross(b);
                    let len = n.length();
                    if len > 1e-12 {
                        arcs.push((a, b, n / len));
                        if only_any {
                            break 'arcs;
                        }
                    }
                }
            }
        }
        let mean = normals.iter().fold(DVec3::ZERO, |s, &n| s + n);
        // The cone (the spherical hull of its normals) lies in the cap around the normalised
        // mean that holds every normal; a direction farther than that cap's radius plus `cone`
        // from the mean cannot be needed. `None`: no usable cap (the test below decides).
        let prefilter_cos = mean.try_normalize().and_then(|c| {
            let min_dot = normals.iter().fold(1.0f64, |m, n| m.min(n.dot(c)));
            let alpha = min_dot.clamp(-1.0, 1.0).acos() + cone + 1e-9;
            (alpha < std::f64::consts::FRAC_PI_2).then(|| (c, alpha.cos()))
        });
        let needed = |d: DVec3| -> bool {
            if let Some((c, cos_alpha)) = prefilter_cos {
                if c.dot(d) < cos_alpha {
                    return false;
                }
            }
            // Within the cap of a normal, or of an arc, or inside the cone.
            if normals.iter().any(|n| n.dot(d) >= cos_cone) {
                return true;
            }
            let mut inside = !arcs.is_empty();
            for &(a, b, n) in &arcs {
                let h = d.dot(n);
                // Angular distance to the arc's great circle is asin(|h|); the nearest point
                // of the circle lies on the arc when it is between a and b.
                if h.abs() <= sin_cone {
                    let q = d - n * h;
                    if a.cross(q).dot(n) >= 0.0 && q.cross(b).dot(n) >= 0.0 {
                        return true;
                    }
                }
                // Same side of the arc's plane as the cone's interior.
                if (h > 0.0) != (mean.dot(n) > 0.0) {
                    inside = false;
                }
            }
            inside
        };
        // Exact-cone test: `v + s` is a vertex of the sum only if the normal cones of `v` and
        // `s` share interior directions. They certainly do not when a plane through the origin
        // separates them with margin; for two cones in a common hemisphere such a plane, if any,
        // is a boundary plane of one of them (`d·(v - w) = 0` for an edge `v w`, or
        // `d·(s - s') = 0` for an edge `s s'` of the polyhedron). Pairs whose cones touch
        // within the margin are kept.
        let separated = |s: usize| -> bool {
            let Some(fan) = &sphere.fan else {
                return false;
            };
            fan.edges[s]
                .iter()
                .any(|e| normals.iter().all(|n| n.dot(*e) < -CONE_MARGIN))
                || edges
                    .iter()
                    .any(|e| fan.corners[s].iter().all(|m| m.dot(*e) < -CONE_MARGIN))
        };
        let cheap_reject =
            |d: DVec3| matches!(prefilter_cos, Some((c, cos_alpha)) if c.dot(d) < cos_alpha);
        for (s, d) in dirs.iter().enumerate() {
            let keep = near_sliver
                || arcs.is_empty()
                || match sphere.fan {
                    // The exact-cone test decides alone (the cap tests keep a superset).
                    Some(_) => !cheap_reject(*d) && !separated(s),
                    None => needed(*d),
                };
            if keep {
                out.push((v as u32, s as u32));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sorted coordinates of a hull's vertices, bit for bit.
    fn vertex_set(h: &Hull) -> Vec<[u64; 3]> {
        let mut v: Vec<[u64; 3]> = h
            .vertices
            .iter()
            .map(|p| p.to_array().map(f64::to_bits))
            .collect();
        v.sort_unstable();
        v
    }

    /// A gear-like prism (flat faces, teeth on the rim), turned and moved off the axes.
    fn gear(teeth: usize, radius_m: f64, turn: DQuat) -> Vec<DVec3> {
        let n = teeth * 4;
        let mut v = Vec::new();
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let r = if (i / 2) % 2 == 0 {
                radius_m
            } else {
                radius_m * 0.85
            };
            for z in [-0.004, 0.006] {
                v.push(
                    turn * DVec3::new(r * a.cos(), r * a.sin(), z) + DVec3::new(0.31, -0.12, 0.05),
                );
            }
        }
        v
    }

    use glam::DQuat;

    #[test]
    fn pruned_minkowski_candidates_give_the_hull_of_all_pairs() {
        // Pseudo-random cloud (deterministic LCG), a box with faces parallel to nothing in
        // particular, and gears (large flat faces, many nearly parallel rim faces).
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let cloud: Vec<DVec3> = (0..300)
            .map(|_| DVec3::new(next(), next(), next()))
            .collect();
        let boxy: Vec<DVec3> = (0..8)
            .map(|k| {
                DVec3::new(
                    if k & 1 == 0 { -0.1 } else { 0.2 },
                    if k & 2 == 0 { -0.05 } else { 0.05 },
                    if k & 4 == 0 { 0.0 } else { 0.3 },
                )
            })
            .collect();
        let bases = [
            cloud,
            boxy,
            gear(20, 0.03, DQuat::IDENTITY),
            gear(
                16,
                0.05,
                DQuat::from_rotation_x(1.2) * DQuat::from_rotation_z(0.3),
            ),
        ];
        for n in [12, 32, 48] {
            let sphere = SpherePolyhedron::try_new(n).unwrap_or_else(|e| panic!("{e}"));
            assert!(sphere.fan.is_some(), "{n} directions: no normal fan");
            for (b, pts) in bases.iter().enumerate() {
                let base = try_convex_hull(pts).unwrap_or_else(|e| panic!("{e}"));
                let radius = 0.01;
                let pruned = minkowski_of_hull(&base, &sphere, radius);
                let all: Vec<DVec3> = base
                    .vertices
                    .iter()
                    .flat_map(|&v| sphere.vertices.iter().map(move |&s| v + s * radius))
                    .collect();
                let ours = try_convex_hull(&pruned).unwrap_or_else(|e| panic!("{e}"));
                let reference = try_convex_hull(&all).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(
                    vertex_set(&ours),
                    vertex_set(&reference),
                    "base {b}, {n} directions: {} of {} candidates kept",
                    pruned.len(),
                    all.len()
                );
                // The exact-cone test keeps few more candidates than there are vertices (the
                // cap test alone kept ≈5 times as many on the gear-train groups).
                assert!(
                    pruned.len() < 2 * reference.vertices.len(),
                    "base {b}, {n} directions: {} candidates for {} vertices",
                    pruned.len(),
                    reference.vertices.len()
                );
            }
        }
    }
}
