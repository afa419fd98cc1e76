//! Joint-space motion: RRT-Connect (seeded), shortcutting, and time parameterisation under
//! joint velocity and acceleration limits.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use tandem_robot::kinematics::joint_l2_rad;
use tandem_robot::trajectory::lerp;
use tandem_robot::{Joints, DOF};

/// Settings of the path planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RrtOptions {
    /// Largest extension per step (radians, L2).
    pub step_rad: f64,
    /// Resolution of edge checks: no point of the robot (or of what it carries) moves more
    /// than this between two checks (metres; see [`ConfigCheck::sweep_m`]).
    #[serde(alias = "check_resolution_rad")]
    pub check_resolution_m: f64,
    /// Sampling box around start and goal (radians on each side), clipped to the limits.
    pub sample_margin_rad: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Shortcut attempts.
    pub shortcut_attempts: usize,
}

impl Default for RrtOptions {
    fn default() -> Self {
        Self {
            step_rad: 0.3,
            check_resolution_m: 0.01,
            sample_margin_rad: 1.5,
            max_iterations: 20_000,
            shortcut_attempts: 100,
        }
    }
}

/// Why no path was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// The start configuration collides.
    #[error("start configuration is in collision")]
    StartInCollision,
    /// The goal configuration collides.
    #[error("goal configuration is in collision")]
    GoalInCollision,
    /// The planner ran out of iterations.
    #[error("no collision-free path found in {0} iterations")]
    NoPath(usize),
}

/// Whether configurations are collision-free: one at a time, or several at once (the fast
/// check tests [`crate::collision::fast::LANES`] together). Any `Fn(&Joints) -> bool` is one.
pub trait ConfigCheck {
    /// True if `q` is free.
    fn free(&self, q: &Joints) -> bool;

    /// True if every configuration of `qs` is free; may stop at the first that is not.
    fn all_free(&self, qs: &[Joints]) -> bool {
        qs.iter().all(|q| self.free(q))
    }

    /// A bound on how far any point of the robot moves along the straight edge `a → b`
    /// (metres). By default every joint moves it by at most one metre per radian (the L1 joint
    /// distance); the robot's checks bound it joint by joint (`collision::Levers`).
    fn sweep_m(&self, a: &Joints, b: &Joints) -> f64 {
        (0..DOF).map(|i| (b[i] - a[i]).abs()).sum()
    }
}

impl<T: Fn(&Joints) -> bool> ConfigCheck for T {
    fn free(&self, q: &Joints) -> bool {
        self(q)
    }
}

/// Samples handed to [`ConfigCheck::all_free`] at once along an edge.
const EDGE_BATCH: usize = crate::collision::fast::LANES;

/// True if the straight joint-space edge a→b is free, checked at `n` evenly spaced samples such
/// that no point of the robot moves more than `res_m` metres between two
/// ([`ConfigCheck::sweep_m`]), so a collision margin of `res_m / 2` covers the gaps.
///
/// The samples are checked coarse to fine ([`edge_samples`]: the end, then the midpoint, then
/// the quarter points, ...), [`EDGE_BATCH`] at a time, so an edge through an obstacle fails
/// after a few checks wherever the obstacle is; a free edge checks every sample, as in order.
/// The answer is the same.
pub fn edge_free(a: &Joints, b: &Joints, res_m: f64, check: &dyn ConfigCheck) -> bool {
    let n = (check.sweep_m(a, b) / res_m).ceil().max(1.0) as usize;
    let mut samples = edge_samples(n).map(|k| lerp(a, b, k as f64 / n as f64));
    let mut batch = [[0.0; DOF]; EDGE_BATCH];
    loop {
        let mut len = 0;
        for (slot, q) in batch.iter_mut().zip(samples.by_ref()) {
            *slot = q;
            len += 1;
        }
        if len == 0 {
            return true;
        }
        if !check.all_free(&batch[..len]) {
            return false;
        }
    }
}

/// The sample indices `1..=n` of an edge, each once, coarse to fine: `n` (the end) first, then
/// the odd multiples of each power of two below `n`, the largest power first.
pub fn edge_samples(n: usize) -> impl Iterator<Item = usize> {
    let top = n.next_power_of_two();
    let strides =
        std::iter::successors(Some(top / 2), |&s| (s > 1).then_some(s / 2)).filter(|&s| s > 0);
    std::iter::once(n).chain(strides.flat_map(move |s| (s..n).step_by(2 * s)))
}

/// Total joint-space length of a path (radians, L2 per edge).
pub fn path_length_rad(path: &[Joints]) -> f64 {
    path.windows(2).map(|w| joint_l2_rad(&w[0], &w[1])).sum()
}

struct Tree {
    nodes: Vec<Joints>,
    parent: Vec<usize>,
}

impl Tree {
    fn nearest(&self, q: &Joints) -> usize {
        let mut best = (f64::INFINITY, 0);
        for (i, n) in self.nodes.iter().enumerate() {
            let d: f64 = (0..DOF).map(|k| (n[k] - q[k]).powi(2)).sum();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
    fn path_to_root(&self, mut i: usize) -> Vec<Joints> {
        let mut v = vec![self.nodes[i]];
        while self.parent[i] != usize::MAX {
            i = self.parent[i];
            v.push(self.nodes[i]);
        }
        v
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

fn extend(tree: &mut Tree, target: &Joints, o: &RrtOptions, free: &dyn ConfigCheck) -> Extend {
    let near = tree.nearest(target);
    let from = tree.nodes[near];
    let d = joint_l2_rad(&from, target);
    let (to, reached) = if d <= o.step_rad {
        (*target, true)
    } else {
        (lerp(&from, target, o.step_rad / d), false)
    };
    if !edge_free(&from, &to, o.check_resolution_m, free) {
        return Extend::Trapped;
    }
    tree.nodes.push(to);
    tree.parent.push(near);
    let i = tree.nodes.len() - 1;
    if reached {
        Extend::Reached(i)
    } else {
        Extend::Advanced(i)
    }
}

/// RRT-Connect from `start` to `goal` within `[lo, hi]`, then shortcutting. Deterministic in
/// `seed`. `free` says whether configurations are collision-free.
pub fn try_rrt_connect(
    start: &Joints,
    goal: &Joints,
    lo: &Joints,
    hi: &Joints,
    free: &dyn ConfigCheck,
    o: &RrtOptions,
    seed: u64,
) -> Result<(Vec<Joints>, usize), MotionError> {
    if !free.free(start) {
        return Err(MotionError::StartInCollision);
    }
    if !free.free(goal) {
        return Err(MotionError::GoalInCollision);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    if edge_free(start, goal, o.check_resolution_m, free) {
        return Ok((vec![*start, *goal], 0));
    }
    let bl: Joints =
        std::array::from_fn(|i| (start[i].min(goal[i]) - o.sample_margin_rad).max(lo[i]));
    let bh: Joints =
        std::array::from_fn(|i| (start[i].max(goal[i]) + o.sample_margin_rad).min(hi[i]));
    let mut ta = Tree {
        nodes: vec![*start],
        parent: vec![usize::MAX],
    };
    let mut tb = Tree {
        nodes: vec![*goal],
        parent: vec![usize::MAX],
    };
    let mut a_is_start = true;
    for it in 0..o.max_iterations {
        // Mostly near start and goal; one sample in five from the whole range.
        let wide = rng.random_bool(0.2);
        let s: Joints = std::array::from_fn(|i| {
            if wide {
                rng.random_range(lo[i]..=hi[i])
            } else {
                rng.random_range(bl[i]..=bh[i])
            }
        });
        if let Extend::Advanced(i) | Extend::Reached(i) = extend(&mut ta, &s, o, free) {
            let qn = ta.nodes[i];
            // Connect: extend the other tree towards qn until reached or trapped.
            loop {
                match extend(&mut tb, &qn, o, free) {
                    Extend::Advanced(_) => continue,
                    Extend::Trapped => break,
                    Extend::Reached(j) => {
                        let mut pa = ta.path_to_root(i);
                        pa.reverse();
                        let pb = tb.path_to_root(j);
                        pa.extend(pb.into_iter().skip(1));
                        if !a_is_start {
                            pa.reverse();
                        }
                        let path = shortcut(pa, o, free, &mut rng);
                        return Ok((path, it + 1));
                    }
                }
            }
        }
        std::mem::swap(&mut ta, &mut tb);
        a_is_start = !a_is_start;
    }
    Err(MotionError::NoPath(o.max_iterations))
}

/// Random shortcutting: replaces sub-paths by straight edges where these are free.
pub fn shortcut(
    mut path: Vec<Joints>,
    o: &RrtOptions,
    free: &dyn ConfigCheck,
    rng: &mut ChaCha8Rng,
) -> Vec<Joints> {
    for _ in 0..o.shortcut_attempts {
        if path.len() < 3 {
            break;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if edge_free(&path[i], &path[j], o.check_resolution_m, free) {
            path.drain(i + 1..j);
        }
    }
    path
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn an_edge_checks_each_sample_once_coarse_to_fine() {
        for n in 1..=300 {
            let mut seen: Vec<usize> = edge_samples(n).collect();
            assert_eq!(seen.first(), Some(&n), "the end first");
            seen.sort_unstable();
            assert_eq!(seen, (1..=n).collect::<Vec<_>>(), "n {n}");
        }
        assert_eq!(
            edge_samples(8).collect::<Vec<_>>(),
            vec![8, 4, 2, 6, 1, 3, 5, 7]
        );
        assert_eq!(edge_samples(6).collect::<Vec<_>>(), vec![6, 4, 2, 1, 3, 5]);
    }

    #[test]
    fn rrt_goes_around_a_wall_and_is_deterministic() {
        // Forbidden slab in joint 0 unless joint 1 > 1.0.
        let free = |q: &Joints| !(q[0].abs() < 0.2 && q[1] < 1.0);
        let lo = [-3.0; 6];
        let hi = [3.0; 6];
        let s = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let g = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let o = RrtOptions::default();
        let (p1, _) = try_rrt_connect(&s, &g, &lo, &hi, &free, &o, 3).unwrap();
        let (p2, _) = try_rrt_connect(&s, &g, &lo, &hi, &free, &o, 3).unwrap();
        assert_eq!(p1, p2);
        assert_eq!(p1[0], s);
        assert_eq!(*p1.last().unwrap(), g);
        for w in p1.windows(2) {
            assert!(edge_free(&w[0], &w[1], 0.005, &free));
        }
    }
}
