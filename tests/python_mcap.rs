//! A third-party reader (Python's `mcap` package) decodes a Tandem journal.

use std::process::Command;

use tandem_journal::Journal;
use tandem_tests::journals_dir;

#[test]
fn pythons_mcap_reads_the_gear_train_journal() {
    let journal = journals_dir().join("gear-train.mcap");
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("python/read_journal.py");
    let out = Command::new("python3").arg(&script).arg(&journal).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "python's mcap could not read the journal (run `bash tools/setup.sh` to install it): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json summary");
    let ours = Journal::open(&journal).expect("open");
    assert_eq!(v["topics"]["/tandem/edit"], ours.len());
    assert_eq!(v["topics"]["/tandem/snapshot"], ours.snapshot_seqs().len());
    assert_eq!(v["schemas"]["/tandem/edit"]["name"], "tandem.EditEvent");
    assert_eq!(v["schemas"]["/tandem/edit"]["encoding"], "jsonschema");
    assert_eq!(v["schemas"]["/tandem/edit"]["message_encoding"], "json");
    assert_eq!(v["profile"], "tandem");
    assert_eq!(v["format_version"], "1");
    let first = &v["first_edit"];
    assert_eq!(first["seq"], 1);
    assert_eq!(first["edit"]["kind"], "set_object_pose");
    assert_eq!(first["edit"]["object"], "shaft_in");
    assert_eq!(first["state_hash"], ours.events()[0].event.state_hash.as_str());
    assert_eq!(v["statistics_messages"], ours.len() + ours.snapshot_seqs().len() as u64 + ours.frames().len() as u64);
}
