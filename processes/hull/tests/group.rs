#![allow(clippy::unwrap_used)]
mod common;

use common::*;
use glam::DVec3;
use std::sync::Arc;
use tandem_hull::check::check_mesh;
use tandem_hull::*;
use tandem_journal::Pose;

fn blob(centre: DVec3, seed: u64) -> Vec<DVec3> {
    cube(300, seed)
        .into_iter()
        .map(|p| centre + p * 0.05)
        .collect()
}

fn member(points: Vec<DVec3>) -> Vec<MemberGeometry> {
    vec![MemberGeometry {
        points_m: points.into(),
        pose: Pose::IDENTITY,
    }]
}

fn world(g: &GroupHullInput) -> Vec<DVec3> {
    g.members
        .iter()
        .flat_map(|m| m.points_m.iter().map(|&p| m.pose.transform_point(p)))
        .collect()
}

fn scene() -> Vec<GroupHullInput> {
    vec![
        GroupHullInput {
            group: 1,
            frame: Pose::IDENTITY,
            members: member(blob(DVec3::new(0.0, 0.0, 0.0), 1)),
            children: vec![],
        },
        GroupHullInput {
            group: 2,
            frame: Pose::IDENTITY,
            members: member(blob(DVec3::new(0.3, 0.0, 0.0), 2)),
            children: vec![],
        },
        GroupHullInput {
            group: 3,
            frame: Pose::IDENTITY,
            members: member(blob(DVec3::new(0.0, 0.4, 0.0), 3)),
            children: vec![1, 2],
        },
        GroupHullInput {
            group: 4,
            frame: Pose::IDENTITY,
            members: vec![],
            children: vec![3],
        },
        GroupHullInput {
            group: 5,
            frame: Pose::IDENTITY,
            members: member(blob(DVec3::new(1.0, 1.0, 0.0), 5)),
            children: vec![],
        },
    ]
}

fn pad() -> GroupPadding {
    GroupPadding {
        member_radius_m: 0.02,
        level_step_m: 0.01,
        sphere_directions: 32,
    }
}

#[test]
fn parents_contain_padded_children() {
    let mut cache = HullCache::new();
    let set = cache.try_update(&scene(), &pad()).unwrap();
    assert_eq!(set.recomputed, vec![1, 2, 3, 4, 5]);
    for g in set.hulls.values() {
        check_mesh(&g.hull).unwrap();
        assert_eq!(g.version, 1);
    }
    for (parent, child) in [(3, 1), (3, 2), (4, 3)] {
        let p = &set.hulls[&parent].hull;
        let c = &set.hulls[&child].hull;
        // Every child vertex is at least one level step inside the parent.
        for v in &c.vertices {
            for pl in &p.planes {
                assert!(
                    pl.distance_m(*v) <= -0.01 + 1e-12,
                    "{parent} ⊉ {child} ⊕ step"
                );
            }
        }
    }
    // Members padded by the member radius.
    for input in scene() {
        let h = &set.hulls[&input.group].hull;
        for p in &world(&input) {
            for pl in &h.planes {
                assert!(pl.distance_m(*p) <= -0.02 + 1e-12);
            }
        }
    }
}

#[test]
fn only_changed_groups_and_ancestors_recompute() {
    let mut cache = HullCache::new();
    let first = cache.try_update(&scene(), &pad()).unwrap();
    let again = cache.try_update(&scene(), &pad()).unwrap();
    assert!(again.recomputed.is_empty());
    for (id, g) in &again.hulls {
        assert!(Arc::ptr_eq(&g.hull, &first.hulls[id].hull));
        assert_eq!(g.version, 1);
    }
    // Move one point of group 2: 2, 3 and 4 recompute, 1 and 5 are reused bit for bit.
    let mut edited = scene();
    let mut pts = edited[1].members[0].points_m.to_vec();
    pts[0].x += 0.001;
    edited[1].members[0].points_m = pts.into();
    let after = cache.try_update(&edited, &pad()).unwrap();
    assert_eq!(after.recomputed, vec![2, 3, 4]);
    for id in [1, 5] {
        assert!(Arc::ptr_eq(&after.hulls[&id].hull, &first.hulls[&id].hull));
    }
    for id in [2, 3, 4] {
        assert_eq!(after.hulls[&id].version, 2);
    }
    // Children order does not matter.
    let mut reordered = edited.clone();
    reordered[2].children = vec![2, 1];
    assert!(cache
        .try_update(&reordered, &pad())
        .unwrap()
        .recomputed
        .is_empty());
}

#[test]
fn tree_errors() {
    let mut cache = HullCache::new();
    let mut s = scene();
    s[0].children = vec![4]; // 4 -> 3 -> 1 -> 4
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let mut s = scene();
    s[4].children = vec![1]; // 1 has two parents
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let mut s = scene();
    s[4].children = vec![99];
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let mut s = scene();
    s.push(s[0].clone());
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let s = vec![GroupHullInput {
        group: 7,
        frame: Pose::IDENTITY,
        members: vec![],
        children: vec![],
    }];
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let mut s = scene();
    let mut pts = s[0].members[0].points_m.to_vec();
    pts[3].z = f64::NAN;
    s[0].members[0].points_m = pts.into();
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::NonFinite { .. })
    ));
    let bad = GroupPadding {
        member_radius_m: -1.0,
        ..pad()
    };
    assert!(matches!(
        cache.try_update(&scene(), &bad),
        Err(HullError::InvalidParameter(_))
    ));
}

/// A gear-like ring (teeth along the rim, two faces), in its own frame.
fn gear(teeth: usize, radius_m: f64) -> Vec<DVec3> {
    let mut v = Vec::new();
    let n = teeth * 8;
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let r = if (i / 4) % 2 == 0 {
            radius_m
        } else {
            radius_m * 0.9
        };
        for z in [-0.005, 0.005] {
            v.push(DVec3::new(r * a.cos(), r * a.sin(), z));
        }
    }
    v
}

#[test]
fn rotated_members_are_padded_and_geometry_is_hulled_once() {
    let g: std::sync::Arc<[DVec3]> = gear(20, 0.03).into();
    let shaft: std::sync::Arc<[DVec3]> = gear(16, 0.006)
        .into_iter()
        .map(|p| DVec3::new(p.x, p.y, p.z * 20.0))
        .collect::<Vec<_>>()
        .into();
    let pose = |angle: f64, axis: DVec3, t: DVec3| Pose {
        rotation: glam::DQuat::from_axis_angle(axis.normalize(), angle),
        translation: t,
    };
    let mut groups = vec![
        GroupHullInput {
            group: 1,
            frame: Pose::IDENTITY,
            members: vec![
                MemberGeometry {
                    points_m: shaft.clone(),
                    pose: pose(
                        std::f64::consts::FRAC_PI_2,
                        DVec3::X,
                        DVec3::new(0.3, -0.35, 0.006),
                    ),
                },
                MemberGeometry {
                    points_m: g.clone(),
                    pose: pose(
                        0.3,
                        DVec3::new(0.1, 0.2, 1.0),
                        DVec3::new(0.48, -0.36, 0.005),
                    ),
                },
            ],
            children: vec![2],
        },
        GroupHullInput {
            group: 2,
            frame: Pose::IDENTITY,
            members: vec![
                MemberGeometry {
                    points_m: shaft.clone(),
                    pose: pose(
                        std::f64::consts::FRAC_PI_2,
                        DVec3::X,
                        DVec3::new(0.3, -0.22, 0.006),
                    ),
                },
                MemberGeometry {
                    points_m: g.clone(),
                    pose: pose(0.7, DVec3::Z, DVec3::new(0.48, -0.24, 0.005)),
                },
                MemberGeometry {
                    points_m: g.clone(),
                    pose: pose(
                        -0.2,
                        DVec3::new(1.0, 1.0, 1.0),
                        DVec3::new(0.48, -0.14, 0.005),
                    ),
                },
            ],
            children: vec![],
        },
    ];
    let p = pad();
    let mut cache = HullCache::new();
    for step in 0..6 {
        let set = cache.try_update(&groups, &p).unwrap();
        assert_eq!(
            cache.cached_geometries(),
            2,
            "one hull per distinct geometry"
        );
        if step > 0 {
            assert_eq!(set.recomputed, vec![1, 2]);
        }
        let h1 = &set.hulls[&1].hull;
        let h2 = &set.hulls[&2].hull;
        check_mesh(h1).unwrap();
        check_mesh(h2).unwrap();
        for (g, h, r) in [
            (&groups[1], h2, 0.02),
            (&groups[1], h1, 0.03),
            (&groups[0], h1, 0.02),
        ] {
            for q in world(g) {
                for pl in &h.planes {
                    assert!(
                        pl.distance_m(q) <= -r + 1e-12,
                        "step {step}: point not padded"
                    );
                }
            }
        }
        for v in &h2.vertices {
            for pl in &h1.planes {
                assert!(pl.distance_m(*v) <= -0.01 + 1e-12, "parent ⊉ child ⊕ step");
            }
        }
        // Tight: no hull vertex is farther than the radius plus the polyhedron's excess
        // from the members' geometry.
        let pts = world(&groups[1]);
        for v in &h2.vertices {
            let d = pts
                .iter()
                .map(|q| q.distance(*v))
                .fold(f64::INFINITY, f64::min);
            assert!(d <= 0.02 * 1.3, "vertex {d} m from the members");
        }
        // One edit: move and turn a gear of the inner group.
        let m = &mut groups[1].members[2];
        m.pose.translation.x += 0.001;
        m.pose.rotation = glam::DQuat::from_rotation_z(0.01 * step as f64) * m.pose.rotation;
    }
    // Same inputs, same hulls, bit for bit, from a fresh cache.
    let a = cache.try_update(&groups, &p).unwrap();
    let b = HullCache::new().try_update(&groups, &p).unwrap();
    for (id, g) in &a.hulls {
        assert_eq!(*g.hull, *b.hulls[id].hull);
        assert_eq!(g.fingerprint, b.hulls[id].fingerprint);
    }
    // Bad poses are rejected.
    groups[0].members[0].pose.rotation = glam::DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    assert!(matches!(
        cache.try_update(&groups, &p),
        Err(HullError::InvalidParameter(_))
    ));
}

#[test]
fn queries() {
    let mut pts = Vec::new();
    for i in 0..8 {
        pts.push(DVec3::new(
            (i & 1) as f64,
            ((i >> 1) & 1) as f64,
            ((i >> 2) & 1) as f64,
        ));
    }
    let h = try_convex_hull(&pts).unwrap();
    let hit = ray_hull(&h, DVec3::new(-1.0, 0.5, 0.5), DVec3::X).unwrap();
    assert!((hit.entry_m - 1.0).abs() < 1e-12 && (hit.exit_m - 2.0).abs() < 1e-12);
    let inside = ray_hull(&h, DVec3::splat(0.5), DVec3::Z).unwrap();
    assert!((inside.entry_m + 0.5).abs() < 1e-12 && (inside.exit_m - 0.5).abs() < 1e-12);
    assert!(ray_hull(&h, DVec3::new(-1.0, 2.0, 0.5), DVec3::X).is_none());
    assert!(ray_hull(&h, DVec3::new(2.0, 0.5, 0.5), DVec3::X).is_none());
    assert!(ray_hull(&h, DVec3::new(2.0, 0.5, 0.5), DVec3::ZERO).is_none());
    assert!(contains_point(&h, DVec3::splat(0.5), 0.0));
    assert!(contains_point(&h, DVec3::ONE, 0.0));
    assert!(!contains_point(&h, DVec3::new(1.1, 0.5, 0.5), 0.0));
    let a = [DVec3::splat(0.2), DVec3::splat(0.8)];
    let b = [DVec3::splat(0.2), DVec3::splat(1.8)];
    let c = [DVec3::splat(3.0)];
    let objs = [
        ObjectPoints {
            object: 9,
            points: &a,
        },
        ObjectPoints {
            object: 4,
            points: &b,
        },
        ObjectPoints {
            object: 6,
            points: &c,
        },
        ObjectPoints {
            object: 2,
            points: &[],
        },
    ];
    assert_eq!(objects_inside(&h, &objs, Inside::AllPoints, 0.0), vec![9]);
    assert_eq!(objects_inside(&h, &objs, Inside::AnyPoint, 0.0), vec![4, 9]);
}

/// Brute-force reference: the hull of every point plus every sphere direction at `radius_m`.
fn brute_padded(points: &[DVec3], sphere: &SpherePolyhedron, radius_m: f64) -> Vec<DVec3> {
    points
        .iter()
        .flat_map(|&p| sphere.vertices.iter().map(move |&s| p + s * radius_m))
        .collect()
}

#[test]
fn nested_hulls_equal_the_brute_force_minkowski_sum() {
    // Parents reuse their children's padded vertex pairs at a larger radius; the result must
    // be the same polytope as padding every point by every direction.
    let pad = pad();
    let sphere = SpherePolyhedron::try_new(pad.sphere_directions).unwrap();
    let inputs = scene();
    let set = HullCache::new().try_update(&inputs, &pad).unwrap();
    let pts = |g: usize| world(&inputs[g]);
    let r = |k: f64| pad.member_radius_m + k * pad.level_step_m;
    // Group 3: its members at level 0, children 1 and 2 at level 1.
    let mut g3 = brute_padded(&pts(2), &sphere, r(0.0));
    g3.extend(brute_padded(&[pts(0), pts(1)].concat(), &sphere, r(1.0)));
    // Group 4: no members; group 3's members at level 1, groups 1 and 2 at level 2.
    let mut g4 = brute_padded(&pts(2), &sphere, r(1.0));
    g4.extend(brute_padded(&[pts(0), pts(1)].concat(), &sphere, r(2.0)));
    for (id, points) in [(3u32, g3), (4, g4)] {
        let reference = try_convex_hull(&points).unwrap();
        let ours = &set.hulls[&id].hull;
        let rel = (ours.volume_m3 - reference.volume_m3).abs() / reference.volume_m3;
        assert!(rel < 1e-6, "group {id}: volume off by {rel:e} relative");
        assert_eq!(
            ours.vertices.len(),
            reference.vertices.len(),
            "group {id}: vertex count"
        );
    }
}
