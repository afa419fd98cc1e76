//! The starts SCP is run from: the model's Procrustes guess, a greedy overlap-free
//! arrangement, and the guess moved around the base.

use glam::DVec2;

use super::model::{bounding_circle_of, Body, PlacementModel};
use crate::outline::signed_distance;

/// The other side of a pair a candidate spot of [`greedy_guess`] must keep apart: a fixed or
/// already placed outline with its bounding circle, or another member's body (member index,
/// zone or not) that moves along.
enum Other {
    Placed(Vec<DVec2>, (DVec2, f64)),
    Member(usize, bool),
}

/// A pair of [`greedy_guess`]: member index, whether its zone (else its outline), the other
/// side, the gap.
type Pair = (usize, bool, Other, f64);

/// The members' bodies at one of the four turns: (outline, its bounding circle) and (zone,
/// its bounding circle) per member.
type TurnedBodies = Vec<[(Vec<DVec2>, (DVec2, f64)); 2]>;

/// A feasible-first initial guess: outermost moving groups, one after the other in model
/// order, each translated (and turned by a multiple of π/2) to the spot on a polar grid over
/// the reachable annulus that violates no separation, reach or table constraint against fixed
/// outlines and the groups already placed, with the least travel of its members. A group with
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
    // Separations that involve each moving object: a candidate spot only checks its members'.
    let mut seps_of = vec![Vec::new(); nm];
    for (k, s) in model.separations.iter().enumerate() {
        for b in [&s.a, &s.b] {
            if let Body::Outline(i) | Body::Zone(i) = *b {
                if !seps_of[i].contains(&k) {
                    seps_of[i].push(k);
                }
            }
        }
    }
    let step_m = 0.02;
    let r_lo = model.base_keepout_m.min(model.reach_max_m);
    for &outer in &outers {
        let members: Vec<usize> = (0..nm).filter(|&i| outer_of(i) == Some(outer)).collect();
        let local = |i: usize| members.iter().position(|&m| m == i);
        // Translating the outermost group moves every member by the same vector, so each
        // candidate spot is the members' bodies at one of four turns plus a shift. The
        // constraints a spot must meet are gathered once per group.
        let motions = model.motions(&v);
        let centers = model.centers(&v);
        let mut pairs: Vec<Pair> = Vec::new();
        for (li, &i) in members.iter().enumerate() {
            for &k in &seps_of[i] {
                let s = &model.separations[k];
                let (mine, other) = match (&s.a, &s.b) {
                    (Body::Outline(x) | Body::Zone(x), b) if *x == i => (&s.a, b),
                    (a, _) => (&s.b, a),
                };
                let zone = matches!(mine, Body::Zone(_));
                let other = match other {
                    Body::Fixed(p) => Other::Placed(p.clone(), bounding_circle_of(p)),
                    Body::Outline(j) | Body::Zone(j) if placed[*j] => {
                        let poly = model.body_at(other, &motions);
                        let bc = model.bounding_circle(other, &centers, &motions);
                        Other::Placed(poly, bc)
                    }
                    Body::Outline(j) | Body::Zone(j) => match local(*j) {
                        // Each pair of members once (from the first of the two).
                        Some(lj) if lj > li => Other::Member(lj, matches!(other, Body::Zone(_))),
                        _ => continue,
                    },
                };
                pairs.push((li, zone, other, s.gap_m));
            }
        }
        let base_v = v.clone();
        let turned: Vec<(Vec<f64>, Vec<DVec2>, DVec2, TurnedBodies)> = (0..4)
            .map(|turn| {
                let mut w = base_v.clone();
                w[outer + 2] += turn as f64 * std::f64::consts::FRAC_PI_2;
                let cs: Vec<DVec2> = members.iter().map(|&i| model.center(i, &w)).collect();
                let mean = cs.iter().sum::<DVec2>() / members.len() as f64;
                let (ms, ws) = (model.motions(&w), model.centers(&w));
                let bodies = members
                    .iter()
                    .map(|&i| {
                        [Body::Outline(i), Body::Zone(i)].map(|b| {
                            (model.body_at(&b, &ms), model.bounding_circle(&b, &ws, &ms))
                        })
                    })
                    .collect();
                (w, cs, mean, bodies)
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
                for (turn, (_, cs, mean, _)) in turned.iter().enumerate() {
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
        let violation_at = |turn: usize, target: DVec2, limit: f64| {
            let (_, cs, mean, bodies) = &turned[turn];
            let shift = target - *mean;
            greedy_violation(model, &members, cs, bodies, shift, &pairs, limit)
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
            let (w, _, mean, _) = &turned[turn];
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

/// Largest violation of the separations in `pairs` and of the reach and table constraints of
/// `members` (reference centres `cs`, bodies `bodies`) moved by `shift`; it returns as soon as
/// the violation exceeds `limit`.
fn greedy_violation(
    model: &PlacementModel,
    members: &[usize],
    cs: &[DVec2],
    bodies: &TurnedBodies,
    shift: DVec2,
    pairs: &[Pair],
    limit: f64,
) -> f64 {
    let mut worst = 0.0f64;
    for (li, &i) in members.iter().enumerate() {
        let c = cs[li] + shift;
        worst = worst.max((c - model.base_m).length() - model.moving[i].reach_max_m);
        for p in &bodies[li][0].0 {
            let q = *p + shift;
            worst = worst
                .max(model.table_min_m.x - q.x)
                .max(q.x - model.table_max_m.x)
                .max(model.table_min_m.y - q.y)
                .max(q.y - model.table_max_m.y);
        }
    }
    if worst > limit {
        return worst;
    }
    for (li, zone, other, gap) in pairs {
        let (poly, (ca, ra)) = &bodies[*li][usize::from(*zone)];
        let g = match other {
            // Two members move together: their distance does not depend on the shift.
            Other::Member(lj, z) => {
                let (pb, (cb, rb)) = &bodies[*lj][usize::from(*z)];
                if (*ca - *cb).length() - ra - rb >= *gap {
                    continue;
                }
                gap - signed_distance(poly, pb).distance_m
            }
            Other::Placed(pb, (cb, rb)) => {
                if (*ca + shift - *cb).length() - ra - rb >= *gap {
                    continue;
                }
                let moved: Vec<DVec2> = poly.iter().map(|p| *p + shift).collect();
                gap - signed_distance(&moved, pb).distance_m
            }
        };
        worst = worst.max(g);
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
