//! Property tests of group hulls over random hierarchies and poses (docs/testing.md):
//! - every member object's padded geometry (each of its points grown by the member radius plus
//!   one level step per nesting level above its own group) lies inside every enclosing group's
//!   hull;
//! - every child hull grown by one level step lies inside its parent's hull (with the groups'
//!   frames turned at random: each hull is built in its group's frame);
//! - the ray and point-inside queries (`ray_hull`, `contains_point`, `objects_inside`) agree with
//!   a brute-force check on the hull's face planes.
//!
//! `TANDEM_PROPERTY_CASES` sets the number of random hierarchies (default 200; the release run
//! documented in docs/benchmarks.md uses 10 000):
//! `TANDEM_PROPERTY_CASES=10000 cargo test --release -p tandem-hull --test properties`.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::sync::Arc;

use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem_hull::*;
use tandem_journal::Pose;

/// Slack of the containment checks, in metres (float planes of coordinates ≤ 2 m).
const TOL_M: f64 = 1e-10;

fn cases() -> usize {
    std::env::var("TANDEM_PROPERTY_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

/// A random object shape: a box, a blob, a flat plate or a thin rod (degenerate hulls too).
fn shape(r: &mut ChaCha8Rng) -> Arc<[DVec3]> {
    let size = DVec3::new(r.random_range(0.005..0.08), r.random_range(0.005..0.08), r.random_range(0.005..0.08));
    let n = r.random_range(4..40);
    let kind = r.random_range(0..4);
    let pts: Vec<DVec3> = (0..n)
        .map(|_| {
            let u = DVec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            match kind {
                0 => u.signum() * size,             // box corners
                1 => u * size,                      // blob
                2 => DVec3::new(u.x, u.y, 0.0) * size, // a flat plate
                _ => DVec3::new(u.x, 0.0, 0.0) * size, // a rod
            }
        })
        .collect();
    pts.into()
}

fn pose(r: &mut ChaCha8Rng) -> Pose {
    let axis = DVec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)).normalize_or(DVec3::Z);
    Pose {
        rotation: DQuat::from_axis_angle(axis, r.random_range(-3.2..3.2)),
        translation: DVec3::new(r.random_range(-0.6..0.6), r.random_range(-0.6..0.6), r.random_range(0.0..0.4)),
    }
}

/// A random forest of up to 12 groups, up to 6 levels deep; each group has members or children.
fn hierarchy(r: &mut ChaCha8Rng) -> (Vec<GroupHullInput>, BTreeMap<u32, u32>) {
    let n = r.random_range(1..=12u32);
    let mut parent: BTreeMap<u32, u32> = BTreeMap::new();
    let mut depth: BTreeMap<u32, u32> = BTreeMap::new();
    for g in 1..=n {
        // a parent among the earlier groups (ids below), at most 5 levels above
        let candidates: Vec<u32> = (1..g).filter(|p| depth[p] < 5).collect();
        let d = if !candidates.is_empty() && r.random_bool(0.7) {
            let p = candidates[r.random_range(0..candidates.len())];
            parent.insert(g, p);
            depth[&p] + 1
        } else {
            0
        };
        depth.insert(g, d);
    }
    let mut inputs: Vec<GroupHullInput> = (1..=n)
        .map(|g| GroupHullInput {
            group: g,
            frame: Pose::IDENTITY,
            members: Vec::new(),
            children: parent.iter().filter(|(_, p)| **p == g).map(|(c, _)| *c).collect(),
        })
        .collect();
    for input in &mut inputs {
        // half the groups have a turned frame: their hulls are built in it (rule v3)
        if r.random_bool(0.5) {
            input.frame = pose(r);
        }
        let k = if input.children.is_empty() { r.random_range(1..4) } else { r.random_range(0..3) };
        for _ in 0..k {
            input.members.push(MemberGeometry { points_m: shape(r), pose: pose(r) });
        }
    }
    inputs.shuffle_ids(r);
    (inputs, parent)
}

trait Shuffle {
    fn shuffle_ids(&mut self, r: &mut ChaCha8Rng);
}

impl Shuffle for Vec<GroupHullInput> {
    /// The cache must not depend on the order groups are given in.
    fn shuffle_ids(&mut self, r: &mut ChaCha8Rng) {
        for i in (1..self.len()).rev() {
            let j = r.random_range(0..=i);
            self.swap(i, j);
        }
    }
}

/// Largest signed distance of `p` from the hull's planes (≤ -r: the ball B(p, r) is inside).
fn max_distance(hull: &Hull, p: DVec3) -> f64 {
    hull.planes.iter().map(|pl| pl.distance_m(p) / pl.normal.length()).fold(f64::NEG_INFINITY, f64::max)
}

/// Brute-force ray against the planes: the parameter interval where the ray (t ≥ 0) is inside,
/// from every plane crossing, each piece's midpoint tested against every plane.
fn brute_ray(hull: &Hull, o: DVec3, d: DVec3) -> Option<(f64, f64)> {
    let mut ts: Vec<f64> = hull
        .planes
        .iter()
        .filter_map(|pl| {
            let denom = pl.normal.dot(d);
            (denom != 0.0).then(|| -pl.distance_m(o) / denom)
        })
        .filter(|t| *t >= 0.0 && t.is_finite())
        .collect();
    ts.push(0.0);
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    let far = ts.last().copied().unwrap_or(0.0) + 10.0;
    ts.push(far);
    let inside = |t: f64| hull.planes.iter().all(|pl| pl.distance_m(o + d * t) <= 1e-12);
    let mut lo: Option<f64> = None;
    let mut hi = 0.0;
    for w in ts.windows(2) {
        let mid = 0.5 * (w[0] + w[1]);
        if w[1] - w[0] > 1e-12 && inside(mid) {
            lo.get_or_insert(w[0]);
            hi = w[1];
        }
    }
    lo.map(|l| (l, hi))
}

fn check_case(seed: u64) -> usize {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let (inputs, parent) = hierarchy(&mut r);
    let padding = GroupPadding {
        member_radius_m: r.random_range(0.001..0.02),
        level_step_m: r.random_range(0.0..0.02),
        sphere_directions: 32,
    };
    let set = HullCache::new().try_update(&inputs, &padding).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    let by_id: BTreeMap<u32, &GroupHullInput> = inputs.iter().map(|g| (g.group, g)).collect();
    let mut checks = 0;
    // members inside every enclosing hull, padded by the radius of their level
    for g in by_id.values() {
        for m in &g.members {
            let mut at = Some(g.group);
            let mut k = 0.0;
            while let Some(h) = at {
                let hull = &set.hulls[&h].hull;
                let radius = padding.member_radius_m + k * padding.level_step_m;
                for &p in m.points_m.iter() {
                    let w = m.pose.transform_point(p);
                    let d = max_distance(hull, w);
                    assert!(d <= -radius + TOL_M, "seed {seed}: a point of group {}'s member lies {:.3e} m from group {h}'s boundary, padding {radius}", g.group, -d);
                    checks += 1;
                }
                at = parent.get(&h).copied();
                k += 1.0;
            }
        }
    }
    // children inside parents, grown by one step
    for (&child, &p) in &parent {
        let (c, ph) = (&set.hulls[&child].hull, &set.hulls[&p].hull);
        for &v in &c.vertices {
            let d = max_distance(ph, v);
            assert!(d <= -padding.level_step_m + TOL_M, "seed {seed}: group {child}'s hull leaves {p}'s by {d:.3e} m (step {})", padding.level_step_m);
            checks += 1;
        }
    }
    // queries against brute force on the planes
    for h in set.hulls.values() {
        let hull = &h.hull;
        let centre = hull.vertices.iter().copied().sum::<DVec3>() / hull.vertices.len() as f64;
        for _ in 0..8 {
            let jitter = DVec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let o = centre + jitter * r.random_range(0.0..0.5);
            let target = hull.vertices[r.random_range(0..hull.vertices.len())].lerp(centre, r.random_range(-0.5..1.0));
            let Some(d) = (target - o).try_normalize() else { continue };
            let ours = ray_hull(hull, o, d).map(|hit| (hit.entry_m.max(0.0), hit.exit_m));
            let brute = brute_ray(hull, o, d);
            match (ours, brute) {
                (Some((a0, a1)), Some((b0, b1))) => {
                    assert!((a0 - b0).abs() < 1e-9 && (a1 - b1).abs() < 1e-9, "seed {seed}: ray {o} {d}: ours {a0}..{a1}, planes {b0}..{b1}");
                }
                (None, None) => {}
                // grazing rays: an interval of length ~0 on either side
                (Some((a0, a1)), None) => assert!(a1 - a0 < 1e-9, "seed {seed}: ray {o} {d}: ours hits {a0}..{a1}, the planes do not"),
                (None, Some((b0, b1))) => assert!(b1 - b0 < 1e-9, "seed {seed}: ray {o} {d}: the planes hit {b0}..{b1}, ours does not"),
            }
            // points: inside exactly when within tolerance of every plane
            let tol = 1e-9;
            for p in [o, target, o + d * 0.01] {
                let brute_in = hull.planes.iter().all(|pl| pl.distance_m(p) <= tol);
                assert_eq!(contains_point(hull, p, tol), brute_in, "seed {seed}: point {p}");
                let pts = [p];
                let inside = objects_inside(hull, &[ObjectPoints { object: 7, points: &pts }], Inside::AllPoints, tol);
                assert_eq!(inside == vec![7], brute_in, "seed {seed}: objects_inside {p}");
            }
            checks += 4;
        }
    }
    checks
}

#[test]
fn random_hierarchies_contain_their_members_and_children_and_queries_match_the_planes() {
    let n = cases();
    let mut checks = 0;
    for seed in 0..n as u64 {
        checks += check_case(seed);
    }
    eprintln!("{n} random hierarchies and poses, {checks} checks");
    assert!(checks > n * 10, "too few checks to mean anything: {checks}");
}
