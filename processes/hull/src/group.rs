//! Group hulls: padded hulls of a group's members, nested so that a parent contains its
//! children's hulls plus one more padding step, each built in its group's own frame, with an
//! incremental cache that recomputes only groups whose inputs (members, children, padding,
//! relative poses) changed, and moves the hulls of groups that were only moved.
//!
//! # How a group hull is built (`hull.rule` v3, see `rule.rs`)
//! - Each member's geometry (object-frame points) is reduced once to its exact hull's vertices
//!   and cached by content (BLAKE3), so an edit never re-hulls a mesh.
//! - A group's frame is its pose ([`GroupHullInput::frame`]). Each member's pose relative to
//!   the frame, and each child's frame relative to it, is rounded to a grid of 2⁻⁴⁰ (`frame.rs`):
//!   a group moved as a whole (a drag, `set_group_pose`) keeps them bit for bit, although the
//!   world poses it is computed from change in their last bits.
//! - The group's **member layer** is the exact hull of its members' hull vertices at their
//!   relative poses. Its **parts** are its own member layer (depth 0) and every part of each
//!   child (depth + 1), carried into this group's frame by the child's relative pose.
//! - A part at depth `j` is padded *in its own layer's frame* by `r_j = member_radius_m +
//!   j·level_step_m`: the exact hull of `v + r_j·s` over the layer's Minkowski candidate pairs
//!   `(v, s)` (`s` the directions of a polyhedron circumscribing the unit sphere), cached per
//!   layer and radius. The group's hull in its frame is the exact hull of its parts' padded
//!   vertices, moved into its frame (a group whose only part is its own layer takes that
//!   padded hull as it is); the world hull is that hull moved by the frame (same triangles).
//! - So a dragged group's hull is its cached hull moved, and only its ancestors are hulled
//!   again, from their parts' cached padded vertices.
//!
//! # Guarantee
//! The ball `B(p, member_radius_m + k·level_step_m)` around a member point `p` (its float
//! world position) lies inside the hull of every group `k` levels above the member's group, and
//! every child's hull grown by `level_step_m` lies inside its parent's hull, for any
//! orientations of the frames: the polyhedron contains the unit ball in every orientation, so
//! `T·(L ⊕ r_{j+1}·S) ⊇ T·(L ⊕ r_j·S) ⊕ level_step_m·B` for any rotation `T`. The rounding of
//! relative poses and of every float transform and padded point is covered by margins added to
//! the radii (`frame.rs`). With every frame's rotation the identity the
//! hulls are the same polytopes as padding world-space layers (tests/group.rs checks it
//! against the brute-force Minkowski sum).

mod frame;
mod worker;

use crate::error::HullError;
use crate::padded::{minkowski_pairs, SpherePolyhedron};
use crate::quickhull::{check_finite, try_convex_hull, Hull};
use frame::{extent_bound_m, is_identity, moved_hull, on_pose_grid, pose_bits, rigid_margin_m};
use glam::DVec3;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex, OnceLock};
use tandem_journal::Pose;
use worker::{hulls_of, WorkerSlot};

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
    /// The group's frame in the world (its pose): the hull is built in this frame.
    pub frame: Pose,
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
    /// BLAKE3 of the inputs that determine the hull (members' geometry and relative poses,
    /// children's fingerprints and relative frames, padding, the group's frame).
    pub fingerprint: [u8; 32],
    /// Starts at 1; increases by one whenever the group's hull changes (recomputed in its
    /// frame, or moved with it).
    pub version: u64,
}

/// The hulls of all groups after an update.
#[derive(Debug, Clone, PartialEq)]
pub struct HullSet {
    /// Hull per group id.
    pub hulls: BTreeMap<u32, GroupHull>,
    /// Groups whose hull this update changed (recomputed or moved; ascending).
    pub recomputed: Vec<u32>,
}

/// Padded hulls a layer keeps (by radius and direction count): a layer is padded at one radius
/// per depth it appears at, so a handful covers any hierarchy the cache sees between edits.
const PADDED_KEPT: usize = 8;

/// Unpadded points of one layer: the vertices of their exact hull, or (no 3D hull) the
/// distinct points.
#[derive(Debug)]
struct Base {
    vertices: Vec<DVec3>,
    hull: Option<Hull>,
    /// The largest norm of `vertices`, in metres.
    max_norm_m: f64,
    /// The Minkowski candidate pairs of this base's hull (see [`Base::padded_points`]), with
    /// the number of sphere directions they were computed for.
    candidates: OnceLock<(usize, Vec<(u32, u32)>)>,
    /// Padded hulls of this base: `(radius bits, directions, hull)`.
    padded: Mutex<Vec<(u64, usize, Arc<Hull>)>>,
}

impl Base {
    fn try_new(points: &[DVec3]) -> Result<Self, HullError> {
        let (vertices, hull) = match try_convex_hull(points) {
            Ok(h) => (h.vertices.clone(), Some(h)),
            Err(HullError::Degenerate(_)) => {
                let mut v = points.to_vec();
                v.sort_unstable_by(|a, b| {
                    a.to_array()
                        .partial_cmp(&b.to_array())
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
                v.dedup();
                (v, None)
            }
            Err(e) => return Err(e),
        };
        let max_norm_m = vertices.iter().fold(0.0f64, |a, v| a.max(v.length()));
        Ok(Self { vertices, hull, max_norm_m, candidates: OnceLock::new(), padded: Mutex::new(Vec::new()) })
    }

    /// The padded points of this base at `radius`: `v + radius·s` for its Minkowski candidate
    /// pairs `(v, s)` (see [`minkowski_pairs`]), or every vertex with every direction without
    /// a 3D hull. The pairs do not depend on the radius (the normal fan of
    /// `base ⊕ λ·conv(S)` is the same for every `λ > 0`), and they are a pure function of the
    /// base and the direction count, so caching them cannot make a result depend on the
    /// cache's history.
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

    /// The exact hull of [`Base::padded_points`] at `radius`, kept for the next update (a pure
    /// function of the base, the directions and the radius).
    fn try_padded_hull(&self, sphere: &SpherePolyhedron, radius: f64) -> Result<Arc<Hull>, HullError> {
        let key = (radius.to_bits(), sphere.vertices.len());
        let mut kept = match self.padded.lock() {
            Ok(k) => k,
            Err(poisoned) => poisoned.into_inner(),
        };
        if let Some((_, _, h)) = kept.iter().find(|(r, n, _)| (*r, *n) == key) {
            return Ok(h.clone());
        }
        let mut points = Vec::new();
        self.padded_points(sphere, radius, &mut points);
        let hull = Arc::new(try_convex_hull(&points)?);
        if kept.len() >= PADDED_KEPT {
            kept.remove(0);
        }
        kept.push((key.0, key.1, hull.clone()));
        Ok(hull)
    }
}

/// A member layer as a part of a group: padded in its own frame, then moved into the group's.
#[derive(Debug, Clone)]
struct Part {
    base: Arc<Base>,
    /// From the layer's frame into the group's (`None`: the group's own layer).
    to_group: Option<Pose>,
    /// Levels between the layer's group and this group.
    depth: usize,
    /// Bound on how far the part's points (the base's vertices moved by `to_group`) are from
    /// the true member geometry in this group's frame, in metres.
    margin_m: f64,
    /// A power of two bounding the norm of the part's points in this group's frame, in metres.
    extent_m: f64,
}

#[derive(Debug, Clone)]
struct CachedGroup {
    /// The world hull.
    hull: GroupHull,
    /// The hull in the group's frame.
    local: Arc<Hull>,
    local_fingerprint: [u8; 32],
    member_fingerprint: [u8; 32],
    parts: Vec<Part>,
}

/// A group recomputed in its frame during an update, before its hull is computed.
#[derive(Debug)]
struct Pending {
    fingerprint: [u8; 32],
    local_fingerprint: [u8; 32],
    member_fingerprint: [u8; 32],
    parts: Vec<Part>,
    version: u64,
    frame: Pose,
    /// `Some`: the hull in its frame is already known (one untransformed part).
    local: Option<Arc<Hull>>,
}

/// Fingerprint and parts of a group already handled in this update.
fn group_state<'a>(
    fresh: &'a BTreeMap<u32, CachedGroup>,
    pending: &'a BTreeMap<u32, Pending>,
    group: u32,
) -> Option<(&'a [u8; 32], &'a [Part])> {
    match fresh.get(&group) {
        Some(g) => Some((&g.local_fingerprint, g.parts.as_slice())),
        None => pending.get(&group).map(|p| (&p.local_fingerprint, p.parts.as_slice())),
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

fn hash_f64(h: &mut blake3::Hasher, x: f64) {
    h.update(&x.to_bits().to_le_bytes());
}

fn hash_pose(h: &mut blake3::Hasher, pose: &Pose) {
    for b in pose_bits(pose) {
        h.update(&b.to_le_bytes());
    }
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

fn check_pose(group: u32, what: &str, pose: &Pose) -> Result<(), HullError> {
    let (r, t) = (pose.rotation, pose.translation);
    if r.is_finite() && t.is_finite() && r.length_squared() > 0.0 {
        return Ok(());
    }
    Err(HullError::InvalidParameter(format!(
        "group {group}: {what} is not finite or has a zero rotation: {pose:?}"
    )))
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
    /// fingerprint is unchanged (same `Arc`, bit for bit) and moving, without recomputing, the
    /// hull of a group that only moved as a whole. Groups absent from `inputs` are dropped from
    /// the cache, and so are geometries no member uses any more. Fails on duplicate ids,
    /// unknown children, a child with two parents, cycles, groups without any geometry,
    /// non-finite points or poses, and bad padding.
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
        let by_id: BTreeMap<u32, &GroupHullInput> = inputs.iter().map(|g| (g.group, g)).collect();
        let sphere = match &self.sphere {
            Some(s) if s.vertices.len() == padding.sphere_directions => s.clone(),
            _ => Arc::new(SpherePolyhedron::try_new(padding.sphere_directions)?),
        };
        self.sphere = Some(sphere.clone());
        let mut keys_seen = KeysByAddress::new();
        let mut fresh: BTreeMap<u32, CachedGroup> = BTreeMap::new();
        // Groups recomputed in their frame; those without a hull yet have a job (same order).
        let mut pending: BTreeMap<u32, Pending> = BTreeMap::new();
        let mut jobs: Vec<Vec<DVec3>> = Vec::new();
        let mut job_groups: Vec<u32> = Vec::new();
        let mut used_geometries: BTreeSet<[u8; 32]> = BTreeSet::new();
        let mut recomputed = Vec::new();
        for &i in &order {
            let input = &inputs[i];
            let group = input.group;
            check_pose(group, "the frame", &input.frame)?;
            let frame = normalized(&input.frame);
            let frame_inv = frame.inverse();
            let frame_extent_m = extent_bound_m(frame.translation.length());
            let Members { fingerprint: member_fingerprint, keys, rels } =
                member_keys(&self.keys_by_address, input, &frame_inv, frame_extent_m, &mut keys_seen, &mut used_geometries)?;
            // Children: their fingerprints and frames relative to this one.
            let mut children = input.children.clone();
            children.sort_unstable();
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull group v3");
            h.update(&group.to_le_bytes());
            hash_f64(&mut h, padding.member_radius_m);
            hash_f64(&mut h, padding.level_step_m);
            h.update(&(padding.sphere_directions as u64).to_le_bytes());
            h.update(&member_fingerprint);
            h.update(&(children.len() as u64).to_le_bytes());
            let mut child_frames = Vec::with_capacity(children.len());
            for c in &children {
                let (Some((child_fingerprint, _)), Some(child)) = (group_state(&fresh, &pending, *c), by_id.get(c)) else {
                    return Err(HullError::Internal("child hull missing in order"));
                };
                let t = on_pose_grid(&frame_inv.mul_pose(&normalized(&child.frame)));
                h.update(&c.to_le_bytes());
                h.update(child_fingerprint);
                hash_pose(&mut h, &t);
                child_frames.push(t);
            }
            let local_fingerprint = *h.finalize().as_bytes();
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull world v3");
            h.update(&local_fingerprint);
            hash_pose(&mut h, &frame);
            let fingerprint = *h.finalize().as_bytes();
            let previous = self.groups.get(&group);
            if let Some(prev) = previous.filter(|p| p.hull.fingerprint == fingerprint) {
                fresh.insert(group, prev.clone());
                continue;
            }
            let version = previous.map_or(1, |p| p.hull.version + 1);
            if let Some(prev) = previous.filter(|p| p.local_fingerprint == local_fingerprint) {
                // Moved as a whole: the same hull in its frame, moved.
                let mut moved = prev.clone();
                moved.hull = GroupHull { group, hull: moved_hull(&prev.local, &frame), fingerprint, version };
                fresh.insert(group, moved);
                recomputed.push(group);
                continue;
            }
            // Parts: the own member layer, then every child's parts carried into this frame.
            let own = match previous {
                Some(p) if p.member_fingerprint == member_fingerprint => {
                    p.parts.first().filter(|x| x.to_group.is_none()).cloned()
                }
                _ => member_part(&mut self.geometries, input, &keys, &rels, frame_extent_m)?,
            };
            let mut parts: Vec<Part> = own.into_iter().collect();
            for (c, t) in children.iter().zip(&child_frames) {
                let Some((_, child_parts)) = group_state(&fresh, &pending, *c) else {
                    return Err(HullError::Internal("child hull missing in order"));
                };
                parts.extend(child_parts.iter().map(|p| carried(p, t)));
            }
            let (points, local) = part_points(group, &parts, frame_extent_m, padding, &sphere)?;
            if local.is_none() {
                jobs.push(points);
                job_groups.push(group);
            }
            pending.insert(
                group,
                Pending { fingerprint, local_fingerprint, member_fingerprint, parts, version, frame, local },
            );
            recomputed.push(group);
        }
        let mut computed: BTreeMap<u32, Arc<Hull>> =
            job_groups.into_iter().zip(hulls_of(jobs, self.parallel, &mut self.worker)?).collect();
        for (group, p) in pending {
            let local = match p.local {
                Some(l) => l,
                None => computed.remove(&group).ok_or(HullError::Internal("recomputed group without a hull"))?,
            };
            let hull = GroupHull { group, hull: moved_hull(&local, &p.frame), fingerprint: p.fingerprint, version: p.version };
            let g = CachedGroup {
                hull,
                local,
                local_fingerprint: p.local_fingerprint,
                member_fingerprint: p.member_fingerprint,
                parts: p.parts,
            };
            fresh.insert(group, g);
        }
        recomputed.sort_unstable();
        self.geometries.retain(|k, _| used_geometries.contains(k));
        self.keys_by_address = keys_seen;
        let hulls = fresh.iter().map(|(&id, g)| (id, g.hull.clone())).collect();
        self.groups = fresh;
        Ok(HullSet { hulls, recomputed })
    }
}

/// A group's members as an update sees them.
struct Members {
    /// BLAKE3 of their geometry keys and relative poses.
    fingerprint: [u8; 32],
    /// Geometry keys, in member order.
    keys: Vec<[u8; 32]>,
    /// Poses relative to the group's frame, on the grid.
    rels: Vec<Pose>,
}

/// The members' fingerprint (geometry keys and poses relative to the frame, on the grid),
/// their geometry keys and their relative poses; records the keys as seen and used.
fn member_keys(
    known: &KeysByAddress,
    input: &GroupHullInput,
    frame_inv: &Pose,
    frame_extent_m: f64,
    keys_seen: &mut KeysByAddress,
    used_geometries: &mut BTreeSet<[u8; 32]>,
) -> Result<Members, HullError> {
    let mut keys = Vec::with_capacity(input.members.len());
    let mut rels = Vec::with_capacity(input.members.len());
    let mut h = blake3::Hasher::new();
    h.update(b"tandem-hull members v3");
    hash_f64(&mut h, frame_extent_m);
    h.update(&(input.members.len() as u64).to_le_bytes());
    for m in &input.members {
        check_pose(input.group, "a member pose", &m.pose)?;
        let address = (Arc::as_ptr(&m.points_m).cast::<u8>() as usize, m.points_m.len());
        let key = match known.get(&address) {
            Some((k, _)) => *k,
            None => geometry_key(&m.points_m),
        };
        keys_seen.insert(address, (key, m.points_m.clone()));
        let rel = on_pose_grid(&frame_inv.mul_pose(&normalized(&m.pose)));
        h.update(&key);
        hash_pose(&mut h, &rel);
        used_geometries.insert(key);
        keys.push(key);
        rels.push(rel);
    }
    Ok(Members { fingerprint: *h.finalize().as_bytes(), keys, rels })
}

/// `pose` with its quaternion normalised (the float transforms assume unit quaternions).
fn normalized(pose: &Pose) -> Pose {
    Pose { translation: pose.translation, rotation: pose.rotation.normalize() }
}

/// A child's part as a part of its parent: carried by `t` (the child's frame in the parent's),
/// one level deeper, with the rounding of that step added to its margin.
fn carried(p: &Part, t: &Pose) -> Part {
    let to_group = match &p.to_group {
        None if is_identity(t) => None,
        None => Some(*t),
        Some(u) => Some(t.mul_pose(u)),
    };
    let extent_m = extent_bound_m(t.translation.length() + p.extent_m);
    Part { base: p.base.clone(), to_group, depth: p.depth + 1, margin_m: p.margin_m + 2.0 * rigid_margin_m(extent_m), extent_m }
}

/// The member layer of a group as its depth-0 part: the exact hull of its members' hull
/// vertices at their relative poses `rels`, in the group's frame.
fn member_part(
    geometries: &mut BTreeMap<[u8; 32], Arc<Base>>,
    input: &GroupHullInput,
    keys: &[[u8; 32]],
    rels: &[Pose],
    frame_extent_m: f64,
) -> Result<Option<Part>, HullError> {
    if input.members.is_empty() {
        return Ok(None);
    }
    let mut points = Vec::new();
    let mut margin_m = 0.0f64;
    for ((m, key), rel) in input.members.iter().zip(keys).zip(rels) {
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
        // The world point, its relative pose's image and the frame's inverse image of the
        // world point differ by a composition, a grid rounding and two transforms.
        let extent_m = extent_bound_m(frame_extent_m + rel.translation.length() + base.max_norm_m);
        margin_m = margin_m.max(2.0 * rigid_margin_m(extent_m));
        points.extend(base.vertices.iter().map(|&v| rel.transform_point(v)));
    }
    check_finite(&points)?;
    let base = Arc::new(Base::try_new(&points)?);
    let extent_m = extent_bound_m(base.max_norm_m);
    Ok(Some(Part { base, to_group: None, depth: 0, margin_m, extent_m }))
}

/// The points whose exact hull is a group's hull in its frame (each part's padded hull's
/// vertices, moved into the frame), or, for a group whose only part is its own layer, that
/// padded hull itself.
fn part_points(
    group: u32,
    parts: &[Part],
    frame_extent_m: f64,
    padding: &GroupPadding,
    sphere: &SpherePolyhedron,
) -> Result<(Vec<DVec3>, Option<Arc<Hull>>), HullError> {
    if parts.is_empty() {
        return Err(HullError::GroupTree(format!(
            "group {group} has neither members nor children"
        )));
    }
    let mut points: Vec<DVec3> = Vec::new();
    for p in parts {
        let nominal = padding.member_radius_m + p.depth as f64 * padding.level_step_m;
        let max_abs = p.base.vertices.iter().fold(0.0f64, |m, v| m.max(v.abs().max_element()));
        // The part's own margin, the moves of its padded points into this frame and of this
        // frame into the world, and the rounding of `v + r·s` (~2 ulps per coordinate).
        let world_extent_m = extent_bound_m(frame_extent_m + p.extent_m + nominal);
        let radius = nominal * (1.0 + 1e-9)
            + p.margin_m
            + 2.0 * rigid_margin_m(world_extent_m)
            + 8.0 * f64::EPSILON * max_abs;
        let padded = p.base.try_padded_hull(sphere, radius)?;
        match &p.to_group {
            None if parts.len() == 1 => return Ok((Vec::new(), Some(padded))),
            None => points.extend_from_slice(&padded.vertices),
            Some(t) => points.extend(padded.vertices.iter().map(|&v| t.transform_point(v))),
        }
    }
    check_finite(&points)?;
    Ok((points, None))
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
