//! Profiles one group-hull update on a gear-like point set (development aid).
use glam::DVec3;
use std::time::Instant;
use tandem_hull::*;

fn gear(c: DVec3, teeth: usize, r: f64) -> Vec<DVec3> {
    let mut v = Vec::new();
    let n = teeth * 20;
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let rr = if (i / 10) % 2 == 0 { r } else { r * 0.9 };
        for z in [-0.005, 0.005] {
            v.push(c + DVec3::new(rr * a.cos(), rr * a.sin(), z));
        }
    }
    v
}

fn main() {
    let pts = gear(DVec3::new(0.48, -0.24, 0.005), 20, 0.02);
    let t = Instant::now();
    for _ in 0..100 {
        let _ = try_convex_hull(&pts);
    }
    println!("exact {} pts: {:.3} ms", pts.len(), t.elapsed().as_secs_f64() * 10.0);
    let t = Instant::now();
    let mut p = None;
    for _ in 0..100 {
        p = Some(try_padded_hull(&pts, &PaddingParams { radius_m: 0.01, cell_m: None, sphere_directions: 32 }));
    }
    println!("padded: {:.3} ms", t.elapsed().as_secs_f64() * 10.0);
    if let Some(Ok(p)) = p {
        println!("kept {} cells {} vertices {}", p.kept_points, p.cells, p.hull.vertices.len());
    }
    let t = Instant::now();
    let c = try_cluster(&pts, 0.005);
    println!("cluster: {:.3} ms {:?}", t.elapsed().as_secs_f64() * 1e3, c.map(|c| c.kept.len()));
}
