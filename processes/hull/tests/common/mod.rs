//! Point clouds shared by the integration tests.
#![allow(dead_code)]

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn cube(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = rng(seed);
    (0..n)
        .map(|_| {
            DVec3::new(
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
                r.random_range(-1.0..1.0),
            )
        })
        .collect()
}

pub fn gaussian(n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = rng(seed);
    let mut g = || {
        // Box-Muller.
        let u: f64 = r.random_range(f64::EPSILON..1.0);
        let v: f64 = r.random_range(0.0..1.0);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    (0..n).map(|_| DVec3::new(g(), g(), g())).collect()
}

pub fn sphere(n: usize, seed: u64) -> Vec<DVec3> {
    gaussian(n, seed)
        .into_iter()
        .map(|p| p.normalize_or(DVec3::X))
        .collect()
}

/// Integer grid points in a box: many exactly coplanar and collinear points.
pub fn grid(k: i32) -> Vec<DVec3> {
    let mut v = Vec::new();
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                v.push(DVec3::new(x as f64, y as f64, z as f64) * 0.25);
            }
        }
    }
    v
}

/// A cube's faces sampled on an exact grid plus interior points: coplanar sets on every face.
pub fn coplanar_faces(k: i32, seed: u64) -> Vec<DVec3> {
    let mut r = rng(seed);
    let mut v = Vec::new();
    for i in 0..=k {
        for j in 0..=k {
            let (a, b) = (i as f64 / k as f64, j as f64 / k as f64);
            for p in [
                DVec3::new(a, b, 0.0),
                DVec3::new(a, b, 1.0),
                DVec3::new(a, 0.0, b),
                DVec3::new(a, 1.0, b),
                DVec3::new(0.0, a, b),
                DVec3::new(1.0, a, b),
            ] {
                v.push(p);
            }
        }
    }
    for _ in 0..200 {
        v.push(DVec3::new(
            r.random_range(0.0..1.0),
            r.random_range(0.0..1.0),
            r.random_range(0.0..1.0),
        ));
    }
    v
}

/// A cloud with every point repeated (and a few repeated many times).
pub fn with_duplicates(mut v: Vec<DVec3>) -> Vec<DVec3> {
    let n = v.len();
    for i in 0..n {
        v.push(v[i]);
    }
    for _ in 0..10 {
        v.push(v[0]);
    }
    v
}
