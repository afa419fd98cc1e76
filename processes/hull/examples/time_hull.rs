//! Quick timing of the exact hull on generated clouds (the benchmark proper is tools/bench-hull).
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let cube: Vec<DVec3> = (0..n)
        .map(|_| {
            DVec3::new(
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
            )
        })
        .collect();
    let sphere: Vec<DVec3> = (0..n)
        .map(|_| loop {
            let p = DVec3::new(
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
            );
            let l = p.length();
            if l > 0.1 && l <= 1.0 {
                break p / l;
            }
        })
        .collect();
    for (name, pts) in [
        ("cube", &cube),
        ("cube", &cube),
        ("cube", &cube),
        ("sphere", &sphere),
    ] {
        let t = Instant::now();
        let h = tandem_hull::try_convex_hull(pts);
        let dt = t.elapsed().as_secs_f64();
        match h {
            Ok(h) => println!(
                "{name}: {} vertices {} faces volume {:.9} in {:.1} ms",
                h.vertices.len(),
                h.faces.len(),
                h.volume_m3,
                dt * 1e3
            ),
            Err(e) => println!("{name}: {e}"),
        }
        let t = Instant::now();
        let h = tandem_hull::try_padded_hull(pts, &tandem_hull::PaddingParams::new(0.02));
        let dt = t.elapsed().as_secs_f64();
        match h {
            Ok(p) => println!(
                "{name} padded: {} vertices {} faces, kept {} of {}, cells {}, offset {:.4} m, in {:.1} ms",
                p.hull.vertices.len(),
                p.hull.faces.len(),
                p.kept_points,
                pts.len(),
                p.cells,
                p.cluster_offset_m,
                dt * 1e3
            ),
            Err(e) => println!("{name} padded: {e}"),
        }
    }
}
