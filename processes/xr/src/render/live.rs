//! One OpenXR session for both input and rendering: a Vulkan-bound session
//! ([`super::headset::HeadsetRenderer`] with the input action set attached) runs on its own
//! thread at the runtime's pace (`xrWaitFrame`). Each frame it renders the latest published
//! moment (the state, the grammar's output and the controller frame it was computed from) and
//! hands the controller frame read at that frame's predicted display time to the frame source
//! side through a queue. The consumer (the lockstep source, or [`run_session`] in tests) takes
//! frames in order and publishes each moment back with [`MomentSlot::publish`]; it never holds
//! the render loop up. When the consumer is slower than the display, frames wait in the queue
//! and what is drawn lags behind by as many frames as wait: [`InputQueue::Bounded`] (the
//! default of tandem-xr) bounds that lag by dropping, when the queue is full, the oldest waiting
//! frame whose inputs (buttons, triggers, squeezes, thumbsticks, tracking) are those of the frame
//! before it: only its poses are lost, and every press, release and stick move still reaches the
//! grammar at the frame it happened. Only a backlog of input changes alone, four times the bound,
//! loses one (counted apart). Drops are counted in [`RenderStats`] and logged;
//! [`InputQueue::Lossless`] keeps every frame (playback and the tests that compare journals).
//!
//! [`run_session`]: crate::session::run_session

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use tandem_journal::State;

use super::headset::{FrameStep, HeadsetError, HeadsetRenderer, HeadsetSettings};
use super::mirror::MirrorObserver;
use super::{moment_draw_list, DrawList, Moment};
use tandem_journal::frame::ControllerFrame;
use crate::grammar::FrameOutput;
use crate::session::{FrameSource, SessionError};
use crate::SceneGeometry;

/// Where the frame source side leaves the moment to draw; the render thread takes the latest.
/// It also carries whether the link to the robot host is down ([`crate::link::LinkView`]): the
/// render thread then marks the last state it draws ([`super::push_link_down`]).
#[derive(Clone, Debug, Default)]
pub struct MomentSlot(Arc<Mutex<Option<Moment>>>, Arc<AtomicBool>);

impl MomentSlot {
    /// Replaces the moment to draw (an older one not yet drawn is dropped).
    pub fn publish(&self, moment: Moment) {
        let mut slot = self.0.lock().unwrap_or_else(|e| e.into_inner());
        *slot = Some(moment);
    }

    fn take(&self) -> Option<Moment> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }

    /// Says whether the link to the robot host is down (the drawn state is then marked).
    pub fn set_link_down(&self, down: bool) {
        self.1.store(down, Ordering::Release);
    }

    /// Whether the link to the robot host is down.
    pub fn link_down(&self) -> bool {
        self.1.load(Ordering::Acquire)
    }
}

/// What the render thread did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Frames submitted with a projection layer.
    pub rendered: u64,
    /// Frames submitted without layers (the runtime said not to render).
    pub skipped: u64,
    /// Controller frames handed to the frame source side (including those dropped later).
    pub input_frames: u64,
    /// Controller frames dropped unread because the frame source side fell behind by more than
    /// the bound ([`InputQueue::Bounded`]), all kinds.
    pub dropped_input: u64,
    /// Of those, frames whose inputs differed from the frame before (a press, release or stick
    /// move the grammar did not see): only when input changes alone filled four bounds.
    pub dropped_input_changes: u64,
    /// The most controller frames that waited for the frame source side at once.
    pub max_queued: u64,
}

/// How controller frames wait for the frame source side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputQueue {
    /// Every frame waits until it is taken: nothing is lost, and the state drawn may lag behind
    /// the controllers without bound (playback, tests that compare journals).
    Lossless,
    /// About this many frames (at least 1) wait: a new frame arriving at a full queue drops the
    /// oldest waiting frame whose inputs equal those of the frame before it (a pose-only
    /// frame). Frames that change an input are kept beyond the bound, up to
    /// [`INPUT_CHANGE_BACKLOG`] times it; past that the oldest frame is dropped whatever it holds.
    Bounded(usize),
}

/// How many bounds of frames that all change an input may wait before one is dropped anyway.
pub const INPUT_CHANGE_BACKLOG: usize = 4;

/// What pushing a frame into a full queue dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Dropped {
    /// Nothing.
    None,
    /// A frame that only moved poses.
    PoseOnly,
    /// A frame that changed an input (the backlog of input changes was full).
    InputChange,
}

/// Whether the grammar reads the same inputs in both frames (poses and time aside): buttons,
/// analog values (bit for bit), thumbsticks and tracking of both hands.
fn same_inputs(a: &ControllerFrame, b: &ControllerFrame) -> bool {
    let hand = |x: &tandem_journal::frame::HandFrame, y: &tandem_journal::frame::HandFrame| {
        x.buttons == y.buttons
            && x.tracking == y.tracking
            && x.trigger.to_bits() == y.trigger.to_bits()
            && x.squeeze.to_bits() == y.squeeze.to_bits()
            && x.thumbstick[0].to_bits() == y.thumbstick[0].to_bits()
            && x.thumbstick[1].to_bits() == y.thumbstick[1].to_bits()
    };
    hand(&a.left, &b.left) && hand(&a.right, &b.right)
}

/// tandem-xr's default bound: 8 frames (89 ms at 90 Hz, 67 ms at 120 Hz).
pub const DEFAULT_MAX_QUEUED_FRAMES: usize = 8;

impl Default for InputQueue {
    fn default() -> Self {
        InputQueue::Bounded(DEFAULT_MAX_QUEUED_FRAMES)
    }
}

#[derive(Debug, Default)]
struct QueueState {
    frames: VecDeque<ControllerFrame>,
    /// The frame taken last: what the oldest waiting frame's inputs are compared with.
    last_taken: Option<ControllerFrame>,
    closed: bool,
}

/// The controller frames between the render thread and the frame source side.
#[derive(Debug, Default)]
struct FrameQueue {
    state: Mutex<QueueState>,
    ready: Condvar,
}

impl FrameQueue {
    fn lock(&self) -> std::sync::MutexGuard<'_, QueueState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds a frame; returns what was dropped to make room, and the length.
    fn push(&self, frame: ControllerFrame, policy: InputQueue) -> (Dropped, usize) {
        let mut q = self.lock();
        let mut dropped = Dropped::None;
        if let InputQueue::Bounded(n) = policy {
            let n = n.max(1);
            if q.frames.len() >= n {
                let q = &mut *q;
                let pose_only = (0..q.frames.len()).find(|&i| {
                    let before = if i == 0 { q.last_taken.as_ref() } else { q.frames.get(i - 1) };
                    before.is_some_and(|b| same_inputs(b, &q.frames[i]))
                });
                if let Some(i) = pose_only {
                    q.frames.remove(i);
                    dropped = Dropped::PoseOnly;
                } else if q.frames.len() >= INPUT_CHANGE_BACKLOG * n {
                    q.frames.pop_front();
                    dropped = Dropped::InputChange;
                }
            }
        }
        q.frames.push_back(frame);
        let len = q.frames.len();
        drop(q);
        self.ready.notify_one();
        (dropped, len)
    }

    /// No more frames will come.
    fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// The oldest waiting frame; waits for one; `None` once closed and empty.
    fn pop(&self) -> Option<ControllerFrame> {
        let mut q = self.lock();
        loop {
            if let Some(f) = q.frames.pop_front() {
                q.last_taken = Some(f);
                return Some(f);
            }
            if q.closed {
                return None;
            }
            q = self.ready.wait(q).unwrap_or_else(|e| e.into_inner());
        }
    }
}

/// Closes the queue when the render thread ends, however it ends.
struct CloseOnDrop(Arc<FrameQueue>);

impl Drop for CloseOnDrop {
    fn drop(&mut self) {
        self.0.close();
    }
}

/// What the render thread reports once it is set up.
struct Ready {
    runtime_name: String,
    adapter: String,
    eye_size: [u32; 2],
    mirror: Option<MirrorObserver>,
    mirror_error: Option<String>,
}

/// A frame source on a Vulkan-bound OpenXR session that also renders.
#[derive(Debug)]
pub struct RenderingSource {
    frames: Arc<FrameQueue>,
    slot: MomentSlot,
    exit: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<RenderStats, HeadsetError>>>,
    stats: Option<RenderStats>,
    runtime_name: String,
    adapter: String,
    eye_size: [u32; 2],
    mirror: Option<MirrorObserver>,
    mirror_error: Option<String>,
}

#[allow(clippy::too_many_arguments)]
fn render_loop(
    headset: &mut HeadsetRenderer,
    geometry: &SceneGeometry,
    initial: DrawList,
    slot: &MomentSlot,
    exit: &AtomicBool,
    frames: &FrameQueue,
    policy: InputQueue,
    stats: &mut RenderStats,
) -> Result<(), HeadsetError> {
    let mut list = initial;
    let mut exit_requested = false;
    // the head of the latest controller frame: the link-down mark moves with it
    let mut last_head: Option<tandem_journal::Pose> = None;
    loop {
        if exit.load(Ordering::Acquire) && !exit_requested {
            headset.request_exit()?;
            exit_requested = true;
        }
        if let Some(m) = slot.take() {
            list = moment_draw_list(geometry, &m);
        }
        let link_down = slot.link_down();
        let step = headset.frame(|_, _| {
            let mut shown = list.clone();
            if let (true, Some(head)) = (link_down, &last_head) {
                super::push_link_down(&mut shown, head);
            }
            shown
        })?;
        match step {
            FrameStep::Rendered { .. } => stats.rendered += 1,
            FrameStep::Skipped { .. } => stats.skipped += 1,
            // asked to stop and not (or no longer) running: nothing more will come
            FrameStep::Idle if exit_requested => return Ok(()),
            FrameStep::Idle => std::thread::sleep(std::time::Duration::from_millis(10)),
            FrameStep::Finished => return Ok(()),
        }
        if let Some(f) = headset.take_controller_frame() {
            last_head = Some(f.head);
            let (dropped, queued) = frames.push(f, policy);
            stats.input_frames += 1;
            stats.max_queued = stats.max_queued.max(queued as u64);
            if dropped == Dropped::InputChange {
                stats.dropped_input_changes += 1;
                if stats.dropped_input_changes.is_power_of_two() {
                    tracing::warn!(
                        dropped = stats.dropped_input_changes,
                        waiting = queued,
                        "the journal falls far behind the display: a controller frame with an input change was dropped (a press or release may be lost)"
                    );
                }
            }
            if dropped != Dropped::None {
                stats.dropped_input += 1;
                // the first drop, then at powers of two: a few lines for a long backlog
                if stats.dropped_input.is_power_of_two() {
                    tracing::warn!(
                        dropped = stats.dropped_input,
                        of = stats.input_frames,
                        waiting = queued,
                        "the journal falls behind the display: a waiting controller frame that only moved poses was dropped (the drawn state lags {queued} frames)"
                    );
                }
            }
        }
    }
}

impl RenderingSource {
    /// Connects to the runtime on a new thread (a Vulkan-bound session with input, see
    /// [`HeadsetRenderer::connect`]) and starts its frame loop, drawing the scene's initial
    /// state until the first moment is published.
    /// `queue` says how controller frames wait for the frame source side.
    pub fn spawn(
        settings: &HeadsetSettings,
        geometry: SceneGeometry,
        initial: &State,
        queue: InputQueue,
    ) -> Result<RenderingSource, HeadsetError> {
        let settings = HeadsetSettings {
            input: true,
            ..settings.clone()
        };
        let mut hulls = crate::hulls::XrHulls::new(&geometry);
        hulls.update(initial);
        let first = FrameOutput { hulls: hulls.current().clone(), ..FrameOutput::default() };
        let initial_list = super::draw_list(&geometry, initial, &first, &ControllerFrame::default());
        let slot = MomentSlot::default();
        let exit = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::sync_channel::<Result<Ready, HeadsetError>>(1);
        let frames = Arc::new(FrameQueue::default());
        let (slot2, exit2, frames2) = (slot.clone(), exit.clone(), frames.clone());
        let thread = std::thread::Builder::new()
            .name("tandem-xr-headset".into())
            .spawn(move || {
                let _close = CloseOnDrop(frames2.clone());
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
                    mirror: headset.mirror_observer(),
                    mirror_error: headset.mirror_error().map(str::to_string),
                };
                if ready_tx.send(Ok(ready)).is_err() {
                    return Ok(RenderStats::default());
                }
                let mut headset = headset;
                let mut stats = RenderStats::default();
                let result = render_loop(&mut headset, &geometry, initial_list, &slot2, &exit2, &frames2, queue, &mut stats);
                if stats.dropped_input > 0 {
                    tracing::warn!(
                        dropped = stats.dropped_input,
                        input_changes_lost = stats.dropped_input_changes,
                        of = stats.input_frames,
                        bound = ?queue,
                        "the session dropped controller frames: the journal fell behind the display"
                    );
                }
                result.map(|()| stats)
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
            frames,
            slot,
            exit,
            thread: Some(thread),
            stats: None,
            runtime_name: ready.runtime_name,
            adapter: ready.adapter,
            eye_size: ready.eye_size,
            mirror: ready.mirror,
            mirror_error: ready.mirror_error,
        })
    }

    /// The mirror window's counters and captures (with a mirror that opened).
    pub fn mirror(&self) -> Option<&MirrorObserver> {
        self.mirror.as_ref()
    }

    /// Why the mirror window asked for could not be opened (the session runs without it).
    pub fn mirror_error(&self) -> Option<&str> {
        self.mirror_error.as_deref()
    }

    /// Waits until the session has ended and the render thread is done, leaving the frames it
    /// handed over for [`RenderingSource::next_xr_frame`]; returns what the thread did.
    pub fn wait_finished(&mut self) -> Result<RenderStats, HeadsetError> {
        self.join()?;
        self.stats
            .ok_or_else(|| HeadsetError::Wgpu("the render thread has already been joined with an error".into()))
    }

    fn join(&mut self) -> Result<(), HeadsetError> {
        if let Some(thread) = self.thread.take() {
            let stats = thread
                .join()
                .map_err(|_| HeadsetError::Wgpu("the render thread panicked".into()))??;
            self.stats = Some(stats);
        }
        Ok(())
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
        if let Some(f) = self.frames.pop() {
            return Ok(Some(f));
        }
        self.join()?;
        Ok(None)
    }
}

impl FrameSource for RenderingSource {
    fn next_frame(&mut self, _state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        self.next_xr_frame()
            .map_err(|e| SessionError::Source(Box::new(e)))
    }

    /// The render thread asks the runtime to end the session (`xrRequestExitSession`) and runs
    /// its frame loop on until the session has ended.
    fn request_exit(&mut self) -> Result<(), SessionError> {
        self.exit.store(true, Ordering::Release);
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(t: u64) -> ControllerFrame {
        ControllerFrame { time_ns: t, ..ControllerFrame::default() }
    }

    fn trigger(t: u64, value: f64) -> ControllerFrame {
        let mut f = frame(t);
        f.right.trigger = value;
        f
    }

    fn drain(q: &FrameQueue) -> Vec<u64> {
        q.close();
        std::iter::from_fn(|| q.pop()).map(|f| f.time_ns).collect()
    }

    #[test]
    fn a_bounded_queue_drops_frames_that_only_move_poses() {
        let q = FrameQueue::default();
        let pushed: Vec<(Dropped, usize)> = (0..6).map(|t| q.push(frame(t), InputQueue::Bounded(3))).collect();
        use Dropped::{None as Kept, PoseOnly};
        assert_eq!(pushed, [(Kept, 1), (Kept, 2), (Kept, 3), (PoseOnly, 3), (PoseOnly, 3), (PoseOnly, 3)]);
        // the first frame has nothing before it to compare with: it stays; the newest stay
        assert_eq!(drain(&q), [0, 4, 5]);
    }

    #[test]
    fn a_bounded_queue_keeps_every_press_and_release() {
        let q = FrameQueue::default();
        // released, released, pressed, pressed, released, released, released
        let values = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0];
        for (t, v) in values.iter().enumerate() {
            q.push(trigger(t as u64, *v), InputQueue::Bounded(2));
        }
        // the press (2) and the release (4) arrive at the frames they happened
        assert_eq!(drain(&q), [0, 2, 4, 6]);
        // a frame taken is what the next waiting frame is compared with
        let q = FrameQueue::default();
        q.push(trigger(0, 1.0), InputQueue::Bounded(1));
        assert_eq!(q.pop().map(|f| f.time_ns), Some(0));
        q.push(trigger(1, 1.0), InputQueue::Bounded(1));
        assert_eq!(q.push(trigger(2, 1.0), InputQueue::Bounded(1)), (Dropped::PoseOnly, 1));
        assert_eq!(drain(&q), [2]);
    }

    #[test]
    fn a_backlog_of_input_changes_alone_is_bounded_too() {
        let q = FrameQueue::default();
        let bound = 2;
        let mut dropped = Vec::new();
        for t in 0..20u64 {
            let (d, len) = q.push(trigger(t, (t % 2) as f64), InputQueue::Bounded(bound));
            assert!(len <= INPUT_CHANGE_BACKLOG * bound + 1, "{len}");
            dropped.push(d);
        }
        let forced = dropped.iter().filter(|d| **d == Dropped::InputChange).count();
        assert_eq!(forced, 20 - INPUT_CHANGE_BACKLOG * bound);
        assert!(!dropped.contains(&Dropped::PoseOnly));
        let got = drain(&q);
        assert_eq!(got.len(), INPUT_CHANGE_BACKLOG * bound);
        assert_eq!(got.last(), Some(&19));
    }

    #[test]
    fn a_lossless_queue_keeps_every_frame_and_a_bound_of_zero_keeps_one() {
        let q = FrameQueue::default();
        for t in 0..100 {
            assert_eq!(q.push(frame(t), InputQueue::Lossless).0, Dropped::None);
        }
        q.close();
        assert_eq!(std::iter::from_fn(|| q.pop()).count(), 100);
        // a bound of zero is a bound of one
        let q = FrameQueue::default();
        q.push(frame(1), InputQueue::Bounded(0));
        assert_eq!(q.push(frame(2), InputQueue::Bounded(0)), (Dropped::None, 2));
        assert_eq!(q.push(frame(3), InputQueue::Bounded(0)), (Dropped::PoseOnly, 2));
        assert_eq!(drain(&q), [1, 3]);
    }
}
