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
mod lifecycle;
pub mod vulkan;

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

fn qmul(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn qrot(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let r = qmul(qmul(q, [v[0], v[1], v[2], 0.0]), [-q[0], -q[1], -q[2], q[3]]);
    [r[0], r[1], r[2]]
}

fn compose(a: &PoseF32, b: &PoseF32) -> PoseF32 {
    let t = qrot(a.orientation, b.position);
    PoseF32 {
        position: [a.position[0] + t[0], a.position[1] + t[1], a.position[2] + t[2]],
        orientation: qmul(a.orientation, b.orientation),
    }
}

fn inverse(a: &PoseF32) -> PoseF32 {
    let q = [-a.orientation[0], -a.orientation[1], -a.orientation[2], a.orientation[3]];
    let t = qrot(q, a.position);
    PoseF32 { position: [-t[0], -t[1], -t[2]], orientation: q }
}

fn to_posef(p: &PoseF32) -> xr::Posef {
    xr::Posef {
        orientation: xr::Quaternionf { x: p.orientation[0], y: p.orientation[1], z: p.orientation[2], w: p.orientation[3] },
        position: xr::Vector3f { x: p.position[0], y: p.position[1], z: p.position[2] },
    }
}

fn from_posef(p: &xr::Posef) -> PoseF32 {
    PoseF32 {
        position: [p.position.x, p.position.y, p.position.z],
        orientation: [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w],
    }
}

fn is_identity(p: &PoseF32) -> bool {
    *p == PoseF32::IDENTITY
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

/// The extensions offered, with their versions.
const OFFERED: [(&str, u32); 5] = [
    (HEADLESS_EXT, HEADLESS_EXT_VERSION),
    (vulkan::VULKAN_EXT, vulkan::VULKAN_EXT_VERSION),
    (TIMESPEC_EXT, 1),
    (profiles::TOUCH_PRO_EXT, 1),
    (profiles::TOUCH_PLUS_EXT, 1),
];

unsafe extern "system" fn enumerate_instance_extension_properties(
    layer: *const c_char,
    capacity: u32,
    count: *mut u32,
    props: *mut xr::ExtensionProperties,
) -> xr::Result {
    check!(layer.is_null(), ERROR_API_LAYER_NOT_PRESENT);
    check!(!count.is_null(), ERROR_VALIDATION_FAILURE);
    let offered = OFFERED;
    unsafe { *count = offered.len() as u32 };
    if capacity == 0 {
        return xr::Result::SUCCESS;
    }
    check!(capacity as usize >= offered.len(), ERROR_SIZE_INSUFFICIENT);
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    for (k, (name, version)) in offered.iter().enumerate() {
        let p = unsafe { &mut *props.add(k) };
        put_str(&mut p.extension_name, name);
        p.extension_version = *version;
    }
    xr::Result::SUCCESS
}

unsafe extern "system" fn create_instance(info: *const xr::InstanceCreateInfo, out: *mut xr::Instance) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let v = info.application_info.api_version;
    check!(v.major() == 1 && v.minor() == 0, ERROR_API_VERSION_UNSUPPORTED);
    let mut extensions = Vec::new();
    for k in 0..info.enabled_extension_count as usize {
        let name = unsafe { CStr::from_ptr(*info.enabled_extension_names.add(k)) };
        match name.to_str() {
            Ok(n) if OFFERED.iter().any(|(o, _)| *o == n) => extensions.push(n.to_string()),
            _ => return xr::Result::ERROR_EXTENSION_NOT_PRESENT,
        }
    }
    let headless = extensions.iter().any(|e| e == HEADLESS_EXT);
    let vulkan = extensions.iter().any(|e| e == vulkan::VULKAN_EXT);
    let file = match std::env::var_os(SESSION_ENV) {
        Some(path) => match SessionFile::read(std::path::Path::new(&path)) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{RUNTIME_NAME}: {e}");
                return xr::Result::ERROR_INITIALIZATION_FAILED;
            }
        },
        None => {
            eprintln!("{RUNTIME_NAME}: set {SESSION_ENV} to a session file (write one from a script with `tandem xr-session SCRIPT OUT.json`)");
            return xr::Result::ERROR_INITIALIZATION_FAILED;
        }
    };
    with_rt(|rt| {
        let h = rt.handle();
        rt.instances.insert(h, Inst {
                extensions,
                clock_ns: None,
                paths: Vec::new(),
                headless,
                file,
                suggested: BTreeMap::new(),
                events: VecDeque::new(),
                vulkan,
                requirements_queried: false,
                vk: None,
                vk_physical: None,
            });
        unsafe { *out = xr::Instance::from_raw(h) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn destroy_instance(instance: xr::Instance) -> xr::Result {
    with_rt(|rt| {
        let i = instance.into_raw();
        check!(rt.instances.remove(&i).is_some(), ERROR_HANDLE_INVALID);
        let sessions: Vec<u64> = rt.sessions.iter().filter(|(_, s)| s.instance == i).map(|(k, _)| *k).collect();
        for s in sessions {
            vulkan::destroy_swapchains_of(rt, s);
            rt.sessions.remove(&s);
            rt.spaces.retain(|_, sp| sp.session != s);
        }
        let sets: Vec<u64> = rt.sets.iter().filter(|(_, s)| s.instance == i).map(|(k, _)| *k).collect();
        for s in sets {
            rt.sets.remove(&s);
            rt.actions.retain(|_, a| a.set != s);
        }
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn result_to_string(_i: xr::Instance, value: xr::Result, buffer: *mut c_char) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    let raw = value.into_raw();
    let dbg = format!("{value:?}");
    let text = if dbg.parse::<i32>().is_ok() {
        if raw >= 0 {
            format!("XR_UNKNOWN_SUCCESS_{raw}")
        } else {
            format!("XR_UNKNOWN_FAILURE_{}", -raw)
        }
    } else {
        format!("XR_{dbg}")
    };
    let dst = unsafe { std::slice::from_raw_parts_mut(buffer, xr::MAX_RESULT_STRING_SIZE) };
    put_str(dst, &text);
    xr::Result::SUCCESS
}

unsafe extern "system" fn structure_type_to_string(_i: xr::Instance, value: xr::StructureType, buffer: *mut c_char) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    let dbg = format!("{value:?}");
    let text = if dbg.parse::<i32>().is_ok() { format!("XR_UNKNOWN_STRUCTURE_TYPE_{dbg}") } else { format!("XR_TYPE_{dbg}") };
    let dst = unsafe { std::slice::from_raw_parts_mut(buffer, xr::MAX_STRUCTURE_NAME_SIZE) };
    put_str(dst, &text);
    xr::Result::SUCCESS
}

unsafe extern "system" fn get_instance_properties(instance: xr::Instance, props: *mut xr::InstanceProperties) -> xr::Result {
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        let p = unsafe { &mut *props };
        p.runtime_version = xr::Version::new(0, 1, 0);
        put_str(&mut p.runtime_name, RUNTIME_NAME);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn get_system(instance: xr::Instance, info: *const xr::SystemGetInfo, out: *mut xr::SystemId) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        check!(unsafe { (*info).form_factor } == xr::FormFactor::HEAD_MOUNTED_DISPLAY, ERROR_FORM_FACTOR_UNSUPPORTED);
        unsafe { *out = xr::SystemId::from_raw(SYSTEM_ID) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn get_system_properties(instance: xr::Instance, system: xr::SystemId, props: *mut xr::SystemProperties) -> xr::Result {
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        let p = unsafe { &mut *props };
        p.system_id = system;
        p.vendor_id = 0;
        put_str(&mut p.system_name, "Tandem scripted headset");
        p.graphics_properties = xr::SystemGraphicsProperties { max_swapchain_image_height: 0, max_swapchain_image_width: 0, max_layer_count: 0 };
        p.tracking_properties = xr::SystemTrackingProperties { orientation_tracking: xr::TRUE, position_tracking: xr::TRUE };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn string_to_path(instance: xr::Instance, s: *const c_char, out: *mut xr::Path) -> xr::Result {
    check!(!s.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let Ok(text) = unsafe { CStr::from_ptr(s) }.to_str() else { return xr::Result::ERROR_PATH_FORMAT_INVALID };
    check!(valid_path(text), ERROR_PATH_FORMAT_INVALID);
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        let id = match inst.paths.iter().position(|p| p == text) {
            Some(k) => k + 1,
            None => {
                inst.paths.push(text.to_string());
                inst.paths.len()
            }
        };
        unsafe { *out = xr::Path::from_raw(id as u64) };
        xr::Result::SUCCESS
    })
}

fn path_str(inst: &Inst, p: xr::Path) -> Option<&str> {
    let k = p.into_raw() as usize;
    inst.paths.get(k.checked_sub(1)?).map(String::as_str)
}

unsafe extern "system" fn path_to_string(instance: xr::Instance, path: xr::Path, capacity: u32, count: *mut u32, buffer: *mut c_char) -> xr::Result {
    with_rt(|rt| {
        let inst = get!(rt.instances, instance.into_raw());
        let Some(s) = path_str(inst, path) else { return xr::Result::ERROR_PATH_INVALID };
        let mut bytes: Vec<c_char> = s.bytes().map(|b| b as c_char).collect();
        bytes.push(0);
        unsafe { two_call(&bytes, capacity, count, buffer) }
    })
}

fn ref_space_name(t: xr::ReferenceSpaceType) -> &'static str {
    match t {
        xr::ReferenceSpaceType::VIEW => "VIEW",
        xr::ReferenceSpaceType::LOCAL => "LOCAL",
        xr::ReferenceSpaceType::STAGE => "STAGE",
        _ => "",
    }
}

fn offered_spaces(file: &SessionFile) -> Vec<xr::ReferenceSpaceType> {
    [xr::ReferenceSpaceType::VIEW, xr::ReferenceSpaceType::LOCAL, xr::ReferenceSpaceType::STAGE]
        .into_iter()
        .filter(|t| file.reference_spaces.iter().any(|s| s == ref_space_name(*t)))
        .collect()
}

unsafe extern "system" fn enumerate_reference_spaces(session: xr::Session, capacity: u32, count: *mut u32, out: *mut xr::ReferenceSpaceType) -> xr::Result {
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        let inst = get!(rt.instances, sess.instance);
        unsafe { two_call(&offered_spaces(&inst.file), capacity, count, out) }
    })
}

unsafe extern "system" fn create_reference_space(session: xr::Session, info: *const xr::ReferenceSpaceCreateInfo, out: *mut xr::Space) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        let inst = get!(rt.instances, sess.instance);
        check!(offered_spaces(&inst.file).contains(&info.reference_space_type), ERROR_REFERENCE_SPACE_UNSUPPORTED);
        let h = rt.handle();
        rt.spaces.insert(h, Spc { session: s, kind: SpaceKind::Ref(info.reference_space_type), pose: from_posef(&info.pose_in_reference_space) });
        unsafe { *out = xr::Space::from_raw(h) };
        xr::Result::SUCCESS
    })
}

/// The play area's bounds: unknown (`XR_SPACE_BOUNDS_UNAVAILABLE`, extent zero), as a runtime
/// without a configured boundary answers.
unsafe extern "system" fn get_reference_space_bounds_rect(session: xr::Session, ty: xr::ReferenceSpaceType, bounds: *mut xr::Extent2Df) -> xr::Result {
    check!(!bounds.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        let inst = get!(rt.instances, sess.instance);
        check!(offered_spaces(&inst.file).contains(&ty), ERROR_REFERENCE_SPACE_UNSUPPORTED);
        unsafe { *bounds = xr::Extent2Df { width: 0.0, height: 0.0 } };
        xr::Result::SPACE_BOUNDS_UNAVAILABLE
    })
}

fn subaction_hand(inst: &Inst, p: xr::Path) -> Result<Option<usize>, xr::Result> {
    if p == xr::Path::NULL {
        return Ok(None);
    }
    match path_str(inst, p) {
        Some("/user/hand/left") => Ok(Some(0)),
        Some("/user/hand/right") => Ok(Some(1)),
        Some(_) => Err(xr::Result::ERROR_PATH_UNSUPPORTED),
        None => Err(xr::Result::ERROR_PATH_INVALID),
    }
}

unsafe extern "system" fn create_action_space(session: xr::Session, info: *const xr::ActionSpaceCreateInfo, out: *mut xr::Space) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        let inst = get!(rt.instances, sess.instance);
        let action = get!(rt.actions, info.action.into_raw());
        check!(action.ty == xr::ActionType::POSE_INPUT, ERROR_ACTION_TYPE_MISMATCH);
        let hand = match subaction_hand(inst, info.subaction_path) {
            Ok(h) => h,
            Err(e) => return e,
        };
        if let Some(h) = hand {
            check!(action.hands.contains(&h), ERROR_PATH_UNSUPPORTED);
        }
        let h = rt.handle();
        rt.spaces.insert(h, Spc { session: s, kind: SpaceKind::Action { action: info.action.into_raw(), hand }, pose: from_posef(&info.pose_in_action_space) });
        unsafe { *out = xr::Space::from_raw(h) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn destroy_space(space: xr::Space) -> xr::Result {
    with_rt(|rt| {
        check!(rt.spaces.remove(&space.into_raw()).is_some(), ERROR_HANDLE_INVALID);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn locate_space(space: xr::Space, base: xr::Space, time: xr::Time, out: *mut xr::SpaceLocation) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sp = get!(rt.spaces, space.into_raw());
        let bs = get!(rt.spaces, base.into_raw());
        check!(time.as_nanos() > 0, ERROR_TIME_INVALID);
        let loc = unsafe { &mut *out };
        match (rt.stage_pose(sp, time.as_nanos()), rt.stage_pose(bs, time.as_nanos())) {
            (Some(p), Some(b)) => {
                let rel = if is_identity(&b) { p } else { compose(&inverse(&b), &p) };
                loc.pose = to_posef(&rel);
                loc.location_flags = xr::SpaceLocationFlags::ORIENTATION_VALID
                    | xr::SpaceLocationFlags::POSITION_VALID
                    | xr::SpaceLocationFlags::ORIENTATION_TRACKED
                    | xr::SpaceLocationFlags::POSITION_TRACKED;
            }
            _ => {
                loc.pose = to_posef(&PoseF32::IDENTITY);
                loc.location_flags = xr::SpaceLocationFlags::EMPTY;
            }
        }
        xr::Result::SUCCESS
    })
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
