//! Every benchmark's `--smoke` run: tiny sizes, seconds, and every check the benchmark makes on
//! itself (GPU = CPU hulls, two threads = one, bare Qhull's vertex set and volume = ours, the
//! Python `mcap` peer's events = ours, ours within 1 % of Drake and equal to the CP-SAT optimum,
//! the socket peers' answers…): a benchmark whose run fails fails here. No duration is asserted.

use std::process::Command;

fn smoke(exe: &str) -> String {
    let out = Command::new(exe).arg("--smoke").output().unwrap_or_else(|e| panic!("{exe}: {e}"));
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{exe} --smoke failed ({}):\n{text}", out.status);
    text
}

#[test]
fn bench_hull_smoke() {
    let out = smoke(env!("CARGO_BIN_EXE_bench-hull"));
    assert!(out.contains("bare qhull"), "{out}");
}

#[test]
fn bench_journal_smoke() {
    let out = smoke(env!("CARGO_BIN_EXE_bench-journal"));
    assert!(out.contains("python mcap read + json.loads"), "{out}");
}

#[test]
fn bench_ipc_smoke() {
    // the real tandem-hierarchy and tandem-hull processes, next to bench-ipc
    tandem_tests::bins::build_bins();
    let out = smoke(env!("CARGO_BIN_EXE_bench-ipc"));
    assert!(out.contains("socket + JSON, poll"), "{out}");
}

/// `bench-ipc --state-codec`: every state of the gear-train journal comes back from both
/// codecs (the run checks it) and the table has both rows.
#[test]
fn bench_ipc_state_codec_smoke() {
    let out = Command::new(env!("CARGO_BIN_EXE_bench-ipc")).args(["--state-codec", "--runs", "1"]).output().expect("bench-ipc runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("| JSON (serde_json) |") && text.contains("| StateItem slice |") && text.contains("15 states"), "{text}");
}

#[test]
fn bench_placement_smoke() {
    let out = smoke(env!("CARGO_BIN_EXE_bench-placement"));
    assert!(out.contains("numpy evaluators with analytic gradients"), "{out}");
}

#[test]
fn bench_planner_smoke() {
    smoke(env!("CARGO_BIN_EXE_bench-planner"));
}

#[test]
fn bench_sim_smoke() {
    smoke(env!("CARGO_BIN_EXE_bench-sim"));
}

#[test]
fn bench_grammar_smoke() {
    smoke(env!("CARGO_BIN_EXE_bench-grammar"));
}

#[test]
fn bench_xr_render_smoke() {
    smoke(env!("CARGO_BIN_EXE_bench-xr-render"));
}

#[test]
fn every_bench_answers_help_with_its_options() {
    let benches = [
        env!("CARGO_BIN_EXE_bench-hull"),
        env!("CARGO_BIN_EXE_bench-journal"),
        env!("CARGO_BIN_EXE_bench-ipc"),
        env!("CARGO_BIN_EXE_bench-placement"),
        env!("CARGO_BIN_EXE_bench-planner"),
        env!("CARGO_BIN_EXE_bench-sim"),
        env!("CARGO_BIN_EXE_bench-grammar"),
        env!("CARGO_BIN_EXE_bench-xr-render"),
    ];
    for exe in benches {
        let out = Command::new(exe).arg("--help").output().unwrap_or_else(|e| panic!("{exe}: {e}"));
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{exe} --help failed ({}):\n{text}{}", out.status, String::from_utf8_lossy(&out.stderr));
        assert!(text.contains("--smoke"), "{exe} --help does not list --smoke:\n{text}");
        // a wrong option is an error that says so
        let bad = Command::new(exe).arg("--no-such-option").output().unwrap_or_else(|e| panic!("{exe}: {e}"));
        assert!(!bad.status.success(), "{exe} accepted --no-such-option");
        assert!(String::from_utf8_lossy(&bad.stderr).contains("--no-such-option"), "{exe}: the error does not name the option");
    }
}
