//! Hull colliders for grip selection, visibility and the empty-region check.
//!
//! INTERIM COLLIDER: `tandem-hull` has an exact Quickhull (`try_convex_hull`, used here) but
//! not yet its padded group hulls, ray-vs-hull and point-in-hull queries. Until it does, this
//! module pads and nests hulls itself: a group's collider is the convex hull of its member
//! objects' extreme points and its children's collider vertices, each grown by a regular
//! icosahedron that circumscribes a ball of the scene's `hull_padding_m` (so the collider
//! contains every padded input point, padded once more per nesting level; see [`Colliders`]
//! for how that is computed without re-padding each level). When the hull
//! library's group hulls land, replace [`Colliders::update`] with them and keep the queries.

use std::collections::BTreeMap;

use glam::DVec3;
use tandem_journal::{GroupId, Pose, State};

use crate::geometry::{Ray, SceneGeometry};

/// Nesting levels whose padded object shapes are prepared when the colliders are created
/// (deeper ones are computed on first use and cached).
pub const PRECOMPUTED_LEVELS: u32 = 3;

/// Inradius of a regular icosahedron of circumradius 1.
const ICOSAHEDRON_INRADIUS: f64 = 0.794_654_472_291_766_1;

/// The 12 vertices of a regular icosahedron with unit circumradius.
fn icosahedron() -> [DVec3; 12] {
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let raw = [
        [-1.0, phi, 0.0],
        [1.0, phi, 0.0],
        [-1.0, -phi, 0.0],
        [1.0, -phi, 0.0],
        [0.0, -1.0, phi],
        [0.0, 1.0, phi],
        [0.0, -1.0, -phi],
        [0.0, 1.0, -phi],
        [phi, 0.0, -1.0],
        [phi, 0.0, 1.0],
        [-phi, 0.0, -1.0],
        [-phi, 0.0, 1.0],
    ];
    raw.map(|[x, y, z]| DVec3::new(x, y, z).normalize())
}

/// Grows each point by an icosahedron that contains the ball of radius `pad_m` around it.
fn pad_points(points: impl Iterator<Item = DVec3>, pad_m: f64, out: &mut Vec<DVec3>) {
    if pad_m <= 0.0 {
        out.extend(points);
        return;
    }
    let ico = icosahedron();
    let scale = pad_m / ICOSAHEDRON_INRADIUS * (1.0 + 1e-9);
    for p in points {
        out.extend(ico.iter().map(|d| p + *d * scale));
    }
}

/// A convex collider: its vertices and outward face planes (`normal · x ≤ offset_m` inside).
#[derive(Clone, Debug, PartialEq)]
pub struct Collider {
    /// Hull vertices (world, metres).
    pub vertices: Vec<DVec3>,
    /// Outward unit normals and offsets of the faces.
    pub planes: Vec<(DVec3, f64)>,
    /// The mean of the vertices (a point inside).
    pub centre: DVec3,
}

impl Collider {
    fn from_points(points: &[DVec3]) -> Option<Collider> {
        let hull = tandem_hull::try_convex_hull(points).ok()?;
        let planes = hull.planes.iter().map(|p| (p.normal, p.offset_m)).collect();
        let centre = hull.vertices.iter().copied().sum::<DVec3>() / hull.vertices.len().max(1) as f64;
        Some(Collider { vertices: hull.vertices, planes, centre })
    }

    /// Whether the point is inside or on the collider.
    pub fn contains(&self, p: DVec3) -> bool {
        self.planes.iter().all(|(n, d)| n.dot(p) <= *d + 1e-12)
    }

    /// The interval of ray parameters inside the collider, if the ray meets it ahead.
    pub fn ray_interval(&self, ray: &Ray) -> Option<(f64, f64)> {
        let mut t0 = 0.0f64;
        let mut t1 = f64::INFINITY;
        for (n, d) in &self.planes {
            let denom = n.dot(ray.direction);
            let dist = d - n.dot(ray.origin); // ≥ 0 when the origin is inside this plane
            if denom.abs() < 1e-300 {
                if dist < 0.0 {
                    return None;
                }
            } else {
                let t = dist / denom;
                if denom > 0.0 {
                    t1 = t1.min(t);
                } else {
                    t0 = t0.max(t);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((t0, t1))
    }
}

#[derive(Clone, Debug)]
struct Entry {
    /// Every object in the group's subtree: (index, padding levels, pose).
    inputs: Vec<(u32, u32, Pose)>,
    collider: Option<Collider>,
}

/// The colliders of every group of a state, recomputed only for groups whose inputs changed.
///
/// Padding a child's collider once more is a Minkowski sum with the icosahedron again, and
/// `hull(A ⊕ I) ⊕ I = hull(A ⊕ 2I)`; so a group's collider is computed directly from every
/// object in its subtree, each grown by `levels × hull_padding_m` (levels = 1 for its own
/// objects, 2 for its children's, ...). That is the same set as padding level by level, with
/// no growth in the number of points per level.
#[derive(Clone, Debug, Default)]
pub struct Colliders {
    entries: BTreeMap<GroupId, Entry>,
    extreme_points: Vec<Vec<DVec3>>,
    padded: BTreeMap<(u32, u32), Vec<DVec3>>,
    pad_m: f64,
    /// How many group colliders were recomputed by the last update.
    pub last_recomputed: usize,
}

impl Colliders {
    /// Colliders for nothing yet; call [`Colliders::update`]. Each object's padded shape for
    /// the first [`PRECOMPUTED_LEVELS`] nesting levels is computed here, once per scene.
    pub fn new(geometry: &SceneGeometry) -> Colliders {
        let mut c = Colliders {
            entries: BTreeMap::new(),
            extreme_points: geometry.shapes.iter().map(|s| s.extreme_points.clone()).collect(),
            padded: BTreeMap::new(),
            pad_m: geometry.hull_padding_m,
            last_recomputed: 0,
        };
        for o in 0..geometry.shapes.len() as u32 {
            for levels in 1..=PRECOMPUTED_LEVELS {
                c.padded_points(o, levels);
            }
        }
        c
    }

    /// An object's extreme points grown by `levels` paddings, in its own frame (padding is
    /// rotation invariant), cached.
    fn padded_points(&mut self, object: u32, levels: u32) -> &[DVec3] {
        let pad_m = self.pad_m * f64::from(levels);
        let base = self.extreme_points.get(object as usize).cloned().unwrap_or_default();
        self.padded.entry((object, levels)).or_insert_with(|| {
            let mut pts = Vec::new();
            pad_points(base.into_iter(), pad_m, &mut pts);
            match tandem_hull::try_convex_hull(&pts) {
                Ok(h) => h.vertices,
                Err(_) => pts,
            }
        })
    }

    /// Brings the colliders up to date with the state.
    pub fn update(&mut self, state: &State, _geometry: &SceneGeometry) {
        self.last_recomputed = 0;
        let live: Vec<GroupId> = state.groups().map(|g| g.id).collect();
        self.entries.retain(|id, _| live.binary_search(id).is_ok());
        for id in live {
            let mut inputs: Vec<(u32, u32, Pose)> = Vec::new();
            let mut stack = vec![(id, 1u32)];
            while let Some((g, levels)) = stack.pop() {
                let Some(group) = state.group(g) else { continue };
                for &o in &group.objects {
                    inputs.push((o, levels, state.objects()[o as usize].pose));
                }
                for &c in &group.children {
                    stack.push((c, levels + 1));
                }
            }
            inputs.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
            if self.entries.get(&id).is_some_and(|e| e.inputs == inputs) {
                continue;
            }
            let mut points = Vec::new();
            for (o, levels, pose) in &inputs {
                let local = self.padded_points(*o, *levels);
                points.extend(local.iter().map(|p| pose.transform_point(*p)));
            }
            let collider = Collider::from_points(&points);
            self.entries.insert(id, Entry { inputs, collider });
            self.last_recomputed += 1;
        }
    }

    /// The collider of a group (`None` if unknown or degenerate).
    pub fn get(&self, group: GroupId) -> Option<&Collider> {
        self.entries.get(&group).and_then(|e| e.collider.as_ref())
    }

    /// Groups with a collider, ascending.
    pub fn groups(&self) -> impl Iterator<Item = (GroupId, &Collider)> {
        self.entries.iter().filter_map(|(id, e)| e.collider.as_ref().map(|c| (*id, c)))
    }
}
