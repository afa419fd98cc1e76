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

use ash::vk;
use openxr as xr;
use tandem_session_file::PoseF32;

use super::gpu::ScenePipelines;
use super::mirror::{Mirror, MirrorGpu, MirrorObserver, MirrorSettings, MirrorStats};
use super::{eye_view_from_xr, DrawList, EyeView};
use tandem_journal::frame::ControllerFrame;
use crate::openxr_input::{base_space, create_instance, load_entry, Actions, Input, Lifecycle, OpenXrError};
use crate::openxr_space::Calibration;
use vulkan::VulkanSetup;

mod swapchain;
mod vulkan;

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

        let VulkanSetup { raw_instance, raw_phd, raw_device, family, wgpu_instance, adapter, adapter_info, device, queue } =
            vulkan::create(&instance, system, &reqs)?;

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
        let (width, height) = (eye_size[0] * 2, eye_size[1]);
        let (swapchain, textures) = swapchain::create(&session, &device, eye_size, settings.mirror.is_some())?;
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
        let eyes = [eye_frame(&self.calibration, l), eye_frame(&self.calibration, r)];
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
        self.end_frame(t, l, r)?;
        self.frames += 1;
        Ok(FrameStep::Rendered {
            display_time_ns,
            eyes: Box::new(eyes),
        })
    }

    /// Ends a rendered frame: one projection layer, each eye's view naming its half of the
    /// swapchain image.
    fn end_frame(&mut self, t: xr::Time, l: &xr::View, r: &xr::View) -> Result<(), HeadsetError> {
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
        Ok(())
    }

    /// Asks the runtime to end the session (it then goes through STOPPING).
    pub fn request_exit(&mut self) -> Result<(), HeadsetError> {
        if self.life.running {
            self.session.request_exit().ctx("xrRequestExitSession")?;
        }
        Ok(())
    }
}

/// An eye as the runtime located it, and the camera derived from it.
fn eye_frame(calibration: &Calibration, v: &xr::View) -> EyeFrame {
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
        view: eye_view_from_xr(calibration, &pose_stage, fov_rad),
    }
}
