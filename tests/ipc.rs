//! End to end over iceoryx2: the real tandem-hierarchy and tandem-xr binaries play a script
//! and write the same journal events (and frames) as `run_script` in one process.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use tandem_journal::Journal;

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    exe.parent().and_then(Path::parent).expect("target dir").to_path_buf()
}

fn build_bins() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let ok = Command::new(cargo)
        .args(["build", "--bins", "-p", "tandem-xr", "-p", "tandem-hierarchy"])
        .status()
        .expect("cargo build");
    assert!(ok.success(), "building the process binaries failed");
}

#[test]
fn multi_process_session_writes_the_one_process_journal() {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let script_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/gear-train.script");
    let prefix = format!("tandem-test-e2e-{}", std::process::id());
    let journal = dir.path().join("journal.mcap");
    let mut hierarchy = Command::new(bin_dir().join("tandem-hierarchy"))
        .args(["--prefix", &prefix, "--journal"])
        .arg(&journal)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start hierarchy");
    // xr waits (blocking, no timeout of ours) for the hierarchy's state, then plays the script
    let xr = Command::new(bin_dir().join("tandem-xr"))
        .args(["--prefix", &prefix, "--script"])
        .arg(&script_path)
        .status()
        .expect("run xr");
    let _ = Command::new("kill").args(["-INT", &hierarchy.id().to_string()]).status();
    let _ = hierarchy.wait();
    assert!(xr.success(), "xr failed");

    let script = tandem_xr::script::Script::try_load(&script_path).expect("script");
    let single = dir.path().join("single.mcap");
    let report = tandem_xr::session::run_script(&script, &single).expect("run_script");
    let multi = Journal::open(&journal).expect("the multi-process journal is complete");
    multi.verify().expect("verifies");
    let events: Vec<_> = multi.events().iter().map(|e| e.event.clone()).collect();
    assert_eq!(events, report.events);
    let one = Journal::open(&single).expect("single");
    let frames = |j: &Journal| j.frames().iter().map(|f| j.message_bytes(f).to_vec()).collect::<Vec<_>>();
    assert_eq!(frames(&multi), frames(&one));
    assert_eq!(multi.replay().expect("replay").hash_hex(), report.final_state.hash_hex());
}
