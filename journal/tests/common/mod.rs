#![allow(dead_code)]
use std::sync::OnceLock;

use tandem_journal::scene::load_bundled_scene;
use tandem_journal::{Scene, State};

/// The bundled gear-train scene, loaded (meshes parsed) once per test binary: the property
/// tests build thousands of journals on it.
pub fn gear_train() -> Scene {
    static SCENE: OnceLock<Scene> = OnceLock::new();
    SCENE.get_or_init(|| load_bundled_scene("gear-train").expect("bundled gear-train scene loads")).clone()
}

pub fn state(scene: &Scene) -> State {
    State::new(scene)
}

/// A scratch folder for tests that write thousands of short-lived journals (the bad-input and
/// property tests): in memory (/dev/shm) where there is one. On ext4, rewriting a file in place
/// starts its writeback at every truncate and close (auto_da_alloc), and those tests spent most
/// of their time in the kernel doing it; what they check is the journal's logic, not the disk
/// (tests/crash.rs and the resume tests keep to the real disk).
pub fn scratch_dir() -> tempfile::TempDir {
    let shm = std::path::Path::new("/dev/shm");
    let dir = if shm.is_dir() { tempfile::Builder::new().prefix("tandem-journal-test").tempdir_in(shm) } else { tempfile::tempdir() };
    dir.expect("a scratch folder")
}
