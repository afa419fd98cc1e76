#![allow(clippy::unwrap_used)]
mod common;

use common::*;
use glam::DVec3;
use tandem_hull::check::check_mesh;
use tandem_hull::{try_cluster, try_padded_hull, Hull, HullError, PaddingParams, SpherePolyhedron};

/// Every ball `B(p, r)` lies inside the hull: `p` is at least `r` below every face plane.
fn assert_balls_inside(h: &Hull, points: &[DVec3], r: f64) {
    for (i, p) in points.iter().enumerate() {
        for (f, pl) in h.planes.iter().enumerate() {
            let d = pl.distance_m(*p);
            assert!(
                d <= -r + 1e-12 * (1.0 + p.abs().max_element()),
                "point {i} is {d} from face {f}, radius {r}"
            );
        }
    }
}

#[test]
fn sphere_polyhedron_circumscribes() {
    for n in [12, 48, 200] {
        let s = SpherePolyhedron::try_new(n).unwrap();
        let h = tandem_hull::try_convex_hull(&s.vertices).unwrap();
        for pl in &h.planes {
            assert!(pl.offset_m >= 1.0, "{n}: face at {}", pl.offset_m);
        }
        assert!(s.cone_radius_rad > 0.0 && s.cone_radius_rad < 1.2);
    }
    assert!(SpherePolyhedron::try_new(4).is_err());
}

#[test]
fn clustering_keeps_extremes_and_measures_offset() {
    let pts = cube(20_000, 3);
    let c = try_cluster(&pts, 0.25).unwrap();
    assert!(c.kept.len() < pts.len());
    assert!(c.offset_m <= 0.25 * 3f64.sqrt());
    assert!(c.cells <= 512);
    let all = try_cluster(&pts, 1e-9).unwrap();
    assert_eq!(all.kept.len(), pts.len());
    assert_eq!(all.offset_m, 0.0);
}

#[test]
fn padded_contains_every_padded_point() {
    for (name, pts) in [
        ("cube", cube(20_000, 1)),
        ("sphere", sphere(5_000, 2)),
        ("gaussian", gaussian(10_000, 3)),
        ("grid", grid(9)),
        ("duplicates", with_duplicates(cube(2_000, 4))),
    ] {
        for (r, cell) in [(0.05, None), (0.2, Some(0.3)), (0.01, Some(0.002))] {
            let params = PaddingParams {
                radius_m: r,
                cell_m: cell,
                sphere_directions: 48,
            };
            let p = try_padded_hull(&pts, &params).unwrap();
            check_mesh(&p.hull).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_balls_inside(&p.hull, &pts, r);
            assert!(p.effective_radius_m >= r);
        }
    }
}

#[test]
fn padded_degenerate_inputs_give_3d_hulls() {
    let r = 0.1;
    let cases: Vec<Vec<DVec3>> = vec![
        vec![DVec3::new(1.0, 2.0, 3.0)],
        vec![DVec3::ZERO, DVec3::X],
        (0..100).map(|i| DVec3::splat(i as f64 * 0.01)).collect(),
        cube(500, 5)
            .into_iter()
            .map(|p| DVec3::new(p.x, p.y, 0.0))
            .collect(),
    ];
    for (ci, pts) in cases.into_iter().enumerate() {
        eprintln!("case {ci}");
        let p = try_padded_hull(&pts, &PaddingParams::new(r)).unwrap();
        check_mesh(&p.hull).unwrap();
        assert_balls_inside(&p.hull, &pts, r);
        assert!(p.hull.volume_m3 > 0.0);
    }
}

#[test]
fn padded_rejects_bad_parameters() {
    let pts = cube(10, 1);
    assert!(matches!(
        try_padded_hull(&pts, &PaddingParams::new(0.0)),
        Err(HullError::InvalidParameter(_))
    ));
    assert!(matches!(
        try_padded_hull(&pts, &PaddingParams::new(f64::NAN)),
        Err(HullError::InvalidParameter(_))
    ));
    assert!(matches!(
        try_padded_hull(&[], &PaddingParams::new(0.1)),
        Err(HullError::Degenerate(_))
    ));
    let mut bad = pts.clone();
    bad[3].x = f64::NAN;
    assert!(matches!(
        try_padded_hull(&bad, &PaddingParams::new(0.1)),
        Err(HullError::NonFinite { .. })
    ));
}

#[test]
fn padded_is_not_grossly_larger() {
    // The unit cube padded by r: volume below the cube grown by the effective radius times
    // the polyhedron's circumradius/inradius ratio.
    let pts = grid(5);
    let r = 0.1;
    let p = try_padded_hull(&pts, &PaddingParams::new(r)).unwrap();
    let side = 1.0 + 2.0 * p.effective_radius_m * 1.2;
    assert!(p.hull.volume_m3 < side.powi(3));
    assert!(p.hull.volume_m3 > (1.0f64 + 2.0 * r).powi(3) * 0.8);
}
