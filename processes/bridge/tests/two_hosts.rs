//! Two "hosts", each its own network and mount namespace (its own /dev/shm and /tmp, so that
//! nothing crosses but the network), joined by a veth pair. Each runs `tandem up --role`: the
//! robot host the hierarchy, hull, planner, sim and its bridge (listening on its loopback only),
//! with a Toxiproxy-style proxy (noxious, in tandem-link-proxy) in front of it on the veth
//! address, shaping the link to 5 ms ± 1 ms each way; the xr host tandem-xr and its bridge. The
//! gear-train script played on the xr side must give the journal `tandem run` gives (the same
//! events, frames and final hash), also when the link is cut for 3 s mid-session and when
//! either host's bridge, and the robot's hierarchy, are killed mid-session; the robot
//! pipeline's report reaches the xr host.

use std::path::Path;

use tandem_journal::Journal;

mod support;
use support::{bin_dir, build_process_bins, dev_certs, test_dir, Proc, TwoHosts};

const PORT_BRIDGE: u16 = 7447;
const PORT_PROXY: u16 = 7448;

struct Session {
    _hosts: TwoHosts,
    /// `tandem up --role robot --follow` (every process's lines, as `[NAME] line`).
    robot: Proc,
    proxy: Proc,
    /// `tandem up --role xr --follow`.
    xr: Proc,
}

/// `tandem up --role ROLE` inside `host`, following its processes' logs on stdout.
fn up(host: &support::Host, role: &str, peer: String, certs: &Path, prefix: &str, dir: &Path, more: &[&str]) -> Proc {
    let mut cmd = host.command(&bin_dir().join("tandem"));
    cmd.args(["up", "--follow", "--role", role, "--peer", &peer, "--prefix", prefix, "--certs"])
        .arg(certs)
        .arg("--journal-dir")
        .arg(dir.join(role))
        .args(more)
        .env("RUST_LOG", "info,tandem_bridge=debug,tandem_hierarchy=debug");
    Proc::spawn(&format!("{role} host"), cmd)
}

/// Starts both hosts; the xr host once the proxy in front of the robot's bridge is ready.
fn start(n: u8, dir: &Path, latency_ms: u64, jitter_ms: u64) -> Session {
    build_process_bins();
    let hosts = TwoHosts::new(n);
    let prefix = format!("tandem-bridge-test-{}-{n}", std::process::id());
    let certs = dev_certs(&dir.join("certs"), &[&hosts.robot.address]);
    let robot = up(&hosts.robot, "robot", format!("tls/127.0.0.1:{PORT_BRIDGE}"), &certs, &prefix, dir, &[]);
    robot.wait_for("bridge ready");
    let mut cmd = hosts.robot.command(&bin_dir().join("tandem-link-proxy"));
    cmd.args(["--listen", &format!("{}:{PORT_PROXY}", hosts.robot.address), "--upstream", &format!("127.0.0.1:{PORT_BRIDGE}")])
        .args(["--latency-ms", &latency_ms.to_string(), "--jitter-ms", &jitter_ms.to_string()]);
    let proxy = Proc::spawn("proxy", cmd);
    proxy.wait_for("ready");
    let script = support::root().join("tests/scripts/gear-train.script");
    let script = script.to_str().expect("a UTF-8 path");
    let xr = up(&hosts.xr, "xr", format!("tls/{}:{PORT_PROXY}", hosts.robot.address), &certs, &prefix, dir, &["--script", script]);
    Session { _hosts: hosts, robot, proxy, xr }
}

impl Session {
    fn logs(&self) -> String {
        [&self.robot, &self.proxy, &self.xr].iter().map(|p| format!("--- {}:\n{}", p.name, p.text())).collect::<Vec<_>>().join("\n")
    }
}

/// The journal must be `tandem run`'s for the script: the same events, frames and final hash.
/// Waits for the xr host's script to end and the robot pipeline's report to reach the xr host,
/// stops both hosts (Ctrl-C: every process stops, the hierarchy finishes the journal).
fn assert_journal_is_tandem_runs(dir: &Path, s: &mut Session) {
    s.xr.wait_for("xr exited (status 0); done");
    s.robot.seen_or_wait_for("the sim's report", |l| l.starts_with("[sim]") && l.contains("simulation report published") && l.contains("success=true"));
    s.xr.seen_or_wait_for("the sim's report delivered on the xr host", |l| l.starts_with("[bridge]") && l.contains("delivered") && l.contains("sim/report"));
    for host in [&mut s.xr, &mut s.robot] {
        let status = host.stop();
        assert!(status.is_some_and(|st| st.success()), "{} did not stop cleanly ({status:?}):\n{}", host.name, host.text());
    }
    let dir = &dir.join("robot");
    let script = tandem_xr::script::Script::try_load(&support::root().join("tests/scripts/gear-train.script")).expect("script");
    let reference = tandem_xr::session::run_script(&script, &dir.join("tandem-run.mcap")).expect("tandem run");
    let journal = Journal::open(&dir.join("journal.mcap")).expect("the bridged session's journal is complete");
    journal.verify().expect("the journal verifies");
    let events: Vec<_> = journal.events().iter().map(|e| e.event.clone()).collect();
    assert_eq!(events, reference.events, "the bridged session's events differ from tandem run's");
    let one = Journal::open(&dir.join("tandem-run.mcap")).expect("reference journal");
    let frames = |j: &Journal| j.frames().iter().map(|f| j.message_bytes(f).to_vec()).collect::<Vec<_>>();
    assert_eq!(frames(&journal), frames(&one), "the bridged session's frames differ from tandem run's");
    assert_eq!(journal.replay().expect("replay").hash_hex(), reference.final_state.hash_hex());
}

#[test]
fn the_gear_train_across_a_shaped_link_gives_the_tandem_run_journal() {
    let dir = test_dir("bridge-shaped");
    let mut s = start(1, dir.path(), 5, 1);
    assert_journal_is_tandem_runs(dir.path(), &mut s);
    // the robot host ran every robot process, the xr host only its own
    for (host, ran, not) in [(&s.robot, &["hierarchy", "hull", "planner", "sim", "bridge"][..], "xr"), (&s.xr, &["xr", "bridge"][..], "hierarchy")] {
        let text = host.text();
        for p in ran {
            assert!(text.contains(&format!("tandem up: {p} started")), "{}: {p} did not start:\n{text}", host.name);
        }
        assert!(!text.contains(&format!("tandem up: {not} started")), "{}: {not} ran there:\n{text}", host.name);
    }
}

#[test]
fn a_link_cut_for_three_seconds_mid_session_loses_no_acknowledged_edit() {
    let dir = test_dir("bridge-cut");
    let mut s = start(2, dir.path(), 5, 1);
    // mid-session: the hierarchy has published the state after its second edit
    wait_for_edit(&s, 2);
    s.proxy.send("cut 3000");
    s.proxy.wait_for("down");
    assert!(!s.xr.text().contains("xr exited"), "the session ended before the cut; it must be cut mid-session");
    s.xr.wait_for_match("the xr bridge saying the link is down", |l| l.starts_with("[bridge]") && l.contains("the link to the robot host is down"));
    // tandem-xr is told (bridge/link) and says that it shows the last state, marked
    s.xr.seen_or_wait_for("tandem-xr saying the link is down", |l| {
        l.starts_with("[xr]") && l.contains("the link to the robot host is down: the headset shows the last state")
    });
    s.proxy.wait_for("restored");
    s.xr.wait_for("the robot host's bridge is connected");
    s.xr.seen_or_wait_for("tandem-xr saying the link is up", |l| l.starts_with("[xr]") && l.contains("the link to the robot host is up"));
    assert_journal_is_tandem_runs(dir.path(), &mut s);
    let journal = Journal::open(&dir.path().join("robot/journal.mcap")).expect("journal");
    assert!(journal.events().len() > 3, "a session with edits after the cut");
}

/// The pid of `process` as `tandem up` last said it started it.
fn pid_of(host: &Proc, process: &str) -> String {
    let text = host.text();
    let line = text.lines().rev().find(|l| l.starts_with(&format!("tandem up: {process} ")) && l.contains("started (pid")).map(str::to_string);
    let line = line.unwrap_or_else(|| panic!("{}: {process} was not started:\n{text}", host.name));
    let pid = line.split("(pid ").nth(1).and_then(|r| r.split([')', ',']).next()).expect("a pid");
    pid.to_string()
}

/// Waits until the hierarchy has published the state after edit `seq` (or a later one).
fn wait_for_edit(s: &Session, seq: u64) {
    let after = s.robot.try_wait_for_match(support::TIMEOUT, |l| {
        l.starts_with("[hierarchy]")
            && l.contains("state published")
            && l.split_whitespace().any(|w| w.strip_prefix("seq=").and_then(|v| v.parse::<u64>().ok()).is_some_and(|v| v >= seq))
    });
    assert!(after.is_some(), "no state after edit {seq} in time; logs:\n{}", s.logs());
}

#[test]
fn either_hosts_processes_killed_mid_session_are_restarted_and_lose_no_acknowledged_edit() {
    let dir = test_dir("bridge-restart");
    let mut s = start(4, dir.path(), 0, 0);
    // the robot host's bridge, then the xr host's, then the robot host's hierarchy (the journal)
    for (seq, host, process) in [(2, "robot", "bridge"), (4, "xr", "bridge"), (6, "robot", "hierarchy")] {
        wait_for_edit(&s, seq);
        let h = if host == "robot" { &s.robot } else { &s.xr };
        assert!(!s.xr.text().contains("xr exited"), "the session ended before the {host} host's {process} was killed");
        let pid = pid_of(h, process);
        let killed = std::process::Command::new("kill").args(["-KILL", &pid]).status().expect("kill");
        assert!(killed.success(), "kill -KILL {pid}");
        h.wait_for(&format!("{process} exited (signal SIGKILL)"));
        h.wait_for(&format!("{process} restarted"));
    }
    assert_journal_is_tandem_runs(dir.path(), &mut s);
}
