//! `tandem hull --json` prints the hull itself (vertex coordinates and input indices, faces as
//! index triples, volume, area), checked against qhull through scipy.spatial.ConvexHull
//! (scipy 1.17.1 on this machine; installed by tools/setup.sh). Fails, never skips, without
//! python3 and scipy.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// scipy's hull of an .xyz file: input indices of the vertices, simplices (input index
/// triples), volume, area.
const ORACLE: &str = r#"
import json, sys
import numpy as np
from scipy.spatial import ConvexHull
pts = np.loadtxt(sys.argv[1], ndmin=2)
h = ConvexHull(pts)
print(json.dumps({"vertices": sorted(int(v) for v in h.vertices),
                  "simplices": [[int(i) for i in s] for s in h.simplices],
                  "volume": float(h.volume), "area": float(h.area)}))
"#;

fn scipy_hull(points: &Path) -> Value {
    let out = Command::new("python3")
        .args(["-c", ORACLE])
        .arg(points)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 for the scipy oracle: {e}"));
    assert!(
        out.status.success(),
        "the scipy oracle failed (install scipy and numpy: tools/setup.sh): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("oracle JSON")
}

fn tandem_hull(points: &Path, extra: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("hull")
        .arg(points)
        .arg("--json")
        .args(extra)
        .output()
        .expect("tandem hull");
    assert!(
        out.status.success(),
        "tandem hull: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("tandem hull prints JSON")
}

/// Points in general position (no four coplanar): a fixed pseudo-random cloud in a cube.
fn cloud(n: usize) -> Vec<[f64; 3]> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n)
        .map(|_| [next() * 0.3, next() * 0.2 + 0.4, next() * 0.1])
        .collect()
}

fn write_xyz(path: &Path, pts: &[[f64; 3]]) {
    // `{:?}` of an f64 is the shortest text that reads back to the same number
    let text: String = pts
        .iter()
        .map(|p| format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(path, text).expect("write points");
}

fn triple(v: &Value) -> [usize; 3] {
    let a = v.as_array().expect("a face is an array");
    assert_eq!(a.len(), 3, "a face is an index triple: {v}");
    [0, 1, 2].map(|k| a[k].as_u64().expect("index") as usize)
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs())
}

#[test]
fn the_hull_json_is_the_hull_and_matches_scipy() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("cloud.xyz");
    let pts = cloud(2000);
    write_xyz(&path, &pts);
    let ours = tandem_hull(&path, &[]);
    let theirs = scipy_hull(&path);

    assert_eq!(ours["format"], "tandem-hull/1");
    assert_eq!(ours["mode"], "exact");
    assert_eq!(ours["point_count"], 2000);
    let vertices = ours["vertices"]
        .as_array()
        .expect("vertices: an array of coordinates");
    let input_index: Vec<usize> = ours["input_index"]
        .as_array()
        .expect("input_index")
        .iter()
        .map(|i| i.as_u64().expect("index") as usize)
        .collect();
    assert_eq!(vertices.len(), input_index.len());
    assert_eq!(ours["vertex_count"], vertices.len());
    // each vertex is the input point it names, to the bit
    for (v, &i) in vertices.iter().zip(&input_index) {
        let xyz: Vec<f64> = v
            .as_array()
            .expect("[x, y, z]")
            .iter()
            .map(|c| c.as_f64().expect("number"))
            .collect();
        assert_eq!(xyz, pts[i].to_vec(), "vertex of input point {i}");
    }
    // the same hull vertices as qhull
    let theirs_vertices: Vec<usize> = theirs["vertices"]
        .as_array()
        .expect("v")
        .iter()
        .map(|i| i.as_u64().expect("i") as usize)
        .collect();
    let mut ours_sorted = input_index.clone();
    ours_sorted.sort_unstable();
    assert_eq!(ours_sorted, theirs_vertices);
    // in general position the triangles are the facets: the same ones as qhull's simplices
    let faces = ours["faces"].as_array().expect("faces");
    assert_eq!(ours["face_count"], faces.len());
    let ours_faces: BTreeSet<[usize; 3]> = faces
        .iter()
        .map(|f| {
            let mut t = triple(f).map(|k| input_index[k]);
            t.sort_unstable();
            t
        })
        .collect();
    let theirs_faces: BTreeSet<[usize; 3]> = theirs["simplices"]
        .as_array()
        .expect("simplices")
        .iter()
        .map(|f| {
            let mut t = triple(f);
            t.sort_unstable();
            t
        })
        .collect();
    assert_eq!(ours_faces.len(), faces.len(), "no face twice");
    assert_eq!(ours_faces, theirs_faces);
    // faces are counter-clockwise seen from outside: every other hull vertex is behind each
    let p = |k: usize| glam::DVec3::from_array(pts[input_index[k]]);
    for f in faces {
        let [a, b, c] = triple(f);
        let n = (p(b) - p(a)).cross(p(c) - p(a));
        for k in 0..input_index.len() {
            assert!(
                n.dot(p(k) - p(a)) <= 1e-15,
                "face {f} is not outward: vertex {k} is in front of it"
            );
        }
    }
    let (v, a) = (
        ours["volume"].as_f64().expect("volume"),
        ours["area"].as_f64().expect("area"),
    );
    assert!(
        close(v, theirs["volume"].as_f64().expect("volume"), 1e-9),
        "volume {v} vs scipy {}",
        theirs["volume"]
    );
    assert!(
        close(a, theirs["area"].as_f64().expect("area"), 1e-9),
        "area {a} vs scipy {}",
        theirs["area"]
    );
}

#[test]
fn a_cube_with_coplanar_points_has_the_cubes_volume_area_and_corners() {
    // a 3x3x3 grid of a 0.2 m cube: only the 8 corners are vertices; faces are coplanar
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("grid.xyz");
    let pts: Vec<[f64; 3]> = (0..27)
        .map(|i| {
            [
                (i % 3) as f64 * 0.1,
                (i / 3 % 3) as f64 * 0.1,
                (i / 9) as f64 * 0.1,
            ]
        })
        .collect();
    write_xyz(&path, &pts);
    let ours = tandem_hull(&path, &[]);
    let theirs = scipy_hull(&path);
    let mut idx: Vec<u64> = ours["input_index"]
        .as_array()
        .expect("input_index")
        .iter()
        .map(|i| i.as_u64().expect("i"))
        .collect();
    idx.sort_unstable();
    assert_eq!(idx, [0, 2, 6, 8, 18, 20, 24, 26]);
    assert_eq!(serde_json::json!(idx), theirs["vertices"]);
    assert_eq!(
        ours["faces"].as_array().map(Vec::len),
        Some(12),
        "two triangles per square side"
    );
    assert!(
        close(ours["volume"].as_f64().expect("v"), 0.008, 1e-12)
            && close(
                ours["volume"].as_f64().expect("v"),
                theirs["volume"].as_f64().expect("v"),
                1e-12
            )
    );
    assert!(
        close(ours["area"].as_f64().expect("a"), 0.24, 1e-12)
            && close(
                ours["area"].as_f64().expect("a"),
                theirs["area"].as_f64().expect("a"),
                1e-12
            )
    );
}

#[test]
fn a_padded_hull_reports_its_padding_and_no_input_indices() {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("cloud.xyz");
    write_xyz(&path, &cloud(300));
    let exact = tandem_hull(&path, &[]);
    let padded = tandem_hull(&path, &["--padding", "0.01"]);
    assert_eq!(padded["mode"], "padded");
    assert!(
        padded["input_index"].is_null(),
        "a padded hull's vertices are not input points"
    );
    assert_eq!(padded["padding"]["padding_m"], 0.01);
    assert_eq!(
        padded["vertices"].as_array().map(Vec::len),
        padded["vertex_count"].as_u64().map(|n| n as usize)
    );
    // padding by 1 cm adds at least the area times 1 cm to the volume
    let (ve, ae) = (
        exact["volume"].as_f64().expect("v"),
        exact["area"].as_f64().expect("a"),
    );
    assert!(
        padded["volume"].as_f64().expect("v") >= ve + ae * 0.01 * 0.99,
        "{padded}"
    );
}
