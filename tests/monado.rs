//! tandem-xr against a real OpenXR runtime: Monado 25 (Debian 13's `monado-service`, null
//! compositor on lavapipe) in the Debian 13 root of tools/debian13-root.sh, through Debian 13's
//! loader with the Khronos core validation layer on. tandem-xr (built on Debian 12) runs inside
//! the root; the hierarchy and this test run outside; they meet over iceoryx2 (/tmp and /dev/shm
//! are bind-mounted into the root).
//!
//! - Both session kinds (rendering: Vulkan-bound; headless: no frame loop) on Monado's simulated
//!   devices: frames are journaled, SIGINT ends the session through `xrRequestExitSession`,
//!   tandem-xr exits 0, the journal verifies, the validation layer reports nothing.
//! - The gear-train script played into Monado's remote driver (`P_OVERRIDE_ACTIVE_CONFIG=remote`,
//!   TCP 127.0.0.1:4242, one `struct r_remote_data` per update, see [`remote`]): the journal has
//!   `tandem run`'s edit events and final state hash, and each update was seen in a frame the
//!   hierarchy journaled before the next update was sent.
//! - monado-service killed mid-session: tandem-xr says the runtime went away and exits non-zero;
//!   the journal is finished with every acknowledged edit and `tandem journal verify` passes.
//!
//! One Monado at a time (the remote driver's port is fixed; lavapipe shares two cores).

mod support;
#[path = "monado/remote.rs"]
mod remote;
#[path = "monado/rig.rs"]
mod rig;

use std::sync::Mutex;

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tandem_journal::Journal;

use rig::*;
use support::*;

static ONE_MONADO: Mutex<()> = Mutex::new(());

/// Starts Monado's simulated devices, the hierarchy and tandem-xr (`extra` arguments), waits for
/// `frames` journaled frames, stops tandem-xr with SIGINT and checks what the issue asks.
fn simulated_session(extra: &[&str], frames: u64) -> Rig {
    build_bins();
    let mut rig = Rig::new(Devices::Simulated);
    rig.start_hierarchy();
    rig.start_xr(extra);
    rig.watch.until(&mut rig.procs, &format!("{frames} frames journaled"), |w| w.last_acked_frame >= frames);
    rig.interrupt_xr_and_expect_success();
    rig.stop_hierarchy();
    let j = Journal::open(&rig.journal()).unwrap_or_else(|e| panic!("the journal is not complete: {e}\n{}", rig.logs()));
    j.verify().expect("the journal verifies");
    let replayed = tandem_xr::replay::check_frames(&j).expect("the frames replay through the grammar");
    assert!(replayed.frames >= frames, "{} frames journaled, {frames} expected", replayed.frames);
    rig.expect_no_validation_errors();
    rig
}

#[test]
fn a_rendering_session_on_monado_journals_frames_and_stops_on_sigint() {
    let _one = ONE_MONADO.lock().unwrap_or_else(|e| e.into_inner());
    let rig = simulated_session(&[], 30);
    let log = rig.xr_log();
    assert!(log.contains("rendering and input"), "not a rendering session:\n{log}");
    assert!(log.contains("Monado"), "not Monado:\n{log}");
}

#[test]
fn a_headless_session_on_monado_journals_frames_and_stops_on_sigint() {
    let _one = ONE_MONADO.lock().unwrap_or_else(|e| e.into_inner());
    let rig = simulated_session(&["--headless"], 90);
    let log = rig.xr_log();
    assert!(log.contains("headless: input only"), "not a headless session:\n{log}");
    assert!(!log.contains("xrBeginFrame"), "{log}");
}

/// The gear-train script recorded as the test runtime plays it (`session`), `tandem run`'s
/// report of it (`reference`), and Monado's remote driver with the hierarchy and a headless
/// tandem-xr on it, the first update sent.
struct RemoteSession {
    _dir: tempfile::TempDir,
    reference: tandem_xr::session::SessionReport,
    session: tandem_openxr_test_runtime::session_file::SessionFile,
    rig: Rig,
    driver: remote::Driver,
}

fn remote_session() -> RemoteSession {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let script = tandem_xr::script::Script::try_load(&script("gear-train")).expect("script");
    let reference = tandem_xr::session::run_script(&script, &dir.path().join("run.mcap")).expect("tandem run");
    let (_, session) = tandem_xr::session::record_openxr_session(&script, &dir.path().join("rec.mcap")).expect("session");
    let mut rig = Rig::new(Devices::Remote);
    let mut driver = remote::Driver::connect(&mut rig);
    driver.send(&session.frames[0], 0);
    rig.start_hierarchy();
    rig.start_xr(&["--headless"]);
    RemoteSession { _dir: dir, reference, session, rig, driver }
}

#[test]
fn the_gear_train_played_through_monados_remote_driver_gives_the_tandem_run_journal() {
    let _one = ONE_MONADO.lock().unwrap_or_else(|e| e.into_inner());
    let RemoteSession { reference, session, mut rig, mut driver, .. } = remote_session();
    let updates = session.frames.len();
    for (k, sample) in session.frames.iter().enumerate() {
        if k > 0 {
            driver.send(sample, k);
        }
        rig.watch.until(&mut rig.procs, &format!("update {k} of {updates} in a journaled frame"), |w| w.journaled_marker() >= Some(k));
    }
    rig.interrupt_xr_and_expect_success();
    rig.stop_hierarchy();
    let j = Journal::open(&rig.journal()).unwrap_or_else(|e| panic!("the journal is not complete: {e}\n{}", rig.logs()));
    j.verify().expect("the journal verifies");
    // each update reached a journaled frame, in order
    let markers = rig::journal_markers(&j);
    assert!(markers.windows(2).all(|w| w[0] <= w[1]), "updates out of order in the journal");
    for k in 0..updates {
        assert!(markers.binary_search(&k).is_ok(), "update {k} is in no journaled frame");
    }
    // tandem run's edits, at the live session's own times
    let events: Vec<_> = j.events().iter().map(|e| (e.event.seq, e.event.edit.clone(), e.event.state_hash.clone())).collect();
    let expected: Vec<_> = reference.events.iter().map(|e| (e.seq, e.edit.clone(), e.state_hash.clone())).collect();
    assert_eq!(events, expected, "the live session's edits differ from tandem run's");
    assert_eq!(j.replay().expect("replay").hash_hex(), reference.final_state.hash_hex());
    rig.expect_no_validation_errors();
    assert!(rig.xr_log().contains("headless: input only"));
    eprintln!("{updates} updates, {} journaled frames, {} events", markers.len(), events.len());
}

#[test]
fn monado_service_killed_mid_session_ends_the_journal_with_every_acknowledged_edit() {
    let _one = ONE_MONADO.lock().unwrap_or_else(|e| e.into_inner());
    let RemoteSession { reference, session, mut rig, mut driver, .. } = remote_session();
    // play until three edits are acknowledged (the two groups and gear_c added), then kill
    for (k, sample) in session.frames.iter().enumerate() {
        if k > 0 {
            driver.send(sample, k);
        }
        rig.watch.until(&mut rig.procs, &format!("update {k} in a journaled frame"), |w| w.journaled_marker() >= Some(k));
        if rig.watch.acked_edits.len() >= 3 {
            break;
        }
    }
    let acked = rig.watch.acked_edits.clone();
    assert!(acked.len() >= 3, "the script made fewer than three edits");
    kill(Pid::from_raw(rig.procs.monado_pid() as i32), Signal::SIGKILL).expect("kill monado-service");
    let status = rig.procs.wait_xr();
    let log = rig.xr_log();
    assert!(!status.success(), "tandem-xr exited {status} with its runtime gone:\n{log}");
    assert!(log.contains("the OpenXR runtime went away"), "no clear error:\n{log}");
    rig.stop_hierarchy();
    let out = std::process::Command::new(bin_dir().join("tandem")).args(["journal", "verify"]).arg(rig.journal()).output().expect("tandem journal verify");
    assert!(out.status.success(), "tandem journal verify: {}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let j = Journal::open(&rig.journal()).expect("the journal was finished");
    let events: Vec<_> = j.events().iter().map(|e| e.event.clone()).collect();
    for (seq, hash) in &acked {
        let e = events.get(*seq as usize - 1).unwrap_or_else(|| panic!("acknowledged edit {seq} is not in the journal"));
        assert_eq!(&e.state_hash, hash, "acknowledged edit {seq}");
    }
    // what is there is tandem run's beginning
    for (got, want) in events.iter().zip(&reference.events) {
        assert_eq!((got.seq, &got.edit, &got.state_hash), (want.seq, &want.edit, &want.state_hash));
    }
    rig.expect_no_validation_errors();
}

/// Focus moves to a second application (Monado makes the newest session the active one) and
/// comes back when it ends: tandem-xr's rendering session goes from FOCUSED to a state without
/// input, produces no frames meanwhile, and goes on journaling frames once it is FOCUSED again.
#[test]
fn a_rendering_session_on_monado_loses_focus_to_another_app_and_regains_it() {
    let _one = ONE_MONADO.lock().unwrap_or_else(|e| e.into_inner());
    build_bins();
    let mut rig = Rig::new(Devices::Simulated);
    rig.start_hierarchy();
    rig.start_xr(&[]);
    rig.watch.until(&mut rig.procs, "20 frames journaled", |w| w.last_acked_frame >= 20);
    let log = rig.procs.xr_log.clone();
    let focused_states = |text: &str| text.matches("state=FOCUSED").count();
    assert_eq!(focused_states(&log.text()), 1);
    // hello_xr (Debian 13's libopenxr-utils) takes the focus; it quits at a key on its stdin
    let mut other = in_root("hello_xr")
        .args(["-g", "Vulkan2"])
        .env("XR_RUNTIME_JSON", MONADO_MANIFEST)
        .env("XDG_RUNTIME_DIR", rig.dir.path().join("xdg"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("hello_xr in the Debian 13 root");
    rig.watch.until(&mut rig.procs, "tandem-xr to lose focus", |_| {
        let t = log.text();
        t.rsplit("state=FOCUSED").next().is_some_and(|after| after.contains("state=VISIBLE") || after.contains("state=SYNCHRONIZED"))
    });
    let during = rig.watch.last_acked_frame;
    // hello_xr quits: the focus comes back
    if let Some(mut stdin) = other.stdin.take() {
        let _ = std::io::Write::write_all(&mut stdin, b"\n");
    }
    let status = rig::wait_child(other);
    assert!(status.success(), "hello_xr: {status}");
    rig.watch.until(&mut rig.procs, "tandem-xr to regain focus", |_| focused_states(&log.text()) >= 2);
    rig.watch.until(&mut rig.procs, "frames after the focus came back", |w| w.last_acked_frame >= during + 20);
    rig.interrupt_xr_and_expect_success();
    rig.stop_hierarchy();
    let j = Journal::open(&rig.journal()).expect("the journal is complete");
    j.verify().expect("verifies");
    rig.expect_no_validation_errors();
}
