//! `tandem journal log|verify|recover`.

use std::path::PathBuf;
use std::process::ExitCode;

use tandem_journal::journal::{recover, Completeness};
use tandem_journal::{Journal, JournalError};

use super::{exit, progress};

/// Subcommands of `tandem journal`.
#[derive(Debug, clap::Subcommand)]
pub enum JournalCommand {
    /// One readable line per event.
    Log {
        /// The journal (.mcap).
        journal: PathBuf,
    },
    /// Exit 0 when the journal is intact and replays to the hashes it records; 4 when it is
    /// damaged or does not replay; 1 when it cannot be read.
    Verify {
        /// The journal (.mcap).
        journal: PathBuf,
    },
    /// Write a copy of a journal with a Foxglove 3D scene (`/tandem/scene`, foxglove.SceneUpdate:
    /// objects, hulls, rays, the plan's tool paths) for Foxglove's 3D panel; the input is not
    /// touched.
    Foxglove(super::foxglove::Args),
    /// Write a clean journal of every complete record of a cut-off or damaged one.
    Recover {
        /// The damaged journal.
        input: PathBuf,
        /// Where to write the clean journal.
        output: PathBuf,
    },
}

/// Runs a `tandem journal` subcommand.
pub fn run(command: JournalCommand) -> anyhow::Result<ExitCode> {
    match command {
        JournalCommand::Log { journal } => {
            let bar = progress::spinner(format!("reading {}", journal.display()));
            let j = Journal::open_with(&journal, Completeness::AllowTruncated)?;
            bar.finish_and_clear();
            println!("# {} — scene {} ({} events, {} frames)", journal.display(), j.scene.name, j.len(), j.frames().len());
            let study = j.study();
            if !study.is_empty() {
                println!("# study: {study}");
            }
            for le in j.events() {
                let e = &le.event;
                println!(
                    "{:>6}  {:>10.3} s  {}  [{}]",
                    e.seq,
                    e.time_ns as f64 * 1e-9,
                    e.edit,
                    &e.state_hash[..12.min(e.state_hash.len())]
                );
            }
            if let tandem_journal::journal::ScanEnd::Truncated { offset, reason } = &j.end {
                println!("# cut off at byte {offset}: {reason} (run `tandem journal recover`)");
            }
            Ok(ExitCode::SUCCESS)
        }
        JournalCommand::Verify { journal } => {
            let bar = progress::spinner(format!("verifying {}", journal.display()));
            // a file that cannot be read is an error (1); one that is damaged or does not
            // replay fails the check (4)
            let checked = |e: JournalError| match e {
                JournalError::Io { .. } => anyhow::Error::new(e),
                e => exit::check_failed(e.to_string()),
            };
            let j = Journal::open(&journal).map_err(checked)?;
            let report = j.verify().map_err(checked)?;
            // a journal with raw frames must also replay from its input
            bar.set_message(format!("replaying the frames of {}", journal.display()));
            let frames = if j.frames().is_empty() {
                None
            } else {
                Some(tandem_xr::replay::check_frames(&j).map_err(|e| exit::check_failed(e.to_string()))?)
            };
            bar.finish_and_clear();
            println!(
                "{}: ok — {} events replay to their recorded hashes, {} snapshots match, {} frames, data CRC {}; final state {}",
                journal.display(),
                report.events,
                report.snapshots,
                report.frames,
                if report.crc_checked { "checked" } else { "not recorded" },
                report.final_hash
            );
            if let Some(f) = frames {
                println!("  and its {} frames replay through the grammar to the same {} events", f.frames, f.events);
            }
            Ok(ExitCode::SUCCESS)
        }
        JournalCommand::Foxglove(args) => super::foxglove::run(args),
        JournalCommand::Recover { input, output } => {
            let bar = progress::spinner(format!("recovering {}", input.display()));
            let r = recover(&input, &output)?;
            bar.finish_and_clear();
            println!(
                "{} → {}: kept {} events and {} frames; lost {} bytes{}{}",
                input.display(),
                output.display(),
                r.events_kept,
                r.frames_kept,
                r.bytes_lost,
                match &r.reason {
                    Some(why) => format!(" ({why})"),
                    None => " (the input was complete)".into(),
                },
                if r.events_dropped > 0 {
                    format!("; {} complete events did not replay and were dropped", r.events_dropped)
                } else {
                    String::new()
                }
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
