//! The OpenXR frame source: controller frames from a live OpenXR runtime (a Quest through
//! Quest Link, WiVRn, ALVR, Monado; or the test runtime under tools/openxr-test-runtime).
//!
//! It loads the system OpenXR loader (`Entry::load`, API 1.0, which Debian's loader accepts),
//! creates a headless session (`XR_MND_headless`, input only), one action set with suggested
//! bindings for `oculus/touch_controller` and `khr/simple_controller` (aim and grip poses,
//! trigger, squeeze, A/B/X/Y, thumbsticks, menu), the STAGE reference space (LOCAL when the
//! runtime has no STAGE), and follows the session state machine: begin at READY, end at
//! STOPPING, finish at EXITING or LOSS_PENDING. Each frame is located at its predicted display
//! time and converted into our z-up world at the boundary ([`crate::openxr_space`]). Frames are
//! produced only while the session is FOCUSED (the runtime gives no input otherwise); session
//! time 0 is the first focused frame's display time.

// FFI: the openxr crate marks loading a shared library (`Entry::load`) and creating a session
// (whose graphics binding it cannot check) as unsafe; these two calls are the only unsafe code.
#![allow(unsafe_code)]

use openxr as xr;
use tandem_journal::State;
use tandem_openxr_test_runtime::session_file::{PoseF32, SIMPLE_PROFILE, TOUCH_PROFILE};

use crate::frame::{Buttons, ControllerFrame, HandFrame, Tracking};
use crate::openxr_space::{hold_untracked, Calibration, LastTracked};
use crate::session::{FrameSource, SessionError};

/// What went wrong talking to the OpenXR runtime.
#[derive(Debug, thiserror::Error)]
pub enum OpenXrError {
    /// The loader could not be loaded.
    #[error("could not load the OpenXR loader (libopenxr_loader.so.1): {0}; install it (Debian: apt install libopenxr-loader1) and point XR_RUNTIME_JSON at a runtime")]
    Loader(String),
    /// An OpenXR call failed.
    #[error("OpenXR {call}: {result}")]
    Call {
        /// The call.
        call: &'static str,
        /// The runtime's result code.
        result: xr::sys::Result,
    },
    /// The runtime lacks something the session needs.
    #[error("the OpenXR runtime {0}")]
    Missing(String),
}

trait Ctx<T> {
    fn ctx(self, call: &'static str) -> Result<T, OpenXrError>;
}

impl<T> Ctx<T> for xr::Result<T> {
    fn ctx(self, call: &'static str) -> Result<T, OpenXrError> {
        self.map_err(|result| OpenXrError::Call { call, result })
    }
}

/// Settings of the OpenXR source.
#[derive(Clone, Debug)]
pub struct OpenXrSettings {
    /// Application name reported to the runtime.
    pub application_name: String,
    /// Where the stage is in the world.
    pub calibration: Calibration,
}

impl Default for OpenXrSettings {
    fn default() -> Self {
        OpenXrSettings { application_name: "tandem".into(), calibration: Calibration::default() }
    }
}

struct Actions {
    set: xr::ActionSet,
    trigger: xr::Action<f32>,
    squeeze: xr::Action<f32>,
    primary: xr::Action<bool>,
    secondary: xr::Action<bool>,
    stick: xr::Action<xr::Vector2f>,
    stick_click: xr::Action<bool>,
    menu: xr::Action<bool>,
    aim: xr::Action<xr::Posef>,
    grip: xr::Action<xr::Posef>,
}

/// Frames from an OpenXR runtime.
pub struct OpenXrSource {
    // field order is drop order: spaces and actions before the session, the session before
    // the instance
    aim_spaces: [xr::Space; 2],
    grip_spaces: [xr::Space; 2],
    view: xr::Space,
    base: xr::Space,
    actions: Actions,
    stream: xr::FrameStream<xr::Headless>,
    waiter: xr::FrameWaiter,
    session: xr::Session<xr::Headless>,
    instance: xr::Instance,
    hands: [xr::Path; 2],
    base_kind: xr::ReferenceSpaceType,
    runtime_name: String,
    calibration: Calibration,
    state: xr::SessionState,
    running: bool,
    finished: bool,
    first_display_ns: Option<i64>,
    last_tracked: LastTracked,
    frames: u64,
}

impl std::fmt::Debug for OpenXrSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenXrSource")
            .field("runtime", &self.runtime_name)
            .field("base", &self.base_kind)
            .field("state", &self.state)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

fn bindings<'a>(instance: &xr::Instance, a: &'a Actions, profile: &str) -> Result<Vec<xr::Binding<'a>>, OpenXrError> {
    let p = |s: &str| instance.string_to_path(s).ctx("xrStringToPath");
    let mut out = Vec::new();
    for side in ["left", "right"] {
        let h = |s: &str| p(&format!("/user/hand/{side}/input/{s}"));
        out.push(xr::Binding::new(&a.aim, h("aim/pose")?));
        out.push(xr::Binding::new(&a.grip, h("grip/pose")?));
        if profile == SIMPLE_PROFILE {
            out.push(xr::Binding::new(&a.trigger, h("select/click")?));
            out.push(xr::Binding::new(&a.menu, h("menu/click")?));
            continue;
        }
        out.push(xr::Binding::new(&a.trigger, h("trigger/value")?));
        out.push(xr::Binding::new(&a.squeeze, h("squeeze/value")?));
        let (prim, sec) = if side == "left" { ("x/click", "y/click") } else { ("a/click", "b/click") };
        out.push(xr::Binding::new(&a.primary, h(prim)?));
        out.push(xr::Binding::new(&a.secondary, h(sec)?));
        out.push(xr::Binding::new(&a.stick, h("thumbstick")?));
        out.push(xr::Binding::new(&a.stick_click, h("thumbstick/click")?));
        if side == "left" {
            out.push(xr::Binding::new(&a.menu, h("menu/click")?));
        }
    }
    Ok(out)
}

fn pose_f32(p: &xr::Posef) -> PoseF32 {
    PoseF32 {
        position: [p.position.x, p.position.y, p.position.z],
        orientation: [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w],
    }
}

fn tracked(flags: xr::SpaceLocationFlags) -> bool {
    flags.contains(xr::SpaceLocationFlags::POSITION_VALID | xr::SpaceLocationFlags::ORIENTATION_VALID)
}

impl OpenXrSource {
    /// Connects to the runtime the loader finds (`XR_RUNTIME_JSON` or the active runtime) and
    /// sets up the headless input session.
    pub fn connect(settings: &OpenXrSettings) -> Result<OpenXrSource, OpenXrError> {
        // SAFETY: loads the system loader, which implements the OpenXR loader ABI.
        let entry = unsafe { xr::Entry::load(&()) }.map_err(|e| OpenXrError::Loader(e.to_string()))?;
        let available = entry.enumerate_extensions().ctx("xrEnumerateInstanceExtensionProperties")?;
        if !available.mnd_headless {
            return Err(OpenXrError::Missing("has no XR_MND_headless (input-only sessions); this build takes input only from a headless session: the headset renderer is not yet joined to input (docs/xr.md)".into()));
        }
        let mut exts = xr::ExtensionSet::default();
        exts.mnd_headless = true;
        let app = xr::ApplicationInfo {
            application_name: &settings.application_name,
            application_version: 1,
            engine_name: "tandem",
            engine_version: 1,
            api_version: xr::Version::new(1, 0, 0),
        };
        let instance = entry.create_instance(&app, &exts, &[], &()).ctx("xrCreateInstance")?;
        let runtime_name = instance.properties().map(|p| p.runtime_name).unwrap_or_default();
        let system = instance.system(xr::FormFactor::HEAD_MOUNTED_DISPLAY).ctx("xrGetSystem")?;
        let set = instance.create_action_set("tandem", "Tandem", 0).ctx("xrCreateActionSet")?;
        let hands = [
            instance.string_to_path("/user/hand/left").ctx("xrStringToPath")?,
            instance.string_to_path("/user/hand/right").ctx("xrStringToPath")?,
        ];
        let actions = Actions {
            trigger: set.create_action("trigger", "Trigger", &hands).ctx("xrCreateAction")?,
            squeeze: set.create_action("squeeze", "Squeeze", &hands).ctx("xrCreateAction")?,
            primary: set.create_action("primary", "A / X", &hands).ctx("xrCreateAction")?,
            secondary: set.create_action("secondary", "B / Y", &hands).ctx("xrCreateAction")?,
            stick: set.create_action("thumbstick", "Thumbstick", &hands).ctx("xrCreateAction")?,
            stick_click: set.create_action("thumbstick_click", "Thumbstick click", &hands).ctx("xrCreateAction")?,
            menu: set.create_action("menu", "Menu", &hands).ctx("xrCreateAction")?,
            aim: set.create_action("aim", "Aim pose", &hands).ctx("xrCreateAction")?,
            grip: set.create_action("grip", "Grip pose", &hands).ctx("xrCreateAction")?,
            set,
        };
        for profile in [TOUCH_PROFILE, SIMPLE_PROFILE] {
            let path = instance.string_to_path(profile).ctx("xrStringToPath")?;
            instance
                .suggest_interaction_profile_bindings(path, &bindings(&instance, &actions, profile)?)
                .ctx("xrSuggestInteractionProfileBindings")?;
        }
        // SAFETY: a headless session has no graphics binding to keep alive.
        let (session, waiter, stream) = unsafe { instance.create_session::<xr::Headless>(system, &xr::headless::SessionCreateInfo {}) }
            .ctx("xrCreateSession")?;
        session.attach_action_sets(&[&actions.set]).ctx("xrAttachSessionActionSets")?;
        let spaces = session.enumerate_reference_spaces().ctx("xrEnumerateReferenceSpaces")?;
        let base_kind = if spaces.contains(&xr::ReferenceSpaceType::STAGE) {
            xr::ReferenceSpaceType::STAGE
        } else if spaces.contains(&xr::ReferenceSpaceType::LOCAL) {
            tracing::warn!("the runtime has no STAGE space; using LOCAL (calibrate the stage origin to the head's starting point)");
            xr::ReferenceSpaceType::LOCAL
        } else {
            return Err(OpenXrError::Missing("offers neither a STAGE nor a LOCAL reference space".into()));
        };
        let base = session.create_reference_space(base_kind, xr::Posef::IDENTITY).ctx("xrCreateReferenceSpace")?;
        let view = session.create_reference_space(xr::ReferenceSpaceType::VIEW, xr::Posef::IDENTITY).ctx("xrCreateReferenceSpace")?;
        let space = |a: &xr::Action<xr::Posef>, h: xr::Path| a.create_space(&session, h, xr::Posef::IDENTITY).ctx("xrCreateActionSpace");
        let aim_spaces = [space(&actions.aim, hands[0])?, space(&actions.aim, hands[1])?];
        let grip_spaces = [space(&actions.grip, hands[0])?, space(&actions.grip, hands[1])?];
        Ok(OpenXrSource {
            aim_spaces,
            grip_spaces,
            view,
            base,
            actions,
            stream,
            waiter,
            session,
            instance,
            hands,
            base_kind,
            runtime_name,
            calibration: settings.calibration,
            state: xr::SessionState::UNKNOWN,
            running: false,
            finished: false,
            first_display_ns: None,
            last_tracked: Default::default(),
            frames: 0,
        })
    }

    /// The runtime's name.
    pub fn runtime_name(&self) -> &str {
        &self.runtime_name
    }

    /// Which reference space poses are located in (STAGE, or LOCAL as the fallback).
    pub fn reference_space(&self) -> &'static str {
        if self.base_kind == xr::ReferenceSpaceType::STAGE {
            "STAGE"
        } else {
            "LOCAL"
        }
    }

    /// The interaction profile the runtime bound for a hand, if any.
    pub fn interaction_profile(&self, hand: crate::Hand) -> Option<String> {
        let p = self.session.current_interaction_profile(self.hands[hand.index()]).ok()?;
        if p == xr::Path::NULL {
            return None;
        }
        self.instance.path_to_string(p).ok()
    }

    /// Asks the runtime to end the session (it goes on to STOPPING; `next_xr_frame` then ends it).
    pub fn request_exit(&self) -> Result<(), OpenXrError> {
        if self.running {
            self.session.request_exit().ctx("xrRequestExitSession")?;
        }
        Ok(())
    }

    fn poll(&mut self) -> Result<(), OpenXrError> {
        let mut buf = xr::EventDataBuffer::new();
        while let Some(ev) = self.instance.poll_event(&mut buf).ctx("xrPollEvent")? {
            match ev {
                xr::Event::SessionStateChanged(e) => {
                    self.state = e.state();
                    tracing::debug!(state = ?self.state, "OpenXR session state");
                    match self.state {
                        xr::SessionState::READY => {
                            self.session.begin(xr::ViewConfigurationType::PRIMARY_STEREO).ctx("xrBeginSession")?;
                            self.running = true;
                        }
                        xr::SessionState::STOPPING => {
                            self.session.end().ctx("xrEndSession")?;
                            self.running = false;
                        }
                        xr::SessionState::EXITING | xr::SessionState::LOSS_PENDING => self.finished = true,
                        _ => {}
                    }
                }
                xr::Event::InstanceLossPending(_) => self.finished = true,
                _ => {}
            }
        }
        Ok(())
    }

    fn hand(&self, k: usize, time: xr::Time) -> Result<HandFrame, OpenXrError> {
        let h = self.hands[k];
        let a = &self.actions;
        let f = |act: &xr::Action<f32>| -> Result<f64, OpenXrError> {
            let s = act.state(&self.session, h).ctx("xrGetActionStateFloat")?;
            Ok(if s.is_active { f64::from(s.current_state) } else { 0.0 })
        };
        let b = |act: &xr::Action<bool>| -> Result<bool, OpenXrError> {
            let s = act.state(&self.session, h).ctx("xrGetActionStateBoolean")?;
            Ok(s.is_active && s.current_state)
        };
        let stick = a.stick.state(&self.session, h).ctx("xrGetActionStateVector2f")?;
        let aim = self.aim_spaces[k].locate(&self.base, time).ctx("xrLocateSpace")?;
        let grip = self.grip_spaces[k].locate(&self.base, time).ctx("xrLocateSpace")?;
        Ok(HandFrame {
            aim: self.calibration.to_world(&pose_f32(&aim.pose)),
            grip: self.calibration.to_world(&pose_f32(&grip.pose)),
            trigger: f(&a.trigger)?,
            squeeze: f(&a.squeeze)?,
            buttons: Buttons {
                primary: b(&a.primary)?,
                secondary: b(&a.secondary)?,
                thumbstick_click: b(&a.stick_click)?,
                menu: b(&a.menu)?,
            },
            thumbstick: if stick.is_active {
                [f64::from(stick.current_state.x), f64::from(stick.current_state.y)]
            } else {
                [0.0, 0.0]
            },
            tracking: Tracking { aim: tracked(aim.location_flags), grip: tracked(grip.location_flags) },
        })
    }

    /// The next focused frame, or `None` once the session has ended. Waits on the runtime's
    /// frame timing (`xrWaitFrame`); while the session is not running it checks for events
    /// every 10 ms.
    pub fn next_xr_frame(&mut self) -> Result<Option<ControllerFrame>, OpenXrError> {
        loop {
            self.poll()?;
            if self.finished {
                return Ok(None);
            }
            if !self.running {
                std::thread::sleep(std::time::Duration::from_millis(10));
                continue;
            }
            let fs = self.waiter.wait().ctx("xrWaitFrame")?;
            self.stream.begin().ctx("xrBeginFrame")?;
            let time = fs.predicted_display_time;
            let frame = if self.state == xr::SessionState::FOCUSED {
                self.session.sync_actions(&[(&self.actions.set).into()]).ctx("xrSyncActions")?;
                let t0 = *self.first_display_ns.get_or_insert(time.as_nanos());
                let head = self.view.locate(&self.base, time).ctx("xrLocateSpace")?;
                let mut f = ControllerFrame {
                    time_ns: u64::try_from(time.as_nanos() - t0).unwrap_or(0),
                    head: self.calibration.to_world(&pose_f32(&head.pose)),
                    left: self.hand(0, time)?,
                    right: self.hand(1, time)?,
                };
                hold_untracked(&mut self.last_tracked, &mut f);
                Some(f)
            } else {
                None
            };
            self.stream.end(time, xr::EnvironmentBlendMode::OPAQUE, &[]).ctx("xrEndFrame")?;
            if let Some(f) = frame {
                self.frames += 1;
                return Ok(Some(f));
            }
        }
    }
}

impl FrameSource for OpenXrSource {
    fn next_frame(&mut self, _state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        self.next_xr_frame().map_err(|e| SessionError::Source(e.to_string()))
    }
}
