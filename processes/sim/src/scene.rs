//! What the simulator simulates: the table, obstacles and objects with geometry, mass and
//! friction, independent of MJCF. Built from a planner problem, a journal scene, or both.

use std::f64::consts::PI;

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use tandem_journal::geometry::Geometry;
use tandem_journal::scene::Scene;
use tandem_journal::Pose;
use tandem_robot::problem::{ObstacleInput, PlanningProblem, Table};
use tandem_robot::spec::{obstacles_of_scene, table_of_scene};
use tandem_robot::shape::{parts_of_geometry, PartsFor, Shape, ShapePart};

use crate::SimError;

/// How an object's orientation error is measured (the angle rule of the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Symmetry {
    /// No symmetry: the angle of the whole rotation between the two orientations.
    #[default]
    None,
    /// Round about its z axis and the same turned end over end (a cylinder, a capsule, a spur
    /// gear: its teeth are not modelled, so its turn about the axis is free; a turned mesh such
    /// as a screw, see [`Symmetry::of_mesh_vertices`]): the angle between the two z axes, up to
    /// turning end over end (`min(θ, 180° − θ)`).
    Axial,
    /// A sphere: every orientation is the same (0).
    Spherical,
}

impl Symmetry {
    /// Orientation error between `a` and `b` under this symmetry (radians, in [0, π]).
    pub fn angle_error_rad(self, a: &glam::DQuat, b: &glam::DQuat) -> f64 {
        match self {
            Symmetry::None => {
                let d = (a.conjugate() * *b).normalize();
                2.0 * d.w.abs().clamp(0.0, 1.0).acos()
            }
            Symmetry::Axial => {
                let c = (*a * DVec3::Z).dot(*b * DVec3::Z).clamp(-1.0, 1.0);
                let t = c.acos();
                t.min(PI - t)
            }
            Symmetry::Spherical => 0.0,
        }
    }

    /// The symmetry of a journal geometry.
    pub fn of_geometry(g: &Geometry) -> Self {
        match g {
            Geometry::Cylinder { .. } | Geometry::Capsule { .. } | Geometry::SpurGear { .. } => {
                Symmetry::Axial
            }
            Geometry::Sphere { .. } => Symmetry::Spherical,
            Geometry::Box { .. } => Symmetry::None,
            Geometry::Mesh(m) => Symmetry::of_mesh_vertices(&m.vertices),
        }
    }

    /// The symmetry of a mesh, from its vertices: [`Symmetry::Axial`] when every vertex off
    /// the z axis lies on a ring about it (one height, one radius) that is a regular polygon of
    /// at least [`AXIAL_RING_SIDES_MIN`] sides, and there is such a ring: a turned part (a
    /// screw: a hexagonal head on a 16-sided shaft), whose turn about its axis the report
    /// does not count (a hexagon's 60° steps are well above the 5° tolerance, and a screw is
    /// driven about its axis anyway). Otherwise [`Symmetry::None`]. Tolerances: 1e-4 of the
    /// mesh's size in radius and height (OBJ files carry about six digits), 1e-3 rad in angle.
    pub fn of_mesh_vertices(vertices: &[DVec3]) -> Self {
        let size = vertices.iter().map(|v| v.length()).fold(0.0, f64::max);
        if !(size.is_finite() && size > 0.0) {
            return Symmetry::None;
        }
        let tol = 1e-4 * size;
        // (height, radius, angle) of each distinct vertex off the axis.
        let mut pts: Vec<(f64, f64, f64)> = Vec::new();
        for v in vertices {
            let r = v.truncate().length();
            if r <= tol {
                continue;
            }
            let p = (v.z, r, v.y.atan2(v.x));
            let same = |q: &(f64, f64, f64)| {
                (q.0 - p.0).abs() <= tol && (q.1 - p.1).abs() <= tol && {
                    let d = (q.2 - p.2).rem_euclid(2.0 * PI);
                    d.min(2.0 * PI - d) * r <= tol
                }
            };
            if !pts.iter().any(same) {
                pts.push(p);
            }
        }
        if pts.is_empty() {
            return Symmetry::None;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
        let mut rings: Vec<Vec<f64>> = Vec::new();
        let mut last: Option<(f64, f64)> = None;
        for &(z, r, a) in &pts {
            match (last, rings.last_mut()) {
                (Some((lz, lr)), Some(ring)) if (z - lz).abs() <= tol && (r - lr).abs() <= tol => {
                    ring.push(a)
                }
                _ => rings.push(vec![a]),
            }
            last = Some((z, r));
        }
        let regular = |ring: &mut Vec<f64>| -> bool {
            let n = ring.len();
            if n < AXIAL_RING_SIDES_MIN {
                return false;
            }
            ring.sort_by(f64::total_cmp);
            let step = 2.0 * PI / n as f64;
            (0..n).all(|k| {
                let next = if k + 1 < n { ring[k + 1] } else { ring[0] + 2.0 * PI };
                (next - ring[k] - step).abs() <= 1e-3
            })
        };
        if rings.iter_mut().all(regular) {
            Symmetry::Axial
        } else {
            Symmetry::None
        }
    }

    /// The symmetry of collision parts: one cylinder, capsule or sphere centred on the object's
    /// z axis (and, but for a sphere, along it).
    pub fn of_parts(parts: &[ShapePart]) -> Self {
        let [p] = parts else {
            return Symmetry::None;
        };
        let t = p.pose.translation;
        let on_axis = t.x.abs() < 1e-12 && t.y.abs() < 1e-12;
        let along = (p.pose.rotation * DVec3::Z).z.abs() > 1.0 - 1e-12;
        match p.shape {
            Shape::Sphere { .. } if on_axis => Symmetry::Spherical,
            Shape::Cylinder { .. } | Shape::Capsule { .. }
                if on_axis && along && t.z.abs() < 1e-12 =>
            {
                Symmetry::Axial
            }
            _ => Symmetry::None,
        }
    }
}

/// Fewest sides of a vertex ring for a mesh to count as round about its axis
/// ([`Symmetry::of_mesh_vertices`]): a hexagon (a screw's or a nut's head).
pub const AXIAL_RING_SIDES_MIN: usize = 6;

/// A free body: one part on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimObject {
    /// Unique name.
    pub name: String,
    /// Geometry in the object frame.
    pub parts: Vec<ShapePart>,
    /// Mass (kilograms), shared over the parts by volume.
    pub mass_kg: f64,
    /// Coulomb (sliding) friction coefficient.
    pub friction: f64,
    /// Where the physical part lies (world frame).
    pub start_pose: Pose,
    /// Where the user put the replica (world frame); the pose settling starts from.
    pub authored_pose: Pose,
    /// How its orientation error is measured.
    #[serde(default)]
    pub symmetry: Symmetry,
}

/// A fixed obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimObstacle {
    /// Name.
    pub name: String,
    /// Geometry in the obstacle frame.
    pub parts: Vec<ShapePart>,
    /// World pose.
    pub pose: Pose,
}

/// The table: a box whose top is the plane z = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimTable {
    /// Centre of the top in the world xy plane (metres).
    pub center_m: DVec2,
    /// Half extents of the top (metres).
    pub half_extents_m: DVec2,
    /// Thickness below z = 0 (metres).
    pub thickness_m: f64,
    /// Friction coefficient of the top.
    pub friction: f64,
}

impl SimTable {
    /// The planner's table, with the top's friction [`DEFAULT_FRICTION`].
    pub fn of(t: &Table) -> SimTable {
        SimTable { center_m: t.center_m, half_extents_m: t.half_extents_m, thickness_m: t.thickness_m, friction: DEFAULT_FRICTION }
    }
}

impl SimObstacle {
    /// The planner's obstacle.
    pub fn of(o: &ObstacleInput) -> SimObstacle {
        SimObstacle { name: o.name.clone(), parts: o.parts.clone(), pose: o.pose }
    }
}

/// Everything the simulator needs besides the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimScene {
    /// The table.
    pub table: SimTable,
    /// Free bodies.
    pub objects: Vec<SimObject>,
    /// Fixed obstacles.
    pub obstacles: Vec<SimObstacle>,
    /// Robot base in the world.
    pub robot_base: Pose,
}

/// Default density for objects without a mass (kilograms per cubic metre; ABS plastic).
pub const DEFAULT_DENSITY_KG_PER_M3: f64 = 1050.0;
/// Default friction for objects without one.
pub const DEFAULT_FRICTION: f64 = 0.6;

/// The convex pieces the simulator uses for a journal geometry ([`PartsFor::Contact`], see
/// `docs/sim.md`), after checking the geometry.
pub fn try_parts_of_geometry(g: &Geometry) -> Result<Vec<ShapePart>, SimError> {
    g.validate()
        .map_err(|e| SimError::InvalidScene(format!("geometry: {e}")))?;
    parts_of_geometry(g, PartsFor::Contact)
        .ok_or_else(|| SimError::InvalidScene("geometry: a mesh without vertices".into()))
}

impl SimScene {
    /// A scene from a planning problem alone: the planner's collision shapes, masses from
    /// [`DEFAULT_DENSITY_KG_PER_M3`], friction [`DEFAULT_FRICTION`].
    pub fn try_from_problem(problem: &PlanningProblem) -> Result<Self, SimError> {
        let parts = |ps: &[ShapePart]| -> Vec<ShapePart> { ps.to_vec() };
        let objects = problem
            .objects
            .iter()
            .map(|o| {
                let parts = parts(&o.parts);
                let volume: f64 = parts.iter().map(|p| p.shape.volume_m3()).sum();
                SimObject {
                    name: o.name.clone(),
                    parts,
                    mass_kg: volume * DEFAULT_DENSITY_KG_PER_M3,
                    friction: DEFAULT_FRICTION,
                    start_pose: o.start_pose,
                    authored_pose: o.authored_pose,
                    symmetry: Symmetry::of_parts(&o.parts),
                }
            })
            .collect();
        let scene = SimScene {
            table: SimTable::of(&problem.table),
            objects,
            obstacles: problem.obstacles.iter().map(SimObstacle::of).collect(),
            robot_base: problem.robot_base,
        };
        scene.try_validate()?;
        Ok(scene)
    }

    /// A scene from a planning problem whose objects are described in a journal scene: poses,
    /// table, obstacles and robot base from the problem; geometry (see
    /// [`try_parts_of_geometry`]), mass and friction from the scene, matched by name.
    pub fn try_from_problem_and_scene(
        problem: &PlanningProblem,
        scene: &Scene,
    ) -> Result<Self, SimError> {
        let mut out = Self::try_from_problem(problem)?;
        for o in &mut out.objects {
            let so = scene
                .objects
                .iter()
                .find(|s| s.name == o.name)
                .ok_or_else(|| {
                    SimError::InvalidScene(format!(
                        "object {:?} of the problem is not in scene {:?}",
                        o.name, scene.name
                    ))
                })?;
            o.parts = try_parts_of_geometry(&so.geometry)?;
            o.mass_kg = so.mass_kg;
            o.friction = so.friction;
            o.symmetry = Symmetry::of_geometry(&so.geometry);
        }
        out.try_validate()?;
        Ok(out)
    }

    /// A scene from a journal scene alone (start and authored poses as in the scene file).
    pub fn try_from_journal_scene(scene: &Scene) -> Result<Self, SimError> {
        let objects = scene
            .objects
            .iter()
            .map(|o| {
                Ok(SimObject {
                    name: o.name.clone(),
                    parts: try_parts_of_geometry(&o.geometry)?,
                    mass_kg: o.mass_kg,
                    friction: o.friction,
                    start_pose: o.start_pose,
                    authored_pose: o.authored_pose,
                    symmetry: Symmetry::of_geometry(&o.geometry),
                })
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        let out = SimScene {
            table: SimTable::of(&table_of_scene(scene)),
            objects,
            obstacles: obstacles_of_scene(scene).iter().map(SimObstacle::of).collect(),
            robot_base: Pose::IDENTITY,
        };
        out.try_validate()?;
        Ok(out)
    }

    /// Index of the object named `name`.
    pub fn object_index(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// Checks names, numbers and shapes; a bad scene gets a clear error.
    pub fn try_validate(&self) -> Result<(), SimError> {
        let bad = |m: String| Err(SimError::InvalidScene(m));
        let t = &self.table;
        if !(t.center_m.is_finite()
            && t.half_extents_m.min_element() > 0.0
            && t.half_extents_m.is_finite()
            && t.thickness_m > 0.0
            && t.thickness_m.is_finite()
            && t.friction >= 0.0
            && t.friction.is_finite())
        {
            return bad(
                "the table needs a finite centre, positive size and thickness, and friction >= 0"
                    .into(),
            );
        }
        if !self.robot_base.is_finite() {
            return bad("the robot base pose is not finite".into());
        }
        for (i, o) in self.objects.iter().enumerate() {
            if o.name.is_empty() || self.objects[..i].iter().any(|p| p.name == o.name) {
                return bad(format!("object name {:?} is empty or used twice", o.name));
            }
            if o.parts.is_empty() {
                return bad(format!("object {:?} has no geometry", o.name));
            }
            if !(o.mass_kg.is_finite() && o.mass_kg > 0.0) {
                return bad(format!(
                    "object {:?} needs a positive mass, got {} kg",
                    o.name, o.mass_kg
                ));
            }
            if !(o.friction.is_finite() && o.friction >= 0.0) {
                return bad(format!(
                    "object {:?} needs friction >= 0, got {}",
                    o.name, o.friction
                ));
            }
            if !(o.start_pose.is_finite() && o.authored_pose.is_finite()) {
                return bad(format!("object {:?} has a non-finite pose", o.name));
            }
            for p in &o.parts {
                if !p.shape.is_valid() || !p.pose.is_finite() {
                    return bad(format!(
                        "object {:?} has a degenerate or non-finite part",
                        o.name
                    ));
                }
            }
        }
        for o in &self.obstacles {
            if o.parts
                .iter()
                .any(|p| !p.shape.is_valid() || !p.pose.is_finite())
                || !o.pose.is_finite()
            {
                return bad(format!(
                    "obstacle {:?} has a degenerate or non-finite part",
                    o.name
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize, r: f64, z: f64, phase: f64) -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let a = phase + 2.0 * PI * k as f64 / n as f64;
                DVec3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    }

    #[test]
    fn the_bundled_screw_is_round_about_its_shaft() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/meshes/screw.obj");
        let mesh = tandem_journal::geometry::TriMesh::try_load(&path, 1.0).expect("the screw loads");
        assert_eq!(Symmetry::of_mesh_vertices(&mesh.vertices), Symmetry::Axial);
        assert_eq!(Symmetry::of_geometry(&Geometry::Mesh(mesh)), Symmetry::Axial);
    }

    #[test]
    fn a_mesh_is_round_only_if_every_ring_is_a_regular_polygon_of_six_sides_or_more() {
        // A hexagonal head on a 16-sided shaft, with points on the axis: round.
        let mut screw = ring(6, 0.006, 0.004, 0.1);
        screw.extend(ring(6, 0.006, 0.0, 0.1));
        screw.extend(ring(16, 0.0025, 0.0, 0.0));
        screw.extend(ring(16, 0.0025, -0.02, 0.0));
        screw.push(DVec3::new(0.0, 0.0, 0.004));
        assert_eq!(Symmetry::of_mesh_vertices(&screw), Symmetry::Axial);
        // A square bar (rings of four): not round.
        let mut bar = ring(4, 0.01, 0.0, 0.3);
        bar.extend(ring(4, 0.01, 0.05, 0.3));
        assert_eq!(Symmetry::of_mesh_vertices(&bar), Symmetry::None);
        // One vertex of the hexagon pulled out by 1 mm: not round.
        let mut bent = screw.clone();
        bent[0] *= 1.0 + 0.001 / 0.006;
        assert_eq!(Symmetry::of_mesh_vertices(&bent), Symmetry::None);
        // A hexagon with uneven angles: not round.
        let mut skew = screw.clone();
        skew[1] = DVec3::new(0.006 * 1.2f64.cos(), 0.006 * 1.2f64.sin(), 0.004);
        assert_eq!(Symmetry::of_mesh_vertices(&skew), Symmetry::None);
        // Off the axis: not round about the object's z axis.
        let shifted: Vec<DVec3> = screw.iter().map(|v| *v + DVec3::new(0.002, 0.0, 0.0)).collect();
        assert_eq!(Symmetry::of_mesh_vertices(&shifted), Symmetry::None);
    }
}
