//! The interaction profiles the OpenXR 1.0 specification defines (chapter 6.4, "Interaction
//! Profile Paths"), and those of the extensions this runtime offers, with every input and output
//! path each one has. A runtime must accept suggested bindings for every profile the
//! specification defines, whether or not its devices are of that kind (Khronos' hello_xr suggests
//! bindings for five of them), and refuse a path a profile does not have with
//! `XR_ERROR_PATH_UNSUPPORTED`.

pub use tandem_session_file::{INDEX_PROFILE, TOUCH_PLUS_PROFILE, TOUCH_PRO_PROFILE};
/// The extension that defines [`TOUCH_PRO_PROFILE`].
pub const TOUCH_PRO_EXT: &str = "XR_FB_touch_controller_pro";
/// The extension that defines [`TOUCH_PLUS_PROFILE`].
pub const TOUCH_PLUS_EXT: &str = "XR_META_touch_controller_plus";

const HANDS: &[&str] = &["/user/hand/left", "/user/hand/right"];
const LEFT: &[&str] = &["/user/hand/left"];
const RIGHT: &[&str] = &["/user/hand/right"];

/// One group of paths of a profile: the top-level user paths and the component paths under them
/// (`input/...` or `output/...`).
#[derive(Debug)]
struct Group {
    users: &'static [&'static str],
    paths: &'static [&'static str],
}

/// A profile: its path, the extension that defines it (`None`: the core specification), and its
/// paths.
#[derive(Debug)]
pub struct Profile {
    /// `/interaction_profiles/...`.
    pub path: &'static str,
    /// The extension the application must enable to use it.
    pub extension: Option<&'static str>,
    groups: &'static [Group],
}

const POSES: [&str; 2] = ["input/grip/pose", "input/aim/pose"];

macro_rules! paths {
    ($($p:expr),* $(,)?) => { &[$($p),*] };
}

const TOUCH_COMMON: &[&str] = paths![
    "input/squeeze/value",
    "input/trigger/value",
    "input/trigger/touch",
    "input/thumbstick/x",
    "input/thumbstick/y",
    "input/thumbstick/click",
    "input/thumbstick/touch",
    "input/thumbrest/touch",
    POSES[0],
    POSES[1],
    "output/haptic",
];
const TOUCH_LEFT: &[&str] = paths![
    "input/x/click",
    "input/x/touch",
    "input/y/click",
    "input/y/touch",
    "input/menu/click"
];
const TOUCH_RIGHT: &[&str] = paths![
    "input/a/click",
    "input/a/touch",
    "input/b/click",
    "input/b/touch",
    "input/system/click"
];

/// Every profile this runtime knows.
pub const PROFILES: &[Profile] = &[
    Profile {
        path: "/interaction_profiles/khr/simple_controller",
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/select/click",
                "input/menu/click",
                POSES[0],
                POSES[1],
                "output/haptic"
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/google/daydream_controller",
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/select/click",
                "input/trackpad/x",
                "input/trackpad/y",
                "input/trackpad/click",
                "input/trackpad/touch",
                POSES[0],
                POSES[1]
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/htc/vive_controller",
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/system/click",
                "input/squeeze/click",
                "input/menu/click",
                "input/trigger/click",
                "input/trigger/value",
                "input/trackpad/x",
                "input/trackpad/y",
                "input/trackpad/click",
                "input/trackpad/touch",
                POSES[0],
                POSES[1],
                "output/haptic",
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/htc/vive_pro",
        extension: None,
        groups: &[Group {
            users: &["/user/head"],
            paths: paths![
                "input/system/click",
                "input/volume_up/click",
                "input/volume_down/click",
                "input/mute_mic/click"
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/microsoft/motion_controller",
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/menu/click",
                "input/squeeze/click",
                "input/trigger/value",
                "input/thumbstick/x",
                "input/thumbstick/y",
                "input/thumbstick/click",
                "input/trackpad/x",
                "input/trackpad/y",
                "input/trackpad/click",
                "input/trackpad/touch",
                POSES[0],
                POSES[1],
                "output/haptic",
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/microsoft/xbox_controller",
        extension: None,
        groups: &[Group {
            users: &["/user/gamepad"],
            paths: paths![
                "input/menu/click",
                "input/view/click",
                "input/a/click",
                "input/b/click",
                "input/x/click",
                "input/y/click",
                "input/dpad_down/click",
                "input/dpad_right/click",
                "input/dpad_up/click",
                "input/dpad_left/click",
                "input/shoulder_left/click",
                "input/shoulder_right/click",
                "input/thumbstick_left/click",
                "input/thumbstick_right/click",
                "input/trigger_left/value",
                "input/trigger_right/value",
                "input/thumbstick_left/x",
                "input/thumbstick_left/y",
                "input/thumbstick_right/x",
                "input/thumbstick_right/y",
                "output/haptic_left",
                "output/haptic_right",
                "output/haptic_left_trigger",
                "output/haptic_right_trigger",
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/oculus/go_controller",
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/system/click",
                "input/trigger/click",
                "input/back/click",
                "input/trackpad/x",
                "input/trackpad/y",
                "input/trackpad/click",
                "input/trackpad/touch",
                POSES[0],
                POSES[1],
            ],
        }],
    },
    Profile {
        path: "/interaction_profiles/oculus/touch_controller",
        extension: None,
        groups: &[
            Group {
                users: HANDS,
                paths: TOUCH_COMMON,
            },
            Group {
                users: LEFT,
                paths: TOUCH_LEFT,
            },
            Group {
                users: RIGHT,
                paths: TOUCH_RIGHT,
            },
        ],
    },
    Profile {
        path: INDEX_PROFILE,
        extension: None,
        groups: &[Group {
            users: HANDS,
            paths: paths![
                "input/system/click",
                "input/system/touch",
                "input/a/click",
                "input/a/touch",
                "input/b/click",
                "input/b/touch",
                "input/squeeze/value",
                "input/squeeze/force",
                "input/trigger/click",
                "input/trigger/value",
                "input/trigger/touch",
                "input/thumbstick/x",
                "input/thumbstick/y",
                "input/thumbstick/click",
                "input/thumbstick/touch",
                "input/trackpad/x",
                "input/trackpad/y",
                "input/trackpad/force",
                "input/trackpad/touch",
                POSES[0],
                POSES[1],
                "output/haptic",
            ],
        }],
    },
    Profile {
        path: TOUCH_PRO_PROFILE,
        extension: Some(TOUCH_PRO_EXT),
        groups: &[
            Group {
                users: HANDS,
                paths: TOUCH_COMMON,
            },
            Group {
                users: HANDS,
                paths: paths![
                    "input/thumbrest/force",
                    "input/stylus_fb/force",
                    "input/trigger/curl_fb",
                    "input/trigger/slide_fb",
                    "input/trigger/proximity_fb",
                    "input/thumb_fb/proximity_fb",
                    "output/haptic_trigger_fb",
                    "output/haptic_thumb_fb",
                ],
            },
            Group {
                users: LEFT,
                paths: TOUCH_LEFT,
            },
            Group {
                users: RIGHT,
                paths: TOUCH_RIGHT,
            },
        ],
    },
    Profile {
        path: TOUCH_PLUS_PROFILE,
        extension: Some(TOUCH_PLUS_EXT),
        groups: &[
            Group {
                users: HANDS,
                paths: TOUCH_COMMON,
            },
            Group {
                users: HANDS,
                paths: paths![
                    "input/thumb_meta/proximity_meta",
                    "input/trigger/proximity_meta",
                    "input/trigger/curl_meta",
                    "input/trigger/slide_meta",
                    "input/trigger/force"
                ],
            },
            Group {
                users: LEFT,
                paths: TOUCH_LEFT,
            },
            Group {
                users: RIGHT,
                paths: TOUCH_RIGHT,
            },
        ],
    },
];

/// The profile at `path`, if the specification (or an extension this runtime offers) defines it.
pub fn profile(path: &str) -> Option<&'static Profile> {
    PROFILES.iter().find(|p| p.path == path)
}

impl Profile {
    /// Whether `binding` (a full path, `/user/.../input/...`) is one of this profile's. The
    /// specification's shorthands are accepted: an identifier without its component
    /// (`.../input/trigger` for `trigger/value` or `trigger/click`, `.../input/thumbstick` for
    /// the two-axis parent of `thumbstick/x` and `thumbstick/y`).
    pub fn has(&self, binding: &str) -> bool {
        self.groups.iter().any(|g| {
            g.users.iter().any(|u| {
                binding
                    .strip_prefix(u)
                    .and_then(|r| r.strip_prefix('/'))
                    .is_some_and(|rest| {
                        g.paths.iter().any(|p| {
                            *p == rest || p.strip_prefix(rest).is_some_and(|c| c.starts_with('/'))
                        })
                    })
            })
        })
    }

    /// Whether `binding` is an output (haptics) path.
    pub fn is_output(binding: &str) -> bool {
        binding.contains("/output/")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profiles_have_their_paths_and_no_others() {
        let touch = profile("/interaction_profiles/oculus/touch_controller").expect("touch");
        assert!(touch.has("/user/hand/left/input/x/click"));
        assert!(
            !touch.has("/user/hand/right/input/x/click"),
            "X is on the left Touch controller only"
        );
        assert!(
            touch.has("/user/hand/right/input/thumbstick"),
            "the two-axis parent"
        );
        assert!(
            touch.has("/user/hand/right/input/trigger"),
            "the identifier alone"
        );
        assert!(
            !touch.has("/user/hand/right/input/thumb"),
            "a prefix of an identifier is no identifier"
        );
        assert!(touch.has("/user/hand/left/output/haptic"));
        let index = profile(INDEX_PROFILE).expect("index");
        assert!(
            index.has("/user/hand/left/input/a/click")
                && index.has("/user/hand/left/input/system/click")
        );
        assert!(
            !index.has("/user/hand/left/input/menu/click"),
            "the Index controller has no menu button"
        );
        let xbox = profile("/interaction_profiles/microsoft/xbox_controller").expect("xbox");
        assert!(
            xbox.has("/user/gamepad/input/dpad_up/click")
                && !xbox.has("/user/hand/left/input/a/click")
        );
        assert!(profile("/interaction_profiles/made/up").is_none());
        assert_eq!(
            profile(TOUCH_PLUS_PROFILE).and_then(|p| p.extension),
            Some(TOUCH_PLUS_EXT)
        );
        // the nine profiles of the core specification
        assert_eq!(PROFILES.iter().filter(|p| p.extension.is_none()).count(), 9);
    }
}
