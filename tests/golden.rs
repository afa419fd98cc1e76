//! The recorded journals under tests/journals replay to their golden final hashes, and
//! recording the same sessions again gives the same hashes (and the same bytes).
//! `TANDEM_BLESS=1 cargo test -p tandem-tests --test golden` rewrites them, then fails.

use tandem_journal::Journal;
use tandem_tests::guard::assert_test_fails;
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

/// Where `TANDEM_BLESS=1` writes the golden files: tests/journals, or `TANDEM_BLESS_DIR`
/// (the bless test's own guard writes into a temporary folder).
fn bless_dir() -> Option<std::path::PathBuf> {
    std::env::var_os("TANDEM_BLESS")?;
    Some(std::env::var_os("TANDEM_BLESS_DIR").map_or_else(journals_dir, Into::into))
}

/// With `TANDEM_BLESS=1` this rewrites tests/journals/<scene>.{mcap,hash} and then fails
/// ("blessed; re-run without TANDEM_BLESS"): a bless run never passes as a check.
#[test]
fn recording_again_gives_the_same_hash_and_bytes() {
    let dir = tempfile::tempdir().expect("dir");
    let bless = bless_dir();
    for name in SCENES {
        let a = dir.path().join(format!("{name}-a.mcap"));
        let b = dir.path().join(format!("{name}-b.mcap"));
        let ha = record(name, &a).unwrap_or_else(|e| panic!("{name}: {e}"));
        let hb = record(name, &b).unwrap_or_else(|e| panic!("{name}: {e}"));
        if let Some(out) = &bless {
            std::fs::copy(&a, out.join(format!("{name}.mcap"))).unwrap_or_else(|e| panic!("blessing {name}.mcap: {e}"));
            std::fs::write(out.join(format!("{name}.hash")), format!("{ha}\n")).unwrap_or_else(|e| panic!("blessing {name}.hash: {e}"));
            continue;
        }
        assert_eq!(ha, golden(name), "{name}: recording differs from the golden hash");
        assert_eq!(ha, hb);
        assert_eq!(std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"), "{name}: journals differ byte for byte");
    }
    if let Some(out) = bless {
        panic!("blessed {}/<scene>.{{mcap,hash}}; re-run without TANDEM_BLESS", out.display());
    }
}

/// Bless mode writes the golden files, then fails.
#[test]
fn bless_mode_writes_the_golden_files_and_then_fails() {
    let dir = tempfile::tempdir().expect("dir");
    let out = dir.path().to_str().expect("a UTF-8 temporary path");
    assert_test_fails(
        "recording_again_gives_the_same_hash_and_bytes",
        &[("TANDEM_BLESS", "1"), ("TANDEM_BLESS_DIR", out)],
        "re-run without TANDEM_BLESS",
    );
    for name in SCENES {
        let hash = std::fs::read_to_string(dir.path().join(format!("{name}.hash"))).expect("the blessed hash");
        assert_eq!(hash.trim(), golden(name), "{name}");
        let blessed = Journal::open(&dir.path().join(format!("{name}.mcap"))).expect("the blessed journal");
        assert_eq!(blessed.verify().expect("verifies").final_hash, golden(name));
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
