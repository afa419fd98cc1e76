//! The placement as a nonlinear program: moving circles that follow chains of planar group
//! motions, separations, containments, reach and table bounds, and the Procrustes initial
//! guess.

use glam::DVec2;
use serde::{Deserialize, Serialize};
use tandem_robot::problem::{GroupMode, PlanningProblem, ProblemIndex};

use super::{PlacementError, PlacementOptions, SUPPORT_TOLERANCE_M};
use crate::footprint::{footprint, Footprint};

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
    pub(super) fn center_jac(&self, i: usize, v: &[f64]) -> (DVec2, Vec<(usize, DVec2)>) {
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
    pub(super) fn centers(&self, v: &[f64]) -> Vec<DVec2> {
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

    pub(super) fn merit(&self, v: &[f64], mu: f64) -> f64 {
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

/// A fixed circle of the separations: centre, radius, vertical range, what it stands for
/// (see [`separations`]) and a label.
type Fixed = (DVec2, f64, (f64, f64), Option<usize>, String);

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
    let (contacts, supports) = ancestor_contacts(&ix, &d, n);
    let containments = containments(p, &d, &moving, &moving_of, &supports);
    let fixed = fixed_circles(p, &ix, &d, &moving_of, opts);
    let seps = separations(p, &ix, &d, &moving, &fixed, &contacts, base, opts);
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

/// Fixed circles: objects with no relative ancestor (final = authored), ungrouped at start,
/// obstacles, start footprints of other objects. The fourth entry is `usize::MAX − o` for a
/// fixed object `o`, `o` for the start footprint of `o`, `None` otherwise.
fn fixed_circles(
    p: &PlanningProblem,
    ix: &ProblemIndex,
    d: &Derived,
    moving_of: &[Option<usize>],
    opts: &PlacementOptions,
) -> Vec<Fixed> {
    let name = |o: usize| p.objects[o].name.clone();
    let n = p.objects.len();
    let mut fixed: Vec<Fixed> = Vec::new();
    for o in 0..n {
        if moving_of[o].is_some() {
            continue;
        }
        if ix.owner[o].is_some() {
            fixed.push((
                d.authored[o].center_m,
                d.authored[o].radius_m,
                d.z_range(o),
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
    fixed
}

/// The separations of each moving circle: from the base keep-out, from the fixed circles and
/// from the moving circles after it whose vertical ranges meet its own.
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
    let mut seps = Vec::new();
    for (i, m) in moving.iter().enumerate() {
        let o = m.object;
        seps.push(Separation {
            a: Circle::Moving(i),
            b: Circle::Fixed(base),
            distance_m: m.radius_m + opts.base_keepout_m,
            label: format!("{:?} vs the robot base", name(o)),
        });
        for (c, r, z, skip, label) in fixed {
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
