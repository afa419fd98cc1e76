//! Exact 3D Quickhull with conflict lists.
//!
//! Every visibility decision goes through the exact orientation predicate (a float filter with
//! a proven error bound, then exact parallelograms and a bounded double-double evaluation, in
//! front of Shewchuk's adaptive `orient3d`; see `predicates`), so the result is the exact
//! convex hull of the f64 input: its vertices are exactly the extreme points of the input (one
//! representative for duplicates), its triangles are outward oriented and non-degenerate, and
//! it is a closed 2-manifold. Faces seen edge-on by a new apex are replaced together with the
//! visible ones, which keeps triangles non-degenerate on coplanar and grid-like inputs.

use crate::error::{Degeneracy, HullError};
use crate::predicates::{collinear, orient3d, side, PlaneFilter};
use glam::DVec3;
use tandem_journal::Aabb;
use std::cmp::Ordering;

const NONE: u32 = u32::MAX;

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
    fn from_parts_scaled(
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

/// A face under construction. Aligned to a cache line and laid out so that the visibility
/// tests (`plane`, `mark`) and the adjacency walk (`nb`) touch at most two lines.
#[repr(C, align(64))]
struct Face {
    plane: PlaneFilter,
    v: [u32; 3],
    nb: [u32; 3],
    /// First and last point of the face's conflict list (linked through `Builder::next`).
    head: u32,
    tail: u32,
    furthest: u32,
    mark: u64,
    furthest_d: f64,
    alive: bool,
}

/// The buffers of a [`Builder`], kept per thread between hulls: the face pool stays allocated
/// (and warm in cache) instead of being allocated and faulted in again for every hull. Every
/// buffer is cleared or refilled when a builder takes it, so a hull never depends on what was
/// computed before.
#[derive(Default)]
struct Workspace {
    faces: Vec<Face>,
    free: Vec<u32>,
    next: Vec<u32>,
    stack: Vec<u32>,
    visible: Vec<u32>,
    horizon: Vec<(u32, u8)>,
    new_faces: Vec<u32>,
    start_of: Vec<u32>,
}

/// Face pools up to this many faces (16 MiB) are kept for the thread's next hull.
const MAX_KEPT_FACES: usize = 1 << 17;

thread_local! {
    /// This thread's spare builder buffers (taken by a builder, given back when it is done;
    /// a nested builder simply starts with empty ones).
    static WORKSPACE: std::cell::Cell<Workspace> = std::cell::Cell::new(Workspace::default());
}

struct Builder<'a> {
    pts: &'a [DVec3],
    extent_l1: f64,
    faces: Vec<Face>,
    free: Vec<u32>,
    /// Next point in the same conflict list, per point (`NONE` ends a list).
    next: Vec<u32>,
    stack: Vec<u32>,
    epoch: u64,
    visible: Vec<u32>,
    horizon: Vec<(u32, u8)>,
    new_faces: Vec<u32>,
    /// Per point: `NONE`, or (transiently, while a horizon is linked) the new face starting
    /// at it. All `NONE` between steps.
    start_of: Vec<u32>,
}

impl<'a> Builder<'a> {
    /// A builder for `pts`, with this thread's spare buffers (cleared and refilled here).
    fn new(pts: &'a [DVec3], extent_l1: f64) -> Self {
        let mut ws = WORKSPACE.with(std::cell::Cell::take);
        ws.faces.clear();
        ws.faces
            .reserve((2 * pts.len() + 8).min(1 << 16));
        ws.free.clear();
        ws.next.clear();
        ws.next.resize(pts.len(), NONE);
        ws.stack.clear();
        ws.visible.clear();
        ws.horizon.clear();
        ws.new_faces.clear();
        ws.start_of.clear();
        ws.start_of.resize(pts.len(), NONE);
        Self {
            pts,
            extent_l1,
            faces: ws.faces,
            free: ws.free,
            next: ws.next,
            stack: ws.stack,
            epoch: 0,
            visible: ws.visible,
            horizon: ws.horizon,
            new_faces: ws.new_faces,
            start_of: ws.start_of,
        }
    }

    /// Gives the buffers back to this thread for the next builder (unless a very large hull
    /// grew them: those are freed, so a thread does not hold hundreds of MB after one).
    fn recycle(self) {
        if self.faces.capacity() > MAX_KEPT_FACES {
            return;
        }
        let ws = Workspace {
            faces: self.faces,
            free: self.free,
            next: self.next,
            stack: self.stack,
            visible: self.visible,
            horizon: self.horizon,
            new_faces: self.new_faces,
            start_of: self.start_of,
        };
        WORKSPACE.with(|w| w.set(ws));
    }

    #[inline]
    fn add_face(&mut self, v: [u32; 3]) -> u32 {
        let a = self.pts[v[0] as usize];
        let b = self.pts[v[1] as usize];
        let c = self.pts[v[2] as usize];
        let plane = PlaneFilter::new(a, b, c, self.extent_l1);
        let face = Face {
            plane,
            v,
            nb: [NONE; 3],
            head: NONE,
            tail: NONE,
            furthest: NONE,
            mark: 0,
            furthest_d: 0.0,
            alive: true,
        };
        if let Some(i) = self.free.pop() {
            self.faces[i as usize] = face;
            i
        } else {
            self.faces.push(face);
            (self.faces.len() - 1) as u32
        }
    }

    #[inline(always)]
    fn side(&self, f: u32, p: DVec3) -> (Ordering, f64) {
        // The float filter first: the face's other corners are loaded only when it fails.
        match self.faces[f as usize].plane.filtered(p) {
            (d, true) if d > 0.0 => (Ordering::Greater, d),
            (d, true) => (Ordering::Less, d),
            (d, false) => (self.side_exact(f, p), d),
        }
    }

    /// The exact orientation of `p` against face `f` (out of line: rarely needed).
    #[cold]
    #[inline(never)]
    fn side_exact(&self, f: u32, p: DVec3) -> Ordering {
        let face = &self.faces[f as usize];
        orient3d(
            face.plane.a,
            self.pts[face.v[1] as usize],
            self.pts[face.v[2] as usize],
            p,
        )
    }

    /// Assigns point `q` to a face of `new_faces[candidates_from..]` that sees it strictly:
    /// the first one that certainly does by the float filter, else the first one that does by
    /// the exact predicate (most points never need it).
    #[inline(always)]
    fn assign(&mut self, q: u32, p: DVec3, candidates_from: usize) {
        let mut uncertain = false;
        for k in candidates_from..self.new_faces.len() {
            let f = self.new_faces[k];
            match self.faces[f as usize].plane.filtered(p) {
                (d, true) if d > 0.0 => return self.push_conflict(f, q, d),
                (_, true) => {}
                (_, false) => uncertain = true,
            }
        }
        if !uncertain {
            return;
        }
        for k in candidates_from..self.new_faces.len() {
            let f = self.new_faces[k];
            if self.faces[f as usize].plane.filtered(p).1 {
                continue;
            }
            let (s, d) = self.side(f, p);
            if s == Ordering::Greater {
                return self.push_conflict(f, q, d);
            }
        }
    }

    #[inline(always)]
    fn push_conflict(&mut self, f: u32, q: u32, d: f64) {
        self.next[q as usize] = NONE;
        let face = &mut self.faces[f as usize];
        if face.head == NONE {
            face.head = q;
        } else {
            self.next[face.tail as usize] = q;
        }
        face.tail = q;
        if face.furthest == NONE || d > face.furthest_d {
            face.furthest = q;
            face.furthest_d = d;
        }
    }

    fn link(&mut self, f: u32, e: usize, g: u32) {
        self.faces[f as usize].nb[e] = g;
    }

    /// Builds the initial tetrahedron `s` (already checked non-degenerate) and partitions.
    fn init(&mut self, s: [u32; 4]) -> Result<(), HullError> {
        let [i0, i1, i2, i3] = s;
        let p = |i: u32| self.pts[i as usize];
        // Orient so that i3 is below face (i0, i1, i2).
        let (i1, i2) = match orient3d(p(i0), p(i1), p(i2), p(i3)) {
            Ordering::Greater => (i2, i1),
            Ordering::Less => (i1, i2),
            Ordering::Equal => return Err(HullError::Internal("flat initial simplex")),
        };
        // Faces: f0 = (i0,i1,i2) and, seen from outside, f1 = (i0,i3,i1), f2 = (i1,i3,i2),
        // f3 = (i2,i3,i0).
        let f0 = self.add_face([i0, i1, i2]);
        let f1 = self.add_face([i0, i3, i1]);
        let f2 = self.add_face([i1, i3, i2]);
        let f3 = self.add_face([i2, i3, i0]);
        // f0 edges: (i0,i1)->f1, (i1,i2)->f2, (i2,i0)->f3.
        self.faces[f0 as usize].nb = [f1, f2, f3];
        // f1 edges: (i0,i3)->f3, (i3,i1)->f2, (i1,i0)->f0.
        self.faces[f1 as usize].nb = [f3, f2, f0];
        // f2 edges: (i1,i3)->f1, (i3,i2)->f3, (i2,i1)->f0.
        self.faces[f2 as usize].nb = [f1, f3, f0];
        // f3 edges: (i2,i3)->f2, (i3,i0)->f1, (i0,i2)->f0.
        self.faces[f3 as usize].nb = [f2, f1, f0];
        self.new_faces.clear();
        self.new_faces.extend_from_slice(&[f0, f1, f2, f3]);
        for q in 0..self.pts.len() as u32 {
            if q == i0 || q == i1 || q == i2 || q == i3 {
                continue;
            }
            self.assign(q, self.pts[q as usize], 0);
        }
        for k in 0..4 {
            let f = self.new_faces[k];
            if self.faces[f as usize].head != NONE {
                self.stack.push(f);
            }
        }
        Ok(())
    }

    fn run(&mut self) -> Result<(), HullError> {
        while let Some(fi) = self.stack.pop() {
            let face = &self.faces[fi as usize];
            if !face.alive || face.head == NONE {
                continue;
            }
            let apex = face.furthest;
            self.add_point(fi, apex)?;
        }
        Ok(())
    }

    /// Collects the faces to replace for `apex` and their horizon. `weak`: also every face
    /// the apex lies on the plane of (always a valid choice); otherwise only strictly visible
    /// faces, which is valid unless a coplanar neighbour's shared edge is collinear with the
    /// apex or the horizon is not a simple loop — then `false` is returned.
    fn collect(&mut self, seed: u32, apex: u32, weak: bool) -> Result<bool, HullError> {
        let p = self.pts[apex as usize];
        self.epoch += 1;
        let vis_mark = 2 * self.epoch;
        let inv_mark = vis_mark + 1;
        self.visible.clear();
        self.horizon.clear();
        self.visible.push(seed);
        self.faces[seed as usize].mark = vis_mark;
        let mut ok = true;
        let mut k = 0;
        while k < self.visible.len() {
            let f = self.visible[k];
            k += 1;
            for e in 0..3u8 {
                let g = self.faces[f as usize].nb[e as usize];
                if g == NONE {
                    return Err(HullError::Internal("open mesh during construction"));
                }
                let m = self.faces[g as usize].mark;
                if m == vis_mark {
                    continue;
                }
                if m == inv_mark {
                    self.horizon.push((f, e));
                    continue;
                }
                let s = self.side(g, p).0;
                if s == Ordering::Greater || (weak && s == Ordering::Equal) {
                    self.faces[g as usize].mark = vis_mark;
                    self.visible.push(g);
                } else {
                    if s == Ordering::Equal {
                        let fv = self.faces[f as usize].v;
                        let a = self.pts[fv[e as usize] as usize];
                        let b = self.pts[fv[(e as usize + 1) % 3] as usize];
                        if collinear(a, b, p) {
                            ok = false;
                        }
                    }
                    self.faces[g as usize].mark = inv_mark;
                    self.horizon.push((f, e));
                }
            }
        }
        if ok && !weak {
            // The horizon must be a simple loop: each vertex starts at most one edge.
            let h = self.horizon.len();
            let start = |b: &Self, i: usize| {
                let (f, e) = b.horizon[i];
                b.faces[f as usize].v[e as usize]
            };
            let mut i = 0;
            while i < h {
                let a = start(self, i) as usize;
                if self.start_of[a] != NONE {
                    ok = false;
                    break;
                }
                self.start_of[a] = 0;
                i += 1;
            }
            for j in 0..i {
                let a = start(self, j) as usize;
                self.start_of[a] = NONE;
            }
        }
        Ok(ok)
    }

    fn add_point(&mut self, seed: u32, apex: u32) -> Result<(), HullError> {
        if !self.collect(seed, apex, false)? {
            self.collect(seed, apex, true)?;
        }
        if self.horizon.len() < 3 {
            return Err(HullError::Internal("horizon with fewer than three edges"));
        }
        // New faces (a, b, apex) over each horizon edge a->b of a visible face.
        self.new_faces.clear();
        for h in 0..self.horizon.len() {
            let (f, e) = self.horizon[h];
            let fv = self.faces[f as usize].v;
            let a = fv[e as usize];
            let b = fv[(e as usize + 1) % 3];
            let g = self.faces[f as usize].nb[e as usize];
            let nf = self.add_face([a, b, apex]);
            self.link(nf, 0, g);
            let gv = self.faces[g as usize].v;
            // (No `ok_or`: building the unused error on every call is measurable here.)
            let Some(ge) = (0..3).find(|&j| gv[j] == b && gv[(j + 1) % 3] == a) else {
                return Err(HullError::Internal("horizon edge without twin"));
            };
            self.link(g, ge, nf);
            self.new_faces.push(nf);
        }
        // Link consecutive new faces: face (a, b, apex) meets the face that starts at b
        // (found through a per-vertex table, O(1) per edge).
        let h = self.new_faces.len();
        for k in 0..h {
            let nf = self.new_faces[k];
            let a = self.faces[nf as usize].v[0];
            if self.start_of[a as usize] != NONE {
                for j in 0..k {
                    let a = self.faces[self.new_faces[j] as usize].v[0];
                    self.start_of[a as usize] = NONE;
                }
                return Err(HullError::Internal("horizon is not a simple loop"));
            }
            self.start_of[a as usize] = nf;
        }
        let mut result = Ok(());
        for k in 0..h {
            let nf = self.new_faces[k];
            let b = self.faces[nf as usize].v[1];
            let m = self.start_of[b as usize];
            if m == NONE {
                result = Err(HullError::Internal("horizon is not closed"));
                break;
            }
            self.link(nf, 1, m);
            self.link(m, 2, nf);
        }
        for k in 0..h {
            let a = self.faces[self.new_faces[k] as usize].v[0];
            self.start_of[a as usize] = NONE;
        }
        result?;
        // Redistribute the conflict points of the replaced faces.
        for k in 0..self.visible.len() {
            let f = self.visible[k];
            let mut q = std::mem::replace(&mut self.faces[f as usize].head, NONE);
            while q != NONE {
                let after = self.next[q as usize];
                if q != apex {
                    self.assign(q, self.pts[q as usize], 0);
                }
                q = after;
            }
            self.faces[f as usize].alive = false;
            self.free.push(f);
        }
        for k in 0..self.new_faces.len() {
            let nf = self.new_faces[k];
            if self.faces[nf as usize].head != NONE {
                self.stack.push(nf);
            }
        }
        Ok(())
    }
}

/// Checks that every coordinate is finite.
pub(crate) fn check_finite(points: &[DVec3]) -> Result<(), HullError> {
    if points.len() >= NONE as usize {
        return Err(HullError::TooManyPoints(points.len()));
    }
    for (index, p) in points.iter().enumerate() {
        if !p.is_finite() {
            return Err(HullError::NonFinite {
                index,
                point: p.to_array(),
            });
        }
    }
    Ok(())
}

/// Picks four affinely independent points, exactly, or says which degeneracy prevents it.
fn initial_simplex(pts: &[DVec3]) -> Result<[u32; 4], HullError> {
    if pts.is_empty() {
        return Err(HullError::Degenerate(Degeneracy::Empty));
    }
    let mut ext = [0u32; 6];
    for (i, p) in pts.iter().enumerate() {
        for axis in 0..3 {
            if p[axis] < pts[ext[2 * axis] as usize][axis] {
                ext[2 * axis] = i as u32;
            }
            if p[axis] > pts[ext[2 * axis + 1] as usize][axis] {
                ext[2 * axis + 1] = i as u32;
            }
        }
    }
    let (mut i0, mut i1, mut best) = (ext[0], ext[0], -1.0);
    for a in 0..6 {
        for b in a + 1..6 {
            let d = pts[ext[a] as usize].distance_squared(pts[ext[b] as usize]);
            if d > best {
                (i0, i1, best) = (ext[a], ext[b], d);
            }
        }
    }
    if pts[i0 as usize] == pts[i1 as usize] {
        return Err(HullError::Degenerate(Degeneracy::Coincident));
    }
    let (a, b) = (pts[i0 as usize], pts[i1 as usize]);
    let ab = b - a;
    let mut i2 = NONE;
    let mut best = -1.0;
    for (i, p) in pts.iter().enumerate() {
        let d = ab.cross(*p - a).length_squared();
        if d > best {
            (i2, best) = (i as u32, d);
        }
    }
    if i2 == NONE || collinear(a, b, pts[i2 as usize]) {
        i2 = pts
            .iter()
            .position(|&p| !collinear(a, b, p))
            .map(|i| i as u32)
            .ok_or(HullError::Degenerate(Degeneracy::Collinear))?;
    }
    let c = pts[i2 as usize];
    let n = ab.cross(c - a);
    let mut i3 = NONE;
    let mut best = -1.0;
    for (i, p) in pts.iter().enumerate() {
        let d = n.dot(*p - a).abs();
        if d > best {
            (i3, best) = (i as u32, d);
        }
    }
    if i3 == NONE || orient3d(a, b, c, pts[i3 as usize]) == Ordering::Equal {
        i3 = pts
            .iter()
            .position(|&p| orient3d(a, b, c, p) != Ordering::Equal)
            .map(|i| i as u32)
            .ok_or(HullError::Degenerate(Degeneracy::Coplanar))?;
    }
    Ok([i0, i1, i2, i3])
}

/// Alive faces of a finished builder, with their plane filters.
fn alive_faces(b: &Builder<'_>) -> (Vec<[u32; 3]>, Vec<PlaneFilter>) {
    let n = b.faces.len().saturating_sub(b.free.len());
    let mut faces = Vec::with_capacity(n);
    let mut planes = Vec::with_capacity(n);
    for f in b.faces.iter().filter(|f| f.alive) {
        faces.push(f.v);
        planes.push(f.plane);
    }
    (faces, planes)
}

/// Input indices of hull vertices that are not extreme points (they lie inside a flat facet
/// or on a straight edge): their incident triangles span fewer than three distinct planes.
/// `planes` are the faces' filters, as the builder made them.
fn non_extreme_vertices(pts: &[DVec3], faces: &[[u32; 3]], planes: &[PlaneFilter]) -> Vec<bool> {
    let n = pts.len();
    let mut start = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut inc = vec![0u32; faces.len() * 3];
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            inc[fill[v as usize] as usize] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    let mut flat = vec![false; n];
    let coplanar = |r: usize, g: usize| {
        let fr = faces[r];
        faces[g].iter().all(|&x| {
            fr.contains(&x)
                || side(
                    &planes[r],
                    pts[fr[1] as usize],
                    pts[fr[2] as usize],
                    pts[x as usize],
                )
                .0 == Ordering::Equal
        })
    };
    // Float-certain test first: `g` is certainly off the plane of `r` when one of its
    // vertices is outside the filter's error bound (no exact predicate needed).
    let certainly_apart = |r: usize, g: usize| {
        faces[g]
            .iter()
            .any(|&x| planes[r].filtered(pts[x as usize]).1)
    };
    for v in 0..n {
        let (s, e) = (start[v] as usize, start[v + 1] as usize);
        if s == e {
            continue;
        }
        // Three incident faces on certainly distinct planes make `v` extreme; most vertices
        // are settled here without exact predicates.
        let mut reps = [0usize; 3];
        let mut count = 0;
        for &g in &inc[s..e] {
            let g = g as usize;
            if reps[..count].iter().all(|&r| certainly_apart(r, g)) {
                reps[count] = g;
                count += 1;
                if count == 3 {
                    break;
                }
            }
        }
        if count == 3 {
            continue;
        }
        let mut reps = [0usize; 3];
        let mut count = 0;
        for &g in &inc[s..e] {
            let g = g as usize;
            if !reps[..count].iter().any(|&r| coplanar(r, g)) {
                reps[count] = g;
                count += 1;
                if count == 3 {
                    break;
                }
            }
        }
        flat[v] = count < 3;
    }
    flat
}

/// The exact convex hull of `points`.
///
/// Fails with [`HullError::NonFinite`] on NaN or infinite coordinates and with
/// [`HullError::Degenerate`] when the points do not span 3D (fewer than four points, or all
/// coincident, collinear or coplanar).
pub fn try_convex_hull(points: &[DVec3]) -> Result<Hull, HullError> {
    try_convex_hull_by(points, hull_indices)
}

/// [`try_convex_hull`] with the index computation supplied (CPU, or the GPU's apex rounds):
/// `indices` gets finite points whose coordinate products stay in range and returns the hull
/// vertices (ascending input indices) and faces, as [`hull_of_subset`] does.
pub(crate) fn try_convex_hull_by(
    points: &[DVec3],
    indices: impl FnOnce(&[DVec3]) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError>,
) -> Result<Hull, HullError> {
    check_finite(points)?;
    if points.is_empty() {
        return Err(HullError::Degenerate(Degeneracy::Empty));
    }
    let max_abs = points
        .iter()
        .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
    // Products of three coordinate differences must neither overflow nor underflow: rescale
    // by a power of two (exact, so every orientation sign is unchanged) when needed.
    let k = if max_abs > 2f64.powi(150) || (max_abs < 2f64.powi(-150) && max_abs > 0.0) {
        -max_abs.log2().floor() as i32
    } else {
        0
    };
    if k == 0 {
        let (input_index, faces) = indices(points)?;
        let vertices = input_index.iter().map(|&i| points[i as usize]).collect();
        return Ok(Hull::from_parts(vertices, input_index, faces));
    }
    let factor = 2f64.powi(k);
    let scaled_pts: Vec<DVec3> = points.iter().map(|&p| p * factor).collect();
    let (input_index, faces) = indices(&scaled_pts)?;
    let vertices = input_index.iter().map(|&i| points[i as usize]).collect();
    let scaled = input_index
        .iter()
        .map(|&i| scaled_pts[i as usize])
        .collect();
    Ok(Hull::from_parts_scaled(
        vertices,
        Some((scaled, k)),
        input_index,
        faces,
    ))
}

#[cfg(feature = "gpu")]
/// The extreme points of `points` (all of them, not a sample) along the 26 prefilter
/// directions, as ascending input indices without repeats: they span a polytope inside the
/// hull.
pub(crate) fn extreme_indices(points: &[DVec3]) -> Vec<u32> {
    extremes_of_sample(points, 1)
}

/// The extremes along the prefilter directions of every `stride`-th point.
fn extremes_of_sample(points: &[DVec3], stride: usize) -> Vec<u32> {
    let dirs = PREFILTER_DIRECTIONS.map(DVec3::from_array);
    let mut lo = [(f64::INFINITY, 0u32); 13];
    let mut hi = [(f64::NEG_INFINITY, 0u32); 13];
    for (i, p) in points.iter().enumerate().step_by(stride) {
        for k in 0..13 {
            let d = dirs[k].dot(*p);
            if d < lo[k].0 {
                lo[k] = (d, i as u32);
            }
            if d > hi[k].0 {
                hi[k] = (d, i as u32);
            }
        }
    }
    let mut ext: Vec<u32> = lo.iter().chain(hi.iter()).map(|e| e.1).collect();
    ext.sort_unstable();
    ext.dedup();
    ext
}

/// Hull vertices (ascending input indices) and faces (indices into that vertex list) of
/// finite points whose coordinate products stay in range.
fn hull_indices(points: &[DVec3]) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError> {
    let subset = if points.len() >= PREFILTER_MIN_POINTS {
        prefilter(points)?
    } else {
        None
    };
    hull_of_subset(points, subset)
}

/// Inputs at least this large first discard points strictly inside the hull of extremes.
pub(crate) const PREFILTER_MIN_POINTS: usize = 4096;

/// Number of points sampled for the prefilter's extremes.
const PREFILTER_SAMPLE: usize = 1 << 16;

/// Directions whose extreme points span the prefilter polytope.
const PREFILTER_DIRECTIONS: [[f64; 3]; 13] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 0.0],
    [1.0, -1.0, 0.0],
    [1.0, 0.0, 1.0],
    [1.0, 0.0, -1.0],
    [0.0, 1.0, 1.0],
    [0.0, 1.0, -1.0],
    [1.0, 1.0, 1.0],
    [1.0, 1.0, -1.0],
    [1.0, -1.0, 1.0],
    [-1.0, 1.0, 1.0],
];

/// Akl–Toussaint style culling: the hull of the extreme points in 26 directions lies inside
/// the final hull, so points certainly strictly inside it (float filter with a proven error
/// bound, no exact fallback needed) cannot be hull vertices. Returns the indices kept, or
/// `None` when the extremes are degenerate.
fn prefilter(points: &[DVec3]) -> Result<Option<Vec<u32>>, HullError> {
    // Any subset of the input spans a polytope inside the hull: a strided sample's extremes
    // are nearly as good as the full set's at a fraction of the cost.
    let ext = extremes_of_sample(points, (points.len() / PREFILTER_SAMPLE).max(1));
    let (vert, faces) = match hull_of_subset(points, Some(ext)) {
        Ok(h) => h,
        Err(HullError::Degenerate(_)) => return Ok(None),
        Err(e) => return Err(e),
    };
    let extent_l1 = l1_extent(points);
    let planes: Vec<PlaneFilter> = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|v| points[vert[v as usize] as usize]);
            PlaneFilter::new(a, b, c, extent_l1)
        })
        .collect();
    // An axis-aligned box certainly strictly inside the polytope: points in it are discarded
    // with six comparisons.
    let inside = |q: DVec3| planes.iter().all(|pl| pl.eval(q) < -pl.err);
    let centre = vert
        .iter()
        .fold(DVec3::ZERO, |s, &v| s + points[v as usize])
        / vert.len() as f64;
    let Aabb { lo: blo, hi: bhi } = Aabb::from_points(points);
    let half = (bhi - blo) * 0.5;
    let corners_inside = |t: f64| {
        (0..8).all(|k| {
            let sign = DVec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            inside(centre + sign * half * t)
        })
    };
    let (mut t_in, mut t_out) = (0.0, 1.0);
    if !inside(centre) {
        t_out = 0.0;
    }
    for _ in 0..24 {
        let t = 0.5 * (t_in + t_out);
        if corners_inside(t) {
            t_in = t;
        } else {
            t_out = t;
        }
    }
    let (box_lo, box_hi) = if t_in > 0.0 {
        (centre - half * t_in, centre + half * t_in)
    } else {
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY))
    };
    // Planes in structure-of-arrays form, padded to a multiple of four with planes that
    // reject nothing, evaluated as `n·p - offset` (vectorisable). The threshold adds the
    // rounding of that form (|n|₁·max|p| terms) to the filter's bound.
    let max_abs = blo.abs().max(bhi.abs()).max_element();
    let lanes = planes.len().div_ceil(4) * 4;
    let (mut nx, mut ny, mut nz, mut off, mut thr) = (
        vec![0.0; lanes],
        vec![0.0; lanes],
        vec![0.0; lanes],
        vec![1.0; lanes],
        vec![0.0; lanes],
    );
    for (k, pl) in planes.iter().enumerate() {
        let n = pl.normal;
        nx[k] = n.x;
        ny[k] = n.y;
        nz[k] = n.z;
        off[k] = n.dot(pl.a);
        let n1 = n.x.abs() + n.y.abs() + n.z.abs();
        thr[k] = (pl.err + 16.0 * f64::EPSILON * n1 * max_abs) * (1.0 + 1e-9);
    }
    let mut keep = Vec::new();
    for (i, p) in points.iter().enumerate() {
        if p.cmpge(box_lo).all() && p.cmple(box_hi).all() {
            continue;
        }
        let mut outside = false;
        for k in (0..lanes).step_by(4) {
            let mut any = false;
            for j in k..k + 4 {
                let d = nx[j] * p.x + ny[j] * p.y + nz[j] * p.z - off[j];
                any |= d >= -thr[j];
            }
            if any {
                outside = true;
                break;
            }
        }
        if outside {
            keep.push(i as u32);
        }
    }
    Ok(Some(keep))
}

pub(crate) fn l1_extent(pts: &[DVec3]) -> f64 {
    let ext = Aabb::from_points(pts).size();
    (ext.x + ext.y + ext.z) * (1.0 + 1e-12)
}

/// The hull of `points[subset]` (all points when `None`), as input indices and faces.
pub(crate) fn hull_of_subset(
    points: &[DVec3],
    mut subset: Option<Vec<u32>>,
) -> Result<(Vec<u32>, Vec<[u32; 3]>), HullError> {
    for _round in 0..3 {
        let owned;
        let pts: &[DVec3] = match &subset {
            Some(s) => {
                owned = s.iter().map(|&i| points[i as usize]).collect::<Vec<_>>();
                &owned
            }
            None => points,
        };
        let extent_l1 = l1_extent(pts);
        if !extent_l1.is_finite() {
            return Err(HullError::InvalidParameter(
                "coordinate range overflows f64".into(),
            ));
        }
        let simplex = initial_simplex(pts)?;
        let mut b = Builder::new(pts, extent_l1);
        b.init(simplex)?;
        b.run()?;
        let (faces, planes) = alive_faces(&b);
        b.recycle();
        let flat = non_extreme_vertices(pts, &faces, &planes);
        let to_input = |i: u32| match &subset {
            Some(s) => s[i as usize],
            None => i,
        };
        if flat.iter().any(|&f| f) {
            let mut used = vec![false; pts.len()];
            for f in &faces {
                for &v in f {
                    used[v as usize] = true;
                }
            }
            let next: Vec<u32> = (0..pts.len() as u32)
                .filter(|&i| used[i as usize] && !flat[i as usize])
                .map(to_input)
                .collect();
            subset = Some(next);
            continue;
        }
        // Compact vertices, ascending by input index.
        let mut remap = vec![NONE; pts.len()];
        for f in &faces {
            for &v in f {
                remap[v as usize] = 0;
            }
        }
        let mut input_index = Vec::new();
        for (i, r) in remap.iter_mut().enumerate() {
            if *r == 0 {
                *r = input_index.len() as u32;
                input_index.push(to_input(i as u32));
            }
        }
        let faces = faces
            .iter()
            .map(|f| {
                [
                    remap[f[0] as usize],
                    remap[f[1] as usize],
                    remap[f[2] as usize],
                ]
            })
            .collect();
        return Ok((input_index, faces));
    }
    Err(HullError::Internal(
        "non-extreme vertices persisted after re-hull",
    ))
}
