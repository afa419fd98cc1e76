//! The fast collision check: the robot's capsules, and a carried part, against the scene's
//! convex parts for eight configurations at once.
//!
//! Each lane of a [`wide::f32x8`] is one configuration: the forward kinematics, the capsule
//! segments and every distance are computed for eight configurations together, and a batch
//! stops at the first pair any lane hits. A pair is first bounded (the distance from the
//! segment to the part's bounding sphere) and only then tested exactly:
//!
//! - a capsule against a box, cylinder, sphere or capsule, and the robot's capsules against each
//!   other: the squared distance from a point to a convex set is convex and C¹ in the point, so
//!   along the capsule's segment it is a convex C¹ function of the segment parameter whose
//!   derivative is monotone; [`BISECTIONS`] halvings on that derivative find its minimum to
//!   within ~1e-7 m for the UR5's capsules (the error is |segment|² · 2^(−2·BISECTIONS)).
//! - a carried box or cylinder against a box or cylinder: parry3d's exact intersection test, for
//!   the lanes the bound leaves.
//!
//! The arithmetic is single precision, like parry3d's; [`SLACK_M`] widens every test, so that
//! rounding never turns a colliding configuration into a free one. The exact check
//! ([`super::RobotCollision::in_collision`]) is the reference; the tests compare the two.

use std::ops::{Add, Mul, Sub};

use glam::{DAffine3, DMat3, DVec3, Quat, Vec3};
use parry3d::math::Pose as PPose;
use parry3d::query::intersection_test;
use parry3d::shape::{Ball, Capsule, Cuboid, Cylinder, Shape as PShape};
use wide::f32x8;

use tandem_robot::{Joints, DOF};

/// Configurations checked together.
pub const LANES: usize = 8;

/// Halvings of the segment parameter in a segment–solid test.
pub const BISECTIONS: usize = 12;

/// How much every fast test is widened (metres): more than its single-precision rounding.
pub const SLACK_M: f32 = 2e-5;

type F = f32x8;

/// A point or vector for eight configurations.
#[derive(Debug, Clone, Copy)]
struct V3 {
    x: F,
    y: F,
    z: F,
}

impl V3 {
    fn splat(v: DVec3) -> Self {
        Self {
            x: F::splat(v.x as f32),
            y: F::splat(v.y as f32),
            z: F::splat(v.z as f32),
        }
    }
    fn dot(self, o: V3) -> F {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    fn norm2(self) -> F {
        self.dot(self)
    }
    fn lane(self, k: usize) -> Vec3 {
        Vec3::new(
            self.x.to_array()[k],
            self.y.to_array()[k],
            self.z.to_array()[k],
        )
    }
}

impl Add for V3 {
    type Output = V3;
    fn add(self, o: V3) -> V3 {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for V3 {
    type Output = V3;
    fn sub(self, o: V3) -> V3 {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Mul<F> for V3 {
    type Output = V3;
    fn mul(self, s: F) -> V3 {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

/// A rigid frame for eight configurations: `p ↦ r·p + t`, `r[row][col]`.
#[derive(Debug, Clone, Copy)]
struct Frame {
    r: [[F; 3]; 3],
    t: V3,
}

impl Frame {
    fn splat(a: &DAffine3) -> Self {
        let m = a.matrix3;
        Self {
            r: std::array::from_fn(|i| std::array::from_fn(|j| F::splat(m.col(j)[i] as f32))),
            t: V3::splat(a.translation),
        }
    }
    fn mul(&self, o: &Frame) -> Frame {
        let r = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                self.r[i][0] * o.r[0][j] + self.r[i][1] * o.r[1][j] + self.r[i][2] * o.r[2][j]
            })
        });
        Frame {
            r,
            t: self.apply(o.t),
        }
    }
    fn rotate(&self, v: V3) -> V3 {
        let r = &self.r;
        V3 {
            x: r[0][0] * v.x + r[0][1] * v.y + r[0][2] * v.z,
            y: r[1][0] * v.x + r[1][1] * v.y + r[1][2] * v.z,
            z: r[2][0] * v.x + r[2][1] * v.y + r[2][2] * v.z,
        }
    }
    fn apply(&self, p: V3) -> V3 {
        self.rotate(p) + self.t
    }
    fn inv_rotate(&self, v: V3) -> V3 {
        let r = &self.r;
        V3 {
            x: r[0][0] * v.x + r[1][0] * v.y + r[2][0] * v.z,
            y: r[0][1] * v.x + r[1][1] * v.y + r[2][1] * v.z,
            z: r[0][2] * v.x + r[1][2] * v.y + r[2][2] * v.z,
        }
    }
    fn inv_apply(&self, p: V3) -> V3 {
        self.inv_rotate(p - self.t)
    }
    /// Lane `k` as a parry pose.
    fn lane_pose(&self, k: usize) -> PPose {
        let c = |j: usize| {
            Vec3::new(
                self.r[0][j].to_array()[k],
                self.r[1][j].to_array()[k],
                self.r[2][j].to_array()[k],
            )
        };
        let m = glam::Mat3::from_cols(c(0), c(1), c(2));
        PPose::from_parts(self.t.lane(k), Quat::from_mat3(&m).normalize())
    }
}

/// A convex solid about its own frame (metres), as both checks see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A box of these half extents.
    Box {
        /// Half extents along x, y, z.
        half_m: [f32; 3],
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius.
        radius_m: f32,
        /// Half height.
        half_height_m: f32,
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius_m: f32,
    },
    /// A capsule along z.
    Capsule {
        /// Half length of its segment.
        half_height_m: f32,
        /// Radius.
        radius_m: f32,
    },
}

impl Solid {
    /// `p` minus its nearest point of the solid, in the solid's frame: zero inside.
    fn residual(&self, p: V3) -> V3 {
        let zero = F::ZERO;
        let tiny = F::splat(1e-12);
        match *self {
            Solid::Box { half_m: h } => {
                let (hx, hy, hz) = (F::splat(h[0]), F::splat(h[1]), F::splat(h[2]));
                V3 {
                    x: p.x - p.x.max(-hx).min(hx),
                    y: p.y - p.y.max(-hy).min(hy),
                    z: p.z - p.z.max(-hz).min(hz),
                }
            }
            Solid::Cylinder {
                radius_m,
                half_height_m,
            } => {
                let q = (p.x * p.x + p.y * p.y).sqrt().max(tiny);
                let k = (F::ONE - F::splat(radius_m) / q).max(zero);
                let hh = F::splat(half_height_m);
                V3 {
                    x: p.x * k,
                    y: p.y * k,
                    z: p.z - p.z.max(-hh).min(hh),
                }
            }
            Solid::Sphere { radius_m } => {
                let n = p.norm2().sqrt().max(tiny);
                p * (F::ONE - F::splat(radius_m) / n).max(zero)
            }
            Solid::Capsule {
                half_height_m,
                radius_m,
            } => {
                let hh = F::splat(half_height_m);
                let v = V3 {
                    x: p.x,
                    y: p.y,
                    z: p.z - p.z.max(-hh).min(hh),
                };
                let n = v.norm2().sqrt().max(tiny);
                v * (F::ONE - F::splat(radius_m) / n).max(zero)
            }
        }
    }

    /// Half extents of the solid's box about its frame.
    fn half_extents_m(&self) -> [f32; 3] {
        match *self {
            Solid::Box { half_m } => half_m,
            Solid::Cylinder {
                radius_m,
                half_height_m,
            } => [radius_m, radius_m, half_height_m],
            Solid::Sphere { radius_m } => [radius_m; 3],
            Solid::Capsule {
                half_height_m,
                radius_m,
            } => [radius_m, radius_m, half_height_m + radius_m],
        }
    }

    /// The radius of a sphere about the frame's origin that contains the solid.
    fn bound_m(&self) -> f32 {
        match *self {
            Solid::Box { half_m: h } => (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt(),
            Solid::Cylinder {
                radius_m,
                half_height_m,
            } => radius_m.hypot(half_height_m),
            Solid::Sphere { radius_m } => radius_m,
            Solid::Capsule {
                half_height_m,
                radius_m,
            } => half_height_m + radius_m,
        }
    }

    /// A round solid as a segment along its z axis and a radius: (half length, radius).
    fn as_swept_segment(&self) -> Option<(f32, f32)> {
        match *self {
            Solid::Sphere { radius_m } => Some((0.0, radius_m)),
            Solid::Capsule {
                half_height_m,
                radius_m,
            } => Some((half_height_m, radius_m)),
            Solid::Box { .. } | Solid::Cylinder { .. } => None,
        }
    }

    /// The solid as a parry shape and the pose of that shape in the solid's frame (parry's
    /// cylinders and capsules run along y, ours along z).
    pub fn to_parry(&self) -> (ParryShape, PPose) {
        let turn = PPose::from_parts(
            Vec3::ZERO,
            Quat::from_rotation_x(std::f32::consts::FRAC_PI_2),
        );
        match *self {
            Solid::Box { half_m: h } => (
                ParryShape::Cuboid(Cuboid::new(Vec3::from_array(h))),
                PPose::IDENTITY,
            ),
            Solid::Cylinder {
                radius_m,
                half_height_m,
            } => (
                ParryShape::Cylinder(Cylinder::new(half_height_m, radius_m)),
                turn,
            ),
            Solid::Sphere { radius_m } => (ParryShape::Ball(Ball::new(radius_m)), PPose::IDENTITY),
            Solid::Capsule {
                half_height_m,
                radius_m,
            } => (
                ParryShape::Capsule(Capsule::new_z(half_height_m, radius_m)),
                PPose::IDENTITY,
            ),
        }
    }
}

/// A parry shape of a [`Solid`].
#[derive(Debug, Clone)]
pub enum ParryShape {
    /// A box.
    Cuboid(Cuboid),
    /// A cylinder along parry's y.
    Cylinder(Cylinder),
    /// A ball.
    Ball(Ball),
    /// A capsule.
    Capsule(Capsule),
}

impl ParryShape {
    /// The shape as parry's trait object.
    pub fn as_dyn(&self) -> &dyn PShape {
        match self {
            ParryShape::Cuboid(s) => s,
            ParryShape::Cylinder(s) => s,
            ParryShape::Ball(s) => s,
            ParryShape::Capsule(s) => s,
        }
    }
}

/// Lanes where the segment `a → a + d` comes within `sqrt(r2)` of the solid whose residual is
/// `res` (all in the solid's frame).
fn segment_meets(a: V3, d: V3, r2: F, res: impl Fn(V3) -> V3) -> F {
    let mut hit = res(a).norm2().simd_le(r2) | res(a + d).norm2().simd_le(r2);
    if hit.all() {
        return hit;
    }
    let (mut lo, mut hi) = (F::ZERO, F::ONE);
    let half = F::splat(0.5);
    for _ in 0..BISECTIONS {
        let mid = (lo + hi) * half;
        let rising = res(a + d * mid).dot(d).simd_gt(F::ZERO);
        hi = rising.bitselect(mid, hi);
        lo = rising.bitselect(lo, mid);
    }
    let t = (lo + hi) * half;
    hit |= res(a + d * t).norm2().simd_le(r2);
    hit
}

/// Lanes where the point `p` lies within `sqrt(r2)` of the segment `a → a + d`.
fn point_near_segment(p: V3, a: V3, d: V3, inv_len2: F, r2: F) -> F {
    let s = ((p - a).dot(d) * inv_len2).max(F::ZERO).min(F::ONE);
    (a + d * s - p).norm2().simd_le(r2)
}

/// A segment `a → a + d` for eight configurations, with `1 / |d|²` (0 for a point).
#[derive(Debug, Clone, Copy)]
struct Seg {
    a: V3,
    d: V3,
    inv_len2: F,
}

impl Seg {
    /// The segment `a → b` of a rigid body whose segment is `len_m` long.
    fn new(a: V3, b: V3, len_m: f32) -> Self {
        let l2 = len_m * len_m;
        Self {
            a,
            d: b - a,
            inv_len2: F::splat(if l2 > 1e-18 { 1.0 / l2 } else { 0.0 }),
        }
    }
    fn mid(&self) -> V3 {
        self.a + self.d * F::splat(0.5)
    }
}

/// A solid placed in the world, for eight configurations (the same pose in every lane for a
/// part of the scene).
#[derive(Debug, Clone)]
pub struct Placed {
    solid: Solid,
    frame: Frame,
    bound: F,
}

impl Placed {
    /// `solid` at the world pose `world`.
    pub fn new(solid: Solid, world: &DAffine3) -> Self {
        Self {
            solid,
            frame: Frame::splat(world),
            bound: F::splat(solid.bound_m()),
        }
    }
}

/// Lanes where the capsule of segment `seg` and radius `radius_m` meets `p`.
fn capsule_meets(seg: &Seg, radius_m: f32, p: &Placed) -> F {
    let (a, d) = (seg.a, seg.d);
    let reach = p.bound + F::splat(radius_m + SLACK_M);
    let near = point_near_segment(p.frame.t, a, d, seg.inv_len2, reach * reach);
    if !near.any() {
        return F::ZERO;
    }
    let r = F::splat(radius_m + SLACK_M);
    let la = p.frame.inv_apply(a);
    let ld = p.frame.inv_rotate(d);
    // Apart along one of the solid's axes: both ends beyond the same face of its box.
    let lb = la + ld;
    let h = p.solid.half_extents_m();
    let beyond = |a: F, b: F, h: f32| {
        let h = F::splat(h) + r;
        a.min(b).simd_gt(h) | a.max(b).simd_lt(-h)
    };
    let apart = beyond(la.x, lb.x, h[0]) | beyond(la.y, lb.y, h[1]) | beyond(la.z, lb.z, h[2]);
    let open = near & !apart;
    if !open.any() {
        return F::ZERO;
    }
    open & segment_meets(la, ld, r * r, |x| p.solid.residual(x))
}

/// Lanes where the two placed solids meet.
fn solids_meet(p: &Placed, q: &Placed) -> F {
    let reach = p.bound + q.bound + F::splat(SLACK_M);
    let near = (p.frame.t - q.frame.t).norm2().simd_le(reach * reach);
    if !near.any() {
        return F::ZERO;
    }
    for (round, other) in [(p, q), (q, p)] {
        if let Some((hh, r)) = round.solid.as_swept_segment() {
            let axis = V3 {
                x: round.frame.r[0][2],
                y: round.frame.r[1][2],
                z: round.frame.r[2][2],
            } * F::splat(hh);
            let seg = Seg::new(round.frame.t - axis, round.frame.t + axis, 2.0 * hh);
            return near & capsule_meets(&seg, r, other);
        }
    }
    let open = near & !separated(p, q);
    if !open.any() {
        return F::ZERO;
    }
    let (ps, pfix) = p.solid.to_parry();
    let (qs, qfix) = q.solid.to_parry();
    let mut mask = [0f32; LANES];
    let near = open.to_array();
    for k in 0..LANES {
        if near[k] == 0.0 {
            continue;
        }
        let hit = intersection_test(
            &(p.frame.lane_pose(k) * pfix),
            ps.as_dyn(),
            &(q.frame.lane_pose(k) * qfix),
            qs.as_dyn(),
        )
        .map_or(true, |r| r.intersecting);
        if hit {
            mask[k] = f32::from_bits(u32::MAX);
        }
    }
    F::from(mask)
}

/// Column `j` (axis `j`) of a frame's rotation.
fn axis(f: &Frame, j: usize) -> V3 {
    V3 {
        x: f.r[0][j],
        y: f.r[1][j],
        z: f.r[2][j],
    }
}

fn cross(a: V3, b: V3) -> V3 {
    V3 {
        x: a.y * b.z - a.z * b.y,
        y: a.z * b.x - a.x * b.z,
        z: a.x * b.y - a.y * b.x,
    }
}

/// Half the width of `p`'s projection onto `n` (any length: the width scales with it).
fn support(p: &Placed, n: V3) -> F {
    let h = p.solid.half_extents_m();
    let along = |j: usize| axis(&p.frame, j).dot(n).abs();
    match p.solid {
        Solid::Box { .. } => {
            along(0) * F::splat(h[0]) + along(1) * F::splat(h[1]) + along(2) * F::splat(h[2])
        }
        Solid::Cylinder {
            radius_m,
            half_height_m,
        } => {
            let a = along(2);
            a * F::splat(half_height_m)
                + (n.norm2() - a * a).max(F::ZERO).sqrt() * F::splat(radius_m)
        }
        Solid::Sphere { radius_m } => n.norm2().sqrt() * F::splat(radius_m),
        Solid::Capsule {
            half_height_m,
            radius_m,
        } => along(2) * F::splat(half_height_m) + n.norm2().sqrt() * F::splat(radius_m),
    }
}

/// Lanes where an axis separates `p` and `q`: the face normals of both and the cross products
/// of their axes (for two boxes the separating-axis theorem's 15, so exact; for a cylinder a
/// proof of separation where one of them separates, and parry decides the rest).
fn separated(p: &Placed, q: &Placed) -> F {
    let d = q.frame.t - p.frame.t;
    let slack = F::splat(SLACK_M);
    let apart = |n: V3| {
        d.dot(n)
            .abs()
            .simd_gt(support(p, n) + support(q, n) + slack * n.norm2().sqrt())
    };
    let mut sep = F::ZERO;
    for j in 0..3 {
        sep |= apart(axis(&p.frame, j)) | apart(axis(&q.frame, j));
        if sep.all() {
            return sep;
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            sep |= apart(cross(axis(&p.frame, i), axis(&q.frame, j)));
        }
        if sep.all() {
            return sep;
        }
    }
    sep
}

/// One robot capsule in its DH frame.
#[derive(Debug, Clone)]
pub(super) struct FastCapsule {
    pub frame: usize,
    pub a: DVec3,
    pub b: DVec3,
    /// Radius with the collision margin.
    pub radius_m: f32,
    /// Radius against the table (a finger's, with the finger-to-table margin).
    pub table_radius_m: f32,
    pub environment: bool,
    pub carried_exempt: bool,
    /// Half the segment's length.
    pub half_len_m: f32,
}

/// The robot as the fast check sees it.
#[derive(Debug, Clone)]
pub(super) struct FastRobot {
    /// Per joint: a, d, sin α, cos α, θ offset.
    pub dh: [[f32; 5]; DOF],
    pub base: DAffine3,
    pub capsules: Vec<FastCapsule>,
    pub self_pairs: Vec<(usize, usize)>,
}

impl FastRobot {
    /// World frames 0 (base) to 6 (flange) of eight configurations.
    fn frames(&self, q: &[F; DOF]) -> [Frame; DOF + 1] {
        let mut out = [Frame::splat(&self.base); DOF + 1];
        for i in 0..DOF {
            let [a, d, sa, ca, off] = self.dh[i];
            let (st, ct) = (q[i] + F::splat(off)).sin_cos();
            let (sa, ca) = (F::splat(sa), F::splat(ca));
            let zero = F::ZERO;
            let dh = Frame {
                r: [
                    [ct, -st * ca, st * sa],
                    [st, ct * ca, -ct * sa],
                    [zero, sa, ca],
                ],
                t: V3 {
                    x: ct * F::splat(a),
                    y: st * F::splat(a),
                    z: F::splat(d),
                },
            };
            out[i + 1] = out[i].mul(&dh);
        }
        out
    }
}

/// A carried part for the fast check: its solid (with its margin) and its pose in the flange
/// frame.
#[derive(Debug, Clone)]
pub(super) struct FastCarried {
    solid: Solid,
    flange_to_part: Frame,
}

impl FastCarried {
    /// The part `solid` at `flange_to_part`.
    pub fn new(solid: Solid, flange_to_part: &DAffine3) -> Self {
        Self {
            solid,
            flange_to_part: Frame::splat(flange_to_part),
        }
    }
}

/// The world the fast check tests against.
#[derive(Debug, Clone, Default)]
pub(super) struct FastWorld {
    /// The table and the surfaces a finger may come close to.
    pub table: Vec<Placed>,
    /// Everything else.
    pub bodies: Vec<Placed>,
}

/// The eight configurations of a batch, joint by joint (lanes past `qs.len()` repeat the last).
fn lanes(qs: &[Joints]) -> [F; DOF] {
    std::array::from_fn(|i| {
        F::from(std::array::from_fn::<f32, LANES, _>(|k| {
            qs.get(k).or(qs.last()).map_or(0.0, |q| q[i] as f32)
        }))
    })
}

/// True if every configuration of `qs` (at most [`LANES`]) is free. A part carried
/// `on_surfaces` is not checked against the world's table list.
pub(super) fn batch_free(
    robot: &FastRobot,
    world: &FastWorld,
    carried: &[FastCarried],
    on_surfaces: bool,
    qs: &[Joints],
) -> bool {
    let frames = robot.frames(&lanes(qs));
    let segs: Vec<Seg> = robot
        .capsules
        .iter()
        .map(|c| {
            let f = &frames[c.frame];
            Seg::new(
                f.apply(V3::splat(c.a)),
                f.apply(V3::splat(c.b)),
                2.0 * c.half_len_m,
            )
        })
        .collect();
    for &(i, j) in &robot.self_pairs {
        let (p, q) = (&segs[i], &segs[j]);
        let r = F::splat(robot.capsules[i].radius_m + robot.capsules[j].radius_m + SLACK_M);
        // Bounding spheres of the two capsules first.
        let reach = r + F::splat(robot.capsules[i].half_len_m + robot.capsules[j].half_len_m);
        if !(p.mid() - q.mid()).norm2().simd_le(reach * reach).any() {
            continue;
        }
        let res = |x: V3| {
            let s = ((x - q.a).dot(q.d) * q.inv_len2).max(F::ZERO).min(F::ONE);
            x - q.a - q.d * s
        };
        if segment_meets(p.a, p.d, r * r, res).any() {
            return false;
        }
    }
    for (c, seg) in robot.capsules.iter().zip(&segs) {
        if !c.environment {
            continue;
        }
        if world
            .table
            .iter()
            .any(|p| capsule_meets(seg, c.table_radius_m, p).any())
            || world
                .bodies
                .iter()
                .any(|p| capsule_meets(seg, c.radius_m, p).any())
        {
            return false;
        }
    }
    for part in carried {
        let placed = Placed {
            solid: part.solid,
            frame: frames[DOF].mul(&part.flange_to_part),
            bound: F::splat(part.solid.bound_m()),
        };
        if (!on_surfaces && world.table.iter().any(|p| solids_meet(&placed, p).any()))
            || world.bodies.iter().any(|p| solids_meet(&placed, p).any())
        {
            return false;
        }
        for (c, seg) in robot.capsules.iter().zip(&segs) {
            if !c.carried_exempt && capsule_meets(seg, c.radius_m, &placed).any() {
                return false;
            }
        }
    }
    true
}

/// The rotation taking z to `dir` (any, where `dir` is zero).
pub fn z_to(dir: DVec3) -> DMat3 {
    let n = dir.normalize_or_zero();
    if n == DVec3::ZERO {
        return DMat3::IDENTITY;
    }
    DMat3::from_quat(glam::DQuat::from_rotation_arc(DVec3::Z, n))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::distance;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_solid(rng: &mut ChaCha8Rng) -> Solid {
        let kind = rng.random_range(0..4);
        let mut len = || rng.random_range(0.005f32..0.2);
        match kind {
            0 => Solid::Box {
                half_m: [len(), len(), len()],
            },
            1 => Solid::Cylinder {
                radius_m: len(),
                half_height_m: len(),
            },
            2 => Solid::Sphere { radius_m: len() },
            _ => Solid::Capsule {
                half_height_m: len(),
                radius_m: len(),
            },
        }
    }

    fn random_pose(rng: &mut ChaCha8Rng) -> DAffine3 {
        let axis = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize_or(DVec3::Z);
        let t = DVec3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        );
        DAffine3::from_rotation_translation(
            glam::DQuat::from_axis_angle(axis, rng.random_range(0.0..std::f64::consts::TAU)),
            t,
        )
    }

    /// Eight lanes, lane `k` holding `f(k)`.
    fn lanes_of(f: impl Fn(usize) -> f32) -> F {
        F::from(std::array::from_fn::<f32, LANES, _>(f))
    }

    /// Eight points, lane `k` holding `f(k)`.
    fn v3_lanes(f: impl Fn(usize) -> DVec3) -> V3 {
        V3 {
            x: lanes_of(|k| f(k).x as f32),
            y: lanes_of(|k| f(k).y as f32),
            z: lanes_of(|k| f(k).z as f32),
        }
    }

    fn parry_pose(a: &DAffine3) -> PPose {
        let (_, r, t) = a.to_scale_rotation_translation();
        PPose::from_parts(t.as_vec3(), r.as_quat().normalize())
    }

    /// The distance from the segment `a → b` to `solid` at `world` (metres): the least of
    /// parry3d's point distances (analytic for these shapes) at 4,001 points along it, so at
    /// most 0.1 mm above the true one for segments up to 0.8 m.
    fn sampled_distance_m(a: DVec3, b: DVec3, solid: &Solid, world: &DAffine3) -> f32 {
        let (shape, fix) = solid.to_parry();
        let pose = parry_pose(world) * fix;
        (0..=4000)
            .map(|k| {
                let x = a.lerp(b, f64::from(k) / 4000.0).as_vec3();
                shape.as_dyn().distance_to_point(&pose, x, true)
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn capsules_meet_solids_where_sampled_point_distances_say() {
        let mut rng = ChaCha8Rng::seed_from_u64(22);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..1_500 {
            let solid = random_solid(&mut rng);
            let world = random_pose(&mut rng);
            let p = Placed::new(solid, &world);
            // Eight capsules of one radius, one per lane.
            let r = rng.random_range(0.005f32..0.06);
            let ends: Vec<(DVec3, DVec3)> = (0..LANES)
                .map(|_| {
                    let a = random_pose(&mut rng).translation;
                    let b = random_pose(&mut rng).translation * 0.5 + a * 0.5;
                    (a, b)
                })
                .collect();
            let a = v3_lanes(|k| ends[k].0);
            let b = v3_lanes(|k| ends[k].1);
            let seg = Seg {
                a,
                d: b - a,
                inv_len2: lanes_of(|k| {
                    let l2 = ends[k].0.distance_squared(ends[k].1) as f32;
                    if l2 > 1e-18 {
                        1.0 / l2
                    } else {
                        0.0
                    }
                }),
            };
            let mask = capsule_meets(&seg, r, &p).to_array();
            for k in 0..LANES {
                let (a, b) = ends[k];
                let fast_hit = mask[k] != 0.0;
                let d = sampled_distance_m(a, b, &solid, &world);
                // Within 0.15 mm of contact either answer is right; elsewhere they agree.
                assert!(
                    (d - r).abs() < 1.5e-4 || fast_hit == (d <= r),
                    "{solid:?} at {world:?}, capsule {:?} r {r}: fast {fast_hit}, distance {d}",
                    ends[k]
                );
                if fast_hit {
                    hits += 1;
                } else {
                    misses += 1;
                }
            }
        }
        assert!(
            hits > 1_000 && misses > 1_000,
            "{hits} hits, {misses} misses"
        );
    }

    #[test]
    fn solids_meet_exactly_where_parry_says_they_do() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let (mut hits, mut misses) = (0, 0);
        for _ in 0..4_000 {
            let s = random_solid(&mut rng);
            let q = Placed::new(random_solid(&mut rng), &random_pose(&mut rng));
            let poses: Vec<DAffine3> = (0..LANES).map(|_| random_pose(&mut rng)).collect();
            let frame = Frame {
                r: std::array::from_fn(|i| {
                    std::array::from_fn(|j| lanes_of(|k| poses[k].matrix3.col(j)[i] as f32))
                }),
                t: v3_lanes(|k| poses[k].translation),
            };
            let p = Placed {
                solid: s,
                frame,
                bound: F::splat(s.bound_m()),
            };
            let mask = solids_meet(&p, &q).to_array();
            let (qs, qfix) = q.solid.to_parry();
            let (ps, pfix) = s.to_parry();
            for k in 0..LANES {
                let d = distance(
                    &(parry_pose(&poses[k]) * pfix),
                    ps.as_dyn(),
                    &(q.frame.lane_pose(0) * qfix),
                    qs.as_dyn(),
                )
                .map_or(f32::NAN, |d| d.distance);
                let fast_hit = mask[k] != 0.0;
                if d > 5e-5 {
                    assert!(!fast_hit, "{s:?} and {:?} are {d} m apart", q.solid);
                } else if d == 0.0 {
                    assert!(fast_hit, "{s:?} and {:?} intersect", q.solid);
                }
                if fast_hit {
                    hits += 1;
                } else {
                    misses += 1;
                }
            }
        }
        assert!(
            hits > 3_000 && misses > 3_000,
            "{hits} hits, {misses} misses"
        );
    }
}
