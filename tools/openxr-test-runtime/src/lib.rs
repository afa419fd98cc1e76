//! An OpenXR runtime for tests. The system OpenXR loader (Debian's `libopenxr-loader1`) loads
//! it through `XR_RUNTIME_JSON` like any runtime; it offers one head-mounted system with two
//! controllers whose poses and inputs come, frame by frame, from a session file
//! ([`session_file`], named by `TANDEM_XR_TEST_SESSION`). So an OpenXR application (tandem-xr)
//! runs end to end in CI without a headset.
//!
//! Implemented: loader negotiation, instance (API 1.0, extensions `XR_MND_headless` and
//! `XR_KHR_vulkan_enable2`), system, headless or Vulkan-bound session and its state machine (IDLE → READY → SYNCHRONIZED → VISIBLE → FOCUSED at
//! `xrBeginSession`; STOPPING after the last frame or `xrRequestExitSession`; IDLE → EXITING at
//! `xrEndSession`), frame timing (`xrWaitFrame` hands out the file's frames one by one, without
//! sleeping; `xrBeginFrame`, `xrEndFrame`), paths, action sets,
//! actions, suggested bindings for `oculus/touch_controller` and `khr/simple_controller`,
//! attach, sync, boolean/float/vector2/pose action states, reference spaces (VIEW, LOCAL,
//! STAGE; LOCAL and STAGE coincide), action spaces and `xrLocateSpace`; for Vulkan sessions
//! ([`vulkan`]): Vulkan instance and device creation through the app's `vkGetInstanceProcAddr`,
//! the stereo view configuration, `xrLocateViews` (eyes ±32 mm from the file's head pose),
//! swapchains of linear host-visible `VkImage`s on the app's device, and checked projection
//! layers at `xrEndFrame`, optionally captured to files. Every other OpenXR 1.0 core function
//! returns `XR_ERROR_FUNCTION_UNSUPPORTED` (the openxr crate resolves them all at instance
//! creation). There is no compositor, no haptics and no pacing to a clock.

// FFI: this crate is a C-ABI shared library called by the OpenXR loader; every entry point
// takes raw pointers from C. The unsafe code is confined to reading and writing through those
// pointers after null checks.
#![allow(unsafe_code)]

pub mod session_file;

use std::collections::{BTreeMap, VecDeque};
use std::ffi::{c_char, CStr};
use std::sync::Mutex;

use openxr_sys as xr;
use openxr_sys::Handle as _;
use session_file::{FrameSample, HandSample, PoseF32, SessionFile, SESSION_ENV, SIMPLE_PROFILE};

/// The runtime's name in `xrGetInstanceProperties`.
pub const RUNTIME_NAME: &str = "Tandem OpenXR test runtime";
/// `XR_MND_headless`, the only extension offered.
const HEADLESS_EXT: &str = "XR_MND_headless";
const HEADLESS_EXT_VERSION: u32 = 2;
const SYSTEM_ID: u64 = 1;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Src {
    Trigger,
    Squeeze,
    Primary,
    Secondary,
    Stick,
    StickClick,
    Menu,
    Select,
    Aim,
    Grip,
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
    waited: bool,
    attached: Vec<u64>,
    bound: BTreeMap<u64, Vec<(usize, Src)>>,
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

// after the macros it uses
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

fn hand_of(path: &str) -> Option<(usize, &str)> {
    if let Some(r) = path.strip_prefix("/user/hand/left") {
        Some((0, r))
    } else {
        path.strip_prefix("/user/hand/right").map(|r| (1, r))
    }
}

/// The source a binding path names in a profile, or `None` if the profile has no such input.
fn source_for(profile: &str, binding: &str) -> Option<(usize, Src)> {
    let (hand, rest) = hand_of(binding)?;
    let input = rest.strip_prefix("/input/")?;
    let src = if profile == SIMPLE_PROFILE {
        match input {
            "select" | "select/click" => Src::Select,
            "menu" | "menu/click" => Src::Menu,
            "aim" | "aim/pose" => Src::Aim,
            "grip" | "grip/pose" => Src::Grip,
            _ => return None,
        }
    } else {
        match (hand, input) {
            (_, "trigger" | "trigger/value") => Src::Trigger,
            (_, "squeeze" | "squeeze/value") => Src::Squeeze,
            (1, "a" | "a/click") | (0, "x" | "x/click") => Src::Primary,
            (1, "b" | "b/click") | (0, "y" | "y/click") => Src::Secondary,
            (_, "thumbstick") => Src::Stick,
            (_, "thumbstick/click") => Src::StickClick,
            (0, "menu" | "menu/click") => Src::Menu,
            (_, "aim" | "aim/pose") => Src::Aim,
            (_, "grip" | "grip/pose") => Src::Grip,
            _ => return None,
        }
    };
    Some((hand, src))
}

fn fits(ty: xr::ActionType, src: Src) -> bool {
    match ty {
        xr::ActionType::BOOLEAN_INPUT | xr::ActionType::FLOAT_INPUT => !matches!(src, Src::Stick | Src::Aim | Src::Grip),
        xr::ActionType::VECTOR2F_INPUT => src == Src::Stick,
        xr::ActionType::POSE_INPUT => matches!(src, Src::Aim | Src::Grip),
        _ => false,
    }
}

/// A source's value as the action type reads it. Floats read as booleans at 0.5.
fn value(ty: xr::ActionType, src: Src, h: &HandSample) -> Val {
    let f = match src {
        Src::Trigger => h.trigger,
        Src::Squeeze => h.squeeze,
        Src::Select => f32::from(u8::from(h.trigger >= 0.5)),
        Src::Primary => f32::from(u8::from(h.primary)),
        Src::Secondary => f32::from(u8::from(h.secondary)),
        Src::StickClick => f32::from(u8::from(h.thumbstick_click)),
        Src::Menu => f32::from(u8::from(h.menu)),
        Src::Stick => return Val::V(h.thumbstick),
        Src::Aim | Src::Grip => return Val::Pose,
    };
    if ty == xr::ActionType::BOOLEAN_INPUT {
        Val::B(f >= 0.5)
    } else {
        Val::F(f)
    }
}

fn combine(a: Val, b: Val) -> Val {
    match (a, b) {
        (Val::B(x), Val::B(y)) => Val::B(x || y),
        (Val::F(x), Val::F(y)) => Val::F(if y.abs() > x.abs() { y } else { x }),
        (Val::V(x), Val::V(y)) => Val::V(if y[0].hypot(y[1]) > x[0].hypot(x[1]) { y } else { x }),
        (a, _) => a,
    }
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
                let (h, src) = bound.iter().find(|(h, _)| hand.is_none_or(|w| w == *h))?;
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

/// OpenXR 1.0 core functions this runtime answers with `XR_ERROR_FUNCTION_UNSUPPORTED`.
const UNSUPPORTED: &[&str] = &[
    "xrEnumerateApiLayerProperties",
    "xrApplyHapticFeedback",
    "xrStopHapticFeedback",
    "xrGetReferenceSpaceBoundsRect",
    "xrEnumerateBoundSourcesForAction",
    "xrGetInputSourceLocalizedName",
];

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
        "xrCreateSession" => pfn!(p::CreateSession, create_session),
        "xrDestroySession" => pfn!(p::DestroySession, destroy_session),
        "xrBeginSession" => pfn!(p::BeginSession, begin_session),
        "xrEndSession" => pfn!(p::EndSession, end_session),
        "xrRequestExitSession" => pfn!(p::RequestExitSession, request_exit_session),
        "xrPollEvent" => pfn!(p::PollEvent, poll_event),
        "xrWaitFrame" => pfn!(p::WaitFrame, wait_frame),
        "xrBeginFrame" => pfn!(p::BeginFrame, begin_frame),
        "xrEndFrame" => pfn!(p::EndFrame, end_frame),
        "xrStringToPath" => pfn!(p::StringToPath, string_to_path),
        "xrPathToString" => pfn!(p::PathToString, path_to_string),
        "xrEnumerateReferenceSpaces" => pfn!(p::EnumerateReferenceSpaces, enumerate_reference_spaces),
        "xrCreateReferenceSpace" => pfn!(p::CreateReferenceSpace, create_reference_space),
        "xrCreateActionSpace" => pfn!(p::CreateActionSpace, create_action_space),
        "xrDestroySpace" => pfn!(p::DestroySpace, destroy_space),
        "xrLocateSpace" => pfn!(p::LocateSpace, locate_space),
        "xrCreateActionSet" => pfn!(p::CreateActionSet, create_action_set),
        "xrDestroyActionSet" => pfn!(p::DestroyActionSet, destroy_action_set),
        "xrCreateAction" => pfn!(p::CreateAction, create_action),
        "xrDestroyAction" => pfn!(p::DestroyAction, destroy_action),
        "xrSuggestInteractionProfileBindings" => pfn!(p::SuggestInteractionProfileBindings, suggest_bindings),
        "xrAttachSessionActionSets" => pfn!(p::AttachSessionActionSets, attach_action_sets),
        "xrGetCurrentInteractionProfile" => pfn!(p::GetCurrentInteractionProfile, get_current_interaction_profile),
        "xrSyncActions" => pfn!(p::SyncActions, sync_actions),
        "xrGetActionStateBoolean" => pfn!(p::GetActionStateBoolean, get_action_state_boolean),
        "xrGetActionStateFloat" => pfn!(p::GetActionStateFloat, get_action_state_float),
        "xrGetActionStateVector2f" => pfn!(p::GetActionStateVector2f, get_action_state_vector2f),
        "xrGetActionStatePose" => pfn!(p::GetActionStatePose, get_action_state_pose),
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

unsafe extern "system" fn enumerate_instance_extension_properties(
    layer: *const c_char,
    capacity: u32,
    count: *mut u32,
    props: *mut xr::ExtensionProperties,
) -> xr::Result {
    check!(layer.is_null(), ERROR_API_LAYER_NOT_PRESENT);
    check!(!count.is_null(), ERROR_VALIDATION_FAILURE);
    let offered = [(HEADLESS_EXT, HEADLESS_EXT_VERSION), (vulkan::VULKAN_EXT, vulkan::VULKAN_EXT_VERSION)];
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
    let (mut headless, mut vulkan) = (false, false);
    for k in 0..info.enabled_extension_count as usize {
        let name = unsafe { CStr::from_ptr(*info.enabled_extension_names.add(k)) };
        match name.to_str() {
            Ok(HEADLESS_EXT) => headless = true,
            Ok(vulkan::VULKAN_EXT) => vulkan = true,
            _ => return xr::Result::ERROR_EXTENSION_NOT_PRESENT,
        }
    }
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

fn queue_state(inst: &mut Inst, sess: &mut Sess, session: u64, state: xr::SessionState, time_ns: i64) {
    sess.state = state;
    inst.events.push_back(Event::State { session, state, time_ns });
}

unsafe extern "system" fn create_session(instance: xr::Instance, info: *const xr::SessionCreateInfo, out: *mut xr::Session) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let i = instance.into_raw();
        let h = rt.handle();
        let inst = get_mut!(rt.instances, i);
        check!(info.system_id.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        // a Vulkan binding (XR_KHR_vulkan_enable2), or none with XR_MND_headless
        let gfx = match unsafe { vulkan::find_binding(info.next) } {
            Some(b) => {
                check!(inst.vulkan, ERROR_GRAPHICS_DEVICE_INVALID);
                check!(inst.requirements_queried, ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);
                match vulkan::bind(inst, &b) {
                    Ok(g) => Some(g),
                    Err(e) => return e,
                }
            }
            None => {
                check!(info.next.is_null() && inst.headless, ERROR_GRAPHICS_DEVICE_INVALID);
                None
            }
        };
        let mut sess = Sess {
            instance: i,
            state: xr::SessionState::UNKNOWN,
            running: false,
            next_frame: 0,
            current: None,
            waited: false,
            attached: Vec::new(),
            bound: BTreeMap::new(),
            synced: BTreeMap::new(),
            stop_queued: false,
            gfx,
            begun: false,
            frames_ended: 0,
        };
        queue_state(inst, &mut sess, h, xr::SessionState::IDLE, 0);
        queue_state(inst, &mut sess, h, xr::SessionState::READY, 0);
        rt.sessions.insert(h, sess);
        unsafe { *out = xr::Session::from_raw(h) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn destroy_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        check!(rt.sessions.contains_key(&s), ERROR_HANDLE_INVALID);
        vulkan::destroy_swapchains_of(rt, s);
        rt.sessions.remove(&s);
        rt.spaces.retain(|_, sp| sp.session != s);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn begin_session(session: xr::Session, info: *const xr::SessionBeginInfo) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(!sess.running, ERROR_SESSION_RUNNING);
        check!(sess.state == xr::SessionState::READY, ERROR_SESSION_NOT_READY);
        sess.running = true;
        let inst = get_mut!(rt.instances, sess.instance);
        let t0 = inst.file.frames.first().map_or(0, |f| f.display_time_ns);
        for st in [xr::SessionState::SYNCHRONIZED, xr::SessionState::VISIBLE, xr::SessionState::FOCUSED] {
            queue_state(inst, sess, s, st, t0);
        }
        if inst.file.frames.is_empty() {
            sess.stop_queued = true;
            queue_state(inst, sess, s, xr::SessionState::STOPPING, t0);
        }
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn end_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(sess.state == xr::SessionState::STOPPING, ERROR_SESSION_NOT_STOPPING);
        sess.running = false;
        let inst = get_mut!(rt.instances, sess.instance);
        let t = inst.file.frames.last().map_or(0, |f| f.display_time_ns);
        queue_state(inst, sess, s, xr::SessionState::IDLE, t);
        queue_state(inst, sess, s, xr::SessionState::EXITING, t);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn request_exit_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        if !sess.stop_queued {
            sess.stop_queued = true;
            let inst = get_mut!(rt.instances, sess.instance);
            queue_state(inst, sess, s, xr::SessionState::STOPPING, 0);
        }
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn poll_event(instance: xr::Instance, buffer: *mut xr::EventDataBuffer) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        let Some(ev) = inst.events.pop_front() else { return xr::Result::EVENT_UNAVAILABLE };
        match ev {
            Event::State { session, state, time_ns } => {
                let e = xr::EventDataSessionStateChanged {
                    ty: xr::StructureType::EVENT_DATA_SESSION_STATE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                    state,
                    time: xr::Time::from_nanos(time_ns),
                };
                unsafe { std::ptr::write(buffer.cast::<xr::EventDataSessionStateChanged>(), e) };
            }
            Event::ProfileChanged { session } => {
                let e = xr::EventDataInteractionProfileChanged {
                    ty: xr::StructureType::EVENT_DATA_INTERACTION_PROFILE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                };
                unsafe { std::ptr::write(buffer.cast::<xr::EventDataInteractionProfileChanged>(), e) };
            }
        }
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn wait_frame(session: xr::Session, _info: *const xr::FrameWaitInfo, state: *mut xr::FrameState) -> xr::Result {
    check!(!state.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        let inst = get!(rt.instances, sess.instance);
        let file = &inst.file;
        let k = sess.next_frame;
        let time_ns = match file.frames.get(k) {
            Some(f) => {
                sess.current = Some(k);
                f.display_time_ns
            }
            None => {
                // past the end (the app has not seen STOPPING yet): keep the clock going
                sess.current = None;
                let last = file.frames.last().map_or(0, |f| f.display_time_ns);
                last + file.display_period_ns * (k + 1 - file.frames.len()) as i64
            }
        };
        sess.next_frame += 1;
        sess.waited = true;
        let st = unsafe { &mut *state };
        st.predicted_display_time = xr::Time::from_nanos(time_ns);
        st.predicted_display_period = xr::Duration::from_nanos(file.display_period_ns);
        // a Vulkan session renders while VISIBLE or FOCUSED; a headless one never
        let visible = matches!(sess.state, xr::SessionState::VISIBLE | xr::SessionState::FOCUSED);
        st.should_render = (sess.gfx.is_some() && visible).into();
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn begin_frame(session: xr::Session, _info: *const xr::FrameBeginInfo) -> xr::Result {
    with_rt(|rt| {
        let sess = get_mut!(rt.sessions, session.into_raw());
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(sess.waited, ERROR_CALL_ORDER_INVALID);
        sess.waited = false;
        let discarded = sess.begun;
        sess.begun = true;
        if discarded {
            xr::Result::FRAME_DISCARDED
        } else {
            xr::Result::SUCCESS
        }
    })
}

unsafe extern "system" fn end_frame(session: xr::Session, info: *const xr::FrameEndInfo) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(info.ty == xr::FrameEndInfo::TYPE, ERROR_VALIDATION_FAILURE);
        check!(info.display_time.as_nanos() > 0, ERROR_TIME_INVALID);
        let frame = sess.frames_ended;
        if sess.gfx.is_some() {
            check!(sess.begun, ERROR_CALL_ORDER_INVALID);
            let layers = match unsafe { vulkan::check_layers(rt, s, info) } {
                Ok(l) => l,
                Err(e) => return e,
            };
            let record = vulkan::CapturedFrame { frame, display_time_ns: info.display_time.as_nanos(), layers };
            if let Err(e) = vulkan::record_frame(&record) {
                return e;
            }
        }
        let sess = get_mut!(rt.sessions, s);
        sess.begun = false;
        sess.frames_ended += 1;
        let inst = get_mut!(rt.instances, sess.instance);
        if sess.next_frame >= inst.file.frames.len() && !sess.stop_queued {
            sess.stop_queued = true;
            let t = inst.file.frames.last().map_or(0, |f| f.display_time_ns);
            queue_state(inst, sess, s, xr::SessionState::STOPPING, t);
        }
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

fn valid_name(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"-_.".contains(&b))
}

unsafe extern "system" fn create_action_set(instance: xr::Instance, info: *const xr::ActionSetCreateInfo, out: *mut xr::ActionSet) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let Some(name) = (unsafe { fixed_str(&(*info).action_set_name) }) else { return xr::Result::ERROR_NAME_INVALID };
    check!(valid_name(&name), ERROR_PATH_FORMAT_INVALID);
    with_rt(|rt| {
        let i = instance.into_raw();
        check!(rt.instances.contains_key(&i), ERROR_HANDLE_INVALID);
        let h = rt.handle();
        rt.sets.insert(h, ASet { instance: i, attached: false });
        unsafe { *out = xr::ActionSet::from_raw(h) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn destroy_action_set(set: xr::ActionSet) -> xr::Result {
    with_rt(|rt| {
        let s = set.into_raw();
        check!(rt.sets.remove(&s).is_some(), ERROR_HANDLE_INVALID);
        rt.actions.retain(|_, a| a.set != s);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn create_action(set: xr::ActionSet, info: *const xr::ActionCreateInfo, out: *mut xr::Action) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let Some(name) = (unsafe { fixed_str(&info.action_name) }) else { return xr::Result::ERROR_NAME_INVALID };
    check!(valid_name(&name), ERROR_PATH_FORMAT_INVALID);
    let subs: Vec<xr::Path> =
        (0..info.count_subaction_paths as usize).map(|k| unsafe { *info.subaction_paths.add(k) }).collect();
    with_rt(|rt| {
        let s = set.into_raw();
        let aset = get!(rt.sets, s);
        check!(!aset.attached, ERROR_ACTIONSETS_ALREADY_ATTACHED);
        let inst = get!(rt.instances, aset.instance);
        let mut hands = Vec::new();
        for p in &subs {
            match subaction_hand(inst, *p) {
                Ok(Some(h)) => hands.push(h),
                Ok(None) => return xr::Result::ERROR_PATH_INVALID,
                Err(e) => return e,
            }
        }
        if hands.is_empty() {
            hands = vec![0, 1];
        }
        let h = rt.handle();
        rt.actions.insert(h, Act { set: s, ty: info.action_type, hands });
        unsafe { *out = xr::Action::from_raw(h) };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn destroy_action(action: xr::Action) -> xr::Result {
    with_rt(|rt| {
        check!(rt.actions.remove(&action.into_raw()).is_some(), ERROR_HANDLE_INVALID);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn suggest_bindings(instance: xr::Instance, info: *const xr::InteractionProfileSuggestedBinding) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let pairs: Vec<xr::ActionSuggestedBinding> =
        (0..info.count_suggested_bindings as usize).map(|k| unsafe { *info.suggested_bindings.add(k) }).collect();
    with_rt(|rt| {
        let i = instance.into_raw();
        let inst = get!(rt.instances, i);
        let Some(profile) = path_str(inst, info.interaction_profile) else { return xr::Result::ERROR_PATH_INVALID };
        check!(profile == session_file::TOUCH_PROFILE || profile == SIMPLE_PROFILE, ERROR_PATH_UNSUPPORTED);
        let mut list = Vec::new();
        for b in &pairs {
            let action = get!(rt.actions, b.action.into_raw());
            check!(rt.sets.get(&action.set).is_some_and(|s| !s.attached), ERROR_ACTIONSETS_ALREADY_ATTACHED);
            let Some(path) = path_str(inst, b.binding) else { return xr::Result::ERROR_PATH_INVALID };
            let Some((_, src)) = source_for(profile, path) else { return xr::Result::ERROR_PATH_UNSUPPORTED };
            check!(fits(action.ty, src), ERROR_PATH_UNSUPPORTED);
            list.push((b.action.into_raw(), b.binding.into_raw()));
        }
        let key = info.interaction_profile.into_raw();
        let inst = get_mut!(rt.instances, i);
        inst.suggested.insert(key, list);
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn attach_action_sets(session: xr::Session, info: *const xr::SessionActionSetsAttachInfo) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let sets: Vec<u64> = (0..info.count_action_sets as usize).map(|k| unsafe { (*info.action_sets.add(k)).into_raw() }).collect();
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        check!(sess.attached.is_empty(), ERROR_ACTIONSETS_ALREADY_ATTACHED);
        let inst = get!(rt.instances, sess.instance);
        // bind the suggestions for this runtime's profile
        let mut bound: BTreeMap<u64, Vec<(usize, Src)>> = BTreeMap::new();
        let profile = inst.file.interaction_profile.clone();
        let key = inst.paths.iter().position(|p| *p == profile).map(|k| k as u64 + 1);
        if let Some(list) = key.and_then(|k| inst.suggested.get(&k)) {
            for (action, binding) in list {
                let Some(act) = rt.actions.get(action) else { continue };
                if !sets.contains(&act.set) {
                    continue;
                }
                let Some(path) = path_str(inst, xr::Path::from_raw(*binding)) else { continue };
                if let Some((hand, src)) = source_for(&profile, path) {
                    if act.hands.contains(&hand) {
                        bound.entry(*action).or_default().push((hand, src));
                    }
                }
            }
        }
        for set in &sets {
            check!(rt.sets.get(set).is_some_and(|a| a.instance == sess.instance), ERROR_HANDLE_INVALID);
        }
        for set in &sets {
            if let Some(a) = rt.sets.get_mut(set) {
                a.attached = true;
            }
        }
        let any_bound = !bound.is_empty();
        let inst = get_mut!(rt.instances, sess.instance);
        if any_bound {
            inst.events.push_back(Event::ProfileChanged { session: s });
        }
        let sess = get_mut!(rt.sessions, s);
        sess.attached = sets;
        sess.bound = bound;
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn get_current_interaction_profile(session: xr::Session, top: xr::Path, out: *mut xr::InteractionProfileState) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        check!(!sess.attached.is_empty(), ERROR_ACTIONSET_NOT_ATTACHED);
        let inst = get!(rt.instances, sess.instance);
        match subaction_hand(inst, top) {
            Ok(Some(_)) => {}
            Ok(None) => return xr::Result::ERROR_PATH_INVALID,
            Err(e) => return e,
        }
        let profile = &inst.file.interaction_profile;
        let id = inst.paths.iter().position(|p| p == profile).map_or(0, |k| k as u64 + 1);
        let path = if sess.bound.is_empty() { xr::Path::NULL } else { xr::Path::from_raw(id) };
        unsafe { (*out).interaction_profile = path };
        xr::Result::SUCCESS
    })
}

unsafe extern "system" fn sync_actions(session: xr::Session, info: *const xr::ActionsSyncInfo) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let active: Vec<u64> = (0..info.count_active_action_sets as usize).map(|k| unsafe { (*info.active_action_sets.add(k)).action_set.into_raw() }).collect();
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        for a in &active {
            check!(sess.attached.contains(a), ERROR_ACTIONSET_NOT_ATTACHED);
        }
        let inst = get!(rt.instances, sess.instance);
        let frame = sess.current.and_then(|k| inst.file.frames.get(k)).copied();
        let focused = focused(sess);
        let mut synced = sess.synced.clone();
        for (action, binds) in &sess.bound {
            let Some(act) = rt.actions.get(action) else { continue };
            let slot = synced.entry(*action).or_default();
            for (h, st) in slot.iter_mut().enumerate() {
                let v = match (&frame, focused && active.contains(&act.set)) {
                    (Some(f), true) => binds
                        .iter()
                        .filter(|(bh, _)| *bh == h)
                        .map(|(_, src)| value(act.ty, *src, &f.hands[h]))
                        .reduce(combine),
                    _ => None,
                };
                let prev = st.value;
                st.changed = prev.is_some() && v.is_some() && prev != v;
                if st.changed {
                    st.last_change_ns = frame.map_or(0, |f| f.display_time_ns);
                }
                st.value = v;
            }
        }
        let sess = get_mut!(rt.sessions, s);
        sess.synced = synced;
        if !focused {
            return xr::Result::SESSION_NOT_FOCUSED;
        }
        xr::Result::SUCCESS
    })
}

/// The synced state of an action for a subaction path: (value, changed, last change, active).
fn action_state(rt: &Runtime, session: xr::Session, info: *const xr::ActionStateGetInfo, ty: xr::ActionType) -> Result<Option<(Val, bool, i64)>, xr::Result> {
    if info.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    let info = unsafe { &*info };
    let sess = rt.sessions.get(&session.into_raw()).ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let act = rt.actions.get(&info.action.into_raw()).ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if act.ty != ty {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    if !sess.attached.contains(&act.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let inst = rt.instances.get(&sess.instance).ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let hands: Vec<usize> = match subaction_hand(inst, info.subaction_path)? {
        Some(h) if act.hands.contains(&h) => vec![h],
        Some(_) => return Err(xr::Result::ERROR_PATH_UNSUPPORTED),
        None => act.hands.clone(),
    };
    let Some(slots) = sess.synced.get(&info.action.into_raw()) else { return Ok(None) };
    let mut out: Option<(Val, bool, i64)> = None;
    for h in hands {
        let s = slots[h];
        if let Some(v) = s.value {
            out = Some(match out {
                None => (v, s.changed, s.last_change_ns),
                Some((w, c, t)) => (combine(w, v), c || s.changed, t.max(s.last_change_ns)),
            });
        }
    }
    Ok(out)
}

unsafe extern "system" fn get_action_state_boolean(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateBoolean) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| match action_state(rt, session, info, xr::ActionType::BOOLEAN_INPUT) {
        Err(e) => e,
        Ok(st) => {
            let o = unsafe { &mut *out };
            let (v, c, t, a) = match st {
                Some((Val::B(v), c, t)) => (v, c, t, true),
                _ => (false, false, 0, false),
            };
            o.current_state = v.into();
            o.changed_since_last_sync = c.into();
            o.last_change_time = xr::Time::from_nanos(t);
            o.is_active = a.into();
            xr::Result::SUCCESS
        }
    })
}

unsafe extern "system" fn get_action_state_float(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateFloat) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| match action_state(rt, session, info, xr::ActionType::FLOAT_INPUT) {
        Err(e) => e,
        Ok(st) => {
            let o = unsafe { &mut *out };
            let (v, c, t, a) = match st {
                Some((Val::F(v), c, t)) => (v, c, t, true),
                _ => (0.0, false, 0, false),
            };
            o.current_state = v;
            o.changed_since_last_sync = c.into();
            o.last_change_time = xr::Time::from_nanos(t);
            o.is_active = a.into();
            xr::Result::SUCCESS
        }
    })
}

unsafe extern "system" fn get_action_state_vector2f(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStateVector2f) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| match action_state(rt, session, info, xr::ActionType::VECTOR2F_INPUT) {
        Err(e) => e,
        Ok(st) => {
            let o = unsafe { &mut *out };
            let (v, c, t, a) = match st {
                Some((Val::V(v), c, t)) => (v, c, t, true),
                _ => ([0.0; 2], false, 0, false),
            };
            o.current_state = xr::Vector2f { x: v[0], y: v[1] };
            o.changed_since_last_sync = c.into();
            o.last_change_time = xr::Time::from_nanos(t);
            o.is_active = a.into();
            xr::Result::SUCCESS
        }
    })
}

unsafe extern "system" fn get_action_state_pose(session: xr::Session, info: *const xr::ActionStateGetInfo, out: *mut xr::ActionStatePose) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| match action_state(rt, session, info, xr::ActionType::POSE_INPUT) {
        Err(e) => e,
        Ok(st) => {
            unsafe { (*out).is_active = st.is_some().into() };
            xr::Result::SUCCESS
        }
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
    fn bindings_follow_the_profiles() {
        let t = session_file::TOUCH_PROFILE;
        assert_eq!(source_for(t, "/user/hand/right/input/a/click"), Some((1, Src::Primary)));
        assert_eq!(source_for(t, "/user/hand/left/input/a/click"), None);
        assert_eq!(source_for(t, "/user/hand/left/input/menu/click"), Some((0, Src::Menu)));
        assert_eq!(source_for(t, "/user/hand/right/input/menu/click"), None);
        assert_eq!(source_for(SIMPLE_PROFILE, "/user/hand/right/input/select/click"), Some((1, Src::Select)));
        assert_eq!(source_for(SIMPLE_PROFILE, "/user/hand/right/input/trigger/value"), None);
        assert!(valid_path("/user/hand/left/input/aim/pose"));
        assert!(!valid_path("/user/hand/left/") && !valid_path("user") && !valid_path("/User"));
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
