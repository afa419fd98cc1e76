//! Exact hull vs qhull (scipy.spatial.ConvexHull) as an independent oracle. Needs python3 with
//! numpy and scipy (installed by the project's setup); fails, never skips, without them.
#![allow(clippy::unwrap_used)]
mod common;

use common::*;
use glam::DVec3;
use std::io::Write;
use std::path::Path;
use std::process::Command;
use tandem_hull::check::{check_contains, check_mesh};
use tandem_hull::try_convex_hull;

fn write_f64(path: &Path, pts: &[DVec3]) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for p in pts {
        for c in p.to_array() {
            f.write_all(&c.to_le_bytes()).unwrap();
        }
    }
}

fn sorted_coords(pts: impl Iterator<Item = DVec3>) -> Vec<[u64; 3]> {
    let mut v: Vec<[u64; 3]> = pts.map(|p| p.to_array().map(f64::to_bits)).collect();
    v.sort_unstable();
    v.dedup();
    v
}

#[test]
fn exact_hull_matches_qhull() {
    let clouds: Vec<(&str, Vec<DVec3>)> = vec![
        ("cube", cube(20_000, 101)),
        ("sphere", sphere(5_000, 102)),
        ("gaussian", gaussian(20_000, 103)),
        ("coplanar", coplanar_faces(12, 104)),
        ("grid", grid(8)),
        ("duplicates", with_duplicates(gaussian(3_000, 105))),
        ("small", cube(10, 106)),
        (
            "offset",
            cube(5_000, 107)
                .into_iter()
                .map(|p| p * 1e-3 + DVec3::new(1e4, -2e4, 3e4))
                .collect(),
        ),
    ];
    let dir = tempfile::tempdir().unwrap();
    let files: Vec<_> = clouds
        .iter()
        .map(|(name, pts)| {
            let path = dir.path().join(format!("{name}.f64"));
            write_f64(&path, pts);
            path
        })
        .collect();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/qhull_oracle.py");
    let out = Command::new("python3")
        .arg(&script)
        .args(&files)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 for the qhull oracle: {e}"));
    assert!(
        out.status.success(),
        "qhull oracle failed (scipy is required; install with 'pip install scipy numpy'): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), clouds.len());
    for ((name, pts), line) in clouds.iter().zip(lines) {
        let oracle: serde_json::Value = serde_json::from_str(line).unwrap();
        let h = try_convex_hull(pts).unwrap();
        check_mesh(&h).unwrap_or_else(|e| panic!("{name}: {e}"));
        check_contains(&h, pts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let theirs = sorted_coords(
            oracle["vertices"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| pts[v.as_u64().unwrap() as usize]),
        );
        let ours = sorted_coords(h.vertices.iter().copied());
        assert_eq!(
            ours.len(),
            theirs.len(),
            "{name}: vertex count ours {} qhull {}",
            ours.len(),
            theirs.len()
        );
        assert_eq!(ours, theirs, "{name}: vertex sets differ");
        let v = oracle["volume"].as_f64().unwrap();
        let rel = (h.volume_m3 - v).abs() / v;
        assert!(
            rel <= 1e-9,
            "{name}: volume ours {} qhull {v} (rel {rel:e})",
            h.volume_m3
        );
    }
}
