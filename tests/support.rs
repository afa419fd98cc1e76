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

pub use tandem_tests::bins::{bin_dir, build_bins};

/// A child process that is stopped with SIGINT (and waited for) when the test ends, also when
/// it fails: a failing test leaves no supervisor and no process of the session behind.
pub struct Stopped(pub Option<Child>);

impl Stopped {
    /// Takes the child out (the test then stops it itself).
    pub fn take(&mut self) -> Child {
        self.0.take().expect("the child was already taken")
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        if let Some(child) = self.0.take() {
            let pid = child.id().to_string();
            let _ = Command::new("kill").args(["-INT", &pid]).status();
            let (tx, rx) = channel();
            std::thread::spawn(move || {
                let mut child = child;
                let _ = tx.send(child.wait());
            });
            if rx.recv_timeout(Duration::from_secs(60)).is_err() {
                let _ = Command::new("kill").args(["-KILL", &pid]).status();
            }
        }
    }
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
