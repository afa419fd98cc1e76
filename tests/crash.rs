//! Crash safety: a child process appending acknowledged edits is killed with SIGKILL at random
//! moments; after recovery every acknowledged edit is there, with its hash.
//!
//! SIGKILL keeps the page cache, so that alone would pass with no fsync at all. The order
//! "synced, then acknowledged" is checked on the recorded sequence: with each acknowledgement
//! the writer reports how many bytes of the file its last fsync covered
//! (`JournalWriter::synced_len`), and the file cut to that length (what a power cut would
//! leave) must still recover with the acknowledged edit and its hash. Fault switch
//! `journal-ack-before-sync` (docs/testing.md) makes the writer acknowledge first; that test
//! must then fail.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use rand::{Rng, SeedableRng};
use tandem_journal::fault::{Fault, FAULT_ENV};
use tandem_journal::journal::recover;
use tandem_journal::Journal;
use tandem_tests::guard::assert_test_fails;

/// One `ack SEQ HASH SYNCED_BYTES` line of crash-writer.
struct Ack {
    seq: u64,
    hash: String,
    synced_bytes: u64,
}

fn parse_ack(line: &str) -> Option<Ack> {
    let mut parts = line.split_whitespace();
    if parts.next() != Some("ack") {
        return None;
    }
    Some(Ack { seq: parts.next()?.parse().ok()?, hash: parts.next()?.to_string(), synced_bytes: parts.next()?.parse().ok()? })
}

#[test]
fn every_acknowledged_edit_survives_sigkill() {
    let dir = tempfile::tempdir().expect("dir");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x7a4d3e);
    let trials = 50;
    for trial in 0..trials {
        let path = dir.path().join(format!("crash-{trial}.mcap"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_crash-writer"))
            .arg(&path)
            .arg(trial.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn crash-writer");
        let stdout = child.stdout.take().expect("stdout");
        let mut lines = BufReader::new(stdout).lines();
        // kill after a random number of acknowledgements: the child is then somewhere in its
        // next append (serialising, writing, flushing or in fsync)
        let kill_after: usize = rng.random_range(1..120);
        let mut acked = Vec::new();
        while acked.len() < kill_after {
            let line = lines.next().expect("the writer stopped early").expect("read line");
            let mut parts = line.split_whitespace();
            assert_eq!(parts.next(), Some("ack"));
            let seq: u64 = parts.next().and_then(|s| s.parse().ok()).expect("seq");
            let hash = parts.next().expect("hash").to_string();
            acked.push((seq, hash));
        }
        child.kill().expect("SIGKILL"); // std sends SIGKILL on Unix
        let status = child.wait().expect("wait");
        assert!(!status.success());
        // acknowledgements may still sit in the pipe: they count too
        for line in lines.map_while(Result::ok) {
            let mut parts = line.split_whitespace();
            if parts.next() == Some("ack") {
                if let (Some(seq), Some(hash)) = (parts.next().and_then(|s| s.parse().ok()), parts.next()) {
                    acked.push((seq, hash.to_string()));
                }
            }
        }
        let out = dir.path().join(format!("recovered-{trial}.mcap"));
        let report = recover(&path, &out).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let j = Journal::open(&out).expect("recovered journal opens");
        j.verify().expect("recovered journal verifies");
        assert!(report.events_kept >= acked.len() as u64, "trial {trial}: kept {} < acked {}", report.events_kept, acked.len());
        for (seq, hash) in &acked {
            let ev = &j.events()[*seq as usize - 1].event;
            assert_eq!(ev.seq, *seq);
            assert_eq!(&ev.state_hash, hash, "trial {trial}: event {seq} differs");
        }
    }
}

/// Every acknowledged edit lies within the bytes the writer had fsync'd when it acknowledged
/// it: the journal cut to that length recovers with the edit and its hash.
#[test]
fn every_acknowledged_edit_was_synced_before_its_acknowledgement() {
    let dir = tempfile::tempdir().expect("dir");
    for trial in 0..3u64 {
        let path = dir.path().join(format!("sync-{trial}.mcap"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_crash-writer"))
            .arg(&path)
            .arg(trial.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn crash-writer");
        let mut lines = BufReader::new(child.stdout.take().expect("stdout")).lines();
        let mut acks = Vec::new();
        while acks.len() < 40 {
            let line = lines.next().expect("the writer stopped early").expect("read line");
            acks.push(parse_ack(&line).unwrap_or_else(|| panic!("not an acknowledgement: {line}")));
        }
        child.kill().expect("SIGKILL");
        child.wait().expect("wait");
        let bytes = std::fs::read(&path).expect("the journal");
        let mut last_synced = 0;
        for ack in &acks {
            assert!(ack.synced_bytes >= last_synced, "trial {trial}: the synced length went back at seq {}", ack.seq);
            last_synced = ack.synced_bytes;
            let len = usize::try_from(ack.synced_bytes).expect("length");
            assert!(len <= bytes.len(), "trial {trial}: seq {} claims {len} synced bytes of {}", ack.seq, bytes.len());
            let cut = dir.path().join(format!("cut-{trial}-{}.mcap", ack.seq));
            std::fs::write(&cut, &bytes[..len]).expect("write the cut journal");
            let out = dir.path().join(format!("cut-{trial}-{}-recovered.mcap", ack.seq));
            let report = recover(&cut, &out).unwrap_or_else(|e| panic!("trial {trial}, seq {}: {e}", ack.seq));
            assert!(
                report.events_kept >= ack.seq,
                "trial {trial}: edit {} was acknowledged before it was synced: the {len} bytes synced then hold {} events",
                ack.seq,
                report.events_kept
            );
            let j = Journal::open(&out).expect("recovered journal opens");
            assert_eq!(j.events()[ack.seq as usize - 1].event.state_hash, ack.hash, "trial {trial}: event {} differs", ack.seq);
        }
    }
}

/// Fault switch `journal-ack-before-sync`: the writer acknowledges an edit before its fsync,
/// and the test above fails.
#[test]
fn the_sync_test_fails_when_the_writer_acknowledges_before_syncing() {
    assert_test_fails(
        "every_acknowledged_edit_was_synced_before_its_acknowledgement",
        &[(FAULT_ENV, Fault::JournalAckBeforeSync.name())],
        "was acknowledged before it was synced",
    );
}
