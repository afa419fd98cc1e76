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
        assert_eq!(gpu, cpu, "{name}: same algorithm, same result");
    }
    let err = g.try_cluster(&[DVec3::new(f64::NAN, 0.0, 0.0)], 0.1);
    assert!(matches!(err, Err(HullError::NonFinite { .. })));
}
