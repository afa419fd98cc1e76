//! The fault test: `tandem up` plays the gear-train script through every process while each
//! process in turn (hierarchy and xr included) is killed with SIGKILL mid-session. The kills
//! land mid-session by construction: the frame source (xr, in lockstep with the hierarchy) is
//! paused with SIGSTOP, so the session cannot move while hull, planner, sim, the hierarchy and
//! then xr itself are killed, and the restarted hierarchy's own state says it was unfinished.
//! The supervisor restarts each one, the session completes, the final journal holds every
//! acknowledged edit, and its events and final state hash are those of the fault-free
//! one-process run. Fault switch `kill-after-session` (docs/testing.md) makes the kills wait
//! for the end of the session; the test must then fail.

mod support;

use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tandem_ipc_types::port::{fixed_inlet, slice_inlet, Inlet, SliceInlet};
use tandem_ipc_types::{EditAckMsg, Ipc, Services, StateHeader, StateItem, Topic};
use tandem_journal::fault::{Fault, FAULT_ENV};
use tandem_journal::Journal;
use tandem_tests::guard::assert_test_fails;

use support::*;

struct Watch<'a> {
    lines: Receiver<String>,
    pids: BTreeMap<String, u32>,
    acks: &'a Inlet<EditAckMsg, ()>,
    state: &'a SliceInlet<StateItem, StateHeader>,
    waitset: &'a WaitSet<Ipc>,
    seen_acks: Vec<EditAckMsg>,
    last: Option<StateHeader>,
    log: Vec<String>,
}

impl Watch<'_> {
    fn take(&mut self) {
        while let Ok(Some(s)) = self.acks.subscriber.receive() {
            self.seen_acks.push(*s.payload());
        }
        while let Ok(Some(s)) = self.state.subscriber.receive() {
            self.last = Some(*s.user_header());
        }
        while let Ok(line) = self.lines.try_recv() {
            // "tandem up: NAME started (pid N)" / "NAME restarted (pid N, restart K)"
            if let Some(rest) = line.strip_prefix("tandem up: ") {
                let mut w = rest.split_whitespace();
                if let (Some(name), Some(what), Some(pid)) = (w.next(), w.next(), w.next().and_then(|_| w.next())) {
                    if what == "started" || what == "restarted" {
                        let pid: u32 = pid.trim_end_matches([')', ',']).parse().expect("pid");
                        self.pids.insert(name.to_string(), pid);
                    }
                }
            }
            self.log.push(line);
        }
    }

    /// Waits (on iceoryx2 wake-ups and the supervisor's lines) until `done` holds.
    fn until(&mut self, what: &str, mut done: impl FnMut(&Watch) -> bool) {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            self.take();
            if done(self) {
                return;
            }
            assert!(Instant::now() < deadline, "timed out waiting for {what}; supervisor said:\n{}", self.log.join("\n"));
            let _ = self.acks.drain_wakeups();
            let _ = self.state.drain_wakeups();
            // wake on a sample or after a while (the supervisor's lines come on a channel)
            let _ = self.waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Stop, Duration::from_millis(200));
        }
    }

    fn seq(&self) -> u64 {
        self.last.map_or(0, |s| s.seq)
    }

    /// SIGKILLs a process and waits for the supervisor to restart it; returns the new pid.
    fn kill_and_wait_restart(&mut self, name: &str) -> u32 {
        let old = self.pids[name];
        kill(Pid::from_raw(old as i32), Signal::SIGKILL).expect("kill");
        self.until(&format!("{name} to be restarted"), |w| w.pids.get(name).is_some_and(|&p| p != old));
        self.pids[name]
    }
}

#[test]
fn killing_each_process_in_turn_loses_no_acknowledged_edit() {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    // the fault-free one-process run: the events the journal must end with
    let gear_train = tandem_xr::script::Script::try_load(&script("gear-train")).expect("script");
    let reference = tandem_xr::session::run_script(&gear_train, &dir.path().join("one-process.mcap")).expect("run_script");
    let total = reference.events.len() as u64;
    let prefix = format!("tandem-test-fault-{}", std::process::id());
    let services = Services::new(&prefix).expect("prefix");
    let node = tandem_ipc_types::node::create_node().expect("node");
    let acks = fixed_inlet::<EditAckMsg>(&node, &services, Topic::Acks).expect("acks");
    let state = slice_inlet::<StateItem, StateHeader>(&node, &services, Topic::State).expect("state");
    let waitset = WaitSetBuilder::new().create::<Ipc>().expect("waitset");
    let _g1 = waitset.attach_notification(&acks.listener).expect("attach");
    let _g2 = waitset.attach_notification(&state.listener).expect("attach");
    let up = Command::new(bin_dir().join("tandem"))
        .args(["up", "--prefix", &prefix, "--journal-dir"])
        .arg(dir.path())
        .arg("--script")
        .arg(script("gear-train"))
        .stdout(Stdio::piped())
        .spawn()
        .expect("tandem up");
    let mut up = Stopped(Some(up));
    let mut w = Watch { lines: lines(up.0.as_mut().expect("child")), pids: BTreeMap::new(), acks: &acks, state: &state, waitset: &waitset, seen_acks: Vec::new(), last: None, log: Vec::new() };
    w.until("every process to start", |w| w.pids.len() == 5);
    if Fault::KillAfterSession.is_set() {
        w.until("the session to finish (fault switch kill-after-session)", |w| w.last.is_some_and(|s| s.finished == 1));
    } else {
        w.until("the session to be under way", |w| w.seq() >= 2);
    }
    // pause the source: xr sends one frame and waits for its acknowledgement (lockstep), so
    // from here on the session stands still until xr runs again (after the kills, a fresh xr)
    let xr = w.pids["xr"];
    let _ = kill(Pid::from_raw(xr as i32), Signal::SIGSTOP);
    for name in ["hull", "planner", "sim"] {
        w.kill_and_wait_restart(name);
    }
    // mid-session: unfinished, with more than the one edit a frame still in flight could add
    // (xr is paused, so nothing else can move the session), and so not at its end either
    w.take();
    let before = w.last.expect("state");
    assert!(
        before.finished == 0 && before.seq + 1 < total,
        "the hierarchy was not killed mid-session: the last state before the kill is {before:?} ({total} events in the session)"
    );
    let hierarchy = w.kill_and_wait_restart("hierarchy");
    // the restarted hierarchy resumes its journal and publishes the state it found
    w.until("the restarted hierarchy's state", |w| w.last.is_some_and(|s| s.epoch == u64::from(hierarchy)));
    let resumed = w.last.expect("state");
    assert!(resumed.finished == 0 && resumed.seq >= before.seq && resumed.seq + 1 < total, "the restarted hierarchy resumed at {resumed:?}, after {before:?}");
    // xr, still paused: nothing can have moved the session since
    w.take();
    let before = w.last.expect("state");
    assert!(before.finished == 0 && before.seq == resumed.seq, "xr was not killed mid-session: {before:?} after {resumed:?}");
    w.kill_and_wait_restart("xr");
    w.until("the session to go on after the restarts", |w| w.seq() > resumed.seq || w.last.is_some_and(|s| s.finished == 1));
    w.until("the journal to be finished", |w| w.last.is_some_and(|s| s.finished == 1));
    let up = up.take();
    kill(Pid::from_raw(up.id() as i32), Signal::SIGINT).expect("stop tandem up");
    let status = wait_exit(up);
    w.take();
    assert!(status.success(), "tandem up: {status}\n{}", w.log.join("\n"));
    assert!(w.log.iter().any(|l| l.contains("hierarchy restarted")), "{}", w.log.join("\n"));
    assert!(w.log.iter().any(|l| l.contains("xr restarted")), "{}", w.log.join("\n"));

    // the journal against the fault-free run
    let j = Journal::open(&dir.path().join("journal.mcap")).expect("the journal is complete");
    j.verify().expect("verifies");
    let events: Vec<_> = j.events().iter().map(|e| e.event.clone()).collect();
    assert_eq!(events, reference.events);
    assert_eq!(j.replay().expect("replay").hash_hex(), reference.final_state.hash_hex());
    tandem_xr::replay::check_frames(&j).expect("the frames reproduce the events");
    // every acknowledged edit is in the journal, with the acknowledged state hash
    let mut acked = 0;
    for a in &w.seen_acks {
        for r in &a.results[..a.result_count as usize] {
            if r.accepted == 1 {
                acked += 1;
                assert!(r.seq >= 1 && r.seq as usize <= events.len(), "acknowledged seq {} is not in the journal", r.seq);
            }
        }
        if a.state_seq > 0 && a.finished == 0 {
            assert_eq!(Some(events[a.state_seq as usize - 1].state_hash.as_str()), a.state_hash.as_str());
        }
    }
    assert!(acked > 0, "no acknowledged edit was seen");
}

/// Fault switch `kill-after-session`: the kills come after the session has finished, and the
/// fault test fails (it asserts that they land mid-session).
#[test]
fn the_fault_test_fails_when_the_kills_land_after_the_session() {
    assert_test_fails(
        "killing_each_process_in_turn_loses_no_acknowledged_edit",
        &[(FAULT_ENV, Fault::KillAfterSession.name())],
        "the hierarchy was not killed mid-session",
    );
}
