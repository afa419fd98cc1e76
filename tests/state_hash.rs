//! The state hash against an independent implementation: tests/python/state_hash.py, written
//! from docs/journal.md's byte-level specification alone (Python's `blake3`, pinned in
//! tools/setup.sh), hashes the state at every seq of every journal under tests/journals and
//! must give the hash each edit event (and each snapshot) records; the worked example of the
//! specification hashes as the document says, in Rust and in Python.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use tandem_journal::{Journal, State};
use tandem_tests::journals_dir;

fn python_oracle() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("python/state_hash.py")
}

fn run_python(args: &[&std::ffi::OsStr], stdin: &str) -> serde_json::Value {
    let mut child = Command::new("python3")
        .arg(python_oracle())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    child.stdin.take().expect("stdin").write_all(stdin.as_bytes()).expect("write stdin");
    let out = child.wait_with_output().expect("python3 output");
    assert!(
        out.status.success(),
        "the Python state hash disagrees or does not run (`bash tools/setup.sh` installs blake3 and mcap):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("a JSON summary")
}

#[test]
fn the_python_state_hash_agrees_with_every_journal_at_every_seq() {
    let dir = tempfile::tempdir().expect("dir");
    let mut journals: Vec<PathBuf> = std::fs::read_dir(journals_dir())
        .expect("tests/journals")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    journals.sort();
    assert!(journals.len() >= 6, "{journals:?}");
    for path in &journals {
        let j = Journal::open(path).unwrap_or_else(|e| panic!("{e}"));
        let states = dir.path().join(format!("{}.jsonl", path.file_stem().and_then(|s| s.to_str()).expect("name")));
        let mut f = std::io::BufWriter::new(std::fs::File::create(&states).expect("states file"));
        for seq in 0..=j.len() {
            let s = j.state_at(seq).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let line = serde_json::json!({ "seq": seq, "state": s });
            writeln!(f, "{line}").expect("write");
        }
        f.flush().expect("flush");
        drop(f);
        let v = run_python(&["check".as_ref(), path.as_os_str(), states.as_os_str()], "");
        assert_eq!(v["seqs_checked"], j.len(), "{}: {v}", path.display());
        assert_eq!(v["snapshots_checked"], j.snapshot_seqs().len(), "{}: {v}", path.display());
        assert_eq!(v["initial"], j.initial_state().hash_hex(), "{}: the initial state", path.display());
    }
}

/// The worked example in docs/journal.md: its state (JSON), encoding (hex) and hash.
fn worked_example() -> (String, String, String) {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/journal.md")).expect("docs/journal.md");
    let section = doc.split("### Worked example").nth(1).expect("docs/journal.md has a worked example of the state hash");
    let json = section.split("```json").nth(1).and_then(|s| s.split("```").next()).expect("its state, as a json block");
    let hex = section.split("```text").nth(1).and_then(|s| s.split("```").next()).expect("its encoding, as a text block of hex");
    let hex: String = hex.lines().map(|l| l.split('#').next().unwrap_or("")).collect::<String>().split_whitespace().collect();
    let hash = section.split("state hash `").nth(1).and_then(|s| s.split('`').next()).expect("its hash, as: state hash `HEX`");
    (json.to_string(), hex, hash.to_string())
}

#[test]
fn the_worked_example_of_the_specification_hashes_as_documented() {
    let (json, hex, hash) = worked_example();
    let state: State = serde_json::from_str(&json).expect("the example is a state");
    assert_eq!(state.hash_hex(), hash, "Rust's hash of docs/journal.md's example");
    let example: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(serde_json::to_value(&state).expect("serialise"), example, "the example is written as the journal writes a state");
    let v = run_python(&["hash".as_ref()], &json);
    assert_eq!(v["encoding_hex"], hex.as_str(), "Python's encoding of docs/journal.md's example: {v}");
    assert_eq!(v["hash"], hash.as_str(), "Python's hash of docs/journal.md's example: {v}");
}
