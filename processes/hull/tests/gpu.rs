//! The GPU path against the CPU path. Needs a wgpu adapter: on machines without a GPU,
//! Mesa's lavapipe (`apt-get install mesa-vulkan-drivers libvulkan1`, done by tools/setup.sh).
//! Without an adapter these tests fail, saying so: they never pass silently.
#![allow(clippy::unwrap_used, clippy::expect_used)]
mod common;

use common::*;
use glam::DVec3;
use tandem_hull::check::check_mesh;
use tandem_hull::*;

fn gpu() -> GpuContext {
    match GpuContext::try_new() {
        Ok(g) => {
            eprintln!("GPU adapter: {}", g.adapter_name());
            g
        }
        Err(e) => panic!(
            "no GPU adapter, so the GPU path is untested: {e}. \
             Install Mesa's lavapipe (tools/setup.sh does) or run on a machine with a GPU."
        ),
    }
}

fn clouds() -> Vec<(&'static str, Vec<DVec3>)> {
    let mut dup = cube(2000, 3);
    dup.extend(dup.clone());
    let mut signed_zero = cube(500, 4);
    for p in signed_zero.iter_mut().step_by(3) {
        p.x = if p.y > 0.0 { 0.0 } else { -0.0 };
    }
    vec![
        ("cube", cube(20_000, 1)),
        ("gaussian", gaussian(20_000, 2)),
        ("duplicates", dup),
        ("signed zeros", signed_zero),
        ("one point", vec![DVec3::new(0.1, -0.2, 0.3)]),
    ]
}

#[test]
fn gpu_and_cpu_cluster_extremes_agree_bit_for_bit() {
    let g = gpu();
    for (name, pts) in clouds() {
        for cell in [0.5, 0.1, 0.013] {
            let cpu = try_cluster(&pts, cell).unwrap();
            let gpu = g.try_cluster(&pts, cell).unwrap();
            assert_eq!(cpu.kept, gpu.kept, "{name}, cell {cell}");
            assert_eq!(cpu.offset_m.to_bits(), gpu.offset_m.to_bits(), "{name}");
            assert_eq!(cpu.cells, gpu.cells, "{name}");
        }
    }
}

#[test]
fn gpu_padded_hull_has_the_cpu_guarantees() {
    let g = gpu();
    for (name, pts) in clouds() {
        let params = PaddingParams {
            radius_m: 0.05,
            cell_m: Some(0.1),
            sphere_directions: 32,
        };
        let gpu = try_padded_hull_gpu(&g, &pts, &params).unwrap();
        let cpu = try_padded_hull(&pts, &params).unwrap();
        check_mesh(&gpu.hull).unwrap();
        for p in &pts {
            for pl in &gpu.hull.planes {
                assert!(pl.distance_m(*p) <= -0.05 + 1e-12, "{name}: not padded");
            }
        }
        // The apex rounds hand Quickhull another subset, so coplanar facets (the padding's
        // parallelograms) may be triangulated otherwise: same vertices, same volume.
        assert_eq!(sorted_vertices(&gpu.hull), sorted_vertices(&cpu.hull), "{name}: vertices");
        assert_eq!(gpu.hull.input_index, cpu.hull.input_index, "{name}: vertex indices");
        assert!(((gpu.hull.volume_m3 - cpu.hull.volume_m3) / cpu.hull.volume_m3).abs() < 1e-12, "{name}: volume");
        assert_eq!(
            (gpu.radius_m, gpu.effective_radius_m, gpu.cluster_offset_m, gpu.cells, gpu.kept_points),
            (cpu.radius_m, cpu.effective_radius_m, cpu.cluster_offset_m, cpu.cells, cpu.kept_points),
            "{name}"
        );
    }
    let err = g.try_cluster(&[DVec3::new(f64::NAN, 0.0, 0.0)], 0.1);
    assert!(matches!(err, Err(HullError::NonFinite { .. })));
}

fn sorted_vertices(h: &Hull) -> Vec<[u64; 3]> {
    let mut v: Vec<[u64; 3]> = h.vertices.iter().map(|p| p.to_array().map(f64::to_bits)).collect();
    v.sort_unstable();
    v
}

#[test]
fn gpu_apex_rounds_give_the_exact_hull() {
    let g = gpu();
    let mut far = cube(20_000, 9);
    for p in &mut far {
        *p = *p * 1e-7 + DVec3::new(1e3, -2e3, 5e2);
    }
    let cases = vec![
        ("cube 100k", cube(100_000, 5)),
        ("gaussian 50k", gaussian(50_000, 6)),
        ("sphere 20k", sphere(20_000, 7)),
        ("coplanar faces", coplanar_faces(60, 8)),
        ("grid", grid(20)),
        ("duplicates", with_duplicates(cube(10_000, 10))),
        ("tiny cube far from the origin", far),
        ("small (CPU only)", cube(500, 11)),
    ];
    for (name, pts) in cases {
        let cpu = try_convex_hull(&pts).unwrap();
        let (gpu, stats) = g.try_convex_hull_stats(&pts).unwrap();
        check_mesh(&gpu).unwrap_or_else(|e| panic!("{name}: {e}"));
        tandem_hull::check::check_contains(&gpu, &pts).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(gpu.input_index, cpu.input_index, "{name}: the same extreme points");
        assert_eq!(sorted_vertices(&gpu), sorted_vertices(&cpu), "{name}");
        assert!(((gpu.volume_m3 - cpu.volume_m3) / cpu.volume_m3).abs() < 1e-12, "{name}: volume");
        if pts.len() >= 4096 {
            assert!(stats.rounds >= 1, "{name}: the GPU rounds ran");
        }
        if name.starts_with("cube 100k") {
            // nearly every point of a filled cube is culled on the GPU
            assert!(stats.final_points * 20 < pts.len(), "{name}: {stats:?}");
        }
        eprintln!("{name}: {} points, {stats:?}", pts.len());
    }
    let bad = g.try_convex_hull(&[DVec3::ZERO, DVec3::new(0.0, f64::NAN, 0.0)]);
    assert!(matches!(bad, Err(HullError::NonFinite { .. })));
    let flat = g.try_convex_hull(&grid(20).into_iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect::<Vec<_>>());
    assert!(matches!(flat, Err(HullError::Degenerate(_))), "{flat:?}");
}
