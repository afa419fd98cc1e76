//! The OpenXR frame source: controller frames from a live OpenXR runtime (a Quest through
//! Quest Link, WiVRn, ALVR, Monado; or the test runtime under tools/openxr-test-runtime).
//!
//! It loads the system OpenXR loader (`Entry::load`, API 1.0, which Debian's loader accepts),
//! creates a headless session (`XR_MND_headless`, input only; [`crate::render::live`] does the
//! same input on a Vulkan-bound session that also renders), one action set with suggested
//! bindings for `oculus/touch_controller`, `valve/index_controller` (Monado's remote driver,
//! SteamVR), `khr/simple_controller`, and, where the runtime offers their extensions, the Quest
//! Pro's `facebook/touch_controller_pro` and the Quest 3's `meta/touch_controller_plus` (aim and
//! grip poses, trigger, squeeze, A/B/X/Y, thumbsticks and their clicks, menu), the STAGE reference
//! space (LOCAL when the runtime has no STAGE), and follows the session state machine: begin at
//! READY, end at STOPPING, finish at EXITING or LOSS_PENDING. Poses are converted into our z-up
//! world at the boundary ([`crate::openxr_space`]). Frames are produced only while the session is
//! FOCUSED (the runtime gives no input otherwise); session time 0 is the first focused frame's.
//!
//! A headless session has **no frame loop**: `XR_MND_headless` says the application need not call
//! `xrWaitFrame`/`xrBeginFrame`/`xrEndFrame`, and Monado (25.0, `oxr_session.c`) refuses
//! `xrBeginFrame` in a headless session: its `xrWaitFrame` returns at once for a session without a
//! compositor, before counting the waited frame, and sets no display time; `xrBeginFrame` then
//! sees no waited frame (`XR_ERROR_CALL_ORDER_INVALID`, "xrBeginFrame without xrWaitFrame"). So
//! the headless source paces itself ([`OpenXrSettings::headless_period_ns`]), syncs the actions,
//! takes the time now from `XR_KHR_convert_timespec_time` (`CLOCK_MONOTONIC` converted to an
//! `XrTime`) and locates the spaces at it.

// FFI: the openxr crate marks loading a shared library (`Entry::load`) and creating a session
// (whose graphics binding it cannot check) as unsafe; besides those, three raw calls are unsafe
// here: `xrSyncActions` (for its XR_SESSION_NOT_FOCUSED, which the crate drops),
// `clock_gettime` and `xrConvertTimespecTimeToTimeKHR` (the headless clock). The Vulkan-bound
// session is created in `render::headset`, on the same shared setup.
#![allow(unsafe_code)]

use openxr as xr;
use tandem_journal::State;
use tandem_session_file::{PoseF32, INDEX_PROFILE, SIMPLE_PROFILE, TOUCH_PLUS_PROFILE, TOUCH_PROFILE, TOUCH_PRO_PROFILE};

use tandem_journal::frame::{Buttons, ControllerFrame, HandFrame, Tracking};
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
    /// The runtime went away (its service stopped or crashed).
    #[error("the OpenXR runtime went away ({result} in {call}): is its service (monado-service, WiVRn's server, SteamVR) still running? The session ends here; restart the runtime and start a new session")]
    Lost {
        /// The call that found out.
        call: &'static str,
        /// `XR_ERROR_INSTANCE_LOST` or `XR_ERROR_SESSION_LOST`.
        result: xr::sys::Result,
    },
}

impl OpenXrError {
    /// The error of a failed call: [`OpenXrError::Lost`] when the runtime is gone.
    pub fn of_call(call: &'static str, result: xr::sys::Result) -> OpenXrError {
        match result {
            xr::sys::Result::ERROR_INSTANCE_LOST | xr::sys::Result::ERROR_SESSION_LOST => OpenXrError::Lost { call, result },
            _ => OpenXrError::Call { call, result },
        }
    }
}

trait Ctx<T> {
    fn ctx(self, call: &'static str) -> Result<T, OpenXrError>;
}

impl<T> Ctx<T> for xr::Result<T> {
    fn ctx(self, call: &'static str) -> Result<T, OpenXrError> {
        self.map_err(|result| OpenXrError::of_call(call, result))
    }
}

/// Settings of the OpenXR source.
#[derive(Clone, Debug)]
pub struct OpenXrSettings {
    /// Application name reported to the runtime.
    pub application_name: String,
    /// Where the stage is in the world.
    pub calibration: Calibration,
    /// The headless session's frame period (it has no frame loop to pace it), nanoseconds.
    pub headless_period_ns: u64,
}

/// The default frame period of a headless session: the scripts' 90 Hz.
pub const DEFAULT_HEADLESS_PERIOD_NS: u64 = 1_000_000_000 / crate::script::FRAME_RATE_HZ;

impl Default for OpenXrSettings {
    fn default() -> Self {
        OpenXrSettings { application_name: "tandem".into(), calibration: Calibration::default(), headless_period_ns: DEFAULT_HEADLESS_PERIOD_NS }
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
        out.push(xr::Binding::new(&a.stick, h("thumbstick")?));
        out.push(xr::Binding::new(&a.stick_click, h("thumbstick/click")?));
        if profile == INDEX_PROFILE {
            // A and B on both hands; no menu button: the left system button is the menu (the
            // right one stays the runtime's)
            out.push(xr::Binding::new(&a.primary, h("a/click")?));
            out.push(xr::Binding::new(&a.secondary, h("b/click")?));
            if side == "left" {
                out.push(xr::Binding::new(&a.menu, h("system/click")?));
            }
            continue;
        }
        // the Touch family (Touch, Touch Pro, Touch Plus): X/Y and menu on the left, A/B on the right
        let (prim, sec) = if side == "left" { ("x/click", "y/click") } else { ("a/click", "b/click") };
        out.push(xr::Binding::new(&a.primary, h(prim)?));
        out.push(xr::Binding::new(&a.secondary, h(sec)?));
        if side == "left" {
            out.push(xr::Binding::new(&a.menu, h("menu/click")?));
        }
    }
    Ok(out)
}

/// The interaction profiles suggested on `instance`: the core ones, and the Quest Pro's and the
/// Quest 3's where their extensions are enabled ([`create_instance`] enables them when offered).
fn suggested_profiles(instance: &xr::Instance) -> Vec<&'static str> {
    let mut out = vec![TOUCH_PROFILE, INDEX_PROFILE, SIMPLE_PROFILE];
    if instance.exts().fb_touch_controller_pro.is_some() {
        out.push(TOUCH_PRO_PROFILE);
    }
    if instance.exts().meta_touch_controller_plus.is_some() {
        out.push(TOUCH_PLUS_PROFILE);
    }
    out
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

/// The instance (API 1.0, with `exts`, and the Quest Pro and Touch Plus controller profiles'
/// extensions where the runtime offers them), its head-mounted system and the runtime's name.
/// Shared by the headless source and the Vulkan-bound session ([`crate::render::headset`]).
pub(crate) fn create_instance(entry: &xr::Entry, application_name: &str, exts: &xr::ExtensionSet) -> Result<(xr::Instance, xr::SystemId, String), OpenXrError> {
    let available = entry.enumerate_extensions().ctx("xrEnumerateInstanceExtensionProperties")?;
    let mut exts = exts.clone();
    exts.fb_touch_controller_pro |= available.fb_touch_controller_pro;
    exts.meta_touch_controller_plus |= available.meta_touch_controller_plus;
    let exts = &exts;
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

/// The session state machine: begin at READY, end at STOPPING, finish at EXITING; LOSS_PENDING
/// and an instance about to be lost are errors ([`OpenXrError::Lost`]).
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
                    tracing::info!(state = ?self.state, "OpenXR session state");
                    match self.state {
                        xr::SessionState::READY => {
                            session.begin(xr::ViewConfigurationType::PRIMARY_STEREO).ctx("xrBeginSession")?;
                            self.running = true;
                        }
                        xr::SessionState::STOPPING => {
                            session.end().ctx("xrEndSession")?;
                            self.running = false;
                        }
                        xr::SessionState::EXITING => {
                            self.running = false;
                            self.finished = true;
                        }
                        // the runtime is going away: an error, not an end (the caller reports it)
                        xr::SessionState::LOSS_PENDING => {
                            self.running = false;
                            self.finished = true;
                            return Err(OpenXrError::Lost { call: "xrPollEvent (LOSS_PENDING)", result: xr::sys::Result::ERROR_SESSION_LOST });
                        }
                        _ => {}
                    }
                }
                xr::Event::InstanceLossPending(_) => {
                    self.running = false;
                    self.finished = true;
                    return Err(OpenXrError::Lost { call: "xrPollEvent (instance loss pending)", result: xr::sys::Result::ERROR_INSTANCE_LOST });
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
        for profile in suggested_profiles(instance) {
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
        self.sync(session)?;
        self.locate(session, base, time)
    }

    /// Syncs the actions; whether the session was focused (`XR_SESSION_NOT_FOCUSED`, a success
    /// code the openxr crate does not pass on, says it was not: the input is inactive then).
    pub(crate) fn sync<G: xr::Graphics>(&self, session: &xr::Session<G>) -> Result<bool, OpenXrError> {
        let active = [xr::sys::ActiveActionSet { action_set: self.actions.set.as_raw(), subaction_path: xr::Path::NULL }];
        let info = xr::sys::ActionsSyncInfo {
            ty: xr::sys::ActionsSyncInfo::TYPE,
            next: std::ptr::null(),
            count_active_action_sets: active.len() as u32,
            active_action_sets: active.as_ptr(),
        };
        // SAFETY: the session and action set are alive; `info` and `active` outlive the call.
        let r = unsafe { (session.instance().fp().sync_actions)(session.as_raw(), &info) };
        if r.into_raw() < 0 {
            return Err(OpenXrError::of_call("xrSyncActions", r));
        }
        Ok(r != xr::sys::Result::SESSION_NOT_FOCUSED)
    }

    /// The controller frame at `time`, after [`Input::sync`].
    pub(crate) fn locate<G: xr::Graphics>(&mut self, session: &xr::Session<G>, base: &xr::Space, time: xr::Time) -> Result<ControllerFrame, OpenXrError> {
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

/// `CLOCK_MONOTONIC` now as an `XrTime` (`XR_KHR_convert_timespec_time`).
#[cfg(unix)]
fn now(instance: &xr::Instance) -> Result<xr::Time, OpenXrError> {
    let convert = instance
        .exts()
        .khr_convert_timespec_time
        .as_ref()
        .ok_or_else(|| OpenXrError::Missing("has no XR_KHR_convert_timespec_time, which a headless session needs for its time".into()))?;
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid out pointer.
    if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) } != 0 {
        return Err(OpenXrError::Missing("clock: clock_gettime(CLOCK_MONOTONIC) failed".into()));
    }
    let mut t = xr::Time::from_nanos(0);
    // SAFETY: the instance is alive and enabled the extension; both pointers are valid.
    let r = unsafe { (convert.convert_timespec_time_to_time)(instance.as_raw(), &ts, &mut t) };
    if r.into_raw() < 0 {
        return Err(OpenXrError::of_call("xrConvertTimespecTimeToTimeKHR", r));
    }
    Ok(t)
}

/// Windows' clock conversion (`XR_KHR_win32_convert_performance_counter_time`) is not built; a
/// headless session there has no time (the PC runtimes of Windows offer no headless sessions).
#[cfg(not(unix))]
fn now(_instance: &xr::Instance) -> Result<xr::Time, OpenXrError> {
    Err(OpenXrError::Missing("headless sessions are built for Linux only (XR_KHR_convert_timespec_time); run without --headless".into()))
}

/// Frames from an OpenXR runtime through a headless (input-only) session, which has no frame
/// loop (see the module docs): paced by [`OpenXrSettings::headless_period_ns`], timed by
/// `XR_KHR_convert_timespec_time`.
pub struct OpenXrSource {
    // field order is drop order: spaces and actions before the session, the session before
    // the instance
    input: Input,
    base: xr::Space,
    session: xr::Session<xr::Headless>,
    instance: xr::Instance,
    base_kind: xr::ReferenceSpaceType,
    runtime_name: String,
    life: Lifecycle,
    period: std::time::Duration,
    next_tick: Option<std::time::Instant>,
    exit_requested: bool,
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
        if !available.khr_convert_timespec_time {
            return Err(OpenXrError::Missing("has no XR_KHR_convert_timespec_time, which a headless session (no frame loop) needs for its time; without --headless, tandem-xr renders and takes its time from the frame loop (docs/xr.md)".into()));
        }
        let mut exts = xr::ExtensionSet::default();
        exts.mnd_headless = true;
        exts.khr_convert_timespec_time = true;
        let (instance, system, runtime_name) = create_instance(&entry, &settings.application_name, &exts)?;
        let actions = Input::create_actions(&instance)?;
        // SAFETY: a headless session has no graphics binding to keep alive. Its frame waiter and
        // stream are dropped: a headless session has no frame loop.
        let (session, _, _) = unsafe { instance.create_session::<xr::Headless>(system, &xr::headless::SessionCreateInfo {}) }.ctx("xrCreateSession")?;
        let input = Input::attach(actions, &instance, &session, settings.calibration)?;
        let (base, base_kind) = base_space(&session)?;
        Ok(OpenXrSource {
            input,
            base,
            session,
            instance,
            base_kind,
            runtime_name,
            life: Lifecycle::new(),
            period: std::time::Duration::from_nanos(settings.headless_period_ns.max(1)),
            next_tick: None,
            exit_requested: false,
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
        self.input.interaction_profile(&self.instance, &self.session, hand)
    }

    /// The session state the runtime last reported.
    pub fn session_state(&self) -> xr::SessionState {
        self.life.state
    }

    /// Asks the runtime to end the session (it goes on to STOPPING; `next_xr_frame` then ends
    /// it and returns `None`). Before the session runs, it ends at once.
    pub fn request_exit(&mut self) -> Result<(), OpenXrError> {
        if self.exit_requested {
            return Ok(());
        }
        self.exit_requested = true;
        if self.life.running {
            self.session.request_exit().ctx("xrRequestExitSession")?;
        } else {
            self.life.finished = true;
        }
        Ok(())
    }

    /// Sleeps until the next frame is due.
    fn pace(&mut self) {
        let now = std::time::Instant::now();
        let due = self.next_tick.unwrap_or(now);
        if due > now {
            std::thread::sleep(due - now);
        }
        // after a stall, start afresh rather than catching up in a burst
        let next = due + self.period;
        self.next_tick = Some(if next < now { now + self.period } else { next });
    }

    /// The next focused frame, or `None` once the session has ended. The session runs at the
    /// settings' period; while it is not running, or not focused, it checks for events at that
    /// period too.
    pub fn next_xr_frame(&mut self) -> Result<Option<ControllerFrame>, OpenXrError> {
        loop {
            self.life.poll(&self.instance, &self.session)?;
            if self.life.finished {
                return Ok(None);
            }
            self.pace();
            if !self.life.running || self.life.state != xr::SessionState::FOCUSED {
                continue;
            }
            if !self.input.sync(&self.session)? {
                // focus went between the last event and the sync: the state change is queued
                continue;
            }
            let time = now(&self.instance)?;
            let frame = self.input.locate(&self.session, &self.base, time)?;
            self.frames += 1;
            return Ok(Some(frame));
        }
    }
}

impl FrameSource for OpenXrSource {
    fn next_frame(&mut self, _state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        self.next_xr_frame().map_err(|e| SessionError::Source(Box::new(e)))
    }

    fn request_exit(&mut self) -> Result<(), SessionError> {
        OpenXrSource::request_exit(self).map_err(|e| SessionError::Source(Box::new(e)))
    }
}

/// A live frame source whose runtime may fail or go away mid-session: the failure ends the
/// session like its end would (the END follows, so the hierarchy finishes the journal with every
/// frame and edit so far), and is kept for the caller to report ([`EndOnFailure::failure`]).
#[derive(Debug)]
pub struct EndOnFailure {
    inner: Box<dyn FrameSource>,
    failure: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

/// Where [`EndOnFailure`] keeps the failure (shared: the source itself moves into the session).
#[derive(Clone, Debug, Default)]
pub struct FailureSlot(std::sync::Arc<std::sync::Mutex<Option<String>>>);

impl FailureSlot {
    /// The failure that ended the session, if one did.
    pub fn failure(&self) -> Option<String> {
        self.0.lock().map(|f| f.clone()).unwrap_or_else(|e| e.into_inner().clone())
    }
}

impl EndOnFailure {
    /// Wraps `inner`; the failure, if any, goes to the returned slot.
    pub fn new(inner: Box<dyn FrameSource>) -> (EndOnFailure, FailureSlot) {
        let slot = FailureSlot::default();
        (EndOnFailure { inner, failure: slot.0.clone() }, slot)
    }
}

impl FrameSource for EndOnFailure {
    fn next_frame(&mut self, state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        if self.failure.lock().map(|f| f.is_some()).unwrap_or(true) {
            return Ok(None);
        }
        match self.inner.next_frame(state) {
            Err(e) => {
                tracing::error!("{e}; ending the session: the journal is finished with every frame so far");
                if let Ok(mut f) = self.failure.lock() {
                    *f = Some(e.to_string());
                }
                Ok(None)
            }
            ok => ok,
        }
    }

    fn request_exit(&mut self) -> Result<(), SessionError> {
        self.inner.request_exit()
    }
}

/// Makes system calls interrupted by SIGINT or SIGTERM restart (`SA_RESTART`, keeping the handler
/// iceoryx2 installed). A runtime's client library talks to its service over a socket (Monado's
/// does): without this, Ctrl-C in the middle of such a call fails it (`EINTR`), and Monado's
/// client then takes its session as lost (`XR_ERROR_SESSION_LOST` at the `xrRequestExitSession`
/// that follows). The wait set still wakes on the signal (`epoll_wait` is never restarted).
#[cfg(unix)]
pub fn restart_calls_interrupted_by_signals() {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: reads the current action into a zeroed struct and writes it back with one
        // more flag; no handler is changed.
        unsafe {
            let mut act: libc::sigaction = std::mem::zeroed();
            if libc::sigaction(sig, std::ptr::null(), &mut act) == 0 && act.sa_sigaction != libc::SIG_DFL && act.sa_sigaction != libc::SIG_IGN {
                act.sa_flags |= libc::SA_RESTART;
                libc::sigaction(sig, &act, std::ptr::null_mut());
            }
        }
    }
}

/// Nothing to do where there are no POSIX signals.
#[cfg(not(unix))]
pub fn restart_calls_interrupted_by_signals() {}
