//! What every process's `main` shares: logging set-up, the layout check on received headers,
//! the wait-set loop that runs a step per wake-up until SIGINT/SIGTERM or the first error, and
//! the short poll a lockstep peer makes for the reply it expects before it blocks again.

use iceoryx2::prelude::{CallbackProgression, WaitSet, WaitSetAttachmentId};
use iceoryx2::waitset::WaitSetRunResult;

use crate::port::Ipc;
use crate::service::IpcError;
use crate::wire::LAYOUT_VERSION;

/// Logs to stderr through `tracing`, filtered by `RUST_LOG` (default `info`). A second call
/// (a subscriber already set) is a no-op.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // an already installed subscriber keeps working; nothing to report
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

/// Checks the layout version of a header received from `peer` (a process name, for the
/// message) against this build's.
pub fn check_layout(peer: &str, version: u64) -> Result<(), IpcError> {
    if version == LAYOUT_VERSION {
        Ok(())
    } else {
        Err(IpcError::PeerLayout { peer: peer.to_string(), theirs: version, ours: LAYOUT_VERSION })
    }
}

/// Runs `step` for every wake-up of `waitset` until a termination signal (SIGINT, SIGTERM),
/// or until `step` fails: then the loop stops and its error is returned. Returns why the
/// wait set stopped, after logging it.
pub fn run_wait_set<E>(
    waitset: &WaitSet<Ipc>,
    mut step: impl FnMut(WaitSetAttachmentId<Ipc>) -> Result<(), E>,
) -> Result<WaitSetRunResult, E>
where
    E: From<IpcError>,
{
    match run_wait_set_until(waitset, |id| step(id).map(|()| false))? {
        Some(why) => Ok(why),
        // `step` never reports done
        None => Ok(WaitSetRunResult::StopRequest),
    }
}

/// Like [`run_wait_set`], but `step` may also end the loop by returning `Ok(true)` (its work
/// is done): then the result is `None`; after a signal it is why the wait set stopped.
pub fn run_wait_set_until<E>(
    waitset: &WaitSet<Ipc>,
    mut step: impl FnMut(WaitSetAttachmentId<Ipc>) -> Result<bool, E>,
) -> Result<Option<WaitSetRunResult>, E>
where
    E: From<IpcError>,
{
    let mut failure: Option<E> = None;
    let mut done = false;
    let result = waitset.wait_and_process(|id| match step(id) {
        Ok(false) => CallbackProgression::Continue,
        Ok(true) => {
            done = true;
            CallbackProgression::Stop
        }
        Err(e) => {
            failure = Some(e);
            CallbackProgression::Stop
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let why = result.map_err(|e| IpcError::other("waiting on the wait set", e))?;
    if done {
        return Ok(None);
    }
    tracing::info!("stopping ({why:?})");
    Ok(Some(why))
}

/// Polls `ready` until it says yes or `budget` has passed, yielding the CPU between polls;
/// `true` if it said yes. A lockstep peer (xr waiting for its acknowledgement, the hierarchy
/// waiting for the next frame of a scripted source) usually gets its answer within a few
/// microseconds, far sooner than a wake-up through the wait set; past the budget the caller
/// blocks on its wait set as usual, so an idle process never spins. A zero budget polls once.
/// (Spinning without yielding for the first 10 µs measured no better here: bench-ipc, 2026-12-18.)
pub fn poll_briefly<E>(budget: std::time::Duration, mut ready: impl FnMut() -> Result<bool, E>) -> Result<bool, E> {
    let start = std::time::Instant::now();
    loop {
        if ready()? {
            return Ok(true);
        }
        if start.elapsed() >= budget {
            return Ok(false);
        }
        // on two cores the peer we wait for may need this one
        std::thread::yield_now();
    }
}

/// How a lockstep peer waits for its answer: poll briefly (see [`poll_briefly`]), then block.
///
/// A peer that answers within the budget (xr's acknowledgement from the hierarchy, the next
/// frame of a scripted source) is polled every time. A peer that does not (a live headset at
/// 72 Hz, an edit whose fsync outlasts the budget, a client waiting on the hull process) would
/// cost a whole budget of spinning per message for nothing, so after each poll that runs out the
/// next ones are skipped, twice as many each time up to [`LockstepPoll::MAX_SKIP`]; the first
/// poll that is answered again restores polling at once. A step of the event loop stops polling
/// after `max_step`, so that ticks and signals are served.
#[derive(Debug, Clone)]
pub struct LockstepPoll {
    budget: std::time::Duration,
    max_step: std::time::Duration,
    step_start: std::time::Instant,
    /// Polls that ran out in a row.
    misses_in_row: u32,
    /// Polls still to skip before polling again.
    skip: u32,
    stats: PollStats,
}

/// What a [`LockstepPoll`] did, for logs and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PollStats {
    /// Polls answered within the budget.
    pub answered: u64,
    /// Polls that ran out of budget.
    pub ran_out: u64,
    /// Waits that did not poll (backing off, past the step's limit, or a zero budget).
    pub skipped: u64,
}

impl LockstepPoll {
    /// The most waits skipped after polls that ran out.
    pub const MAX_SKIP: u32 = 64;
    /// The longest a step of an event loop polls before it returns to its wait set.
    pub const STEP_LIMIT: std::time::Duration = std::time::Duration::from_millis(20);

    /// Polls for up to `budget` per wait (zero: never poll), for at most `max_step` per step
    /// (usually [`Self::STEP_LIMIT`]).
    pub fn new(budget: std::time::Duration, max_step: std::time::Duration) -> LockstepPoll {
        LockstepPoll {
            budget,
            max_step,
            step_start: std::time::Instant::now(),
            misses_in_row: 0,
            skip: 0,
            stats: PollStats::default(),
        }
    }

    /// Marks the start of a step of the event loop (a wake-up from the wait set).
    pub fn begin_step(&mut self) {
        self.step_start = std::time::Instant::now();
    }

    /// Waits for `ready` by polling, or looks once when polling is not worth it now; `true`
    /// if it is ready (the caller then receives without blocking), `false`: block on the wait
    /// set.
    pub fn wait<E>(&mut self, mut ready: impl FnMut() -> Result<bool, E>) -> Result<bool, E> {
        let polling = !self.budget.is_zero() && self.skip == 0 && self.step_start.elapsed() < self.max_step;
        if !polling {
            self.skip = self.skip.saturating_sub(1);
            self.stats.skipped += 1;
            return ready();
        }
        if poll_briefly(self.budget, ready)? {
            self.misses_in_row = 0;
            self.stats.answered += 1;
            Ok(true)
        } else {
            self.misses_in_row = self.misses_in_row.saturating_add(1);
            // 1, 2, 4, … waits without polling after 1, 2, 3, … polls that ran out in a row
            self.skip = 1u32.checked_shl(self.misses_in_row - 1).unwrap_or(u32::MAX).min(Self::MAX_SKIP);
            self.stats.ran_out += 1;
            Ok(false)
        }
    }

    /// What it did so far.
    pub fn stats(&self) -> PollStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_check_names_the_peer_and_both_versions() {
        assert!(check_layout("hierarchy", LAYOUT_VERSION).is_ok());
        let e = check_layout("hierarchy", LAYOUT_VERSION + 1).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("hierarchy") && e.contains(&(LAYOUT_VERSION + 1).to_string()) && e.contains(&LAYOUT_VERSION.to_string()), "{e}");
    }

    #[test]
    fn a_brief_poll_returns_when_ready_and_gives_up_after_its_budget() {
        let mut n = 0;
        let r: Result<bool, IpcError> = poll_briefly(std::time::Duration::from_secs(60), || {
            n += 1;
            Ok(n == 5)
        });
        assert!(matches!(r, Ok(true)));
        assert_eq!(n, 5);
        let mut n = 0;
        let r: Result<bool, IpcError> = poll_briefly(std::time::Duration::ZERO, || {
            n += 1;
            Ok(false)
        });
        assert!(matches!(r, Ok(false)));
        assert_eq!(n, 1, "a zero budget polls once");
        let r = poll_briefly(std::time::Duration::from_secs(60), || Err(IpcError::other("poll", "boom")));
        assert!(r.is_err());
    }

    #[test]
    fn a_failing_step_stops_the_loop_with_its_error() {
        let Ok(waitset) = iceoryx2::prelude::WaitSetBuilder::new().create::<Ipc>() else {
            panic!("creating a wait set");
        };
        let Ok(_tick) = waitset.attach_interval(std::time::Duration::from_millis(1)) else {
            panic!("attaching an interval");
        };
        let mut calls = 0;
        let r: Result<WaitSetRunResult, IpcError> = run_wait_set(&waitset, |_| {
            calls += 1;
            if calls == 3 {
                Err(IpcError::other("step", "boom"))
            } else {
                Ok(())
            }
        });
        assert_eq!(calls, 3);
        assert!(r.err().is_some_and(|e| e.to_string().contains("boom")));
    }

    #[test]
    fn a_step_that_is_done_ends_the_loop_without_a_signal() {
        let Ok(waitset) = iceoryx2::prelude::WaitSetBuilder::new().create::<Ipc>() else {
            panic!("creating a wait set");
        };
        let Ok(_tick) = waitset.attach_interval(std::time::Duration::from_millis(1)) else {
            panic!("attaching an interval");
        };
        let mut calls = 0;
        let r: Result<Option<WaitSetRunResult>, IpcError> = run_wait_set_until(&waitset, |_| {
            calls += 1;
            Ok(calls == 2)
        });
        assert_eq!(calls, 2);
        assert!(matches!(r, Ok(None)));
    }

    fn never() -> Result<bool, IpcError> {
        Ok(false)
    }

    #[test]
    fn a_lockstep_poll_backs_off_after_polls_that_run_out_and_recovers_at_once() {
        let budget = std::time::Duration::from_nanos(1);
        let mut p = LockstepPoll::new(budget, std::time::Duration::from_secs(3600));
        // a peer that never answers: poll, skip 1, poll, skip 2, poll, skip 4, …
        let mut polled = Vec::new();
        for _ in 0..200 {
            let before = p.stats().ran_out;
            assert!(matches!(p.wait(never), Ok(false)));
            polled.push(p.stats().ran_out > before);
        }
        let polls: Vec<usize> = polled.iter().enumerate().filter(|(_, &x)| x).map(|(i, _)| i).collect();
        assert_eq!(&polls[..6], &[0, 2, 5, 10, 19, 36]);
        let gaps: Vec<usize> = polls.windows(2).map(|w| w[1] - w[0] - 1).collect();
        assert!(gaps.iter().all(|&g| g as u32 <= LockstepPoll::MAX_SKIP), "{gaps:?}");
        assert_eq!(gaps.last().copied(), Some(LockstepPoll::MAX_SKIP as usize));
        assert_eq!(p.stats().ran_out + p.stats().skipped, 200);
        // skipped waits still look once: a ready peer is seen without polling
        assert!(matches!(p.wait(|| Ok::<_, IpcError>(true)), Ok(true)));
        // once the skips are used up, an answered poll restores polling every time
        while p.stats().skipped > 0 && p.skip > 0 {
            let _ = p.wait(|| Ok::<_, IpcError>(true));
        }
        let answered = p.stats().answered;
        assert!(matches!(p.wait(|| Ok::<_, IpcError>(true)), Ok(true)));
        assert_eq!(p.stats().answered, answered + 1);
        assert!(matches!(p.wait(never), Ok(false)));
        assert_eq!(p.skip, 1, "one run-out after an answer skips one wait, not 64");
    }

    #[test]
    fn a_lockstep_poll_does_not_poll_past_its_step_or_with_a_zero_budget() {
        let mut zero = LockstepPoll::new(std::time::Duration::ZERO, std::time::Duration::from_secs(3600));
        let mut looks = 0;
        assert!(matches!(zero.wait(|| { looks += 1; Ok::<_, IpcError>(false) }), Ok(false)));
        assert_eq!((looks, zero.stats().skipped, zero.stats().ran_out), (1, 1, 0));
        let mut ended = LockstepPoll::new(std::time::Duration::from_secs(3600), std::time::Duration::ZERO);
        ended.begin_step();
        // a step limit of zero: looks once instead of polling for an hour
        assert!(matches!(ended.wait(never), Ok(false)));
        assert_eq!(ended.stats().skipped, 1);
        let r = LockstepPoll::new(std::time::Duration::from_secs(3600), std::time::Duration::from_secs(3600))
            .wait(|| Err::<bool, _>(IpcError::other("poll", "boom")));
        assert!(r.is_err());
    }
}
