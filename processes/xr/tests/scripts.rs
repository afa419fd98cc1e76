//! The bundled scripts: golden final-state hashes, byte-identical journals on two runs,
//! frames that replay to the same events, and script errors that name the line.
//! Set TANDEM_BLESS=1 to rewrite tests/journals/script-<scene>.{mcap,hash}.
#![allow(clippy::unwrap_used)]

mod common;

use common::{parse, repo_root, strings, tree};
use tandem_journal::Journal;
use tandem_xr::replay::check_frames;
use tandem_xr::script::Script;
use tandem_xr::session::run_script;

const SCENES: [&str; 3] = ["gear-train", "plates-and-screw", "fixture"];

#[test]
fn each_bundled_script_reaches_its_golden_state_hash_and_replays_from_its_frames() {
    let bless = std::env::var_os("TANDEM_BLESS").is_some();
    let dir = tempfile::tempdir().unwrap();
    for scene in SCENES {
        let script = Script::try_load(&repo_root().join(format!("tests/scripts/{scene}.script"))).unwrap();
        let out = dir.path().join(format!("{scene}.mcap"));
        let report = run_script(&script, &out).unwrap();
        let hash = report.final_state.hash_hex();
        let golden_hash = repo_root().join(format!("tests/journals/script-{scene}.hash"));
        let golden_mcap = repo_root().join(format!("tests/journals/script-{scene}.mcap"));
        if bless {
            std::fs::write(&golden_hash, format!("{hash}\n")).unwrap();
            std::fs::copy(&out, &golden_mcap).unwrap();
        }
        let want = std::fs::read_to_string(&golden_hash).unwrap();
        assert_eq!(hash, want.trim(), "{scene}: final state hash differs from {}", golden_hash.display());
        // the stored journal is the one the script writes now, byte for byte (record order and
        // metadata included: the multi-process journal must equal it too, tests/ipc.rs)
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&golden_mcap).unwrap(),
            "{scene}: the journal run_script writes differs in bytes from {} (TANDEM_BLESS=1 rewrites it; say why in docs/journal.md)",
            golden_mcap.display()
        );
        // the journal just written, and the stored one, verify and replay from their frames
        for path in [&out, &golden_mcap] {
            let j = Journal::open(path).unwrap();
            let v = j.verify().unwrap();
            assert_eq!(v.final_hash, hash, "{}", path.display());
            let f = check_frames(&j).unwrap();
            assert_eq!(f.events, j.len());
            assert_eq!(f.frames, report.frames);
        }
    }
    assert!(!bless, "blessed tests/journals/script-*.{{mcap,hash}}; re-run without TANDEM_BLESS");
}

#[test]
fn the_same_script_gives_byte_identical_journals() {
    let dir = tempfile::tempdir().unwrap();
    for scene in SCENES {
        let script = Script::try_load(&repo_root().join(format!("tests/scripts/{scene}.script"))).unwrap();
        let a = dir.path().join(format!("{scene}-a.mcap"));
        let b = dir.path().join(format!("{scene}-b.mcap"));
        run_script(&script, &a).unwrap();
        run_script(&script, &b).unwrap();
        assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "{scene}: journals differ");
    }
}

#[test]
fn the_bundled_scripts_exercise_every_rule_and_refusal() {
    use std::collections::BTreeSet;
    use tandem_xr::grammar::Rule;
    let mut rules = BTreeSet::new();
    let mut reasons = Vec::new();
    let dir = tempfile::tempdir().unwrap();
    for scene in SCENES {
        let script = Script::try_load(&repo_root().join(format!("tests/scripts/{scene}.script"))).unwrap();
        let mut accepted_rules = BTreeSet::new();
        let report = tandem_xr::session::run_script_with(
            &script,
            &dir.path().join("j.mcap"),
            Default::default(),
            |_, out, _| {
                for c in &out.commands {
                    accepted_rules.insert(c.rule);
                }
            },
        )
        .unwrap();
        rules.extend(accepted_rules);
        reasons.extend(report.refusals.iter().map(|r| r.reason.clone()));
    }
    let all = [
        Rule::PairObjects,
        Rule::SameObject,
        Rule::AddToHeldGroup,
        Rule::AddToGrippedHull,
        Rule::WrapGroups,
        Rule::Nest,
        Rule::ToggleMode,
        Rule::DeleteHull,
        Rule::Move,
        Rule::Export,
        Rule::Undo,
        Rule::Redo,
    ];
    assert_eq!(rules.into_iter().collect::<Vec<_>>(), all.to_vec());
    assert!(reasons.iter().any(|r| r.contains("cycle")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("is already in group")), "{reasons:?}");
    assert!(reasons.iter().any(|r| r.contains("exported")), "{reasons:?}");
}

#[test]
fn figure_1_ends_with_an_absolute_group_nested_in_a_relative_one() {
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let report = run_script(&script, &dir.path().join("j.mcap")).unwrap();
    let s = &report.final_state;
    assert!(s.is_exported());
    assert_eq!(
        tree(s),
        vec![
            (1, "relative", None, strings(&["shaft_in", "gear_a"]), vec![2]),
            (2, "absolute", Some(1), strings(&["shaft_out", "gear_b", "gear_c"]), vec![]),
        ]
    );
    // (d): the child's pose was adjusted (turned 10° about z)
    let g2 = s.group(tandem_journal::GroupId(2)).unwrap();
    // frames carry OpenXR's f32 precision
    assert!((g2.pose.rotation.angle_between(glam::DQuat::IDENTITY) - 10f64.to_radians()).abs() < 1e-6);
}

#[test]
fn script_errors_name_the_line() {
    let cases = [
        ("scene gear-train\n0.5 left trigger gear_z\n", "line 2", "no object \"gear_z\""),
        ("scene gear-train\n0.5 left jump\n", "line 2", "unknown action"),
        ("scene gear-train\n0.5 left press a\n", "line 2", "no A button"),
        ("scene gear-train\n1.0 left press trigger\n0.5 left release trigger\n", "line 3", "before the previous line"),
        ("scene gear-train\n0.5 left move to [1, 2]\n", "line 2", "three numbers"),
        ("scene gear-train\n0.5 elbow press trigger\n", "line 2", "not a hand"),
        ("0.5 left press trigger\n", "line 1", "name the scene"),
        ("scene no-such-scene\n", "line 1", "no-such-scene"),
        ("scene gear-train\n0.5 left grip gear_a\n", "line 2", "hull of"),
    ];
    for (text, line, what) in cases {
        let e = Script::try_parse(text, std::path::Path::new("."), "t.script", "t").unwrap_err().to_string();
        assert!(e.contains(line) && e.contains(what), "{text:?} gave {e:?}");
    }
    // errors found while playing (the hull does not exist yet) name the line too
    let script = parse("scene gear-train\n0.5 left grip hull of gear_a\n");
    let geo = tandem_xr::SceneGeometry::try_new(&script.scene).unwrap();
    let state = tandem_journal::State::new(&script.scene);
    let mut p = tandem_xr::script::ScriptPlayer::new(script, geo);
    let e = loop {
        match p.next_frame(&state) {
            Ok(Some(_)) => continue,
            Ok(None) => panic!("no error"),
            Err(e) => break e.to_string(),
        }
    };
    assert!(e.contains("line 2") && e.contains("in no group"), "{e}");
}

#[test]
fn replay_detects_frames_that_do_not_match_the_events() {
    // a journal whose frames come from one script but whose events come from another
    use tandem_journal::{Command, JournalWriter};
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.mcap");
    run_script(&script, &good).unwrap();
    let j = Journal::open(&good).unwrap();
    let bad = dir.path().join("bad.mcap");
    let opts = tandem_xr::session::journal_options("tampered", &Default::default(), &tandem_hull::scene_padding(&j.scene, &Default::default())).unwrap();
    let mut w = JournalWriter::create(&bad, &j.scene, opts).unwrap();
    for m in j.frames() {
        w.append_frame(m.time_ns, j.message_bytes(m)).unwrap();
    }
    w.submit(1, &Command::CreateGroup { objects: vec!["gear_c".into()] }).unwrap();
    w.finish().unwrap();
    let e = check_frames(&Journal::open(&bad).unwrap()).unwrap_err().to_string();
    assert!(e.contains("records"), "{e}");
}
