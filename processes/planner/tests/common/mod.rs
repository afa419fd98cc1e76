//! Plan checks shared by the random-spec and bundled-journal tests: no overlaps, within reach,
//! absolute poses kept, precedence respected, collision-free paths on a fine recheck.
#![allow(clippy::unwrap_used, dead_code)]

use glam::DVec3;
use tandem_journal::Pose;
use tandem_planner::collision::{Carried, Environment, RobotCollision};
use tandem_planner::footprint::footprint;
use tandem_planner::grasp::default_grasp;
use tandem_planner::motion::edge_free;
use tandem_planner::plan::{rests_on, surfaces_of, PlanOptions};
use tandem_robot::plan::{Plan, SegmentKind};
use tandem_robot::problem::{GroupMode, PlanningProblem};
use tandem_robot::shape::{Shape, ShapePart};
use tandem_robot::{Kinematics, RobotModel};

/// The scene at `poses` without `skip` for the exact check ([`Environment::of_scene`]).
pub fn scene_env(
    p: &PlanningProblem,
    poses: &[Pose],
    skip: Option<usize>,
    surfaces: &[usize],
) -> Environment {
    Environment::of_scene(p, poses, skip.as_slice(), surfaces)
}

pub fn owner_of(p: &PlanningProblem, name: &str) -> Option<usize> {
    p.groups
        .iter()
        .position(|g| g.objects.iter().any(|o| o == name))
}

/// True if group `a` is `b` or one of its ancestors.
pub fn ancestor(p: &PlanningProblem, a: usize, b: usize) -> bool {
    let mut c = Some(b);
    while let Some(g) = c {
        if g == a {
            return true;
        }
        c = p.groups[g]
            .parent
            .as_ref()
            .and_then(|id| p.groups.iter().position(|x| &x.id == id));
    }
    false
}

/// Points whose convex hull contains every part of an object at `pose`: a box's corners, a
/// convex mesh's vertices, circumscribed 64-gons around cylinder caps and around a sphere's (or
/// a capsule end's) three great circles, relative to `origin` (metres).
pub fn hull_points(parts: &[ShapePart], pose: &Pose, origin: DVec3) -> Vec<glam::Vec3> {
    let k = 64;
    let scale = 1.0 / (std::f64::consts::PI / k as f64).cos();
    let ring = |c: DVec3, r: f64, u: DVec3, v: DVec3| -> Vec<DVec3> {
        (0..k)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / k as f64;
                c + (u * t.cos() + v * t.sin()) * r * scale
            })
            .collect()
    };
    let mut out = Vec::new();
    for part in parts {
        let w = pose.mul_pose(&part.pose);
        let local: Vec<DVec3> = match &part.shape {
            Shape::Box { half_extents_m: h } => (0..8)
                .map(|i| {
                    *h * DVec3::new(
                        [-1.0, 1.0][i & 1],
                        [-1.0, 1.0][(i >> 1) & 1],
                        [-1.0, 1.0][i >> 2],
                    )
                })
                .collect(),
            Shape::ConvexMesh { vertices_m, .. } => vertices_m.clone(),
            Shape::Cylinder {
                radius_m,
                half_height_m,
            } => [-1.0, 1.0]
                .iter()
                .flat_map(|s| {
                    ring(
                        DVec3::Z * *half_height_m * *s,
                        *radius_m,
                        DVec3::X,
                        DVec3::Y,
                    )
                })
                .collect(),
            Shape::Sphere { radius_m } | Shape::Capsule { radius_m, .. } => {
                let hh = match &part.shape {
                    Shape::Capsule { half_height_m, .. } => *half_height_m,
                    _ => 0.0,
                };
                // A sphere lies inside the hull of three circumscribed great-circle polygons
                // scaled once more (their hull's faces can cut corners by another cos factor).
                let r = *radius_m * scale;
                [-hh, hh]
                    .iter()
                    .flat_map(|z| {
                        let c = DVec3::Z * *z;
                        let mut v = ring(c, r, DVec3::X, DVec3::Y);
                        v.extend(ring(c, r, DVec3::Y, DVec3::Z));
                        v.extend(ring(c, r, DVec3::Z, DVec3::X));
                        v
                    })
                    .collect()
            }
        };
        out.extend(
            local
                .iter()
                .map(|&l| (w.translation + w.rotation * l - origin).as_vec3()),
        );
    }
    out
}

/// The distance between two objects' parts, each taken as one convex hull (see
/// [`hull_points`]), by parry3d's GJK (0 where they touch or overlap) (metres).
pub fn hull_distance_m(a: &[ShapePart], pa: &Pose, b: &[ShapePart], pb: &Pose) -> f64 {
    use parry3d::shape::ConvexPolyhedron;
    let origin = pa.translation;
    let ha = ConvexPolyhedron::from_convex_hull(&hull_points(a, pa, origin)).unwrap();
    let hb = ConvexPolyhedron::from_convex_hull(&hull_points(b, pb, origin)).unwrap();
    let id = parry3d::math::Pose::IDENTITY;
    f64::from(
        parry3d::query::distance(&id, &ha, &id, &hb)
            .unwrap()
            .distance,
    )
}

/// No straight approach or retreat travelled with the fingers open beside the part (the descent
/// to a pick, the retreat from a place) slants across them: its horizontal direction is within
/// the planner's `SLANT_ACROSS_FINGERS_MAX` (0.25) of the finger faces, or it is vertical.
fn check_open_finger_slants(plan: &Plan, robot: &RobotModel) {
    let kin = Kinematics::try_new(robot).unwrap();
    let check = |at_part: &tandem_robot::Joints, away: &tandem_robot::Joints, what: &str| {
        let (tcp, off) = (kin.fk_tcp_pose(at_part), kin.fk_tcp_pose(away));
        let d = off.translation - tcp.translation;
        let horizontal = DVec3::new(d.x, d.y, 0.0);
        if horizontal.length() < 1e-6 * d.length() {
            return; // vertical
        }
        let across = horizontal.normalize().dot(tcp.rotation * DVec3::Y);
        assert!(across.abs() <= 0.25 + 1e-6, "{what} slants across the open fingers (cosine {across:.2}; offset {d:?}, finger axis {:?})", tcp.rotation * DVec3::Y);
    };
    let mut after_place = false;
    for s in &plan.segments {
        let w = &s.trajectory.waypoints;
        let (f0, f1) = s.free_space;
        if after_place && s.kind != SegmentKind::Transfer {
            check(&w[0], &w[f0], &format!("the retreat after placing {}", s.object));
        }
        if s.kind == SegmentKind::Transit {
            check(&w[w.len() - 1], &w[f1], &format!("the approach to {}", s.object));
        }
        after_place = s.kind == SegmentKind::Transfer;
    }
}

pub fn check_plan(p: &PlanningProblem, plan: &Plan, robot: &RobotModel, opts: &PlanOptions) {
    let n = p.objects.len();
    let fin: Vec<Pose> = plan.object_poses.iter().map(|o| o.pose).collect();
    let fp: Vec<_> = (0..n)
        .map(|o| footprint(&p.objects[o].parts, &fin[o]))
        .collect();
    assert!(plan.max_violation_m <= 1e-3);
    // No overlap between objects of different groups where their heights overlap: their convex
    // hulls keep the placement's gap (less 1 mm), by parry3d's distance, not by the placement's
    // own outlines.
    for a in 0..n {
        for b in a + 1..n {
            let (ga, gb) = (
                owner_of(p, &p.objects[a].name),
                owner_of(p, &p.objects[b].name),
            );
            if ga == gb {
                continue;
            }
            let z = fp[a].z_min_m < fp[b].z_max_m - 1e-3 && fp[b].z_min_m < fp[a].z_max_m - 1e-3;
            // Both fixed (absolute at the root, or ungrouped) is the spec's business, and so is
            // a pair moved rigidly together (an absolute child and its relative parent).
            let moved = |o: usize| fin[o] != p.objects[o].authored_pose;
            let rel = |x: &Pose, y: &Pose| x.inverse().mul_pose(y);
            let (dt, dr) = rel(&fin[a], &fin[b]).distance(&rel(
                &p.objects[a].authored_pose,
                &p.objects[b].authored_pose,
            ));
            let rigid = dt < 1e-9 && dr < 1e-9;
            // A nested part in contact with a part of an ancestor group in the authored
            // arrangement (a shaft through a cover) keeps that contact by design.
            let fa = footprint(&p.objects[a].parts, &p.objects[a].authored_pose);
            let fb = footprint(&p.objects[b].parts, &p.objects[b].authored_pose);
            let authored_contact = (fa.center_m - fb.center_m).length()
                < fa.radius_m + fb.radius_m - 1e-3
                && fa.z_min_m <= fb.z_max_m + 0.005
                && fb.z_min_m <= fa.z_max_m + 0.005;
            let in_tree = match (ga, gb) {
                (Some(x), Some(y)) => ancestor(p, x, y) || ancestor(p, y, x),
                _ => false,
            };
            if z && !rigid && !(authored_contact && in_tree) && (moved(a) || moved(b)) {
                let d = hull_distance_m(&p.objects[a].parts, &fin[a], &p.objects[b].parts, &fin[b]);
                assert!(
                    d >= opts.placement.part_gap_m - 1e-3,
                    "{} and {} are {:.2} mm apart, less than the gap",
                    p.objects[a].name,
                    p.objects[b].name,
                    d * 1e3
                );
            }
        }
    }
    // Within reach.
    for o in 0..n {
        if owner_of(p, &p.objects[o].name).is_some() && fin[o] != p.objects[o].authored_pose {
            assert!(fp[o].center_m.length() <= opts.placement.reach_max_m + 1e-3);
        }
    }
    // Absolute poses: root absolute objects exactly as authored; an absolute child keeps its pose
    // relative to the parent's members.
    for g in &p.groups {
        if g.mode == GroupMode::Absolute && g.parent.is_none() {
            for o in &g.objects {
                let i = p.objects.iter().position(|x| &x.name == o).unwrap();
                assert_eq!(fin[i], p.objects[i].authored_pose, "absolute {o} moved");
            }
        }
    }
    if let (Some(plate), Some(peg)) = (
        p.objects.iter().position(|o| o.name == "plate"),
        p.objects.iter().position(|o| o.name == "peg_a"),
    ) {
        let authored = p.objects[plate]
            .authored_pose
            .inverse()
            .mul_pose(&p.objects[peg].authored_pose);
        let fin_rel = fin[plate].inverse().mul_pose(&fin[peg]);
        let (dt, dr) = authored.distance(&fin_rel);
        assert!(
            dt < 1e-9 && dr < 1e-6,
            "absolute child moved in its parent: {dt} m, {dr} rad"
        );
    }
    // Precedence: every enforced edge, and support relations recomputed here.
    // An object the plan does not handle (already at its final pose) comes before all others.
    let pos = |s: &str| {
        plan.order
            .iter()
            .position(|x| x == s)
            .map_or(-1, |i| i as i64)
    };
    for e in &plan.precedence {
        assert!(
            pos(&e.before) < pos(&e.after),
            "{e:?} broken in {:?}",
            plan.order
        );
    }
    for a in 0..n {
        for b in 0..n {
            if a != b
                && owner_of(p, &p.objects[a].name).is_some()
                && owner_of(p, &p.objects[b].name).is_some()
                && rests_on(&fp[a], &fp[b], opts.contact_tolerance_m)
            {
                assert!(
                    pos(&p.objects[b].name) < pos(&p.objects[a].name),
                    "support broken"
                );
            }
        }
    }
    check_open_finger_slants(plan, robot);
    // Paths: fine recheck, margin 0, replaying the object states.
    let kin = Kinematics::try_new(robot).unwrap();
    let coll = RobotCollision::new(robot, kin, &p.robot_base, 0.0);
    let mut poses: Vec<Pose> = p.objects.iter().map(|o| o.start_pose).collect();
    let env_with = |poses: &[Pose], skip: Option<usize>, surfaces: &[usize]| {
        scene_env(p, poses, skip, surfaces)
    };
    let env_of = |poses: &[Pose], skip: Option<usize>| env_with(poses, skip, &[]);
    let mut prev: Option<usize> = None;
    for s in &plan.segments {
        let o = p.objects.iter().position(|x| x.name == s.object).unwrap();
        let w = &s.trajectory.waypoints;
        let (f0, f1) = s.free_space;
        let carried = Carried::new(p.objects[o].parts.clone(), Pose::IDENTITY);
        let env_full = env_of(
            &poses,
            if s.kind == SegmentKind::Transfer {
                Some(o)
            } else {
                None
            },
        );
        let env_wo = env_of(&poses, Some(o));
        let env_prev = env_of(&poses, prev);
        // The part held near a rest pose may touch what it rests on there (the start for the
        // lift, the final pose for the set-down): those count as surfaces.
        let env_resting = |at: &[Pose]| {
            let fps: Vec<_> = (0..p.objects.len())
                .map(|k| footprint(&p.objects[k].parts, &at[k]))
                .collect();
            env_with(
                &poses,
                Some(o),
                &surfaces_of(&fps, o, opts.contact_tolerance_m),
            )
        };
        let held = {
            let tcp = coll.tcp_world(&w[0]);
            Carried::new(
                p.objects[o].parts.clone(),
                tcp.inverse().mul_pose(&p.objects[o].start_pose),
            )
        };
        for k in 0..w.len().saturating_sub(1) {
            let inside = k >= f0 && k < f1;
            let ok = if inside {
                if s.kind == SegmentKind::Transfer {
                    // the carried object's grasp is the TCP→object transform at the pick
                    let tcp = coll.tcp_world(&w[0]);
                    let c = Carried {
                        tcp_to_object: tcp.inverse().mul_pose(&p.objects[o].start_pose),
                        ..carried.clone()
                    };
                    edge_free(&w[k], &w[k + 1], 0.005, &coll.exact(&env_full, Some(&c)))
                } else {
                    edge_free(&w[k], &w[k + 1], 0.005, &coll.exact(&env_full, None))
                }
            } else if k == 0 && s.kind == SegmentKind::Transit {
                // the retreat from the previous release
                edge_free(&w[k], &w[k + 1], 0.005, &coll.exact(&env_prev, None))
            } else if s.kind == SegmentKind::Transfer {
                // the lift from the grasp and the set-down at the release, holding the part
                let at: Vec<Pose> = if k == 0 {
                    poses.clone()
                } else {
                    let mut at = poses.clone();
                    at[o] = fin[o];
                    at
                };
                let env = env_resting(&at);
                edge_free(
                    &w[k],
                    &w[k + 1],
                    0.005,
                    &coll.exact(&env, Some(&held.resting())),
                ) && edge_free(&w[k], &w[k + 1], 0.005, &coll.exact(&env_wo, None))
            } else {
                edge_free(&w[k], &w[k + 1], 0.005, &coll.exact(&env_wo, None))
            };
            if !ok {
                let env = if inside {
                    &env_full
                } else if k == 0 {
                    &env_prev
                } else {
                    &env_wo
                };
                for t in 0..=100 {
                    let q = tandem_robot::trajectory::lerp(&w[k], &w[k + 1], t as f64 / 100.0);
                    if coll.in_collision(&q, env, None) {
                        let bodies = coll.bodies(&q);
                        for (ci, b) in bodies.iter().enumerate() {
                            for (e, eb) in env.bodies.iter().enumerate() {
                                if b.intersects(eb) {
                                    eprintln!("t {t}: capsule {ci} hits body {e}");
                                }
                            }
                            if env.table.iter().any(|tb| b.intersects(tb)) {
                                eprintln!("t {t}: capsule {ci} hits table");
                            }
                        }
                        for (i, j) in robot.self_collision_index_pairs() {
                            if bodies[i].intersects(&bodies[j]) {
                                eprintln!("t {t}: self {i} {j}");
                            }
                        }
                        break;
                    }
                }
                eprintln!("path {:?} free_space {:?}", w, s.free_space);
            }
            assert!(
                ok,
                "segment {:?} of {} collides on edge {k}",
                s.kind, s.object
            );
        }
        if s.kind == SegmentKind::Transfer {
            poses[o] = fin[o];
            prev = Some(o);
        }
    }
    let _ = default_grasp;
}
