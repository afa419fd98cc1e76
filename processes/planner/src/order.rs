//! Order of operations: precedence graph, a precedence-respecting TSP over group centroids
//! (exact Held–Karp up to [`EXACT_TSP_MAX`] groups, nearest neighbour + 2-opt/or-opt beyond),
//! and the object order inside a group that minimises joint-space travel over IK solutions.

#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays read more clearly here

use glam::DVec3;

use tandem_robot::kinematics::wrap_pi;
use tandem_robot::{Joints, DOF};

/// Largest number of visits solved exactly by dynamic programming.
pub const EXACT_TSP_MAX: usize = 12;

/// Largest number of objects in a group ordered exactly by dynamic programming.
pub const EXACT_GROUP_MAX: usize = 6;

/// Why no order exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrderError {
    /// The precedence relation has a cycle.
    #[error("precedence constraints form a cycle through visit {0}")]
    Cycle(usize),
    /// An edge names a visit that does not exist.
    #[error("precedence edge names visit {0}, but there are only {1}")]
    BadEdge(usize, usize),
    /// An object has no usable (pick, place) configuration.
    #[error("object {0} has no collision-free IK solution for its pick or its place")]
    NoCandidates(usize),
}

/// A visit order and its travel cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Tour {
    /// Visit indices in order.
    pub order: Vec<usize>,
    /// Path length from the start through all visits (metres).
    pub length_m: f64,
    /// True if solved to optimality.
    pub exact: bool,
}

fn pred_masks(n: usize, before: &[(usize, usize)]) -> Result<Vec<Vec<usize>>, OrderError> {
    let mut preds = vec![Vec::new(); n];
    for &(a, b) in before {
        if a >= n || b >= n {
            return Err(OrderError::BadEdge(a.max(b), n));
        }
        if a != b && !preds[b].contains(&a) {
            preds[b].push(a);
        }
    }
    // Cycle check by Kahn's algorithm.
    let mut indeg: Vec<usize> = preds.iter().map(Vec::len).collect();
    let mut ready: Vec<usize> = (0..n).filter(|&i| indeg[i] == 0).collect();
    let mut seen = 0;
    while let Some(i) = ready.pop() {
        seen += 1;
        for j in 0..n {
            if preds[j].contains(&i) {
                indeg[j] -= 1;
                if indeg[j] == 0 {
                    ready.push(j);
                }
            }
        }
    }
    if seen != n {
        let bad = (0..n).find(|&i| indeg[i] > 0).unwrap_or(0);
        return Err(OrderError::Cycle(bad));
    }
    Ok(preds)
}

/// True if `order` is a permutation that respects every `(a, b)` = "a before b".
pub fn respects(order: &[usize], before: &[(usize, usize)]) -> bool {
    let mut pos = vec![usize::MAX; order.len()];
    for (i, &v) in order.iter().enumerate() {
        if v >= pos.len() || pos[v] != usize::MAX {
            return false;
        }
        pos[v] = i;
    }
    before
        .iter()
        .all(|&(a, b)| a == b || (a < pos.len() && b < pos.len() && pos[a] < pos[b]))
}

/// Length of the open path start → points[order[0]] → … (metres).
pub fn path_length_m(start: DVec3, points: &[DVec3], order: &[usize]) -> f64 {
    let mut prev = start;
    let mut sum = 0.0;
    for &i in order {
        sum += prev.distance(points[i]);
        prev = points[i];
    }
    sum
}

/// The shortest open path from `start` through all `points` such that for each `(a, b)` in
/// `before`, `a` is visited before `b`: exact for up to [`EXACT_TSP_MAX`] points, heuristic beyond.
pub fn try_tsp_order(
    start: DVec3,
    points: &[DVec3],
    before: &[(usize, usize)],
) -> Result<Tour, OrderError> {
    let n = points.len();
    let preds = pred_masks(n, before)?;
    if n == 0 {
        return Ok(Tour {
            order: vec![],
            length_m: 0.0,
            exact: true,
        });
    }
    if n <= EXACT_TSP_MAX {
        Ok(held_karp(start, points, &preds))
    } else {
        Ok(heuristic(start, points, &preds, before))
    }
}

fn held_karp(start: DVec3, points: &[DVec3], preds: &[Vec<usize>]) -> Tour {
    let n = points.len();
    let pm: Vec<u32> = preds
        .iter()
        .map(|p| p.iter().fold(0u32, |m, &a| m | (1 << a)))
        .collect();
    let full = (1usize << n) - 1;
    let mut dp = vec![f64::INFINITY; (full + 1) * n];
    let mut from = vec![u8::MAX; (full + 1) * n];
    for j in 0..n {
        if pm[j] == 0 {
            dp[(1 << j) * n + j] = start.distance(points[j]);
        }
    }
    for mask in 1..=full {
        for j in 0..n {
            let cur = dp[mask * n + j];
            if mask & (1 << j) == 0 || !cur.is_finite() {
                continue;
            }
            for k in 0..n {
                if mask & (1 << k) != 0 || (pm[k] as usize) & !mask != 0 {
                    continue;
                }
                let nm = mask | (1 << k);
                let c = cur + points[j].distance(points[k]);
                if c < dp[nm * n + k] {
                    dp[nm * n + k] = c;
                    from[nm * n + k] = j as u8;
                }
            }
        }
    }
    let mut best = (f64::INFINITY, 0usize);
    for j in 0..n {
        if dp[full * n + j] < best.0 {
            best = (dp[full * n + j], j);
        }
    }
    let mut order = Vec::with_capacity(n);
    let (mut mask, mut j) = (full, best.1);
    loop {
        order.push(j);
        let p = from[mask * n + j];
        mask &= !(1 << j);
        if p == u8::MAX || mask == 0 {
            break;
        }
        j = p as usize;
    }
    order.reverse();
    Tour {
        order,
        length_m: best.0,
        exact: true,
    }
}

fn heuristic(
    start: DVec3,
    points: &[DVec3],
    preds: &[Vec<usize>],
    before: &[(usize, usize)],
) -> Tour {
    let n = points.len();
    // Nearest neighbour among the visits whose predecessors are done.
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut cur = start;
    for _ in 0..n {
        let mut best: Option<(f64, usize)> = None;
        for j in 0..n {
            if done[j] || !preds[j].iter().all(|&a| done[a]) {
                continue;
            }
            let d = cur.distance(points[j]);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, j));
            }
        }
        let Some((_, j)) = best else { break };
        done[j] = true;
        order.push(j);
        cur = points[j];
    }
    // Improve with or-opt (move a run of 1..=3) and 2-opt (reverse a run), first improvement.
    let mut len = path_length_m(start, points, &order);
    let mut improved = true;
    let mut rounds = 0;
    while improved && rounds < 200 {
        improved = false;
        rounds += 1;
        for i in 0..n {
            for j in (i + 1)..n {
                let mut cand = order.clone();
                cand[i..=j].reverse();
                let l = path_length_m(start, points, &cand);
                if l + 1e-12 < len && respects(&cand, before) {
                    order = cand;
                    len = l;
                    improved = true;
                }
            }
        }
        for run in 1..=3usize {
            for i in 0..n.saturating_sub(run - 1) {
                for j in 0..=(n - run) {
                    if j == i {
                        continue;
                    }
                    let mut cand = order.clone();
                    let seg: Vec<usize> = cand.drain(i..i + run).collect();
                    let at = j.min(cand.len());
                    for (k, v) in seg.into_iter().enumerate() {
                        cand.insert(at + k, v);
                    }
                    let l = path_length_m(start, points, &cand);
                    if l + 1e-12 < len && respects(&cand, before) {
                        order = cand;
                        len = l;
                        improved = true;
                    }
                }
            }
        }
    }
    Tour {
        order,
        length_m: len,
        exact: false,
    }
}

/// Joint-space distance with each joint difference wrapped to (−π, π] (radians).
pub fn wrapped_joint_distance_rad(a: &Joints, b: &Joints) -> f64 {
    (0..DOF)
        .map(|i| wrap_pi(a[i] - b[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Joint-space distance where joints in `wrap` take the short way round (radians).
pub fn masked_joint_distance_rad(a: &Joints, b: &Joints, wrap: &[bool; DOF]) -> f64 {
    (0..DOF)
        .map(|i| {
            let d = a[i] - b[i];
            if wrap[i] { wrap_pi(d) } else { d }.powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

/// One way of handling an object: the pick configuration and the place configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickPlace {
    /// Configuration at the grasp on the start pose.
    pub pick: Joints,
    /// Configuration at the release on the final pose (same grasp).
    pub place: Joints,
}

impl PickPlace {
    fn cost_from(&self, prev: &Joints, wrap: &[bool; DOF]) -> f64 {
        masked_joint_distance_rad(prev, &self.pick, wrap)
            + masked_joint_distance_rad(&self.pick, &self.place, wrap)
    }
}

/// The order of a group's objects and the chosen way of handling each.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupSequence {
    /// Object indices (into the candidate list) in order.
    pub order: Vec<usize>,
    /// Chosen candidate index per position in `order`.
    pub choice: Vec<usize>,
    /// Joint-space travel from `start` through every pick and place (radians).
    pub travel_rad: f64,
    /// True if solved to optimality.
    pub exact: bool,
}

/// The object order and IK choices minimising joint-space travel from `start`, respecting
/// `before` (object indices); joints in `wrap` take the short way round. Exact up to [`EXACT_GROUP_MAX`] objects, greedy beyond.
pub fn try_order_within_group(
    start: &Joints,
    candidates: &[Vec<PickPlace>],
    before: &[(usize, usize)],
    wrap: &[bool; DOF],
) -> Result<GroupSequence, OrderError> {
    let n = candidates.len();
    let preds = pred_masks(n, before)?;
    if let Some(i) = candidates.iter().position(Vec::is_empty) {
        return Err(OrderError::NoCandidates(i));
    }
    if n == 0 {
        return Ok(GroupSequence {
            order: vec![],
            choice: vec![],
            travel_rad: 0.0,
            exact: true,
        });
    }
    if n > EXACT_GROUP_MAX {
        return Ok(greedy_group(start, candidates, &preds, wrap));
    }
    // dp over (mask, last object, last candidate) → (cost, back pointer).
    let pm: Vec<usize> = preds
        .iter()
        .map(|p| p.iter().fold(0usize, |m, &a| m | (1 << a)))
        .collect();
    let offs: Vec<usize> = candidates
        .iter()
        .scan(0, |s, c| {
            let o = *s;
            *s += c.len();
            Some(o)
        })
        .collect();
    let total: usize = candidates.iter().map(Vec::len).sum();
    let full = (1usize << n) - 1;
    let idx = |mask: usize, slot: usize| mask * total + slot;
    let mut dp = vec![f64::INFINITY; (full + 1) * total];
    let mut back = vec![usize::MAX; (full + 1) * total];
    for j in 0..n {
        if pm[j] != 0 {
            continue;
        }
        for (c, pp) in candidates[j].iter().enumerate() {
            dp[idx(1 << j, offs[j] + c)] = pp.cost_from(start, wrap);
        }
    }
    for mask in 1..=full {
        for j in 0..n {
            if mask & (1 << j) == 0 {
                continue;
            }
            for (c, pj) in candidates[j].iter().enumerate() {
                let cur = dp[idx(mask, offs[j] + c)];
                if !cur.is_finite() {
                    continue;
                }
                for k in 0..n {
                    if mask & (1 << k) != 0 || pm[k] & !mask != 0 {
                        continue;
                    }
                    let nm = mask | (1 << k);
                    for (d, pk) in candidates[k].iter().enumerate() {
                        let v = cur + pk.cost_from(&pj.place, wrap);
                        let slot = idx(nm, offs[k] + d);
                        if v < dp[slot] {
                            dp[slot] = v;
                            back[slot] = offs[j] + c;
                        }
                    }
                }
            }
        }
    }
    let mut best = (f64::INFINITY, usize::MAX);
    for s in 0..total {
        if dp[idx(full, s)] < best.0 {
            best = (dp[idx(full, s)], s);
        }
    }
    if best.1 == usize::MAX {
        return Err(OrderError::Cycle(0));
    }
    let slot_obj = |s: usize| {
        let j = offs.iter().rposition(|&o| o <= s).unwrap_or(0);
        (j, s - offs[j])
    };
    let (mut order, mut choice) = (Vec::new(), Vec::new());
    let (mut mask, mut s) = (full, best.1);
    loop {
        let (j, c) = slot_obj(s);
        order.push(j);
        choice.push(c);
        let b = back[idx(mask, s)];
        mask &= !(1 << j);
        if b == usize::MAX || mask == 0 {
            break;
        }
        s = b;
    }
    order.reverse();
    choice.reverse();
    Ok(GroupSequence {
        order,
        choice,
        travel_rad: best.0,
        exact: true,
    })
}

fn greedy_group(
    start: &Joints,
    candidates: &[Vec<PickPlace>],
    preds: &[Vec<usize>],
    wrap: &[bool; DOF],
) -> GroupSequence {
    let n = candidates.len();
    let mut done = vec![false; n];
    let (mut order, mut choice) = (Vec::new(), Vec::new());
    let mut cur = *start;
    let mut travel = 0.0;
    for _ in 0..n {
        let mut best: Option<(f64, usize, usize)> = None;
        for j in 0..n {
            if done[j] || !preds[j].iter().all(|&a| done[a]) {
                continue;
            }
            for (c, pp) in candidates[j].iter().enumerate() {
                let v = pp.cost_from(&cur, wrap);
                if best.is_none_or(|(b, _, _)| v < b) {
                    best = Some((v, j, c));
                }
            }
        }
        let Some((v, j, c)) = best else { break };
        done[j] = true;
        order.push(j);
        choice.push(c);
        travel += v;
        cur = candidates[j][c].place;
    }
    GroupSequence {
        order,
        choice,
        travel_rad: travel,
        exact: false,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn brute(start: DVec3, pts: &[DVec3], before: &[(usize, usize)]) -> f64 {
        fn rec(
            start: DVec3,
            pts: &[DVec3],
            before: &[(usize, usize)],
            cur: &mut Vec<usize>,
            best: &mut f64,
        ) {
            if cur.len() == pts.len() {
                if respects(cur, before) {
                    *best = best.min(path_length_m(start, pts, cur));
                }
                return;
            }
            for i in 0..pts.len() {
                if !cur.contains(&i) {
                    cur.push(i);
                    rec(start, pts, before, cur, best);
                    cur.pop();
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(start, pts, before, &mut vec![], &mut best);
        best
    }

    #[test]
    fn held_karp_matches_brute_force_with_precedence() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let n = rng.random_range(1..=7);
            let pts: Vec<DVec3> = (0..n)
                .map(|_| {
                    DVec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        0.0,
                    )
                })
                .collect();
            let mut before = vec![];
            for _ in 0..rng.random_range(0..4) {
                let a = rng.random_range(0..n);
                let b = rng.random_range(0..n);
                if a < b {
                    before.push((a, b));
                }
            }
            let t = try_tsp_order(DVec3::ZERO, &pts, &before).unwrap();
            assert!(respects(&t.order, &before));
            assert!((t.length_m - brute(DVec3::ZERO, &pts, &before)).abs() < 1e-9);
            assert!((t.length_m - path_length_m(DVec3::ZERO, &pts, &t.order)).abs() < 1e-9);
        }
    }

    #[test]
    fn heuristic_respects_precedence() {
        let pts: Vec<DVec3> = (0..20)
            .map(|i| DVec3::new((i as f64 * 1.7).sin(), (i as f64 * 0.9).cos(), 0.0))
            .collect();
        let before: Vec<(usize, usize)> = (0..19).step_by(3).map(|i| (i + 1, i)).collect();
        let t = try_tsp_order(DVec3::ZERO, &pts, &before).unwrap();
        assert!(!t.exact);
        assert!(respects(&t.order, &before));
        assert_eq!(t.order.len(), 20);
    }

    #[test]
    fn cycles_are_rejected() {
        let pts = vec![DVec3::X, DVec3::Y];
        assert_eq!(
            try_tsp_order(DVec3::ZERO, &pts, &[(0, 1), (1, 0)]),
            Err(OrderError::Cycle(0))
        );
    }

    #[test]
    fn group_order_picks_cheapest_and_respects_precedence() {
        let q = |v: f64| [v, 0.0, 0.0, 0.0, 0.0, 0.0];
        let cands = vec![
            vec![PickPlace {
                pick: q(0.1),
                place: q(0.2),
            }],
            vec![
                PickPlace {
                    pick: q(2.0),
                    place: q(2.1),
                },
                PickPlace {
                    pick: q(0.3),
                    place: q(0.4),
                },
            ],
            vec![PickPlace {
                pick: q(0.5),
                place: q(0.6),
            }],
        ];
        let s = try_order_within_group(&q(0.0), &cands, &[], &[true; 6]).unwrap();
        assert_eq!(s.order, vec![0, 1, 2]);
        assert_eq!(s.choice, vec![0, 1, 0]);
        assert!((s.travel_rad - 0.6).abs() < 1e-12);
        let s = try_order_within_group(&q(0.0), &cands, &[(2, 0)], &[true; 6]).unwrap();
        assert!(respects(&s.order, &[(2, 0)]), "{:?}", s.order);
    }
}
