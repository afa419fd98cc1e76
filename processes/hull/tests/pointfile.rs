#![allow(clippy::unwrap_used)]
mod common;

use glam::DVec3;
use tandem_hull::pointfile::*;

#[test]
fn xyz_and_ply_round_trip() {
    let pts = common::gaussian(1000, 7);
    let dir = tempfile::tempdir().unwrap();
    let xyz = dir.path().join("a.xyz");
    try_write_xyz(&xyz, &pts).unwrap();
    assert_eq!(try_read_points(&xyz).unwrap(), pts);
    let ply = dir.path().join("a.PLY");
    try_write_ply(&ply, &pts).unwrap();
    assert_eq!(try_read_points(&ply).unwrap(), pts);
}

#[test]
fn ply_variants() {
    // Big-endian floats with an extra property and a face element before the vertices.
    let mut b = b"ply\nformat binary_big_endian 1.0\ncomment x\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 2\nproperty float x\nproperty float y\nproperty uchar red\nproperty float z\nend_header\n".to_vec();
    b.push(3);
    for i in [0i32, 1, 1] {
        b.extend_from_slice(&i.to_be_bytes());
    }
    for (x, y, z) in [(1.0f32, 2.0f32, 3.0f32), (-1.5, 0.25, 8.0)] {
        b.extend_from_slice(&x.to_be_bytes());
        b.extend_from_slice(&y.to_be_bytes());
        b.push(7);
        b.extend_from_slice(&z.to_be_bytes());
    }
    assert_eq!(
        parse_ply(&b).unwrap(),
        vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(-1.5, 0.25, 8.0)]
    );
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n1 2 3\n4 5 6\n";
    assert_eq!(
        parse_ply(ascii).unwrap(),
        vec![DVec3::new(1.0, 2.0, 3.0), DVec3::new(4.0, 5.0, 6.0)]
    );
    assert!(parse_ply(b"ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nproperty float y\nproperty float z\nend_header\n").is_err());
    assert!(parse_ply(b"nope").is_err());
    assert!(parse_xyz(b"1 2\n").is_err());
    assert_eq!(
        parse_xyz(b"# c\n\n1 2 3 9\n").unwrap(),
        vec![DVec3::new(1.0, 2.0, 3.0)]
    );
}

#[test]
fn mesh_writers() {
    let h = tandem_hull::try_convex_hull(&common::cube(100, 1)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("h.obj");
    try_write_mesh(&obj, &h).unwrap();
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(
        text.lines().filter(|l| l.starts_with("v ")).count(),
        h.vertices.len()
    );
    assert_eq!(
        text.lines().filter(|l| l.starts_with("f ")).count(),
        h.faces.len()
    );
    let stl = dir.path().join("h.stl");
    try_write_mesh(&stl, &h).unwrap();
    assert_eq!(
        std::fs::metadata(&stl).unwrap().len() as usize,
        84 + 50 * h.faces.len()
    );
    assert!(try_write_mesh(&dir.path().join("h.txt"), &h).is_err());
}
