//! Two "hosts", each its own network and mount namespace (its own /dev/shm and /tmp, so that
//! nothing crosses but the network), joined by a veth pair. The robot host runs the hierarchy,
//! its bridge (listening on its loopback only) and a Toxiproxy-style proxy (noxious, in
//! tandem-link-proxy) in front of it on the veth address, shaping the link to 5 ms ± 1 ms each
//! way; the xr host runs tandem-xr and its bridge. The gear-train script played on the xr side
//! must give the journal `tandem run` gives (the same events, frames and final hash), also when
//! the link is cut for 3 s mid-session.

use std::path::Path;

use tandem_journal::Journal;

mod support;
use support::{bin_dir, build_process_bins, dev_certs, test_dir, Proc, TwoHosts};

const PORT_BRIDGE: u16 = 7447;
const PORT_PROXY: u16 = 7448;

struct Session {
    _hosts: TwoHosts,
    hierarchy: Proc,
    robot_bridge: Proc,
    proxy: Proc,
    xr_bridge: Proc,
    xr: Proc,
}

fn bridge(host: &support::Host, role: &str, endpoint: (&str, String), certs: &Path, prefix: &str) -> Proc {
    let mut cmd = support::bridge_command(host, &bin_dir().join("tandem-bridge"), role, endpoint, certs, prefix);
    cmd.env("RUST_LOG", "info,tandem_bridge=debug");
    Proc::spawn(&format!("{role} bridge"), cmd)
}

/// Starts both hosts' processes; xr starts once its bridge sees the robot's.
fn start(n: u8, dir: &Path, latency_ms: u64, jitter_ms: u64) -> Session {
    build_process_bins();
    let hosts = TwoHosts::new(n);
    let prefix = format!("tandem-bridge-test-{}-{n}", std::process::id());
    let certs = dev_certs(&dir.join("certs"), &[&hosts.robot.address]);
    let journal = dir.join("journal.mcap");

    let mut cmd = hosts.robot.command(&bin_dir().join("tandem-hierarchy"));
    cmd.args(["--prefix", &prefix, "--journal"]).arg(&journal).env("RUST_LOG", "info,tandem_hierarchy=debug");
    let hierarchy = Proc::spawn("hierarchy", cmd);
    hierarchy.wait_for("waiting for a session");
    let robot_bridge = bridge(&hosts.robot, "robot", ("--listen", format!("tls/127.0.0.1:{PORT_BRIDGE}")), &certs, &prefix);
    robot_bridge.wait_for("bridge ready");
    let mut cmd = hosts.robot.command(&bin_dir().join("tandem-link-proxy"));
    cmd.args(["--listen", &format!("{}:{PORT_PROXY}", hosts.robot.address), "--upstream", &format!("127.0.0.1:{PORT_BRIDGE}")])
        .args(["--latency-ms", &latency_ms.to_string(), "--jitter-ms", &jitter_ms.to_string()]);
    let proxy = Proc::spawn("proxy", cmd);
    proxy.wait_for("ready");
    let xr_bridge = bridge(&hosts.xr, "xr", ("--connect", format!("tls/{}:{PORT_PROXY}", hosts.robot.address)), &certs, &prefix);
    xr_bridge.wait_for("the robot host's bridge is connected");

    let script = support::root().join("tests/scripts/gear-train.script");
    let mut cmd = hosts.xr.command(&bin_dir().join("tandem-xr"));
    cmd.args(["--prefix", &prefix, "--script"]).arg(&script);
    let xr = Proc::spawn("xr", cmd);
    Session { _hosts: hosts, hierarchy, robot_bridge, proxy, xr_bridge, xr }
}

impl Session {
    fn logs(&self) -> String {
        [&self.hierarchy, &self.robot_bridge, &self.proxy, &self.xr_bridge, &self.xr]
            .iter()
            .map(|p| format!("--- {}:\n{}", p.name, p.text()))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

/// The journal must be `tandem run`'s for the script: the same events, frames and final hash.
fn assert_journal_is_tandem_runs(dir: &Path, s: &mut Session) {
    let status = s.xr.wait_exit();
    assert!(status.success(), "xr failed ({status}); log:\n{}\nhierarchy:\n{}", s.xr.text(), s.hierarchy.text());
    s.hierarchy.stop();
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
    // what crossed: xr's frames one way, the acknowledgements the other
    assert!(s.robot_bridge.stop().is_some_and(|st| st.success()), "robot bridge:\n{}", s.robot_bridge.text());
    assert!(s.xr_bridge.stop().is_some_and(|st| st.success()), "xr bridge:\n{}", s.xr_bridge.text());
    drop(s.proxy);
}

#[test]
fn a_link_cut_for_three_seconds_mid_session_loses_no_acknowledged_edit() {
    let dir = test_dir("bridge-cut");
    let mut s = start(2, dir.path(), 5, 1);
    // mid-session: the hierarchy has published the state after its second edit
    let mid = s.hierarchy.try_wait_for_match(support::TIMEOUT, |l| {
        l.contains("state published") && l.split_whitespace().any(|w| w.strip_prefix("seq=").and_then(|v| v.parse::<u64>().ok()).is_some_and(|v| v >= 2))
    });
    assert!(mid.is_some(), "no state after two edits in time; logs:\n{}", s.logs());
    s.proxy.send("cut 3000");
    s.proxy.wait_for("down");
    assert!(s.xr.running(), "the session ended before the cut; it must be cut mid-session");
    s.xr_bridge.wait_for("the link to the robot host is down");
    s.proxy.wait_for("restored");
    s.xr_bridge.wait_for("the robot host's bridge is connected");
    assert_journal_is_tandem_runs(dir.path(), &mut s);
    let journal = Journal::open(&dir.path().join("journal.mcap")).expect("journal");
    assert!(journal.events().len() > 3, "a session with edits after the cut");
}
