//! Precedence and the order it allows. Visits are groups with direct members; a group and one
//! of its descendants share a visit where the gripper's clearance demands an object of the
//! ancestor before an object of the descendant (every way of releasing it would touch the
//! other: a gear that must lie on the table before a tall shaft beside or through it is stood
//! up), so their objects interleave, and the dropped child-before-parent edge is reported.
//! Visits are ordered by a precedence-aware tour from the home TCP; the objects of a visit by
//! support, insertion and gripper-clearance edges and joint-space distance.

use glam::DVec3;
use tandem_robot::plan::Precedence;
use tandem_robot::problem::{PlanningProblem, ProblemIndex};

use super::context::Context;
use super::grasps::Grasps;
use super::PlanError;
use crate::footprint::Footprint;
use crate::motion::ConfigCheck;
use crate::order::{try_order_within_group, try_tsp_order, PickPlace};

/// Object `a` rests on object `b` (footprints).
pub fn rests_on(a: &Footprint, b: &Footprint, tol_m: f64) -> bool {
    (a.z_min_m - b.z_max_m).abs() <= tol_m
        && a.z_min_m > b.z_min_m + tol_m
        && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
}

/// The objects that object `o` (footprints `fps`) rests on or reaches into: their circles
/// overlap, their centres lie lower and their vertical extents overlap or touch within
/// `tol_m`. The fingers may come as close to them as to the table, and a carried part set down
/// on them or lifted off them may touch them.
pub fn surfaces_of(fps: &[Footprint], o: usize, tol_m: f64) -> Vec<usize> {
    let a = &fps[o];
    (0..fps.len())
        .filter(|&s| {
            let b = &fps[s];
            s != o
                && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
                && b.z_min_m + b.z_max_m < a.z_min_m + a.z_max_m
                && b.z_max_m >= a.z_min_m - tol_m
                && b.z_min_m <= a.z_max_m + tol_m
        })
        .collect()
}

/// True if `to` is reachable from `from` over "a before b" edges among `n` nodes.
fn local_reaches(edges: &[(usize, usize)], n: usize, from: usize, to: usize) -> bool {
    let mut adj = vec![Vec::new(); n];
    for &(a, b) in edges {
        adj[a].push(b);
    }
    reaches(&adj, from, to)
}

fn reaches(adj: &[Vec<usize>], from: usize, to: usize) -> bool {
    let mut seen = vec![false; adj.len()];
    let mut stack = vec![from];
    while let Some(x) = stack.pop() {
        if x == to {
            return true;
        }
        if !std::mem::replace(&mut seen[x], true) {
            stack.extend(&adj[x]);
        }
    }
    false
}

/// The visits, the edges between objects and visits, and the order of the handled objects.
pub(super) struct Sequence {
    /// Groups of each visit.
    visits: Vec<Vec<usize>>,
    /// Handled objects of each visit.
    members: Vec<Vec<usize>>,
    /// (support, supported, reason) edges between handled objects.
    support: Vec<(usize, usize, &'static str)>,
    /// (before, after) edges between visits.
    group_edges: Vec<(usize, usize)>,
    /// Hierarchy edges dropped.
    pub dropped: Vec<Precedence>,
    /// Visits in visiting order.
    tour: Vec<usize>,
    /// (object, candidate) in handling order.
    pub order: Vec<(usize, usize)>,
    /// (before, after) insertion edges between objects of a visit.
    insertion: Vec<(usize, usize)>,
    /// (before, after) gripper-clearance edges between objects of a visit.
    clearance: Vec<(usize, usize)>,
}

/// The visits of `grouped` and the order of the objects (see the module documentation).
pub(super) fn try_sequence(
    cx: &Context<'_>,
    ix: &ProblemIndex,
    grouped: &[usize],
    grasps: &Grasps,
) -> Result<Sequence, PlanError> {
    let (visit_id, merged_edges) = merge_visits(cx, ix, grouped, grasps);
    let ngroups = cx.problem.groups.len();
    let has_handled = |g: usize| ix.members[g].iter().any(|o| grouped.contains(o));
    let mut ids: Vec<usize> = (0..ngroups)
        .filter(|&g| has_handled(g))
        .map(|g| visit_id[g])
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let visits: Vec<Vec<usize>> = ids
        .iter()
        .map(|&v| {
            (0..ngroups)
                .filter(|&g| visit_id[g] == v && has_handled(g))
                .collect()
        })
        .collect();
    let members: Vec<Vec<usize>> = visits
        .iter()
        .map(|gs| {
            gs.iter()
                .flat_map(|&g| ix.members[g].iter().copied())
                .filter(|o| grouped.contains(o))
                .collect()
        })
        .collect();
    let mut support: Vec<(usize, usize, &'static str)> = Vec::new();
    for &a in grouped {
        for &b in grouped {
            if a != b && rests_on(&cx.fin_fp[a], &cx.fin_fp[b], cx.opts.contact_tolerance_m) {
                support.push((b, a, "support"));
            }
        }
    }
    let (group_edges, dropped) = visit_edges(cx.problem, ix, &visits, &support, &merged_edges);

    // Group order over centroids of final positions, from the home TCP.
    let centroids: Vec<DVec3> = members
        .iter()
        .map(|mem| {
            mem.iter().map(|&o| cx.finals[o].translation).sum::<DVec3>() / mem.len().max(1) as f64
        })
        .collect();
    let home_tcp = cx.coll.tcp_world(&cx.home).translation;
    let tour = try_tsp_order(home_tcp, &centroids, &group_edges)?.order;

    // Object order per visit.
    let mut seq = Sequence {
        visits,
        members,
        support,
        group_edges,
        dropped,
        tour,
        order: Vec::new(),
        insertion: Vec::new(),
        clearance: Vec::new(),
    };
    let mut cur = cx.home;
    for k in 0..seq.tour.len() {
        let mem = seq.members[seq.tour[k]].clone();
        seq.order_visit(cx, grasps, &mem, &cur)?;
        if let Some(&(o, c)) = seq.order.last() {
            cur = grasps.cands[o][c].place;
        }
    }
    Ok(seq)
}

/// Visit per group, merging a group with a descendant where the gripper's clearance demands
/// it; returns the visit ids and the merged (descendant, ancestor) pairs.
fn merge_visits(
    cx: &Context<'_>,
    ix: &ProblemIndex,
    grouped: &[usize],
    grasps: &Grasps,
) -> (Vec<usize>, Vec<(usize, usize)>) {
    let cands = &grasps.cands;
    // Every release of `a` touches `b` at its final pose.
    let hard_clearance = |a: usize, b: usize| -> bool {
        let only_b = cx.only_object(b, &cx.surfaces_of(a));
        let only_b = cx.coll.check(&only_b, None);
        !cands[a].is_empty() && cands[a].iter().all(|pp| !only_b.free(&pp.place))
    };
    let mut visit_id: Vec<usize> = (0..cx.problem.groups.len()).collect();
    let mut merged_edges = Vec::new();
    for &a in grouped {
        for &b in grouped {
            let (Some(ga), Some(gb)) = (ix.owner[a], ix.owner[b]) else {
                continue;
            };
            if ga == gb || !ix.chain(gb).contains(&ga) || !hard_clearance(a, b) {
                continue;
            }
            let (va, vb) = (visit_id[ga], visit_id[gb]);
            if va != vb {
                for v in visit_id.iter_mut() {
                    if *v == vb {
                        *v = va;
                    }
                }
                merged_edges.push((gb, ga));
            }
        }
    }
    (visit_id, merged_edges)
}

/// The (before, after) edges between visits: support edges, then child before parent where
/// no support edge demands the opposite (those are returned as dropped, with the merged ones).
fn visit_edges(
    problem: &PlanningProblem,
    ix: &ProblemIndex,
    visits: &[Vec<usize>],
    support: &[(usize, usize, &'static str)],
    merged_edges: &[(usize, usize)],
) -> (Vec<(usize, usize)>, Vec<Precedence>) {
    let visit_of = |g: usize| visits.iter().position(|v| v.contains(&g));
    let mut adj = vec![Vec::new(); visits.len()];
    let mut group_edges = Vec::new();
    for &(b, a, _) in support {
        let (Some(gb), Some(ga)) = (
            ix.owner[b].and_then(visit_of),
            ix.owner[a].and_then(visit_of),
        ) else {
            continue;
        };
        if gb != ga && !adj[gb].contains(&ga) {
            adj[gb].push(ga);
            group_edges.push((gb, ga));
        }
    }
    let edge = |c: usize, p: usize| Precedence {
        before: problem.groups[c].id.clone(),
        after: problem.groups[p].id.clone(),
        reason: "child_before_parent".into(),
    };
    let mut dropped: Vec<Precedence> = merged_edges.iter().map(|&(c, p)| edge(c, p)).collect();
    for (vi, &g) in visits
        .iter()
        .enumerate()
        .flat_map(|(vi, gs)| gs.iter().map(move |g| (vi, g)))
    {
        let mut anc = ix.parent[g];
        while let Some(h) = anc {
            if let Some(vh) = visit_of(h).filter(|&vh| vh != vi) {
                if reaches(&adj, vh, vi) {
                    dropped.push(edge(g, h));
                } else if !adj[vi].contains(&vh) {
                    adj[vi].push(vh);
                    group_edges.push((vi, vh));
                }
            }
            anc = ix.parent[h];
        }
    }
    (group_edges, dropped)
}

impl Sequence {
    /// Orders the objects `mem` of one visit from configuration `cur`, adding its insertion
    /// and clearance edges.
    fn order_visit(
        &mut self,
        cx: &Context<'_>,
        grasps: &Grasps,
        mem: &[usize],
        cur: &tandem_robot::Joints,
    ) -> Result<(), PlanError> {
        let cands = &grasps.cands;
        let local: Vec<Vec<PickPlace>> = mem.iter().map(|&o| cands[o].clone()).collect();
        let mut before: Vec<(usize, usize)> = self
            .support
            .iter()
            .filter_map(|&(b, a, _)| {
                Some((
                    mem.iter().position(|&x| x == b)?,
                    mem.iter().position(|&x| x == a)?,
                ))
            })
            .collect();
        // Insertion precedence: a part that another reaches into at its final pose (a plate a
        // screw goes through, a gear a shaft goes through) goes first, where that keeps the
        // order acyclic.
        for (la, &a) in mem.iter().enumerate() {
            for s in cx.surfaces_of(a) {
                if let Some(ls) = mem.iter().position(|&x| x == s) {
                    if !before.contains(&(ls, la)) && !local_reaches(&before, mem.len(), la, ls) {
                        before.push((ls, la));
                        self.insertion.push((s, a));
                    }
                }
            }
        }
        // Clearance precedence: where releasing member a in some of its ways makes the robot
        // touch member b at b's final pose (a short part beside a taller one: the gripper
        // cannot come down beside it), a goes first. Pairs where a larger share of a's ways is
        // blocked come first (a fully blocked member cannot be released at all once the other
        // stands there); an edge is added only where it keeps the order acyclic.
        let mut blocking = blocked_releases(cx, grasps, mem);
        blocking.sort_by(|x, y| {
            let share =
                |t: &(usize, usize, usize)| t.0 as f64 / cands[mem[t.1]].len().max(1) as f64;
            share(y)
                .total_cmp(&share(x))
                .then(y.0.cmp(&x.0))
                .then(x.1.cmp(&y.1))
                .then(x.2.cmp(&y.2))
        });
        for &(_, la, lb) in &blocking {
            if !local_reaches(&before, mem.len(), lb, la) {
                before.push((la, lb));
                self.clearance.push((mem[la], mem[lb]));
            }
        }
        let seq = try_order_within_group(cur, &local, &before, &cx.opts.wrap_joints)?;
        for (k, &li) in seq.order.iter().enumerate() {
            self.order.push((mem[li], seq.choice[k]));
        }
        Ok(())
    }

    /// Object-level precedence edges that were enforced, by name: support, insertion, gripper
    /// clearance, then every object of a visit before every object of a later one.
    pub fn precedence(&self, cx: &Context<'_>) -> Vec<Precedence> {
        let edge = |b: usize, a: usize, reason: &str| Precedence {
            before: cx.name(b),
            after: cx.name(a),
            reason: reason.into(),
        };
        let mut precedence: Vec<Precedence> = self
            .support
            .iter()
            .map(|&(b, a, r)| edge(b, a, r))
            .collect();
        precedence.extend(self.insertion.iter().map(|&(b, a)| edge(b, a, "insertion")));
        precedence.extend(
            self.clearance
                .iter()
                .map(|&(b, a)| edge(b, a, "gripper_clearance")),
        );
        for &(gb, ga) in &self.group_edges {
            for &b in &self.members[gb] {
                for &a in &self.members[ga] {
                    precedence.push(edge(b, a, "group"));
                }
            }
        }
        precedence
    }

    /// Group ids in visiting order, a shared visit's joined by `+`.
    pub fn group_order(&self, problem: &PlanningProblem) -> Vec<String> {
        self.tour
            .iter()
            .map(|&vi| {
                self.visits[vi]
                    .iter()
                    .map(|&g| problem.groups[g].id.as_str())
                    .collect::<Vec<_>>()
                    .join("+")
            })
            .collect()
    }
}

/// (blocked ways, la, lb) for each pair of members of a visit where some releases of member
/// `la` touch member `lb` at its final pose.
fn blocked_releases(
    cx: &Context<'_>,
    grasps: &Grasps,
    mem: &[usize],
) -> Vec<(usize, usize, usize)> {
    let mut blocking = Vec::new();
    for (la, &a) in mem.iter().enumerate() {
        for (lb, &b) in mem.iter().enumerate() {
            if a == b {
                continue;
            }
            let only_b = cx.coll.check(&cx.only_object(b, &cx.surfaces_of(a)), None);
            let blocked = grasps.cands[a]
                .iter()
                .filter(|pp| !only_b.free(&pp.place))
                .count();
            if blocked > 0 {
                blocking.push((blocked, la, lb));
            }
        }
    }
    blocking
}
