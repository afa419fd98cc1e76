//! Reopening a journal to go on appending, after a crash or a clean stop: every complete
//! record is carried into a fresh file at the same path, and appending continues from there.
//! No acknowledged (fsync'd) edit is lost.

use std::path::{Path, PathBuf};

use super::reader::{Completeness, Journal};
use super::writer::{JournalOptions, JournalWriter};
use super::JournalError;

/// What resuming kept.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ResumeReport {
    /// Edit events carried over.
    pub events_kept: u64,
    /// Raw frames carried over.
    pub frames_kept: u64,
    /// Raw frames after the last edit event that were dropped (see [`resume`]).
    pub frames_dropped: u64,
    /// Edit events after the last frame record that were dropped (see [`resume_committed_frames`]).
    pub events_dropped: u64,
    /// Whether the file was complete (finished) before.
    pub was_complete: bool,
}

/// What resuming does with the records after the last complete unit of work.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tail {
    KeepAll,
    DropFramesAfterLastEvent,
    DropEventsAfterLastFrame,
}

/// The side file that holds the old journal while it is rewritten.
pub fn resume_backup_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".resume");
    PathBuf::from(s)
}

/// Reopens the journal at `path` for appending. Every complete edit event is kept (so every
/// acknowledged edit survives); raw frames are kept up to the last edit event, and the ones
/// after it are dropped when `drop_frames_after_last_event` is set (the frame source resends
/// them, so that a frame never appears in the journal without the edits it caused).
///
/// The old file is first renamed to [`resume_backup_path`]; a resume that is itself cut off
/// is started again from that file, which is removed only once the new one is on disk.
/// Settings recorded in the old journal's metadata are kept; `resumed` counts the resumes.
pub fn resume(
    path: &Path,
    options: JournalOptions,
    drop_frames_after_last_event: bool,
) -> Result<(JournalWriter, ResumeReport), JournalError> {
    let tail = if drop_frames_after_last_event { Tail::DropFramesAfterLastEvent } else { Tail::KeepAll };
    resume_with(path, options, tail)
}

/// Reopens a journal written frame by frame with each frame's edit events *before* its frame
/// record (what the hierarchy process writes): the frame record commits the frame, and is
/// on disk before the frame is acknowledged. Everything up to the last frame record is kept;
/// edit events after it belong to a frame that was cut off before it was committed (never
/// acknowledged) and are dropped, so a frame is always in the journal with all of its edits
/// or with none (the frame source sends it again).
pub fn resume_committed_frames(path: &Path, options: JournalOptions) -> Result<(JournalWriter, ResumeReport), JournalError> {
    resume_with(path, options, Tail::DropEventsAfterLastFrame)
}

fn resume_with(path: &Path, mut options: JournalOptions, tail: Tail) -> Result<(JournalWriter, ResumeReport), JournalError> {
    let backup = resume_backup_path(path);
    if !backup.exists() {
        std::fs::rename(path, &backup).map_err(|e| io_err(path, e))?;
        sync_parent(path)?;
    }
    let journal = Journal::open_with(&backup, Completeness::AllowTruncated)?;
    for (k, v) in &journal.meta {
        if !matches!(
            k.as_str(),
            "format_version" | "tandem_version" | "scene_name" | "scene_hash" | "snapshot_interval" | "undo_depth" | "state_hash"
        ) {
            options.extra_metadata.insert(k.clone(), v.clone());
        }
    }
    if let Some(k) = journal.meta.get("snapshot_interval").and_then(|s| s.parse().ok()) {
        options.snapshot_interval = k;
    }
    let resumed = journal.meta.get("resumed").and_then(|s| s.parse::<u64>().ok()).unwrap_or(0) + 1;
    options.extra_metadata.insert("resumed".into(), resumed.to_string());
    let mut writer = JournalWriter::create(path, &journal.scene, options)?;
    let frames = journal.frames();
    let committed_end = match (tail, frames.last()) {
        (Tail::DropEventsAfterLastFrame, Some(last)) => last.offset,
        (Tail::DropEventsAfterLastFrame, None) => 0,
        _ => u64::MAX,
    };
    let mut fi = 0usize;
    let mut events_kept = 0u64;
    let mut events_dropped = 0u64;
    for le in journal.events() {
        if le.offset > committed_end {
            events_dropped += 1;
            continue;
        }
        while fi < frames.len() && frames[fi].offset < le.offset {
            writer.append_frame(frames[fi].time_ns, journal.message_bytes(&frames[fi]))?;
            fi += 1;
        }
        let ev = writer.append_edit(le.event.time_ns, &le.event.edit)?;
        if ev.state_hash != le.event.state_hash {
            return Err(JournalError::HashMismatch {
                path: backup.display().to_string(),
                seq: le.event.seq,
                offset: le.offset,
                recorded: le.event.state_hash.clone(),
                replayed: ev.state_hash,
            });
        }
        events_kept += 1;
    }
    let mut frames_kept = fi as u64;
    let mut frames_dropped = 0u64;
    if tail == Tail::DropFramesAfterLastEvent {
        frames_dropped = (frames.len() - fi) as u64;
    } else {
        for f in &frames[fi..] {
            writer.append_frame(f.time_ns, journal.message_bytes(f))?;
            frames_kept += 1;
        }
    }
    writer.sync()?;
    let was_complete = matches!(journal.end, super::ScanEnd::Complete);
    drop(journal);
    std::fs::remove_file(&backup).map_err(|e| io_err(&backup, e))?;
    sync_parent(path)?;
    Ok((writer, ResumeReport { events_kept, frames_kept, frames_dropped, events_dropped, was_complete }))
}

fn io_err(path: &Path, source: std::io::Error) -> JournalError {
    JournalError::Io { path: path.display().to_string(), source }
}

fn sync_parent(path: &Path) -> Result<(), JournalError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::File::open(parent)
        .and_then(|d| d.sync_all())
        .map_err(|e| JournalError::Io { path: parent.display().to_string(), source: e })
}
