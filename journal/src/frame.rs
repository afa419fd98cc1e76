//! The controller frame: what both controllers and the head report at one instant, and the
//! journal's frame record of it. The same type comes from OpenXR (converted to the z-up world
//! at tandem-xr's boundary) and from scripts; the record is written by the one journal writer
//! path ([`crate::JournalWriter::commit_frame`]), in `tandem run` and in tandem-hierarchy.

use serde::{Deserialize, Serialize};

use crate::Pose;

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Hand {
    /// The left controller.
    Left,
    /// The right controller.
    Right,
}

impl Hand {
    /// Both hands, left first (the order in which the grammar reads them within a frame).
    pub const BOTH: [Hand; 2] = [Hand::Left, Hand::Right];

    /// The other hand.
    pub fn other(self) -> Hand {
        match self {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }

    /// `"left"` or `"right"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Hand::Left => "left",
            Hand::Right => "right",
        }
    }

    /// 0 for left, 1 for right.
    pub fn index(self) -> usize {
        match self {
            Hand::Left => 0,
            Hand::Right => 1,
        }
    }
}

/// The digital buttons of one controller. `primary` is A (right) or X (left), `secondary` is
/// B (right) or Y (left).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Buttons {
    /// A on the right controller, X on the left.
    pub primary: bool,
    /// B on the right controller, Y on the left.
    pub secondary: bool,
    /// The thumbstick is pressed in.
    pub thumbstick_click: bool,
    /// The menu button (only the left Quest controller has one; the right reports `false`).
    pub menu: bool,
}

/// Which poses the runtime is tracking this frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tracking {
    /// The aim pose is valid (position and orientation).
    pub aim: bool,
    /// The grip pose is valid.
    pub grip: bool,
}

impl Default for Tracking {
    fn default() -> Self {
        Self { aim: true, grip: true }
    }
}

/// One controller at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandFrame {
    /// The aim pose in the world: the selection ray starts at its position and runs along its
    /// local −z axis (OpenXR's aim convention, kept through the y-up → z-up change).
    pub aim: Pose,
    /// The grip pose in the world: where the hand is; held things move rigidly with it.
    pub grip: Pose,
    /// Trigger value, 0 (released) to 1 (fully pressed).
    pub trigger: f64,
    /// Squeeze (grip) value, 0 to 1.
    pub squeeze: f64,
    /// Digital buttons.
    pub buttons: Buttons,
    /// Thumbstick direction, each axis −1..1 (x right, y forward).
    pub thumbstick: [f64; 2],
    /// Tracking flags.
    pub tracking: Tracking,
}

impl Default for HandFrame {
    fn default() -> Self {
        Self {
            aim: Pose::IDENTITY,
            grip: Pose::IDENTITY,
            trigger: 0.0,
            squeeze: 0.0,
            buttons: Buttons::default(),
            thumbstick: [0.0, 0.0],
            tracking: Tracking::default(),
        }
    }
}

impl HandFrame {
    /// The selection ray's origin (metres, world).
    pub fn ray_origin(&self) -> glam::DVec3 {
        self.aim.translation
    }

    /// The selection ray's unit direction (world).
    pub fn ray_direction(&self) -> glam::DVec3 {
        (self.aim.rotation * AIM_FORWARD).normalize_or_zero()
    }
}

/// The aim pose's forward axis in its own frame.
pub const AIM_FORWARD: glam::DVec3 = glam::DVec3::new(0.0, 0.0, -1.0);

/// Both controllers and the head at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFrame {
    /// Session time in nanoseconds (script time, or the runtime's display time).
    pub time_ns: u64,
    /// The head (view) pose in the world.
    pub head: Pose,
    /// The left controller.
    pub left: HandFrame,
    /// The right controller.
    pub right: HandFrame,
}

impl ControllerFrame {
    /// One hand's part of the frame.
    pub fn hand(&self, hand: Hand) -> &HandFrame {
        match hand {
            Hand::Left => &self.left,
            Hand::Right => &self.right,
        }
    }

    /// One hand's part of the frame, mutable.
    pub fn hand_mut(&mut self, hand: Hand) -> &mut HandFrame {
        match hand {
            Hand::Left => &mut self.left,
            Hand::Right => &mut self.right,
        }
    }
}

/// One record of the journal's frame channel: the raw frame and the state version (seq) it
/// was interpreted against, so that replaying frames through the grammar reproduces the edits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRecord {
    /// The seq of the hierarchy state the grammar saw for this frame.
    pub state_seq: u64,
    /// The frame.
    pub frame: ControllerFrame,
}

/// A frame that cannot be recorded.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The record could not be encoded.
    #[error("encoding the frame record: {0}")]
    Encode(#[from] serde_json::Error),
    /// A number is NaN or infinite (JSON has no such number; the record would not read back).
    #[error("{field} is not a finite number ({value})")]
    NonFinite {
        /// Which number, e.g. `left.aim.translation`.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

impl HandFrame {
    fn check_finite(&self, side: Hand) -> Result<(), FrameError> {
        let f = |field_left, field_right| if side == Hand::Left { field_left } else { field_right };
        check(f("left.aim.translation", "right.aim.translation"), &self.aim.translation.to_array())?;
        check(f("left.aim.rotation", "right.aim.rotation"), &self.aim.rotation.to_array())?;
        check(f("left.grip.translation", "right.grip.translation"), &self.grip.translation.to_array())?;
        check(f("left.grip.rotation", "right.grip.rotation"), &self.grip.rotation.to_array())?;
        check(f("left.trigger", "right.trigger"), &[self.trigger])?;
        check(f("left.squeeze", "right.squeeze"), &[self.squeeze])?;
        check(f("left.thumbstick", "right.thumbstick"), &self.thumbstick)
    }
}

fn check(field: &'static str, values: &[f64]) -> Result<(), FrameError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(FrameError::NonFinite { field, value }),
        None => Ok(()),
    }
}

impl ControllerFrame {
    /// Every number of the frame is finite (what a record needs).
    pub fn check_finite(&self) -> Result<(), FrameError> {
        check("head.translation", &self.head.translation.to_array())?;
        check("head.rotation", &self.head.rotation.to_array())?;
        self.left.check_finite(Hand::Left)?;
        self.right.check_finite(Hand::Right)
    }
}

impl FrameRecord {
    /// The record as the journal's frame channel stores it (JSON), or why it cannot be.
    pub fn try_to_json(&self) -> Result<Vec<u8>, FrameError> {
        self.frame.check_finite()?;
        Ok(serde_json::to_vec(self)?)
    }
}

/// JSON schema (draft 2020-12) of a [`FrameRecord`], for the journal's frame channel.
pub const FRAME_RECORD_SCHEMA: &str = r##"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "tandem.ControllerFrame",
  "description": "One raw controller frame and the hierarchy seq it was interpreted against. World frame z-up, metres; quaternions [x, y, z, w].",
  "type": "object",
  "additionalProperties": false,
  "required": ["state_seq", "frame"],
  "$defs": {
    "pose": {
      "type": "object",
      "additionalProperties": false,
      "required": ["translation", "rotation"],
      "properties": {
        "translation": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3 },
        "rotation": { "type": "array", "items": { "type": "number" }, "minItems": 4, "maxItems": 4 }
      }
    },
    "hand": {
      "type": "object",
      "additionalProperties": false,
      "required": ["aim", "grip", "trigger", "squeeze", "buttons", "thumbstick", "tracking"],
      "properties": {
        "aim": { "$ref": "#/$defs/pose" },
        "grip": { "$ref": "#/$defs/pose" },
        "trigger": { "type": "number", "minimum": 0, "maximum": 1 },
        "squeeze": { "type": "number", "minimum": 0, "maximum": 1 },
        "buttons": {
          "type": "object",
          "additionalProperties": false,
          "required": ["primary", "secondary", "thumbstick_click", "menu"],
          "properties": {
            "primary": { "type": "boolean", "description": "A (right) or X (left)" },
            "secondary": { "type": "boolean", "description": "B (right) or Y (left)" },
            "thumbstick_click": { "type": "boolean" },
            "menu": { "type": "boolean" }
          }
        },
        "thumbstick": { "type": "array", "items": { "type": "number", "minimum": -1, "maximum": 1 }, "minItems": 2, "maxItems": 2 },
        "tracking": {
          "type": "object",
          "additionalProperties": false,
          "required": ["aim", "grip"],
          "properties": { "aim": { "type": "boolean" }, "grip": { "type": "boolean" } }
        }
      }
    }
  },
  "properties": {
    "state_seq": { "type": "integer", "minimum": 0 },
    "frame": {
      "type": "object",
      "additionalProperties": false,
      "required": ["time_ns", "head", "left", "right"],
      "properties": {
        "time_ns": { "type": "integer", "minimum": 0 },
        "head": { "$ref": "#/$defs/pose" },
        "left": { "$ref": "#/$defs/hand" },
        "right": { "$ref": "#/$defs/hand" }
      }
    }
  }
}"##;
