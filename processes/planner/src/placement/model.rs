//! The placement as a nonlinear program: moving objects whose convex outlines follow chains of
//! planar group motions, separations between outlines (and the gripper's finger zones),
//! containments, reach and table bounds, and the Procrustes initial guess.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};
use tandem_journal::Pose;
use tandem_robot::problem::{GroupMode, PlanningProblem, ProblemIndex};

use super::{Footprints, PlacementError, PlacementOptions, SUPPORT_TOLERANCE_M};
use crate::footprint::{footprint, Footprint};
use crate::grasp::default_grasp;
use crate::outline::{convex_hull, discs_outline, outline, signed_distance, Contact, CIRCLE_SIDES};

/// A support of a containment: a moving object's reference centre or a fixed point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Circle {
    /// Moving object `i`.
    Moving(usize),
    /// A fixed circle centre (metres).
    Fixed(DVec2),
}

/// One side of a separation: a moving object's outline, its finger zone, or a fixed outline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// The outline of moving object `i`.
    Outline(usize),
    /// The finger zone of moving object `i`: where the gripper's fingers are when it holds it.
    Zone(usize),
    /// A fixed convex outline in the world (metres; counter-clockwise; a single point is the
    /// robot base axis).
    Fixed(Vec<DVec2>),
}

/// A pairwise separation: the signed distance between the two outlines is at least `gap_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Separation {
    /// First outline (always a moving object's).
    pub a: Body,
    /// Second outline.
    pub b: Body,
    /// Required distance between the outlines (metres).
    pub gap_m: f64,
    /// What the pair is, for messages.
    pub label: String,
}

/// A nested part kept on its support: `|c_object − c_support| ≤ radius_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Containment {
    /// The supported moving object.
    pub object: usize,
    /// The part under it (in an ancestor group).
    pub support: Circle,
    /// Largest centre distance (metres).
    pub radius_m: f64,
    /// What the pair is, for messages.
    pub label: String,
}

/// A moving object: its outline follows a chain of planar group motions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovingObject {
    /// Object index in the problem.
    pub object: usize,
    /// Its name, for messages.
    #[serde(default)]
    pub name: String,
    /// (variable offset, pivot) of each relative group, innermost first.
    pub chain: Vec<(usize, DVec2)>,
    /// Authored reference centre (metres): the centre of the footprint's bounding circle.
    pub authored_m: DVec2,
    /// Start reference centre (metres).
    pub start_m: DVec2,
    /// Radius of the outline's bounding circle about `authored_m` (metres).
    pub radius_m: f64,
    /// The convex outline at the authored pose (metres, counter-clockwise).
    pub outline_m: Vec<DVec2>,
    /// The finger zone at the authored pose (metres; empty where the fingers stay inside the
    /// outline or no gripper is modelled).
    pub zone_m: Vec<DVec2>,
    /// Reach limit on the reference centre (metres): the model's, or less after a cut (see
    /// [`super::PlacementCut`]).
    pub reach_max_m: f64,
}

/// The placement as a nonlinear program, independent of the solver (also exported to the
/// Drake benchmark).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementModel {
    /// Number of variables (3 per relative group).
    pub num_variables: usize,
    /// Relative group index per variable triple.
    pub variable_groups: Vec<usize>,
    /// Moving objects.
    pub moving: Vec<MovingObject>,
    /// All separation constraints.
    pub separations: Vec<Separation>,
    /// Parts of nested relative groups kept on the parts of an ancestor group they rest on.
    #[serde(default)]
    pub containments: Vec<Containment>,
    /// Robot base axis position (metres).
    pub base_m: DVec2,
    /// Distance every outline keeps from the base axis (metres).
    pub base_keepout_m: f64,
    /// Reach limit on moving reference centres (metres), before cuts.
    pub reach_max_m: f64,
    /// Table top bounds (min corner, max corner) (metres).
    pub table_min_m: DVec2,
    /// Table top max corner (metres).
    pub table_max_m: DVec2,
    /// Comfort radius (metres).
    pub comfort_radius_m: f64,
    /// Comfort weight.
    pub comfort_weight: f64,
    /// Initial guess.
    pub initial: Vec<f64>,
}

fn rot(t: f64, v: DVec2) -> DVec2 {
    let (s, c) = t.sin_cos();
    DVec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Applies a chain of planar motions (innermost first) to a point.
pub fn apply_chain(chain: &[(usize, DVec2)], v: &[f64], p: DVec2) -> DVec2 {
    let mut p = p;
    for &(k, pivot) in chain {
        p = pivot + DVec2::new(v[k], v[k + 1]) + rot(v[k + 2], p - pivot);
    }
    p
}

/// A planar rigid motion `p ↦ R(angle) p + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rigid2 {
    /// Rotation (radians).
    pub angle_rad: f64,
    /// Translation (metres).
    pub translation_m: DVec2,
}

impl Rigid2 {
    /// The image of `p`.
    pub fn apply(&self, p: DVec2) -> DVec2 {
        rot(self.angle_rad, p) + self.translation_m
    }
}

impl PlacementModel {
    /// Circle centre of moving object `i` at `v`.
    pub fn center(&self, i: usize, v: &[f64]) -> DVec2 {
        let m = &self.moving[i];
        apply_chain(&m.chain, v, m.authored_m)
    }

    /// The motion of moving object `i` from its authored pose at `v` (its chain composed).
    pub fn motion(&self, i: usize, v: &[f64]) -> Rigid2 {
        let chain = &self.moving[i].chain;
        Rigid2 {
            angle_rad: chain.iter().map(|&(k, _)| v[k + 2]).sum(),
            translation_m: apply_chain(chain, v, DVec2::ZERO),
        }
    }

    /// The Jacobian of the world point `world` attached to moving object `i` at `v`, sparse
    /// (column, ∂p/∂column), exact: through each level `p ↦ pivot + t + R(θ)(p − pivot)` of
    /// the chain, ∂/∂t is the outer levels' rotation and ∂/∂θ that rotation of ⊥(R(θ)(p −
    /// pivot)).
    pub fn point_jac(&self, i: usize, world: DVec2, v: &[f64]) -> Vec<(usize, DVec2)> {
        let chain = &self.moving[i].chain;
        let total = self.motion(i, v);
        let mut p = rot(-total.angle_rad, world - total.translation_m);
        let mut jac = Vec::with_capacity(3 * chain.len());
        let mut turned = total.angle_rad;
        for &(k, pivot) in chain {
            let theta = v[k + 2];
            let arm = rot(theta, p - pivot);
            p = pivot + DVec2::new(v[k], v[k + 1]) + arm;
            // Rotation of the levels outside this one.
            turned -= theta;
            jac.push((k, rot(turned, DVec2::X)));
            jac.push((k + 1, rot(turned, DVec2::Y)));
            jac.push((k + 2, rot(turned, arm.perp())));
        }
        jac
    }

    /// Centre and its Jacobian (2 × num_variables, sparse: (column, d/dcol)).
    pub(super) fn center_jac(&self, i: usize, v: &[f64]) -> (DVec2, Vec<(usize, DVec2)>) {
        let c = self.center(i, v);
        (c, self.point_jac(i, c, v))
    }

    /// Every moving circle centre at `v`.
    pub(super) fn centers(&self, v: &[f64]) -> Vec<DVec2> {
        (0..self.moving.len()).map(|i| self.center(i, v)).collect()
    }

    /// The outline of `body` in the world at the motions `motions` (one per moving object).
    pub(super) fn body_at(&self, body: &Body, motions: &[Rigid2]) -> Vec<DVec2> {
        match body {
            Body::Outline(i) => self.moving[*i].outline_m.iter().map(|&p| motions[*i].apply(p)).collect(),
            Body::Zone(i) => self.moving[*i].zone_m.iter().map(|&p| motions[*i].apply(p)).collect(),
            Body::Fixed(p) => p.clone(),
        }
    }

    /// Every moving object's motion at `v`.
    pub(super) fn motions(&self, v: &[f64]) -> Vec<Rigid2> {
        (0..self.moving.len()).map(|i| self.motion(i, v)).collect()
    }

    /// The signed distance of separation `s` at the motions `motions`.
    pub(super) fn contact(&self, s: &Separation, motions: &[Rigid2]) -> Contact {
        signed_distance(&self.body_at(&s.a, motions), &self.body_at(&s.b, motions))
    }

    /// Objective: travel plus reach comfort (m²).
    pub fn objective(&self, v: &[f64]) -> f64 {
        self.objective_at(&self.centers(v))
    }

    /// The objective from precomputed centres.
    fn objective_at(&self, centers: &[DVec2]) -> f64 {
        centers
            .iter()
            .zip(&self.moving)
            .map(|(&c, m)| {
                let r = (c - self.base_m).length() - self.comfort_radius_m;
                (c - m.start_m).length_squared() + self.comfort_weight * r * r
            })
            .sum()
    }

    /// Every constraint value `g ≤ 0`, in a fixed order (see [`Self::constraint_label`]).
    fn constraint_values(&self, v: &[f64]) -> Vec<f64> {
        self.constraint_values_at(&self.centers(v), &self.motions(v))
    }

    /// The constraint values from precomputed centres and motions.
    fn constraint_values_at(&self, centers: &[DVec2], motions: &[Rigid2]) -> Vec<f64> {
        let at = |c: &Circle| match *c {
            Circle::Moving(i) => centers[i],
            Circle::Fixed(p) => p,
        };
        let mut out = Vec::with_capacity(
            self.separations.len() + self.containments.len() + 5 * self.moving.len(),
        );
        for s in &self.separations {
            // The bounding circles far enough apart settle it without the exact distance.
            let (ca, ra) = self.bounding_circle(&s.a, centers, motions);
            let (cb, rb) = self.bounding_circle(&s.b, centers, motions);
            let apart = (ca - cb).length() - ra - rb;
            if apart > s.gap_m + 1e-3 {
                out.push(s.gap_m - apart);
                continue;
            }
            out.push(s.gap_m - self.contact(s, motions).distance_m);
        }
        for k in &self.containments {
            let d = (centers[k.object] - at(&k.support)).length();
            out.push(d - k.radius_m);
        }
        for (i, m) in self.moving.iter().enumerate() {
            let c = centers[i];
            out.push((c - self.base_m).length() - m.reach_max_m);
            let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for &p in &m.outline_m {
                let w = motions[i].apply(p);
                lo = lo.min(w);
                hi = hi.max(w);
            }
            out.extend([
                self.table_min_m.x - lo.x,
                hi.x - self.table_max_m.x,
                self.table_min_m.y - lo.y,
                hi.y - self.table_max_m.y,
            ]);
        }
        out
    }

    /// The bounding circle (centre, radius) of `body` at the given centres and motions.
    pub(super) fn bounding_circle(&self, body: &Body, centers: &[DVec2], motions: &[Rigid2]) -> (DVec2, f64) {
        match body {
            Body::Outline(i) => (centers[*i], self.moving[*i].radius_m),
            Body::Zone(i) => {
                let (c, r) = bounding_circle_of(&self.moving[*i].zone_m);
                (motions[*i].apply(c), r)
            }
            Body::Fixed(p) => bounding_circle_of(p),
        }
    }

    /// What constraint `k` of [`Self::constraint_values`] is, for messages.
    fn constraint_label(&self, k: usize) -> String {
        let (ns, nc) = (self.separations.len(), self.containments.len());
        if k < ns {
            return self.separations[k].label.clone();
        }
        if k < ns + nc {
            return self.containments[k - ns].label.clone();
        }
        let (i, which) = ((k - ns - nc) / 5, (k - ns - nc) % 5);
        let name = self.moving.get(i).map_or(String::new(), |m| m.name.clone());
        match which {
            0 => format!("the reach of {name:?}"),
            1 => format!("the table edge (x min) for {name:?}"),
            2 => format!("the table edge (x max) for {name:?}"),
            3 => format!("the table edge (y min) for {name:?}"),
            _ => format!("the table edge (y max) for {name:?}"),
        }
    }

    /// Largest constraint violation at `v` (metres) and its label.
    pub fn max_violation(&self, v: &[f64]) -> (f64, String) {
        let worst = self.constraint_values(v).into_iter().enumerate().fold(
            (0.0, None),
            |acc, (k, g)| if g > acc.0 { (g, Some(k)) } else { acc },
        );
        (worst.0, worst.1.map(|k| self.constraint_label(k)).unwrap_or_default())
    }

    pub(super) fn merit(&self, v: &[f64], mu: f64) -> f64 {
        let centers = self.centers(v);
        let pen: f64 = self
            .constraint_values_at(&centers, &self.motions(v))
            .iter()
            .map(|g| g.max(0.0))
            .sum();
        self.objective_at(&centers) + mu * pen
    }
}

/// The smallest circle about an outline's vertex mean that holds it: (centre, radius).
pub(super) fn bounding_circle_of(poly: &[DVec2]) -> (DVec2, f64) {
    if poly.is_empty() {
        return (DVec2::ZERO, 0.0);
    }
    let c = poly.iter().sum::<DVec2>() / poly.len() as f64;
    (c, poly.iter().map(|p| (*p - c).length()).fold(0.0, f64::max))
}

/// Per-object data derived from the problem.
pub(super) struct Derived {
    /// Footprint at the authored pose.
    pub authored: Vec<Footprint>,
    /// Footprint at the start pose.
    pub start: Vec<Footprint>,
    /// Vertical offset from the authored pose (a root relative group rests on the table).
    pub dz: Vec<f64>,
    /// The innermost relative group the object moves with.
    pub rigid: Vec<Option<usize>>,
    /// (variable offset, pivot) of each relative ancestor group, innermost first.
    pub chain: Vec<Vec<(usize, DVec2)>>,
    /// Pivot per group: the mean authored circle centre of its subtree.
    pub pivot: Vec<DVec2>,
    /// Variable offset per relative group.
    pub group_var: Vec<Option<usize>>,
}

impl Derived {
    /// Vertical range of object `o` at its final height (metres).
    fn z_range(&self, o: usize) -> (f64, f64) {
        (
            self.authored[o].z_min_m + self.dz[o],
            self.authored[o].z_max_m + self.dz[o],
        )
    }
}

/// The per-object data of a problem.
pub(super) fn derive(p: &PlanningProblem, ix: &ProblemIndex) -> Derived {
    let authored: Vec<Footprint> = p
        .objects
        .iter()
        .map(|o| footprint(&o.parts, &o.authored_pose))
        .collect();
    let start: Vec<Footprint> = p
        .objects
        .iter()
        .map(|o| footprint(&o.parts, &o.start_pose))
        .collect();
    let ng = p.groups.len();
    let mut group_var = vec![None; ng];
    let mut nv = 0;
    for g in 0..ng {
        if p.groups[g].mode == GroupMode::Relative {
            group_var[g] = Some(nv);
            nv += 3;
        }
    }
    let mut pivot = vec![DVec2::ZERO; ng];
    let mut own_dz = vec![0.0; ng];
    for g in 0..ng {
        let objs = ix.subtree_objects(g);
        if objs.is_empty() {
            continue;
        }
        pivot[g] = objs.iter().map(|&o| authored[o].center_m).sum::<DVec2>() / objs.len() as f64;
        if ix.parent[g].is_none() && p.groups[g].mode == GroupMode::Relative {
            own_dz[g] = -objs
                .iter()
                .map(|&o| authored[o].z_min_m)
                .fold(f64::INFINITY, f64::min);
        }
    }
    let n = p.objects.len();
    let (mut dz, mut rigid, mut chain) = (vec![0.0; n], vec![None; n], vec![Vec::new(); n]);
    for o in 0..n {
        let Some(g) = ix.owner[o] else { continue };
        let ch = ix.chain(g);
        dz[o] = ch.iter().map(|&h| own_dz[h]).sum();
        rigid[o] = ch.iter().rev().copied().find(|&h| group_var[h].is_some());
        chain[o] = ch
            .iter()
            .rev()
            .filter_map(|&h| group_var[h].map(|k| (k, pivot[h])))
            .collect();
    }
    Derived {
        authored,
        start,
        dz,
        rigid,
        chain,
        pivot,
        group_var,
    }
}

/// The vertical range a part blocks for pick and place: from its bottom up, since the gripper
/// comes down from above it. A part of another group under or over it (not resting on it) would
/// sit in the gripper's way.
fn gripper_column(z: (f64, f64)) -> (f64, f64) {
    (z.0, f64::INFINITY)
}

fn z_overlap(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 < b.1 - 1e-3 && b.0 < a.1 - 1e-3
}

/// A fixed outline of the separations: an object at its final (authored) or start pose, an
/// ungrouped object or an obstacle part.
struct Fixed {
    /// Its outline (metres).
    outline: Vec<DVec2>,
    /// Its finger zone (empty: none).
    zone: Vec<DVec2>,
    /// Its vertical range (metres).
    z: (f64, f64),
    /// `usize::MAX − o` for a fixed object `o`, `o` for the start of `o`, `None` otherwise.
    skip: Option<usize>,
    /// What it is, for messages.
    label: String,
}

/// The outline and the finger zone of an object at `pose` (see [`finger_zone`]); in the
/// circle model ([`Footprints::Circles`]) its bounding circle and no zone.
fn outline_and_zone(
    obj: &tandem_robot::problem::ObjectInput,
    pose: &Pose,
    opts: &PlacementOptions,
    mates: &[&[DVec2]],
) -> (Vec<DVec2>, Vec<DVec2>) {
    match opts.footprints {
        Footprints::Circles => {
            let f = footprint(&obj.parts, pose);
            (circle_outline(f.center_m, f.radius_m), Vec::new())
        }
        Footprints::Outlines => {
            let o = outline(&obj.parts, pose);
            let z = if turned_over(obj) {
                // Turned over in the hand: grasped across its body and tilted, so the gripper
                // comes at it from the side; it keeps the circle model's clearance.
                let f = footprint(&obj.parts, pose);
                if opts.fingers.is_some() {
                    circle_outline(f.center_m, f.radius_m + opts.clearance_m)
                } else {
                    Vec::new()
                }
            } else {
                finger_zone(obj, pose, &o, opts, mates)
            };
            (o, z)
        }
    }
}

/// Whether the object's final pose (its authored pose; placement only turns about the
/// vertical) has another side up than its start pose (by more than 10°): the planner then
/// grasps it across its body and turns it over in the hand.
fn turned_over(obj: &tandem_robot::problem::ObjectInput) -> bool {
    let up = |p: &Pose| p.rotation.inverse() * DVec3::Z;
    up(&obj.start_pose).dot(up(&obj.authored_pose)) < 10f64.to_radians().cos()
}

/// A circumscribed polygon of [`CIRCLE_SIDES`] sides about a circle.
fn circle_outline(c: DVec2, r: f64) -> Vec<DVec2> {
    let scale = 1.0 / (std::f64::consts::PI / CIRCLE_SIDES as f64).cos();
    convex_hull(
        &(0..CIRCLE_SIDES)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / CIRCLE_SIDES as f64;
                c + DVec2::new(t.cos(), t.sin()) * r * scale
            })
            .collect::<Vec<_>>(),
    )
}

/// Where the fingers are when the robot holds `obj` at `pose` with its grasp (its own or the
/// default one, [`default_grasp`]) turned about the tool axis so that they close across the
/// narrower side of its outline `o`, unless that way they would meet one of `mates` (the
/// outlines that keep their place beside it whatever the placement does) and the other way
/// they would not: the outline of the finger discs (with the collision margin,
/// [`super::Fingers`]); empty where no fingers are modelled or they stay inside `o`.
fn finger_zone(
    obj: &tandem_robot::problem::ObjectInput,
    pose: &Pose,
    o: &[DVec2],
    opts: &PlacementOptions,
    mates: &[&[DVec2]],
) -> Vec<DVec2> {
    let Some(fingers) = &opts.fingers else {
        return Vec::new();
    };
    let g0 = obj.grasp.unwrap_or_else(|| default_grasp(&obj.parts));
    let extent = |dir: DVec2| {
        let (lo, hi) = o.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(dir.dot(*p)), hi.max(dir.dot(*p)))
        });
        hi - lo
    };
    let blocked = |zone: &[DVec2]| {
        mates.iter().any(|m| !m.is_empty() && signed_distance(zone, m).distance_m < ZONE_GAP_M)
    };
    let mut best: Option<((bool, f64), Vec<DVec2>)> = None;
    for k in 0..2 {
        let g = g0.mul_pose(&Pose::new(
            DVec3::ZERO,
            glam::DQuat::from_rotation_z(k as f64 * std::f64::consts::FRAC_PI_2),
        ));
        // The fingers close along the tool's y axis.
        let across = (pose.rotation * g.rotation * DVec3::Y).truncate();
        let width = if across.length() > 1e-6 { extent(across.normalize()) } else { f64::INFINITY };
        let zone = discs_outline(&fingers.centers_m, fingers.radius_m, &g, pose);
        let key = (blocked(&zone), width);
        let better = best.as_ref().is_none_or(|(b, _)| {
            (key.0, key.1 + 1e-9) < (b.0, b.1)
        });
        if better {
            best = Some((key, zone));
        }
    }
    let zone = best.map(|b| b.1).unwrap_or_default();
    if crate::outline::contains_outline(o, &zone) {
        return Vec::new();
    }
    zone
}

/// The authored outlines of the grouped objects that move rigidly with `o` (the same innermost
/// relative group, or none: both fixed) at heights that meet its own, which keep their place
/// beside it (a part it rests on is under the fingers, not beside them).
fn rigid_mates<'a>(
    d: &Derived,
    ix: &ProblemIndex,
    authored_outlines: &'a [Vec<DVec2>],
    o: usize,
) -> Vec<&'a [DVec2]> {
    (0..authored_outlines.len())
        .filter(|&k| {
            k != o
                && ix.owner[k].is_some()
                && d.rigid[k] == d.rigid[o]
                && z_overlap(d.z_range(k), d.z_range(o))
        })
        .map(|k| authored_outlines[k].as_slice())
        .collect()
}

/// Builds the placement program of a problem.
pub fn try_build_model(
    p: &PlanningProblem,
    opts: &PlacementOptions,
) -> Result<PlacementModel, PlacementError> {
    let ix = p.try_index()?;
    let d = derive(p, &ix);
    let n = p.objects.len();
    let base = p.robot_base.translation.truncate();
    let mut moving = Vec::new();
    let mut moving_of = vec![None; n];
    let authored_outlines: Vec<Vec<DVec2>> =
        p.objects.iter().map(|o| outline(&o.parts, &o.authored_pose)).collect();
    for o in 0..n {
        if !d.chain[o].is_empty() {
            let obj = &p.objects[o];
            let mates = rigid_mates(&d, &ix, &authored_outlines, o);
            let (outline_m, zone_m) = outline_and_zone(obj, &obj.authored_pose, opts, &mates);
            let c = d.authored[o].center_m;
            let radius_m = outline_m.iter().map(|q| (*q - c).length()).fold(0.0, f64::max);
            moving_of[o] = Some(moving.len());
            moving.push(MovingObject {
                object: o,
                name: obj.name.clone(),
                chain: d.chain[o].clone(),
                authored_m: c,
                start_m: d.start[o].center_m,
                radius_m,
                outline_m,
                zone_m,
                reach_max_m: opts.reach_max_m,
            });
        }
    }
    let (contacts, supports) = ancestor_contacts(&ix, &d, n);
    let containments = containments(p, &d, &moving, &moving_of, &supports);
    let fixed = fixed_outlines(p, &ix, &d, &moving_of, &authored_outlines, opts);
    let mut seps = separations(p, &ix, &d, &moving, &fixed, &contacts, base, opts);
    for cut in &opts.cuts {
        let Some(i) = moving.iter().position(|m| p.objects[m.object].name == cut.object) else {
            return Err(PlacementError::Infeasible(format!(
                "object {:?} is out of reach where it must be, and placement cannot move it (its pose is fixed)",
                cut.object
            )));
        };
        moving[i].reach_max_m = moving[i].reach_max_m.min(cut.reach_max_m);
        for s in &mut seps {
            if s.a == Body::Outline(i) && s.b == Body::Fixed(vec![base]) {
                s.gap_m = s.gap_m.max(cut.base_keepout_m);
                s.label = format!("{:?} vs the robot base (cut: out of reach nearer)", cut.object);
            }
        }
    }
    let nv = d.group_var.iter().flatten().count() * 3;
    let variable_groups: Vec<usize> = (0..p.groups.len())
        .filter(|&g| d.group_var[g].is_some())
        .collect();
    let tmin = p.table.center_m - p.table.half_extents_m;
    let tmax = p.table.center_m + p.table.half_extents_m;
    let mut model = PlacementModel {
        num_variables: nv,
        variable_groups,
        moving,
        separations: seps,
        containments,
        base_m: base,
        base_keepout_m: opts.base_keepout_m,
        reach_max_m: opts.reach_max_m,
        table_min_m: tmin,
        table_max_m: tmax,
        comfort_radius_m: opts.comfort_radius_m,
        comfort_weight: opts.comfort_weight,
        initial: vec![0.0; nv],
    };
    model.initial = initial_guess(p, &ix, &d, &model);
    Ok(model)
}

/// Per object, the parts of ancestor groups that it touches or overlaps in the authored
/// arrangement (a shaft through a cover), which are not kept apart from it: that is the
/// author's design; and among them its supports, under it within [`SUPPORT_TOLERANCE_M`]
/// (interpenetration included): it stays on them.
fn ancestor_contacts(
    ix: &ProblemIndex,
    d: &Derived,
    n: usize,
) -> (Vec<Vec<usize>>, Vec<Vec<usize>>) {
    // The parts `s` of ancestor groups of `o`'s whose circle overlaps `o`'s and that meet `keep`.
    let near = |o: usize, keep: &dyn Fn((f64, f64), (f64, f64)) -> bool| -> Vec<usize> {
        let Some(g) = ix.owner[o] else {
            return vec![];
        };
        let ancestors = ix.chain(g);
        let (a, za) = (&d.authored[o], d.z_range(o));
        (0..n)
            .filter(|&s| {
                let Some(gs) = ix.owner[s] else {
                    return false;
                };
                let (b, zb) = (&d.authored[s], d.z_range(s));
                gs != g
                    && ancestors.contains(&gs)
                    && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
                    && keep(za, zb)
            })
            .collect()
    };
    let touch = |za: (f64, f64), zb: (f64, f64)| {
        za.0 <= zb.1 + SUPPORT_TOLERANCE_M && zb.0 <= za.1 + SUPPORT_TOLERANCE_M
    };
    let on = |za: (f64, f64), zb: (f64, f64)| {
        (za.0 - zb.1).abs() <= SUPPORT_TOLERANCE_M && zb.0 + zb.1 < za.0 + za.1
    };
    let contacts = (0..n).map(|o| near(o, &touch)).collect();
    let supports = (0..n).map(|o| near(o, &on)).collect();
    (contacts, supports)
}

/// Each moving part kept on its supports (see [`Containment`]).
fn containments(
    p: &PlanningProblem,
    d: &Derived,
    moving: &[MovingObject],
    moving_of: &[Option<usize>],
    supports: &[Vec<usize>],
) -> Vec<Containment> {
    let name = |o: usize| p.objects[o].name.clone();
    let mut containments = Vec::new();
    for (i, m) in moving.iter().enumerate() {
        for &s in &supports[m.object] {
            // A part and its support that move as one rigid set (an absolute child on its
            // relative parent's plate) keep their authored distance: the containment holds
            // identically. As a row it would be active at every point, and its linearisation
            // (|d + d⊥ Δθ| ≤ |d|) would forbid turning the set at all.
            if moving_of[s].is_some() && d.rigid[s] == d.rigid[m.object] {
                continue;
            }
            let (a, b) = (&d.authored[m.object], &d.authored[s]);
            let inscribed = p.objects[s]
                .parts
                .iter()
                .map(|part| {
                    let h = part.shape.local_half_extents_m();
                    h.x.min(h.y)
                })
                .fold(0.0, f64::max);
            containments.push(Containment {
                object: i,
                support: match moving_of[s] {
                    Some(j) => Circle::Moving(j),
                    None => Circle::Fixed(b.center_m),
                },
                radius_m: (a.center_m - b.center_m)
                    .length()
                    .max(inscribed - a.radius_m),
                label: format!("{:?} on its support {:?}", name(m.object), name(s)),
            });
        }
    }
    containments
}

/// Fixed outlines: objects with no relative ancestor (final = authored), ungrouped at start,
/// obstacles, start footprints of other objects (see [`Fixed::skip`]).
fn fixed_outlines(
    p: &PlanningProblem,
    ix: &ProblemIndex,
    d: &Derived,
    moving_of: &[Option<usize>],
    authored_outlines: &[Vec<DVec2>],
    opts: &PlacementOptions,
) -> Vec<Fixed> {
    let name = |o: usize| p.objects[o].name.clone();
    let n = p.objects.len();
    let start_outlines: Vec<Vec<DVec2>> =
        p.objects.iter().map(|o| outline(&o.parts, &o.start_pose)).collect();
    let mut fixed: Vec<Fixed> = Vec::new();
    for o in 0..n {
        if moving_of[o].is_some() {
            continue;
        }
        let obj = &p.objects[o];
        if ix.owner[o].is_some() {
            let mates = rigid_mates(d, ix, authored_outlines, o);
            let (outline, zone) = outline_and_zone(obj, &obj.authored_pose, opts, &mates);
            fixed.push(Fixed {
                outline,
                zone,
                z: d.z_range(o),
                skip: Some(usize::MAX - o),
                label: format!("object {:?}", name(o)),
            });
        } else {
            let s = &d.start[o];
            let (outline, _) = outline_and_zone(obj, &obj.start_pose, opts, &[]);
            fixed.push(Fixed {
                outline,
                zone: Vec::new(),
                z: (s.z_min_m, s.z_max_m),
                skip: None,
                label: format!("ungrouped object {:?}", name(o)),
            });
        }
    }
    for ob in &p.obstacles {
        for part in &ob.parts {
            let f = footprint(std::slice::from_ref(part), &ob.pose);
            let outline = match opts.footprints {
                Footprints::Circles => circle_outline(f.center_m, f.radius_m),
                Footprints::Outlines => outline(std::slice::from_ref(part), &ob.pose),
            };
            fixed.push(Fixed {
                outline,
                zone: Vec::new(),
                z: (f.z_min_m, f.z_max_m),
                skip: None,
                label: format!("obstacle {:?}", ob.name),
            });
        }
    }
    if opts.avoid_start_footprints {
        for o in 0..n {
            if ix.owner[o].is_some() {
                let s = &d.start[o];
                let obj = &p.objects[o];
                // At its start it lies among the others' starts.
                let z = |k: usize| (d.start[k].z_min_m, d.start[k].z_max_m);
                let mates: Vec<&[DVec2]> = (0..n)
                    .filter(|&k| k != o && z_overlap(z(k), z(o)))
                    .map(|k| start_outlines[k].as_slice())
                    .collect();
                let (outline, zone) = outline_and_zone(obj, &obj.start_pose, opts, &mates);
                fixed.push(Fixed {
                    outline,
                    zone,
                    z: (s.z_min_m, s.z_max_m),
                    skip: Some(o),
                    label: format!("start of {:?}", name(o)),
                });
            }
        }
    }
    fixed
}

/// The gap between outlines of different groups: [`PlacementOptions::part_gap_m`], or the
/// circle model's gripper clearance.
fn outline_gap_m(opts: &PlacementOptions) -> f64 {
    match opts.footprints {
        Footprints::Circles => opts.clearance_m,
        Footprints::Outlines => opts.part_gap_m,
    }
}

/// The gap between a finger zone and an outline (metres): the zone holds the collision
/// margin already; this is the placement's tolerance (1 mm) and 1 mm more, so that a placement
/// accepted at its tolerance still leaves the fingers clear.
pub const ZONE_GAP_M: f64 = 0.006;

/// The separations of a moving object `i` from another outline `other` (with its zone
/// `other_zone`, if any): outline from outline by the gap, its fingers from the other's
/// outline and the other's fingers from its outline by [`ZONE_GAP_M`].
fn pair_separations(
    i: usize,
    has_zone: bool,
    other: Body,
    other_zone: Option<Body>,
    gap_m: f64,
    label: &str,
    seps: &mut Vec<Separation>,
) {
    if has_zone {
        seps.push(Separation {
            a: Body::Zone(i),
            b: other.clone(),
            gap_m: ZONE_GAP_M,
            label: format!("the fingers at {label}"),
        });
    }
    if let Some(z) = other_zone {
        seps.push(Separation {
            a: Body::Outline(i),
            b: z,
            gap_m: ZONE_GAP_M,
            label: format!("{label} (the other's fingers)"),
        });
    }
    seps.push(Separation { a: Body::Outline(i), b: other, gap_m, label: label.to_string() });
}

/// The separations of each moving object: from the base keep-out, from the fixed outlines and
/// from the moving objects after it whose vertical ranges meet its own.
#[allow(clippy::too_many_arguments)]
fn separations(
    p: &PlanningProblem,
    ix: &ProblemIndex,
    d: &Derived,
    moving: &[MovingObject],
    fixed: &[Fixed],
    contacts: &[Vec<usize>],
    base: DVec2,
    opts: &PlacementOptions,
) -> Vec<Separation> {
    let name = |o: usize| p.objects[o].name.clone();
    let n = p.objects.len();
    let zr = |o: usize| d.z_range(o);
    let gap = outline_gap_m(opts);
    let mut seps = Vec::new();
    for (i, m) in moving.iter().enumerate() {
        let o = m.object;
        let has_zone = !m.zone_m.is_empty();
        seps.push(Separation {
            a: Body::Outline(i),
            b: Body::Fixed(vec![base]),
            gap_m: opts.base_keepout_m,
            label: format!("{:?} vs the robot base", name(o)),
        });
        for f in fixed {
            // `skip`: the object whose start footprint this is (`o` itself is skipped), or
            // `usize::MAX − s` for a fixed object `s`; both skipped where `s` is in contact
            // with `o` in the authored arrangement.
            let supported =
                f.skip.is_some_and(|k| contacts[o].iter().any(|&s| k == usize::MAX - s || k == s));
            // A fixed part of an ancestor group is in the same tree: heights decide (it is
            // handled after `o`, children first), as between moving parts of one tree.
            let in_tree = f.skip.is_some_and(|k| {
                k > n
                    && ix.owner[o].is_some_and(|g| {
                        ix.owner[usize::MAX - k].is_some_and(|gs| ix.chain(g).contains(&gs))
                    })
            });
            let overlap = if in_tree {
                z_overlap(zr(o), f.z)
            } else {
                z_overlap(gripper_column(zr(o)), gripper_column(f.z))
            };
            if f.skip == Some(o) || supported || !overlap {
                continue;
            }
            let other_zone = (!f.zone.is_empty()).then(|| Body::Fixed(f.zone.clone()));
            let label = format!("{:?} vs {}", name(o), f.label);
            pair_separations(i, has_zone, Body::Fixed(f.outline.clone()), other_zone, gap, &label, &mut seps);
        }
        for (j, mj) in moving.iter().enumerate().skip(i + 1) {
            let oj = mj.object;
            // Within one tree (a nested group on its parent's parts) heights decide; across
            // trees the gripper's column above each part must stay clear.
            let same_tree = m.chain.last().map(|c| c.0) == mj.chain.last().map(|c| c.0);
            let overlap = if same_tree {
                z_overlap(zr(o), zr(oj))
            } else {
                z_overlap(gripper_column(zr(o)), gripper_column(zr(oj)))
            };
            if d.rigid[o] == d.rigid[oj]
                || !overlap
                || contacts[o].contains(&oj)
                || contacts[oj].contains(&o)
            {
                continue;
            }
            let other_zone = (!mj.zone_m.is_empty()).then_some(Body::Zone(j));
            let label = format!("{:?} vs {:?}", name(o), name(oj));
            pair_separations(i, has_zone, Body::Outline(j), other_zone, gap, &label, &mut seps);
        }
    }
    seps
}

/// Top-down 2D Procrustes fit of each relative group's authored circle centres onto their
/// start centres.
fn initial_guess(
    p: &PlanningProblem,
    ix: &ProblemIndex,
    d: &Derived,
    model: &PlacementModel,
) -> Vec<f64> {
    let mut v = vec![0.0; model.num_variables];
    for &g in &ix.topological {
        let Some(k) = d.group_var[g] else { continue };
        let objs = ix.subtree_objects(g);
        if objs.is_empty() {
            continue;
        }
        // A nested group kept on its support starts where it was authored on it.
        let supported = model
            .containments
            .iter()
            .any(|c| objs.contains(&model.moving[c.object].object));
        if ix.parent[g].is_some() && supported {
            continue;
        }
        // Parent motion (already fixed in v): chain of the parent.
        let parent_chain: Vec<(usize, DVec2)> = match ix.parent[g] {
            Some(pg) => ix
                .chain(pg)
                .iter()
                .rev()
                .filter_map(|&h| d.group_var[h].map(|kk| (kk, d.pivot[h])))
                .collect(),
            None => vec![],
        };
        // Inverse parent motion of the start centres: with E = parent motion, want
        // pivot + t + R(a − pivot) ≈ E⁻¹(s).
        let e_theta: f64 = parent_chain.iter().map(|&(kk, _)| v[kk + 2]).sum();
        let e0 = apply_chain(&parent_chain, &v, DVec2::ZERO);
        let inv = |s: DVec2| rot(-e_theta, s - e0);
        let pivot = d.pivot[g];
        let a: Vec<DVec2> = objs
            .iter()
            .map(|&o| d.authored[o].center_m - pivot)
            .collect();
        let b: Vec<DVec2> = objs
            .iter()
            .map(|&o| inv(d.start[o].center_m) - pivot)
            .collect();
        let ma = a.iter().sum::<DVec2>() / a.len() as f64;
        let mb = b.iter().sum::<DVec2>() / b.len() as f64;
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for (pa, pb) in a.iter().zip(&b) {
            let (u, w) = (*pa - ma, *pb - mb);
            sxx += u.x * w.x + u.y * w.y;
            sxy += u.x * w.y - u.y * w.x;
        }
        let theta = if a.len() > 1 && (sxx.abs() + sxy.abs()) > 1e-12 {
            sxy.atan2(sxx)
        } else {
            0.0
        };
        let t = mb - rot(theta, ma);
        v[k] = t.x;
        v[k + 1] = t.y;
        v[k + 2] = theta;
        let _ = p;
    }
    v
}
