//! Helpers of the bridge's tests: the binaries, development certificates from tools/dev-certs.sh,
//! children whose output lines are watched (and stopped when the test ends, also on failure),
//! and two "hosts" (network and mount namespaces joined by a veth pair) removed on drop.

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Generous: a loaded 2-core machine may be slow, but nothing here takes this long.
pub const TIMEOUT: Duration = Duration::from_secs(120);

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A folder for one test under the target folder (not /tmp: each host mounts its own /tmp).
pub fn test_dir(name: &str) -> tempfile::TempDir {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    std::fs::create_dir_all(base).expect("target tmp dir");
    tempfile::Builder::new().prefix(name).tempdir_in(base).expect("tempdir")
}

/// The folder of the workspace's binaries (target/<profile>).
pub fn bin_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_tandem-bridge")).parent().expect("bin dir").to_path_buf()
}

/// Builds the process binaries the test runs besides the bridge's (tandem-hierarchy,
/// tandem-xr) as every multi-process test of the workspace does: the whole workspace in this
/// test's profile, from the committed Cargo.lock (after `cargo test --workspace`, a freshness
/// check of seconds; a narrower build would resolve other features and rebuild tandem-xr).
pub fn build_process_bins() {
    tandem_tests::bins::build_bins();
}

/// The command that runs `bridge` (a tandem-bridge binary) inside `host` as `role`, with the
/// service prefix, its endpoint flag and value, and the role's certificates from `certs`
/// (tools/dev-certs.sh's names); callers add what crosses and the environment.
pub fn bridge_command(host: &Host, bridge: &Path, role: &str, endpoint: (&str, String), certs: &Path, prefix: &str) -> Command {
    let mut cmd = host.command(bridge);
    cmd.args(["--role", role, "--prefix", prefix, endpoint.0, &endpoint.1])
        .arg("--ca")
        .arg(certs.join("ca.pem"))
        .arg("--cert")
        .arg(certs.join(format!("{role}.pem")))
        .arg("--key")
        .arg(certs.join(format!("{role}.key")));
    cmd
}

/// Makes a CA and the two hosts' certificates with tools/dev-certs.sh (the robot's for `names`).
pub fn dev_certs(dir: &Path, names: &[&str]) -> PathBuf {
    let out = Command::new("bash").arg(root().join("tools/dev-certs.sh")).arg(dir).args(names).output().expect("run dev-certs.sh");
    assert!(out.status.success(), "tools/dev-certs.sh failed: {}", String::from_utf8_lossy(&out.stderr));
    dir.to_path_buf()
}

/// A child whose stdout and stderr lines are collected and can be waited for; stopped with
/// SIGINT (then SIGKILL) when dropped.
pub struct Proc {
    pub name: String,
    pub child: Option<Child>,
    pub stdin: Option<ChildStdin>,
    lines: Receiver<String>,
    pub log: Arc<Mutex<Vec<String>>>,
}

impl Proc {
    /// Starts `cmd` with its output piped and watched.
    pub fn spawn(name: &str, mut cmd: Command) -> Proc {
        cmd.stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).env("NO_COLOR", "1");
        let mut child = cmd.spawn().unwrap_or_else(|e| panic!("starting {name}: {e}"));
        let (tx, rx) = channel();
        let log = Arc::new(Mutex::new(Vec::new()));
        let pipes: Vec<Box<dyn Read + Send>> = vec![
            Box::new(child.stdout.take().expect("stdout")),
            Box::new(child.stderr.take().expect("stderr")),
        ];
        for pipe in pipes {
            let (tx, log) = (tx.clone(), log.clone());
            std::thread::spawn(move || {
                for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                    if let Ok(mut l) = log.lock() {
                        l.push(line.clone());
                    }
                    let _ = tx.send(line);
                }
            });
        }
        let stdin = child.stdin.take();
        Proc { name: name.to_string(), child: Some(child), stdin, lines: rx, log }
    }

    /// Waits for a line containing `needle`; panics with the log after `TIMEOUT`.
    pub fn wait_for(&self, needle: &str) -> String {
        self.wait_for_any(&[needle]).1
    }

    /// Waits for a line containing one of `needles`; returns which one and the line.
    pub fn wait_for_any(&self, needles: &[&str]) -> (usize, String) {
        let line = self.wait_for_match(&format!("a line with {needles:?}"), |l| needles.iter().any(|n| l.contains(n)));
        (needles.iter().position(|n| line.contains(n)).unwrap_or(0), line)
    }

    /// Waits up to `timeout` for a line for which `matches` holds.
    pub fn try_wait_for_match(&self, timeout: Duration, matches: impl Fn(&str) -> bool) -> Option<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) if matches(&line) => return Some(line),
                Ok(_) => {}
                Err(_) => return None,
            }
        }
    }

    /// Waits for a line for which `matches` holds (`what` describes it for the failure).
    pub fn wait_for_match(&self, what: &str, matches: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) if matches(&line) => return line,
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => panic!("{}: no {what} in time; log:\n{}", self.name, self.text()),
                Err(RecvTimeoutError::Disconnected) => panic!("{}: exited before {what}; log:\n{}", self.name, self.text()),
            }
        }
    }

    /// Returns at once if a line so far holds `matches` (one that an earlier wait went past),
    /// else waits for one as [`Proc::wait_for_match`].
    pub fn seen_or_wait_for(&self, what: &str, matches: impl Fn(&str) -> bool) {
        if !self.text().lines().any(&matches) {
            self.wait_for_match(what, matches);
        }
    }

    /// Every line so far.
    pub fn text(&self) -> String {
        self.log.lock().map(|l| l.join("\n")).unwrap_or_default()
    }

    /// Writes a command line to its stdin.
    pub fn send(&mut self, line: &str) {
        use std::io::Write;
        let stdin = self.stdin.as_mut().expect("stdin");
        writeln!(stdin, "{line}").and_then(|()| stdin.flush()).expect("writing to the child");
    }

    /// Whether it is still running.
    pub fn running(&mut self) -> bool {
        self.child.as_mut().is_some_and(|c| matches!(c.try_wait(), Ok(None)))
    }

    /// Waits for it to exit (bounded).
    pub fn wait_exit(&mut self) -> std::process::ExitStatus {
        let mut child = self.child.take().expect("child");
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let _ = tx.send(child.wait());
        });
        match rx.recv_timeout(TIMEOUT) {
            Ok(status) => status.expect("wait"),
            Err(_) => panic!("{} did not exit in time; log:\n{}", self.name, self.text()),
        }
    }

    /// Stops it with SIGINT and waits (bounded; then SIGKILL).
    pub fn stop(&mut self) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        let pid = child.id().to_string();
        let _ = Command::new("kill").args(["-INT", &pid]).status();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let _ = tx.send(child.wait());
        });
        match rx.recv_timeout(Duration::from_secs(30)) {
            Ok(status) => status.ok(),
            Err(_) => {
                let _ = Command::new("kill").args(["-KILL", &pid]).status();
                None
            }
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.stop();
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("run ip (iproute2)");
    assert!(out.status.success(), "ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr));
}

/// One host: a network namespace, and a mount namespace (held by a process that lives as long
/// as its stdin is open) with its own /dev/shm and /tmp.
pub struct Host {
    pub netns: String,
    pub address: String,
    holder: Option<Proc>,
    holder_pid: u32,
}

impl Host {
    /// A command that runs `program` inside this host (its network and mount namespaces).
    pub fn command(&self, program: &Path) -> Command {
        let mut cmd = Command::new("nsenter");
        cmd.args(["--target", &self.holder_pid.to_string(), "--mount", "--net", "--"]).arg(program);
        cmd
    }
}

/// Two hosts joined by a veth pair: `xr` at 10.23.N.1, `robot` at 10.23.N.2 (addresses that
/// exist only inside them). Dropping it removes the namespaces (and with them the veth pair).
pub struct TwoHosts {
    pub xr: Host,
    pub robot: Host,
}

/// Brings `dev` up at `address` inside `h`'s network namespace and starts the holder of its
/// mount namespace.
fn setup(h: &mut Host, dev: &str, address: &str) {
    let netns = h.netns.clone();
    ip(&["-n", &netns, "link", "set", "lo", "up"]);
    ip(&["-n", &netns, "addr", "add", &format!("{address}/30"), "dev", dev]);
    ip(&["-n", &netns, "link", "set", dev, "up"]);
    // The host's own /dev/shm and /tmp hide whatever lies below them; a checkout or target
    // folder there (a clone in /tmp, as CI may make) is bound aside first and moved back into
    // the new /tmp, so that the host still sees the binaries, scripts and certificates.
    let repo = root().canonicalize().unwrap_or_else(|_| root());
    let target = bin_dir().parent().map(Path::to_path_buf).unwrap_or_default();
    let mut keep = vec![repo.clone()];
    if !target.starts_with(&repo) {
        keep.push(target);
    }
    let keep: Vec<String> = keep
        .iter()
        .filter(|p| p.starts_with("/tmp") || p.starts_with("/dev/shm"))
        .map(|p| p.display().to_string())
        .collect();
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", &netns, "unshare", "--mount", "--propagation", "private", "sh", "-c"]).arg(
        r#"set -e
n=0; for p in $TANDEM_KEEP; do n=$((n+1)); mkdir -p /run/tandem-keep-$$-$n; mount --bind "$p" /run/tandem-keep-$$-$n; done
mount -t tmpfs tandem-shm /dev/shm
mount -t tmpfs tandem-tmp /tmp
n=0; for p in $TANDEM_KEEP; do n=$((n+1)); mkdir -p "$p"; mount --move /run/tandem-keep-$$-$n "$p"; done
echo host-ready
exec cat >/dev/null"#,
    );
    cmd.env("TANDEM_KEEP", keep.join(" "));
    let holder = Proc::spawn(&format!("{netns} holder"), cmd);
    holder.wait_for("host-ready");
    h.holder_pid = holder.child.as_ref().map(|c| c.id()).expect("holder pid");
    h.address = address.to_string();
    h.holder = Some(holder);
}

impl TwoHosts {
    /// Makes them; `n` (0..=255) picks the subnet and names, unique per test.
    pub fn new(n: u8) -> TwoHosts {
        let id = std::process::id() % 100_000;
        let empty = |netns: String| Host { netns, address: String::new(), holder: None, holder_pid: 0 };
        // the guard first, so that a failure below still removes what exists
        let mut hosts = TwoHosts { xr: empty(format!("tdm23-xr-{id}-{n}")), robot: empty(format!("tdm23-rb-{id}-{n}")) };
        let (xr_ns, robot_ns) = (hosts.xr.netns.clone(), hosts.robot.netns.clone());
        let (vx, vr) = (format!("tx{id}-{n}"), format!("tr{id}-{n}"));
        ip(&["netns", "add", &xr_ns]);
        ip(&["netns", "add", &robot_ns]);
        ip(&["link", "add", &vx, "netns", &xr_ns, "type", "veth", "peer", "name", &vr, "netns", &robot_ns]);
        setup(&mut hosts.xr, &vx, &format!("10.23.{n}.1"));
        setup(&mut hosts.robot, &vr, &format!("10.23.{n}.2"));
        hosts
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        for h in [&mut self.xr, &mut self.robot] {
            if let Some(mut holder) = h.holder.take() {
                drop(holder.stdin.take());
                holder.stop();
            }
            let _ = Command::new("ip").args(["netns", "del", &h.netns]).output();
        }
    }
}
