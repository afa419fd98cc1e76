#![allow(clippy::unwrap_used)]
mod common;

use common::*;
use glam::DVec3;
use std::sync::Arc;
use tandem_hull::check::check_mesh;
use tandem_hull::*;

fn blob(centre: DVec3, seed: u64) -> Vec<DVec3> {
    cube(300, seed)
        .into_iter()
        .map(|p| centre + p * 0.05)
        .collect()
}

fn scene() -> Vec<GroupHullInput> {
    vec![
        GroupHullInput {
            group: 1,
            member_points: blob(DVec3::new(0.0, 0.0, 0.0), 1),
            children: vec![],
        },
        GroupHullInput {
            group: 2,
            member_points: blob(DVec3::new(0.3, 0.0, 0.0), 2),
            children: vec![],
        },
        GroupHullInput {
            group: 3,
            member_points: blob(DVec3::new(0.0, 0.4, 0.0), 3),
            children: vec![1, 2],
        },
        GroupHullInput {
            group: 4,
            member_points: vec![],
            children: vec![3],
        },
        GroupHullInput {
            group: 5,
            member_points: blob(DVec3::new(1.0, 1.0, 0.0), 5),
            children: vec![],
        },
    ]
}

fn pad() -> GroupPadding {
    GroupPadding {
        member_radius_m: 0.02,
        level_step_m: 0.01,
        cell_m: None,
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
        for p in &input.member_points {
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
    edited[1].member_points[0].x += 0.001;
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
        member_points: vec![],
        children: vec![],
    }];
    assert!(matches!(
        cache.try_update(&s, &pad()),
        Err(HullError::GroupTree(_))
    ));
    let mut s = scene();
    s[0].member_points[3].z = f64::NAN;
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
