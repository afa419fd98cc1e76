//! The Quickhull builder: faces with conflict lists, grown from an initial simplex one apex
//! at a time, every visibility decision by the exact orientation predicate.

use std::cmp::Ordering;

use glam::DVec3;

use super::NONE;
use crate::error::{Degeneracy, HullError};
use crate::predicates::{collinear, orient3d, side, PlaneFilter};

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

pub(super) struct Builder<'a> {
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
    pub(super) fn new(pts: &'a [DVec3], extent_l1: f64) -> Self {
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
    pub(super) fn recycle(self) {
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
    pub(super) fn init(&mut self, s: [u32; 4]) -> Result<(), HullError> {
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

    pub(super) fn run(&mut self) -> Result<(), HullError> {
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

/// Picks four affinely independent points, exactly, or says which degeneracy prevents it.
pub(super) fn initial_simplex(pts: &[DVec3]) -> Result<[u32; 4], HullError> {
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
pub(super) fn alive_faces(b: &Builder<'_>) -> (Vec<[u32; 3]>, Vec<PlaneFilter>) {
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
pub(super) fn non_extreme_vertices(pts: &[DVec3], faces: &[[u32; 3]], planes: &[PlaneFilter]) -> Vec<bool> {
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
