//! Crash safety: a child process appending acknowledged edits is killed with SIGKILL at random
//! moments; after recovery every acknowledged edit is there, with its hash.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

use rand::{Rng, SeedableRng};
use tandem_journal::journal::recover;
use tandem_journal::Journal;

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
