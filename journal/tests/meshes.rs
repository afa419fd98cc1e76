//! Triangle meshes load from STL, OBJ and glTF, scaled, and bad files give clear errors.

use std::io::Write;

use tandem_journal::geometry::TriMesh;

/// A unit tetrahedron, counter-clockwise outward.
fn tetra() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    (
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    )
}

fn check(mesh: &TriMesh, scale: f64) {
    assert_eq!(mesh.triangles.len(), 4);
    let v = mesh.volume_m3();
    let want = scale.powi(3) / 6.0;
    assert!((v - want).abs() < 1e-9 * want.max(1e-12), "volume {v}, want {want}");
}

#[test]
fn stl_obj_and_gltf_load() {
    let dir = tempfile::tempdir().expect("dir");
    let (verts, tris) = tetra();
    // STL (binary), via stl_io
    let stl = dir.path().join("t.stl");
    let faces: Vec<stl_io::Triangle> = tris
        .iter()
        .map(|t| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
            vertices: t.map(|i| stl_io::Vertex::new(verts[i as usize])),
        })
        .collect();
    let mut f = std::fs::File::create(&stl).expect("create");
    stl_io::write_stl(&mut f, faces.iter()).expect("write stl");
    check(&TriMesh::try_load(&stl, 0.001).expect("stl loads"), 0.001);
    // OBJ
    let obj = dir.path().join("t.obj");
    let mut f = std::fs::File::create(&obj).expect("create");
    for v in &verts {
        writeln!(f, "v {} {} {}", v[0], v[1], v[2]).expect("write");
    }
    for t in &tris {
        writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).expect("write");
    }
    drop(f);
    check(&TriMesh::try_load(&obj, 1.0).expect("obj loads"), 1.0);
    // glTF with an external binary buffer
    let mut bin = Vec::new();
    for v in &verts {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    let index_offset = bin.len();
    for t in &tris {
        for i in t {
            bin.extend_from_slice(&(*i as u16).to_le_bytes());
        }
    }
    std::fs::write(dir.path().join("t.bin"), &bin).expect("bin");
    let gltf = format!(
        r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "buffers":[{{"uri":"t.bin","byteLength":{len}}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":{io}}},{{"buffer":0,"byteOffset":{io},"byteLength":{il}}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,1]}},
                     {{"bufferView":1,"componentType":5123,"count":12,"type":"SCALAR"}}]}}"#,
        len = bin.len(),
        io = index_offset,
        il = bin.len() - index_offset
    );
    let path = dir.path().join("t.gltf");
    std::fs::write(&path, gltf).expect("gltf");
    check(&TriMesh::try_load(&path, 2.0).expect("gltf loads"), 2.0);
}

#[test]
fn bad_mesh_files_say_what_is_wrong() {
    let dir = tempfile::tempdir().expect("dir");
    let p = dir.path().join("x.ply");
    std::fs::write(&p, "ply").expect("write");
    let e = TriMesh::try_load(&p, 1.0).expect_err("unknown format");
    assert!(e.to_string().contains("unknown mesh format"), "{e}");
    let p = dir.path().join("missing.stl");
    let e = TriMesh::try_load(&p, 1.0).expect_err("missing");
    assert!(e.to_string().contains("missing.stl"), "{e}");
    let p = dir.path().join("bad.obj");
    std::fs::write(&p, "v 0 0 0\nf 1 2 3\n").expect("write");
    assert!(TriMesh::try_load(&p, 1.0).is_err());
    let p = dir.path().join("empty.obj");
    std::fs::write(&p, "# nothing\n").expect("write");
    let e = TriMesh::try_load(&p, 1.0).expect_err("empty");
    assert!(e.to_string().contains("no triangles"), "{e}");
}

#[test]
fn scene_files_with_errors_are_refused_clearly() {
    use tandem_journal::Scene;
    let dir = std::path::Path::new(".");
    let base = "name = \"s\"\n[table]\ncenter_m = [0.4, 0.0]\nsize_m = [1.0, 1.0]\n";
    let cases = [
        ("", "missing field"),
        (&format!("{base}[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"sphere\", radius_m = -1.0 }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0] }}\n"), "radius must be a positive"),
        (&format!("{base}[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"cube\" }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0] }}\n"), "unknown variant `cube`"),
        (&format!("{base}[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"sphere\", radius_m = 1.0 }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0] }}\n[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"sphere\", radius_m = 1.0 }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0] }}\n"), "two objects are named a"),
        (&format!("{base}[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"sphere\", radius_m = 1.0 }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0], quat_xyzw = [0,0,0,3] }}\n"), "norm"),
        (&format!("{base}[[objects]]\nname = \"a\"\ngeometry = {{ kind = \"mesh_file\", path = \"nope.stl\" }}\nmass_kg = 1.0\nstart = {{ position_m = [0,0,0] }}\n"), "nope.stl"),
    ];
    for (text, want) in cases {
        let e = Scene::try_from_toml(text, dir, "test.toml").expect_err("refused");
        assert!(e.to_string().contains(want), "{e} (wanted {want})");
    }
}

#[test]
fn bundled_scenes_load() {
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let s = tandem_journal::scene::load_bundled_scene(name).expect("loads");
        assert_eq!(s.name, name);
        for o in &s.objects {
            let m = o.geometry.try_tessellate().expect("tessellates");
            assert!(m.volume_m3() > 0.0, "{}: volume {}", o.name, m.volume_m3());
        }
    }
}
