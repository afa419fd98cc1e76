//! Group hulls: padded hulls of a group's members, nested so that a parent contains its
//! children's hulls plus one more padding step, with an incremental cache that recomputes
//! only groups whose inputs (members, poses, children, padding) changed, and their ancestors.
//!
//! # How a group hull is built
//! - Each member's geometry (object-frame points) is reduced once to its exact hull's vertices
//!   and cached by content (BLAKE3), so an edit never re-hulls a mesh: a rigid transform of a
//!   hull is the hull of the transformed vertices.
//! - A group's **layers**: layer 0 is the exact hull of its members' transformed hull vertices;
//!   layer `k + 1` is the exact hull of its children's layers `k`. Layer `k` is padded by
//!   `member_radius_m + k·level_step_m`.
//! - The hull is the exact hull of `v + R_k·s` over the vertices `v` of every layer `k` and the
//!   directions `s` of a polyhedron circumscribing the unit sphere (pruned by normal cones).
//!   Since `a·K ⊕ b·K = (a + b)·K` for a convex `K`, padding a child's *unpadded* layers by one
//!   more step contains the child's padded hull plus a ball of one step: the parent never pads
//!   an already padded hull, which keeps its point set small. A parent takes its children's
//!   layers' candidate pairs (radius independent), never their hulls, so the hulls of all
//!   groups an update recomputes are independent and are computed together at the end (on two
//!   threads with [`HullCache::set_parallel`]).
//!
//! # Guarantee
//! With `p` a member point transformed by [`Pose::transform_point`] (the float result),
//! the ball `B(p, member_radius_m + k·level_step_m)` lies inside the hull of every group `k`
//! levels above the member's group, and every child's hull grown by `level_step_m` lies inside
//! its parent's hull. Rounding of the transforms and of the padded points is covered by a
//! measured margin (see `transform_error_m`).

use crate::error::HullError;
use crate::padded::{minkowski_pairs, SpherePolyhedron};
use crate::quickhull::{check_finite, try_convex_hull, Hull};
use glam::DVec3;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{mpsc, Arc, OnceLock};
use tandem_journal::Pose;

/// One member object of a group: its geometry in its own frame and its pose.
#[derive(Debug, Clone, PartialEq)]
pub struct MemberGeometry {
    /// The object's geometry (tessellated points) in the object frame, in metres. The cache
    /// reduces each distinct geometry (by content) to its hull once; sharing the `Arc` between
    /// updates avoids copies.
    pub points_m: Arc<[DVec3]>,
    /// The object's pose in the world.
    pub pose: Pose,
}

/// The input of one group's hull.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupHullInput {
    /// The group's id.
    pub group: u32,
    /// The member objects.
    pub members: Vec<MemberGeometry>,
    /// Ids of the child groups.
    pub children: Vec<u32>,
}

/// Padding of group hulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupPadding {
    /// Radius around member geometry, in metres.
    pub member_radius_m: f64,
    /// Extra radius around each child's hull, per nesting level, in metres.
    pub level_step_m: f64,
    /// Directions of the sphere polyhedron.
    pub sphere_directions: usize,
}

impl Default for GroupPadding {
    fn default() -> Self {
        Self {
            member_radius_m: 0.01,
            level_step_m: 0.01,
            sphere_directions: 32,
        }
    }
}

/// One group's hull with its fingerprint and version.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupHull {
    /// The group.
    pub group: u32,
    /// The hull, shared: an unchanged group returns the same allocation.
    pub hull: Arc<Hull>,
    /// BLAKE3 of the inputs that determine the hull (members, children's fingerprints, padding).
    pub fingerprint: [u8; 32],
    /// Starts at 1; increases by one whenever the group's hull is recomputed.
    pub version: u64,
}

/// The hulls of all groups after an update.
#[derive(Debug, Clone, PartialEq)]
pub struct HullSet {
    /// Hull per group id.
    pub hulls: BTreeMap<u32, GroupHull>,
    /// Groups recomputed by this update (ascending).
    pub recomputed: Vec<u32>,
}

/// Unpadded points of one layer: the vertices of their exact hull, or (no 3D hull) the
/// distinct points.
#[derive(Debug)]
struct Base {
    vertices: Vec<DVec3>,
    hull: Option<Hull>,
    /// The Minkowski candidate pairs of this base's hull (see [`Base::padded_points`]), with
    /// the number of sphere directions they were computed for.
    candidates: OnceLock<(usize, Vec<(u32, u32)>)>,
}

impl Base {
    fn try_new(points: &[DVec3]) -> Result<Self, HullError> {
        match try_convex_hull(points) {
            Ok(h) => Ok(Self {
                vertices: h.vertices.clone(),
                hull: Some(h),
                candidates: OnceLock::new(),
            }),
            Err(HullError::Degenerate(_)) => {
                let mut v = points.to_vec();
                v.sort_unstable_by(|a, b| {
                    a.to_array()
                        .partial_cmp(&b.to_array())
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
                v.dedup();
                Ok(Self {
                    vertices: v,
                    hull: None,
                    candidates: OnceLock::new(),
                })
            }
            Err(e) => Err(e),
        }
    }

    /// The padded points of this base at `radius`: `v + radius·s` for its Minkowski candidate
    /// pairs `(v, s)` (see [`minkowski_pairs`]), or every vertex with every direction without
    /// a 3D hull. The pairs do not depend on the radius (the normal fan of
    /// `base ⊕ λ·conv(S)` is the same for every `λ > 0`), so a parent pads a child's layer at
    /// its own radius from the same pairs, without the child's padded hull; they are a pure
    /// function of the base and the direction count, so caching them cannot make a result
    /// depend on the cache's history.
    fn padded_points(&self, sphere: &SpherePolyhedron, radius: f64, out: &mut Vec<DVec3>) {
        let Some(hull) = &self.hull else {
            for &v in &self.vertices {
                out.extend(sphere.vertices.iter().map(|&s| v + s * radius));
            }
            return;
        };
        let directions = sphere.vertices.len();
        let computed;
        let pairs: &[(u32, u32)] = match self.candidates.get() {
            Some((n, pairs)) if *n == directions => pairs,
            Some(_) => {
                computed = minkowski_pairs(hull, sphere);
                &computed
            }
            None => {
                &self
                    .candidates
                    .get_or_init(|| (directions, minkowski_pairs(hull, sphere)))
                    .1
            }
        };
        out.extend(
            pairs
                .iter()
                .map(|&(v, d)| hull.vertices[v as usize] + sphere.vertices[d as usize] * radius),
        );
    }
}

/// A layer: unpadded points and the rounding margin they carry, in metres.
#[derive(Debug, Clone)]
struct Layer {
    base: Arc<Base>,
    margin_m: f64,
}

#[derive(Debug, Clone)]
struct CachedGroup {
    hull: GroupHull,
    member_fingerprint: [u8; 32],
    /// Layer `k`, padded by `member_radius_m + k·level_step_m`.
    layers: Vec<Option<Layer>>,
}

/// A recomputed group during an update, before its hull is computed.
#[derive(Debug)]
struct Pending {
    fingerprint: [u8; 32],
    member_fingerprint: [u8; 32],
    layers: Vec<Option<Layer>>,
    version: u64,
}

/// Fingerprint and layers of a group already handled in this update.
fn group_state<'a>(
    fresh: &'a BTreeMap<u32, CachedGroup>,
    pending: &'a BTreeMap<u32, Pending>,
    group: u32,
) -> Option<(&'a [u8; 32], &'a [Option<Layer>])> {
    match fresh.get(&group) {
        Some(g) => Some((&g.hull.fingerprint, g.layers.as_slice())),
        None => pending
            .get(&group)
            .map(|p| (&p.fingerprint, p.layers.as_slice())),
    }
}

/// Geometry keys by `(address, length)` of the points' allocation, with the `Arc` held.
type KeysByAddress = BTreeMap<(usize, usize), ([u8; 32], Arc<[DVec3]>)>;

/// Incremental group-hull cache.
#[derive(Debug, Default, Clone)]
pub struct HullCache {
    groups: BTreeMap<u32, CachedGroup>,
    /// Exact hull vertices of each member geometry (object frame), by BLAKE3 of its points.
    geometries: BTreeMap<[u8; 32], Arc<Base>>,
    /// BLAKE3 keys of the geometry allocations seen in the last update, by address and
    /// length. The cache holds a clone of each `Arc`, so the (immutable) allocation cannot
    /// be freed and its address reused by other points while the entry exists.
    keys_by_address: KeysByAddress,
    /// The sphere polyhedron of the last update, by direction count.
    sphere: Option<Arc<SpherePolyhedron>>,
    /// Whether an update splits its hulls over two threads (see [`HullCache::set_parallel`]).
    parallel: bool,
    /// The second thread of a parallel update, started on the first one that needs it.
    worker: WorkerSlot,
}

/// Hull jobs for the worker: `(job index, points)`.
type Batch = Vec<(usize, Vec<DVec3>)>;
/// The worker's results: `(job index, hull)`.
type Reply = Vec<(usize, Result<Arc<Hull>, HullError>)>;

/// A persistent thread that computes hull jobs (instead of a thread spawned per update: on a
/// VM, spawning and first-touching a new thread's memory cost about as much as the hulls it
/// would take over). It parks between updates and ends when its cache is dropped.
struct HullWorker {
    jobs: mpsc::Sender<Batch>,
    results: mpsc::Receiver<Reply>,
}

impl HullWorker {
    fn try_spawn() -> Option<Self> {
        let (jobs, job_rx) = mpsc::channel::<Batch>();
        let (reply_tx, results) = mpsc::channel::<Reply>();
        std::thread::Builder::new()
            .name("tandem-hull-worker".into())
            .spawn(move || {
                while let Ok(batch) = job_rx.recv() {
                    let indices: Vec<usize> = batch.iter().map(|(i, _)| *i).collect();
                    let reply = std::panic::catch_unwind(|| {
                        batch
                            .iter()
                            .map(|(i, points)| (*i, try_convex_hull(points).map(Arc::new)))
                            .collect::<Reply>()
                    })
                    .unwrap_or_else(|_| {
                        indices
                            .iter()
                            .map(|&i| (i, Err(HullError::Internal("hull worker thread panicked"))))
                            .collect()
                    });
                    if reply_tx.send(reply).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Self { jobs, results })
    }
}

/// The worker of one cache: a clone of the cache starts its own when it needs one.
#[derive(Default)]
struct WorkerSlot(Option<HullWorker>);

impl Clone for WorkerSlot {
    fn clone(&self) -> Self {
        Self(None)
    }
}

impl std::fmt::Debug for WorkerSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "WorkerSlot(started)"
        } else {
            "WorkerSlot(none)"
        })
    }
}

fn hash_f64(h: &mut blake3::Hasher, x: f64) {
    h.update(&x.to_bits().to_le_bytes());
}

fn geometry_key(points: &[DVec3]) -> [u8; 32] {
    let mut bytes = Vec::with_capacity(points.len() * 24 + 32);
    bytes.extend_from_slice(b"tandem-hull geometry v1");
    for p in points {
        for c in p.to_array() {
            bytes.extend_from_slice(&c.to_bits().to_le_bytes());
        }
    }
    *blake3::hash(&bytes).as_bytes()
}

/// Bound on the error of the float [`Pose::transform_point`] of points of norm at most
/// `max_norm_m`, in metres (generous: a few ulps per operation, for any finite quaternion).
fn transform_error_m(pose: &Pose, max_norm_m: f64) -> f64 {
    let q2 = pose.rotation.length_squared();
    64.0 * f64::EPSILON * (pose.translation.length() + 4.0 * (1.0 + q2) * max_norm_m)
}

impl HullCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Computes the hulls an update recomputes on two threads when there are two or more
    /// (results are the same either way). Off by default: it shortens an update on an idle
    /// multi-core machine, but on a loaded one waiting for the second thread to be scheduled
    /// costs more than it saves.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// The cached hull of `group`, if any.
    pub fn get(&self, group: u32) -> Option<&GroupHull> {
        self.groups.get(&group).map(|g| &g.hull)
    }

    /// Number of distinct member geometries whose hulls are cached.
    pub fn cached_geometries(&self) -> usize {
        self.geometries.len()
    }

    /// Computes the hulls of all `inputs` (a forest of groups), reusing every hull whose
    /// fingerprint is unchanged (same `Arc`, bit for bit). Groups absent from `inputs` are
    /// dropped from the cache, and so are geometries no member uses any more. Fails on
    /// duplicate ids, unknown children, a child with two parents, cycles, groups without any
    /// geometry, non-finite points or poses, and bad padding.
    pub fn try_update(
        &mut self,
        inputs: &[GroupHullInput],
        padding: &GroupPadding,
    ) -> Result<HullSet, HullError> {
        for (name, v) in [
            ("member radius", padding.member_radius_m),
            ("level step", padding.level_step_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(HullError::InvalidParameter(format!(
                    "{name} must be positive and finite, got {v}"
                )));
            }
        }
        let order = topological_order(inputs)?;
        let sphere = match &self.sphere {
            Some(s) if s.vertices.len() == padding.sphere_directions => s.clone(),
            _ => Arc::new(SpherePolyhedron::try_new(padding.sphere_directions)?),
        };
        self.sphere = Some(sphere.clone());
        let mut keys_seen = KeysByAddress::new();
        let mut fresh: BTreeMap<u32, CachedGroup> = BTreeMap::new();
        // Recomputed groups whose hulls are still to be computed (`jobs`, same order).
        let mut pending: BTreeMap<u32, Pending> = BTreeMap::new();
        let mut jobs: Vec<Vec<DVec3>> = Vec::new();
        let mut used_geometries: BTreeSet<[u8; 32]> = BTreeSet::new();
        let mut recomputed = Vec::new();
        for &i in &order {
            let input = &inputs[i];
            let mut children = input.children.clone();
            children.sort_unstable();
            // Members: geometry keys and poses.
            let mut keys = Vec::with_capacity(input.members.len());
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull members v2");
            hash_f64(&mut h, padding.member_radius_m);
            h.update(&(padding.sphere_directions as u64).to_le_bytes());
            h.update(&(input.members.len() as u64).to_le_bytes());
            for m in &input.members {
                let r = m.pose.rotation;
                let t = m.pose.translation;
                if !(r.is_finite() && t.is_finite() && r.length_squared() > 0.0) {
                    return Err(HullError::InvalidParameter(format!(
                        "group {}: member pose is not finite or has a zero rotation: {:?}",
                        input.group, m.pose
                    )));
                }
                let address = (
                    Arc::as_ptr(&m.points_m).cast::<u8>() as usize,
                    m.points_m.len(),
                );
                let key = match self.keys_by_address.get(&address) {
                    Some((k, _)) => *k,
                    None => geometry_key(&m.points_m),
                };
                keys_seen.insert(address, (key, m.points_m.clone()));
                h.update(&key);
                for c in [r.x, r.y, r.z, r.w, t.x, t.y, t.z] {
                    hash_f64(&mut h, c);
                }
                used_geometries.insert(key);
                keys.push(key);
            }
            let member_fingerprint = *h.finalize().as_bytes();
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull group v2");
            h.update(&input.group.to_le_bytes());
            hash_f64(&mut h, padding.level_step_m);
            h.update(&member_fingerprint);
            h.update(&(children.len() as u64).to_le_bytes());
            for c in &children {
                let Some((child_fingerprint, _)) = group_state(&fresh, &pending, *c) else {
                    return Err(HullError::Internal("child hull missing in order"));
                };
                h.update(&c.to_le_bytes());
                h.update(child_fingerprint);
            }
            let fingerprint = *h.finalize().as_bytes();
            let previous = self.groups.get(&input.group);
            if let Some(prev) = previous.filter(|p| p.hull.fingerprint == fingerprint) {
                fresh.insert(input.group, prev.clone());
                continue;
            }
            // Layer 0: the members.
            let own = match previous {
                Some(p) if p.member_fingerprint == member_fingerprint => {
                    p.layers.first().cloned().flatten()
                }
                _ => member_layer(&mut self.geometries, input, &keys)?,
            };
            // Layers k + 1: the children's layers k.
            let mut layers = vec![own];
            let child_layers: Vec<&[Option<Layer>]> = children
                .iter()
                .filter_map(|c| group_state(&fresh, &pending, *c).map(|(_, l)| l))
                .collect();
            let depth = child_layers.iter().map(|l| l.len()).max().unwrap_or(0);
            for k in 0..depth {
                let present: Vec<&Layer> = child_layers
                    .iter()
                    .filter_map(|l| l.get(k).and_then(Option::as_ref))
                    .collect();
                layers.push(match present.as_slice() {
                    [] => None,
                    [one] => Some((*one).clone()),
                    many => {
                        let points: Vec<DVec3> = many
                            .iter()
                            .flat_map(|l| l.base.vertices.iter().copied())
                            .collect();
                        Some(Layer {
                            base: Arc::new(Base::try_new(&points)?),
                            margin_m: many.iter().map(|l| l.margin_m).fold(0.0, f64::max),
                        })
                    }
                });
            }
            // The hull itself needs only the points: parents use the layers, not the hull, so
            // the hulls of all recomputed groups are computed together below.
            jobs.push(layer_points(input.group, &layers, padding, &sphere)?);
            pending.insert(
                input.group,
                Pending {
                    fingerprint,
                    member_fingerprint,
                    layers,
                    version: previous.map_or(1, |p| p.hull.version + 1),
                },
            );
            recomputed.push(input.group);
        }
        for (group, hull) in recomputed.iter().zip(hulls_of(jobs, self.parallel, &mut self.worker)?) {
            let p = pending
                .remove(group)
                .ok_or(HullError::Internal("recomputed group not pending"))?;
            fresh.insert(
                *group,
                CachedGroup {
                    hull: GroupHull {
                        group: *group,
                        hull,
                        fingerprint: p.fingerprint,
                        version: p.version,
                    },
                    member_fingerprint: p.member_fingerprint,
                    layers: p.layers,
                },
            );
        }
        recomputed.sort_unstable();
        self.geometries.retain(|k, _| used_geometries.contains(k));
        self.keys_by_address = keys_seen;
        let hulls = fresh.iter().map(|(&id, g)| (id, g.hull.clone())).collect();
        self.groups = fresh;
        Ok(HullSet { hulls, recomputed })
    }
}

/// Layer 0 of a group: the exact hull of its members' transformed hull vertices.
fn member_layer(
    geometries: &mut BTreeMap<[u8; 32], Arc<Base>>,
    input: &GroupHullInput,
    keys: &[[u8; 32]],
) -> Result<Option<Layer>, HullError> {
    if input.members.is_empty() {
        return Ok(None);
    }
    let mut points = Vec::new();
    let mut margin = 0.0f64;
    for (m, key) in input.members.iter().zip(keys) {
        let base = match geometries.get(key) {
            Some(b) => b.clone(),
            None => {
                check_finite(&m.points_m)?;
                if m.points_m.is_empty() {
                    return Err(HullError::GroupTree(format!(
                        "group {}: a member has no geometry",
                        input.group
                    )));
                }
                let b = Arc::new(Base::try_new(&m.points_m)?);
                geometries.insert(*key, b.clone());
                b
            }
        };
        let max_norm = base.vertices.iter().fold(0.0f64, |a, v| a.max(v.length()));
        // A world point and its nearest point of the transformed hull are both off by at
        // most one transform error.
        margin = margin.max(2.0 * transform_error_m(&m.pose, max_norm));
        points.extend(base.vertices.iter().map(|&v| m.pose.transform_point(v)));
    }
    check_finite(&points)?;
    Ok(Some(Layer {
        base: Arc::new(Base::try_new(&points)?),
        margin_m: margin,
    }))
}

/// The points whose exact hull is a group's hull: each layer's padded points at its radius.
fn layer_points(
    group: u32,
    layers: &[Option<Layer>],
    padding: &GroupPadding,
    sphere: &SpherePolyhedron,
) -> Result<Vec<DVec3>, HullError> {
    let mut points: Vec<DVec3> = Vec::new();
    for (k, layer) in layers.iter().enumerate() {
        let Some(layer) = layer else { continue };
        let max_abs = layer
            .base
            .vertices
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
        let nominal = padding.member_radius_m + k as f64 * padding.level_step_m;
        // Margin for the rounding of `v + R·s` (each coordinate off by at most ~2 ulps).
        let radius = nominal * (1.0 + 1e-9) + layer.margin_m + 8.0 * f64::EPSILON * max_abs;
        layer.base.padded_points(sphere, radius, &mut points);
    }
    if points.is_empty() {
        return Err(HullError::GroupTree(format!(
            "group {group} has neither members nor children"
        )));
    }
    Ok(points)
}

/// The exact hulls of the point sets of `jobs`, in order. With `parallel`, two or more jobs
/// and two or more cores they are split over this thread and the cache's worker thread (each
/// hull is a pure function of its points, so the split cannot change a result); the first
/// error in job order is returned.
fn hulls_of(
    jobs: Vec<Vec<DVec3>>,
    parallel: bool,
    worker: &mut WorkerSlot,
) -> Result<Vec<Arc<Hull>>, HullError> {
    let one = |p: &Vec<DVec3>| try_convex_hull(p).map(Arc::new);
    // `available_parallelism` reads cgroup files on Linux: asked only when it matters.
    if !parallel
        || jobs.len() < 2
        || (worker.0.is_none()
            && std::thread::available_parallelism().map_or(1, |n| n.get()) < 2)
    {
        return jobs.iter().map(one).collect();
    }
    if worker.0.is_none() {
        worker.0 = HullWorker::try_spawn();
    }
    let Some(w) = &worker.0 else {
        return jobs.iter().map(one).collect();
    };
    // Balance by point count: largest first, each to the lighter side, ties to this thread
    // (the worker starts late: it has to be woken, and is often first queued on this core).
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(jobs[i].len()));
    let mut theirs = vec![false; jobs.len()];
    let (mut load_mine, mut load_theirs) = (0usize, 0usize);
    for i in order {
        if load_mine <= load_theirs {
            load_mine += jobs[i].len();
        } else {
            load_theirs += jobs[i].len();
            theirs[i] = true;
        }
    }
    let mut results: Vec<Option<Result<Arc<Hull>, HullError>>> =
        (0..jobs.len()).map(|_| None).collect();
    let mut batch: Batch = Vec::new();
    let mut mine: Vec<(usize, Vec<DVec3>)> = Vec::new();
    for (i, points) in jobs.into_iter().enumerate() {
        if theirs[i] {
            batch.push((i, points));
        } else {
            mine.push((i, points));
        }
    }
    let sent = w.jobs.send(batch);
    if let Err(mpsc::SendError(batch)) = sent {
        // The worker is gone (it ended after a panic): this thread does its jobs too, and the
        // next parallel update starts a new worker.
        worker.0 = None;
        mine.extend(batch);
    }
    for (i, points) in &mine {
        results[*i] = Some(one(points));
    }
    if let Some(w) = &worker.0 {
        // Wait without parking first (yielding, in case the worker shares this core): the
        // worker's jobs usually finish within the time a wake-up from a futex takes on a VM.
        let deadline = std::time::Instant::now() + std::time::Duration::from_millis(2);
        let reply = loop {
            match w.results.try_recv() {
                Ok(r) => break Ok(r),
                Err(mpsc::TryRecvError::Disconnected) => {
                    break Err(HullError::Internal("hull worker thread ended"))
                }
                Err(mpsc::TryRecvError::Empty) => {
                    if std::time::Instant::now() >= deadline {
                        break w
                            .results
                            .recv()
                            .map_err(|_| HullError::Internal("hull worker thread ended"));
                    }
                    std::thread::yield_now();
                }
            }
        };
        match reply {
            Ok(done) => {
                for (i, r) in done {
                    if let Some(slot) = results.get_mut(i) {
                        *slot = Some(r);
                    }
                }
            }
            Err(e) => {
                worker.0 = None;
                return Err(e);
            }
        }
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or(Err(HullError::Internal("hull job not run"))))
        .collect()
}

/// Indices of `inputs` with children before parents; validates the forest.
fn topological_order(inputs: &[GroupHullInput]) -> Result<Vec<usize>, HullError> {
    let mut index: BTreeMap<u32, usize> = BTreeMap::new();
    for (i, g) in inputs.iter().enumerate() {
        if index.insert(g.group, i).is_some() {
            return Err(HullError::GroupTree(format!("duplicate group {}", g.group)));
        }
    }
    let mut parent: BTreeMap<u32, u32> = BTreeMap::new();
    for g in inputs {
        for &c in &g.children {
            if !index.contains_key(&c) {
                return Err(HullError::GroupTree(format!(
                    "group {} has unknown child {c}",
                    g.group
                )));
            }
            if let Some(p) = parent.insert(c, g.group) {
                return Err(HullError::GroupTree(format!(
                    "group {c} has two parents: {p} and {}",
                    g.group
                )));
            }
        }
    }
    // Depth-first post-order from the roots, in ascending id order.
    let mut order = Vec::with_capacity(inputs.len());
    let mut state = vec![0u8; inputs.len()]; // 0 new, 1 on stack, 2 done
    for (&id, &root) in &index {
        if parent.contains_key(&id) {
            continue;
        }
        let mut stack = vec![(root, 0usize)];
        state[root] = 1;
        while let Some(&mut (i, ref mut k)) = stack.last_mut() {
            let mut kids = inputs[i].children.clone();
            kids.sort_unstable();
            if *k < kids.len() {
                let c = index[&kids[*k]];
                *k += 1;
                if state[c] == 1 {
                    return Err(HullError::GroupTree(format!(
                        "cycle through group {}",
                        kids[*k - 1]
                    )));
                }
                if state[c] == 0 {
                    state[c] = 1;
                    stack.push((c, 0));
                }
            } else {
                state[i] = 2;
                order.push(i);
                stack.pop();
            }
        }
    }
    if order.len() != inputs.len() {
        // Groups not reachable from a root lie on a cycle.
        let on_cycle = inputs
            .iter()
            .enumerate()
            .find(|(i, _)| state[*i] != 2)
            .map_or(0, |(_, g)| g.group);
        return Err(HullError::GroupTree(format!(
            "cycle through group {on_cycle}"
        )));
    }
    Ok(order)
}
