//! Collision model: robot capsules (from the robot description) against the table, obstacles,
//! objects and a carried object. Two checks of the same geometry: the exact one
//! ([`RobotCollision::in_collision`], parry3d, one configuration) and the fast one
//! ([`RobotCollision::check`], [`fast`]: eight configurations at once), which the planner uses.

pub mod fast;

use glam::{DAffine3, DVec3, Quat};
use parry3d::math::Pose as PPose;
use parry3d::query::intersection_test;

use tandem_journal::Pose;
use tandem_robot::problem::PlanningProblem;
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::{Joints, Kinematics, RobotModel, DOF};

use crate::motion::ConfigCheck;
use fast::{FastCapsule, FastCarried, FastRobot, FastWorld, ParryShape, Placed, Solid, LANES};

/// One collision body: a convex solid at a world pose, its parry shape and its world AABB.
#[derive(Debug, Clone)]
pub struct Body {
    solid: Solid,
    world: DAffine3,
    shape: ParryShape,
    pose: PPose,
    lo: DVec3,
    hi: DVec3,
}

fn ppose(p: &Pose) -> PPose {
    let t = p.translation.as_vec3();
    let q = p.rotation;
    PPose::from_parts(
        t,
        Quat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

/// The solid of a shape part (about the part frame), inflated by `margin_m`. A convex mesh (a
/// contact shape; the planner's parts of a journal geometry are primitives) is its box about the
/// part frame, which contains it.
pub fn solid_of(shape: &Shape, margin_m: f64) -> Solid {
    let m = margin_m as f32;
    match *shape {
        Shape::Box { .. } | Shape::ConvexMesh { .. } => Solid::Box {
            half_m: (shape.local_half_extents_m().as_vec3() + glam::Vec3::splat(m)).to_array(),
        },
        Shape::Cylinder {
            radius_m,
            half_height_m,
        } => Solid::Cylinder {
            radius_m: radius_m as f32 + m,
            half_height_m: half_height_m as f32 + m,
        },
        Shape::Sphere { radius_m } => Solid::Sphere {
            radius_m: radius_m as f32 + m,
        },
        Shape::Capsule {
            radius_m,
            half_height_m,
        } => Solid::Capsule {
            half_height_m: half_height_m as f32,
            radius_m: radius_m as f32 + m,
        },
    }
}

impl Body {
    /// `solid` at the world pose `world`; `half_extents_m` bound it about its frame.
    fn of_solid(solid: Solid, world: &Pose, half_extents_m: DVec3) -> Body {
        let (shape, fix) = solid.to_parry();
        let r = glam::DMat3::from_quat(world.rotation);
        let ext = DVec3::new(
            r.row(0).abs().dot(half_extents_m),
            r.row(1).abs().dot(half_extents_m),
            r.row(2).abs().dot(half_extents_m),
        );
        Body {
            solid,
            world: world.to_affine(),
            shape,
            pose: ppose(world) * fix,
            lo: world.translation - ext,
            hi: world.translation + ext,
        }
    }

    /// A body for one shape part of an owner at `owner_pose`, inflated by `margin_m`.
    pub fn from_part(part: &ShapePart, owner_pose: &Pose, margin_m: f64) -> Body {
        let w = owner_pose.mul_pose(&part.pose);
        let he = part.shape.local_half_extents_m() + DVec3::splat(margin_m);
        Body::of_solid(solid_of(&part.shape, margin_m), &w, he)
    }

    /// A capsule between two world points.
    pub fn capsule(a: DVec3, b: DVec3, radius_m: f64) -> Body {
        Body {
            solid: Solid::Capsule {
                half_height_m: ((b - a).length() / 2.0) as f32,
                radius_m: radius_m as f32,
            },
            world: DAffine3::from_mat3_translation(fast::z_to(b - a), (a + b) / 2.0),
            shape: ParryShape::Capsule(parry3d::shape::Capsule::new(
                a.as_vec3(),
                b.as_vec3(),
                radius_m as f32,
            )),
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

    fn placed(&self) -> Placed {
        Placed::new(self.solid, &self.world)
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

impl Environment {
    /// The table of `problem` (a box whose top is the plane z = 0), its obstacles and its
    /// objects at `poses` without those in `skip`, with no margin; the objects in `surfaces`
    /// join the table (the fingers may come as close to them as to the table, see
    /// [`RobotCollision::with_finger_table_margin`]).
    pub fn of_scene(
        problem: &PlanningProblem,
        poses: &[Pose],
        skip: &[usize],
        surfaces: &[usize],
    ) -> Self {
        let t = &problem.table;
        let top = ShapePart {
            shape: Shape::Box {
                half_extents_m: DVec3::new(t.half_extents_m.x, t.half_extents_m.y, t.thickness_m / 2.0),
            },
            pose: Pose::IDENTITY,
        };
        let centre = DVec3::new(t.center_m.x, t.center_m.y, -t.thickness_m / 2.0);
        let mut table = vec![Body::from_part(&top, &Pose::from_translation(centre), 0.0)];
        let mut bodies = Vec::new();
        for ob in &problem.obstacles {
            for part in &ob.parts {
                bodies.push(Body::from_part(part, &ob.pose, 0.0));
            }
        }
        for (o, obj) in problem.objects.iter().enumerate() {
            if skip.contains(&o) {
                continue;
            }
            for part in &obj.parts {
                let b = Body::from_part(part, &poses[o], 0.0);
                if surfaces.contains(&o) {
                    table.push(b);
                } else {
                    bodies.push(b);
                }
            }
        }
        Environment { table, bodies }
    }
}

/// An object rigidly held at the TCP: parts and the TCP-to-object transform.
#[derive(Debug, Clone)]
pub struct Carried {
    /// Parts in the object frame.
    pub parts: Vec<ShapePart>,
    /// Object pose in the TCP frame (the inverse grasp).
    pub tcp_to_object: Pose,
    /// The parts' margin (metres); `None`: the robot's collision margin.
    pub margin_m: Option<f64>,
    /// The part rests on the environment's table and surfaces (the approach to its release and
    /// the retreat from its grasp): they are not checked against it, as a support is an allowed
    /// touch; everything else still is.
    pub on_surfaces: bool,
}

impl Carried {
    /// `parts` held with the object at `tcp_to_object` in the TCP frame, in free space.
    pub fn new(parts: Vec<ShapePart>, tcp_to_object: Pose) -> Self {
        Self {
            parts,
            tcp_to_object,
            margin_m: None,
            on_surfaces: false,
        }
    }

    /// The same part near a rest pose: checked without margin and not against its surfaces.
    pub fn resting(&self) -> Self {
        Self {
            margin_m: Some(0.0),
            on_surfaces: true,
            ..self.clone()
        }
    }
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
    fast: FastRobot,
    /// Per joint, the farthest any capsule point can be from its axis (metres).
    levers_m: [f64; DOF],
    /// Per joint, the farthest the flange's origin can be from its axis (metres).
    flange_lever_m: [f64; DOF],
    /// The last joint's `a` and `α`, for the distance of a carried point from its axis.
    last_joint: (f64, f64),
}

/// The distance of `p`, a point of frame `i + 1`, from joint `i`'s axis (the z axis of frame
/// `i`; frame `i + 1` is frame `i` turned about it, then moved `d_i` along it, `a_i` along x and
/// turned `α_i` about x).
fn radial_m(model: &RobotModel, i: usize, p: DVec3) -> f64 {
    let j = &model.joints[i];
    radial_after_m(j.a_m, j.alpha_rad, p)
}

/// [`radial_m`] of a joint with these `a` and `α`.
fn radial_after_m(a_m: f64, alpha_rad: f64, p: DVec3) -> f64 {
    let (sa, ca) = alpha_rad.sin_cos();
    (p.x + a_m).hypot(ca * p.y - sa * p.z)
}

/// Per joint, the farthest the origin of frame `j` can be from joint `i`'s axis, for every
/// `j > i` (metres): the axis passes through frame `i`'s origin along its z, frame `i + 1`'s
/// origin lies `|a_i|` from it (`d_i` runs along the axis) and each later link adds at most its
/// length `hypot(a_k, d_k)`.
fn chain_levers_m(model: &RobotModel) -> [[f64; DOF + 1]; DOF] {
    std::array::from_fn(|i| {
        let mut out = [0.0; DOF + 1];
        let mut r = model.joints[i].a_m.abs();
        for (j, slot) in out.iter_mut().enumerate().skip(i + 1) {
            *slot = r;
            if let Some(k) = model.joints.get(j) {
                r += k.a_m.hypot(k.d_m);
            }
        }
        out
    })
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
        let chain = chain_levers_m(model);
        let levers_m = std::array::from_fn(|i| {
            model
                .all_capsules()
                .filter(|c| c.frame > i)
                .map(|c| {
                    let far = if c.frame == i + 1 {
                        radial_m(model, i, c.a()).max(radial_m(model, i, c.b()))
                    } else {
                        chain[i][c.frame] + c.a().length().max(c.b().length())
                    };
                    far + c.radius_m + margin_m
                })
                .fold(0.0, f64::max)
        });
        let mut out = Self {
            levers_m,
            flange_lever_m: std::array::from_fn(|i| chain[i][DOF]),
            last_joint: (model.joints[DOF - 1].a_m, model.joints[DOF - 1].alpha_rad),
            base: base.to_affine(),
            capsules,
            finger_table_radius,
            self_pairs: model.self_collision_index_pairs(),
            carried_exempt,
            margin_m,
            fast: FastRobot {
                dh: std::array::from_fn(|i| {
                    let j = &model.joints[i];
                    let (sa, ca) = j.alpha_rad.sin_cos();
                    [j.a_m, j.d_m, sa, ca, j.theta_offset_rad].map(|x| x as f32)
                }),
                base: base.to_affine(),
                capsules: Vec::new(),
                self_pairs: Vec::new(),
            },
            kin,
        };
        out.fast = out.fast_robot();
        out
    }

    /// The fast check's view of the capsules.
    fn fast_robot(&self) -> FastRobot {
        FastRobot {
            capsules: self
                .capsules
                .iter()
                .enumerate()
                .map(|(k, &(frame, a, b, r, environment))| FastCapsule {
                    frame,
                    a,
                    b,
                    radius_m: r as f32,
                    table_radius_m: self.finger_table_radius[k].unwrap_or(r) as f32,
                    environment,
                    carried_exempt: self.carried_exempt.contains(&k),
                    half_len_m: (a.distance(b) / 2.0) as f32,
                })
                .collect(),
            self_pairs: self.self_pairs.clone(),
            ..self.fast.clone()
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
        self.fast = self.fast_robot();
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
            let table: &[Body] = if c.on_surfaces { &[] } else { &env.table };
            for part in &c.parts {
                let body = Body::from_part(part, &obj_pose, c.margin_m.unwrap_or(self.margin_m));
                if table.iter().chain(&env.bodies).any(|e| body.intersects(e)) {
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

    /// The fast check of the robot in `env` carrying `carried` ([`fast`]), for the planner.
    pub fn check<'a>(&'a self, env: &Environment, carried: Option<&Carried>) -> Check<'a> {
        let placed = |bodies: &[Body]| bodies.iter().map(Body::placed).collect::<Vec<_>>();
        let world = FastWorld {
            table: placed(&env.table),
            bodies: placed(&env.bodies),
        };
        let parts = carried.map_or_else(Vec::new, |c| {
            let flange_to_object = self.kin.tool_transform() * c.tcp_to_object.to_affine();
            let margin_m = c.margin_m.unwrap_or(self.margin_m);
            c.parts
                .iter()
                .map(|p| {
                    FastCarried::new(
                        solid_of(&p.shape, margin_m),
                        &(flange_to_object * p.pose.to_affine()),
                    )
                })
                .collect()
        });
        Check {
            robot: &self.fast,
            world,
            carried: parts,
            carried_on_surfaces: carried.is_some_and(|c| c.on_surfaces),
            levers_m: self.levers_with(carried),
        }
    }

    /// The exact check of the robot in `env` carrying `carried` as a [`ConfigCheck`]: the
    /// reference for [`Self::check`], and the tests' fine recheck.
    pub fn exact<'a>(&'a self, env: &'a Environment, carried: Option<&'a Carried>) -> Exact<'a> {
        Exact {
            coll: self,
            env,
            carried,
            levers_m: self.levers_with(carried),
        }
    }

    /// Per joint, the farthest any point of the robot or of `carried` can be from its axis
    /// (metres): a bound on how far a radian of that joint moves anything.
    pub fn levers_with(&self, carried: Option<&Carried>) -> [f64; DOF] {
        let Some(c) = carried else {
            return self.levers_m;
        };
        let flange_to_object = self.kin.tool_transform() * c.tcp_to_object.to_affine();
        let margin_m = c.margin_m.unwrap_or(self.margin_m);
        // Per part: its centre in the flange frame and the radius about it.
        let parts: Vec<(DVec3, f64)> = c
            .parts
            .iter()
            .map(|p| {
                let at = flange_to_object * p.pose.to_affine();
                let he = p.shape.local_half_extents_m() + DVec3::splat(margin_m.max(0.0));
                (at.translation, he.length())
            })
            .collect();
        std::array::from_fn(|i| {
            let far = parts
                .iter()
                .map(|&(centre, r)| {
                    let from_axis = if i == DOF - 1 {
                        radial_after_m(self.last_joint.0, self.last_joint.1, centre)
                    } else {
                        self.flange_lever_m[i] + centre.length()
                    };
                    from_axis + r
                })
                .fold(0.0, f64::max);
            self.levers_m[i].max(far)
        })
    }
}

/// [`RobotCollision::check`]: the robot in one environment, carrying a part or not.
#[derive(Debug, Clone)]
pub struct Check<'a> {
    robot: &'a FastRobot,
    world: FastWorld,
    carried: Vec<FastCarried>,
    carried_on_surfaces: bool,
    levers_m: [f64; DOF],
}

/// How far the straight edge `a → b` moves any point, with these levers per joint (metres).
fn sweep_m(levers_m: &[f64; DOF], a: &Joints, b: &Joints) -> f64 {
    (0..DOF).map(|i| levers_m[i] * (b[i] - a[i]).abs()).sum()
}

/// [`RobotCollision::exact`].
#[derive(Debug, Clone, Copy)]
pub struct Exact<'a> {
    coll: &'a RobotCollision,
    env: &'a Environment,
    carried: Option<&'a Carried>,
    levers_m: [f64; DOF],
}

impl ConfigCheck for Exact<'_> {
    fn free(&self, q: &Joints) -> bool {
        !self.coll.in_collision(q, self.env, self.carried)
    }

    fn sweep_m(&self, a: &Joints, b: &Joints) -> f64 {
        sweep_m(&self.levers_m, a, b)
    }
}

impl ConfigCheck for Check<'_> {
    fn free(&self, q: &Joints) -> bool {
        self.all_free(std::slice::from_ref(q))
    }

    fn all_free(&self, qs: &[Joints]) -> bool {
        qs.chunks(LANES).all(|batch| {
            fast::batch_free(
                self.robot,
                &self.world,
                &self.carried,
                self.carried_on_surfaces,
                batch,
            )
        })
    }

    fn sweep_m(&self, a: &Joints, b: &Joints) -> f64 {
        sweep_m(&self.levers_m, a, b)
    }
}
