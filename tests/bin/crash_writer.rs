//! A child process for the crash-safety test: appends edits to a journal as fast as it can
//! and prints `ack SEQ HASH SYNCED_BYTES` after each one is on disk (SYNCED_BYTES: the
//! journal's length when its last fsync returned, `JournalWriter::synced_len`), until it is
//! killed.
//! Usage: crash-writer JOURNAL SEED

use std::io::Write;

use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use tandem_journal::{Command, GroupId, JournalOptions, JournalWriter, Pose};

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let (Some(path), Some(seed)) = (args.get(1), args.get(2).and_then(|s| s.parse::<u64>().ok())) else {
        eprintln!("usage: crash-writer JOURNAL SEED");
        return std::process::ExitCode::FAILURE;
    };
    let scene = match tandem_tests::scene("gear-train") {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let options = JournalOptions { snapshot_interval: 16, ..JournalOptions::default() };
    let mut w = match JournalWriter::create(std::path::Path::new(path), &scene, options) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let names = ["shaft_in", "shaft_out", "gear_a", "gear_b", "gear_c"];
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for i in 0u64.. {
        let command = match i % 7 {
            0 if w.state().group(GroupId(1)).is_none() => Command::CreateGroup { objects: vec!["gear_a".into(), "gear_b".into()] },
            3 if w.state().group(GroupId(1)).is_some() => Command::ToggleMode { group: GroupId(1) },
            _ => Command::SetObjectPose {
                object: names[rng.random_range(0..names.len())].into(),
                pose: Pose::new(
                    DVec3::new(rng.random_range(0.2..0.6), rng.random_range(-0.4..0.4), rng.random_range(0.0..0.1)),
                    DQuat::from_rotation_z(rng.random_range(-3.0..3.0)),
                ),
            },
        };
        // frames are buffered: a crash may lose them, never an acknowledged edit
        let _ = w.append_frame(i, br#"{"hands":[]}"#);
        match w.submit(i * 11_111_111, &command) {
            Ok(ev) => {
                if writeln!(out, "ack {} {} {}", ev.seq, ev.state_hash, w.synced_len()).and_then(|_| out.flush()).is_err() {
                    break;
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                return std::process::ExitCode::FAILURE;
            }
        }
    }
    std::process::ExitCode::SUCCESS
}
