#![allow(clippy::unwrap_used)]
mod common;

use common::*;
use glam::DVec3;
use tandem_hull::check::{check_contains, check_mesh};
use tandem_hull::{try_convex_hull, Degeneracy, HullError};

fn assert_valid(points: &[DVec3]) -> tandem_hull::Hull {
    let h = try_convex_hull(points).expect("hull");
    check_mesh(&h).expect("mesh");
    check_contains(&h, points).expect("contains");
    assert!(h.volume_m3 >= 0.0);
    h
}

#[test]
fn unit_cube_corners() {
    let mut pts = Vec::new();
    for i in 0..8 {
        pts.push(DVec3::new(
            (i & 1) as f64,
            ((i >> 1) & 1) as f64,
            ((i >> 2) & 1) as f64,
        ));
    }
    let h = assert_valid(&pts);
    assert_eq!(h.vertices.len(), 8);
    assert_eq!(h.faces.len(), 12);
    assert!((h.volume_m3 - 1.0).abs() < 1e-15);
}

#[test]
fn random_clouds_are_valid() {
    for seed in 0..5 {
        assert_valid(&cube(2000, seed));
        assert_valid(&sphere(2000, seed));
        assert_valid(&gaussian(2000, seed));
    }
}

#[test]
fn grid_has_only_corner_vertices() {
    let h = assert_valid(&grid(7));
    assert_eq!(h.vertices.len(), 8);
    assert!((h.volume_m3 - 1.5f64.powi(3)).abs() < 1e-12);
}

#[test]
fn coplanar_faces_have_only_corner_vertices() {
    let pts = coplanar_faces(9, 3);
    let h = assert_valid(&pts);
    assert_eq!(h.vertices.len(), 8);
    assert!((h.volume_m3 - 1.0).abs() < 1e-12);
}

#[test]
fn duplicates_are_one_vertex() {
    let pts = with_duplicates(cube(500, 9));
    let h = assert_valid(&pts);
    let single = assert_valid(&cube(500, 9));
    assert_eq!(h.vertices.len(), single.vertices.len());
    assert_eq!(h.volume_m3, single.volume_m3);
}

#[test]
fn degenerate_inputs_are_reported() {
    let deg = |pts: &[DVec3]| match try_convex_hull(pts) {
        Err(HullError::Degenerate(d)) => d,
        other => panic!("expected degenerate, got {other:?}"),
    };
    assert_eq!(deg(&[]), Degeneracy::Empty);
    assert_eq!(deg(&[DVec3::ONE]), Degeneracy::Coincident);
    assert_eq!(deg(&[DVec3::ONE; 5]), Degeneracy::Coincident);
    assert_eq!(deg(&[DVec3::ZERO, DVec3::ONE]), Degeneracy::Collinear);
    let line: Vec<_> = (0..50).map(|i| DVec3::splat(i as f64 * 0.1)).collect();
    assert_eq!(deg(&line), Degeneracy::Collinear);
    assert_eq!(
        deg(&[DVec3::ZERO, DVec3::X, DVec3::Y]),
        Degeneracy::Coplanar
    );
    let plane: Vec<_> = cube(300, 1)
        .into_iter()
        .map(|p| DVec3::new(p.x, p.y, 0.5))
        .collect();
    assert_eq!(deg(&plane), Degeneracy::Coplanar);
    // A tilted plane through exactly representable points: z = x + 2y.
    let tilted: Vec<_> = (0..20)
        .flat_map(|i| {
            (0..20).map(move |j| DVec3::new(i as f64, j as f64, i as f64 + 2.0 * j as f64))
        })
        .collect();
    assert_eq!(deg(&tilted), Degeneracy::Coplanar);
}

#[test]
fn non_finite_is_an_error() {
    let mut pts = cube(100, 2);
    pts[17].y = f64::NAN;
    assert!(matches!(
        try_convex_hull(&pts),
        Err(HullError::NonFinite { index: 17, .. })
    ));
    pts[17].y = f64::INFINITY;
    assert!(matches!(
        try_convex_hull(&pts),
        Err(HullError::NonFinite { index: 17, .. })
    ));
}

#[test]
fn tiny_and_huge_coordinates() {
    for scale in [1e-150, 1e-30, 1e-9, 1e9, 1e30, 1e150] {
        let pts: Vec<_> = sphere(1000, 4).into_iter().map(|p| p * scale).collect();
        let h = assert_valid(&pts);
        let unit = assert_valid(&sphere(1000, 4));
        assert_eq!(h.input_index, unit.input_index, "scale {scale}");
        assert_eq!(h.faces, unit.faces, "scale {scale}");
        let v = h.volume_m3 / scale.powi(3);
        if v.is_finite() && v > 0.0 {
            assert!((v / unit.volume_m3 - 1.0).abs() < 1e-12, "scale {scale}");
        }
    }
    // A small cloud far from the origin.
    let pts: Vec<_> = cube(1000, 5)
        .into_iter()
        .map(|p| p * 1e-3 + DVec3::splat(1e6))
        .collect();
    assert_valid(&pts);
}

#[test]
fn nearly_coplanar_slab() {
    // Points within a few ulps of a plane: the exact predicates must still give a valid hull.
    let mut r = rng(11);
    use rand::Rng;
    let mut pts: Vec<DVec3> = (0..3000)
        .map(|_| {
            let x: f64 = r.random_range(0.0..1.0);
            let y: f64 = r.random_range(0.0..1.0);
            let z = 0.1 * x + 0.3 * y;
            DVec3::new(x, y, f64::from_bits(z.to_bits() + r.random_range(0..4)))
        })
        .collect();
    pts.push(DVec3::new(0.5, 0.5, 2.0));
    assert_valid(&pts);
}

#[test]
fn deterministic() {
    let pts = gaussian(5000, 8);
    let a = try_convex_hull(&pts).unwrap();
    let b = try_convex_hull(&pts).unwrap();
    assert_eq!(a, b);
}

#[test]
fn large_clouds_through_the_prefilter() {
    // Above the prefilter threshold; the hull must still contain every input point.
    assert_valid(&cube(60_000, 21));
    assert_valid(&gaussian(60_000, 22));
    assert_valid(&with_duplicates(cube(30_000, 23)));
    assert_valid(&grid(20));
}
