//! Bad input: truncated and damaged journals, foreign schemas, unknown event kinds, events
//! naming unknown ids, cycles and NaN poses each give a clear error, never a panic.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};
use tandem_journal::journal::format::*;
use tandem_journal::journal::{Completeness, Durability, JournalOptions};
use tandem_journal::{Command, GroupId, Journal, JournalError, JournalWriter};

fn good_journal(path: &Path) {
    let scene = common::gear_train();
    let opts = JournalOptions { snapshot_interval: 3, durability: Durability::Buffered, ..JournalOptions::default() };
    let mut w = JournalWriter::create(path, &scene, opts).expect("create");
    let cmds = [
        Command::CreateGroup { objects: vec!["shaft_in".into(), "gear_a".into()] },
        Command::CreateGroup { objects: vec!["shaft_out".into(), "gear_b".into()] },
        Command::AddObject { group: GroupId(2), object: "gear_c".into() },
        Command::ToggleMode { group: GroupId(2) },
        Command::Nest { parent: GroupId(1), child: GroupId(2) },
        Command::Undo,
        Command::Redo,
    ];
    for (i, c) in cmds.iter().enumerate() {
        w.submit(i as u64 * 1_000_000_000, c).expect("accepted");
        w.append_frame(i as u64 * 1_000_000_000 + 5, br#"{"t":1}"#).expect("frame");
    }
    w.finish().expect("finish");
}

/// A journal with hand-written edit messages (and a chosen edit schema name).
fn crafted(path: &Path, edit_schema_name: &str, events: &[String]) {
    let scene = common::gear_train();
    let file = std::fs::File::create(path).expect("create");
    let mut w = mcap::WriteOptions::new().profile(PROFILE).use_chunks(false).create(std::io::BufWriter::new(file)).expect("writer");
    let json = scene.to_canonical_json().expect("json");
    let mut meta = BTreeMap::new();
    meta.insert("format_version".to_string(), FORMAT_VERSION.to_string());
    meta.insert("scene_hash".to_string(), blake3::hash(json.as_bytes()).to_hex().to_string());
    w.write_metadata(&Metadata { name: META_TANDEM.into(), metadata: meta }).expect("meta");
    let mut sm = BTreeMap::new();
    sm.insert("json".to_string(), json);
    w.write_metadata(&Metadata { name: META_SCENE.into(), metadata: sm }).expect("scene");
    let schema = w.add_schema(edit_schema_name, "jsonschema", EDIT_SCHEMA.as_bytes()).expect("schema");
    let ch = w.add_channel(schema, EDIT_TOPIC, "json", &BTreeMap::new()).expect("channel");
    for (i, e) in events.iter().enumerate() {
        let h = MessageHeader { channel_id: ch, sequence: i as u32 + 1, log_time: i as u64, publish_time: i as u64 };
        w.write_to_known_channel(&h, e.as_bytes()).expect("message");
    }
    w.finish().expect("finish");
}

const ZERO: &str = "0000000000000000000000000000000000000000000000000000000000000000";

fn ev(seq: u64, edit: &str) -> String {
    format!(r#"{{"seq":{seq},"time_ns":0,"edit":{edit},"state_hash":"{ZERO}"}}"#)
}

/// Events with their true hashes where they apply, and a zero hash where they do not.
fn evs(edits: &[&str]) -> Vec<String> {
    let scene = common::gear_train();
    let mut state = common::state(&scene);
    edits
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let hash = serde_json::from_str::<tandem_journal::Edit>(e)
                .ok()
                .and_then(|edit| state.try_apply(&edit).ok())
                .map(|_| state.hash_hex())
                .unwrap_or_else(|| ZERO.to_string());
            format!(r#"{{"seq":{},"time_ns":0,"edit":{e},"state_hash":"{hash}"}}"#, i + 1)
        })
        .collect()
}

fn open_and_verify(path: &Path) -> Result<(), JournalError> {
    Journal::open(path)?.verify().map(|_| ())
}

#[test]
fn a_good_journal_verifies_and_round_trips() {
    let dir = common::scratch_dir();
    let p = dir.path().join("good.mcap");
    good_journal(&p);
    let j = Journal::open(&p).expect("open");
    let r = j.verify().expect("verify");
    assert_eq!(r.events, 7);
    assert_eq!(r.frames, 7);
    assert_eq!(r.snapshots, 2);
    assert!(r.crc_checked);
    assert_eq!(j.state_at(5).expect("at 5").hash_hex(), j.events()[4].event.state_hash);
    assert!(matches!(j.state_at(8), Err(JournalError::NoSuchSeq { seq: 8, last: 7, .. })));
}

#[test]
fn truncation_at_every_byte_is_reported_and_recoverable() {
    let dir = common::scratch_dir();
    let p = dir.path().join("good.mcap");
    good_journal(&p);
    let bytes = std::fs::read(&p).expect("read");
    let full = Journal::open(&p).expect("open");
    // before the end of the scene record there is nothing to recover from
    let scan = tandem_journal::journal::scan::scan(&bytes).expect("scan");
    let scene_end = scan
        .records
        .iter()
        .find(|r| matches!(&r.record, mcap::records::Record::Metadata(m) if m.name == META_SCENE))
        .map(|r| r.end as usize)
        .expect("scene record");
    let cut = dir.path().join("cut.mcap");
    let out = dir.path().join("recovered.mcap");
    for len in (0..bytes.len()).step_by(7) {
        std::fs::write(&cut, &bytes[..len]).expect("write");
        let err = Journal::open(&cut).expect_err("a cut-off journal does not open strictly");
        let msg = err.to_string();
        assert!(msg.contains("cut off") || msg.contains("MCAP") || msg.contains("header") || msg.contains("metadata") || msg.contains("scene"), "{msg}");
        match tandem_journal::journal::recover(&cut, &out) {
            Ok(report) => {
                let rec = Journal::open(&out).expect("recovered journal opens");
                rec.verify().expect("recovered journal verifies");
                assert_eq!(rec.len(), report.events_kept);
                // every event whose record was complete is kept, in order
                let complete = full.events().iter().filter(|e| {
                    // a record is complete if the next record starts within the cut
                    e.offset < len as u64
                }).count() as u64;
                assert!(report.events_kept + 1 >= complete && report.events_kept <= complete, "kept {} of {complete}", report.events_kept);
                for (a, b) in rec.events().iter().zip(full.events()) {
                    assert_eq!(a.event, b.event);
                }
            }
            Err(e) => assert!(len < scene_end, "recovery failed with the scene record there ({len} bytes): {e}"),
        }
    }
}

#[test]
fn flipped_bytes_never_panic_and_are_caught_in_the_data_section() {
    let dir = common::scratch_dir();
    let p = dir.path().join("good.mcap");
    good_journal(&p);
    let bytes = std::fs::read(&p).expect("read");
    let j = Journal::open(&p).expect("open");
    let data_end = bytes.len() - j.valid_len as usize; // 0 for a complete file
    assert_eq!(data_end, 0);
    let flipped = dir.path().join("flipped.mcap");
    let mut caught = 0;
    let mut in_data = 0;
    // the data section ends where the DataEnd record starts; find it by scanning
    let scan = tandem_journal::journal::scan::scan(&bytes).expect("scan");
    let data_end_offset = scan
        .records
        .iter()
        .find(|r| matches!(r.record, mcap::records::Record::DataEnd(_)))
        .map(|r| r.offset as usize)
        .expect("a DataEnd record");
    for pos in 0..bytes.len() {
        let mut b = bytes.clone();
        b[pos] ^= 0x10;
        std::fs::write(&flipped, &b).expect("write");
        let result = open_and_verify(&flipped);
        if pos < data_end_offset {
            in_data += 1;
            if let Err(e) = &result {
                assert!(!e.to_string().is_empty());
                caught += 1;
            }
        }
    }
    assert_eq!(caught, in_data, "every flip in the data section is detected");
}

#[test]
fn a_foreign_schema_is_refused() {
    let dir = common::scratch_dir();
    let p = dir.path().join("j.mcap");
    crafted(&p, "foxglove.Log", &[]);
    let err = Journal::open(&p).expect_err("foreign schema");
    assert!(matches!(err, JournalError::WrongSchema { .. }));
    assert!(err.to_string().contains("channel /tandem/edit has schema \"foxglove.Log\""), "{err}");
}

#[test]
fn an_unknown_event_kind_is_refused() {
    let dir = common::scratch_dir();
    let p = dir.path().join("j.mcap");
    crafted(&p, EDIT_SCHEMA_NAME, &[ev(1, r#"{"kind":"teleport","group":1}"#)]);
    let err = Journal::open(&p).expect_err("unknown kind");
    assert!(err.to_string().contains("unknown variant `teleport`"), "{err}");
    assert!(err.to_string().contains("at byte"), "{err}");
}

#[test]
fn events_that_do_not_apply_are_refused_on_replay() {
    let dir = common::scratch_dir();
    let cases = [
        (vec![ev(1, r#"{"kind":"add_object","group":4,"object":"gear_a"}"#)], "event 1 (byte", "there is no group 4"),
        (vec![ev(1, r#"{"kind":"add_object","group":1,"object":"warp_core"}"#)], "event 1", "no object named warp_core"),
        (
            evs(&[
                r#"{"kind":"create_group","group":1,"objects":["gear_a"],"mode":"relative"}"#,
                r#"{"kind":"create_group","group":2,"objects":["gear_b"],"mode":"relative"}"#,
                r#"{"kind":"nest","parent":1,"child":2}"#,
                r#"{"kind":"nest","parent":2,"child":1}"#,
            ]),
            "event 4",
            "nesting group 1 into group 2 would make a cycle",
        ),
        (
            vec![ev(1, r#"{"kind":"set_object_pose","object":"gear_a","pose":{"translation":[0,0,1e999],"rotation":[0,0,0,1]}}"#)],
            "event 1",
            "",
        ),
    ];
    for (i, (events, want_where, want_why)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("j{i}.mcap"));
        crafted(&p, EDIT_SCHEMA_NAME, events);
        let err = open_and_verify(&p).expect_err("refused");
        let msg = err.to_string();
        assert!(msg.contains(want_where) || msg.contains("does not decode"), "{msg}");
        assert!(msg.contains(want_why), "{msg}");
    }
    // a hash that does not match the replay is reported with both hashes
    let p = dir.path().join("hash.mcap");
    crafted(&p, EDIT_SCHEMA_NAME, &[ev(1, r#"{"kind":"create_group","group":1,"objects":["gear_a"],"mode":"relative"}"#)]);
    let err = open_and_verify(&p).expect_err("hash mismatch");
    assert!(matches!(err, JournalError::HashMismatch { seq: 1, .. }), "{err}");
}

#[test]
fn nan_and_non_unit_poses_are_refused_at_the_writer() {
    let dir = common::scratch_dir();
    let scene = common::gear_train();
    let mut w = JournalWriter::create(&dir.path().join("j.mcap"), &scene, JournalOptions::default()).expect("create");
    let nan = tandem_journal::Pose::new(glam::DVec3::new(0.0, f64::NAN, 0.0), glam::DQuat::IDENTITY);
    let err = w.submit(0, &Command::SetObjectPose { object: "gear_a".into(), pose: nan }).expect_err("NaN");
    assert_eq!(err.to_string(), "refused: the pose for gear_a is unusable: the pose has a non-finite value (NaN or infinity)");
    assert_eq!(w.state().seq, 0);
}

#[test]
fn not_a_journal_at_all() {
    let dir = common::scratch_dir();
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, b"hello, this is not mcap").expect("write");
    let err = Journal::open(&p).expect_err("not mcap");
    assert!(err.to_string().contains("not an MCAP file"), "{err}");
    let err = Journal::open(&dir.path().join("missing.mcap")).expect_err("missing");
    assert!(err.to_string().contains("missing.mcap"), "{err}");
    // a valid MCAP file that is not a Tandem journal
    let file = std::fs::File::create(&p).expect("create");
    let w = mcap::WriteOptions::new().profile("ros2").create(std::io::BufWriter::new(file)).expect("w");
    drop(w);
    let err = Journal::open_with(&p, Completeness::AllowTruncated).expect_err("foreign");
    assert!(err.to_string().contains("not a Tandem journal"), "{err}");
}
