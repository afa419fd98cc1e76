//! The desktop mirror: a window (winit 0.30, X11) that shows the headset's left eye while the
//! OpenXR session runs, drawn with the headset renderer's own wgpu device.
//!
//! Two sides:
//! - the render thread ([`Mirror`], owned by [`super::headset::HeadsetRenderer`]): after the
//!   stereo pass of a frame it copies the left half of the swapchain image into the mirror's
//!   *source* texture (a GPU copy in the same submission, before the image is released) and
//!   tells the window thread. It never touches the window or its surface, so acquiring or
//!   presenting a surface image can never hold the XR frame loop up. While the window thread is
//!   still presenting the previous frame the copy is skipped and counted (`busy`), so the
//!   source texture is never overwritten under a blit and nothing queues up.
//! - one window thread per process (winit allows one event loop per process, ever): it owns the
//!   windows and their surfaces, serves their events (resize: reconfigure; close: the window and
//!   surface go, the headset session goes on), and on each offered frame acquires a surface
//!   image, blits the source into it (letterboxed, keeping the eye's aspect), and presents.
//!   Present modes: MAILBOX, then IMMEDIATE (neither waits for the display); FIFO only when the
//!   surface offers neither (the waiting then happens on the window thread, and frames the
//!   window cannot take are skipped as `busy`). A surface without an image (timeout, occluded)
//!   skips the frame; an outdated one is reconfigured, a lost one created again.
//!
//! Without a display (`DISPLAY` unset) [`Mirror::open`] fails with [`MirrorError::NoDisplay`]
//! before winit is touched; the headset renderer logs it and runs without a mirror.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, SyncSender};
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop, EventLoopProxy};
use winit::window::{Window, WindowId};

use super::gpu::{Image, COLOR_FORMAT};

/// Why the mirror window could not be opened (the headset session goes on without it).
#[derive(Debug, thiserror::Error)]
pub enum MirrorError {
    /// No display to open a window on.
    #[error(
        "no display for the mirror window: {0}; set DISPLAY to an X server (on a Wayland desktop, \
         XWayland's), or run without --mirror"
    )]
    NoDisplay(String),
    /// The window system refused.
    #[error("the mirror window: {0}")]
    Window(String),
    /// The window's surface cannot be drawn with the headset's device.
    #[error("the mirror window's surface: {0}")]
    Surface(String),
}

/// Settings of the mirror window.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MirrorSettings {
    /// The window's title.
    pub title: String,
    /// The window's inner size in pixels; `None`: the eye's size.
    pub size: Option<[u32; 2]>,
    /// Read back every presented image (for tests and diagnostics; it waits for the GPU on the
    /// window thread): see [`Mirror::last_presented`].
    pub capture: bool,
}

impl Default for MirrorSettings {
    fn default() -> Self {
        MirrorSettings {
            title: "tandem: headset mirror (left eye)".into(),
            size: None,
            capture: false,
        }
    }
}

/// What the mirror did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MirrorStats {
    /// Headset frames copied to the mirror and offered to the window.
    pub offered: u64,
    /// Offered frames presented in the window.
    pub presented: u64,
    /// Headset frames not mirrored because the window was still presenting the previous one.
    pub busy: u64,
    /// Offered frames the surface had no image for (timeout, occluded, outdated, lost, zero
    /// size).
    pub not_presented: u64,
    /// Surface reconfigurations (resize, outdated or suboptimal surface).
    pub reconfigured: u64,
    /// Surfaces created again after being lost.
    pub recreated: u64,
    /// Whether the window was closed.
    pub closed: bool,
}

/// A presented mirror image, read back (with [`MirrorSettings::capture`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PresentedFrame {
    /// The predicted display time of the headset frame it shows (runtime clock, ns).
    pub display_time_ns: i64,
    /// The window's image as presented (RGBA8, sRGB).
    pub image: Image,
}

#[derive(Debug, Default)]
struct Shared {
    stats: Mutex<MirrorStats>,
    changed: Condvar,
    busy: AtomicBool,
    closed: AtomicBool,
    last_presented: Mutex<Option<PresentedFrame>>,
}

impl Shared {
    fn count(&self, f: impl FnOnce(&mut MirrorStats)) {
        f(&mut self.stats.lock().unwrap_or_else(|e| e.into_inner()));
        self.changed.notify_all();
    }

    fn stats(&self) -> MirrorStats {
        *self.stats.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn last_presented(&self) -> Option<PresentedFrame> {
        self.last_presented.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// The render thread's end of a mirror window.
#[derive(Debug)]
pub struct Mirror {
    id: u64,
    source: wgpu::Texture,
    size: [u32; 2],
    proxy: EventLoopProxy<Command>,
    shared: Arc<Shared>,
}

/// The wgpu objects of the headset renderer that the window thread draws with.
#[derive(Clone, Debug)]
pub struct MirrorGpu {
    /// The instance (surfaces are created from it).
    pub instance: wgpu::Instance,
    /// The adapter (surface capabilities).
    pub adapter: wgpu::Adapter,
    /// The device.
    pub device: wgpu::Device,
    /// The queue.
    pub queue: wgpu::Queue,
}

struct OpenRequest {
    id: u64,
    gpu: MirrorGpu,
    source: wgpu::Texture,
    size: [u32; 2],
    settings: MirrorSettings,
    shared: Arc<Shared>,
    reply: SyncSender<Result<(), MirrorError>>,
}

enum Command {
    Open(Box<OpenRequest>),
    Present { id: u64, display_time_ns: i64 },
    Close { id: u64, reply: SyncSender<()> },
}

static WINDOW_THREAD: OnceLock<Result<Mutex<EventLoopProxy<Command>>, String>> = OnceLock::new();
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// The process's window thread (started on first use; winit gives one event loop per process).
fn window_thread() -> Result<EventLoopProxy<Command>, MirrorError> {
    let started = WINDOW_THREAD.get_or_init(|| {
        let (tx, rx) = mpsc::sync_channel(1);
        let spawned = std::thread::Builder::new()
            .name("tandem-xr-mirror".into())
            .spawn(move || run_window_thread(&tx));
        if let Err(e) = spawned {
            return Err(format!("starting the window thread: {e}"));
        }
        match rx.recv() {
            Ok(Ok(proxy)) => Ok(Mutex::new(proxy)),
            Ok(Err(e)) => Err(e),
            Err(_) => Err("the window thread stopped while starting".into()),
        }
    });
    match started {
        Ok(proxy) => Ok(proxy.lock().unwrap_or_else(|e| e.into_inner()).clone()),
        Err(e) => Err(MirrorError::Window(format!(
            "the window system could not be started in this process: {e}"
        ))),
    }
}

fn run_window_thread(ready: &SyncSender<Result<EventLoopProxy<Command>, String>>) {
    let mut builder = EventLoop::<Command>::with_user_event();
    // the mirror's windows live on this thread, not the main thread
    #[cfg(all(unix, not(target_vendor = "apple"), not(target_os = "android")))]
    winit::platform::x11::EventLoopBuilderExtX11::with_any_thread(&mut builder, true);
    #[cfg(windows)]
    winit::platform::windows::EventLoopBuilderExtWindows::with_any_thread(&mut builder, true);
    let event_loop = match builder.build() {
        Ok(l) => l,
        Err(e) => {
            let _ = ready.send(Err(format!("winit: {e}")));
            return;
        }
    };
    event_loop.set_control_flow(ControlFlow::Wait);
    if ready.send(Ok(event_loop.create_proxy())).is_err() {
        return;
    }
    let mut app = Windows::default();
    if let Err(e) = event_loop.run_app(&mut app) {
        tracing::warn!("the mirror's window thread ended: {e}");
    }
}

/// Checks for a display before winit is asked (winit's event loop can be created once per
/// process, so a failed attempt could not be retried).
fn check_display() -> Result<(), MirrorError> {
    if !cfg!(all(unix, not(target_vendor = "apple"), not(target_os = "android"))) {
        return Ok(());
    }
    let set = |name: &str| std::env::var_os(name).is_some_and(|v| !v.is_empty());
    if set("DISPLAY") {
        return Ok(());
    }
    Err(MirrorError::NoDisplay(if set("WAYLAND_DISPLAY") {
        "WAYLAND_DISPLAY is set but DISPLAY is not (the mirror uses X11)".into()
    } else {
        "DISPLAY and WAYLAND_DISPLAY are unset".into()
    }))
}

impl Mirror {
    /// Opens the mirror window (the eye's size unless the settings say otherwise) on the
    /// process's window thread, drawing with `gpu` (the headset renderer's device). `eye_size`
    /// is the size of the left eye's image that [`Mirror::encode_copy`] copies.
    pub fn open(gpu: &MirrorGpu, eye_size: [u32; 2], settings: &MirrorSettings) -> Result<Mirror, MirrorError> {
        check_display()?;
        let proxy = window_thread()?;
        let source = gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("mirror source (left eye)"),
            size: wgpu::Extent3d { width: eye_size[0], height: eye_size[1], depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOR_FORMAT,
            usage: wgpu::TextureUsages::COPY_DST | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let shared = Arc::new(Shared::default());
        let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
        let (reply, answer) = mpsc::sync_channel(1);
        let request = OpenRequest {
            id,
            gpu: gpu.clone(),
            source: source.clone(),
            size: settings.size.unwrap_or(eye_size),
            settings: settings.clone(),
            shared: shared.clone(),
            reply,
        };
        proxy
            .send_event(Command::Open(Box::new(request)))
            .map_err(|_| MirrorError::Window("the window thread has stopped".into()))?;
        answer
            .recv()
            .map_err(|_| MirrorError::Window("the window thread stopped while opening the window".into()))??;
        Ok(Mirror { id, source, size: eye_size, proxy, shared })
    }

    /// Whether the window is still open.
    pub fn is_open(&self) -> bool {
        !self.shared.closed.load(Ordering::Acquire)
    }

    /// Encodes the copy of the left eye (`0..w × 0..h` of `swapchain_image`, which must allow
    /// COPY_SRC) into the mirror's source, unless the window is closed or still presenting the
    /// previous frame (counted as busy). Returns whether it encoded the copy; then call
    /// [`Mirror::offer`] once the encoder is submitted.
    pub fn encode_copy(&self, encoder: &mut wgpu::CommandEncoder, swapchain_image: &wgpu::Texture) -> bool {
        if !self.is_open() {
            return false;
        }
        if self.shared.busy.load(Ordering::Acquire) {
            self.shared.count(|s| s.busy += 1);
            return false;
        }
        encoder.copy_texture_to_texture(
            swapchain_image.as_image_copy(),
            self.source.as_image_copy(),
            wgpu::Extent3d { width: self.size[0], height: self.size[1], depth_or_array_layers: 1 },
        );
        true
    }

    /// Hands the copied frame (submitted) to the window thread to present.
    pub fn offer(&self, display_time_ns: i64) {
        // counted under the lock that records a close: once `closed` is seen, nothing more is
        // offered (the window may close between the copy and this call)
        let mut open = false;
        self.shared.count(|s| {
            if !s.closed {
                s.offered += 1;
                open = true;
            }
        });
        if !open {
            return;
        }
        self.shared.busy.store(true, Ordering::Release);
        if self.proxy.send_event(Command::Present { id: self.id, display_time_ns }).is_err() {
            self.shared.busy.store(false, Ordering::Release);
            self.shared.closed.store(true, Ordering::Release);
        }
    }

    /// What the mirror did so far.
    pub fn stats(&self) -> MirrorStats {
        self.shared.stats()
    }

    /// The last presented image, read back (only with [`MirrorSettings::capture`]).
    pub fn last_presented(&self) -> Option<PresentedFrame> {
        self.shared.last_presented()
    }

    /// A handle that reads the mirror's counters and captures after the mirror is gone.
    pub fn observer(&self) -> MirrorObserver {
        MirrorObserver(self.shared.clone())
    }
}

impl Drop for Mirror {
    fn drop(&mut self) {
        // the window thread finishes what it was offered, then closes the window
        let (reply, done) = mpsc::sync_channel(1);
        if self.proxy.send_event(Command::Close { id: self.id, reply }).is_ok() {
            let _ = done.recv();
        }
    }
}

/// Reads a mirror's counters and last capture from any thread, also after it closed.
#[derive(Clone, Debug)]
pub struct MirrorObserver(Arc<Shared>);

impl MirrorObserver {
    /// What the mirror did so far.
    pub fn stats(&self) -> MirrorStats {
        self.0.stats()
    }

    /// The last presented image, read back (only with [`MirrorSettings::capture`]).
    pub fn last_presented(&self) -> Option<PresentedFrame> {
        self.0.last_presented()
    }

    /// Waits (woken by each change of the counters) until `done` holds for them, at most
    /// `timeout`; returns the counters, or `Err` with them when the time ran out.
    pub fn wait_until(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&MirrorStats) -> bool,
    ) -> Result<MirrorStats, MirrorStats> {
        let end = Instant::now() + timeout;
        let mut stats = self.0.stats.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if done(&stats) {
                return Ok(*stats);
            }
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(*stats);
            }
            stats = self.0.changed.wait_timeout(stats, left).unwrap_or_else(|e| e.into_inner()).0;
        }
    }
}

/// The window thread's state: its open mirror windows.
#[derive(Default)]
struct Windows {
    by_id: BTreeMap<u64, MirrorWindow>,
}

struct MirrorWindow {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    gpu: MirrorGpu,
    pipeline: wgpu::RenderPipeline,
    bind: wgpu::BindGroup,
    source_size: [u32; 2],
    view_format: wgpu::TextureFormat,
    capture: bool,
    shared: Arc<Shared>,
}

/// Surface formats in order of preference: sRGB first (the source is sRGB; the blit writes
/// linear values that the surface encodes).
fn pick_format(formats: &[wgpu::TextureFormat]) -> Option<(wgpu::TextureFormat, wgpu::TextureFormat)> {
    let srgb = formats.iter().copied().find(|f| f.is_srgb());
    let format = srgb.or_else(|| formats.first().copied())?;
    Some((format, format.add_srgb_suffix()))
}

/// Present modes that do not wait for the display first.
fn pick_present_mode(modes: &[wgpu::PresentMode]) -> wgpu::PresentMode {
    [wgpu::PresentMode::Mailbox, wgpu::PresentMode::Immediate]
        .into_iter()
        .find(|m| modes.contains(m))
        .unwrap_or(wgpu::PresentMode::Fifo)
}

impl MirrorWindow {
    fn open(event_loop: &ActiveEventLoop, req: &OpenRequest) -> Result<MirrorWindow, MirrorError> {
        let attrs = Window::default_attributes()
            .with_title(req.settings.title.clone())
            .with_inner_size(winit::dpi::PhysicalSize::new(req.size[0], req.size[1]));
        let window = Arc::new(event_loop.create_window(attrs).map_err(|e| MirrorError::Window(e.to_string()))?);
        let gpu = req.gpu.clone();
        let surface = gpu
            .instance
            .create_surface(window.clone())
            .map_err(|e| MirrorError::Surface(format!("{e} (the headset's Vulkan instance may lack the surface extensions)")))?;
        if !gpu.adapter.is_surface_supported(&surface) {
            return Err(MirrorError::Surface(format!(
                "the headset's device ({}) cannot present to it",
                gpu.adapter.get_info().name
            )));
        }
        let caps = surface.get_capabilities(&gpu.adapter);
        let (format, view_format) = pick_format(&caps.formats)
            .ok_or_else(|| MirrorError::Surface("it offers no format".into()))?;
        let present_mode = pick_present_mode(&caps.present_modes);
        if present_mode == wgpu::PresentMode::Fifo {
            tracing::warn!("the mirror's surface offers neither MAILBOX nor IMMEDIATE: FIFO waits for the display (on the window thread; the headset does not wait)");
        }
        let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let capture = req.settings.capture && caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        if req.settings.capture && !capture {
            tracing::warn!("the mirror's surface cannot be read back: no captures");
        }
        if capture {
            usage |= wgpu::TextureUsages::COPY_SRC;
        }
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode,
            desired_maximum_frame_latency: 1,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: if view_format == format { vec![] } else { vec![view_format] },
        };
        surface.configure(&gpu.device, &config);
        let (pipeline, bind) = blit_pipeline(&gpu.device, &req.source, view_format);
        tracing::info!(
            width = config.width,
            height = config.height,
            format = ?format,
            present_mode = ?present_mode,
            "mirror window open (left eye)"
        );
        Ok(MirrorWindow {
            window,
            surface,
            config,
            gpu,
            pipeline,
            bind,
            source_size: [req.source.width(), req.source.height()],
            view_format,
            capture,
            shared: req.shared.clone(),
        })
    }

    fn reconfigure(&mut self) {
        let size = self.window.inner_size();
        if size.width == 0 || size.height == 0 {
            return;
        }
        self.config.width = size.width;
        self.config.height = size.height;
        self.surface.configure(&self.gpu.device, &self.config);
        self.shared.count(|s| s.reconfigured += 1);
    }

    fn recreate(&mut self) -> Result<(), MirrorError> {
        self.surface = self
            .gpu
            .instance
            .create_surface(self.window.clone())
            .map_err(|e| MirrorError::Surface(e.to_string()))?;
        self.surface.configure(&self.gpu.device, &self.config);
        self.shared.count(|s| s.recreated += 1);
        Ok(())
    }

    /// Ends the handling of an offered frame: the render thread may copy the next one.
    fn finish(&self, f: impl FnOnce(&mut MirrorStats)) {
        self.shared.busy.store(false, Ordering::Release);
        self.shared.count(f);
    }

    /// Presents the source (the frame offered last) in the window.
    fn present(&mut self, display_time_ns: i64) {
        let size = self.window.inner_size();
        if size.width == 0 || size.height == 0 {
            self.finish(|s| s.not_presented += 1);
            return;
        }
        let (frame, suboptimal) = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) => (t, false),
            wgpu::CurrentSurfaceTexture::Suboptimal(t) => (t, true),
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                self.finish(|s| s.not_presented += 1);
                return;
            }
            wgpu::CurrentSurfaceTexture::Outdated => {
                self.reconfigure();
                self.finish(|s| s.not_presented += 1);
                return;
            }
            wgpu::CurrentSurfaceTexture::Lost => {
                if let Err(e) = self.recreate() {
                    tracing::warn!("the mirror's surface was lost and cannot be created again: {e}");
                }
                self.finish(|s| s.not_presented += 1);
                return;
            }
            wgpu::CurrentSurfaceTexture::Validation => {
                tracing::warn!("the mirror's surface reported a validation error; the frame is skipped");
                self.finish(|s| s.not_presented += 1);
                return;
            }
        };
        let view = frame.texture.create_view(&wgpu::TextureViewDescriptor {
            format: Some(self.view_format),
            ..Default::default()
        });
        let mut encoder = self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("mirror") });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("mirror blit"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    resolve_target: None,
                    depth_slice: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::BLACK), store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            let [x, y, w, h] = letterbox(self.source_size, [self.config.width, self.config.height]);
            pass.set_viewport(x, y, w, h, 0.0, 1.0);
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.draw(0..3, 0..1);
        }
        let readback = self.capture.then(|| {
            let (w, h) = (self.config.width, self.config.height);
            let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
            let buffer = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("mirror capture"),
                size: u64::from(row) * u64::from(h),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            });
            encoder.copy_texture_to_buffer(
                frame.texture.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buffer,
                    layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(row), rows_per_image: Some(h) },
                },
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            );
            (buffer, row, w, h)
        });
        self.gpu.queue.submit([encoder.finish()]);
        self.window.pre_present_notify();
        self.gpu.queue.present(frame);
        if let Some((buffer, row, w, h)) = readback {
            match read_back(&self.gpu.device, &buffer, row, w, h, self.config.format) {
                Ok(image) => {
                    *self.shared.last_presented.lock().unwrap_or_else(|e| e.into_inner()) =
                        Some(PresentedFrame { display_time_ns, image });
                }
                Err(e) => tracing::warn!("the mirror's capture failed: {e}"),
            }
        }
        self.finish(|s| s.presented += 1);
        if suboptimal {
            self.reconfigure();
        }
    }
}

/// The viewport `[x, y, w, h]` that shows a `source`-sized image as large as fits in `target`,
/// keeping its aspect ratio, centred.
fn letterbox(source: [u32; 2], target: [u32; 2]) -> [f32; 4] {
    let (sw, sh) = (source[0].max(1) as f32, source[1].max(1) as f32);
    let (tw, th) = (target[0] as f32, target[1] as f32);
    let scale = (tw / sw).min(th / sh);
    let (w, h) = ((sw * scale).round().max(1.0), (sh * scale).round().max(1.0));
    [((tw - w) / 2.0).floor(), ((th - h) / 2.0).floor(), w.min(tw), h.min(th)]
}

fn read_back(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    row: u32,
    w: u32,
    h: u32,
    format: wgpu::TextureFormat,
) -> Result<Image, String> {
    let slice = buffer.slice(..);
    let (tx, rx) = mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait { submission_index: None, timeout: None })
        .map_err(|e| e.to_string())?;
    rx.recv().map_err(|_| "the mapping was dropped".to_string())?.map_err(|e| e.to_string())?;
    let bgra = matches!(format, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb);
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    {
        let data = slice.get_mapped_range().map_err(|e| e.to_string())?;
        for y in 0..h as usize {
            let line = &data[y * row as usize..y * row as usize + w as usize * 4];
            if bgra {
                for px in line.chunks_exact(4) {
                    rgba.extend_from_slice(&[px[2], px[1], px[0], px[3]]);
                }
            } else {
                rgba.extend_from_slice(line);
            }
        }
    }
    buffer.unmap();
    Ok(Image { width: w, height: h, rgba })
}

fn blit_pipeline(
    device: &wgpu::Device,
    source: &wgpu::Texture,
    format: wgpu::TextureFormat,
) -> (wgpu::RenderPipeline, wgpu::BindGroup) {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("mirror.wgsl"),
        source: wgpu::ShaderSource::Wgsl(include_str!("mirror.wgsl").into()),
    });
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("mirror"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("mirror"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("mirror blit"),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs_blit"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs_blit"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL })],
        }),
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        multiview_mask: None,
        cache: None,
    });
    let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("mirror"),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    });
    let source_view = source.create_view(&Default::default());
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("mirror"),
        layout: &layout,
        entries: &[
            wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&source_view) },
            wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::Sampler(&sampler) },
        ],
    });
    (pipeline, bind)
}

impl ApplicationHandler<Command> for Windows {
    fn resumed(&mut self, _event_loop: &ActiveEventLoop) {}

    fn user_event(&mut self, event_loop: &ActiveEventLoop, command: Command) {
        match command {
            Command::Open(req) => {
                let result = MirrorWindow::open(event_loop, &req).map(|w| {
                    self.by_id.insert(req.id, w);
                });
                let _ = req.reply.send(result);
            }
            Command::Present { id, display_time_ns } => {
                if let Some(w) = self.by_id.get_mut(&id) {
                    w.present(display_time_ns);
                }
            }
            Command::Close { id, reply } => {
                if let Some(w) = self.by_id.remove(&id) {
                    w.shared.busy.store(false, Ordering::Release);
                    w.shared.closed.store(true, Ordering::Release);
                    drop(w);
                }
                let _ = reply.send(());
            }
        }
    }

    fn window_event(&mut self, _event_loop: &ActiveEventLoop, window_id: WindowId, event: WindowEvent) {
        let Some((&id, w)) = self.by_id.iter_mut().find(|(_, w)| w.window.id() == window_id) else {
            return;
        };
        match event {
            WindowEvent::Resized(_) => w.reconfigure(),
            WindowEvent::CloseRequested | WindowEvent::Destroyed => {
                tracing::info!("the mirror window was closed; the headset session goes on");
                if let Some(w) = self.by_id.remove(&id) {
                    w.shared.count(|s| s.closed = true);
                    w.shared.closed.store(true, Ordering::Release);
                    w.shared.busy.store(false, Ordering::Release);
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mirror_letterboxes_the_eye_into_the_window() {
        assert_eq!(letterbox([64, 48], [64, 48]), [0.0, 0.0, 64.0, 48.0]);
        // wider window: bars left and right
        assert_eq!(letterbox([64, 48], [128, 48]), [32.0, 0.0, 64.0, 48.0]);
        // taller window: bars above and below
        assert_eq!(letterbox([64, 48], [64, 96]), [0.0, 24.0, 64.0, 48.0]);
        assert_eq!(letterbox([640, 480], [320, 240]), [0.0, 0.0, 320.0, 240.0]);
    }

    #[test]
    fn the_mirror_prefers_srgb_and_modes_that_do_not_wait() {
        use wgpu::TextureFormat as F;
        assert_eq!(pick_format(&[F::Bgra8Unorm, F::Bgra8UnormSrgb]), Some((F::Bgra8UnormSrgb, F::Bgra8UnormSrgb)));
        assert_eq!(pick_format(&[F::Bgra8Unorm]), Some((F::Bgra8Unorm, F::Bgra8UnormSrgb)));
        assert_eq!(pick_format(&[]), None);
        use wgpu::PresentMode as P;
        assert_eq!(pick_present_mode(&[P::Fifo, P::Immediate, P::Mailbox]), P::Mailbox);
        assert_eq!(pick_present_mode(&[P::Fifo, P::Immediate]), P::Immediate);
        assert_eq!(pick_present_mode(&[P::Fifo]), P::Fifo);
    }

    #[test]
    fn without_a_display_the_mirror_says_what_to_do() {
        // only reads the environment; the check runs before winit is asked
        let e = MirrorError::NoDisplay("DISPLAY and WAYLAND_DISPLAY are unset".into()).to_string();
        assert!(e.contains("set DISPLAY") && e.contains("--mirror"), "{e}");
    }
}
