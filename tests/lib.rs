//! Shared helpers for the end-to-end tests: the recorded sessions behind
//! `tests/journals/<scene>.mcap`, built through the hierarchy's operations.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use tandem_journal::journal::{JournalOptions, JournalWriter};
use tandem_journal::scene::load_bundled_scene;
use tandem_journal::{Command, GroupId, JournalError, Pose, Scene};

pub mod bins;
pub mod guard;
pub mod rrd_stats;

/// The bundled scenes with a recorded journal each.
pub const SCENES: [&str; 3] = ["gear-train", "plates-and-screw", "fixture"];

/// `tests/journals` in the repository.
pub fn journals_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("journals")
}

/// One step of a recorded session: a command at a session time, and whether it is expected
/// to be refused (refusals are part of the session, but write nothing).
#[derive(Clone, Debug)]
pub struct Step {
    /// Session time in seconds.
    pub time_secs: f64,
    /// The command.
    pub command: Command,
    /// Whether the hierarchy must refuse it.
    pub refused: bool,
}

fn step(time_secs: f64, command: Command) -> Step {
    Step { time_secs, command, refused: false }
}

fn refused(time_secs: f64, command: Command) -> Step {
    Step { time_secs, command, refused: true }
}

fn g(i: u32) -> GroupId {
    GroupId(i)
}

fn at(x: f64, y: f64, z: f64, yaw_deg: f64) -> Pose {
    Pose::new(DVec3::new(x, y, z), DQuat::from_rotation_z(yaw_deg.to_radians()))
}

fn upright(x: f64, y: f64, z: f64) -> Pose {
    Pose::from_translation(DVec3::new(x, y, z))
}

fn create(objs: &[&str]) -> Command {
    Command::CreateGroup { objects: objs.iter().map(|s| s.to_string()).collect() }
}

fn obj_pose(o: &str, p: Pose) -> Command {
    Command::SetObjectPose { object: o.into(), pose: p }
}

/// The session recorded for a bundled scene.
pub fn session(scene: &str) -> Option<Vec<Step>> {
    Some(match scene {
        // The paper's Figure 1: a relative group (input shaft and one gear), an absolute group
        // (output shaft and two gears) nested into it, and its pose then adjusted.
        "gear-train" => vec![
            step(1.0, obj_pose("shaft_in", upright(0.40, 0.05, 0.05))),
            step(2.0, obj_pose("gear_a", upright(0.40, 0.05, 0.02))),
            step(3.0, create(&["shaft_in", "gear_a"])),
            step(4.0, obj_pose("shaft_out", upright(0.45, 0.05, 0.05))),
            step(5.0, obj_pose("gear_b", upright(0.45, 0.05, 0.02))),
            step(6.0, obj_pose("gear_c", upright(0.45, 0.05, 0.04))),
            step(7.0, create(&["shaft_out", "gear_b"])),
            step(8.0, Command::AddObject { group: g(2), object: "gear_c".into() }),
            refused(8.5, Command::AddObject { group: g(1), object: "gear_c".into() }),
            step(9.0, Command::ToggleMode { group: g(2) }),
            step(10.0, Command::Nest { parent: g(1), child: g(2) }),
            refused(10.5, Command::Nest { parent: g(2), child: g(1) }),
            step(11.0, Command::SetGroupPose { group: g(2), pose: at(0.45, 0.052, 0.0367, 15.0) }),
            step(12.0, Command::Undo),
            step(13.0, Command::Redo),
            step(14.0, Command::Export),
            refused(15.0, Command::ToggleMode { group: g(1) }),
        ],
        // Two plates fastened by a screw: grab both plates, then add the screw while holding.
        "plates-and-screw" => vec![
            step(1.0, obj_pose("plate_b", at(0.35, 0.20, 0.012, 0.0))),
            step(2.0, create(&["plate_a", "plate_b"])),
            step(3.0, obj_pose("screw", upright(0.38, 0.20, 0.016))),
            step(4.0, Command::AddObject { group: g(1), object: "screw".into() }),
            refused(4.5, create(&["screw"])),
            step(5.0, Command::ToggleMode { group: g(1) }),
            step(6.0, Command::ToggleMode { group: g(1) }),
            step(7.0, Command::SetGroupPose { group: g(1), pose: at(0.40, 0.25, 0.008, 30.0) }),
            step(8.0, Command::Export),
        ],
        // Three levels: shaft-and-gear pairs, the gear train around them, the fixture assembly.
        "fixture" => vec![
            step(1.0, obj_pose("shaft_1", upright(0.52, 0.08, 0.04))),
            step(1.5, obj_pose("gear_1", upright(0.52, 0.08, 0.02))),
            step(2.0, create(&["shaft_1", "gear_1"])),
            step(3.0, obj_pose("shaft_2", upright(0.5545, 0.08, 0.04))),
            step(3.5, obj_pose("gear_2", upright(0.5545, 0.08, 0.02))),
            step(4.0, create(&["shaft_2", "gear_2"])),
            step(5.0, Command::Wrap { first: g(1), second: g(2) }),
            step(6.0, create(&["fixture_plate"])),
            step(6.5, obj_pose("cover", upright(0.55, 0.10, 0.05))),
            step(7.0, Command::AddObject { group: g(4), object: "cover".into() }),
            step(8.0, Command::ToggleMode { group: g(4) }),
            step(9.0, Command::Nest { parent: g(4), child: g(3) }),
            refused(9.5, Command::Nest { parent: g(1), child: g(4) }),
            step(10.0, Command::ToggleMode { group: g(1) }),
            step(11.0, create(&["gear_2"])).with_refused(),
            step(12.0, Command::DeleteGroup { group: g(2) }),
            step(13.0, Command::Undo),
            step(14.0, Command::Export),
        ],
        _ => return None,
    })
}

impl Step {
    fn with_refused(mut self) -> Self {
        self.refused = true;
        self
    }
}

/// What went wrong recording a session.
#[derive(Debug)]
pub enum RecordError {
    /// The scene does not load.
    Scene(String),
    /// A step had the wrong outcome.
    Step(usize, String),
    /// The journal could not be written.
    Journal(JournalError),
}

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecordError::Scene(e) => write!(f, "scene: {e}"),
            RecordError::Step(i, e) => write!(f, "step {i}: {e}"),
            RecordError::Journal(e) => write!(f, "journal: {e}"),
        }
    }
}

/// Loads a bundled scene.
pub fn scene(name: &str) -> Result<Scene, RecordError> {
    load_bundled_scene(name).map_err(|e| RecordError::Scene(e.to_string()))
}

/// Records the session of a bundled scene into a journal; returns the final state hash.
pub fn record(scene_name: &str, path: &Path) -> Result<String, RecordError> {
    let scene = scene(scene_name)?;
    let steps = session(scene_name).ok_or_else(|| RecordError::Scene(format!("no session for {scene_name}")))?;
    let mut options = JournalOptions { snapshot_interval: 4, ..JournalOptions::default() };
    options.extra_metadata.insert("session".into(), format!("tests/lib.rs session({scene_name:?})"));
    let mut w = JournalWriter::create(path, &scene, options).map_err(RecordError::Journal)?;
    for (i, s) in steps.iter().enumerate() {
        let t = (s.time_secs * 1e9).round() as u64;
        match (w.submit(t, &s.command), s.refused) {
            (Ok(_), false) | (Err(JournalError::Rejected(_)), true) => {}
            (Ok(ev), true) => return Err(RecordError::Step(i, format!("{} was accepted but should be refused", ev.edit))),
            (Err(e), _) => return Err(RecordError::Step(i, e.to_string())),
        }
    }
    let state = w.finish().map_err(RecordError::Journal)?;
    Ok(state.hash_hex())
}
