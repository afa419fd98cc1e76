//! The session file the OpenXR test runtime (tools/openxr-test-runtime) plays: one sample per
//! display frame, in OpenXR's own conventions (stage space, y up, −z forward, metres, `f32` as
//! the API carries them), and the names of the controller profiles it can play. It is written
//! by `tandem_xr::openxr_space` from a scripted session and read by the runtime, which only
//! serves it back through the OpenXR API: it makes no decision of its own. A crate of its own so
//! that xr reads and writes the format without depending on the runtime.

use serde::{Deserialize, Serialize};

/// The value of [`SessionFile::format`].
pub const FORMAT: &str = "tandem-openxr-test-session/1";
/// The environment variable that names the session file the runtime plays.
pub const SESSION_ENV: &str = "TANDEM_XR_TEST_SESSION";
/// The Oculus Touch profile.
pub const TOUCH_PROFILE: &str = "/interaction_profiles/oculus/touch_controller";
/// The Khronos simple controller profile.
pub const SIMPLE_PROFILE: &str = "/interaction_profiles/khr/simple_controller";
/// `/interaction_profiles/valve/index_controller` (the controllers of Monado's remote driver).
pub const INDEX_PROFILE: &str = "/interaction_profiles/valve/index_controller";
/// `XR_FB_touch_controller_pro`'s profile (Quest Pro controllers, also on a Quest 3 by WiVRn).
pub const TOUCH_PRO_PROFILE: &str = "/interaction_profiles/facebook/touch_controller_pro";
/// `XR_META_touch_controller_plus`'s profile (the Quest 3's Touch Plus controllers).
pub const TOUCH_PLUS_PROFILE: &str = "/interaction_profiles/meta/touch_controller_plus";
/// The controller profiles a session file can play (the rest of the specification's profiles
/// take suggested bindings, but are no controller pair: a gamepad, a headset's buttons).
pub const PLAYABLE_PROFILES: &[&str] = &[
    TOUCH_PROFILE,
    SIMPLE_PROFILE,
    INDEX_PROFILE,
    TOUCH_PRO_PROFILE,
    TOUCH_PLUS_PROFILE,
    "/interaction_profiles/htc/vive_controller",
    "/interaction_profiles/microsoft/motion_controller",
];

/// A pose in stage space, as OpenXR carries it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseF32 {
    /// Metres, stage space (y up).
    pub position: [f32; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
}

impl PoseF32 {
    /// The identity pose.
    pub const IDENTITY: PoseF32 = PoseF32 { position: [0.0; 3], orientation: [0.0, 0.0, 0.0, 1.0] };
}

/// One controller at one display time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandSample {
    /// `/input/aim/pose`.
    pub aim: PoseF32,
    /// `/input/grip/pose`.
    pub grip: PoseF32,
    /// Whether the aim pose is tracked.
    pub aim_valid: bool,
    /// Whether the grip pose is tracked.
    pub grip_valid: bool,
    /// `/input/trigger/value` (Touch); `/input/select/click` is `trigger >= 0.5` (simple).
    pub trigger: f32,
    /// `/input/squeeze/value` (Touch only).
    pub squeeze: f32,
    /// A (right) or X (left).
    pub primary: bool,
    /// B (right) or Y (left).
    pub secondary: bool,
    /// `/input/thumbstick` x (right) and y (forward).
    pub thumbstick: [f32; 2],
    /// `/input/thumbstick/click`.
    pub thumbstick_click: bool,
    /// `/input/menu/click` (left Touch controller; both simple controllers).
    pub menu: bool,
}

/// Everything the runtime reports for one display frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameSample {
    /// The predicted display time `xrWaitFrame` returns, in nanoseconds (> 0).
    pub display_time_ns: i64,
    /// The view (head) pose in stage space.
    pub head: PoseF32,
    /// Left, then right.
    pub hands: [HandSample; 2],
}

/// A whole session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// The interaction profile the runtime's controllers have ([`TOUCH_PROFILE`] or [`SIMPLE_PROFILE`]).
    pub interaction_profile: String,
    /// The reference spaces offered, of `"VIEW"`, `"LOCAL"`, `"STAGE"` (an app falls back to
    /// LOCAL when STAGE is missing). LOCAL and STAGE coincide in this runtime.
    pub reference_spaces: Vec<String>,
    /// `predictedDisplayPeriod`, nanoseconds.
    pub display_period_ns: i64,
    /// The frames, in display-time order; after the last one the session stops.
    pub frames: Vec<FrameSample>,
}

/// Why a session file is unusable.
#[derive(Debug)]
pub struct SessionFileError(pub String);

impl std::fmt::Display for SessionFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SessionFileError {}

impl SessionFile {
    /// Checks the file's own rules: format, profile, spaces, increasing positive times.
    pub fn validate(&self) -> Result<(), SessionFileError> {
        let e = |m: String| Err(SessionFileError(m));
        if self.format != FORMAT {
            return e(format!("format is {:?}, this runtime reads {FORMAT:?}", self.format));
        }
        if !PLAYABLE_PROFILES.contains(&self.interaction_profile.as_str()) {
            return e(format!("interaction_profile {:?}: use one of {}", self.interaction_profile, PLAYABLE_PROFILES.join(", ")));
        }
        for s in &self.reference_spaces {
            if !matches!(s.as_str(), "VIEW" | "LOCAL" | "STAGE") {
                return e(format!("reference space {s:?}: use VIEW, LOCAL or STAGE"));
            }
        }
        if self.display_period_ns <= 0 {
            return e("display_period_ns must be positive".into());
        }
        let mut last = 0i64;
        for (k, f) in self.frames.iter().enumerate() {
            if f.display_time_ns <= last {
                return e(format!("frame {k}: display_time_ns {} is not after {last} (times must be positive and increasing)", f.display_time_ns));
            }
            last = f.display_time_ns;
        }
        Ok(())
    }

    /// Reads and validates a session file.
    pub fn read(path: &std::path::Path) -> Result<SessionFile, SessionFileError> {
        let text = std::fs::read_to_string(path).map_err(|e| SessionFileError(format!("could not read {}: {e}", path.display())))?;
        let file: SessionFile = serde_json::from_str(&text).map_err(|e| SessionFileError(format!("{} is not a session file: {e}", path.display())))?;
        file.validate().map_err(|e| SessionFileError(format!("{}: {e}", path.display())))?;
        Ok(file)
    }

    /// Writes the file as JSON.
    pub fn write(&self, path: &std::path::Path) -> Result<(), SessionFileError> {
        let text = serde_json::to_string(self).map_err(|e| SessionFileError(e.to_string()))?;
        std::fs::write(path, text).map_err(|e| SessionFileError(format!("could not write {}: {e}", path.display())))
    }
}
