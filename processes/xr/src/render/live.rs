//! One OpenXR session for both input and rendering: a Vulkan-bound session
//! ([`super::headset::HeadsetRenderer`] with the input action set attached) runs on its own
//! thread at the runtime's pace (`xrWaitFrame`). Each frame it renders the latest published
//! moment (the state, the grammar's output and the controller frame it was computed from) and
//! hands the controller frame read at that frame's predicted display time to the frame source
//! side through an unbounded channel. The consumer (the lockstep source, or [`run_session`]
//! in tests) takes frames in order and publishes each moment back with [`MomentSlot::publish`];
//! it never holds the render loop up, and the render loop never drops a frame: when the
//! consumer is slower than the display, frames queue and what is drawn lags behind.
//!
//! [`run_session`]: crate::session::run_session

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;

use tandem_journal::State;

use super::headset::{FrameStep, HeadsetError, HeadsetRenderer, HeadsetSettings};
use super::{moment_draw_list, DrawList, Moment};
use crate::collider::Colliders;
use crate::frame::ControllerFrame;
use crate::grammar::FrameOutput;
use crate::session::{FrameSource, SessionError};
use crate::SceneGeometry;

/// Where the frame source side leaves the moment to draw; the render thread takes the latest.
#[derive(Clone, Debug, Default)]
pub struct MomentSlot(Arc<Mutex<Option<Moment>>>);

impl MomentSlot {
    /// Replaces the moment to draw (an older one not yet drawn is dropped).
    pub fn publish(&self, moment: Moment) {
        let mut slot = self.0.lock().unwrap_or_else(|e| e.into_inner());
        *slot = Some(moment);
    }

    fn take(&self) -> Option<Moment> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

/// What the render thread did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Frames submitted with a projection layer.
    pub rendered: u64,
    /// Frames submitted without layers (the runtime said not to render).
    pub skipped: u64,
    /// Controller frames handed to the frame source side.
    pub input_frames: u64,
}

/// What the render thread reports once it is set up.
struct Ready {
    runtime_name: String,
    adapter: String,
    eye_size: [u32; 2],
}

/// A frame source on a Vulkan-bound OpenXR session that also renders.
#[derive(Debug)]
pub struct RenderingSource {
    frames: mpsc::Receiver<ControllerFrame>,
    slot: MomentSlot,
    exit: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RenderStats, HeadsetError>>>,
    stats: Option<RenderStats>,
    runtime_name: String,
    adapter: String,
    eye_size: [u32; 2],
}

fn render_loop(
    mut headset: HeadsetRenderer,
    geometry: &SceneGeometry,
    initial: DrawList,
    slot: &MomentSlot,
    exit: &AtomicBool,
    frames: &mpsc::Sender<ControllerFrame>,
) -> Result<RenderStats, HeadsetError> {
    let mut stats = RenderStats::default();
    let mut list = initial;
    let mut exit_requested = false;
    loop {
        if exit.load(Ordering::Acquire) && !exit_requested {
            headset.request_exit()?;
            exit_requested = true;
        }
        if let Some(m) = slot.take() {
            list = moment_draw_list(geometry, &m);
        }
        match headset.frame(|_, _| list.clone())? {
            FrameStep::Rendered { .. } => stats.rendered += 1,
            FrameStep::Skipped { .. } => stats.skipped += 1,
            // asked to stop and not (or no longer) running: nothing more will come
            FrameStep::Idle if exit_requested => return Ok(stats),
            FrameStep::Idle => std::thread::sleep(std::time::Duration::from_millis(10)),
            FrameStep::Finished => return Ok(stats),
        }
        if let Some(f) = headset.take_controller_frame() {
            // the receiver gone means nobody wants frames: end the session
            if frames.send(f).is_ok() {
                stats.input_frames += 1;
            } else {
                exit.store(true, Ordering::Release);
            }
        }
    }
}

impl RenderingSource {
    /// Connects to the runtime on a new thread (a Vulkan-bound session with input, see
    /// [`HeadsetRenderer::connect`]) and starts its frame loop, drawing the scene's initial
    /// state until the first moment is published.
    pub fn spawn(
        settings: &HeadsetSettings,
        geometry: SceneGeometry,
        initial: &State,
    ) -> Result<RenderingSource, HeadsetError> {
        let settings = HeadsetSettings {
            input: true,
            ..settings.clone()
        };
        let mut colliders = Colliders::new(&geometry);
        colliders.update(initial, &geometry);
        let initial_list = super::draw_list(
            &geometry,
            initial,
            &colliders,
            &FrameOutput::default(),
            &ControllerFrame::default(),
        );
        let slot = MomentSlot::default();
        let exit = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<Ready, HeadsetError>>(1);
        let (frames_tx, frames_rx) = mpsc::channel();
        let (slot2, exit2) = (slot.clone(), exit.clone());
        let thread = std::thread::Builder::new()
            .name("tandem-xr-headset".into())
            .spawn(move || {
                let headset = match HeadsetRenderer::connect(&settings) {
                    Ok(h) => h,
                    Err(e) => {
                        let text = e.to_string();
                        let _ = ready_tx.send(Err(e));
                        return Err(HeadsetError::Wgpu(format!("setup failed: {text}")));
                    }
                };
                let ready = Ready {
                    runtime_name: headset.runtime_name().to_string(),
                    adapter: headset.adapter(),
                    eye_size: headset.eye_size(),
                };
                if ready_tx.send(Ok(ready)).is_err() {
                    return Ok(RenderStats::default());
                }
                render_loop(headset, &geometry, initial_list, &slot2, &exit2, &frames_tx)
            })
            .map_err(|e| HeadsetError::Wgpu(format!("starting the render thread: {e}")))?;
        let ready = match ready_rx.recv() {
            Ok(r) => r?,
            Err(_) => {
                return Err(match thread.join() {
                    Ok(Err(e)) => e,
                    _ => HeadsetError::Wgpu("the render thread stopped during setup".into()),
                })
            }
        };
        Ok(RenderingSource {
            frames: frames_rx,
            slot,
            exit,
            thread: Some(thread),
            stats: None,
            runtime_name: ready.runtime_name,
            adapter: ready.adapter,
            eye_size: ready.eye_size,
        })
    }

    /// The runtime's name.
    pub fn runtime_name(&self) -> &str {
        &self.runtime_name
    }

    /// The adapter wgpu renders on.
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Each eye's image size in pixels.
    pub fn eye_size(&self) -> [u32; 2] {
        self.eye_size
    }

    /// Where to publish the moment to draw.
    pub fn slot(&self) -> MomentSlot {
        self.slot.clone()
    }

    /// What the render thread did, once the session has ended (`next_frame` returned `None`).
    pub fn stats(&self) -> Option<RenderStats> {
        self.stats
    }

    /// The next controller frame, or `None` once the session has ended (the render thread's
    /// error, if any, is returned then).
    pub fn next_xr_frame(&mut self) -> Result<Option<ControllerFrame>, HeadsetError> {
        if let Ok(f) = self.frames.recv() {
            return Ok(Some(f));
        }
        if let Some(thread) = self.thread.take() {
            let stats = thread
                .join()
                .map_err(|_| HeadsetError::Wgpu("the render thread panicked".into()))??;
            self.stats = Some(stats);
        }
        Ok(None)
    }
}

impl FrameSource for RenderingSource {
    fn next_frame(&mut self, _state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        self.next_xr_frame()
            .map_err(|e| SessionError::Source(e.to_string()))
    }
}

impl Drop for RenderingSource {
    fn drop(&mut self) {
        // ask the runtime to end the session and let the thread see it through
        self.exit.store(true, Ordering::Release);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}
