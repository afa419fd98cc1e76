//! `tandem up --xr openxr` end to end: the supervisor starts every process, tandem-xr opens a
//! Vulkan-bound (rendering) OpenXR session through the system loader, which loads the OpenXR
//! test runtime (XR_RUNTIME_JSON) playing the gear-train script as OpenXR poses and buttons.
//! The journal the hierarchy writes must be the one `tandem run` writes for the script: the same
//! events, frames and final state hash. The test runtime does not pace its frames (it hands
//! them out as fast as they are asked for), so the session runs with `--lossless-input`: with
//! the default bound, frames would be dropped while the hierarchy acknowledges. The Khronos core
//! validation layer is on (Debian's `openxr-layer-corevalidation`) and must report nothing.

mod support;

use std::process::{Command, Stdio};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tandem_journal::Journal;
use tandem_openxr_test_runtime::session_file::SESSION_ENV;
use tandem_openxr_test_runtime::vulkan::VIEW_SIZE_ENV;

use support::*;


#[test]
fn tandem_up_with_openxr_gives_the_tandem_run_journal() {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let script = tandem_xr::script::Script::try_load(&script("gear-train")).expect("script");
    let reference = tandem_xr::session::run_script(&script, &dir.path().join("one-process.mcap")).expect("tandem run");
    let (_, session) = tandem_xr::session::record_openxr_session(&script, &dir.path().join("rec.mcap")).expect("session file");
    let session_file = dir.path().join("session.json");
    session.write(&session_file).expect("write the session file");
    let manifest = tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(dir.path()).expect("manifest");
    let prefix = format!("tandem-test-xr-up-{}", std::process::id());
    let journal_dir = dir.path().join("session");
    let mut up = Command::new(bin_dir().join("tandem"))
        .args(["up", "--prefix", &prefix, "--journal-dir"])
        .arg(&journal_dir)
        .args(["--xr", "openxr", "--scene", "gear-train", "--name", &script.name, "--lossless-input"])
        .env("XR_RUNTIME_JSON", &manifest)
        .env(SESSION_ENV, &session_file)
        .env(VIEW_SIZE_ENV, "32x24")
        .env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation")
        .env("XR_CORE_VALIDATION_EXPORT_TYPE", "text")
        .env("XR_CORE_VALIDATION_FILE_NAME", dir.path().join("validation.txt"))
        .stdout(Stdio::piped())
        .spawn()
        .expect("tandem up");
    let lines = lines(&mut up);
    let mut log = Vec::new();
    // tandem-xr exits 0 once the hierarchy has finished the journal; a restart would mean a crash
    loop {
        let line = lines.recv_timeout(TIMEOUT).unwrap_or_else(|_| panic!("tandem up said nothing for a long time:\n{}", log.join("\n")));
        log.push(line.clone());
        assert!(!line.contains("xr exited") || line.contains("done"), "tandem-xr crashed:\n{}\n(logs in {})", log.join("\n"), journal_dir.join("logs").display());
        if line.contains("xr exited") {
            assert!(line.contains("status 0"), "{}", log.join("\n"));
            break;
        }
    }
    kill(Pid::from_raw(up.id() as i32), Signal::SIGINT).expect("stop tandem up");
    let status = wait_exit(up);
    while let Ok(line) = lines.try_recv() {
        log.push(line);
    }
    assert!(status.success(), "tandem up: {status}\n{}", log.join("\n"));
    let xr_log = std::fs::read_to_string(journal_dir.join("logs/xr.log")).unwrap_or_default();
    assert!(xr_log.contains("rendering and input"), "tandem-xr did not open a rendering session:\n{xr_log}");
    assert!(xr_log.contains("Core Validation output type: text"), "the validation layer was not loaded:\n{xr_log}");
    let found = std::fs::read_to_string(dir.path().join("validation.txt")).unwrap_or_default();
    let bad: Vec<&str> = found.lines().filter(|l| l.contains("VALID_ERROR") || l.contains("VALID_WARNING")).collect();
    assert!(bad.is_empty(), "the validation layer reported:\n{}", bad.join("\n"));

    let j = Journal::open(&journal_dir.join("journal.mcap")).expect("the journal is complete");
    j.verify().expect("verifies");
    let events: Vec<_> = j.events().iter().map(|e| e.event.clone()).collect();
    assert_eq!(events, reference.events);
    assert_eq!(j.replay().expect("replay").hash_hex(), reference.final_state.hash_hex());
    let frames = tandem_xr::replay::check_frames(&j).expect("the frames reproduce the events");
    assert_eq!(frames.frames, reference.frames, "every controller frame reached the journal");
}
