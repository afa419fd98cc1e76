//! The scene's geometry as the grammar needs it: each object's triangles in its own frame
//! (for the trigger ray's exact hit test), its points as the hull library takes them, and the
//! session's hull padding (the group hulls themselves come from `tandem-hull`, see
//! [`crate::hulls`]).

use std::sync::Arc;

use glam::DVec3;
use tandem_hull::{scene_padding, GroupPadding, PaddingOverrides};
use tandem_journal::{Aabb, Pose, Scene, State, TessellateError};

/// A ray: origin and unit direction, in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where it starts.
    pub origin: DVec3,
    /// Unit direction.
    pub direction: DVec3,
}

impl Ray {
    /// The point at distance `t_m` along the ray.
    pub fn at(&self, t_m: f64) -> DVec3 {
        self.origin + self.direction * t_m
    }

    /// The ray expressed in a pose's local frame.
    pub fn to_local(&self, pose: &Pose) -> Ray {
        let inv = pose.rotation.inverse();
        Ray { origin: inv * (self.origin - pose.translation), direction: inv * self.direction }
    }
}

/// One object's shape, prepared for queries.
#[derive(Clone, Debug)]
pub struct ObjectShape {
    /// The object's name.
    pub name: String,
    /// Mesh vertices in the object frame.
    pub vertices: Vec<DVec3>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Axis-aligned bounds of the mesh in the object frame (min, max).
    pub bounds: (DVec3, DVec3),
    /// The mesh's vertices shared with the hull library (the same points as
    /// `tandem_hull::process::try_tessellate_scene` gives tandem-hull and viz).
    pub hull_points: Arc<[DVec3]>,
    /// A bounding-volume hierarchy over `triangles`, for the ray test.
    pub bvh: TriangleBvh,
}

/// Triangles per BVH leaf.
const BVH_LEAF_TRIANGLES: usize = 4;

/// A bounding-volume hierarchy over a mesh's triangles: boxes split at the median centroid
/// along their longest axis. Each box is grown by a small margin so that the rounding of the
/// ray–triangle test can never put a hit outside its box, which keeps [`SceneGeometry::ray_hit`]
/// exactly the minimum over all triangles.
#[derive(Clone, Debug, Default)]
pub struct TriangleBvh {
    nodes: Vec<BvhNode>,
    /// Triangle indices, grouped by leaf.
    order: Vec<u32>,
}

#[derive(Clone, Copy, Debug)]
struct BvhNode {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: `order[start..start + count]`; inner node (`count == 0`): children `start`, `start + 1`.
    start: u32,
    count: u32,
}

impl TriangleBvh {
    /// Builds the hierarchy (deterministic: ties in the median split keep index order).
    pub fn new(vertices: &[DVec3], triangles: &[[u32; 3]]) -> TriangleBvh {
        let mut order: Vec<u32> = (0..triangles.len() as u32).collect();
        let bounds = |t: u32| -> Aabb {
            triangles[t as usize]
                .iter()
                .fold(Aabb::EMPTY, |b, &i| b.including(vertices.get(i as usize).copied().unwrap_or(DVec3::ZERO)))
        };
        let mut nodes = vec![BvhNode { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 }];
        // (node index, range of `order`)
        let mut work = vec![(0usize, 0usize, order.len())];
        while let Some((n, a, b)) = work.pop() {
            let Aabb { lo, hi } = order[a..b].iter().fold(Aabb::EMPTY, |acc, &t| acc.union(bounds(t)));
            let margin = 1e-9 * lo.abs().max(hi.abs()).max_element().max(1e-3);
            let (lo, hi) = (lo - DVec3::splat(margin), hi + DVec3::splat(margin));
            if b - a <= BVH_LEAF_TRIANGLES {
                nodes[n] = BvhNode { lo, hi, start: a as u32, count: (b - a) as u32 };
                continue;
            }
            let axis = (hi - lo).max_position();
            let centre = |t: u32| {
                let tb = bounds(t);
                (tb.lo[axis] + tb.hi[axis]) * 0.5
            };
            let mid = (a + b) / 2;
            order[a..b].sort_by(|&x, &y| centre(x).total_cmp(&centre(y)).then(x.cmp(&y)));
            let left = nodes.len();
            nodes.push(BvhNode { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 });
            nodes.push(BvhNode { lo: DVec3::ZERO, hi: DVec3::ZERO, start: 0, count: 0 });
            nodes[n] = BvhNode { lo, hi, start: left as u32, count: 0 };
            work.push((left, a, mid));
            work.push((left + 1, mid, b));
        }
        TriangleBvh { nodes, order }
    }

    /// The nearest hit at a distance `≥ t_min` (the same as testing every triangle).
    fn nearest(&self, vertices: &[DVec3], triangles: &[[u32; 3]], ray: &Ray, t_min: f64) -> Option<f64> {
        let mut best: Option<f64> = None;
        let mut stack = Vec::with_capacity(32);
        if !self.nodes.is_empty() {
            stack.push(0usize);
        }
        while let Some(n) = stack.pop() {
            let node = self.nodes[n];
            let Some((t0, t1)) = ray_aabb(ray, node.lo, node.hi) else { continue };
            if t1 < 0.0 || best.is_some_and(|bt| t0 > bt) {
                continue;
            }
            if node.count == 0 {
                stack.push(node.start as usize);
                stack.push(node.start as usize + 1);
                continue;
            }
            for &t in &self.order[node.start as usize..(node.start + node.count) as usize] {
                let Some(tri) = triangles.get(t as usize) else { continue };
                let vertex = |k: usize| vertices.get(tri[k] as usize).copied();
                let (Some(a), Some(b), Some(c)) = (vertex(0), vertex(1), vertex(2)) else { continue };
                if let Some(t) = ray_triangle(ray, a, b, c) {
                    if t >= t_min && best.is_none_or(|bt| t < bt) {
                        best = Some(t);
                    }
                }
            }
        }
        best
    }
}

/// Why the scene's geometry could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum GeometryPrepError {
    /// Tessellation failed.
    #[error(transparent)]
    Tessellate(#[from] TessellateError),
}

/// Every object's shape, in scene order, and the session's hull padding.
#[derive(Clone, Debug)]
pub struct SceneGeometry {
    /// Shapes in scene order (index = the object's index in the state).
    pub shapes: Vec<ObjectShape>,
    /// The padding of group hulls (the scene's `hull_padding_m` unless the session overrides it).
    pub padding: GroupPadding,
}

impl SceneGeometry {
    /// Tessellates every object of the scene; hulls padded by the scene's `hull_padding_m`.
    pub fn try_new(scene: &Scene) -> Result<SceneGeometry, GeometryPrepError> {
        Self::try_with_padding(scene, scene_padding(scene, &PaddingOverrides::default()))
    }

    /// Tessellates every object of the scene; hulls padded by `padding` (the session's, e.g.
    /// from `tandem_hull::scene_padding` or a journal's `tandem_hull::padding_from_metadata`).
    pub fn try_with_padding(scene: &Scene, padding: GroupPadding) -> Result<SceneGeometry, GeometryPrepError> {
        let mut shapes = Vec::with_capacity(scene.objects.len());
        for (o, mesh) in scene.objects.iter().zip(scene.try_tessellate_objects()?) {
            let Aabb { lo, hi } = Aabb::from_points(&mesh.vertices);
            let hull_points: Arc<[DVec3]> = Arc::from(mesh.vertices.clone());
            let bvh = TriangleBvh::new(&mesh.vertices, &mesh.triangles);
            shapes.push(ObjectShape {
                bvh,
                name: o.name.clone(),
                vertices: mesh.vertices,
                triangles: mesh.triangles,
                bounds: (lo, hi),
                hull_points,
            });
        }
        Ok(SceneGeometry { shapes, padding })
    }

    /// The index of the object with this name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.shapes.iter().position(|s| s.name == name)
    }

    /// The exact nearest hit of the ray with an object at `pose`: distance along the ray (m).
    pub fn ray_hit(&self, index: usize, pose: &Pose, ray: &Ray) -> Option<f64> {
        let shape = self.shapes.get(index)?;
        let local = ray.to_local(pose);
        let (t0, t1) = ray_aabb(&local, shape.bounds.0, shape.bounds.1)?;
        if t1 < 0.0 {
            return None;
        }
        shape.bvh.nearest(&shape.vertices, &shape.triangles, &local, t0 - 1e-9)
    }

    /// The nearest object the ray hits in this state: (object index, distance in metres).
    /// Ties go to the lower index.
    pub fn pick_object(&self, state: &State, ray: &Ray) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, o) in state.objects().iter().enumerate() {
            if let Some(t) = self.ray_hit(i, &o.pose, ray) {
                if best.is_none_or(|(_, bt)| t < bt) {
                    best = Some((i, t));
                }
            }
        }
        best
    }

    /// Each object's points for the hull library, by object index.
    pub fn hull_points(&self) -> Vec<Arc<[DVec3]>> {
        self.shapes.iter().map(|s| s.hull_points.clone()).collect()
    }
}

/// Slab test: the parameter interval where the ray is inside the box, if any.
pub fn ray_aabb(ray: &Ray, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for k in 0..3 {
        let o = ray.origin[k];
        let d = ray.direction[k];
        if d.abs() < 1e-300 {
            if o < lo[k] || o > hi[k] {
                return None;
            }
        } else {
            let a = (lo[k] - o) / d;
            let b = (hi[k] - o) / d;
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(a);
            t1 = t1.min(b);
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((t0, t1))
}

/// Möller–Trumbore, two-sided: the distance to the triangle along the ray, if it is hit at
/// a distance ≥ 0.
pub fn ray_triangle(ray: &Ray, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let e1 = b - a;
    let e2 = c - a;
    let p = ray.direction.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-18 {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = ray.direction.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t >= 0.0).then_some(t)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn ray_hits_a_box_face_at_the_right_distance() {
        let scene = tandem_journal::scene::load_bundled_scene("plates-and-screw").unwrap();
        let geo = SceneGeometry::try_new(&scene).unwrap();
        let state = State::new(&scene);
        let plate = &state.objects()[0];
        let top = plate.pose.translation + DVec3::new(0.0, 0.0, 0.004);
        let ray = Ray { origin: top + DVec3::new(0.0, 0.0, 0.3), direction: DVec3::NEG_Z };
        let (i, t) = geo.pick_object(&state, &ray).unwrap();
        assert_eq!(i, 0);
        assert!((t - 0.3).abs() < 1e-9, "{t}");
        let miss = Ray { origin: DVec3::new(0.0, 0.0, 1.0), direction: DVec3::Z };
        assert!(geo.pick_object(&state, &miss).is_none());
    }

    /// The BVH gives exactly the brute-force nearest hit (every triangle tested).
    #[test]
    fn bvh_hits_equal_brute_force() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut hits = 0;
        for name in ["gear-train", "plates-and-screw", "fixture"] {
            let scene = tandem_journal::scene::load_bundled_scene(name).unwrap();
            let geo = SceneGeometry::try_new(&scene).unwrap();
            for shape in &geo.shapes {
                let (lo, hi) = shape.bounds;
                let centre = (lo + hi) * 0.5;
                let size = (hi - lo).length().max(1e-3);
                for _ in 0..400 {
                    let mut r = || DVec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                    let origin = centre + r() * size * 1.5;
                    let target = centre + r() * size * 0.5;
                    let Some(direction) = (target - origin).try_normalize() else { continue };
                    let ray = Ray { origin, direction };
                    let brute = shape
                        .triangles
                        .iter()
                        .filter_map(|t| {
                            let [a, b, c] = t.map(|i| shape.vertices[i as usize]);
                            ray_triangle(&ray, a, b, c)
                        })
                        .filter(|&t| ray_aabb(&ray, lo, hi).is_some_and(|(t0, _)| t >= t0 - 1e-9))
                        .min_by(f64::total_cmp);
                    let ours = geo.ray_hit(geo.index_of(&shape.name).unwrap(), &Pose::IDENTITY, &ray);
                    assert_eq!(ours, brute, "{name}/{}: {ray:?}", shape.name);
                    hits += usize::from(ours.is_some());
                }
            }
        }
        assert!(hits > 1000, "too few hits to mean anything: {hits}");
    }
}
