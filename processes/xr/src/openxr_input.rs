//! The OpenXR frame source: controller frames from a live OpenXR runtime (a Quest through
//! Quest Link, WiVRn, ALVR, Monado; or the test runtime under tools/openxr-test-runtime).
//!
//! It loads the system OpenXR loader (`Entry::load`, API 1.0, which Debian's loader accepts),
//! creates a headless session (`XR_MND_headless`, input only; [`crate::render::live`] does the
//! same input on a Vulkan-bound session that also renders), one action set with suggested
//! bindings for `oculus/touch_controller` and `khr/simple_controller` (aim and grip poses,
//! trigger, squeeze, A/B/X/Y, thumbsticks, menu), the STAGE reference space (LOCAL when the
//! runtime has no STAGE), and follows the session state machine: begin at READY, end at
//! STOPPING, finish at EXITING or LOSS_PENDING. Each frame is located at its predicted display
//! time and converted into our z-up world at the boundary ([`crate::openxr_space`]). Frames are
//! produced only while the session is FOCUSED (the runtime gives no input otherwise); session
//! time 0 is the first focused frame's display time.

// FFI: the openxr crate marks loading a shared library (`Entry::load`) and creating a session
// (whose graphics binding it cannot check) as unsafe; these two calls are the only unsafe code
// here (the Vulkan-bound session is created in `render::headset`, on the same shared setup).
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

/// The action set and its actions, created on the instance before the session.
pub(crate) struct Actions {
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

/// Which extensions the runtime the loader finds offers: (`XR_MND_headless`,
/// `XR_KHR_vulkan_enable2`).
pub fn runtime_offers() -> Result<(bool, bool), OpenXrError> {
    let entry = load_entry()?;
    let available = entry.enumerate_extensions().ctx("xrEnumerateInstanceExtensionProperties")?;
    Ok((available.mnd_headless, available.khr_vulkan_enable2))
}

/// Loads the system OpenXR loader.
pub(crate) fn load_entry() -> Result<xr::Entry, OpenXrError> {
    // SAFETY: loads the system loader, which implements the OpenXR loader ABI.
    unsafe { xr::Entry::load(&()) }.map_err(|e| OpenXrError::Loader(e.to_string()))
}

/// The instance (API 1.0, with `exts`), its head-mounted system and the runtime's name. Shared by
/// the headless source and the Vulkan-bound session ([`crate::render::headset`]).
pub(crate) fn create_instance(entry: &xr::Entry, application_name: &str, exts: &xr::ExtensionSet) -> Result<(xr::Instance, xr::SystemId, String), OpenXrError> {
    let app = xr::ApplicationInfo {
        application_name,
        application_version: 1,
        engine_name: "tandem",
        engine_version: 1,
        api_version: xr::Version::new(1, 0, 0),
    };
    let instance = entry.create_instance(&app, exts, &[], &()).ctx("xrCreateInstance")?;
    let runtime_name = instance.properties().map(|p| p.runtime_name).unwrap_or_default();
    let system = instance.system(xr::FormFactor::HEAD_MOUNTED_DISPLAY).ctx("xrGetSystem")?;
    Ok((instance, system, runtime_name))
}

/// The reference space poses are located in: STAGE, or LOCAL when the runtime has no STAGE.
pub(crate) fn base_space<G: xr::Graphics>(session: &xr::Session<G>) -> Result<(xr::Space, xr::ReferenceSpaceType), OpenXrError> {
    let spaces = session.enumerate_reference_spaces().ctx("xrEnumerateReferenceSpaces")?;
    let kind = if spaces.contains(&xr::ReferenceSpaceType::STAGE) {
        xr::ReferenceSpaceType::STAGE
    } else if spaces.contains(&xr::ReferenceSpaceType::LOCAL) {
        tracing::warn!("the runtime has no STAGE space; using LOCAL (calibrate the stage origin to the head's starting point)");
        xr::ReferenceSpaceType::LOCAL
    } else {
        return Err(OpenXrError::Missing("offers neither a STAGE nor a LOCAL reference space".into()));
    };
    let base = session.create_reference_space(kind, xr::Posef::IDENTITY).ctx("xrCreateReferenceSpace")?;
    Ok((base, kind))
}

/// The session state machine: begin at READY, end at STOPPING, finish at EXITING or
/// LOSS_PENDING (or when the instance is about to be lost).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lifecycle {
    pub(crate) state: xr::SessionState,
    pub(crate) running: bool,
    pub(crate) finished: bool,
}

impl Lifecycle {
    pub(crate) fn new() -> Lifecycle {
        Lifecycle { state: xr::SessionState::UNKNOWN, running: false, finished: false }
    }

    /// Handles the pending events.
    pub(crate) fn poll<G: xr::Graphics>(&mut self, instance: &xr::Instance, session: &xr::Session<G>) -> Result<(), OpenXrError> {
        let mut buf = xr::EventDataBuffer::new();
        while let Some(ev) = instance.poll_event(&mut buf).ctx("xrPollEvent")? {
            match ev {
                xr::Event::SessionStateChanged(e) => {
                    self.state = e.state();
                    tracing::debug!(state = ?self.state, "OpenXR session state");
                    match self.state {
                        xr::SessionState::READY => {
                            session.begin(xr::ViewConfigurationType::PRIMARY_STEREO).ctx("xrBeginSession")?;
                            self.running = true;
                        }
                        xr::SessionState::STOPPING => {
                            session.end().ctx("xrEndSession")?;
                            self.running = false;
                        }
                        xr::SessionState::EXITING | xr::SessionState::LOSS_PENDING => {
                            self.running = false;
                            self.finished = true;
                        }
                        _ => {}
                    }
                }
                xr::Event::InstanceLossPending(_) => {
                    self.running = false;
                    self.finished = true;
                }
                _ => {}
            }
        }
        Ok(())
    }
}

/// Controller input on a session of any kind (headless or Vulkan-bound): the action set
/// attached to it, the action spaces, and the conversion into controller frames.
pub(crate) struct Input {
    // field order is drop order: spaces before the actions
    aim_spaces: [xr::Space; 2],
    grip_spaces: [xr::Space; 2],
    view: xr::Space,
    actions: Actions,
    hands: [xr::Path; 2],
    calibration: Calibration,
    first_display_ns: Option<i64>,
    last_tracked: LastTracked,
}

impl Input {
    /// Creates the action set and suggests the bindings (before the session is created).
    pub(crate) fn create_actions(instance: &xr::Instance) -> Result<Actions, OpenXrError> {
        let set = instance.create_action_set("tandem", "Tandem", 0).ctx("xrCreateActionSet")?;
        let hands = hand_paths(instance)?;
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
                .suggest_interaction_profile_bindings(path, &bindings(instance, &actions, profile)?)
                .ctx("xrSuggestInteractionProfileBindings")?;
        }
        Ok(actions)
    }

    /// Attaches the action set to the session and creates the action spaces.
    pub(crate) fn attach<G: xr::Graphics>(actions: Actions, instance: &xr::Instance, session: &xr::Session<G>, calibration: Calibration) -> Result<Input, OpenXrError> {
        session.attach_action_sets(&[&actions.set]).ctx("xrAttachSessionActionSets")?;
        let hands = hand_paths(instance)?;
        let view = session.create_reference_space(xr::ReferenceSpaceType::VIEW, xr::Posef::IDENTITY).ctx("xrCreateReferenceSpace")?;
        let space = |a: &xr::Action<xr::Posef>, h: xr::Path| a.create_space(session, h, xr::Posef::IDENTITY).ctx("xrCreateActionSpace");
        let aim_spaces = [space(&actions.aim, hands[0])?, space(&actions.aim, hands[1])?];
        let grip_spaces = [space(&actions.grip, hands[0])?, space(&actions.grip, hands[1])?];
        Ok(Input { aim_spaces, grip_spaces, view, actions, hands, calibration, first_display_ns: None, last_tracked: Default::default() })
    }

    /// The interaction profile the runtime bound for a hand, if any.
    pub(crate) fn interaction_profile<G: xr::Graphics>(&self, instance: &xr::Instance, session: &xr::Session<G>, hand: crate::Hand) -> Option<String> {
        let p = session.current_interaction_profile(self.hands[hand.index()]).ok()?;
        if p == xr::Path::NULL {
            return None;
        }
        instance.path_to_string(p).ok()
    }

    fn hand<G: xr::Graphics>(&self, session: &xr::Session<G>, base: &xr::Space, k: usize, time: xr::Time) -> Result<HandFrame, OpenXrError> {
        let h = self.hands[k];
        let a = &self.actions;
        let f = |act: &xr::Action<f32>| -> Result<f64, OpenXrError> {
            let s = act.state(session, h).ctx("xrGetActionStateFloat")?;
            Ok(if s.is_active { f64::from(s.current_state) } else { 0.0 })
        };
        let b = |act: &xr::Action<bool>| -> Result<bool, OpenXrError> {
            let s = act.state(session, h).ctx("xrGetActionStateBoolean")?;
            Ok(s.is_active && s.current_state)
        };
        let stick = a.stick.state(session, h).ctx("xrGetActionStateVector2f")?;
        let aim = self.aim_spaces[k].locate(base, time).ctx("xrLocateSpace")?;
        let grip = self.grip_spaces[k].locate(base, time).ctx("xrLocateSpace")?;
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

    /// Syncs the actions and reads the controller frame at a focused frame's predicted display
    /// time (session time 0 is the first one's).
    pub(crate) fn read<G: xr::Graphics>(&mut self, session: &xr::Session<G>, base: &xr::Space, time: xr::Time) -> Result<ControllerFrame, OpenXrError> {
        session.sync_actions(&[(&self.actions.set).into()]).ctx("xrSyncActions")?;
        let t0 = *self.first_display_ns.get_or_insert(time.as_nanos());
        let head = self.view.locate(base, time).ctx("xrLocateSpace")?;
        let mut f = ControllerFrame {
            time_ns: u64::try_from(time.as_nanos() - t0).unwrap_or(0),
            head: self.calibration.to_world(&pose_f32(&head.pose)),
            left: self.hand(session, base, 0, time)?,
            right: self.hand(session, base, 1, time)?,
        };
        hold_untracked(&mut self.last_tracked, &mut f);
        Ok(f)
    }
}

fn hand_paths(instance: &xr::Instance) -> Result<[xr::Path; 2], OpenXrError> {
    Ok([
        instance.string_to_path("/user/hand/left").ctx("xrStringToPath")?,
        instance.string_to_path("/user/hand/right").ctx("xrStringToPath")?,
    ])
}

/// Frames from an OpenXR runtime through a headless (input-only) session.
pub struct OpenXrSource {
    // field order is drop order: spaces and actions before the session, the session before
    // the instance
    input: Input,
    base: xr::Space,
    stream: xr::FrameStream<xr::Headless>,
    waiter: xr::FrameWaiter,
    session: xr::Session<xr::Headless>,
    instance: xr::Instance,
    base_kind: xr::ReferenceSpaceType,
    runtime_name: String,
    life: Lifecycle,
    frames: u64,
}

impl std::fmt::Debug for OpenXrSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenXrSource")
            .field("runtime", &self.runtime_name)
            .field("base", &self.base_kind)
            .field("state", &self.life.state)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl OpenXrSource {
    /// Connects to the runtime the loader finds (`XR_RUNTIME_JSON` or the active runtime) and
    /// sets up the headless input session.
    pub fn connect(settings: &OpenXrSettings) -> Result<OpenXrSource, OpenXrError> {
        let entry = load_entry()?;
        let available = entry.enumerate_extensions().ctx("xrEnumerateInstanceExtensionProperties")?;
        if !available.mnd_headless {
            return Err(OpenXrError::Missing("has no XR_MND_headless (input-only sessions); without --headless, tandem-xr renders through XR_KHR_vulkan_enable2 instead (docs/xr.md)".into()));
        }
        let mut exts = xr::ExtensionSet::default();
        exts.mnd_headless = true;
        let (instance, system, runtime_name) = create_instance(&entry, &settings.application_name, &exts)?;
        let actions = Input::create_actions(&instance)?;
        // SAFETY: a headless session has no graphics binding to keep alive.
        let (session, waiter, stream) = unsafe { instance.create_session::<xr::Headless>(system, &xr::headless::SessionCreateInfo {}) }
            .ctx("xrCreateSession")?;
        let input = Input::attach(actions, &instance, &session, settings.calibration)?;
        let (base, base_kind) = base_space(&session)?;
        Ok(OpenXrSource { input, base, stream, waiter, session, instance, base_kind, runtime_name, life: Lifecycle::new(), frames: 0 })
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
        self.input.interaction_profile(&self.instance, &self.session, hand)
    }

    /// Asks the runtime to end the session (it goes on to STOPPING; `next_xr_frame` then ends it).
    pub fn request_exit(&self) -> Result<(), OpenXrError> {
        if self.life.running {
            self.session.request_exit().ctx("xrRequestExitSession")?;
        }
        Ok(())
    }

    /// The next focused frame, or `None` once the session has ended. Waits on the runtime's
    /// frame timing (`xrWaitFrame`); while the session is not running it checks for events
    /// every 10 ms.
    pub fn next_xr_frame(&mut self) -> Result<Option<ControllerFrame>, OpenXrError> {
        loop {
            self.life.poll(&self.instance, &self.session)?;
            if self.life.finished {
                return Ok(None);
            }
            if !self.life.running {
                std::thread::sleep(std::time::Duration::from_millis(10));
                continue;
            }
            let fs = self.waiter.wait().ctx("xrWaitFrame")?;
            self.stream.begin().ctx("xrBeginFrame")?;
            let time = fs.predicted_display_time;
            let frame = if self.life.state == xr::SessionState::FOCUSED { Some(self.input.read(&self.session, &self.base, time)?) } else { None };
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
