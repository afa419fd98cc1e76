//! Hull colliders for grip selection, visibility and the empty-region check.
//!
//! INTERIM COLLIDER: `tandem-hull` has an exact Quickhull (`try_convex_hull`, used here) but
//! not yet its padded group hulls, ray-vs-hull and point-in-hull queries. Until it does, this
//! module pads and nests hulls itself: a group's collider is the convex hull of its member
//! objects' extreme points and its children's collider vertices, each grown by a regular
//! icosahedron that circumscribes a ball of the scene's `hull_padding_m` (so the collider
//! contains every padded input point, padded once more per nesting level). When the hull
//! library's group hulls land, replace [`Colliders::update`] with them and keep the queries.

use std::collections::BTreeMap;

use glam::DVec3;
use tandem_journal::{GroupId, Pose, State};

use crate::geometry::{Ray, SceneGeometry};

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
    objects: Vec<(u32, Pose)>,
    children: Vec<GroupId>,
    collider: Option<Collider>,
}

/// The colliders of every group of a state, recomputed only for groups whose inputs changed.
#[derive(Clone, Debug, Default)]
pub struct Colliders {
    entries: BTreeMap<GroupId, Entry>,
    padded_objects: Vec<Vec<DVec3>>,
    /// How many group colliders were recomputed by the last update.
    pub last_recomputed: usize,
}

impl Colliders {
    /// Colliders for nothing yet; call [`Colliders::update`].
    pub fn new(geometry: &SceneGeometry) -> Colliders {
        // padding is rotation invariant, so each object's first padding is done once, in its frame
        let padded_objects = geometry
            .shapes
            .iter()
            .map(|s| {
                let mut pts = Vec::new();
                pad_points(s.extreme_points.iter().copied(), geometry.hull_padding_m, &mut pts);
                match tandem_hull::try_convex_hull(&pts) {
                    Ok(h) => h.vertices,
                    Err(_) => pts,
                }
            })
            .collect();
        Colliders { entries: BTreeMap::new(), padded_objects, last_recomputed: 0 }
    }

    /// Brings the colliders up to date with the state.
    pub fn update(&mut self, state: &State, geometry: &SceneGeometry) {
        self.last_recomputed = 0;
        let live: Vec<GroupId> = state.groups().map(|g| g.id).collect();
        self.entries.retain(|id, _| live.binary_search(id).is_ok());
        let mut changed: BTreeMap<GroupId, bool> = BTreeMap::new();
        // deepest groups first, so children are ready before their parents
        let mut order: Vec<(usize, GroupId)> = live.iter().map(|&g| (state.depth(g), g)).collect();
        order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, id) in order {
            let Some(g) = state.group(id) else { continue };
            let objects: Vec<(u32, Pose)> = g.objects.iter().map(|&o| (o, state.objects()[o as usize].pose)).collect();
            let child_changed = g.children.iter().any(|c| changed.get(c).copied().unwrap_or(true));
            let same = !child_changed
                && self.entries.get(&id).is_some_and(|e| e.objects == objects && e.children == g.children);
            changed.insert(id, !same);
            if same {
                continue;
            }
            let mut points = Vec::new();
            for (o, pose) in &objects {
                if let Some(pts) = self.padded_objects.get(*o as usize) {
                    points.extend(pts.iter().map(|p| pose.transform_point(*p)));
                }
            }
            for c in &g.children {
                if let Some(col) = self.entries.get(c).and_then(|e| e.collider.as_ref()) {
                    pad_points(col.vertices.iter().copied(), geometry.hull_padding_m, &mut points);
                }
            }
            let collider = Collider::from_points(&points);
            self.entries.insert(id, Entry { objects, children: g.children.clone(), collider });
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
