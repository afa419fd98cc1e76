//! Collision model: robot capsules (from the robot description) against the table, obstacles,
//! objects and a carried object, with parry3d.

use glam::{DAffine3, DQuat, DVec3, Quat, Vec3};
use parry3d::math::Pose as PPose;
use parry3d::query::intersection_test;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, Shape as PShape};

use tandem_journal::Pose;
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::{Joints, Kinematics, RobotModel, DOF};

/// One collision body: a parry shape at a world pose with its world AABB.
#[derive(Debug, Clone)]
pub struct Body {
    shape: BodyShape,
    pose: PPose,
    lo: DVec3,
    hi: DVec3,
}

#[derive(Debug, Clone)]
enum BodyShape {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Ball(Ball),
    Capsule(Capsule),
}

impl BodyShape {
    fn as_dyn(&self) -> &dyn PShape {
        match self {
            BodyShape::Cuboid(s) => s,
            BodyShape::Cylinder(s) => s,
            BodyShape::Ball(s) => s,
            BodyShape::Capsule(s) => s,
        }
    }
}

fn ppose(p: &Pose) -> PPose {
    let t = p.translation.as_vec3();
    let q = p.rotation;
    PPose::from_parts(
        t,
        Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

impl Body {
    /// A body for one shape part of an owner at `owner_pose`, inflated by `margin_m`.
    pub fn from_part(part: &ShapePart, owner_pose: &Pose, margin_m: f64) -> Body {
        let w = owner_pose.mul_pose(&part.pose);
        let m = margin_m as f32;
        let (shape, pose) = match part.shape {
            Shape::Box { half_extents_m } => (
                BodyShape::Cuboid(Cuboid::new(half_extents_m.as_vec3() + Vec3::splat(m))),
                w,
            ),
            // A convex mesh (a contact shape; the planner's parts of a journal geometry are
            // primitives) is checked as its box about the part frame, which contains it.
            Shape::ConvexMesh { .. } => (
                BodyShape::Cuboid(Cuboid::new(
                    part.shape.local_half_extents_m().as_vec3() + Vec3::splat(m),
                )),
                w,
            ),
            // parry's cylinders and capsules run along y; ours along z.
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => (
                BodyShape::Cylinder(Cylinder::new(half_height_m as f32 + m, radius_m as f32 + m)),
                w.mul_pose(&Pose::new(
                    DVec3::ZERO,
                    DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
                )),
            ),
            Shape::Sphere { radius_m } => (BodyShape::Ball(Ball::new(radius_m as f32 + m)), w),
            Shape::Capsule {
                radius_m,
                half_height_m,
            } => (
                BodyShape::Capsule(Capsule::new_z(half_height_m as f32, radius_m as f32 + m)),
                w,
            ),
        };
        let he = part.shape.local_half_extents_m() + DVec3::splat(margin_m);
        let r = glam::DMat3::from_quat(w.rotation);
        let ext = DVec3::new(
            r.row(0).abs().dot(he),
            r.row(1).abs().dot(he),
            r.row(2).abs().dot(he),
        );
        Body {
            shape,
            pose: ppose(&pose),
            lo: w.translation - ext,
            hi: w.translation + ext,
        }
    }

    /// A capsule between two world points.
    pub fn capsule(a: DVec3, b: DVec3, radius_m: f64) -> Body {
        Body {
            shape: BodyShape::Capsule(Capsule::new(a.as_vec3(), b.as_vec3(), radius_m as f32)),
            pose: PPose::IDENTITY,
            lo: a.min(b) - DVec3::splat(radius_m),
            hi: a.max(b) + DVec3::splat(radius_m),
        }
    }

    /// True if the two bodies intersect.
    pub fn intersects(&self, other: &Body) -> bool {
        if self.lo.cmpgt(other.hi).any() || other.lo.cmpgt(self.hi).any() {
            return false;
        }
        match intersection_test(
            &self.pose,
            self.shape.as_dyn(),
            &other.pose,
            other.shape.as_dyn(),
        ) {
            Ok(r) => r.intersecting,
            // Unsupported pairs count as colliding (conservative).
            Err(_) => true,
        }
    }
}

/// The environment a motion is checked against.
#[derive(Debug, Clone, Default)]
pub struct Environment {
    /// The table slab.
    pub table: Vec<Body>,
    /// Obstacles and objects at their current poses.
    pub bodies: Vec<Body>,
}

/// An object rigidly held at the TCP: parts and the TCP-to-object transform.
#[derive(Debug, Clone)]
pub struct Carried {
    /// Parts in the object frame.
    pub parts: Vec<ShapePart>,
    /// Object pose in the TCP frame (the inverse grasp).
    pub tcp_to_object: Pose,
}

/// Robot collision model: capsules bound to DH frames, in the base frame placed at `base`.
#[derive(Debug, Clone)]
pub struct RobotCollision {
    kin: Kinematics,
    base: DAffine3,
    capsules: Vec<(usize, DVec3, DVec3, f64, bool)>,
    /// Per capsule: `Some(radius)` for a finger, checked against the table with that radius
    /// (its own radius plus the finger-to-table margin) instead of the inflated one.
    finger_table_radius: Vec<Option<f64>>,
    self_pairs: Vec<(usize, usize)>,
    /// Capsules not checked against the carried object (the tool and the last wrist).
    carried_exempt: Vec<usize>,
    margin_m: f64,
}

impl RobotCollision {
    /// Builds the model; capsules are inflated by `margin_m`, fingers against the table too
    /// (see [`RobotCollision::with_finger_table_margin`]).
    pub fn new(model: &RobotModel, kin: Kinematics, base: &Pose, margin_m: f64) -> Self {
        let capsules: Vec<_> = model
            .all_capsules()
            .map(|c| (c.frame, c.a(), c.b(), c.radius_m + margin_m, c.environment))
            .collect();
        let finger_table_radius = model
            .all_capsules()
            .map(|c| c.finger.then_some(c.radius_m + margin_m))
            .collect();
        let carried_exempt = model
            .all_capsules()
            .enumerate()
            .filter(|(_, c)| c.frame >= DOF - 1)
            .map(|(i, _)| i)
            .collect();
        Self {
            kin,
            base: base.to_affine(),
            capsules,
            finger_table_radius,
            self_pairs: model.self_collision_index_pairs(),
            carried_exempt,
            margin_m,
        }
    }

    /// Checks the finger capsules (`finger` in the robot description) against the table
    /// inflated by `margin_m` instead of the general margin; against the robot, obstacles,
    /// objects and a carried part they keep the general margin. A margin above the general one
    /// is clamped to it, so this never makes the check stricter than [`RobotCollision::new`].
    pub fn with_finger_table_margin(mut self, model: &RobotModel, margin_m: f64) -> Self {
        let m = margin_m.clamp(0.0, self.margin_m.max(0.0));
        self.finger_table_radius = model
            .all_capsules()
            .map(|c| c.finger.then_some(c.radius_m + m))
            .collect();
        self
    }

    /// The kinematics used.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The world TCP pose at `q`.
    pub fn tcp_world(&self, q: &Joints) -> Pose {
        Pose::from_affine(&(self.base * self.kin.fk_tcp(q)))
    }

    /// World capsule bodies at `q`.
    pub fn bodies(&self, q: &Joints) -> Vec<Body> {
        self.bodies_at(&self.kin.fk_frames(q))
    }

    fn bodies_at(&self, frames: &[DAffine3]) -> Vec<Body> {
        self.capsules
            .iter()
            .map(|&(f, a, b, r, _)| {
                let t = self.base * frames[f];
                Body::capsule(t.transform_point3(a), t.transform_point3(b), r)
            })
            .collect()
    }

    /// True if the robot at `q` (with an optional carried object) collides.
    pub fn in_collision(&self, q: &Joints, env: &Environment, carried: Option<&Carried>) -> bool {
        let frames = self.kin.fk_frames(q);
        let bodies = self.bodies_at(&frames);
        for &(i, j) in &self.self_pairs {
            if bodies[i].intersects(&bodies[j]) {
                return true;
            }
        }
        for (k, b) in bodies.iter().enumerate() {
            let (f, a, bb, _, environment) = self.capsules[k];
            if !environment {
                continue;
            }
            if env.bodies.iter().any(|e| b.intersects(e)) {
                return true;
            }
            let hit_table = match self.finger_table_radius.get(k).copied().flatten() {
                Some(r) => {
                    let t = self.base * frames[f];
                    let finger = Body::capsule(t.transform_point3(a), t.transform_point3(bb), r);
                    env.table.iter().any(|e| finger.intersects(e))
                }
                None => env.table.iter().any(|e| b.intersects(e)),
            };
            if hit_table {
                return true;
            }
        }
        if let Some(c) = carried {
            let obj_pose = self.tcp_world(q).mul_pose(&c.tcp_to_object);
            for part in &c.parts {
                let body = Body::from_part(part, &obj_pose, self.margin_m);
                if env
                    .table
                    .iter()
                    .chain(&env.bodies)
                    .any(|e| body.intersects(e))
                {
                    return true;
                }
                for (k, b) in bodies.iter().enumerate() {
                    if !self.carried_exempt.contains(&k) && body.intersects(b) {
                        return true;
                    }
                }
            }
        }
        false
    }
}
