//! Rendering to the headset: an OpenXR session bound to Vulkan through
//! `XR_KHR_vulkan_enable2`, with wgpu 30 running on the Vulkan instance and device the runtime
//! created.
//!
//! Setup: the runtime's Vulkan requirements; a Vulkan instance created by the runtime
//! (`xrCreateVulkanInstanceKHR`) with the instance extensions wgpu-hal asks for; the physical
//! device the runtime names (`xrGetVulkanGraphicsDevice2KHR`); a device created by the runtime
//! (`xrCreateVulkanDeviceKHR`) with wgpu-hal's device extensions and features and one graphics
//! queue; then wgpu's `Instance`, `Adapter` and `Device` wrapped around those raw handles
//! (wgpu-hal's `Instance::from_raw`, `expose_adapter`, `device_from_raw`). One swapchain holds
//! both eyes side by side (`2·width × height`, sRGB RGBA8); its `VkImage`s are wrapped as wgpu
//! textures (`texture_from_raw`, the swapchain keeps ownership) and are the resolve targets of
//! the same stereo pass the offscreen renderer uses ([`super::gpu`]), each eye in its half.
//!
//! Per frame: `xrWaitFrame`, `xrBeginFrame`, the views located in STAGE (LOCAL as a fallback)
//! at the predicted display time and brought into the world by the calibration, the caller's
//! draw list for that time, acquire/wait/render/release, and `xrEndFrame` with one projection
//! layer (two views, each naming its half of the image). When the runtime says not to render,
//! the frame ends with no layer.
//!
//! The session follows the same state machine as the input source: begin at READY, end at
//! STOPPING, finish at EXITING or LOSS_PENDING.

// FFI: wrapping the runtime's Vulkan handles in wgpu (wgpu-hal's from-raw constructors), creating
// the Vulkan instance and device through the runtime, and creating a Vulkan-bound session are
// unsafe by nature; the unsafe blocks are confined to setup and each states what it relies on.
#![allow(unsafe_code)]

use std::ffi::CStr;

use ash::vk;
use ash::vk::Handle as _;
use openxr as xr;
use tandem_session_file::PoseF32;
use wgpu::hal;

use super::gpu::{ScenePipelines, COLOR_FORMAT};
use super::mirror::{Mirror, MirrorGpu, MirrorObserver, MirrorSettings, MirrorStats};
use super::{eye_view_from_xr, DrawList, EyeView};
use crate::frame::ControllerFrame;
use crate::openxr_input::{base_space, create_instance, load_entry, Actions, Input, Lifecycle, OpenXrError};
use crate::openxr_space::Calibration;

/// What went wrong setting up or running the headset session.
#[derive(Debug, thiserror::Error)]
pub enum HeadsetError {
    /// An OpenXR call failed.
    #[error("OpenXR {call}: {result}")]
    Xr {
        /// The call.
        call: &'static str,
        /// The runtime's result code.
        result: xr::sys::Result,
    },
    /// A Vulkan call failed.
    #[error("Vulkan {call}: {result}")]
    Vulkan {
        /// The call.
        call: &'static str,
        /// The result code.
        result: vk::Result,
    },
    /// wgpu refused the handles or a device.
    #[error("wgpu: {0}")]
    Wgpu(String),
    /// The runtime lacks something rendering needs.
    #[error("the OpenXR runtime {0}")]
    Missing(String),
    /// The shared OpenXR setup or the input failed.
    #[error(transparent)]
    Input(#[from] OpenXrError),
}

trait Ctx<T> {
    fn ctx(self, call: &'static str) -> Result<T, HeadsetError>;
}

impl<T> Ctx<T> for xr::Result<T> {
    fn ctx(self, call: &'static str) -> Result<T, HeadsetError> {
        self.map_err(|result| HeadsetError::Xr { call, result })
    }
}

fn wgpu_err(e: impl std::fmt::Display) -> HeadsetError {
    HeadsetError::Wgpu(e.to_string())
}

/// Settings of the headset session.
#[derive(Clone, Debug)]
pub struct HeadsetSettings {
    /// Application name reported to the runtime.
    pub application_name: String,
    /// Where the stage is in the world.
    pub calibration: Calibration,
    /// Whether the session also takes controller input (the action set of
    /// [`crate::openxr_input`], attached to this session; see
    /// [`HeadsetRenderer::take_controller_frame`]).
    pub input: bool,
    /// A desktop mirror window showing the left eye ([`super::mirror`]); when it cannot be
    /// opened the session runs without it ([`HeadsetRenderer::mirror_error`]).
    pub mirror: Option<MirrorSettings>,
}

impl Default for HeadsetSettings {
    fn default() -> Self {
        HeadsetSettings {
            application_name: "tandem".into(),
            calibration: Calibration::default(),
            input: false,
            mirror: None,
        }
    }
}

/// One eye of a rendered frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EyeFrame {
    /// The view's pose in the reference space (stage), as the runtime located it.
    pub pose_stage: PoseF32,
    /// The field of view: tangent angles left, right, up, down (radians).
    pub fov_rad: [f32; 4],
    /// The camera derived from them.
    pub view: EyeView,
}

/// What one call of [`HeadsetRenderer::frame`] did.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameStep {
    /// A frame was rendered and submitted as a projection layer.
    Rendered {
        /// The predicted display time (runtime clock, ns).
        display_time_ns: i64,
        /// Left, then right.
        eyes: Box<[EyeFrame; 2]>,
    },
    /// A frame was submitted without layers (the runtime said not to render, or the views were
    /// not tracked).
    Skipped {
        /// The predicted display time (ns).
        display_time_ns: i64,
    },
    /// The session is not running yet (or between states): nothing was submitted.
    Idle,
    /// The session has ended.
    Finished,
}

/// An OpenXR session rendering the stereo scene into the runtime's swapchain with wgpu over
/// Vulkan.
pub struct HeadsetRenderer {
    // field order is drop order (after `Drop::drop` waits for the GPU): the wgpu textures over
    // the swapchain images, the swapchain, spaces and session, then wgpu's device and instance
    // (which own the Vulkan device and instance), then the OpenXR instance; the mirror first of
    // all (its window thread finishes what it was offered and lets the surface go)
    mirror: Option<Mirror>,
    mirror_error: Option<String>,
    textures: Vec<wgpu::Texture>,
    input: Option<Input>,
    msaa: wgpu::Texture,
    depth: wgpu::Texture,
    swapchain: xr::Swapchain<xr::Vulkan>,
    base: xr::Space,
    stream: xr::FrameStream<xr::Vulkan>,
    waiter: xr::FrameWaiter,
    session: xr::Session<xr::Vulkan>,
    pipelines: ScenePipelines,
    queue: wgpu::Queue,
    device: wgpu::Device,
    adapter_info: wgpu::AdapterInfo,
    _adapter: wgpu::Adapter,
    _wgpu: wgpu::Instance,
    instance: xr::Instance,
    runtime_name: String,
    eye_size: [u32; 2],
    blend_mode: xr::EnvironmentBlendMode,
    calibration: Calibration,
    life: Lifecycle,
    pending_input: Option<ControllerFrame>,
    frames: u64,
}

impl std::fmt::Debug for HeadsetRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeadsetRenderer")
            .field("runtime", &self.runtime_name)
            .field("adapter", &self.adapter_info.name)
            .field("eye_size", &self.eye_size)
            .field("state", &self.life.state)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl Drop for HeadsetRenderer {
    fn drop(&mut self) {
        self.mirror = None;
        // let the GPU finish with the swapchain images before the runtime destroys them
        self.textures.clear();
        let _ = self.device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        });
    }
}

/// The instance extensions wgpu-hal wants, as owned names for the create info.
fn instance_extensions(
    entry: &ash::Entry,
    api_version: u32,
    flags: wgpu::InstanceFlags,
) -> Result<Vec<&'static CStr>, HeadsetError> {
    hal::vulkan::Instance::desired_extensions(entry, api_version, flags).map_err(wgpu_err)
}

impl HeadsetRenderer {
    /// Connects to the runtime the loader finds (`XR_RUNTIME_JSON` or the active runtime),
    /// creates the Vulkan instance and device through it, wgpu over them, a Vulkan-bound
    /// session, the reference space and the swapchain at the runtime's recommended eye size.
    pub fn connect(settings: &HeadsetSettings) -> Result<HeadsetRenderer, HeadsetError> {
        let entry = load_entry()?;
        let available = entry
            .enumerate_extensions()
            .ctx("xrEnumerateInstanceExtensionProperties")?;
        if !available.khr_vulkan_enable2 {
            return Err(HeadsetError::Missing(
                "has no XR_KHR_vulkan_enable2 (Vulkan rendering)".into(),
            ));
        }
        let mut exts = xr::ExtensionSet::default();
        exts.khr_vulkan_enable2 = true;
        let (instance, system, runtime_name) =
            create_instance(&entry, &settings.application_name, &exts)?;
        // the action set exists before the session it is attached to
        let actions: Option<Actions> = if settings.input {
            Some(Input::create_actions(&instance)?)
        } else {
            None
        };
        let reqs = instance
            .graphics_requirements::<xr::Vulkan>(system)
            .ctx("xrGetVulkanGraphicsRequirements2KHR")?;
        let views = instance
            .enumerate_view_configuration_views(system, xr::ViewConfigurationType::PRIMARY_STEREO)
            .ctx("xrEnumerateViewConfigurationViews")?;
        let [left, right] = views.as_slice() else {
            return Err(HeadsetError::Missing(format!(
                "offers {} stereo views, not 2",
                views.len()
            )));
        };
        let eye_size = [
            left.recommended_image_rect_width
                .max(right.recommended_image_rect_width),
            left.recommended_image_rect_height
                .max(right.recommended_image_rect_height),
        ];
        let blend_mode = instance
            .enumerate_environment_blend_modes(system, xr::ViewConfigurationType::PRIMARY_STEREO)
            .ctx("xrEnumerateEnvironmentBlendModes")?
            .first()
            .copied()
            .ok_or_else(|| HeadsetError::Missing("offers no environment blend mode".into()))?;

        // Vulkan through the runtime
        // SAFETY: loads the system Vulkan loader (libvulkan.so.1).
        let vk_entry = unsafe { ash::Entry::load() }
            .map_err(|e| HeadsetError::Missing(format!("no Vulkan loader: {e}")))?;
        // the instance's API version: what the loader offers, at least 1.1, at most 1.3 and at
        // most what the runtime accepts (wgpu-hal uses Vulkan 1.2 core functions when the
        // instance and device are 1.2 or later)
        // SAFETY: a global query of the loaded entry.
        let loader_version = unsafe { vk_entry.try_enumerate_instance_version() }
            .ok()
            .flatten()
            .unwrap_or(vk::API_VERSION_1_0);
        let runtime_max = reqs.max_api_version_supported;
        let runtime_max = vk::make_api_version(
            0,
            u32::from(runtime_max.major()),
            u32::from(runtime_max.minor()),
            0,
        );
        let api_version = loader_version.min(vk::API_VERSION_1_3).min(runtime_max);
        let runtime_min = reqs.min_api_version_supported;
        if api_version < vk::API_VERSION_1_1
            || api_version
                < vk::make_api_version(
                    0,
                    u32::from(runtime_min.major()),
                    u32::from(runtime_min.minor()),
                    0,
                )
        {
            return Err(HeadsetError::Missing(format!(
                "accepts Vulkan {runtime_min}..{runtime_max_v}, the loader offers {}.{}; this renderer needs Vulkan 1.1 or later",
                vk::api_version_major(loader_version),
                vk::api_version_minor(loader_version),
                runtime_max_v = reqs.max_api_version_supported,
            )));
        }
        let flags = wgpu::InstanceFlags::empty();
        let extensions = instance_extensions(&vk_entry, api_version, flags)?;
        let ext_ptrs: Vec<*const std::ffi::c_char> =
            extensions.iter().map(|e| e.as_ptr()).collect();
        let app_info = vk::ApplicationInfo::default()
            .application_name(c"tandem")
            .engine_name(c"tandem")
            .api_version(api_version);
        let create_info = vk::InstanceCreateInfo::default()
            .application_info(&app_info)
            .enabled_extension_names(&ext_ptrs);
        let gipa = vk_entry.static_fn().get_instance_proc_addr;
        // SAFETY: the two function-pointer types are the same C signature
        // (PFN_vkGetInstanceProcAddr); `create_info` outlives the call.
        let raw_instance = unsafe {
            instance.create_vulkan_instance(
                system,
                std::mem::transmute::<
                    vk::PFN_vkGetInstanceProcAddr,
                    xr::sys::platform::VkGetInstanceProcAddr,
                >(gipa),
                std::ptr::from_ref(&create_info).cast(),
            )
        }
        .ctx("xrCreateVulkanInstanceKHR")?
        .map_err(|r| HeadsetError::Vulkan {
            call: "vkCreateInstance",
            result: vk::Result::from_raw(r),
        })?;
        let vk_instance_handle = vk::Instance::from_raw(raw_instance as u64);
        // SAFETY: the instance was created from `vk_entry` just now.
        let vk_instance = unsafe { ash::Instance::load(vk_entry.static_fn(), vk_instance_handle) };
        // SAFETY: `vk_instance` was created from `vk_entry` with `extensions`, `api_version` and
        // `flags`; wgpu-hal takes ownership and destroys it when the wgpu instance goes.
        let hal_instance = unsafe {
            hal::vulkan::Instance::from_raw(
                vk_entry.clone(),
                vk_instance.clone(),
                api_version,
                0,
                None,
                extensions,
                flags,
                wgpu::MemoryBudgetThresholds::default(),
                false,
                None,
            )
        }
        .map_err(wgpu_err)?;
        // SAFETY: the runtime's instance handle, live.
        let raw_phd = unsafe { instance.vulkan_graphics_device(system, raw_instance) }
            .ctx("xrGetVulkanGraphicsDevice2KHR")?;
        let phd = vk::PhysicalDevice::from_raw(raw_phd as u64);
        let exposed = hal_instance.expose_adapter(phd).ok_or_else(|| {
            HeadsetError::Wgpu("wgpu cannot use the runtime's Vulkan device".into())
        })?;
        let features = wgpu::Features::empty();
        let device_extensions = exposed.adapter.required_device_extensions(features);
        let mut phd_features = exposed
            .adapter
            .physical_device_features(&device_extensions, features);
        // SAFETY: a live physical device of this instance.
        let families = unsafe { vk_instance.get_physical_device_queue_family_properties(phd) };
        let family = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
            .ok_or_else(|| HeadsetError::Missing("'s Vulkan device has no graphics queue".into()))?
            as u32;
        let priorities = [1.0f32];
        let queue_infos = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(family)
            .queue_priorities(&priorities)];
        let dev_ext_ptrs: Vec<*const std::ffi::c_char> =
            device_extensions.iter().map(|e| e.as_ptr()).collect();
        let pre_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_infos)
            .enabled_extension_names(&dev_ext_ptrs);
        let device_info = phd_features.add_to_device_create(pre_info);
        // SAFETY: as for the instance; `device_info` and what it points to outlive the call.
        let raw_device = unsafe {
            instance.create_vulkan_device(
                system,
                std::mem::transmute::<
                    vk::PFN_vkGetInstanceProcAddr,
                    xr::sys::platform::VkGetInstanceProcAddr,
                >(gipa),
                raw_phd,
                std::ptr::from_ref(&device_info).cast(),
            )
        }
        .ctx("xrCreateVulkanDeviceKHR")?
        .map_err(|r| HeadsetError::Vulkan {
            call: "vkCreateDevice",
            result: vk::Result::from_raw(r),
        })?;
        // SAFETY: the device was created on `phd` of `vk_instance`.
        let vk_device = unsafe {
            ash::Device::load(
                vk_instance.fp_v1_0(),
                vk::Device::from_raw(raw_device as u64),
            )
        };
        let limits = wgpu::Limits::downlevel_defaults()
            .using_resolution(exposed.capabilities.limits.clone());
        // SAFETY: created from this adapter with `family`, `device_extensions` and the features
        // wgpu-hal chose; wgpu-hal takes ownership of the device.
        let open = unsafe {
            exposed.adapter.device_from_raw(
                vk_device,
                None,
                &device_extensions,
                features,
                &limits,
                &wgpu::MemoryHints::Performance,
                family,
                0,
            )
        }
        .map_err(wgpu_err)?;
        // SAFETY: the hal instance is valid and wgpu takes it over.
        let wgpu_instance = unsafe { wgpu::Instance::from_hal::<hal::api::Vulkan>(hal_instance) };
        // SAFETY: `exposed` comes from this instance.
        let adapter = unsafe { wgpu_instance.create_adapter_from_hal(exposed) };
        let adapter_info = adapter.get_info();
        // SAFETY: `open` was created from this adapter; no feature beyond the hal device's.
        let (device, queue) = unsafe {
            adapter.create_device_from_hal(
                open,
                &wgpu::DeviceDescriptor {
                    label: Some("tandem-xr headset"),
                    required_features: features,
                    required_limits: limits,
                    ..Default::default()
                },
            )
        }
        .map_err(wgpu_err)?;

        // the session
        let binding = xr::vulkan::SessionCreateInfo {
            instance: raw_instance,
            physical_device: raw_phd,
            device: raw_device,
            queue_family_index: family,
            queue_index: 0,
        };
        // SAFETY: the handles are the live instance, physical device and device above; wgpu
        // keeps them alive for as long as the session (field order).
        let (session, waiter, stream) =
            unsafe { instance.create_session::<xr::Vulkan>(system, &binding) }
                .ctx("xrCreateSession")?;
        let input = actions
            .map(|a| Input::attach(a, &instance, &session, settings.calibration))
            .transpose()?;
        let (base, _) = base_space(&session)?;
        let format = vk::Format::R8G8B8A8_SRGB.as_raw() as u32;
        let formats = session
            .enumerate_swapchain_formats()
            .ctx("xrEnumerateSwapchainFormats")?;
        if !formats.contains(&format) {
            return Err(HeadsetError::Missing(format!(
                "offers no R8G8B8A8_SRGB swapchain (formats {formats:?})"
            )));
        }
        let (width, height) = (eye_size[0] * 2, eye_size[1]);
        // the mirror copies the left eye out of the swapchain image
        let mirrored = settings.mirror.is_some();
        let mut usage_flags = xr::SwapchainUsageFlags::COLOR_ATTACHMENT;
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let mut hal_usage = wgpu::TextureUses::COLOR_TARGET;
        if mirrored {
            usage_flags |= xr::SwapchainUsageFlags::TRANSFER_SRC;
            usage |= wgpu::TextureUsages::COPY_SRC;
            hal_usage |= wgpu::TextureUses::COPY_SRC;
        }
        let swapchain = session
            .create_swapchain(&xr::SwapchainCreateInfo {
                create_flags: xr::SwapchainCreateFlags::EMPTY,
                usage_flags,
                format,
                sample_count: 1,
                width,
                height,
                face_count: 1,
                array_size: 1,
                mip_count: 1,
            })
            .ctx("xrCreateSwapchain")?;
        let images = swapchain
            .enumerate_images()
            .ctx("xrEnumerateSwapchainImages")?;
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let desc = wgpu::TextureDescriptor {
            label: Some("xr swapchain"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage,
            view_formats: &[],
        };
        let hal_desc = hal::TextureDescriptor {
            label: Some("xr swapchain"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: hal_usage,
            memory_flags: hal::MemoryFlags::empty(),
            view_formats: Vec::new(),
        };
        let mut textures = Vec::with_capacity(images.len());
        for raw in images {
            // SAFETY: the swapchain's image was created by the runtime on this device as
            // `desc` says (2D, one layer, one mip, RGBA8 sRGB, colour attachment); the runtime
            // owns it and its memory (drop callback, external memory) until the swapchain is
            // destroyed, which happens after these textures are dropped and the GPU is idle.
            let hal_texture = {
                let hal_device = unsafe { device.as_hal::<hal::api::Vulkan>() }
                    .ok_or_else(|| HeadsetError::Wgpu("not a Vulkan device".into()))?;
                unsafe {
                    hal_device.texture_from_raw(
                        vk::Image::from_raw(raw),
                        &hal_desc,
                        Some(Box::new(|| {})),
                        hal::vulkan::TextureMemory::External,
                    )
                }
            };
            // UNINITIALIZED: wgpu's first use transitions from UNDEFINED, which is valid
            // whatever layout the runtime left the image in
            let texture = unsafe {
                device.create_texture_from_hal::<hal::api::Vulkan>(
                    hal_texture,
                    &desc,
                    wgpu::TextureUses::UNINITIALIZED,
                )
            };
            textures.push(texture);
        }
        let (msaa, depth) = ScenePipelines::targets(&device, width, height);
        let pipelines = ScenePipelines::new(&device);
        let (mirror, mirror_error) = match &settings.mirror {
            None => (None, None),
            Some(mirror_settings) => {
                let gpu = MirrorGpu {
                    instance: wgpu_instance.clone(),
                    adapter: adapter.clone(),
                    device: device.clone(),
                    queue: queue.clone(),
                };
                match Mirror::open(&gpu, eye_size, mirror_settings) {
                    Ok(m) => (Some(m), None),
                    Err(e) => {
                        tracing::warn!("{e}; the headset session goes on without the mirror");
                        (None, Some(e.to_string()))
                    }
                }
            }
        };
        Ok(HeadsetRenderer {
            mirror,
            mirror_error,
            textures,
            input,
            msaa,
            depth,
            swapchain,
            base,
            stream,
            waiter,
            session,
            pipelines,
            queue,
            device,
            adapter_info,
            _adapter: adapter,
            _wgpu: wgpu_instance,
            instance,
            runtime_name,
            eye_size,
            blend_mode,
            calibration: settings.calibration,
            life: Lifecycle::new(),
            pending_input: None,
            frames: 0,
        })
    }

    /// The runtime's name.
    pub fn runtime_name(&self) -> &str {
        &self.runtime_name
    }

    /// The adapter wgpu runs on (the runtime's Vulkan device).
    pub fn adapter(&self) -> String {
        format!(
            "{} ({:?}, {:?})",
            self.adapter_info.name, self.adapter_info.device_type, self.adapter_info.backend
        )
    }

    /// Each eye's image size in pixels (the swapchain is twice as wide).
    pub fn eye_size(&self) -> [u32; 2] {
        self.eye_size
    }

    /// Frames submitted with a projection layer so far.
    pub fn frames_rendered(&self) -> u64 {
        self.frames
    }

    /// Why the mirror window requested in the settings is not there, if it could not be opened.
    pub fn mirror_error(&self) -> Option<&str> {
        self.mirror_error.as_deref()
    }

    /// What the mirror window did so far (`None` without a mirror).
    pub fn mirror_stats(&self) -> Option<MirrorStats> {
        self.mirror.as_ref().map(Mirror::stats)
    }

    /// A handle on the mirror's counters and captures that outlives this renderer.
    pub fn mirror_observer(&self) -> Option<MirrorObserver> {
        self.mirror.as_ref().map(Mirror::observer)
    }

    /// The controller frame read at the last frame (sessions with input, while FOCUSED), taken
    /// once.
    pub fn take_controller_frame(&mut self) -> Option<ControllerFrame> {
        self.pending_input.take()
    }

    /// The interaction profile the runtime bound for a hand (sessions with input), if any.
    pub fn interaction_profile(&self, hand: crate::Hand) -> Option<String> {
        self.input
            .as_ref()?
            .interaction_profile(&self.instance, &self.session, hand)
    }

    /// Runs one frame: handles events, waits for the runtime's frame, asks `draw` for the draw
    /// list at the predicted display time (with the located eyes), renders both eyes into the
    /// swapchain and submits them as a projection layer.
    pub fn frame(
        &mut self,
        draw: impl FnOnce(i64, &[EyeFrame; 2]) -> DrawList,
    ) -> Result<FrameStep, HeadsetError> {
        self.life.poll(&self.instance, &self.session)?;
        if self.life.finished {
            return Ok(FrameStep::Finished);
        }
        if !self.life.running {
            return Ok(FrameStep::Idle);
        }
        let state = self.waiter.wait().ctx("xrWaitFrame")?;
        self.stream.begin().ctx("xrBeginFrame")?;
        let t = state.predicted_display_time;
        let display_time_ns = t.as_nanos();
        // input at the same predicted display time, whether or not this frame is rendered
        if let Some(input) = &mut self.input {
            if self.life.state == xr::SessionState::FOCUSED {
                self.pending_input = Some(input.read(&self.session, &self.base, t)?);
            }
        }
        let skip = |s: &mut Self| -> Result<FrameStep, HeadsetError> {
            s.stream.end(t, s.blend_mode, &[]).ctx("xrEndFrame")?;
            Ok(FrameStep::Skipped { display_time_ns })
        };
        if !state.should_render {
            return skip(self);
        }
        let (flags, views) = self
            .session
            .locate_views(xr::ViewConfigurationType::PRIMARY_STEREO, t, &self.base)
            .ctx("xrLocateViews")?;
        let valid = xr::ViewStateFlags::POSITION_VALID | xr::ViewStateFlags::ORIENTATION_VALID;
        let [l, r] = views.as_slice() else {
            return skip(self);
        };
        if !flags.contains(valid) {
            return skip(self);
        }
        let eye = |v: &xr::View| {
            let pose_stage = PoseF32 {
                position: [v.pose.position.x, v.pose.position.y, v.pose.position.z],
                orientation: [
                    v.pose.orientation.x,
                    v.pose.orientation.y,
                    v.pose.orientation.z,
                    v.pose.orientation.w,
                ],
            };
            let fov_rad = [
                v.fov.angle_left,
                v.fov.angle_right,
                v.fov.angle_up,
                v.fov.angle_down,
            ];
            EyeFrame {
                pose_stage,
                fov_rad,
                view: eye_view_from_xr(&self.calibration, &pose_stage, fov_rad),
            }
        };
        let eyes = [eye(l), eye(r)];
        let list = draw(display_time_ns, &eyes);
        let index = self
            .swapchain
            .acquire_image()
            .ctx("xrAcquireSwapchainImage")? as usize;
        self.swapchain
            .wait_image(xr::Duration::INFINITE)
            .ctx("xrWaitSwapchainImage")?;
        let target = self.textures.get(index).ok_or_else(|| {
            HeadsetError::Missing(format!(
                "returned swapchain image {index} of {}",
                self.textures.len()
            ))
        })?;
        let resolve_view = target.create_view(&Default::default());
        let msaa_view = self.msaa.create_view(&Default::default());
        let depth_view = self.depth.create_view(&Default::default());
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("headset frame"),
            });
        let (w, h) = (self.eye_size[0] as f32, self.eye_size[1] as f32);
        let viewports = [[0.0, 0.0, w, h], [w, 0.0, w, h]];
        self.pipelines.encode(
            &self.device,
            &mut encoder,
            &list,
            &[eyes[0].view, eyes[1].view],
            viewports,
            &msaa_view,
            &depth_view,
            &resolve_view,
        );
        // the mirror's copy of the left eye, in the same submission (before the release)
        let mirrored = self
            .mirror
            .as_ref()
            .is_some_and(|m| m.encode_copy(&mut encoder, target));
        self.queue.submit([encoder.finish()]);
        // the work must be on the queue before the image is released (OpenXR's rule)
        self.device.poll(wgpu::PollType::Poll).map_err(wgpu_err)?;
        if mirrored {
            if let Some(m) = &self.mirror {
                m.offer(display_time_ns);
            }
        }
        self.swapchain
            .release_image()
            .ctx("xrReleaseSwapchainImage")?;
        let (ew, eh) = (self.eye_size[0] as i32, self.eye_size[1] as i32);
        let rect = |x: i32| xr::Rect2Di {
            offset: xr::Offset2Di { x, y: 0 },
            extent: xr::Extent2Di {
                width: ew,
                height: eh,
            },
        };
        let proj_views = [
            xr::CompositionLayerProjectionView::new()
                .pose(l.pose)
                .fov(l.fov)
                .sub_image(
                    xr::SwapchainSubImage::new()
                        .swapchain(&self.swapchain)
                        .image_array_index(0)
                        .image_rect(rect(0)),
                ),
            xr::CompositionLayerProjectionView::new()
                .pose(r.pose)
                .fov(r.fov)
                .sub_image(
                    xr::SwapchainSubImage::new()
                        .swapchain(&self.swapchain)
                        .image_array_index(0)
                        .image_rect(rect(ew)),
                ),
        ];
        let layer = xr::CompositionLayerProjection::new()
            .space(&self.base)
            .views(&proj_views);
        self.stream
            .end(t, self.blend_mode, &[&layer])
            .ctx("xrEndFrame")?;
        self.frames += 1;
        Ok(FrameStep::Rendered {
            display_time_ns,
            eyes: Box::new(eyes),
        })
    }

    /// Asks the runtime to end the session (it then goes through STOPPING).
    pub fn request_exit(&mut self) -> Result<(), HeadsetError> {
        if self.life.running {
            self.session.request_exit().ctx("xrRequestExitSession")?;
        }
        Ok(())
    }
}
