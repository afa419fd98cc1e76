//! Scripted sessions: a human-writable timeline of controller actions (docs/scripts.md),
//! played into controller frames at 90 Hz. Aiming actions ("point at gear_a", "grip hull of
//! shaft_in") are resolved when their time comes, against the hierarchy as it is then, using
//! the grammar's own selection rules, so the frames select exactly what the script names.
//! The types of a script are here; `parse` reads one, `play` plays it into frames.

use glam::{DQuat, DVec3};
use tandem_journal::Scene;

use tandem_journal::frame::Hand;

mod parse;
mod play;

pub use play::ScriptPlayer;

/// Frames per second of a scripted session.
pub const FRAME_RATE_HZ: u64 = 90;
/// How long a script runs past its last action, in nanoseconds.
pub const TAIL_NS: u64 = 500_000_000;
/// How long `stick left|right` pushes the thumbstick, in nanoseconds.
pub const STICK_FLICK_NS: u64 = 100_000_000;
/// Default head position (metres): in front of the table, seated.
pub const DEFAULT_HEAD_M: [f64; 3] = [0.45, -0.80, 0.45];
/// Default left hand position (metres).
pub const DEFAULT_LEFT_M: [f64; 3] = [0.35, -0.60, 0.20];
/// Default right hand position (metres).
pub const DEFAULT_RIGHT_M: [f64; 3] = [0.55, -0.60, 0.20];

/// The time of frame `k` of a scripted session, in nanoseconds.
pub fn frame_time_ns(k: u64) -> u64 {
    k * 1_000_000_000 / FRAME_RATE_HZ
}

/// A script that could not be read, parsed or played; it names the line.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The file could not be read.
    #[error("could not read script {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A line is wrong.
    #[error("{origin} line {line}: {message}")]
    Line {
        /// The script's name or path.
        origin: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong, and how to write it instead.
        message: String,
    },
    /// The script names no scene, or the scene does not load.
    #[error("{origin}: {message}")]
    Scene {
        /// The script.
        origin: String,
        /// What is wrong.
        message: String,
    },
}

/// A button the script can press.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// The trigger (value 1 when pressed).
    Trigger,
    /// The grip (squeeze value 1 when pressed).
    Grip,
    /// A or X.
    Primary,
    /// B or Y.
    Secondary,
    /// Menu.
    Menu,
    /// Thumbstick click.
    StickClick,
}

/// What a hand aims at.
#[derive(Clone, Debug, PartialEq)]
pub enum AimTarget {
    /// An object, by name (for the trigger).
    Object(String),
    /// The hull of the object's group, `up` levels above it (for the grip).
    HullOf {
        /// The object.
        object: String,
        /// How many parents up from the object's own group.
        up: u32,
    },
    /// A point in the world.
    Point(DVec3),
}

/// One action of the timeline.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Move the hand to a position, over a duration (0: at once).
    MoveTo {
        /// Target position.
        position: DVec3,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Move the hand by an offset.
    MoveBy {
        /// Offset.
        offset: DVec3,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Turn the hand to an orientation (roll, pitch, yaw in degrees, like scene files).
    TurnTo {
        /// Target orientation.
        rotation: DQuat,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Turn the hand by a world-frame rotation.
    TurnBy {
        /// The rotation.
        rotation: DQuat,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Aim the ray at something.
    Point(AimTarget),
    /// Press a control (and keep it pressed).
    Press(Control),
    /// Release a control.
    Release(Control),
    /// Press a control and release it after a duration.
    HoldFor(Control, u64),
    /// Set the trigger or grip to an analog value.
    SetAnalog(Control, f64),
    /// Push the thumbstick left (−1) or right (+1) briefly.
    Stick(f64),
    /// Lose or regain tracking of the hand.
    Tracking(bool),
    /// Move the head.
    Head(DVec3),
    /// End the session.
    End,
}

/// A timed action and the line it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedAction {
    /// When, in ns of script time.
    pub at_ns: u64,
    /// Which hands (both for `both`).
    pub hands: Vec<Hand>,
    /// What.
    pub action: Action,
    /// 1-based line number in the script.
    pub line: usize,
}

/// A parsed script.
#[derive(Clone, Debug)]
pub struct Script {
    /// The script's name (`name` line, or the file stem).
    pub name: String,
    /// Where it came from (for messages).
    pub origin: String,
    /// The scene as named in the script.
    pub scene_ref: String,
    /// The loaded scene.
    pub scene: Scene,
    /// Initial head position.
    pub head_m: DVec3,
    /// Initial hand positions, left then right.
    pub hands_m: [DVec3; 2],
    /// The timeline, in time order.
    pub actions: Vec<TimedAction>,
    /// When the session ends (ns).
    pub end_ns: u64,
}

