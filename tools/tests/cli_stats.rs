//! `tandem stats` over journals recorded here from the bundled scripts under two condition
//! labels: the figures are checked against values counted by hand from the scripts
//! (tests/scripts/*.script and the rules of docs/interaction.md); the study labels reach the
//! journal (and only when given); `--csv` and `--plot` give a row per session and PNGs.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// One frame at 90 Hz: an action takes effect at the first frame at or after its time.
const FRAME_S: f64 = 1.0 / 90.0;

fn tandem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run_ok(c: &mut Command) -> String {
    let out = c.output().expect("tandem runs");
    assert!(
        out.status.success(),
        "{c:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

/// Records a bundled script into DIR/<name>/journal.mcap with the given labels.
fn record(dir: &Path, name: &str, script: &str, labels: &[(&str, &str)]) -> PathBuf {
    let out = dir.join(name);
    let mut c = tandem();
    c.arg("run")
        .arg("--script")
        .arg(
            repo()
                .join("tests/scripts")
                .join(format!("{script}.script")),
        )
        .arg("--out")
        .arg(&out);
    for (flag, v) in labels {
        c.arg(format!("--{flag}")).arg(v);
    }
    run_ok(&mut c);
    out.join("journal.mcap")
}

fn near(v: &Value, want: f64, tol: f64, what: &str) {
    let got = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got}, counted by hand {want}"
    );
}

/// A time counted by hand from a script: the action's time, reached at the first frame at or
/// after it.
fn at(v: &Value, want_s: f64, what: &str) {
    let got = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(
        got >= want_s - 1e-9 && got < want_s + FRAME_S,
        "{what}: {got} s, counted by hand {want_s} s"
    );
}

/// Every edit kind's count, the others zero.
fn kinds(v: &Value, want: &[(&str, u64)]) {
    for (k, n) in v["edits_by_kind"].as_object().expect("edits_by_kind") {
        let w = want
            .iter()
            .find(|(w, _)| w == k)
            .map(|(_, n)| *n)
            .unwrap_or(0);
        assert_eq!(n.as_u64(), Some(w), "{} {k}", v["session"]);
    }
}

fn reasons(v: &Value, want: &[(&str, u64)]) {
    for (k, n) in v["refusals_by_reason"]
        .as_object()
        .expect("refusals_by_reason")
    {
        let w = want
            .iter()
            .find(|(w, _)| w == k)
            .map(|(_, n)| *n)
            .unwrap_or(0);
        assert_eq!(n.as_u64(), Some(w), "{} refusals {k}", v["session"]);
    }
}

#[test]
fn stats_match_the_scripts_counted_by_hand_under_two_conditions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let rel = |p: &'static str| {
        [
            ("participant", p),
            ("condition", "relative-first"),
            ("task", "study-1"),
        ]
    };
    let abs = |p: &'static str| {
        [
            ("participant", p),
            ("condition", "absolute-first"),
            ("task", "study-1"),
        ]
    };
    let journals = [
        record(d, "p01-gear-train", "gear-train", &rel("P01")),
        record(d, "p02-plates", "plates-and-screw", &rel("P02")),
        record(d, "p03-fixture", "fixture", &abs("P03")),
        record(d, "p04-gear-train", "gear-train", &abs("P04")),
    ];
    let log = run_ok(tandem().arg("journal").arg("log").arg(&journals[0]));
    assert!(
        log.contains("# study: participant P01, condition relative-first, task study-1"),
        "{log}"
    );

    let v: Value =
        serde_json::from_str(&run_ok(tandem().arg("stats").arg("--json").args(&journals)))
            .expect("json");
    let s = v["sessions"].as_array().expect("sessions");
    assert_eq!(s.len(), 4);

    // gear-train.script (figure-1), counted by hand. Edits: group 1 at the second trigger
    // (0.80 s), group 2 (1.90), gear_c added (2.50), group 2 absolute (press A, 4.20), group 2
    // nested into group 1 (5.30), group 2 moved (released 7.40), undo (8.20), redo (8.60),
    // gear_a moved (released 9.60), export (menu from 10.00 held 1 s: 11.00).
    // Refused: gear_c and gear_a both grouped (3.40), the move after export (12.20), the second
    // export (12.50 + 1 s).
    for g in [&s[0], &s[3]] {
        assert_eq!(g["session"], "figure-1");
        assert_eq!(g["events"], 10);
        kinds(
            g,
            &[
                ("create_group", 2),
                ("add_object", 1),
                ("set_mode", 1),
                ("nest", 1),
                ("set_group_pose", 1),
                ("undo", 1),
                ("redo", 1),
                ("set_object_pose", 1),
                ("export", 1),
            ],
        );
        assert_eq!((g["undo"].as_u64(), g["redo"].as_u64()), (Some(1), Some(1)));
        at(&g["time_to_export_s"], 11.0, "gear-train time to export");
        at(&g["first_edit_s"], 0.8, "gear-train first edit");
        assert_eq!(g["refusals"], 3);
        reasons(g, &[("already_grouped", 1), ("exported", 2)]);
        let r = g["refusal_list"].as_array().expect("refusal list");
        at(&r[0]["time_s"], 3.4, "first refusal");
        assert_eq!(r[0]["rule"], "PairObjects");
        at(&r[1]["time_s"], 12.2, "refused move");
        assert_eq!(r[1]["rule"], "Move");
        at(&r[2]["time_s"], 13.5, "refused export");
        assert_eq!(
            (r[2]["rule"].as_str(), r[2]["hand"].as_str()),
            (Some("Export"), Some("left"))
        );
        let m = &g["modes"];
        assert_eq!(
            (
                m["created_relative"].as_u64(),
                m["toggles_to_absolute"].as_u64(),
                m["toggles_to_relative"].as_u64()
            ),
            (Some(2), Some(1), Some(0))
        );
        assert_eq!(
            (m["final_relative"].as_u64(), m["final_absolute"].as_u64()),
            (Some(1), Some(1))
        );
        assert_eq!(g["groups_created"], 2);
        assert_eq!(g["nesting_levels"], 2);
        // group 1: made 0.80, nested into 5.30, gear_a moved 9.60; group 2: made 1.90, last
        // changed by the redo at 8.60 (gear_c, mode, nest, move, undo, redo)
        let gr = g["groups"].as_array().expect("groups");
        at(&gr[0]["created_s"], 0.8, "group 1 made");
        at(&gr[0]["last_edit_s"], 9.6, "group 1 last edit");
        assert_eq!(gr[0]["edits"], 3);
        at(&gr[1]["created_s"], 1.9, "group 2 made");
        at(&gr[1]["last_edit_s"], 8.6, "group 2 last edit");
        assert_eq!(gr[1]["edits"], 7);
        // 13 commands issued: the left hand completed undo, redo and both exports; the right
        // the other 9. Two-handed (rules 1-6): both pairs, the refused pair, gear_c, the nest.
        let h = &g["hands"];
        assert_eq!(
            (h["commands_left"].as_u64(), h["commands_right"].as_u64()),
            (Some(4), Some(9))
        );
        assert_eq!(
            (
                h["commands_bimanual"].as_u64(),
                h["commands_one_hand"].as_u64()
            ),
            (Some(5), Some(8))
        );
        // the left hand never moves; the right: to [0.40,-0.30,0.02], by 4 cm, back to
        // [0.50,-0.60,0.20], by 1 cm, by 2 cm
        near(&h["travel_left_m"], 0.0, 1e-9, "left travel");
        let right = 0.1324f64.sqrt() + 0.04 + 0.158f64.sqrt() + 0.01 + 0.02;
        near(&h["travel_right_m"], right, 1e-6, "right travel");
        // pauses between edits: 0.8 1.1 0.6 1.7 1.1 2.1 0.8 0.4 1.0 1.4 (s)
        let i = &g["idle"];
        assert_eq!(i["gaps"], 1);
        near(&i["total_s"], 2.1, 1e-9, "idle total");
        near(&i["median_s"], 1.05, 1e-9, "median pause");
    }
    // plates-and-screw.script: group 1 (0.80), the screw moved (2.40), added to group 1 (3.50),
    // group 1 deleted (press Y 5.50), group 2 {screw} (6.40), undo (7.00), redo (7.40), group 3
    // (8.10), export (8.80 + 1 s); refused: plate_a and the screw both grouped (4.60)
    let p = &s[1];
    assert_eq!(p["events"], 9);
    kinds(
        p,
        &[
            ("create_group", 3),
            ("set_object_pose", 1),
            ("add_object", 1),
            ("delete_group", 1),
            ("undo", 1),
            ("redo", 1),
            ("export", 1),
        ],
    );
    at(&p["time_to_export_s"], 9.8, "plates time to export");
    reasons(p, &[("already_grouped", 1)]);
    assert_eq!(
        (p["groups_created"].as_u64(), p["nesting_levels"].as_u64()),
        (Some(3), Some(1))
    );
    assert_eq!(
        (
            p["modes"]["final_relative"].as_u64(),
            p["modes"]["final_absolute"].as_u64()
        ),
        (Some(2), Some(0))
    );
    // fixture.script: groups 1, 2 (pairs), 3 (wrap), 4 (pair), 3 into 4, 4 absolute, the cycle
    // refused (6.90), group 3 deleted, undo, redo, undo, export (10.00 + 1 s)
    let f = &s[2];
    assert_eq!(f["events"], 11);
    kinds(
        f,
        &[
            ("create_group", 3),
            ("wrap", 1),
            ("nest", 1),
            ("set_mode", 1),
            ("delete_group", 1),
            ("undo", 2),
            ("redo", 1),
            ("export", 1),
        ],
    );
    at(&f["time_to_export_s"], 11.0, "fixture time to export");
    reasons(f, &[("cycle", 1)]);
    at(&f["refusal_list"][0]["time_s"], 6.9, "the cycle");
    assert_eq!(
        (f["groups_created"].as_u64(), f["nesting_levels"].as_u64()),
        (Some(4), Some(3))
    );
    assert_eq!(
        (
            f["modes"]["final_relative"].as_u64(),
            f["modes"]["final_absolute"].as_u64()
        ),
        (Some(3), Some(1))
    );
    assert_eq!(f["study"]["participant"], "P03");

    // by condition (sorted): absolute-first = fixture + gear-train, relative-first = gear-train + plates
    let c = v["conditions"].as_array().expect("conditions");
    assert_eq!(c.len(), 2);
    assert_eq!(
        (c[0]["condition"].as_str(), c[0]["sessions"].as_u64()),
        (Some("absolute-first"), Some(2))
    );
    assert_eq!(c[1]["condition"], "relative-first");
    let mean = |i: usize, k: &str| c[i]["measures"][k]["mean"].clone();
    near(&mean(0, "events"), 10.5, 1e-9, "absolute-first events");
    near(&mean(1, "events"), 9.5, 1e-9, "relative-first events");
    near(&mean(0, "undo"), 1.5, 1e-9, "absolute-first undo");
    near(&mean(1, "refusals"), 2.0, 1e-9, "relative-first refusals");
    near(
        &mean(0, "time_to_export_s"),
        11.0,
        FRAME_S,
        "absolute-first time to export",
    );
    near(
        &mean(1, "time_to_export_s"),
        10.4,
        FRAME_S,
        "relative-first time to export",
    );
    near(
        &c[1]["measures"]["refusals"]["sd"],
        2f64.sqrt(),
        1e-9,
        "relative-first refusals sd (3 and 1)",
    );
    assert_eq!(c[0]["measures"]["nesting_levels"]["max"], 3.0);

    // CSV: a header and one row per session, labels first
    let csv = run_ok(tandem().arg("stats").arg("--csv").args(&journals));
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 5, "{csv}");
    let header: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(
        &header[..6],
        [
            "journal",
            "session",
            "scene",
            "participant",
            "condition",
            "task"
        ]
    );
    let col = header
        .iter()
        .position(|h| *h == "refusals_by_reason.exported")
        .expect("column");
    let row: Vec<&str> = rows[1].split(',').collect();
    assert_eq!((row[3], row[4], row[col]), ("P01", "relative-first", "2"));

    // plots: a timeline per session and the distributions, as real PNGs
    let plots = d.join("plots");
    run_ok(
        tandem()
            .arg("stats")
            .args(&journals)
            .arg("--plot")
            .arg(&plots),
    );
    for name in [
        "timeline-p01-gear-train.png",
        "timeline-p03-fixture.png",
        "by-condition.png",
    ] {
        let bytes = std::fs::read(plots.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = decoder.read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut buf).expect("decodes");
        assert!(
            info.width >= 800 && info.height >= 300,
            "{name}: {}x{}",
            info.width,
            info.height
        );
        let px = &buf[..info.buffer_size()];
        assert!(
            px.chunks(3).any(|p| p != [255, 255, 255]),
            "{name} is blank"
        );
    }
}

#[test]
fn an_unlabelled_run_is_the_golden_journal_byte_for_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let j = record(dir.path(), "plain", "gear-train", &[]);
    let golden = repo().join("tests/journals/script-gear-train.mcap");
    assert!(
        std::fs::read(&j).expect("journal") == std::fs::read(&golden).expect("golden"),
        "tandem run without labels changed the journal"
    );
    let labelled = record(
        dir.path(),
        "labelled",
        "gear-train",
        &[("condition", "relative")],
    );
    let a = tandem_journal::Journal::open(&j).expect("open");
    let b = tandem_journal::Journal::open(&labelled).expect("open");
    assert_eq!(b.study().condition.as_deref(), Some("relative"));
    // the same events: labels change the metadata only
    let ev = |j: &tandem_journal::Journal| {
        j.events()
            .iter()
            .map(|e| e.event.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(ev(&a), ev(&b));
}

#[test]
fn bad_labels_and_journals_without_frames_are_handled() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = tandem()
        .args(["run", "--condition", "two\nlines", "--out"])
        .arg(dir.path().join("x"))
        .arg("--script")
        .arg(repo().join("tests/scripts/gear-train.script"))
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("condition label") && err.contains("control character"),
        "{err}"
    );
    assert!(
        !dir.path().join("x/journal.mcap").exists(),
        "nothing is written for a bad label"
    );
    // a journal without raw frames (recorded through the journal API): refusals are unknown
    let v: Value = serde_json::from_str(&run_ok(
        tandem()
            .args(["stats", "--json"])
            .arg(repo().join("tests/journals/gear-train.mcap")),
    ))
    .expect("json");
    let s = &v["sessions"][0];
    assert!(s["refusals"].is_null() && s["hands"].is_null(), "{s}");
    assert!(s["events"].as_u64().is_some_and(|n| n > 0));
    assert_eq!(v["conditions"][0]["condition"], "(none)");
    let out = tandem()
        .args(["stats", "--idle-gap-s", "0"])
        .arg(repo().join("tests/journals/gear-train.mcap"))
        .output()
        .expect("runs");
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--idle-gap-s"));
}
