//! Placement of relative groups by sequential convex programming (SCP) with Clarabel.
//!
//! Each relative group gets a planar pose (x, y, yaw) in its parent's frame; gravity fixes z and
//! tilt (a root relative group rests on the table; a nested one keeps its authored height in its
//! parent). Absolute groups keep their authored pose in relation to their parent. Objects are
//! bounded by horizontal circles (exact under yaw); pairs whose vertical extents overlap must not
//! overlap. Each SCP iteration solves a convex QP/SOCP in Clarabel: a Gauss–Newton model of
//! `Σ |c − start|² + λ Σ (|c − base| − r_comfort)²` (the comfort term majorised by the distance to
//! the comfort circle; the positive part of each yaw's curvature added), separations and table
//! bounds linearised (hard where met, with an L1 slack where violated), reach and containment as
//! second-order cones on the linearised centres, and a box trust region. A subproblem holds only
//! the rows and cones that can become active within its trust region (gap below the largest
//! motion of its circles), and slacks only for those violated where it is linearised; the merit
//! and the final check see every constraint. Accepted steps on which the model undershoots are
//! extended along the step while the true merit falls; after a step inside it, the trust region
//! follows the motion, so it stays near the size of the steps the active constraints allow.
//! A start that stays hopelessly infeasible is given up early ([`PLATEAU_STEPS`]).

#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays read more clearly here

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use glam::{DQuat, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use tandem_journal::Pose;
use tandem_robot::plan::GroupPlacement;
use tandem_robot::problem::{GroupMode, PlanningProblem, ProblemError, ProblemIndex};

use crate::footprint::{footprint, Footprint};

/// How far a nested part's bottom may be from the top of a part of an ancestor group (above it
/// or sunk into it) for that part to count as its support (metres).
pub const SUPPORT_TOLERANCE_M: f64 = 0.005;

/// Gap between parts of different groups that a parallel gripper needs to close on either of
/// them from any side (metres). Rule: the fingers reach 0.025 + 0.007 = 0.032 m from the tool
/// axis (assets/robots/ur5.toml), the planner inflates every robot capsule by a 0.01 m collision
/// margin, so 0.042 m around the axis must be free at the fingertips' height; a part as thin as
/// a 0.012 m peg leaves 0.042 − 0.012 = 0.030 m of that beyond its own circle.
pub const GRIPPER_CLEARANCE_M: f64 = 0.03;

/// Tuning and tolerances of the placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacementOptions {
    /// Clearance added between object circles of different groups, and between a moving
    /// object and fixed circles (metres). The default is [`GRIPPER_CLEARANCE_M`].
    pub clearance_m: f64,
    /// Object centres must lie within this distance of the robot base axis (metres).
    pub reach_max_m: f64,
    /// Object circles must stay this far from the robot base axis (metres): the UR5 shoulder
    /// sweeps a cylinder of about 0.2 m radius around it at table height.
    pub base_keepout_m: f64,
    /// Preferred distance of objects from the base axis (metres).
    pub comfort_radius_m: f64,
    /// Weight of the comfort term relative to travel.
    pub comfort_weight: f64,
    /// Avoid the start footprints of all other objects (they may still be waiting there).
    pub avoid_start_footprints: bool,
    /// Largest accepted constraint violation (metres).
    pub tolerance_m: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

impl Default for PlacementOptions {
    fn default() -> Self {
        Self {
            clearance_m: GRIPPER_CLEARANCE_M,
            reach_max_m: 0.7,
            base_keepout_m: 0.25,
            comfort_radius_m: 0.5,
            comfort_weight: 0.1,
            avoid_start_footprints: true,
            tolerance_m: 1e-3,
            max_iterations: 200,
        }
    }
}

/// Why placement failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlacementError {
    /// The problem is malformed.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// The spec cannot fit; the reason names what does not fit.
    #[error("the spec cannot be placed: {0}")]
    Infeasible(String),
    /// The convex solver failed.
    #[error("convex subproblem failed: {0}")]
    Solver(String),
}

/// Result of placement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// One entry per group, in input order.
    pub groups: Vec<GroupPlacement>,
    /// Final world pose per object (input order); ungrouped objects stay at their start pose.
    pub object_poses: Vec<Pose>,
    /// SCP iterations.
    pub iterations: usize,
    /// Objective at the solution (m²).
    pub objective: f64,
    /// Largest violation of any placement constraint (metres).
    pub max_violation_m: f64,
    /// Variables (x, y, yaw per relative group, in group input order).
    pub variables: Vec<f64>,
}

/// A circle in a constraint: a moving object (index into the model's moving list) or fixed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Circle {
    /// Moving object `i`.
    Moving(usize),
    /// A fixed circle centre (metres).
    Fixed(DVec2),
}

/// A pairwise separation: `|c_a − c_b| ≥ distance_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Separation {
    /// First circle.
    pub a: Circle,
    /// Second circle (never fixed if `a` is fixed).
    pub b: Circle,
    /// Required centre distance (metres).
    pub distance_m: f64,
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

/// A moving object: its circle centre follows a chain of planar group motions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MovingObject {
    /// Object index in the problem.
    pub object: usize,
    /// (variable offset, pivot) of each relative group, innermost first.
    pub chain: Vec<(usize, DVec2)>,
    /// Authored circle centre (metres).
    pub authored_m: DVec2,
    /// Start circle centre (metres).
    pub start_m: DVec2,
    /// Circle radius (metres).
    pub radius_m: f64,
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
    /// Reach limit on moving circle centres (metres).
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

impl PlacementModel {
    /// Circle centre of moving object `i` at `v`.
    pub fn center(&self, i: usize, v: &[f64]) -> DVec2 {
        let m = &self.moving[i];
        apply_chain(&m.chain, v, m.authored_m)
    }

    /// Centre and its Jacobian (2 × num_variables, sparse: (column, d/dcol)).
    fn center_jac(&self, i: usize, v: &[f64]) -> (DVec2, Vec<(usize, DVec2)>) {
        let c = self.center(i, v);
        let mut jac = Vec::new();
        let h = 1e-6;
        let mut w = v.to_vec();
        for &(k, _) in &self.moving[i].chain {
            for col in k..k + 3 {
                let x0 = w[col];
                w[col] = x0 + h;
                let p = self.center(i, &w);
                w[col] = x0 - h;
                let m = self.center(i, &w);
                w[col] = x0;
                jac.push((col, (p - m) / (2.0 * h)));
            }
        }
        (c, jac)
    }

    /// Every moving circle centre at `v`.
    fn centers(&self, v: &[f64]) -> Vec<DVec2> {
        (0..self.moving.len()).map(|i| self.center(i, v)).collect()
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
        self.constraint_values_at(&self.centers(v))
    }

    /// The constraint values from precomputed centres.
    fn constraint_values_at(&self, centers: &[DVec2]) -> Vec<f64> {
        let at = |c: &Circle| match *c {
            Circle::Moving(i) => centers[i],
            Circle::Fixed(p) => p,
        };
        let mut out = Vec::with_capacity(
            self.separations.len() + self.containments.len() + 5 * self.moving.len(),
        );
        for s in &self.separations {
            let d = (at(&s.a) - at(&s.b)).length();
            out.push(s.distance_m - d);
        }
        for k in &self.containments {
            let d = (centers[k.object] - at(&k.support)).length();
            out.push(d - k.radius_m);
        }
        for (i, m) in self.moving.iter().enumerate() {
            let c = centers[i];
            out.push((c - self.base_m).length() - self.reach_max_m);
            let lo = self.table_min_m + DVec2::splat(m.radius_m);
            let hi = self.table_max_m - DVec2::splat(m.radius_m);
            out.extend([lo.x - c.x, c.x - hi.x, lo.y - c.y, c.y - hi.y]);
        }
        out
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
        match which {
            0 => format!("reach of moving object {i}"),
            1 => format!("table edge (x min) for moving object {i}"),
            2 => format!("table edge (x max) for moving object {i}"),
            3 => format!("table edge (y min) for moving object {i}"),
            _ => format!("table edge (y max) for moving object {i}"),
        }
    }

    /// Largest constraint violation at `v` (metres) and its label.
    pub fn max_violation(&self, v: &[f64]) -> (f64, String) {
        let worst =
            self.constraint_values(v)
                .into_iter()
                .enumerate()
                .fold(
                    (0.0, None),
                    |acc, (k, g)| {
                        if g > acc.0 {
                            (g, Some(k))
                        } else {
                            acc
                        }
                    },
                );
        (
            worst.0,
            worst
                .1
                .map(|k| self.constraint_label(k))
                .unwrap_or_default(),
        )
    }

    fn merit(&self, v: &[f64], mu: f64) -> f64 {
        let centers = self.centers(v);
        let pen: f64 = self
            .constraint_values_at(&centers)
            .iter()
            .map(|g| g.max(0.0))
            .sum();
        self.objective_at(&centers) + mu * pen
    }
}

/// Per-object data derived from the problem.
struct Derived {
    authored: Vec<Footprint>,
    start: Vec<Footprint>,
    dz: Vec<f64>,
    rigid: Vec<Option<usize>>,
    chain: Vec<Vec<(usize, DVec2)>>,
    pivot: Vec<DVec2>,
    group_var: Vec<Option<usize>>,
}

fn derive(p: &PlanningProblem, ix: &ProblemIndex) -> Derived {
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
    for o in 0..n {
        if !d.chain[o].is_empty() {
            moving_of[o] = Some(moving.len());
            moving.push(MovingObject {
                object: o,
                chain: d.chain[o].clone(),
                authored_m: d.authored[o].center_m,
                start_m: d.start[o].center_m,
                radius_m: d.authored[o].radius_m,
            });
        }
    }
    let zr = |o: usize| {
        (
            d.authored[o].z_min_m + d.dz[o],
            d.authored[o].z_max_m + d.dz[o],
        )
    };
    let name = |o: usize| p.objects[o].name.clone();
    // Parts of ancestor groups that a part of a nested group touches or overlaps in the authored
    // arrangement (a shaft through a cover) are not kept apart from it: that is the author's
    // design. Among them its supports, under it within 5 mm (interpenetration included): it
    // stays on them.
    let ancestor_contacts = |o: usize| -> Vec<usize> {
        let Some(g) = ix.owner[o] else {
            return vec![];
        };
        let ancestors = ix.chain(g);
        let (a, za) = (&d.authored[o], zr(o));
        (0..n)
            .filter(|&s| {
                let Some(gs) = ix.owner[s] else {
                    return false;
                };
                let (b, zb) = (&d.authored[s], zr(s));
                gs != g
                    && ancestors.contains(&gs)
                    && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
                    && za.0 <= zb.1 + SUPPORT_TOLERANCE_M
                    && zb.0 <= za.1 + SUPPORT_TOLERANCE_M
            })
            .collect()
    };
    let contacts: Vec<Vec<usize>> = (0..n).map(ancestor_contacts).collect();
    let supports_of = |o: usize| -> Vec<usize> {
        let Some(g) = ix.owner[o] else {
            return vec![];
        };
        let ancestors = ix.chain(g);
        let (a, za) = (&d.authored[o], zr(o));
        (0..n)
            .filter(|&s| {
                let Some(gs) = ix.owner[s] else {
                    return false;
                };
                let (b, zb) = (&d.authored[s], zr(s));
                gs != g
                    && ancestors.contains(&gs)
                    && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
                    && (za.0 - zb.1).abs() <= SUPPORT_TOLERANCE_M
                    && zb.0 + zb.1 < za.0 + za.1
            })
            .collect()
    };
    let supports: Vec<Vec<usize>> = (0..n).map(supports_of).collect();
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
    let mut seps = Vec::new();
    // Fixed circles: objects with no relative ancestor (final = authored), ungrouped at start,
    // obstacles, start footprints of other objects, the base keep-out.
    let mut fixed: Vec<(DVec2, f64, (f64, f64), Option<usize>, String)> = Vec::new();
    for o in 0..n {
        if moving_of[o].is_some() {
            continue;
        }
        if ix.owner[o].is_some() {
            fixed.push((
                d.authored[o].center_m,
                d.authored[o].radius_m,
                zr(o),
                Some(usize::MAX - o),
                format!("object {:?}", name(o)),
            ));
        } else {
            let s = &d.start[o];
            fixed.push((
                s.center_m,
                s.radius_m,
                (s.z_min_m, s.z_max_m),
                None,
                format!("ungrouped object {:?}", name(o)),
            ));
        }
    }
    for ob in &p.obstacles {
        for part in &ob.parts {
            let f = footprint(std::slice::from_ref(part), &ob.pose);
            fixed.push((
                f.center_m,
                f.radius_m,
                (f.z_min_m, f.z_max_m),
                None,
                format!("obstacle {:?}", ob.name),
            ));
        }
    }
    if opts.avoid_start_footprints {
        for o in 0..n {
            if ix.owner[o].is_some() {
                let s = &d.start[o];
                fixed.push((
                    s.center_m,
                    s.radius_m,
                    (s.z_min_m, s.z_max_m),
                    Some(o),
                    format!("start of {:?}", name(o)),
                ));
            }
        }
    }
    for (i, m) in moving.iter().enumerate() {
        let o = m.object;
        seps.push(Separation {
            a: Circle::Moving(i),
            b: Circle::Fixed(base),
            distance_m: m.radius_m + opts.base_keepout_m,
            label: format!("{:?} vs the robot base", name(o)),
        });
        for (c, r, z, skip, label) in &fixed {
            // `skip`: the object whose start footprint this is (`o` itself is skipped), or
            // `usize::MAX − s` for a fixed object `s`; both skipped where `s` is in contact
            // with `o` in the authored arrangement.
            let supported =
                skip.is_some_and(|k| contacts[o].iter().any(|&s| k == usize::MAX - s || k == s));
            // A fixed part of an ancestor group is in the same tree: heights decide (it is
            // handled after `o`, children first), as between moving parts of one tree.
            let in_tree = skip.is_some_and(|k| {
                k > n
                    && ix.owner[o].is_some_and(|g| {
                        ix.owner[usize::MAX - k].is_some_and(|gs| ix.chain(g).contains(&gs))
                    })
            });
            let overlap = if in_tree {
                z_overlap(zr(o), *z)
            } else {
                z_overlap(gripper_column(zr(o)), gripper_column(*z))
            };
            if *skip == Some(o) || supported || !overlap {
                continue;
            }
            seps.push(Separation {
                a: Circle::Moving(i),
                b: Circle::Fixed(*c),
                distance_m: m.radius_m + r + opts.clearance_m,
                label: format!("{:?} vs {label}", name(o)),
            });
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
            seps.push(Separation {
                a: Circle::Moving(i),
                b: Circle::Moving(j),
                distance_m: m.radius_m + mj.radius_m + opts.clearance_m,
                label: format!("{:?} vs {:?}", name(o), name(oj)),
            });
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

/// An accepted SCP step that improves the merit by less than this fraction of it is a stall.
const STALL_RELATIVE: f64 = 1e-5;

/// After this many stalled steps in a row SCP counts as converged for its penalty.
const STALL_STEPS: usize = 3;

/// A subproblem whose predicted merit decrease is below this fraction of the merit counts as
/// converged for its penalty.
const PREDICTED_RELATIVE: f64 = 1e-7;

/// SCP gives up on a start when its trust region shrinks below this (metres).
const TRUST_MIN_M: f64 = 1e-5;

/// Initial L1 penalty weight and the largest one SCP raises it to (×10 per raise).
const PENALTY_START: f64 = 10.0;
const PENALTY_MAX: f64 = 1e3;

/// Penalty-stationary points violating a constraint by this much (metres) or more count as
/// locally infeasible: the penalty is not raised, the next start is tried.
const HOPELESS_VIOLATION_M: f64 = 0.01;

/// A start is given up when its largest violation is at least [`HOPELESS_VIOLATION_M`] and has
/// fallen by less than [`PLATEAU_RELATIVE`] of itself over this many accepted steps: it would
/// end at a locally infeasible point, only later.
pub const PLATEAU_STEPS: usize = 2;

/// See [`PLATEAU_STEPS`].
const PLATEAU_RELATIVE: f64 = 0.01;

/// Accepted steps whose actual merit decrease is at least this fraction of the predicted one
/// are extended (doubled up to `EXTEND_DOUBLINGS` times while the merit keeps falling).
const EXTEND_RHO: f64 = 0.9;
const EXTEND_DOUBLINGS: usize = 6;

/// Solves the placement program from its initial guess.
pub fn try_solve_model(
    model: &PlacementModel,
    opts: &PlacementOptions,
) -> Result<(Vec<f64>, usize), PlacementError> {
    solve_from(model, model.initial.clone(), opts)
}

/// SCP from `v`: trust-region steps on the L1 merit `objective + μ Σ violations`.
fn solve_from(
    model: &PlacementModel,
    mut v: Vec<f64>,
    opts: &PlacementOptions,
) -> Result<(Vec<f64>, usize), PlacementError> {
    let nv = model.num_variables;
    if nv == 0 {
        return Ok((v, 0));
    }
    let mut tr_xy = 0.05;
    let mut tr_yaw = 0.2;
    let mut mu = PENALTY_START;
    let mut iterations = 0;
    // Accepted steps in a row that improved the merit by less than STALL_RELATIVE of it.
    let mut stalled = 0;
    // The largest violation after each accepted step.
    let mut violations: Vec<f64> = Vec::new();
    while iterations < opts.max_iterations {
        iterations += 1;
        let (step, predicted) = solve_subproblem(model, &v, tr_xy, tr_yaw, mu)?;
        let cur = model.merit(&v, mu);
        let mut cand: Vec<f64> = v.iter().zip(&step).map(|(a, b)| a + b).collect();
        let mut new = model.merit(&cand, mu);
        let pred = cur - predicted;
        let step_norm = step.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        if pred <= 1e-12f64.max(PREDICTED_RELATIVE * cur.abs())
            || step_norm < 1e-8
            || stalled >= STALL_STEPS
        {
            // Model sees no progress, or steps no longer improve: converged for this penalty.
            let (viol, _) = model.max_violation(&v);
            if viol > opts.tolerance_m * 0.1 && viol < HOPELESS_VIOLATION_M && mu < PENALTY_MAX {
                mu *= 10.0;
                stalled = 0;
                continue;
            }
            break;
        }
        let rho = (cur - new) / pred;
        if rho > 0.1 {
            // How far the accepted point is from `v` (the step times its extension).
            let mut taken = 1.0;
            if rho > EXTEND_RHO {
                // The model undershoots (it leaves out the constraints' curvature, so it is
                // stiffer than the problem along active constraints): go on along the step
                // while the true merit keeps falling. Merit evaluations are cheap next to a
                // subproblem.
                let mut alpha = 1.0;
                for _ in 0..EXTEND_DOUBLINGS {
                    alpha *= 2.0;
                    let far: Vec<f64> = v.iter().zip(&step).map(|(a, b)| a + alpha * b).collect();
                    let m = model.merit(&far, mu);
                    if m >= new {
                        break;
                    }
                    (cand, new) = (far, m);
                    taken = alpha;
                }
            }
            if cur - new <= STALL_RELATIVE * cur.abs().max(1e-9) {
                stalled += 1;
            } else {
                stalled = 0;
            }
            v = cand;
            violations.push(model.max_violation(&v).0);
            if hopeless_plateau(&violations) {
                break;
            }
            let (moved_xy, moved_yaw) =
                step.iter().enumerate().fold((0.0f64, 0.0f64), |m, (k, s)| {
                    let s = taken * s.abs();
                    if k % 3 == 2 {
                        (m.0, m.1.max(s))
                    } else {
                        (m.0.max(s), m.1)
                    }
                });
            let (tr_xy_new, tr_yaw_new) =
                next_trust_region(tr_xy, tr_yaw, rho, moved_xy, moved_yaw);
            (tr_xy, tr_yaw) = (tr_xy_new, tr_yaw_new);
        } else {
            tr_xy *= 0.5;
            tr_yaw *= 0.5;
            if tr_xy < TRUST_MIN_M {
                break;
            }
        }
    }
    Ok((v, iterations))
}

/// Whether the violations after the accepted steps so far (in order) show a start stuck
/// hopelessly infeasible ([`PLATEAU_STEPS`]).
fn hopeless_plateau(violations: &[f64]) -> bool {
    let n = violations.len();
    if n <= PLATEAU_STEPS {
        return false;
    }
    let (now, then) = (violations[n - 1], violations[n - 1 - PLATEAU_STEPS]);
    now >= HOPELESS_VIOLATION_M && then - now < PLATEAU_RELATIVE * now
}

/// Largest trust region (metres in x and y, radians in yaw).
const TRUST_MAX: (f64, f64) = (0.2, 0.8);

/// The trust region after a step taken interior to it follows the motion, this many times the
/// largest component moved, down to [`TRUST_FOLLOW_MIN`]: a subproblem holds only the rows that
/// can become active within its trust region, so a region much larger than the steps SCP takes
/// (which the active constraints limit, not the region) costs rows and solver time for nothing.
const TRUST_FOLLOW: f64 = 4.0;

/// The smallest trust region the following rule sets (metres, radians).
const TRUST_FOLLOW_MIN: (f64, f64) = (0.01, 0.04);

/// The trust region after an accepted step with ratio `rho` (actual over predicted merit
/// decrease) that moved the variables by at most `moved_xy` (metres) and `moved_yaw` (radians),
/// extension included: doubled when the step was good and reached half the region in either
/// component, otherwise it follows the motion ([`TRUST_FOLLOW`]) but never grows.
fn next_trust_region(
    tr_xy: f64,
    tr_yaw: f64,
    rho: f64,
    moved_xy: f64,
    moved_yaw: f64,
) -> (f64, f64) {
    if rho > 0.75 && (moved_xy >= 0.5 * tr_xy || moved_yaw >= 0.5 * tr_yaw) {
        return (
            (tr_xy * 2.0).min(TRUST_MAX.0),
            (tr_yaw * 2.0).min(TRUST_MAX.1),
        );
    }
    let follow = |tr: f64, moved: f64, min: f64| tr.min((TRUST_FOLLOW * moved).max(min));
    (
        follow(tr_xy, moved_xy, TRUST_FOLLOW_MIN.0),
        follow(tr_yaw, moved_yaw, TRUST_FOLLOW_MIN.1),
    )
}

/// One convex subproblem: returns the step and the model merit at that step.
fn solve_subproblem(
    model: &PlacementModel,
    v: &[f64],
    tr_xy: f64,
    tr_yaw: f64,
    mu: f64,
) -> Result<(Vec<f64>, f64), PlacementError> {
    let nv = model.num_variables;
    let centers: Vec<(DVec2, Vec<(usize, DVec2)>)> = (0..model.moving.len())
        .map(|i| model.center_jac(i, v))
        .collect();
    // Objective: Σ w |c + JΔ − target|² for travel and comfort targets.
    let mut pd = vec![0.0; nv * nv];
    let mut q = vec![0.0; nv];
    let mut constant = 0.0;
    for (i, (c, jac)) in centers.iter().enumerate() {
        let rel = *c - model.base_m;
        let dir = if rel.length() > 1e-9 {
            rel / rel.length()
        } else {
            DVec2::X
        };
        let comfort_target = model.base_m + dir * model.comfort_radius_m;
        for (target, w) in [
            (model.moving[i].start_m, 1.0),
            (comfort_target, model.comfort_weight),
        ] {
            let e = *c - target;
            constant += w * e.length_squared();
            for &(a, ja) in jac {
                q[a] += 2.0 * w * ja.dot(e);
                for &(b, jb) in jac {
                    pd[a * nv + b] += 2.0 * w * ja.dot(jb);
                }
            }
        }
    }
    {
        // The positive part of the objective's curvature in each yaw that Gauss–Newton leaves
        // out: Σ 2 w e · ∂²c/∂θ² (travel term), so that the model does not overshoot turns.
        let h = 1e-4;
        let mut extra = vec![0.0; nv];
        let mut w = v.to_vec();
        for (i, (c, _)) in centers.iter().enumerate() {
            let e = *c - model.moving[i].start_m;
            for &(k, _) in &model.moving[i].chain {
                let col = k + 2;
                let x0 = w[col];
                w[col] = x0 + h;
                let p = model.center(i, &w);
                w[col] = x0 - h;
                let m = model.center(i, &w);
                w[col] = x0;
                let c2 = (p - 2.0 * *c + m) / (h * h);
                extra[col] += 2.0 * e.dot(c2);
            }
        }
        for col in 0..nv {
            if extra[col] > 0.0 {
                pd[col * nv + col] += extra[col];
            }
        }
    }
    for a in 0..nv {
        pd[a * nv + a] += 1e-6;
    }
    // Linearised constraints g + ∇g·Δ ≤ σ, only those that are near active.
    let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new(); // (∇g sparse, g)
    let circle_at = |c: &Circle| match *c {
        Circle::Moving(i) => centers[i].0,
        Circle::Fixed(p) => p,
    };
    let circ_jac = |c: &Circle| -> &[(usize, DVec2)] {
        match *c {
            Circle::Moving(i) => &centers[i].1,
            Circle::Fixed(_) => &[],
        }
    };
    // How far the linearised centre of each moving circle can move within the trust region:
    // a bound on |J Δ|. A linearised row whose value plus the motions of its circles stays
    // negative cannot become active in this subproblem and is left out (the merit and the
    // final check still see every constraint).
    let motion_m: Vec<f64> = centers
        .iter()
        .map(|(_, jac)| {
            jac.iter()
                .map(|&(col, d)| d.length() * if col % 3 == 2 { tr_yaw } else { tr_xy })
                .sum()
        })
        .collect();
    let motion = |c: &Circle| match *c {
        Circle::Moving(i) => motion_m[i],
        Circle::Fixed(_) => 0.0,
    };
    for s in &model.separations {
        let (ca, cb) = (circle_at(&s.a), circle_at(&s.b));
        let diff = ca - cb;
        let dist = diff.length();
        if dist > s.distance_m + 0.4f64.min(motion(&s.a) + motion(&s.b)) {
            continue;
        }
        let (ja, jb) = (circ_jac(&s.a), circ_jac(&s.b));
        let nrm = if dist > 1e-9 { diff / dist } else { DVec2::X };
        let mut grad: Vec<(usize, f64)> = Vec::new();
        for &(col, d) in ja {
            grad.push((col, -nrm.dot(d)));
        }
        for &(col, d) in jb {
            grad.push((col, nrm.dot(d)));
        }
        rows.push((grad, s.distance_m - dist));
    }
    for (i, (c, jac)) in centers.iter().enumerate() {
        let r = model.moving[i].radius_m;
        let lo = model.table_min_m + DVec2::splat(r);
        let hi = model.table_max_m - DVec2::splat(r);
        for (sign, axis, bound) in [
            (-1.0, 0, lo.x),
            (1.0, 0, hi.x),
            (-1.0, 1, lo.y),
            (1.0, 1, hi.y),
        ] {
            let cv = if axis == 0 { c.x } else { c.y };
            let g = sign * (cv - bound);
            if g < -(0.3f64.min(motion_m[i])) {
                continue;
            }
            let grad: Vec<(usize, f64)> = jac
                .iter()
                .map(|&(col, d)| (col, sign * if axis == 0 { d.x } else { d.y }))
                .collect();
            rows.push((grad, g));
        }
    }
    // Disks as second-order cones `|d + J_d Δ| ≤ r (+ τ)` on the linearised centres (exact in
    // the centres, so steps along a circle's edge are not misjudged): reach of each moving
    // circle and each containment that can become active within the trust region.
    let mut disks: Vec<(DVec2, Vec<(usize, DVec2)>, f64)> = Vec::new(); // (d, J_d, r)
    for (i, (c, jac)) in centers.iter().enumerate() {
        let d = *c - model.base_m;
        if d.length() + motion_m[i] < model.reach_max_m {
            continue;
        }
        disks.push((d, jac.clone(), model.reach_max_m));
    }
    for k in &model.containments {
        let (ca, ja) = (centers[k.object].0, &centers[k.object].1);
        let (cb, jb) = (circle_at(&k.support), circ_jac(&k.support));
        let dist = (ca - cb).length();
        if dist - k.radius_m + motion_m[k.object] + motion(&k.support) < 0.0 {
            continue;
        }
        let mut jd: Vec<(usize, DVec2)> = ja.to_vec();
        for &(col, d) in jb {
            match jd.iter_mut().find(|e| e.0 == col) {
                Some(e) => e.1 -= d,
                None => jd.push((col, -d)),
            }
        }
        disks.push((ca - cb, jd, k.radius_m));
    }
    // Only rows that are violated at Δ = 0 get an L1 slack; the others are kept exactly (the
    // subproblem stays feasible: Δ = 0 meets them).
    let mut slack_of = vec![None; rows.len()];
    let mut nl = 0;
    for (k, (_, g)) in rows.iter().enumerate() {
        if *g > 0.0 {
            slack_of[k] = Some(nl);
            nl += 1;
        }
    }
    // Likewise only disks violated at Δ = 0 get a slack τ.
    let mut tau_of = vec![None; disks.len()];
    let mut nd = 0;
    for (k, (d, _, r)) in disks.iter().enumerate() {
        if d.length() > *r {
            tau_of[k] = Some(nl + nd);
            nd += 1;
        }
    }
    // Variables: Δ (nv), σ (nl), τ (nd disk slacks).
    let nx = nv + nl + nd;
    let (mut ti, mut tj, mut tv) = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..nv {
        for b in a..nv {
            let val = pd[a * nv + b];
            if val != 0.0 {
                ti.push(a);
                tj.push(b);
                tv.push(val);
            }
        }
    }
    let p_mat = CscMatrix::new_from_triplets(nx, nx, ti, tj, tv);
    let mut qv = q.clone();
    qv.extend(std::iter::repeat_n(mu, nl + nd));
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    for (k, (grad, g)) in rows.iter().enumerate() {
        for &(col, val) in grad {
            ai.push(row);
            aj.push(col);
            av.push(val);
        }
        if let Some(j) = slack_of[k] {
            ai.push(row);
            aj.push(nv + j);
            av.push(-1.0);
        }
        b.push(-g);
        row += 1;
    }
    for k in 0..(nl + nd) {
        ai.push(row);
        aj.push(nv + k);
        av.push(-1.0);
        b.push(0.0);
        row += 1;
    }
    for col in 0..nv {
        let tr = if col % 3 == 2 { tr_yaw } else { tr_xy };
        ai.push(row);
        aj.push(col);
        av.push(1.0);
        b.push(tr);
        row += 1;
        ai.push(row);
        aj.push(col);
        av.push(-1.0);
        b.push(tr);
        row += 1;
    }
    let n_nonneg = row;
    let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(n_nonneg)];
    for (k, (d, jd, r)) in disks.iter().enumerate() {
        // (r + τ, d + J_d Δ) ∈ SOC
        if let Some(t) = tau_of[k] {
            ai.push(row);
            aj.push(nv + t);
            av.push(-1.0);
        }
        b.push(*r);
        row += 1;
        for (axis, val) in [(0, d.x), (1, d.y)] {
            for &(col, j) in jd {
                ai.push(row);
                aj.push(col);
                av.push(-(if axis == 0 { j.x } else { j.y }));
            }
            b.push(val);
            row += 1;
        }
        cones.push(SecondOrderConeT(3));
    }
    let a_mat = CscMatrix::new_from_triplets(row, nx, ai, aj, av);
    // Loose tolerances and no iterative refinement first (the step only has to be good, its
    // merit is evaluated exactly below); Clarabel's defaults if that does not solve.
    let fast = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-6,
        tol_gap_rel: 1e-6,
        tol_feas: 1e-6,
        iterative_refinement_enable: false,
        ..DefaultSettings::default()
    };
    let careful = DefaultSettings::<f64> {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solved = None;
    let mut status = SolverStatus::Unsolved;
    for settings in [fast, careful] {
        let mut solver = DefaultSolver::new(&p_mat, &qv, &a_mat, &b, &cones, settings)
            .map_err(|e| PlacementError::Solver(format!("{e:?}")))?;
        solver.solve();
        status = solver.solution.status;
        if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            solved = Some(std::mem::take(&mut solver.solution.x));
            break;
        }
    }
    let Some(x) = solved else {
        return Err(PlacementError::Solver(format!(
            "Clarabel status {status:?}"
        )));
    };
    let step = x[..nv].to_vec();
    // Model merit at the step, evaluated exactly (not from the solver's objective, which is only
    // as accurate as its tolerances): objective model + μ Σ linearised violations.
    let mut model_merit = constant;
    for a in 0..nv {
        model_merit += q[a] * step[a];
        for b in 0..nv {
            model_merit += 0.5 * step[a] * pd[a * nv + b] * step[b];
        }
    }
    for (grad, g) in &rows {
        let lin = g + grad.iter().map(|&(c, x)| x * step[c]).sum::<f64>();
        model_merit += mu * lin.max(0.0);
    }
    for (d, jd, r) in &disks {
        let moved = *d + jd.iter().map(|&(c, j)| j * step[c]).sum::<DVec2>();
        model_merit += mu * (moved.length() - r).max(0.0);
    }
    Ok((step, model_merit))
}

/// Places the relative groups of `problem`.
pub fn try_place(
    problem: &PlanningProblem,
    opts: &PlacementOptions,
) -> Result<Placement, PlacementError> {
    let model = try_build_model(problem, opts)?;
    precheck(problem, &model, opts)?;
    // SCP is local: if it stalls infeasible from the Procrustes guess, it restarts from a
    // greedy overlap-free arrangement, then from the guess turned around the base (all
    // deterministic), and keeps the least violating result.
    let (mut v, mut viol) = (model.initial.clone(), f64::INFINITY);
    let (mut label, mut iterations) = (String::new(), 0);
    for k in 0..START_GUESSES {
        let (v2, it2) = solve_from(&model, start_guess(&model, k), opts)?;
        iterations += it2;
        let (viol2, label2) = model.max_violation(&v2);
        if viol2 < viol {
            (v, viol, label) = (v2, viol2, label2);
        }
        if viol <= opts.tolerance_m {
            break;
        }
    }
    if viol > opts.tolerance_m {
        return Err(PlacementError::Infeasible(format!(
            "no overlap-free placement within reach found after {iterations} iterations: \
             {label} is violated by {:.1} mm",
            viol * 1e3
        )));
    }
    Ok(assemble(problem, &model, v, iterations, viol))
}

/// A feasible-first initial guess: outermost moving groups, one after the other in model
/// order, each translated (and turned by a multiple of π/2) to the spot on a polar grid over
/// the reachable annulus that violates no separation, reach or table constraint against fixed
/// circles and the groups already placed, with the least travel of its members. A group with
/// no such spot keeps its least-violating spot. Deterministic.
fn greedy_guess(model: &PlacementModel) -> Vec<f64> {
    let mut v = model.initial.clone();
    let nm = model.moving.len();
    let outer_of = |i: usize| model.moving[i].chain.last().map(|c| c.0);
    let mut outers: Vec<usize> = (0..nm).filter_map(outer_of).collect();
    outers.dedup();
    let mut seen = Vec::new();
    outers.retain(|o| {
        let new = !seen.contains(o);
        seen.push(*o);
        new
    });
    let mut placed = vec![false; nm];
    // Separations that involve each moving circle: a candidate spot only checks its members'.
    let mut seps_of = vec![Vec::new(); nm];
    for (k, s) in model.separations.iter().enumerate() {
        for c in [&s.a, &s.b] {
            if let Circle::Moving(i) = *c {
                seps_of[i].push(k);
            }
        }
    }
    let step_m = 0.02;
    let r_lo = model
        .separations
        .iter()
        .filter(|s| matches!(s.b, Circle::Fixed(c) if c == model.base_m))
        .map(|s| s.distance_m)
        .fold(0.0, f64::max)
        .min(model.reach_max_m);
    for &outer in &outers {
        let members: Vec<usize> = (0..nm).filter(|&i| outer_of(i) == Some(outer)).collect();
        let local = |i: usize| members.iter().position(|&m| m == i);
        // Translating the outermost group moves every member by the same vector, so each
        // candidate spot is the members' centres at one of four turns plus a shift. The
        // constraints a spot must meet are gathered once per group: (member, other circle,
        // distance), the other circle a fixed or placed centre or another member.
        let centers = model.centers(&v);
        let mut pairs: Vec<(usize, Result<DVec2, usize>, f64)> = Vec::new();
        for (li, &i) in members.iter().enumerate() {
            for &k in &seps_of[i] {
                let s = &model.separations[k];
                let other = if s.a == Circle::Moving(i) { &s.b } else { &s.a };
                let other = match *other {
                    Circle::Fixed(p) => Ok(p),
                    Circle::Moving(j) if placed[j] => Ok(centers[j]),
                    Circle::Moving(j) => match local(j) {
                        // Each pair of members once (from the first of the two).
                        Some(lj) if lj > li => Err(lj),
                        _ => continue,
                    },
                };
                pairs.push((li, other, s.distance_m));
            }
        }
        let base_v = v.clone();
        let turned: Vec<(Vec<f64>, Vec<DVec2>, DVec2)> = (0..4)
            .map(|turn| {
                let mut w = base_v.clone();
                w[outer + 2] += turn as f64 * std::f64::consts::FRAC_PI_2;
                let cs: Vec<DVec2> = members.iter().map(|&i| model.center(i, &w)).collect();
                let mean = cs.iter().sum::<DVec2>() / members.len() as f64;
                (w, cs, mean)
            })
            .collect();
        // Every candidate spot (polar grid × four turns) in grid order, with its travel.
        let mut spots: Vec<(f64, usize, DVec2)> = Vec::new(); // (travel, turn, spot)
        let mut r = r_lo.max(step_m);
        while r <= model.reach_max_m + 1e-9 {
            let count = ((std::f64::consts::TAU * r / step_m).ceil() as usize).max(8);
            for b in 0..count {
                let bearing = std::f64::consts::TAU * b as f64 / count as f64;
                let target = model.base_m + r * DVec2::new(bearing.cos(), bearing.sin());
                for (turn, (_, cs, mean)) in turned.iter().enumerate() {
                    let shift = target - *mean;
                    let travel: f64 = members
                        .iter()
                        .zip(cs)
                        .map(|(&i, c)| (*c + shift - model.moving[i].start_m).length_squared())
                        .sum();
                    spots.push((travel, turn, target));
                }
            }
            r += step_m;
        }
        let mut moved = vec![DVec2::ZERO; members.len()];
        let mut violation_at = |turn: usize, target: DVec2, limit: f64| {
            let (_, cs, mean) = &turned[turn];
            let shift = target - *mean;
            for (m, c) in moved.iter_mut().zip(cs) {
                *m = *c + shift;
            }
            greedy_violation(model, &members, &moved, &pairs, limit)
        };
        // The feasible spot with the least travel (the first in grid order among equals): the
        // first feasible one in order of (travel, grid index), taken from a min-heap so that
        // only the spots nearer than it are ordered.
        let mut heap: std::collections::BinaryHeap<std::cmp::Reverse<ByTravel>> = spots
            .iter()
            .enumerate()
            .map(|(k, s)| std::cmp::Reverse(ByTravel(s.0, k)))
            .collect();
        let mut best: Option<(usize, DVec2)> = None;
        while let Some(std::cmp::Reverse(ByTravel(_, k))) = heap.pop() {
            let (_, turn, target) = spots[k];
            if violation_at(turn, target, 1e-9) <= 1e-9 {
                best = Some((turn, target));
                break;
            }
        }
        if best.is_none() {
            // No feasible spot: the least violating one (the first in grid order among equals).
            let mut least = f64::INFINITY;
            for &(_, turn, target) in &spots {
                let viol = violation_at(turn, target, least);
                if viol < least {
                    (least, best) = (viol, Some((turn, target)));
                }
            }
        }
        if let Some((turn, target)) = best {
            let (w, _, mean) = &turned[turn];
            v = w.clone();
            v[outer] += target.x - mean.x;
            v[outer + 1] += target.y - mean.y;
        }
        for &i in &members {
            placed[i] = true;
        }
    }
    v
}

/// A candidate spot of [`greedy_guess`] ordered by (travel, grid index).
struct ByTravel(f64, usize);

impl PartialEq for ByTravel {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}

impl Eq for ByTravel {}

impl PartialOrd for ByTravel {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for ByTravel {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

/// Largest violation of the separations in `pairs` (member, other circle: a centre or another
/// member, distance) and of the reach and table constraints of `members` at their centres
/// `moved`; it returns as soon as the violation exceeds `limit`.
fn greedy_violation(
    model: &PlacementModel,
    members: &[usize],
    moved: &[DVec2],
    pairs: &[(usize, Result<DVec2, usize>, f64)],
    limit: f64,
) -> f64 {
    let mut worst = 0.0f64;
    for (li, &i) in members.iter().enumerate() {
        let c = moved[li];
        let r = model.moving[i].radius_m;
        worst = worst.max((c - model.base_m).length() - model.reach_max_m);
        let lo = model.table_min_m + DVec2::splat(r);
        let hi = model.table_max_m - DVec2::splat(r);
        worst = worst
            .max(lo.x - c.x)
            .max(c.x - hi.x)
            .max(lo.y - c.y)
            .max(c.y - hi.y);
    }
    if worst > limit {
        return worst;
    }
    for &(li, other, dist) in pairs {
        let o = match other {
            Ok(p) => p,
            Err(lj) => moved[lj],
        };
        worst = worst.max(dist - (moved[li] - o).length());
        if worst > limit {
            return worst;
        }
    }
    worst
}

/// Number of SCP restarts around the base when the first two runs stall infeasible.
const RESTARTS: usize = 8;

/// Number of initial guesses [`try_place`] tries, in order, until one gives a feasible
/// placement (see [`start_guess`]).
pub const START_GUESSES: usize = RESTARTS + 2;

/// The `k`-th initial guess of [`try_place`]: 0 is the model's own (Procrustes fit onto the
/// start poses), 1 a greedy overlap-free arrangement (each group where it travels least without
/// overlapping what is placed), 2.. the Procrustes guess moved onto the comfort circle at
/// rotated bearings. Exported so that benchmark peers start where we do.
///
/// The Procrustes fit is infeasible whenever a group's members start on different sides of the
/// robot: the centroid of their start centres, where the fit puts the group, lies near the base
/// axis, inside the base keep-out. SCP gets out of it on small specs, but from 10 groups up it
/// mostly stalls tens of millimetres infeasible; SCP gives such a start up as soon
/// as its violation stops falling ([`PLATEAU_STEPS`]). The greedy arrangement, which would
/// avoid that, is second: as the first start it changes placements on which the motion
/// planner then finds no grasp (one of the 100 random specs of tests/random_specs.rs).
pub fn start_guess(model: &PlacementModel, k: usize) -> Vec<f64> {
    match k {
        0 => model.initial.clone(),
        1 => greedy_guess(model),
        _ => restart_guess(model, k - 1),
    }
}

/// The initial guess with each outermost moving group translated so that its members' mean
/// lies on the comfort circle, at its bearing turned by `k` × 1.3 rad (rings 0.1 m inside and
/// outside the comfort circle alternate from the fifth restart on).
fn restart_guess(model: &PlacementModel, k: usize) -> Vec<f64> {
    let mut v = model.initial.clone();
    let mut done = Vec::new();
    for m in &model.moving {
        let Some(&(outer, _)) = m.chain.last() else {
            continue;
        };
        if done.contains(&outer) {
            continue;
        }
        done.push(outer);
        let members: Vec<usize> = (0..model.moving.len())
            .filter(|&i| model.moving[i].chain.last().map(|c| c.0) == Some(outer))
            .collect();
        let mean =
            members.iter().map(|&i| model.center(i, &v)).sum::<DVec2>() / members.len() as f64;
        let rel = mean - model.base_m;
        let bearing = rel.y.atan2(rel.x) + 1.3 * k as f64;
        let ring = match k {
            0..=4 => 0.0,
            _ if k % 2 == 1 => -0.1,
            _ => 0.1,
        };
        let target = model.base_m
            + (model.comfort_radius_m + ring) * DVec2::new(bearing.cos(), bearing.sin());
        v[outer] += target.x - mean.x;
        v[outer + 1] += target.y - mean.y;
    }
    v
}

/// Quick necessary conditions with clear reasons.
fn precheck(
    problem: &PlanningProblem,
    model: &PlacementModel,
    opts: &PlacementOptions,
) -> Result<(), PlacementError> {
    let reach_area =
        std::f64::consts::PI * (opts.reach_max_m.powi(2) - opts.base_keepout_m.powi(2));
    let need: f64 = model
        .moving
        .iter()
        .map(|m| std::f64::consts::PI * m.radius_m.powi(2))
        .sum();
    if need > reach_area {
        return Err(PlacementError::Infeasible(format!(
            "the moving objects' footprints cover {need:.3} m², more than the {reach_area:.3} m² within reach"
        )));
    }
    for m in &model.moving {
        if 2.0 * m.radius_m > (model.table_max_m - model.table_min_m).min_element() {
            return Err(PlacementError::Infeasible(format!(
                "object {:?} is wider than the table",
                problem.objects[m.object].name
            )));
        }
    }
    // Members of one rigid set farther apart than the reach diameter cannot all be in reach.
    for (i, a) in model.moving.iter().enumerate() {
        for b in model.moving.iter().skip(i + 1) {
            if a.chain == b.chain && (a.authored_m - b.authored_m).length() > 2.0 * opts.reach_max_m
            {
                return Err(PlacementError::Infeasible(format!(
                    "objects {:?} and {:?} are {:.2} m apart in their group, more than the reach diameter",
                    problem.objects[a.object].name,
                    problem.objects[b.object].name,
                    (a.authored_m - b.authored_m).length()
                )));
            }
        }
    }
    Ok(())
}

fn assemble(
    problem: &PlanningProblem,
    model: &PlacementModel,
    v: Vec<f64>,
    iterations: usize,
    viol: f64,
) -> Placement {
    // The index and derived data are rebuilt (cheap) to map variables back to poses.
    let Ok(ix) = problem.try_index() else {
        return Placement {
            groups: vec![],
            object_poses: vec![],
            iterations,
            objective: model.objective(&v),
            max_violation_m: viol,
            variables: v,
        };
    };
    let d = derive(problem, &ix);
    let object_poses: Vec<Pose> = problem
        .objects
        .iter()
        .enumerate()
        .map(|(o, obj)| {
            if ix.owner[o].is_none() {
                return obj.start_pose;
            }
            let ch = &d.chain[o];
            if ch.is_empty() {
                // No relative ancestor: the authored pose, exactly.
                return obj.authored_pose;
            }
            let a = obj.authored_pose.translation;
            let xy = apply_chain(ch, &v, a.truncate());
            let yaw: f64 = ch.iter().map(|&(k, _)| v[k + 2]).sum();
            Pose::new(
                DVec3::new(xy.x, xy.y, a.z + d.dz[o]),
                (DQuat::from_rotation_z(yaw) * obj.authored_pose.rotation).normalize(),
            )
        })
        .collect();
    let object_poses = rest_nested_groups(problem, &ix, object_poses);
    let mut world = vec![Pose::IDENTITY; problem.groups.len()];
    let mut groups = Vec::with_capacity(problem.groups.len());
    for &g in &ix.topological {
        let ch: Vec<(usize, DVec2)> = ix
            .chain(g)
            .iter()
            .rev()
            .filter_map(|&h| d.group_var[h].map(|k| (k, d.pivot[h])))
            .collect();
        let objs = ix.subtree_objects(g);
        let zb = objs
            .iter()
            .map(|&o| footprint(&problem.objects[o].parts, &object_poses[o]).z_min_m)
            .fold(f64::INFINITY, f64::min);
        let zb = if zb.is_finite() { zb } else { 0.0 };
        let xy = apply_chain(&ch, &v, d.pivot[g]);
        let yaw: f64 = ch.iter().map(|&(k, _)| v[k + 2]).sum();
        world[g] = Pose::from_xyz_yaw(DVec3::new(xy.x, xy.y, zb), yaw);
    }
    for g in 0..problem.groups.len() {
        let pose = match ix.parent[g] {
            Some(pg) => world[pg].inverse().mul_pose(&world[g]),
            None => world[g],
        };
        groups.push(GroupPlacement {
            group: problem.groups[g].id.clone(),
            mode: problem.groups[g].mode,
            pose,
            world_pose: world[g],
        });
    }
    Placement {
        groups,
        object_poses,
        iterations,
        objective: model.objective(&v),
        max_violation_m: viol,
        variables: v,
    }
}

/// Gravity for nested relative groups: after their planar placement, each nested relative group
/// (parents first) is moved vertically so that it rests on what is under it, so it neither
/// floats above nor sinks into its support. Its support is the table (z = 0) and every object
/// outside its subtree whose circle overlaps one of its members' circles and whose centre lies
/// lower than that member's; the group moves by the smallest gap between a member's bottom and
/// a support's top (negative: it is lifted out of an interpenetration). Root relative groups
/// already rest on the table, absolute groups keep their authored pose in relation to their
/// parent (and move with it).
fn rest_nested_groups(
    problem: &PlanningProblem,
    ix: &ProblemIndex,
    mut poses: Vec<Pose>,
) -> Vec<Pose> {
    for &g in &ix.topological {
        if ix.parent[g].is_none() || problem.groups[g].mode != GroupMode::Relative {
            continue;
        }
        let subtree = ix.subtree_objects(g);
        if subtree.is_empty() {
            continue;
        }
        let fp: Vec<Footprint> = problem
            .objects
            .iter()
            .zip(&poses)
            .map(|(o, p)| footprint(&o.parts, p))
            .collect();
        let mut gap = f64::INFINITY;
        for &m in &subtree {
            let fm = &fp[m];
            let mid_m = (fm.z_min_m + fm.z_max_m) / 2.0;
            gap = gap.min(fm.z_min_m);
            for (s, fs) in fp.iter().enumerate() {
                if subtree.contains(&s) {
                    continue;
                }
                let overlap =
                    (fm.center_m - fs.center_m).length() < fm.radius_m + fs.radius_m - 1e-3;
                if overlap && (fs.z_min_m + fs.z_max_m) / 2.0 < mid_m {
                    gap = gap.min(fm.z_min_m - fs.z_max_m);
                }
            }
        }
        if gap.is_finite() && gap.abs() > 1e-12 {
            for &o in &subtree {
                poses[o].translation.z -= gap;
            }
        }
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::placement_bench_problem;

    #[test]
    fn trust_region_grows_on_good_steps_at_its_edge_and_follows_steps_inside_it() {
        // A good step that used half the region or more in x/y or in yaw doubles it, capped.
        assert_eq!(next_trust_region(0.05, 0.2, 0.9, 0.03, 0.0), (0.1, 0.4));
        assert_eq!(next_trust_region(0.05, 0.2, 0.9, 0.0, 0.1), (0.1, 0.4));
        assert_eq!(next_trust_region(0.2, 0.8, 0.9, 0.2, 0.0), TRUST_MAX);
        // A step inside the region: it follows the motion (4×), never grows, not below the floor.
        assert_eq!(next_trust_region(0.2, 0.8, 0.9, 0.01, 0.02), (0.04, 0.08));
        assert_eq!(
            next_trust_region(0.2, 0.8, 0.5, 1e-6, 1e-6),
            TRUST_FOLLOW_MIN
        );
        assert_eq!(
            next_trust_region(0.005, 0.02, 0.5, 1e-6, 1e-6),
            (0.005, 0.02)
        );
        // A step that reached the edge with a mediocre ratio does not grow it.
        assert_eq!(next_trust_region(0.05, 0.2, 0.5, 0.05, 0.2), (0.05, 0.2));
    }

    #[test]
    fn the_greedy_start_is_overlap_free_and_deterministic() {
        let opts = PlacementOptions::default();
        for (groups, seed) in [(5, 0), (5, 1), (10, 2), (15, 1)] {
            let model =
                try_build_model(&placement_bench_problem(groups, seed), &opts).expect("model");
            assert_eq!(start_guess(&model, 0), model.initial);
            let greedy = start_guess(&model, 1);
            let (viol, label) = model.max_violation(&greedy);
            assert!(
                viol <= 1e-9,
                "g{groups}-s{seed}: {label} violated by {viol} m"
            );
            assert_eq!(greedy, start_guess(&model, 1), "deterministic");
        }
    }

    #[test]
    fn a_start_is_given_up_when_a_large_violation_stops_falling() {
        // Falling by 1 % or more over the last two accepted steps: go on.
        assert!(!hopeless_plateau(&[0.2, 0.1, 0.06]));
        assert!(!hopeless_plateau(&[0.0600, 0.0595, 0.0590]));
        // Below 1 % over two steps at ≥ 10 mm: give up.
        assert!(hopeless_plateau(&[0.2, 0.05955, 0.05955, 0.05955]));
        assert!(hopeless_plateau(&[0.0600, 0.0599, 0.0598]));
        // Small violations are left to the penalty; too few steps say nothing.
        assert!(!hopeless_plateau(&[0.005, 0.005, 0.005]));
        assert!(!hopeless_plateau(&[0.05, 0.05]));
    }

    #[test]
    fn the_procrustes_fit_puts_scattered_groups_into_the_base_keep_out() {
        // Why the Procrustes fit is not the first start: on the benchmark instances it is
        // infeasible, most often against the robot base.
        let opts = PlacementOptions::default();
        let model = try_build_model(&placement_bench_problem(10, 0), &opts).expect("model");
        let (viol, label) = model.max_violation(&model.initial);
        assert!(viol > 0.1, "{label}: {viol}");
        assert!(label.contains("robot base"), "{label}");
    }

    #[test]
    fn parts_moving_rigidly_with_their_support_get_no_containment() {
        // Even seeds carry the plate (relative) with the absolute pegs a, b and the relative
        // peg c on it: a and b turn with the plate, only c can leave it.
        let opts = PlacementOptions::default();
        let model = try_build_model(&placement_bench_problem(5, 0), &opts).expect("model");
        let labels: Vec<&str> = model
            .containments
            .iter()
            .map(|c| c.label.as_str())
            .collect();
        assert_eq!(labels, vec!["\"peg_c\" on its support \"plate\""]);
        for c in &model.containments {
            if let Circle::Moving(j) = c.support {
                assert_ne!(model.moving[c.object].chain, model.moving[j].chain);
            }
        }
    }

    #[test]
    fn bench_instances_of_five_groups_reach_drakes_objective() {
        // Drake's (SNOPT's) objective on the same instances from the same starts
        // (docs/benchmarks.md): ours within 1 %, every constraint within 1 mm.
        let opts = PlacementOptions::default();
        for (seed, drake) in [(0, 1.47896), (1, 1.15953), (2, 0.92869)] {
            let p = try_place(&placement_bench_problem(5, seed), &opts).expect("placed");
            assert!(
                p.max_violation_m <= opts.tolerance_m,
                "{}",
                p.max_violation_m
            );
            assert!(
                p.objective <= 1.01 * drake,
                "seed {seed}: {} vs {drake}",
                p.objective
            );
        }
    }
}
