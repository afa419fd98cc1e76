//! Recovery of a journal cut off by a crash: a linear scan keeps every complete record, and a
//! clean, complete journal is written from them.

use std::path::Path;

use super::reader::{Completeness, Journal};
use super::writer::{Durability, JournalOptions, JournalWriter};
use super::JournalError;

/// What recovery kept and lost.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecoveryReport {
    /// Edit events kept (all complete ones that replay).
    pub events_kept: u64,
    /// Raw frames kept.
    pub frames_kept: u64,
    /// Bytes after the last complete record (dropped).
    pub bytes_lost: u64,
    /// Edit events that were complete on disk but did not replay (0 unless the file was also damaged).
    pub events_dropped: u64,
    /// Whether the input was already complete.
    pub was_complete: bool,
    /// Why the input ended where it did.
    pub reason: Option<String>,
}

/// Reads `input` leniently and writes a complete journal to `output` (which must differ).
pub fn recover(input: &Path, output: &Path) -> Result<RecoveryReport, JournalError> {
    if input == output {
        return Err(JournalError::Write {
            path: output.display().to_string(),
            reason: "recover writes a new file: give an output path other than the input".into(),
        });
    }
    let journal = Journal::open_with(input, Completeness::AllowTruncated)?;
    let file_len = std::fs::metadata(input)
        .map_err(|e| JournalError::Io { path: input.display().to_string(), source: e })?
        .len();
    let mut options = JournalOptions { durability: Durability::Buffered, ..JournalOptions::default() };
    if let Some(k) = journal.meta.get("snapshot_interval").and_then(|s| s.parse().ok()) {
        options.snapshot_interval = k;
    }
    for (k, v) in &journal.meta {
        if !matches!(
            k.as_str(),
            "format_version" | "tandem_version" | "scene_name" | "scene_hash" | "snapshot_interval" | "undo_depth" | "state_hash"
        ) {
            options.extra_metadata.insert(k.clone(), v.clone());
        }
    }
    options.extra_metadata.insert("recovered_from".into(), input.display().to_string());
    let mut writer = JournalWriter::create(output, &journal.scene, options)?;
    let mut kept = 0u64;
    // interleave frames and edits in file order so that the recovered file reads the same
    let frames = journal.frames();
    let mut fi = 0usize;
    let mut dropped = 0u64;
    let mut frames_kept = 0u64;
    for le in journal.events() {
        while fi < frames.len() && frames[fi].offset < le.offset {
            writer.append_frame(frames[fi].time_ns, journal.message_bytes(&frames[fi]))?;
            frames_kept += 1;
            fi += 1;
        }
        match writer.append_edit(le.event.time_ns, &le.event.edit) {
            Ok(ev) if ev.state_hash == le.event.state_hash => kept += 1,
            Ok(_) | Err(JournalError::Rejected(_)) => {
                // the rest cannot be trusted either: the state has diverged from the record
                dropped = journal.len() - kept;
                break;
            }
            Err(e) => return Err(e),
        }
    }
    if dropped == 0 {
        for f in &frames[fi..] {
            writer.append_frame(f.time_ns, journal.message_bytes(f))?;
            frames_kept += 1;
        }
    }
    writer.finish()?;
    let (was_complete, reason) = match &journal.end {
        super::ScanEnd::Complete => (true, None),
        super::ScanEnd::Truncated { reason, .. } => (false, Some(reason.clone())),
    };
    Ok(RecoveryReport {
        events_kept: kept,
        frames_kept,
        bytes_lost: file_len - journal.valid_len,
        events_dropped: dropped,
        was_complete,
        reason,
    })
}
