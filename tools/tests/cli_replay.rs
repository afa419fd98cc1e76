//! `tandem replay` writes a Rerun recording of the gear-train journal that the real viewer's
//! CLI (`rerun` from `pip install rerun-sdk==0.36.3`, see tools/setup.sh) accepts.

use std::path::{Path, PathBuf};
use std::process::Command;

use tandem_journal::fault::{Fault, FAULT_ENV};
use tandem_tests::guard::assert_test_fails;
use tandem_tests::rrd_stats::{section as stats_section, rerun as rerun_cli};

fn journal(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/journals").join(format!("{name}.mcap"))
}

fn replay(journal: &Path, rrd: &Path, extra: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("replay")
        .arg(journal)
        .arg("--rrd")
        .arg(rrd)
        .args(extra)
        .output()
        .expect("tandem runs");
    assert!(out.status.success(), "tandem replay failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs the pinned `rerun` CLI; it must succeed.
fn rerun(args: &[&std::ffi::OsStr]) -> String {
    let (ok, text) = rerun_cli(args);
    assert!(ok, "rerun {args:?} failed:\n{text}");
    text
}

#[test]
fn the_gear_train_recording_passes_rerun_verify_and_lists_its_entities_and_timelines() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rrd = dir.path().join("gear-train.rrd");
    let summary = replay(&journal("gear-train"), &rrd, &[]);
    // the recorded gears are authored above the table: planned for their settled poses, as in
    // the live pipeline, the execution puts every object on target
    assert!(summary.contains("sim: succeeded: "), "the replayed plan did not execute on target:\n{summary}");
    assert!(summary.contains("14 events"), "{summary}");
    rerun(&["rrd".as_ref(), "verify".as_ref(), rrd.as_os_str()]);
    let stats = rerun(&["rrd".as_ref(), "stats".as_ref(), rrd.as_os_str()]);
    let entities = stats_section(&stats, "Num chunks per entity");
    let timelines = stats_section(&stats, "Num chunks per index");
    for path in [
        "/world/table",
        "/world/objects/shaft_in",
        "/world/groups/1/hull",
        "/world/groups/1/shaft_in",
        "/world/groups/1/gear_a",
        "/world/groups/2/hull",
        "/world/groups/2/gear_c",
        "/world/hidden/groups/1/2/hull",
        "/world/groups/1/2/gear_b",
        "/world/robot/link_0",
        "/world/robot/link_6",
        "/events",
    ] {
        assert!(entities.iter().any(|e| e == path), "rerun rrd stats does not list {path}:\n{stats}");
    }
    for timeline in ["seq", "sim_time"] {
        assert!(timelines.iter().any(|t| t == timeline), "rerun rrd stats does not list the timeline {timeline}:\n{stats}");
    }
    // Deterministic content: no wall-clock timelines.
    assert!(!timelines.iter().any(|t| t == "log_time" || t == "log_tick"), "{timelines:?}");
    // the gear train plans: its order and paths are drawn
    assert!(summary.contains("plan: order"), "the gear train did not plan:\n{summary}");
    assert!(entities.iter().any(|e| e == "/world/plan/order"), "{stats}");
    assert!(entities.iter().any(|e| e.starts_with("/world/plan/paths/")), "{stats}");
}

/// Fault switch `planner-fails`: the replay's plan fails, and the test above fails.
#[test]
fn the_replay_recording_test_fails_when_the_planner_fails() {
    assert_test_fails(
        "the_gear_train_recording_passes_rerun_verify_and_lists_its_entities_and_timelines",
        &[(FAULT_ENV, Fault::PlannerFails.name())],
        "the replayed plan did not execute on target",
    );
}

#[test]
fn replaying_until_a_seq_stops_there_and_frames_give_controllers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rrd = dir.path().join("script.rrd");
    let summary = replay(&journal("script-gear-train"), &rrd, &["--until", "5", "--no-plan"]);
    assert!(summary.contains(": 5 events"), "{summary}");
    rerun(&["rrd".as_ref(), "verify".as_ref(), rrd.as_os_str()]);
    let stats = rerun(&["rrd".as_ref(), "stats".as_ref(), rrd.as_os_str()]);
    let entities = stats_section(&stats, "Num chunks per entity");
    for path in ["/world/controllers/left/ray", "/world/controllers/right/grip", "/world/head", "/world/groups/1/hull"] {
        assert!(entities.iter().any(|e| e == path), "rerun rrd stats does not list {path}:\n{stats}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["replay".as_ref(), journal("script-gear-train").as_os_str(), "--rrd".as_ref(), rrd.as_os_str()])
        .args(["--until", "99"])
        .output()
        .expect("tandem runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("past the last event"));
}
