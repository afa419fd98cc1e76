//! End to end over iceoryx2: the real tandem-hierarchy and tandem-xr binaries play a script
//! and write the same journal events (and frames) as `run_script` in one process.

use std::path::Path;
use std::process::{Command, Stdio};

use tandem_journal::fault::{Fault, FAULT_ENV};
use tandem_journal::Journal;
use tandem_tests::guard::assert_test_fails;
use tandem_tests::rrd_stats::{check_rerun_cli, rerun, section};

mod support;
use support::{bin_dir, build_bins, lines, script, wait_exit, TIMEOUT};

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

/// Runs `tandem up --script` on the bundled script `name` (with `extra` arguments) until
/// tandem-xr exits with status 0, then stops the supervisor with SIGINT, which must exit 0.
fn up_script_until_xr_exits(prefix: &str, session: &Path, name: &str, extra: &[&str]) {
    let mut up = Command::new(bin_dir().join("tandem"))
        .args(["up", "--prefix", prefix, "--journal-dir"])
        .arg(session)
        .arg("--script")
        .arg(script(name))
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("tandem up");
    let up_lines = lines(&mut up);
    let mut log = Vec::new();
    loop {
        let line = up_lines.recv_timeout(TIMEOUT).unwrap_or_else(|_| panic!("tandem up ({name}) said nothing for a long time:\n{}", log.join("\n")));
        log.push(line.clone());
        if line.contains("xr exited") {
            assert!(line.contains("status 0"), "{name}:\n{}", log.join("\n"));
            break;
        }
    }
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(up.id() as i32), nix::sys::signal::Signal::SIGINT).expect("stop tandem up");
    let status = wait_exit(up);
    assert!(status.success(), "tandem up ({name}): {status}\n{}", log.join("\n"));
}

/// One journal-writing path (issue 20): every bundled script's journal from `tandem up` (the
/// hierarchy writing what tandem-xr sends, under the supervisor) is the one `tandem run` writes
/// in one process, byte for byte: the same metadata, events, frames and record order.
#[test]
fn every_bundled_script_journal_from_tandem_up_equals_tandem_run_byte_for_byte() {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let scripts_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts");
    let mut names: Vec<String> = std::fs::read_dir(&scripts_dir)
        .expect("tests/scripts")
        .filter_map(|e| e.ok()?.file_name().to_str()?.strip_suffix(".script").map(str::to_owned))
        .collect();
    names.sort();
    assert!(names.len() >= 7, "the bundled scripts are missing: {names:?}");
    for name in &names {
        let one = dir.path().join(format!("{name}-run"));
        let run = Command::new(bin_dir().join("tandem"))
            .args(["run", "--script"])
            .arg(script(name))
            .arg("--out")
            .arg(&one)
            .output()
            .expect("tandem run");
        assert!(run.status.success(), "tandem run {name}: {}", String::from_utf8_lossy(&run.stderr));
        let session = dir.path().join(format!("{name}-up"));
        let prefix = format!("tandem-test-bytes-{}-{name}", std::process::id());
        up_script_until_xr_exits(&prefix, &session, name, &[]);
        let a = std::fs::read(one.join("journal.mcap")).expect("tandem run's journal");
        let b = std::fs::read(session.join("journal.mcap")).expect("tandem up's journal");
        if a != b {
            let at = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
            panic!(
                "{name}: tandem up's journal ({} bytes) differs from tandem run's ({} bytes) from byte {at}; \
                 records from there: up {:?} / run {:?}",
                b.len(),
                a.len(),
                String::from_utf8_lossy(&b[at.saturating_sub(16)..(at + 48).min(b.len())]),
                String::from_utf8_lossy(&a[at.saturating_sub(16)..(at + 48).min(a.len())]),
            );
        }
    }
}

/// `tandem demo`: the bundled script through every process (hierarchy, hull, planner, sim, xr
/// under the supervisor) gives the one-process journal, hull sets, a plan, and a simulated
/// execution that puts every gear-train object on target (exit 0).
#[test]
fn the_demo_runs_every_process_and_reports() {
    check_rerun_cli();
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let prefix = format!("tandem-test-demo-{}", std::process::id());
    let out = Command::new(bin_dir().join("tandem"))
        .args(["demo", "--prefix", &prefix, "--out"])
        .arg(dir.path())
        .output()
        .expect("tandem demo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: Option<serde_json::Value> = std::fs::read(dir.path().join("report.json")).ok().and_then(|b| serde_json::from_slice(&b).ok());
    // 0 only: planned, executed, and every object on target (3 would be a failed plan or execution, docs/cli.md)
    assert_eq!(out.status.code(), Some(0), "tandem demo: {}\n{stdout}\n{}\nreport: {report:?}", out.status, String::from_utf8_lossy(&out.stderr));
    let report = report.expect("report.json is written and is JSON");
    assert_eq!(report["journal"]["same_as_one_process_run"], true);
    let rrd = dir.path().join("recording.rrd");
    let size = std::fs::metadata(&rrd).expect("recording.rrd").len();
    assert!(size > 0, "empty recording.rrd\n{stdout}");
    assert_eq!(report["recording"]["viz_exit"], "status 0", "tandem-viz did not stop cleanly: {report}");
    // every journal event is in the live recording, although the scripted source runs far
    // faster than 90 Hz (events have their own deep topic; frames may be skipped)
    let status = &report["recording"]["status"];
    assert_eq!(status["closed"], true, "tandem-viz's final status (after its flush) did not arrive: {report}");
    assert_eq!(status["events_logged"], report["journal"]["events"], "the recording misses events: {report}");
    assert_eq!(status["events_missed"], 0, "{report}");
    assert_eq!(status["flush_failed"], false, "{report}");
    assert!(report["hulls"]["sets_received"].as_u64().unwrap_or(0) > 0, "{report}");
    assert_eq!(report["plan"]["ok"], true, "the gear train was not planned: {report}");
    assert!(report["plan"]["segments"].as_array().is_some_and(|s| !s.is_empty()), "{report}");
    assert_eq!(report["sim"]["success"], true, "the simulated execution did not put every object on target: {report}");
    // the plan was made for the simulator's settled targets, and the report lists them
    let settle = report["sim"]["settle"].as_array().expect("sim.settle");
    assert_eq!(settle.len(), 5, "one settling entry per gear-train object: {report}");
    assert!(settle.iter().all(|e| e["displacement_mm"].as_f64().is_some_and(f64::is_finite)), "{report}");
    // the simulator's states have a deep queue: the recording has every one of them
    assert_eq!(status["sim_states_missed"], 0, "{report}");
    assert_eq!(status["sim_states_logged"], report["sim_states_received"], "{report}");
    check_recording(&rrd, true, Writer::Viz);
    let script = tandem_xr::script::Script::try_load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/gear-train.script")).expect("script");
    let reference = tandem_xr::session::run_script(&script, &dir.path().join("single.mcap")).expect("run_script");
    let j = Journal::open(&dir.path().join("journal.mcap")).expect("complete journal");
    let events: Vec<_> = j.events().iter().map(|e| e.event.clone()).collect();
    assert_eq!(events, reference.events);
}

/// `tandem demo --scene NAME` into a fresh folder: it must exit 0 and write its report; the
/// report and the demo's stdout.
fn demo_scene(name: &str) -> (serde_json::Value, String) {
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let prefix = format!("tandem-test-demo-{name}-{}", std::process::id());
    let out = Command::new(bin_dir().join("tandem"))
        .args(["demo", "--scene", name, "--prefix", &prefix, "--out"])
        .arg(dir.path())
        .output()
        .expect("tandem demo");
    let report: Option<serde_json::Value> = std::fs::read(dir.path().join("report.json")).ok().and_then(|b| serde_json::from_slice(&b).ok());
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "tandem demo --scene {name}: {}\n{stdout}\n{}\nreport: {report:?}", out.status, String::from_utf8_lossy(&out.stderr));
    (report.expect("report.json is written and is JSON"), stdout)
}

/// `tandem demo --scene fixture`: the fixture's bundled script (three levels of nesting) through
/// every process, planned and executed in MuJoCo with every object on target (exit 0).
#[test]
fn the_demo_runs_the_fixture_scene_through_every_process() {
    let (report, stdout) = demo_scene("fixture");
    assert_eq!(report["journal"]["same_as_one_process_run"], true, "{report}");
    // The shafts and gears are moved; the plate and the cover, absolute and already where they
    // belong (their settled start is their settled target), are left in place; all six are on
    // target in MuJoCo.
    let mut moved: Vec<&str> = report["plan"]["order"].as_array().map(|a| a.iter().filter_map(|v| v.as_str()).collect()).unwrap_or_default();
    moved.sort_unstable();
    assert_eq!(moved, ["gear_1", "gear_2", "shaft_1", "shaft_2"], "the fixture's moving parts: {report}");
    assert_eq!(report["sim"]["objects"].as_array().map(Vec::len), Some(6), "the fixture's six objects: {report}");
    assert_eq!(report["sim"]["success"], true, "{report}");
    assert!(stdout.contains("script fixture on scene fixture"), "{stdout}");
    // an unknown scene is a usage error that lists the bundled ones
    let bad = Command::new(bin_dir().join("tandem")).args(["demo", "--scene", "kitchen"]).output().expect("tandem demo");
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("gear-train") && err.contains("plates-and-screw"), "{err}");
}

/// `tandem demo --scene plates-and-screw`: its bundled script through every process, planned and
/// executed in MuJoCo with every object on target (exit 0), the screw counted as round about its
/// shaft and planned where its hull rests (issue 22).
#[test]
fn the_demo_runs_the_plates_and_screw_scene_through_every_process() {
    let (report, stdout) = demo_scene("plates-and-screw");
    assert_eq!(report["journal"]["same_as_one_process_run"], true, "{report}");
    assert_eq!(report["plan"]["order"].as_array().map(Vec::len), Some(3), "two plates and a screw: {report}");
    assert_eq!(report["sim"]["success"], true, "{report}");
    assert_eq!(report["sim"]["unintended_contacts"], 0, "{report}");
    assert_eq!(report["sim"]["grasp_mode"], "weld", "{report}");
    let objects = report["sim"]["objects"].as_array().expect("sim.objects");
    assert!(objects.iter().all(|e| e["position_error_mm"].as_f64().is_some_and(|v| v <= 5.0) && e["angle_error_deg"].as_f64().is_some_and(|v| v <= 5.0)), "{report}");
    assert!(stdout.contains("script plates-and-screw on scene plates-and-screw"), "{stdout}");
}

/// Fault switch `planner-fails` (the planner process's `try_plan` errs): the demo test fails.
#[test]
fn the_demo_test_fails_when_the_planner_fails() {
    let name = Fault::PlannerFails.name();
    let text = assert_test_fails("the_demo_runs_every_process_and_reports", &[(FAULT_ENV, name)], "tandem demo: exit status: 3");
    assert!(text.contains(name), "the demo's report does not name the injected fault:\n{text}");
}

/// `tandem up --rerun connect URL`: tandem-viz streams the session to a running Rerun server
/// (the real `rerun` CLI, saving what it receives to a file), and what arrived holds the
/// session's entities, as `--rerun save` does.
#[test]
fn tandem_up_streams_the_session_to_a_rerun_server() {
    check_rerun_cli();
    build_bins();
    let dir = tempfile::tempdir().expect("tempdir");
    let port = std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).expect("a free port").port();
    let received = dir.path().join("received.rrd");
    let mut server = Command::new("rerun")
        .args(["--port", &port.to_string(), "--save"])
        .arg(&received)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the rerun server");
    // its log (stderr) says when it listens; the reader thread keeps draining it to the end
    let server_log = {
        let err = server.stderr.take().expect("piped stderr");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        rx
    };
    let mut said = Vec::new();
    loop {
        let line = server_log.recv_timeout(TIMEOUT).unwrap_or_else(|_| panic!("the rerun server did not listen:\n{}", said.join("\n")));
        said.push(line.clone());
        if line.contains("Listening for gRPC connections") {
            break;
        }
    }
    let prefix = format!("tandem-test-connect-{}", std::process::id());
    let journal_dir = dir.path().join("session");
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    // the supervisor stops tandem-viz, which logs what arrived, flushes and closes the stream
    up_script_until_xr_exits(&prefix, &journal_dir, "gear-train", &["--rerun", "connect", &url]);
    let viz_log = std::fs::read_to_string(journal_dir.join("logs/viz.log")).unwrap_or_default();
    assert!(viz_log.contains("recording flushed and closed"), "tandem-viz did not flush its stream:\n{viz_log}");
    // the server writes what it received as it comes, and closes the file on SIGINT
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(server.id() as i32), nix::sys::signal::Signal::SIGINT).expect("stop the rerun server");
    let server_status = wait_exit(server);
    // (the CLI exits with 130 after Ctrl-C, as a shell would report it)
    assert!(matches!(server_status.code(), Some(0 | 130)), "the rerun server: {server_status}\n{}", said.join("\n"));
    check_recording(&received, false, Writer::Server);
}

/// Who wrote an .rrd file.
#[derive(Clone, Copy, PartialEq)]
enum Writer {
    /// tandem-viz (`--save`): it closes the file with its footer.
    Viz,
    /// A Rerun server (`rerun --save`) that received tandem-viz's stream: it writes messages as
    /// they come and leaves the footer out when it is stopped (rerun 0.36.3).
    Server,
}

/// A live recording checked with the real viewer's CLI (`pip install rerun-sdk==0.36.3`,
/// tools/setup.sh; a missing or other version fails the test).
fn check_recording(rrd: &Path, planned: bool, writer: Writer) {
    let rerun = |args: &[&str]| {
        let mut all: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
        all.push(rrd.as_os_str());
        rerun(&all)
    };
    let (verified, text) = rerun(&["rrd", "verify"]);
    // a server's file verifies but for the footer it leaves out
    let footer_only = writer == Writer::Server && text.contains("Missing RRD footer") && text.contains("Verification failed with 1 errors");
    assert!(verified || footer_only, "rerun rrd verify failed:\n{text}");
    let (ok, stats) = rerun(&["rrd", "stats"]);
    assert!(ok, "rerun rrd stats failed:\n{stats}");
    let entities = section(&stats, "Num chunks per entity");
    let timelines = section(&stats, "Num chunks per index");
    // group 2's hull nested in group 1: shown while a controller is inside group 1, hidden otherwise
    assert!(
        entities.iter().any(|e| e == "/world/groups/1/2/hull" || e == "/world/hidden/groups/1/2/hull"),
        "the demo's recording lacks the nested hull:\n{stats}"
    );
    let mut want = vec!["/world/table", "/world/groups/1/hull", "/world/groups/2/hull", "/world/groups/1/2/gear_b", "/world/robot/link_6", "/world/controllers/right/ray", "/events"];
    let mut want_timelines = vec!["seq"];
    if planned {
        want.extend(["/world/plan/order", "/world/sim/objects/gear_a", "/events/sim"]);
        want_timelines.push("sim_time");
    }
    for path in want {
        assert!(entities.iter().any(|e| e == path), "the demo's recording lacks {path}:\n{stats}");
    }
    if planned {
        assert!(entities.iter().any(|e| e.starts_with("/world/plan/paths/")), "no plan path in the recording:\n{stats}");
    }
    for t in want_timelines {
        assert!(timelines.iter().any(|x| x == t), "the demo's recording lacks the timeline {t}:\n{stats}");
    }
}
