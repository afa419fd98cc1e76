//! An OpenXR runtime for tests. The system OpenXR loader (Debian's `libopenxr-loader1`) loads
//! it through `XR_RUNTIME_JSON` like any runtime; it offers one head-mounted system with two
//! controllers whose poses and inputs come, frame by frame, from a session file
//! ([`session_file`], named by `TANDEM_XR_TEST_SESSION`). So an OpenXR application (tandem-xr)
//! runs end to end in CI without a headset.
//!
//! Implemented: loader negotiation, instance (API 1.0, extensions `XR_MND_headless`,
//! `XR_KHR_vulkan_enable2`, `XR_KHR_convert_timespec_time`, `XR_FB_touch_controller_pro`,
//! `XR_META_touch_controller_plus`), system, headless or Vulkan-bound session, the session state
//! machine and every call-order rule of the frame loop with the specification's codes
//! ([`lifecycle`]), the runtime's clock for sessions with and without a frame loop, paths, action
//! sets, actions, suggested bindings for every interaction profile the specification defines
//! ([`profiles`]; the session file's profile is the one played), attach, sync,
//! boolean/float/vector2/pose action states, haptics (checked, felt by no one), bound sources
//! and their names, reference spaces (VIEW, LOCAL, STAGE; LOCAL and STAGE coincide; bounds
//! unavailable), action spaces and `xrLocateSpace`; for Vulkan sessions ([`vulkan`]): Vulkan
//! instance and device creation through the app's `vkGetInstanceProcAddr`, the stereo view
//! configuration, `xrLocateViews` (eyes ±32 mm from the file's head pose), swapchains of linear
//! host-visible `VkImage`s on the app's device, and checked projection layers at `xrEndFrame`,
//! optionally captured to files. There is no compositor and no pacing to a clock.

// FFI: this crate is a C-ABI shared library called by the OpenXR loader; every entry point
// takes raw pointers from C. The unsafe code is confined to reading and writing through those
// pointers after null checks.
#![allow(unsafe_code)]

pub mod manifest;
pub mod profiles;
pub mod session_file;

use std::collections::{BTreeMap, VecDeque};
use std::ffi::{c_char, CStr};
use std::sync::Mutex;

use openxr_sys as xr;
use openxr_sys::Handle as _;
use session_file::{FrameSample, PoseF32, SessionFile, SESSION_ENV};

/// The runtime's name in `xrGetInstanceProperties`.
pub const RUNTIME_NAME: &str = "Tandem OpenXR test runtime";
/// `XR_MND_headless`: sessions without graphics (input only).
const HEADLESS_EXT: &str = "XR_MND_headless";
const HEADLESS_EXT_VERSION: u32 = 2;
/// `XR_KHR_convert_timespec_time`: the clock of a session without a frame loop.
pub const TIMESPEC_EXT: &str = "XR_KHR_convert_timespec_time";
const SYSTEM_ID: u64 = 1;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Src {
    Trigger,
    Squeeze,
    Primary,
    Secondary,
    Stick,
    /// One axis of the thumbstick (0: x, 1: y).
    StickAxis(usize),
    StickClick,
    Menu,
    Select,
    Aim,
    Grip,
    /// An input of the profile the session file does not record (a touch sensor, a trackpad,
    /// a force): bound, and always at rest.
    Rest,
    /// A haptic output.
    Haptic,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Val {
    B(bool),
    F(f32),
    V([f32; 2]),
    Pose,
}

#[derive(Debug)]
enum Event {
    State { session: u64, state: xr::SessionState, time_ns: i64 },
    ProfileChanged { session: u64 },
}

#[derive(Debug)]
struct Inst {
    paths: Vec<String>,
    headless: bool,
    file: SessionFile,
    suggested: BTreeMap<u64, Vec<(u64, u64)>>,
    events: VecDeque<Event>,
    /// `XR_KHR_vulkan_enable2` enabled.
    vulkan: bool,
    requirements_queried: bool,
    /// The app's `vkGetInstanceProcAddr` and the `VkInstance` created through it.
    vk: Option<(ash::vk::PFN_vkGetInstanceProcAddr, u64)>,
    vk_physical: Option<u64>,
    /// The enabled extensions (names).
    extensions: Vec<String>,
    /// The clock: the display time of the sample a session of this instance is on (see
    /// [`lifecycle`]); `None` before any.
    clock_ns: Option<i64>,
}

#[derive(Debug, Default, Clone, Copy)]
struct Synced {
    value: Option<Val>,
    changed: bool,
    last_change_ns: i64,
}

#[derive(Debug)]
struct Sess {
    instance: u64,
    state: xr::SessionState,
    running: bool,
    next_frame: usize,
    current: Option<usize>,
    /// What moves the session from one sample of the file to the next.
    clock: lifecycle::Clock,
    /// A frame has been waited for and not begun yet.
    waited: bool,
    attached: Vec<u64>,
    /// Per action: the (hand, source, binding path) of each binding of the played profile.
    bound: BTreeMap<u64, Vec<(usize, Src, u64)>>,
    synced: BTreeMap<u64, [Synced; 2]>,
    stop_queued: bool,
    /// The Vulkan binding (None: headless).
    gfx: Option<vulkan::Gfx>,
    begun: bool,
    frames_ended: u64,
}

#[derive(Debug, Clone, Copy)]
enum SpaceKind {
    Ref(xr::ReferenceSpaceType),
    Action { action: u64, hand: Option<usize> },
}

#[derive(Debug)]
struct Spc {
    session: u64,
    kind: SpaceKind,
    pose: PoseF32,
}

#[derive(Debug)]
struct ASet {
    instance: u64,
    attached: bool,
}

#[derive(Debug)]
struct Act {
    set: u64,
    ty: xr::ActionType,
    hands: Vec<usize>,
}

#[derive(Debug)]
struct Runtime {
    next: u64,
    instances: BTreeMap<u64, Inst>,
    sessions: BTreeMap<u64, Sess>,
    spaces: BTreeMap<u64, Spc>,
    sets: BTreeMap<u64, ASet>,
    actions: BTreeMap<u64, Act>,
    swapchains: BTreeMap<u64, vulkan::Swch>,
}

impl Runtime {
    const fn new() -> Runtime {
        Runtime {
            next: 1,
            instances: BTreeMap::new(),
            sessions: BTreeMap::new(),
            spaces: BTreeMap::new(),
            sets: BTreeMap::new(),
            actions: BTreeMap::new(),
            swapchains: BTreeMap::new(),
        }
    }
    fn handle(&mut self) -> u64 {
        self.next += 1;
        self.next
    }
}

static RT: Mutex<Runtime> = Mutex::new(Runtime::new());

fn with_rt(f: impl FnOnce(&mut Runtime) -> xr::Result) -> xr::Result {
    match RT.lock() {
        Ok(mut rt) => f(&mut rt),
        Err(_) => xr::Result::ERROR_RUNTIME_FAILURE,
    }
}

macro_rules! check {
    ($cond:expr, $err:ident) => {
        if !$cond {
            return xr::Result::$err;
        }
    };
}

macro_rules! get {
    ($map:expr, $key:expr) => {
        match $map.get(&$key) {
            Some(v) => v,
            None => return xr::Result::ERROR_HANDLE_INVALID,
        }
    };
}

macro_rules! get_mut {
    ($map:expr, $key:expr) => {
        match $map.get_mut(&$key) {
            Some(v) => v,
            None => return xr::Result::ERROR_HANDLE_INVALID,
        }
    };
}

// after the macros they use
mod actions;
mod instance;
mod lifecycle;
mod math;
mod space;
pub mod vulkan;

use instance::*;
use math::*;
use space::*;

fn put_str(dst: &mut [c_char], s: &str) {
    let n = s.len().min(dst.len().saturating_sub(1));
    for (d, b) in dst.iter_mut().zip(s.bytes().take(n)) {
        *d = b as c_char;
    }
    if let Some(z) = dst.get_mut(n) {
        *z = 0;
    }
}

/// # Safety
/// `arr` must hold a NUL-terminated string.
unsafe fn fixed_str(arr: &[c_char]) -> Option<String> {
    if !arr.contains(&0) {
        return None;
    }
    unsafe { CStr::from_ptr(arr.as_ptr()) }.to_str().ok().map(str::to_string)
}

/// The two-call idiom for a list of `T`.
///
/// # Safety
/// `count_out` must be valid; `out` must hold `capacity` elements when `capacity > 0`.
unsafe fn two_call<T: Copy>(items: &[T], capacity: u32, count_out: *mut u32, out: *mut T) -> xr::Result {
    check!(!count_out.is_null(), ERROR_VALIDATION_FAILURE);
    unsafe { *count_out = items.len() as u32 };
    if capacity == 0 {
        return xr::Result::SUCCESS;
    }
    check!((capacity as usize) >= items.len(), ERROR_SIZE_INSUFFICIENT);
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    for (k, it) in items.iter().enumerate() {
        unsafe { *out.add(k) = *it };
    }
    xr::Result::SUCCESS
}

fn valid_path(s: &str) -> bool {
    s.starts_with('/')
        && !s.ends_with('/')
        && !s.contains("//")
        && s.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"-_./".contains(&b))
}

fn frame_at(file: &SessionFile, time_ns: i64) -> Option<&FrameSample> {
    let k = file.frames.partition_point(|f| f.display_time_ns <= time_ns);
    file.frames.get(k.saturating_sub(1))
}

fn focused(s: &Sess) -> bool {
    s.state == xr::SessionState::FOCUSED
}

impl Runtime {
    /// The pose of a space in stage space at a time, and whether it is tracked.
    fn stage_pose(&self, space: &Spc, time_ns: i64) -> Option<PoseF32> {
        let sess = self.sessions.get(&space.session)?;
        let inst = self.instances.get(&sess.instance)?;
        let frame = frame_at(&inst.file, time_ns)?;
        let base = match space.kind {
            SpaceKind::Ref(xr::ReferenceSpaceType::VIEW) => frame.head,
            SpaceKind::Ref(_) => PoseF32::IDENTITY,
            SpaceKind::Action { action, hand } => {
                if !focused(sess) {
                    return None;
                }
                let bound = sess.bound.get(&action)?;
                let (h, src, _) = bound.iter().find(|(h, src, _)| hand.is_none_or(|w| w == *h) && matches!(src, Src::Aim | Src::Grip))?;
                let s = &frame.hands[*h];
                match src {
                    Src::Aim if s.aim_valid => s.aim,
                    Src::Grip if s.grip_valid => s.grip,
                    _ => return None,
                }
            }
        };
        if is_identity(&space.pose) {
            Some(base)
        } else {
            Some(compose(&base, &space.pose))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// entry points

/// The loader's entry point into the runtime.
///
/// # Safety
/// Called by the OpenXR loader with valid or null pointers.
#[no_mangle]
pub unsafe extern "system" fn xrNegotiateLoaderRuntimeInterface(
    info: *const xr::NegotiateLoaderInfo,
    request: *mut xr::NegotiateRuntimeRequest,
) -> xr::Result {
    check!(!info.is_null() && !request.is_null(), ERROR_INITIALIZATION_FAILED);
    let (info, req) = unsafe { (&*info, &mut *request) };
    check!(info.struct_type == xr::NegotiateLoaderInfo::TYPE, ERROR_INITIALIZATION_FAILED);
    check!(req.struct_type == xr::NegotiateRuntimeRequest::TYPE, ERROR_INITIALIZATION_FAILED);
    let want = xr::CURRENT_LOADER_RUNTIME_VERSION as u32;
    check!(info.min_interface_version <= want && want <= info.max_interface_version, ERROR_INITIALIZATION_FAILED);
    check!(info.max_api_version.major() >= 1 && info.min_api_version.major() <= 1, ERROR_INITIALIZATION_FAILED);
    req.runtime_interface_version = want;
    req.runtime_api_version = xr::Version::new(1, 0, 34);
    req.get_instance_proc_addr = Some(get_instance_proc_addr);
    xr::Result::SUCCESS
}

unsafe extern "system" fn unsupported() -> xr::Result {
    xr::Result::ERROR_FUNCTION_UNSUPPORTED
}

/// OpenXR 1.0 core functions this runtime answers with `XR_ERROR_FUNCTION_UNSUPPORTED` (the
/// loader answers this one itself; a runtime is never asked).
const UNSUPPORTED: &[&str] = &["xrEnumerateApiLayerProperties"];

macro_rules! pfn {
    ($ty:ty, $f:expr) => {{
        let f: $ty = $f;
        // SAFETY: function pointers of any signature share one representation; the caller
        // casts back to the signature the name promises.
        Some(unsafe { std::mem::transmute::<$ty, xr::pfn::VoidFunction>(f) })
    }};
}

fn lookup(name: &str) -> Option<xr::pfn::VoidFunction> {
    use xr::pfn as p;
    match name {
        "xrGetInstanceProcAddr" => pfn!(p::GetInstanceProcAddr, get_instance_proc_addr),
        "xrEnumerateInstanceExtensionProperties" => pfn!(p::EnumerateInstanceExtensionProperties, enumerate_instance_extension_properties),
        "xrCreateInstance" => pfn!(p::CreateInstance, create_instance),
        "xrDestroyInstance" => pfn!(p::DestroyInstance, destroy_instance),
        "xrResultToString" => pfn!(p::ResultToString, result_to_string),
        "xrStructureTypeToString" => pfn!(p::StructureTypeToString, structure_type_to_string),
        "xrGetInstanceProperties" => pfn!(p::GetInstanceProperties, get_instance_properties),
        "xrGetSystem" => pfn!(p::GetSystem, get_system),
        "xrGetSystemProperties" => pfn!(p::GetSystemProperties, get_system_properties),
        "xrCreateSession" => pfn!(p::CreateSession, lifecycle::create_session),
        "xrDestroySession" => pfn!(p::DestroySession, lifecycle::destroy_session),
        "xrBeginSession" => pfn!(p::BeginSession, lifecycle::begin_session),
        "xrEndSession" => pfn!(p::EndSession, lifecycle::end_session),
        "xrRequestExitSession" => pfn!(p::RequestExitSession, lifecycle::request_exit_session),
        "xrPollEvent" => pfn!(p::PollEvent, lifecycle::poll_event),
        "xrWaitFrame" => pfn!(p::WaitFrame, lifecycle::wait_frame),
        "xrBeginFrame" => pfn!(p::BeginFrame, lifecycle::begin_frame),
        "xrEndFrame" => pfn!(p::EndFrame, lifecycle::end_frame),
        "xrStringToPath" => pfn!(p::StringToPath, string_to_path),
        "xrPathToString" => pfn!(p::PathToString, path_to_string),
        "xrEnumerateReferenceSpaces" => pfn!(p::EnumerateReferenceSpaces, enumerate_reference_spaces),
        "xrCreateReferenceSpace" => pfn!(p::CreateReferenceSpace, create_reference_space),
        "xrCreateActionSpace" => pfn!(p::CreateActionSpace, create_action_space),
        "xrDestroySpace" => pfn!(p::DestroySpace, destroy_space),
        "xrLocateSpace" => pfn!(p::LocateSpace, locate_space),
        "xrCreateActionSet" => pfn!(p::CreateActionSet, actions::create_action_set),
        "xrDestroyActionSet" => pfn!(p::DestroyActionSet, actions::destroy_action_set),
        "xrCreateAction" => pfn!(p::CreateAction, actions::create_action),
        "xrDestroyAction" => pfn!(p::DestroyAction, actions::destroy_action),
        "xrSuggestInteractionProfileBindings" => pfn!(p::SuggestInteractionProfileBindings, actions::suggest_bindings),
        "xrAttachSessionActionSets" => pfn!(p::AttachSessionActionSets, actions::attach_action_sets),
        "xrGetCurrentInteractionProfile" => pfn!(p::GetCurrentInteractionProfile, actions::get_current_interaction_profile),
        "xrSyncActions" => pfn!(p::SyncActions, actions::sync_actions),
        "xrGetActionStateBoolean" => pfn!(p::GetActionStateBoolean, actions::get_action_state_boolean),
        "xrGetActionStateFloat" => pfn!(p::GetActionStateFloat, actions::get_action_state_float),
        "xrGetActionStateVector2f" => pfn!(p::GetActionStateVector2f, actions::get_action_state_vector2f),
        "xrGetActionStatePose" => pfn!(p::GetActionStatePose, actions::get_action_state_pose),
        "xrApplyHapticFeedback" => pfn!(p::ApplyHapticFeedback, actions::apply_haptic_feedback),
        "xrStopHapticFeedback" => pfn!(p::StopHapticFeedback, actions::stop_haptic_feedback),
        "xrEnumerateBoundSourcesForAction" => pfn!(p::EnumerateBoundSourcesForAction, actions::enumerate_bound_sources),
        "xrGetInputSourceLocalizedName" => pfn!(p::GetInputSourceLocalizedName, actions::get_input_source_localized_name),
        "xrGetReferenceSpaceBoundsRect" => pfn!(p::GetReferenceSpaceBoundsRect, get_reference_space_bounds_rect),
        "xrConvertTimespecTimeToTimeKHR" => pfn!(p::ConvertTimespecTimeToTimeKHR, lifecycle::convert_timespec_to_time),
        "xrConvertTimeToTimespecTimeKHR" => pfn!(p::ConvertTimeToTimespecTimeKHR, lifecycle::convert_time_to_timespec),
        "xrEnumerateSwapchainFormats" => pfn!(p::EnumerateSwapchainFormats, vulkan::enumerate_swapchain_formats),
        "xrCreateSwapchain" => pfn!(p::CreateSwapchain, vulkan::create_swapchain),
        "xrDestroySwapchain" => pfn!(p::DestroySwapchain, vulkan::destroy_swapchain),
        "xrEnumerateSwapchainImages" => pfn!(p::EnumerateSwapchainImages, vulkan::enumerate_swapchain_images),
        "xrAcquireSwapchainImage" => pfn!(p::AcquireSwapchainImage, vulkan::acquire_swapchain_image),
        "xrWaitSwapchainImage" => pfn!(p::WaitSwapchainImage, vulkan::wait_swapchain_image),
        "xrReleaseSwapchainImage" => pfn!(p::ReleaseSwapchainImage, vulkan::release_swapchain_image),
        "xrEnumerateViewConfigurations" => pfn!(p::EnumerateViewConfigurations, vulkan::enumerate_view_configurations),
        "xrGetViewConfigurationProperties" => pfn!(p::GetViewConfigurationProperties, vulkan::get_view_configuration_properties),
        "xrEnumerateViewConfigurationViews" => pfn!(p::EnumerateViewConfigurationViews, vulkan::enumerate_view_configuration_views),
        "xrEnumerateEnvironmentBlendModes" => pfn!(p::EnumerateEnvironmentBlendModes, vulkan::enumerate_environment_blend_modes),
        "xrLocateViews" => pfn!(p::LocateViews, vulkan::locate_views),
        "xrGetVulkanGraphicsRequirements2KHR" => pfn!(p::GetVulkanGraphicsRequirements2KHR, vulkan::get_requirements2),
        "xrCreateVulkanInstanceKHR" => pfn!(p::CreateVulkanInstanceKHR, vulkan::create_vulkan_instance),
        "xrGetVulkanGraphicsDevice2KHR" => pfn!(p::GetVulkanGraphicsDevice2KHR, vulkan::get_vulkan_graphics_device2),
        "xrCreateVulkanDeviceKHR" => pfn!(p::CreateVulkanDeviceKHR, vulkan::create_vulkan_device),
        n if UNSUPPORTED.contains(&n) => {
            // SAFETY: on the C ABIs OpenXR runs on (x86-64 System V and Windows, AArch64) a
            // callee that takes no arguments may be called with any; it only returns a code.
            Some(unsafe { std::mem::transmute::<unsafe extern "system" fn() -> xr::Result, xr::pfn::VoidFunction>(unsupported) })
        }
        _ => None,
    }
}

unsafe extern "system" fn get_instance_proc_addr(
    _instance: xr::Instance,
    name: *const c_char,
    function: *mut Option<xr::pfn::VoidFunction>,
) -> xr::Result {
    check!(!name.is_null() && !function.is_null(), ERROR_VALIDATION_FAILURE);
    let Ok(name) = unsafe { CStr::from_ptr(name) }.to_str() else { return xr::Result::ERROR_VALIDATION_FAILURE };
    let f = lookup(name);
    unsafe { *function = f };
    if f.is_some() {
        xr::Result::SUCCESS
    } else {
        xr::Result::ERROR_FUNCTION_UNSUPPORTED
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_compose_and_invert() {
        let a = PoseF32 { position: [1.0, 2.0, 3.0], orientation: [0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2, std::f32::consts::FRAC_1_SQRT_2] };
        let id = compose(&inverse(&a), &a);
        for k in 0..3 {
            assert!(id.position[k].abs() < 1e-6);
        }
        assert!((id.orientation[3].abs() - 1.0).abs() < 1e-6);
        // 90° about z takes x to y
        let p = compose(&a, &PoseF32 { position: [1.0, 0.0, 0.0], orientation: [0.0, 0.0, 0.0, 1.0] });
        assert!((p.position[0] - 1.0).abs() < 1e-6 && (p.position[1] - 3.0).abs() < 1e-6);
    }

    #[test]
    fn every_lookup_name_resolves() {
        for n in UNSUPPORTED.iter().chain(["xrCreateInstance", "xrLocateSpace", "xrSyncActions"].iter()) {
            assert!(lookup(n).is_some(), "{n}");
        }
        for n in ["xrCreateVulkanInstanceKHR", "xrCreateVulkanDeviceKHR", "xrGetVulkanGraphicsDevice2KHR", "xrGetVulkanGraphicsRequirements2KHR", "xrLocateViews", "xrCreateSwapchain"] {
            assert!(lookup(n).is_some(), "{n}");
        }
        assert!(lookup("xrCreateSwapchainAndroidSurfaceKHR").is_none());
    }
}
