//! `XR_KHR_vulkan_enable2`, Vulkan-bound sessions, swapchains, views and the checks of
//! `xrEndFrame`'s projection layers.
//!
//! The runtime creates the application's Vulkan instance and device through the application's
//! own `vkGetInstanceProcAddr` (as the extension prescribes), picks the first physical device
//! (lavapipe in CI), and creates each swapchain's `VkImage`s on the application's device:
//! `LINEAR` tiling in host-visible, host-coherent memory, so that the runtime can read what was
//! rendered without a command buffer of its own. At `xrReleaseSwapchainImage` it waits for the
//! application's queue to go idle (a compositor would wait on a fence) and, when
//! [`CAPTURE_ENV`] names a directory, copies the released image; at `xrEndFrame` it checks the
//! layers and writes, per frame, one line of `frames.jsonl` ([`CapturedFrame`]) and each
//! projection view's pixels (`frame-NNNN-view-V.rgba`, tightly packed RGBA8 rows, top row first).
//!
//! Limits: reading a linear image's memory from the host is defined by Vulkan for the GENERAL
//! and PREINITIALIZED layouts only; the application leaves the image in
//! COLOR_ATTACHMENT_OPTIMAL. Lavapipe's linear images have one memory layout whatever the
//! layout, which is what this runtime relies on; it is a test runtime for CPU Vulkan, not a
//! compositor. `vkQueueWaitIdle` needs the queue to be externally synchronised: the
//! application must not submit on another thread while it releases an image.

use std::ffi::c_void;

use ash::vk;
use ash::vk::Handle as _;
use serde::{Deserialize, Serialize};

use super::*;

mod swapchain;

pub(crate) use swapchain::*;

/// `XR_KHR_vulkan_enable2`.
pub(crate) const VULKAN_EXT: &str = "XR_KHR_vulkan_enable2";
pub(crate) const VULKAN_EXT_VERSION: u32 = 2;
/// The environment variable naming the directory the runtime writes submitted frames to.
pub const CAPTURE_ENV: &str = "TANDEM_XR_TEST_CAPTURE";
/// The environment variable giving each eye's recommended image size, `WIDTHxHEIGHT`
/// (default [`DEFAULT_VIEW_SIZE`]).
pub const VIEW_SIZE_ENV: &str = "TANDEM_XR_TEST_VIEW_SIZE";
/// The default recommended eye image size (small: CI renders on a CPU).
pub const DEFAULT_VIEW_SIZE: [u32; 2] = [320, 240];
/// The largest swapchain image side.
const MAX_IMAGE_SIDE: u32 = 4096;
/// Images per swapchain.
const SWAPCHAIN_IMAGES: usize = 3;
/// Half the interpupillary distance of the views, metres.
pub const HALF_IPD_M: f32 = 0.032;
/// The field of view of each eye (tangent angles, radians): left, right, up, down.
pub const EYE_FOV_RAD: [f32; 4] = [-0.80, 0.75, 0.70, -0.75];
/// Swapchain formats offered, sRGB first.
const FORMATS: [vk::Format; 3] = [
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_SRGB,
    vk::Format::R8G8B8A8_UNORM,
];

/// One projection view of one submitted frame, as written to `frames.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CapturedView {
    /// The view's pose in the layer's space (stage), position then `[x, y, z, w]`.
    pub pose: PoseF32,
    /// Tangent angles: left, right, up, down (radians).
    pub fov: [f32; 4],
    /// The sub-image rectangle: x, y, width, height (pixels).
    pub rect: [i32; 4],
    /// The swapchain image index the view reads.
    pub image_index: u32,
    /// The array layer.
    pub array_index: u32,
    /// The Vulkan format of the swapchain.
    pub format: i32,
    /// FNV-1a 64 of the rectangle's RGBA bytes.
    pub checksum: u64,
    /// The fraction of pixels that differ from the rectangle's top-left pixel (the clear colour).
    pub non_background: f64,
    /// The raw pixels' file, relative to the capture directory.
    pub file: String,
}

/// One `xrEndFrame`, as written to `frames.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CapturedFrame {
    /// The frame's sequence number in the session (0-based).
    pub frame: u64,
    /// `XrFrameEndInfo::displayTime`.
    pub display_time_ns: i64,
    /// The projection layers (each with its views).
    pub layers: Vec<Vec<CapturedView>>,
}

/// The Vulkan objects of a session's graphics binding.
pub(crate) struct Gfx {
    instance: ash::Instance,
    device: ash::Device,
    physical: vk::PhysicalDevice,
    queue: vk::Queue,
}

impl std::fmt::Debug for Gfx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gfx")
            .field("device", &self.device.handle())
            .field("queue", &self.queue)
            .finish_non_exhaustive()
    }
}

#[derive(Debug)]
struct SwapImage {
    image: vk::Image,
    memory: vk::DeviceMemory,
    mapped: usize,
    /// (offset, row pitch) of each array layer.
    layers: Vec<(u64, u64)>,
    /// The copy taken at the last release, per array layer (capture only).
    released: Vec<Vec<u8>>,
}

#[derive(Debug)]
pub(crate) struct Swch {
    session: u64,
    format: vk::Format,
    width: u32,
    height: u32,
    array_size: u32,
    images: Vec<SwapImage>,
    next: usize,
    acquired: VecDeque<usize>,
    waited: Option<usize>,
    last_released: Option<usize>,
}

fn capture_dir() -> Option<std::path::PathBuf> {
    std::env::var_os(CAPTURE_ENV).map(std::path::PathBuf::from)
}

fn view_size() -> [u32; 2] {
    let parse = |s: &str| -> Option<[u32; 2]> {
        let (w, h) = s.split_once('x')?;
        let (w, h) = (w.trim().parse().ok()?, h.trim().parse().ok()?);
        (w > 0 && h > 0 && w <= MAX_IMAGE_SIDE && h <= MAX_IMAGE_SIDE).then_some([w, h])
    };
    std::env::var(VIEW_SIZE_ENV)
        .ok()
        .and_then(|s| parse(&s))
        .unwrap_or(DEFAULT_VIEW_SIZE)
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The app's `vkGetInstanceProcAddr` as ash's type (same C signature).
fn as_vk_gipa(f: xr::platform::VkGetInstanceProcAddr) -> vk::PFN_vkGetInstanceProcAddr {
    // SAFETY: both types are `PFN_vkGetInstanceProcAddr` of the Vulkan C API:
    // (VkInstance, const char*) -> PFN_vkVoidFunction, with pointer-sized handles.
    unsafe {
        std::mem::transmute::<xr::platform::VkGetInstanceProcAddr, vk::PFN_vkGetInstanceProcAddr>(f)
    }
}

fn load_instance(gipa: vk::PFN_vkGetInstanceProcAddr, instance: vk::Instance) -> ash::Instance {
    let static_fn = ash::StaticFn {
        get_instance_proc_addr: gipa,
    };
    // SAFETY: `instance` was created through `gipa` by this runtime.
    unsafe { ash::Instance::load(&static_fn, instance) }
}

// ---------------------------------------------------------------------------------------------
// XR_KHR_vulkan_enable2

pub(crate) unsafe extern "system" fn get_requirements2(
    instance: xr::Instance,
    system: xr::SystemId,
    out: *mut xr::GraphicsRequirementsVulkanKHR,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        check!(inst.vulkan, ERROR_FUNCTION_UNSUPPORTED);
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        let o = unsafe { &mut *out };
        check!(
            o.ty == xr::GraphicsRequirementsVulkanKHR::TYPE,
            ERROR_VALIDATION_FAILURE
        );
        o.min_api_version_supported = xr::Version::new(1, 0, 0);
        o.max_api_version_supported = xr::Version::new(1, 3, 0);
        inst.requirements_queried = true;
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn create_vulkan_instance(
    instance: xr::Instance,
    info: *const xr::VulkanInstanceCreateInfoKHR,
    out: *mut xr::platform::VkInstance,
    vk_result: *mut xr::platform::VkResult,
) -> xr::Result {
    check!(
        !info.is_null() && !out.is_null() && !vk_result.is_null(),
        ERROR_VALIDATION_FAILURE
    );
    let info = unsafe { &*info };
    check!(
        info.ty == xr::VulkanInstanceCreateInfoKHR::TYPE,
        ERROR_VALIDATION_FAILURE
    );
    check!(!info.vulkan_create_info.is_null(), ERROR_VALIDATION_FAILURE);
    let Some(app_gipa) = info.pfn_get_instance_proc_addr else {
        return xr::Result::ERROR_VALIDATION_FAILURE;
    };
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        check!(inst.vulkan, ERROR_FUNCTION_UNSUPPORTED);
        check!(info.system_id.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        check!(
            inst.requirements_queried,
            ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING
        );
        let gipa = as_vk_gipa(app_gipa);
        let name = c"vkCreateInstance";
        // SAFETY: a global command is looked up with a null instance.
        let Some(f) = (unsafe { gipa(vk::Instance::null(), name.as_ptr()) }) else {
            return xr::Result::ERROR_RUNTIME_FAILURE;
        };
        // SAFETY: the loader returned vkCreateInstance for this name.
        let create: vk::PFN_vkCreateInstance = unsafe {
            std::mem::transmute::<unsafe extern "system" fn(), vk::PFN_vkCreateInstance>(f)
        };
        let mut raw = vk::Instance::null();
        // SAFETY: the app's create info and allocator are passed through unchanged, as the
        // extension prescribes; `raw` is a valid out-pointer.
        let r = unsafe {
            create(
                info.vulkan_create_info.cast::<vk::InstanceCreateInfo>(),
                info.vulkan_allocator.cast::<vk::AllocationCallbacks>(),
                &mut raw,
            )
        };
        unsafe { *vk_result = r.as_raw() };
        if r == vk::Result::SUCCESS {
            inst.vk = Some((gipa, raw.as_raw()));
            unsafe { *out = raw.as_raw() as xr::platform::VkInstance };
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn get_vulkan_graphics_device2(
    instance: xr::Instance,
    info: *const xr::VulkanGraphicsDeviceGetInfoKHR,
    out: *mut xr::platform::VkPhysicalDevice,
) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    check!(
        info.ty == xr::VulkanGraphicsDeviceGetInfoKHR::TYPE,
        ERROR_VALIDATION_FAILURE
    );
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        check!(inst.vulkan, ERROR_FUNCTION_UNSUPPORTED);
        check!(info.system_id.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        let Some((gipa, raw)) = inst.vk else {
            return xr::Result::ERROR_VALIDATION_FAILURE;
        };
        check!(raw == info.vulkan_instance as u64, ERROR_HANDLE_INVALID);
        let vki = load_instance(gipa, vk::Instance::from_raw(raw));
        // SAFETY: a live instance created by this runtime.
        let Ok(devices) = (unsafe { vki.enumerate_physical_devices() }) else {
            return xr::Result::ERROR_RUNTIME_FAILURE;
        };
        let Some(phd) = devices.first() else {
            return xr::Result::ERROR_RUNTIME_FAILURE;
        };
        inst.vk_physical = Some(phd.as_raw());
        unsafe { *out = phd.as_raw() as xr::platform::VkPhysicalDevice };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn create_vulkan_device(
    instance: xr::Instance,
    info: *const xr::VulkanDeviceCreateInfoKHR,
    out: *mut xr::platform::VkDevice,
    vk_result: *mut xr::platform::VkResult,
) -> xr::Result {
    check!(
        !info.is_null() && !out.is_null() && !vk_result.is_null(),
        ERROR_VALIDATION_FAILURE
    );
    let info = unsafe { &*info };
    check!(
        info.ty == xr::VulkanDeviceCreateInfoKHR::TYPE,
        ERROR_VALIDATION_FAILURE
    );
    check!(!info.vulkan_create_info.is_null(), ERROR_VALIDATION_FAILURE);
    let Some(app_gipa) = info.pfn_get_instance_proc_addr else {
        return xr::Result::ERROR_VALIDATION_FAILURE;
    };
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        check!(inst.vulkan, ERROR_FUNCTION_UNSUPPORTED);
        check!(info.system_id.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        let (Some((_, raw)), Some(phd)) = (inst.vk, inst.vk_physical) else {
            return xr::Result::ERROR_VALIDATION_FAILURE;
        };
        // the device must be created on the physical device xrGetVulkanGraphicsDevice2KHR chose
        check!(
            phd == info.vulkan_physical_device as u64,
            ERROR_HANDLE_INVALID
        );
        let gipa = as_vk_gipa(app_gipa);
        // SAFETY: looks up vkCreateDevice on the instance this runtime created.
        let Some(f) = (unsafe { gipa(vk::Instance::from_raw(raw), c"vkCreateDevice".as_ptr()) })
        else {
            return xr::Result::ERROR_RUNTIME_FAILURE;
        };
        // SAFETY: the loader returned vkCreateDevice for this name.
        let create: vk::PFN_vkCreateDevice = unsafe {
            std::mem::transmute::<unsafe extern "system" fn(), vk::PFN_vkCreateDevice>(f)
        };
        let mut dev = vk::Device::null();
        // SAFETY: the app's create info and allocator are passed through unchanged.
        let r = unsafe {
            create(
                vk::PhysicalDevice::from_raw(phd),
                info.vulkan_create_info.cast::<vk::DeviceCreateInfo>(),
                info.vulkan_allocator.cast::<vk::AllocationCallbacks>(),
                &mut dev,
            )
        };
        unsafe { *vk_result = r.as_raw() };
        if r == vk::Result::SUCCESS {
            unsafe { *out = dev.as_raw() as xr::platform::VkDevice };
        }
        xr::Result::SUCCESS
    })
}

/// The Vulkan objects of a session's graphics binding, checked against what the runtime
/// created.
pub(crate) fn bind(inst: &Inst, b: &xr::GraphicsBindingVulkanKHR) -> Result<Gfx, xr::Result> {
    let (Some((gipa, raw)), Some(phd)) = (inst.vk, inst.vk_physical) else {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    };
    if b.instance as u64 != raw || b.physical_device as u64 != phd || b.device.is_null() {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    }
    let instance = load_instance(gipa, vk::Instance::from_raw(raw));
    let physical = vk::PhysicalDevice::from_raw(phd);
    // SAFETY: a live physical device of this instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
    let fam = families
        .get(b.queue_family_index as usize)
        .ok_or(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID)?;
    if b.queue_index >= fam.queue_count || !fam.queue_flags.contains(vk::QueueFlags::GRAPHICS) {
        return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
    }
    // SAFETY: the app's device, created through xrCreateVulkanDeviceKHR on `physical`.
    let device =
        unsafe { ash::Device::load(instance.fp_v1_0(), vk::Device::from_raw(b.device as u64)) };
    // SAFETY: the queue (family, index) was checked against the family's queue count.
    let queue = unsafe { device.get_device_queue(b.queue_family_index, b.queue_index) };
    Ok(Gfx {
        instance,
        device,
        physical,
        queue,
    })
}

/// The graphics binding in a session create info's `next` chain, if any.
///
/// # Safety
/// `next` must be null or a valid chain of OpenXR structures.
pub(crate) unsafe fn find_binding(mut next: *const c_void) -> Option<xr::GraphicsBindingVulkanKHR> {
    while !next.is_null() {
        let base = unsafe { &*next.cast::<xr::BaseInStructure>() };
        if base.ty == xr::GraphicsBindingVulkanKHR::TYPE {
            return Some(unsafe { *next.cast::<xr::GraphicsBindingVulkanKHR>() });
        }
        next = base.next.cast();
    }
    None
}

// ---------------------------------------------------------------------------------------------
// views

fn gfx_session(rt: &Runtime, session: u64) -> Result<&Sess, xr::Result> {
    let sess = rt
        .sessions
        .get(&session)
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    Ok(sess)
}

pub(crate) unsafe extern "system" fn enumerate_view_configurations(
    instance: xr::Instance,
    system: xr::SystemId,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::ViewConfigurationType,
) -> xr::Result {
    with_rt(|rt| {
        check!(
            rt.instances.contains_key(&instance.into_raw()),
            ERROR_HANDLE_INVALID
        );
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        unsafe {
            two_call(
                &[xr::ViewConfigurationType::PRIMARY_STEREO],
                capacity,
                count,
                out,
            )
        }
    })
}

pub(crate) unsafe extern "system" fn get_view_configuration_properties(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    out: *mut xr::ViewConfigurationProperties,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(
            rt.instances.contains_key(&instance.into_raw()),
            ERROR_HANDLE_INVALID
        );
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        check!(
            ty == xr::ViewConfigurationType::PRIMARY_STEREO,
            ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED
        );
        let o = unsafe { &mut *out };
        o.view_configuration_type = ty;
        o.fov_mutable = xr::FALSE;
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn enumerate_view_configuration_views(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::ViewConfigurationView,
) -> xr::Result {
    with_rt(|rt| {
        check!(
            rt.instances.contains_key(&instance.into_raw()),
            ERROR_HANDLE_INVALID
        );
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        check!(
            ty == xr::ViewConfigurationType::PRIMARY_STEREO,
            ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED
        );
        let [w, h] = view_size();
        let v = xr::ViewConfigurationView {
            ty: xr::ViewConfigurationView::TYPE,
            next: std::ptr::null_mut(),
            recommended_image_rect_width: w,
            max_image_rect_width: MAX_IMAGE_SIDE,
            recommended_image_rect_height: h,
            max_image_rect_height: MAX_IMAGE_SIDE,
            recommended_swapchain_sample_count: 1,
            max_swapchain_sample_count: 1,
        };
        unsafe { two_call(&[v, v], capacity, count, out) }
    })
}

pub(crate) unsafe extern "system" fn enumerate_environment_blend_modes(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::EnvironmentBlendMode,
) -> xr::Result {
    with_rt(|rt| {
        check!(
            rt.instances.contains_key(&instance.into_raw()),
            ERROR_HANDLE_INVALID
        );
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        check!(
            ty == xr::ViewConfigurationType::PRIMARY_STEREO,
            ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED
        );
        unsafe { two_call(&[xr::EnvironmentBlendMode::OPAQUE], capacity, count, out) }
    })
}

/// The two eye poses of a head pose (stage space): ±[`HALF_IPD_M`] along the head's x axis.
pub fn eye_poses(head: &PoseF32) -> [PoseF32; 2] {
    [-HALF_IPD_M, HALF_IPD_M].map(|dx| {
        compose(
            head,
            &PoseF32 {
                position: [dx, 0.0, 0.0],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
        )
    })
}

pub(crate) unsafe extern "system" fn locate_views(
    session: xr::Session,
    info: *const xr::ViewLocateInfo,
    state: *mut xr::ViewState,
    capacity: u32,
    count: *mut u32,
    views: *mut xr::View,
) -> xr::Result {
    check!(
        !info.is_null() && !state.is_null(),
        ERROR_VALIDATION_FAILURE
    );
    let info = unsafe { &*info };
    check!(
        info.ty == xr::ViewLocateInfo::TYPE,
        ERROR_VALIDATION_FAILURE
    );
    with_rt(|rt| {
        let s = session.into_raw();
        if let Err(e) = gfx_session(rt, s) {
            return e;
        }
        check!(
            info.view_configuration_type == xr::ViewConfigurationType::PRIMARY_STEREO,
            ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED
        );
        check!(info.display_time.as_nanos() > 0, ERROR_TIME_INVALID);
        let base = get!(rt.spaces, info.space.into_raw());
        check!(base.session == s, ERROR_HANDLE_INVALID);
        let view_space = Spc {
            session: s,
            kind: SpaceKind::Ref(xr::ReferenceSpaceType::VIEW),
            pose: PoseF32::IDENTITY,
        };
        let t = info.display_time.as_nanos();
        let located = match (rt.stage_pose(&view_space, t), rt.stage_pose(base, t)) {
            (Some(head), Some(b)) => Some(eye_poses(&head).map(|e| compose(&inverse(&b), &e))),
            _ => None,
        };
        let st = unsafe { &mut *state };
        let [l, r, u, d] = EYE_FOV_RAD;
        let fov = xr::Fovf {
            angle_left: l,
            angle_right: r,
            angle_up: u,
            angle_down: d,
        };
        let out: Vec<xr::View> = match located {
            Some(eyes) => {
                st.view_state_flags = xr::ViewStateFlags::ORIENTATION_VALID
                    | xr::ViewStateFlags::POSITION_VALID
                    | xr::ViewStateFlags::ORIENTATION_TRACKED
                    | xr::ViewStateFlags::POSITION_TRACKED;
                eyes.iter()
                    .map(|e| xr::View {
                        ty: xr::View::TYPE,
                        next: std::ptr::null_mut(),
                        pose: to_posef(e),
                        fov,
                    })
                    .collect()
            }
            None => {
                st.view_state_flags = xr::ViewStateFlags::EMPTY;
                vec![
                    xr::View {
                        ty: xr::View::TYPE,
                        next: std::ptr::null_mut(),
                        pose: to_posef(&PoseF32::IDENTITY),
                        fov
                    };
                    2
                ]
            }
        };
        unsafe { two_call(&out, capacity, count, views) }
    })
}

// ---------------------------------------------------------------------------------------------
// swapchains

fn unit_quat(q: &xr::Quaternionf) -> bool {
    let n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
    (n - 1.0).abs() < 1e-3
}

/// Checks a frame's layers and returns what they show. `Err` is the OpenXR error to return.
///
/// # Safety
/// `info` must be a valid `XrFrameEndInfo` whose layer pointers the app keeps valid.
pub(crate) unsafe fn check_layers(
    rt: &Runtime,
    session: u64,
    info: &xr::FrameEndInfo,
) -> Result<Vec<Vec<CapturedView>>, xr::Result> {
    if info.environment_blend_mode != xr::EnvironmentBlendMode::OPAQUE {
        return Err(xr::Result::ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED);
    }
    if info.layer_count > 16 {
        return Err(xr::Result::ERROR_LAYER_LIMIT_EXCEEDED);
    }
    if info.layer_count > 0 && info.layers.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    let mut out = Vec::new();
    for k in 0..info.layer_count as usize {
        let p = unsafe { *info.layers.add(k) };
        if p.is_null() {
            return Err(xr::Result::ERROR_LAYER_INVALID);
        }
        let base = unsafe { &*p };
        if base.ty != xr::StructureType::COMPOSITION_LAYER_PROJECTION {
            // quads, cubes and the rest are not supported by this runtime
            return Err(xr::Result::ERROR_LAYER_INVALID);
        }
        let layer = unsafe { &*p.cast::<xr::CompositionLayerProjection>() };
        let space = rt
            .spaces
            .get(&layer.space.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if space.session != session {
            return Err(xr::Result::ERROR_HANDLE_INVALID);
        }
        if layer.view_count != 2 || layer.views.is_null() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let mut views = Vec::new();
        for v in 0..2 {
            let view = unsafe { &*layer.views.add(v) };
            if view.ty != xr::CompositionLayerProjectionView::TYPE {
                return Err(xr::Result::ERROR_VALIDATION_FAILURE);
            }
            if !unit_quat(&view.pose.orientation) {
                return Err(xr::Result::ERROR_POSE_INVALID);
            }
            let f = view.fov;
            if !(f.angle_left < f.angle_right && f.angle_down < f.angle_up) {
                return Err(xr::Result::ERROR_VALIDATION_FAILURE);
            }
            let sub = view.sub_image;
            let c = rt
                .swapchains
                .get(&sub.swapchain.into_raw())
                .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
            if c.session != session {
                return Err(xr::Result::ERROR_HANDLE_INVALID);
            }
            let Some(image_index) = c.last_released else {
                return Err(xr::Result::ERROR_LAYER_INVALID);
            };
            let r = sub.image_rect;
            let (x, y, w, h) = (r.offset.x, r.offset.y, r.extent.width, r.extent.height);
            if x < 0
                || y < 0
                || w <= 0
                || h <= 0
                || (x + w) as u32 > c.width
                || (y + h) as u32 > c.height
            {
                return Err(xr::Result::ERROR_SWAPCHAIN_RECT_INVALID);
            }
            if sub.image_array_index >= c.array_size {
                return Err(xr::Result::ERROR_VALIDATION_FAILURE);
            }
            // the rectangle's pixels from the copy taken at release (capture only)
            let mut rgba = Vec::new();
            if let Some(src) = c.images[image_index]
                .released
                .get(sub.image_array_index as usize)
            {
                let row = c.width as usize * 4;
                for yy in y as usize..(y + h) as usize {
                    let start = yy * row + x as usize * 4;
                    rgba.extend_from_slice(&src[start..start + w as usize * 4]);
                }
            }
            let first = rgba.get(..4).map(<[u8]>::to_vec).unwrap_or_default();
            let differing = rgba
                .chunks_exact(4)
                .filter(|p| *p != first.as_slice())
                .count();
            let n = (rgba.len() / 4).max(1);
            views.push((
                CapturedView {
                    pose: from_posef(&view.pose),
                    fov: [f.angle_left, f.angle_right, f.angle_up, f.angle_down],
                    rect: [x, y, w, h],
                    image_index: image_index as u32,
                    array_index: sub.image_array_index,
                    format: c.format.as_raw(),
                    checksum: fnv1a(&rgba),
                    non_background: differing as f64 / n as f64,
                    file: String::new(),
                },
                rgba,
            ));
        }
        out.push(views);
    }
    // pixels are written by the caller outside this check; keep them alongside
    let mut layers = Vec::new();
    let dir = capture_dir();
    let frame = rt.sessions.get(&session).map_or(0, |s| s.frames_ended);
    for (li, views) in out.into_iter().enumerate() {
        let mut vs = Vec::new();
        for (vi, (mut v, rgba)) in views.into_iter().enumerate() {
            if let Some(d) = &dir {
                let name = format!("frame-{frame:04}-layer-{li}-view-{vi}.rgba");
                if std::fs::write(d.join(&name), &rgba).is_err() {
                    return Err(xr::Result::ERROR_RUNTIME_FAILURE);
                }
                v.file = name;
            }
            vs.push(v);
        }
        layers.push(vs);
    }
    Ok(layers)
}

/// Appends a frame to `frames.jsonl` in the capture directory, if one is set.
pub(crate) fn record_frame(frame: &CapturedFrame) -> Result<(), xr::Result> {
    let Some(d) = capture_dir() else {
        return Ok(());
    };
    use std::io::Write as _;
    let line = serde_json::to_string(frame).map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(d.join("frames.jsonl"))
        .map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
    writeln!(f, "{line}").map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)
}

/// Reads `frames.jsonl` from a capture directory.
pub fn read_captured_frames(dir: &std::path::Path) -> std::io::Result<Vec<CapturedFrame>> {
    let text = std::fs::read_to_string(dir.join("frames.jsonl"))?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l)
                .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
        })
        .collect()
}
