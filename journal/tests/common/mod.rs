#![allow(dead_code)]
use tandem_journal::scene::load_bundled_scene;
use tandem_journal::{Scene, State};

pub fn gear_train() -> Scene {
    load_bundled_scene("gear-train").expect("bundled gear-train scene loads")
}

pub fn state(scene: &Scene) -> State {
    State::new(scene)
}
