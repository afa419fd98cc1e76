//! The hull as a polytope: vertices, outward faces, their supporting planes and volume.

use glam::DVec3;

/// A face's outward unit normal and offset: `normal · x = offset_m` on the face's plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Outward unit normal.
    pub normal: DVec3,
    /// Signed distance of the plane from the origin along `normal`, in metres.
    pub offset_m: f64,
}

impl Plane {
    /// Signed distance of `p` from the plane (positive outside), in metres.
    #[inline]
    pub fn distance_m(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset_m
    }
}

/// A closed, outward-oriented triangle mesh that bounds a convex polytope.
#[derive(Debug, Clone, PartialEq)]
pub struct Hull {
    /// Vertex coordinates, in metres.
    pub vertices: Vec<DVec3>,
    /// For each vertex, the index of the input point it came from (ascending).
    pub input_index: Vec<u32>,
    /// Triangles as indices into `vertices`, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
    /// One supporting plane per face (same order as `faces`); for a sliver face (nearly
    /// collinear vertices, whose float normal is unreliable) the plane of the nearest
    /// well-shaped face, which supports the polytope along the shared edge.
    pub planes: Vec<Plane>,
    /// Whether each face is a sliver (the sine of its best angle below 1e-7).
    pub sliver: Vec<bool>,
    /// Enclosed volume, in cubic metres.
    pub volume_m3: f64,
}

impl Hull {
    /// Builds a hull from vertices and outward faces, computing planes and volume.
    pub(crate) fn from_parts(
        vertices: Vec<DVec3>,
        input_index: Vec<u32>,
        faces: Vec<[u32; 3]>,
    ) -> Self {
        Self::from_parts_scaled(vertices, None, input_index, faces)
    }

    /// Like [`Hull::from_parts`]; `scaled` holds the vertices multiplied by `2^k` (exactly)
    /// when the raw coordinates would overflow or underflow in products.
    pub(super) fn from_parts_scaled(
        vertices: Vec<DVec3>,
        scaled: Option<(Vec<DVec3>, i32)>,
        input_index: Vec<u32>,
        faces: Vec<[u32; 3]>,
    ) -> Self {
        let (work, k) = match &scaled {
            Some((v, k)) => (v.as_slice(), *k),
            None => (vertices.as_slice(), 0),
        };
        let unscale = 2f64.powi(-k);
        let origin = work.first().copied().unwrap_or(DVec3::ZERO);
        let mut volume6 = 0.0;
        let mut planes = Vec::with_capacity(faces.len());
        let mut sliver = vec![false; faces.len()];
        for (fi, f) in faces.iter().enumerate() {
            let [a, b, c] = f.map(|i| work[i as usize]);
            volume6 += (a - origin).dot((b - origin).cross(c - origin));
            // The cross product is best conditioned at the corner opposite the longest edge.
            let (la, lb, lc) = (
                b.distance_squared(c),
                c.distance_squared(a),
                a.distance_squared(b),
            );
            let (u, v) = if la >= lb && la >= lc {
                (b - a, c - a)
            } else if lb >= lc {
                (c - b, a - b)
            } else {
                (a - c, b - c)
            };
            let n = u.cross(v);
            // Sine of the corner's angle, squared (NaN for a zero edge).
            let sine2 = n.length_squared() / (u.length_squared() * v.length_squared());
            sliver[fi] = sine2.is_nan() || sine2 < SLIVER_SINE * SLIVER_SINE;
            let normal = n.normalize_or_zero();
            // Offset from the vertex farthest along the normal, so that every vertex of this
            // face is on or inside the plane despite rounding.
            let offset_m = normal.dot(a).max(normal.dot(b)).max(normal.dot(c));
            planes.push(Plane { normal, offset_m });
        }
        if sliver.iter().any(|&s| s) {
            repair_sliver_planes(work, &faces, &sliver, &mut planes);
        }
        for pl in &mut planes {
            pl.offset_m *= unscale;
        }
        Self {
            vertices,
            input_index,
            faces,
            planes,
            sliver,
            volume_m3: volume6 / 6.0 * unscale * unscale * unscale,
        }
    }

    /// This hull moved rigidly: `rotation` (a unit quaternion), then `translation`, in metres.
    /// The triangles, sliver flags and volume stay; each plane's normal is turned and its
    /// offset moved, then raised if needed so that the face's moved vertices are on or inside
    /// it despite rounding (as [`Hull::from_parts`] makes them).
    pub(crate) fn moved(&self, rotation: glam::DQuat, translation: DVec3) -> Hull {
        let vertices: Vec<DVec3> = self.vertices.iter().map(|&v| translation + rotation * v).collect();
        let planes = self
            .planes
            .iter()
            .zip(&self.faces)
            .map(|(pl, f)| {
                let normal = rotation * pl.normal;
                let offset_m = f
                    .iter()
                    .fold(pl.offset_m + normal.dot(translation), |o, &i| o.max(normal.dot(vertices[i as usize])));
                Plane { normal, offset_m }
            })
            .collect();
        Hull {
            vertices,
            input_index: self.input_index.clone(),
            faces: self.faces.clone(),
            planes,
            sliver: self.sliver.clone(),
            volume_m3: self.volume_m3,
        }
    }

    /// Number of edges (each shared by two faces).
    pub fn edge_count(&self) -> usize {
        self.faces.len() * 3 / 2
    }
}

/// Faces whose best-conditioned corner has a sine below this are slivers.
const SLIVER_SINE: f64 = 1e-7;

/// Replaces each sliver's plane by the plane of the nearest non-sliver face (breadth-first
/// over shared edges), with the offset raised to cover the sliver's vertices.
fn repair_sliver_planes(work: &[DVec3], faces: &[[u32; 3]], sliver: &[bool], planes: &mut [Plane]) {
    let key = |a: u32, b: u32| (u64::from(a) << 32) | u64::from(b);
    let mut edges: Vec<(u64, u32)> = Vec::with_capacity(faces.len() * 3);
    for (fi, f) in faces.iter().enumerate() {
        for k in 0..3 {
            edges.push((key(f[k], f[(k + 1) % 3]), fi as u32));
        }
    }
    edges.sort_unstable();
    let twin = |a: u32, b: u32| -> Option<usize> {
        edges
            .binary_search_by_key(&key(b, a), |e| e.0)
            .ok()
            .map(|i| edges[i].1 as usize)
    };
    for (fi, f) in faces.iter().enumerate() {
        if !sliver[fi] {
            continue;
        }
        // Breadth-first search, longest edge first.
        let mut order = [0usize, 1, 2];
        let len = |k: usize| work[f[k] as usize].distance_squared(work[f[(k + 1) % 3] as usize]);
        order.sort_by(|&x, &y| {
            len(y)
                .partial_cmp(&len(x))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut queue = vec![fi];
        let mut seen = vec![fi];
        let mut found = None;
        let mut head = 0;
        while head < queue.len() && head < 4096 {
            let g = queue[head];
            head += 1;
            let gv = faces[g];
            let ks: [usize; 3] = if g == fi { order } else { [0, 1, 2] };
            for k in ks {
                if let Some(h) = twin(gv[k], gv[(k + 1) % 3]) {
                    if seen.contains(&h) {
                        continue;
                    }
                    if !sliver[h] {
                        found = Some(h);
                        break;
                    }
                    seen.push(h);
                    queue.push(h);
                }
            }
            if found.is_some() {
                break;
            }
        }
        if let Some(h) = found {
            let normal = planes[h].normal;
            let offset_m = f
                .iter()
                .chain(faces[h].iter())
                .map(|&v| normal.dot(work[v as usize]))
                .fold(f64::NEG_INFINITY, f64::max);
            planes[fi] = Plane { normal, offset_m };
        }
    }
}
