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
}
