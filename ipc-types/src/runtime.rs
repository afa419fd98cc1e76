//! What every process's `main` shares: logging set-up, the layout check on received headers,
//! the wait-set loop that runs a step per wake-up until SIGINT/SIGTERM or the first error, and
//! the short poll a lockstep peer makes for the reply it expects before it blocks again.

use iceoryx2::prelude::{CallbackProgression, WaitSet, WaitSetAttachmentId};
use iceoryx2::waitset::WaitSetRunResult;

use crate::port::Ipc;
use crate::service::IpcError;
use crate::wire::LAYOUT_VERSION;

/// Logs to stderr through `tracing`, filtered by `RUST_LOG` (default `info`), in colour only
/// on a terminal (a log file or a supervisor's pipe gets plain `key=value` text). A second call
/// (a subscriber already set) is a no-op.
pub fn init_tracing() {
    use std::io::IsTerminal;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let ansi = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    // an already installed subscriber keeps working; nothing to report
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_ansi(ansi).with_writer(std::io::stderr).try_init();
}

/// Takes out of `cmd`'s environment the variables cargo sets for a crate being compiled, run
/// or tested (`CARGO_MANIFEST_DIR`, `CARGO_PKG_*`, `CARGO_BIN_EXE_*`, …), and not for cargo
/// itself, so that a `cargo build` started from a binary that `cargo run` or `cargo test`
/// started sees the environment the outer cargo saw. Build scripts watch some of these (ring's
/// reruns when `CARGO_MANIFEST_DIR` changes): an inherited one recompiles ring and everything
/// above it (the Rerun SDK among them).
pub fn without_crate_env(cmd: &mut std::process::Command) {
    const SET_FOR_A_CRATE: [&str; 9] = [
        "CARGO_MANIFEST_DIR",
        "CARGO_MANIFEST_PATH",
        "CARGO_MANIFEST_LINKS",
        "CARGO_CRATE_NAME",
        "CARGO_BIN_NAME",
        "CARGO_PRIMARY_PACKAGE",
        "CARGO_TARGET_TMPDIR",
        "CARGO_RUSTC_CURRENT_DIR",
        "OUT_DIR",
    ];
    for (key, _) in std::env::vars_os() {
        let Some(k) = key.to_str() else { continue };
        if SET_FOR_A_CRATE.contains(&k) || k.starts_with("CARGO_PKG_") || k.starts_with("CARGO_BIN_EXE_") {
            cmd.env_remove(&key);
        }
    }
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

/// How long [`poll_briefly`] spins on the CPU (a pause instruction between looks) before it
/// starts yielding between looks: a lockstep answer through shared memory takes 1–3 µs here
/// when the peer runs on another CPU, and each yield is a system call that delays seeing it.
pub const SPIN_BEFORE_YIELD: std::time::Duration = std::time::Duration::from_micros(5);

/// The CPU the calling thread runs on, plus one; 0 where the system cannot tell. Lockstep
/// peers put it in their messages ([`crate::FrameMsg::sender_cpu`],
/// [`crate::EditAckMsg::sender_cpu`]) so that the one waiting can tell whether spinning can
/// help (see [`LockstepPoll::set_peer_cpu`]).
pub fn current_cpu() -> u32 {
    #[cfg(target_os = "linux")]
    {
        nix::sched::sched_getcpu().ok().and_then(|c| u32::try_from(c).ok()).map_or(0, |c| c.saturating_add(1))
    }
    #[cfg(not(target_os = "linux"))]
    {
        0
    }
}

/// Polls `ready` until it says yes or `budget` has passed; `true` if it said yes. For the first
/// `spin` (at most the budget) it only pauses between looks, then it yields the CPU between
/// them. A lockstep peer (xr waiting for its acknowledgement, the hierarchy waiting for the next
/// frame of a scripted source) usually gets its answer within a few microseconds, far sooner
/// than a wake-up through the wait set; past the budget the caller blocks on its wait set as
/// usual, so an idle process never spins. A zero budget polls once.
pub fn poll_briefly<E>(
    budget: std::time::Duration,
    spin: std::time::Duration,
    mut ready: impl FnMut() -> Result<bool, E>,
) -> Result<bool, E> {
    let start = std::time::Instant::now();
    let spin = budget.min(spin);
    loop {
        if ready()? {
            return Ok(true);
        }
        let elapsed = start.elapsed();
        if elapsed >= budget {
            return Ok(false);
        }
        if elapsed < spin {
            std::hint::spin_loop();
        } else {
            // on two cores the peer we wait for may need this one
            std::thread::yield_now();
        }
    }
}

/// Moves the calling thread off the CPU it runs on (`own_cpu`, in [`current_cpu`]'s
/// encoding) onto another one it may run on, and leaves it free to run anywhere it could
/// before; `true` if it moved. The affinity is narrowed for the move only and restored at once
/// (the scheduler does not move a thread back for that), so a user's or cgroup's CPU set is
/// kept. Does nothing where there is no other allowed CPU or the system cannot tell.
fn move_off_cpu(own_cpu: u32) -> bool {
    #[cfg(target_os = "linux")]
    {
        use nix::sched::{sched_getaffinity, sched_setaffinity};
        use nix::unistd::Pid;
        let Some(cpu) = own_cpu.checked_sub(1).map(|c| c as usize) else { return false };
        let me = Pid::from_raw(0);
        let Ok(allowed) = sched_getaffinity(me) else { return false };
        let mut others = allowed;
        if others.unset(cpu).is_err() || !(0..nix::sched::CpuSet::count()).any(|c| others.is_set(c).unwrap_or(false)) {
            return false;
        }
        let moved = sched_setaffinity(me, &others).is_ok();
        // a failed restore would leave the thread off one CPU, which is harmless
        let _ = sched_setaffinity(me, &allowed);
        moved
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = own_cpu;
        false
    }
}

/// How long a poll spins before it yields, for a peer on `peer_cpu` polled from `own_cpu`
/// (both in [`current_cpu`]'s encoding): not at all when both are the same known CPU.
fn spin_before_yield(peer_cpu: u32, own_cpu: u32) -> std::time::Duration {
    if peer_cpu != 0 && peer_cpu == own_cpu {
        std::time::Duration::ZERO
    } else {
        SPIN_BEFORE_YIELD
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
///
/// A poll spins for [`SPIN_BEFORE_YIELD`] before it yields between looks, unless the peer said
/// (its last message's `sender_cpu`, given to [`LockstepPoll::set_peer_cpu`]) that it runs on
/// this very CPU: then spinning only delays it, and the poll yields from the first look. On two
/// cores the scheduler keeps a lockstep pair on one CPU for a while now and then; a round trip
/// then costs two context switches (≈ 7 µs here) with yielding, and ≈ 17 µs with spinning.
#[derive(Debug, Clone)]
pub struct LockstepPoll {
    budget: std::time::Duration,
    max_step: std::time::Duration,
    step_start: std::time::Instant,
    /// Polls that ran out in a row.
    misses_in_row: u32,
    /// Polls still to skip before polling again.
    skip: u32,
    /// Where the peer last said it runs ([`current_cpu`]'s encoding; 0: unknown).
    peer_cpu: u32,
    /// When this thread last moved off the peer's CPU.
    last_move: Option<std::time::Instant>,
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
    /// Polls that found the peer on the same CPU.
    pub shared_cpu: u64,
    /// Of those, the ones that moved this thread to another CPU first (see
    /// [`LockstepPoll::MOVE_INTERVAL`]); the others yielded from the first look.
    pub moved: u64,
}

impl LockstepPoll {
    /// The most waits skipped after polls that ran out.
    pub const MAX_SKIP: u32 = 64;
    /// The least time between two moves off the peer's CPU.
    pub const MOVE_INTERVAL: std::time::Duration = std::time::Duration::from_millis(1);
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
            peer_cpu: 0,
            last_move: None,
            stats: PollStats::default(),
        }
    }

    /// Records where the peer runs, from the `sender_cpu` of its latest message (0: unknown).
    pub fn set_peer_cpu(&mut self, cpu: u32) {
        self.peer_cpu = cpu;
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
        let own_cpu = current_cpu();
        let mut spin = spin_before_yield(self.peer_cpu, own_cpu);
        if spin.is_zero() {
            self.stats.shared_cpu += 1;
            // the peer is (or will be woken) on this CPU: move to another, if the peer has
            // been answering within the budget (moving is for a fast lockstep pair, not for a
            // peer that takes longer anyway), and at most once per MOVE_INTERVAL so that a
            // busy machine does not make it hop back and forth
            if self.misses_in_row == 0 && self.last_move.is_none_or(|t| t.elapsed() >= Self::MOVE_INTERVAL) {
                self.last_move = Some(std::time::Instant::now());
                if move_off_cpu(own_cpu) {
                    self.stats.moved += 1;
                    spin = SPIN_BEFORE_YIELD;
                }
            }
        }
        if poll_briefly(self.budget, spin, ready)? {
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
        let r: Result<bool, IpcError> = poll_briefly(std::time::Duration::from_secs(60), SPIN_BEFORE_YIELD, || {
            n += 1;
            Ok(n == 5)
        });
        assert!(matches!(r, Ok(true)));
        assert_eq!(n, 5);
        let mut n = 0;
        let r: Result<bool, IpcError> = poll_briefly(std::time::Duration::ZERO, SPIN_BEFORE_YIELD, || {
            n += 1;
            Ok(false)
        });
        assert!(matches!(r, Ok(false)));
        assert_eq!(n, 1, "a zero budget polls once");
        let r = poll_briefly(std::time::Duration::from_secs(60), std::time::Duration::ZERO, || Err(IpcError::other("poll", "boom")));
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
    fn a_poll_spins_unless_the_peer_said_it_runs_on_this_cpu() {
        assert_eq!(spin_before_yield(3, 3), std::time::Duration::ZERO);
        assert_eq!(spin_before_yield(2, 3), SPIN_BEFORE_YIELD);
        assert_eq!(spin_before_yield(0, 3), SPIN_BEFORE_YIELD, "a peer that did not say");
        assert_eq!(spin_before_yield(0, 0), SPIN_BEFORE_YIELD, "neither side can tell");
        #[cfg(target_os = "linux")]
        assert!(current_cpu() >= 1, "Linux tells the CPU");
        // an unknown peer never counts as sharing the CPU
        let mut p = LockstepPoll::new(std::time::Duration::from_secs(60), std::time::Duration::from_secs(3600));
        assert!(matches!(p.wait(|| Ok::<_, IpcError>(true)), Ok(true)));
        assert_eq!((p.stats().answered, p.stats().shared_cpu), (1, 0));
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
