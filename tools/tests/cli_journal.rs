//! The `tandem inspect` and `tandem journal` commands on the recorded journals and on damaged copies.

use std::path::PathBuf;
use std::process::Command;

fn tandem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tandem"))
}

fn journal(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/journals").join(format!("{name}.mcap"))
}

fn golden(name: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/journals").join(format!("{name}.hash"));
    std::fs::read_to_string(p).expect("golden hash").trim().to_string()
}

#[test]
fn inspect_json_has_the_documented_fields() {
    let out = tandem().arg("inspect").arg(journal("gear-train")).arg("--json").output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["state_hash"], golden("gear-train"));
    let groups = v["groups"].as_array().expect("groups");
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0]["id"], 1);
    assert_eq!(groups[0]["mode"], "relative");
    assert!(groups[0]["parent"].is_null());
    assert_eq!(groups[0]["children"], serde_json::json!([2]));
    assert_eq!(groups[1]["mode"], "absolute");
    assert_eq!(groups[1]["objects"], serde_json::json!(["shaft_out", "gear_b", "gear_c"]));
    let objects = v["objects"].as_array().expect("objects");
    assert_eq!(objects.len(), 5);
    assert_eq!(objects[0]["name"], "shaft_in");
    assert_eq!(objects[0]["group"], 1);
    assert_eq!(objects[0]["pose"]["translation"].as_array().map(Vec::len), Some(3));
    assert_eq!(objects[0]["pose"]["rotation"].as_array().map(Vec::len), Some(4));
}

#[test]
fn inspect_at_a_seq_is_time_travel() {
    let out = tandem().arg("inspect").arg(journal("gear-train")).args(["--at", "3", "--json"]).output().expect("runs");
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["seq"], 3);
    assert_eq!(v["groups"].as_array().map(Vec::len), Some(1));
    let out = tandem().arg("inspect").arg(journal("gear-train")).args(["--at", "999"]).output().expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("there is no seq 999"));
    let out = tandem().arg("inspect").arg(journal("fixture")).output().expect("runs");
    let tree = String::from_utf8_lossy(&out.stdout);
    assert!(tree.contains("group 4 [absolute]") && tree.contains("- fixture_plate"), "{tree}");
}

#[test]
fn log_verify_and_recover() {
    let out = tandem().args(["journal", "log"]).arg(journal("plates-and-screw")).output().expect("runs");
    assert!(out.status.success());
    let log = String::from_utf8_lossy(&out.stdout);
    assert!(log.contains("create group 1 (relative) around plate_a and plate_b"), "{log}");
    assert!(log.contains("add screw to group 1"), "{log}");
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let out = tandem().args(["journal", "verify"]).arg(journal(name)).output().expect("runs");
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stdout).contains(&golden(name)));
    }
    // a cut-off copy fails verification with advice, and recovers
    let dir = tempfile::tempdir().expect("dir");
    let bytes = std::fs::read(journal("gear-train")).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let out = tandem().args(["journal", "verify"]).arg(&cut).output().expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cut off at byte") && err.contains("tandem journal recover"), "{err}");
    let fixed = dir.path().join("fixed.mcap");
    let out = tandem().args(["journal", "recover"]).arg(&cut).arg(&fixed).output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let msg = String::from_utf8_lossy(&out.stdout);
    assert!(msg.contains("kept") && msg.contains("lost"), "{msg}");
    let out = tandem().args(["journal", "verify"]).arg(&fixed).output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // a flipped byte in an event is caught
    let mut flipped = bytes.clone();
    let at = bytes.windows(7).position(|w| w == b"gear_a\"").expect("an event naming gear_a");
    flipped[at + 5] = b'b';
    let bad = dir.path().join("bad.mcap");
    std::fs::write(&bad, &flipped).expect("write");
    let out = tandem().args(["journal", "verify"]).arg(&bad).output().expect("runs");
    assert!(!out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).is_empty());
}
