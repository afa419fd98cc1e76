//! `tandem journal foxglove`: the derived copy's every `/tandem/scene` message validates
//! against Foxglove's published JSON Schema of `foxglove.SceneUpdate` (and `/tandem/tf` against
//! `foxglove.FrameTransform`), checked in Python with `jsonschema` and read with Python's
//! `mcap`; `tandem journal verify` passes on the copy; the input is not touched.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;
use tandem_journal::Journal;

fn tandem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run_ok(c: &mut Command) -> String {
    let out = c.output().expect("runs");
    assert!(
        out.status.success(),
        "{c:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

fn python_check(derived: &Path) -> Value {
    let script = repo().join("tools/tests/python/check_foxglove.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(derived)
        .arg(repo().join("assets/foxglove"))
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "the Python check failed (run `bash tools/setup.sh` for mcap and jsonschema): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json summary")
}

#[test]
fn the_derived_gear_train_journal_validates_against_foxgloves_schemas_and_verifies() {
    let input = repo().join("tests/journals/script-gear-train.mcap");
    let before = std::fs::read(&input).expect("input");
    let dir = tempfile::tempdir().expect("tempdir");
    let derived = dir.path().join("gear-train.foxglove.mcap");
    let said = run_ok(
        tandem()
            .args(["journal", "foxglove"])
            .arg(&input)
            .arg(&derived),
    );
    assert!(said.contains("/tandem/scene"), "{said}");
    assert_eq!(
        std::fs::read(&input).expect("input"),
        before,
        "the input journal changed"
    );

    // our reader and verifier: the same events and frames, and they replay
    let a = Journal::open(&input).expect("open input");
    let b = Journal::open(&derived).expect("open derived");
    let events = |j: &Journal| {
        j.events()
            .iter()
            .map(|e| e.event.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(events(&a), events(&b));
    assert_eq!(a.frames().len(), b.frames().len());
    assert_eq!(a.meta, b.meta);
    let verified = run_ok(tandem().args(["journal", "verify"]).arg(&derived));
    assert!(
        verified.contains("ok") && verified.contains("frames replay through the grammar"),
        "{verified}"
    );

    // Python: mcap reads it, every scene and transform message is valid
    let v = python_check(&derived);
    assert_eq!(v["invalid_count"], 0, "{}", v["invalid"]);
    assert_eq!(
        v["broken_fails"], true,
        "the validator must reject a message without a required field"
    );
    let counts = &v["counts"];
    assert_eq!(counts["/tandem/edit"], a.len());
    assert_eq!(counts["/tandem/frames"], a.frames().len());
    // one scene update at the start and one per event; three transforms per frame
    assert_eq!(counts["/tandem/scene"], a.len() + 1);
    assert_eq!(counts["/tandem/tf"], 3 * a.frames().len());
    assert_eq!(
        v["tf_children"],
        serde_json::json!(["head", "left_aim", "right_aim"])
    );
    // the final hierarchy: group 1 relative (translucent triangles), group 2 absolute (a line list)
    assert_eq!(
        v["hull_kinds"]["relative"],
        serde_json::json!(["triangles"])
    );
    assert_eq!(
        v["hull_kinds"]["absolute"],
        serde_json::json!(["line_list"])
    );
    let ids: Vec<&str> = v["entities"]
        .as_array()
        .expect("ids")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    for want in [
        "object/shaft_in",
        "object/gear_c",
        "hull/1",
        "hull/2",
        "ray/left",
        "ray/right",
        "head",
    ] {
        assert!(ids.contains(&want), "{want} missing from {ids:?}");
    }
    // the plan's tool paths, one per segment
    assert!(
        ids.iter().any(|i| i.starts_with("plan/segment/")),
        "{ids:?}"
    );
    assert!(v["plan_points"].as_u64().is_some_and(|n| n > 10));
    assert_eq!(
        v["metadata"]["tandem.foxglove"]["schemas"],
        "npm @foxglove/schemas 2.1.0 dist/jsonschema"
    );
}

#[test]
fn hulls_that_go_away_are_deleted_and_a_bad_output_is_refused() {
    // plates-and-screw deletes hull 1 and undoes a group: the scene must delete those hulls
    let input = repo().join("tests/journals/script-plates-and-screw.mcap");
    let dir = tempfile::tempdir().expect("tempdir");
    let derived = dir.path().join("plates.mcap");
    run_ok(
        tandem()
            .args(["journal", "foxglove", "--no-plan"])
            .arg(&input)
            .arg(&derived),
    );
    let v = python_check(&derived);
    assert_eq!(v["invalid_count"], 0, "{}", v["invalid"]);
    assert!(v["deletions"].as_u64().is_some_and(|n| n >= 2), "{v}");
    assert!(!v["entities"]
        .as_array()
        .expect("ids")
        .iter()
        .any(|i| i.as_str().is_some_and(|s| s.starts_with("plan/"))));
    run_ok(tandem().args(["journal", "verify"]).arg(&derived));
    // the output may not be the input, and a damaged input is refused with nothing written
    let out = tandem()
        .args(["journal", "foxglove"])
        .arg(&input)
        .arg(&input)
        .output()
        .expect("runs");
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("another file"));
    let cut = dir.path().join("cut.mcap");
    let bytes = std::fs::read(&input).expect("read");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let out = tandem()
        .args(["journal", "foxglove"])
        .arg(&cut)
        .arg(dir.path().join("x.mcap"))
        .output()
        .expect("runs");
    assert!(
        !out.status.success() && String::from_utf8_lossy(&out.stderr).contains("recover"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!dir.path().join("x.mcap").exists());
}
