//! Helpers of the multi-process tests: building and finding the binaries, reading a child's
//! output lines as events, and waiting on iceoryx2 wake-ups with generous timeouts.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::mpsc::{channel, Receiver};
use std::time::Duration;

/// Generous: a loaded 2-core machine may be slow, but nothing here takes this long.
pub const TIMEOUT: Duration = Duration::from_secs(600);

/// The folder of the binaries (target/<profile>).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    exe.parent().and_then(Path::parent).expect("target dir").to_path_buf()
}

/// Builds every binary of the workspace with the feature set of `cargo test --workspace`.
///
/// `--tests` makes cargo resolve features with dev-dependencies, as the outer `cargo test` does;
/// `cargo build --bins -p …` would resolve another feature set and recompile wgpu, naga and
/// others a second time. After `cargo test --workspace` this is a freshness check of seconds.
pub fn build_bins() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let ok = Command::new(cargo)
        .args(["build", "--workspace", "--bins", "--tests"])
        .status()
        .expect("cargo build");
    assert!(ok.success(), "building the process binaries failed");
}

/// The bundled script.
pub fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts").join(format!("{name}.script"))
}

/// The lines a child writes to stdout, as they come.
pub fn lines(child: &mut Child) -> Receiver<String> {
    let out = child.stdout.take().expect("piped stdout");
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits for the child to exit (a thread waits; the test waits on it with a timeout).
pub fn wait_exit(child: Child) -> std::process::ExitStatus {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let mut child = child;
        let _ = tx.send(child.wait());
    });
    rx.recv_timeout(TIMEOUT).expect("the process did not exit in time").expect("wait")
}
