//! The bundled scenes are built into the library: the same scenes as the files in
//! assets/scenes (meshes included), one for each file, without reading the source tree.

use std::path::Path;

use tandem_journal::scene::{bundled_scene_names, load_bundled_scene, Scene};

fn scene_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes")
}

#[test]
fn every_scene_file_is_bundled_and_the_built_in_copy_is_the_same_scene() {
    let mut on_disk: Vec<String> = std::fs::read_dir(scene_dir())
        .expect("assets/scenes")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().expect("stem").to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    let mut bundled: Vec<String> = bundled_scene_names().map(String::from).collect();
    bundled.sort();
    assert_eq!(
        bundled, on_disk,
        "every assets/scenes/*.toml is built in, and nothing else"
    );
    for name in &on_disk {
        let from_file =
            Scene::try_load(&scene_dir().join(format!("{name}.toml"))).expect("the file loads");
        let built_in = load_bundled_scene(name).expect("the built-in copy loads");
        assert_eq!(
            built_in, from_file,
            "{name}: the built-in copy differs from the file"
        );
        assert_eq!(
            built_in.hash_hex().expect("hash"),
            from_file.hash_hex().expect("hash")
        );
    }
    // the mesh of plates-and-screw came from the built-in bytes
    let screw = load_bundled_scene("plates-and-screw").expect("scene");
    assert!(screw
        .objects
        .iter()
        .any(|o| matches!(o.geometry, tandem_journal::geometry::Geometry::Mesh(_))));
}

#[test]
fn an_unknown_bundled_name_lists_the_bundled_scenes() {
    let e = load_bundled_scene("gear-trian").expect_err("no such scene");
    let text = e.to_string();
    assert!(
        text.contains("\"gear-trian\"")
            && text.contains("gear-train, plates-and-screw, fixture")
            && text.contains(".toml"),
        "{text}"
    );
}
