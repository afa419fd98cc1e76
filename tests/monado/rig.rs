//! The rig of the Monado tests: the Debian 13 root, monado-service, the hierarchy, tandem-xr,
//! their logs, and a watch on the session's frames and acknowledgements over iceoryx2.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tandem_ipc_types::port::{fixed_inlet, Inlet};
use tandem_ipc_types::{frame_kind, EditAckMsg, FrameMsg, Ipc, Services, Topic};
use tandem_journal::Journal;
use tandem_xr::openxr_space::Calibration;

use crate::remote::marker_of;
use crate::support::{bin_dir, TIMEOUT};

/// Monado's runtime manifest in the root.
pub const MONADO_MANIFEST: &str = "/usr/share/openxr/1/openxr_monado.json";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("repo").to_path_buf()
}

/// A command run inside the Debian 13 root (tools/debian13-root.sh run): its pid is the
/// command's own (the script execs it).
pub fn in_root(program: &str) -> Command {
    let mut c = Command::new("bash");
    c.arg(repo().join("tools/debian13-root.sh")).arg("run").arg(program);
    c
}

/// Which devices Monado offers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Devices {
    /// Its simulated HMD and two simple controllers.
    Simulated,
    /// The remote driver (TCP 4242): an HMD and two Index-like controllers fed by the test.
    Remote,
}

/// Lines of a child's stream, kept and forwarded.
#[derive(Clone, Default)]
pub struct Lines(Arc<Mutex<Vec<String>>>);

impl Lines {
    fn follow(&self, stream: impl std::io::Read + Send + 'static) -> Receiver<String> {
        let (tx, rx) = channel();
        let kept = self.0.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                kept.lock().unwrap_or_else(|e| e.into_inner()).push(line.clone());
                let _ = tx.send(line);
            }
        });
        rx
    }

    pub fn text(&self) -> String {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).join("\n")
    }
}

/// The processes of a rig; killed (SIGKILL) when dropped.
#[derive(Default)]
pub struct Procs {
    monado: Option<Child>,
    monado_lines: Option<Receiver<String>>,
    pub monado_log: Lines,
    hierarchy: Option<Child>,
    pub hierarchy_log: Lines,
    xr: Option<Child>,
    pub xr_log: Lines,
}

impl Drop for Procs {
    fn drop(&mut self) {
        for c in [self.xr.take(), self.hierarchy.take(), self.monado.take()].into_iter().flatten() {
            let mut c = c;
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Waits for `child` to exit (a thread waits; this waits on it with a timeout).
pub fn wait_child(child: Child) -> ExitStatus {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let mut child = child;
        let _ = tx.send(child.wait());
    });
    rx.recv_timeout(TIMEOUT).expect("the process did not exit in time").expect("wait")
}

impl Procs {
    pub fn logs(&self) -> String {
        format!(
            "--- monado-service\n{}\n--- tandem-hierarchy\n{}\n--- tandem-xr\n{}",
            self.monado_log.text(),
            self.hierarchy_log.text(),
            self.xr_log.text()
        )
    }

    /// Waits for a line of monado-service's log that contains `what`, said before this call or
    /// after it (the remote driver's "Listening" comes before the service's banner).
    pub fn wait_monado_line(&mut self, what: &str) {
        let rx = self.monado_lines.as_ref().expect("monado-service was started");
        let deadline = Instant::now() + TIMEOUT;
        // a line is kept before it is sent on the channel: each received line is in the log
        while !self.monado_log.0.lock().unwrap_or_else(|e| e.into_inner()).iter().any(|l| l.contains(what)) {
            let left = deadline.saturating_duration_since(Instant::now());
            if rx.recv_timeout(left).is_err() {
                panic!("monado-service never said {what:?}:\n{}", self.logs());
            }
        }
    }

    pub fn monado_pid(&self) -> u32 {
        self.monado.as_ref().expect("monado-service").id()
    }

    /// Panics with the logs if a process of the rig has exited.
    fn check_alive(&mut self) {
        let mut dead = Vec::new();
        for (name, c) in [("monado-service", &mut self.monado), ("tandem-hierarchy", &mut self.hierarchy), ("tandem-xr", &mut self.xr)] {
            if let Some(child) = c {
                if let Ok(Some(status)) = child.try_wait() {
                    dead.push(format!("{name} exited: {status}"));
                }
            }
        }
        assert!(dead.is_empty(), "{}\n{}", dead.join("; "), self.logs());
    }

    /// Waits for tandem-xr to exit.
    pub fn wait_xr(&mut self) -> ExitStatus {
        wait_child(self.xr.take().expect("tandem-xr"))
    }
}

/// What the session said over iceoryx2: the frames tandem-xr sent (their markers) and the
/// hierarchy's acknowledgements.
pub struct Watch {
    _node: Node<Ipc>,
    acks: Inlet<EditAckMsg, ()>,
    frames: Inlet<FrameMsg, ()>,
    /// The marker of each frame sent, by frame index.
    pub markers: BTreeMap<u64, usize>,
    /// The highest frame index acknowledged (journaled).
    pub last_acked_frame: u64,
    /// The highest marker of a journaled frame.
    pub journaled: Option<usize>,
    /// Every acknowledged state after an accepted edit: (seq, state hash).
    pub acked_edits: Vec<(u64, String)>,
}

impl Watch {
    fn new(prefix: &str) -> Watch {
        let services = Services::new(prefix).expect("prefix");
        let node = tandem_ipc_types::node::create_node().expect("node");
        let acks = fixed_inlet::<EditAckMsg>(&node, &services, Topic::Acks).expect("acks");
        let frames = fixed_inlet::<FrameMsg>(&node, &services, Topic::Frames).expect("frames");
        Watch { _node: node, acks, frames, markers: BTreeMap::new(), last_acked_frame: 0, journaled: None, acked_edits: Vec::new() }
    }

    fn take(&mut self) {
        let origin_x = Calibration::default().stage_origin_m.x;
        while let Ok(Some(s)) = self.frames.subscriber.receive() {
            let m = s.payload();
            if m.kind == frame_kind::FRAME {
                if let Some(k) = marker_of(m.frame.head.translation_m[0] - origin_x) {
                    self.markers.insert(m.frame_index, k);
                }
            }
        }
        while let Ok(Some(s)) = self.acks.subscriber.receive() {
            let a = *s.payload();
            self.last_acked_frame = self.last_acked_frame.max(a.frame_index);
            if let Some(&k) = self.markers.get(&a.frame_index) {
                self.journaled = self.journaled.max(Some(k));
            }
            let accepted = a.results[..a.result_count as usize].iter().any(|r| r.accepted == 1);
            if accepted && a.state_seq > 0 && !self.acked_edits.iter().any(|(s, _)| *s == a.state_seq) {
                let hash = a.state_hash.as_str().unwrap_or_default().to_string();
                self.acked_edits.push((a.state_seq, hash));
            }
        }
    }

    /// The highest update marker seen in a journaled frame.
    pub fn journaled_marker(&self) -> Option<usize> {
        self.journaled
    }

    /// Waits (on iceoryx2 wake-ups, or a tick to look at the processes) until `done` holds.
    pub fn until(&mut self, procs: &mut Procs, what: &str, mut done: impl FnMut(&Watch) -> bool) {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            self.take();
            if done(self) {
                return;
            }
            procs.check_alive();
            assert!(Instant::now() < deadline, "timed out waiting for {what}\n{}", procs.logs());
            // wake on the hierarchy's next acknowledgement, or after a while to look again
            let _ = self.acks.listener.timed_wait(|_| {}, Duration::from_millis(200));
        }
    }
}

/// Monado, the hierarchy and tandem-xr for one test, in a temporary folder.
pub struct Rig {
    pub dir: tempfile::TempDir,
    pub prefix: String,
    pub procs: Procs,
    pub watch: Watch,
}

impl Rig {
    /// Starts monado-service with `devices` and waits until it serves clients.
    pub fn new(devices: Devices) -> Rig {
        let dir = tempfile::tempdir().expect("tempdir");
        let xdg = dir.path().join("xdg");
        std::fs::create_dir_all(&xdg).expect("XDG_RUNTIME_DIR");
        static RIGS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = RIGS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let prefix = format!("tandem-test-monado-{}-{n}", std::process::id());
        let mut cmd = in_root("monado-service");
        cmd.env("XDG_RUNTIME_DIR", &xdg).env("XRT_COMPOSITOR_NULL", "1").env("XRT_NO_STDIN", "1");
        match devices {
            Devices::Simulated => {
                cmd.env("SIMULATED_ENABLE", "1").env("SIMULATED_LEFT", "simple").env("SIMULATED_RIGHT", "simple");
            }
            Devices::Remote => {
                cmd.env("P_OVERRIDE_ACTIVE_CONFIG", "remote");
            }
        }
        let mut monado = cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("monado-service in the Debian 13 root");
        let mut procs = Procs::default();
        procs.monado_lines = Some(procs.monado_log.follow(monado.stderr.take().expect("stderr")));
        procs.monado = Some(monado);
        // the banner comes after the service's socket is listening (and also after some
        // failures, so the socket is checked too)
        procs.wait_monado_line("The Monado service has started");
        assert!(xdg.join("monado_comp_ipc").exists(), "monado-service has no socket in {}:\n{}", xdg.display(), procs.logs());
        procs.check_alive();
        let watch = Watch::new(&prefix);
        Rig { dir, prefix, procs, watch }
    }

    pub fn journal(&self) -> PathBuf {
        self.dir.path().join("journal.mcap")
    }

    fn validation_file(&self) -> PathBuf {
        self.dir.path().join("validation.txt")
    }

    pub fn logs(&self) -> String {
        self.procs.logs()
    }

    pub fn xr_log(&self) -> String {
        self.procs.xr_log.text()
    }

    /// Starts the hierarchy (outside the root) on a new journal.
    pub fn start_hierarchy(&mut self) {
        let mut c = Command::new(bin_dir().join("tandem-hierarchy"))
            .args(["--prefix", &self.prefix, "--journal"])
            .arg(self.journal())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tandem-hierarchy");
        let _ = self.procs.hierarchy_log.follow(c.stderr.take().expect("stderr"));
        self.procs.hierarchy = Some(c);
    }

    /// Starts tandem-xr inside the root on Monado (through Debian 13's loader, the validation
    /// layer on), on the gear-train scene, with `extra` arguments.
    pub fn start_xr(&mut self, extra: &[&str]) {
        let mut c = in_root(bin_dir().join("tandem-xr").to_str().expect("path"))
            .args(["--prefix", &self.prefix, "--xr", "openxr", "--scene", "gear-train", "--name", "figure-1"])
            .args(extra)
            .env("XR_RUNTIME_JSON", MONADO_MANIFEST)
            .env("XDG_RUNTIME_DIR", self.dir.path().join("xdg"))
            .env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation")
            .env("XR_CORE_VALIDATION_EXPORT_TYPE", "text")
            .env("XR_CORE_VALIDATION_FILE_NAME", self.validation_file())
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tandem-xr in the Debian 13 root");
        let _ = self.procs.xr_log.follow(c.stdout.take().expect("stdout"));
        let _ = self.procs.xr_log.follow(c.stderr.take().expect("stderr"));
        self.procs.xr = Some(c);
    }

    /// SIGINT to tandem-xr: it ends the session and exits 0 once the journal is finished.
    pub fn interrupt_xr_and_expect_success(&mut self) {
        let pid = self.procs.xr.as_ref().expect("tandem-xr").id();
        kill(Pid::from_raw(pid as i32), Signal::SIGINT).expect("SIGINT to tandem-xr");
        let status = self.procs.wait_xr();
        assert!(status.success(), "tandem-xr after SIGINT: {status}\n{}", self.logs());
        let log = self.xr_log();
        assert!(log.contains("xrRequestExitSession"), "tandem-xr did not end the session through the runtime:\n{log}");
        assert!(log.contains("journal finished") || log.contains("the journal is finished"), "{log}");
    }

    /// SIGINT to the hierarchy; it stops cleanly.
    pub fn stop_hierarchy(&mut self) {
        let c = self.procs.hierarchy.take().expect("tandem-hierarchy");
        kill(Pid::from_raw(c.id() as i32), Signal::SIGINT).expect("SIGINT to the hierarchy");
        let status = wait_child(c);
        assert!(status.success(), "tandem-hierarchy: {status}\n{}", self.logs());
    }

    /// The validation layer was loaded and reported nothing.
    pub fn expect_no_validation_errors(&self) {
        let log = self.xr_log();
        assert!(log.contains("Core Validation output type: text"), "the validation layer was not loaded:\n{log}");
        let found = std::fs::read_to_string(self.validation_file()).unwrap_or_default();
        // Debian 13's layer also writes debug lines: its start and its end
        assert!(found.contains("Core Validation Layer is initialized"), "the validation layer wrote no report:\n{found}");
        let bad: Vec<&str> = found.lines().filter(|l| l.contains("VALID_ERROR") || l.contains("VALID_WARNING")).collect();
        assert!(bad.is_empty(), "the validation layer reported:\n{}", bad.join("\n"));
    }
}

/// The update marker of every journaled frame, in journal order.
pub fn journal_markers(j: &Journal) -> Vec<usize> {
    let origin_x = Calibration::default().stage_origin_m.x;
    j.frames()
        .iter()
        .filter_map(|m| serde_json::from_slice::<tandem_xr::FrameRecord>(j.message_bytes(m)).ok())
        .filter_map(|r| marker_of(r.frame.head.translation.x - origin_x))
        .collect()
}
