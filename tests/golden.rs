//! The recorded journals under tests/journals replay to their golden final hashes, and
//! recording the same sessions again gives the same hashes (and the same bytes).

use tandem_journal::Journal;
use tandem_tests::{journals_dir, record, SCENES};

fn golden(name: &str) -> String {
    let p = journals_dir().join(format!("{name}.hash"));
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())).trim().to_string()
}

#[test]
fn recorded_journals_replay_to_their_golden_hashes() {
    for name in SCENES {
        let path = journals_dir().join(format!("{name}.mcap"));
        let j = Journal::open(&path).unwrap_or_else(|e| panic!("{e}"));
        let report = j.verify().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(report.final_hash, golden(name), "{name}");
        assert!(report.events >= 8, "{name} has {} events", report.events);
        assert_eq!(j.scene.name, name);
    }
}

#[test]
fn recording_again_gives_the_same_hash_and_bytes() {
    let dir = tempfile::tempdir().expect("dir");
    for name in SCENES {
        let a = dir.path().join(format!("{name}-a.mcap"));
        let b = dir.path().join(format!("{name}-b.mcap"));
        let ha = record(name, &a).unwrap_or_else(|e| panic!("{name}: {e}"));
        let hb = record(name, &b).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(ha, golden(name), "{name}: recording differs from the golden hash");
        assert_eq!(ha, hb);
        assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"), "{name}: journals differ byte for byte");
    }
}

#[test]
fn the_fixture_has_three_levels_and_the_gear_train_is_figure_1() {
    let j = Journal::open(&journals_dir().join("fixture.mcap")).expect("open");
    let s = j.replay().expect("replay");
    let depth = s.groups().map(|g| s.depth(g.id)).max().unwrap_or(0);
    assert_eq!(depth, 2, "three levels of nesting");
    let j = Journal::open(&journals_dir().join("gear-train.mcap")).expect("open");
    let v = j.replay().expect("replay").view();
    assert_eq!(v.groups.len(), 2);
    assert_eq!((v.groups[0].mode.as_str(), v.groups[0].objects.clone()), ("relative", vec!["shaft_in".to_string(), "gear_a".to_string()]));
    assert_eq!(v.groups[1].mode.as_str(), "absolute");
    assert_eq!(v.groups[1].parent, Some(1));
    assert_eq!(v.groups[1].objects, vec!["shaft_out", "gear_b", "gear_c"]);
    assert!(v.exported);
}
