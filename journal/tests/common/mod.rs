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
