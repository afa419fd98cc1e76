//! The OpenXR test runtime, started without a session file, tells the user which command writes
//! one; that command, run as the message says, writes a session file the runtime reads.
//!
//! tandem-xr is started on the runtime (its loader manifest in `XR_RUNTIME_JSON`, Debian's
//! libopenxr-loader1) with `TANDEM_XR_TEST_SESSION` unset, as a user would start it; the
//! message is taken from its stderr, not from our source.

use std::process::Command;

mod common;
use common::{bin_dir, build_bins, workspace};


#[test]
fn the_missing_session_message_names_a_command_that_writes_a_session_file() {
    build_bins();
    let dir = tempfile::tempdir().expect("dir");
    let manifest = tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(dir.path()).expect("manifest");
    let out = Command::new(bin_dir().join("tandem-xr"))
        .args([
            "--xr",
            "openxr",
            "--scene",
            "gear-train",
            "--headless",
            "--prefix",
        ])
        .arg(format!("tandem-test-xr-session-{}", std::process::id()))
        .env("XR_RUNTIME_JSON", &manifest)
        .env_remove("TANDEM_XR_TEST_SESSION")
        .output()
        .expect("tandem-xr");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "without a session file the runtime refuses: {stderr}"
    );
    let line = stderr
        .lines()
        .find(|l| l.contains("TANDEM_XR_TEST_SESSION"))
        .unwrap_or_else(|| panic!("no hint about TANDEM_XR_TEST_SESSION:\n{stderr}"));
    let command = line
        .split('`')
        .nth(1)
        .unwrap_or_else(|| panic!("the hint names no `command`: {line}"));
    let words: Vec<&str> = command.split_whitespace().collect();
    assert_eq!(
        words.first(),
        Some(&"tandem"),
        "the hint names a tandem command: {line}"
    );
    // run exactly what it says, with a real script and output in place of its placeholders
    let script = workspace().join("tests/scripts/gear-train.script");
    let session = dir.path().join("session.json");
    let args: Vec<std::ffi::OsString> = words[1..]
        .iter()
        .map(|w| match *w {
            "SCRIPT" => script.clone().into_os_string(),
            "OUT.json" => session.clone().into_os_string(),
            w => w.into(),
        })
        .collect();
    let run = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(&args)
        .output()
        .expect("tandem");
    assert!(
        run.status.success(),
        "`{command}` failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let file = tandem_openxr_test_runtime::session_file::SessionFile::read(&session)
        .expect("the runtime reads the session file it wrote");
    assert!(!file.frames.is_empty());
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        stdout.contains(&format!("{} frames", file.frames.len()))
            && stdout.contains("TANDEM_XR_TEST_SESSION="),
        "{stdout}"
    );
}
