//! Reading a journal: every record is located and checked, edit events are decoded, and the
//! hierarchy at any seq is rebuilt from the nearest snapshot (time travel).

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;

use mcap::records::Record;

use super::format::*;
use super::scan::{scan, ScanEnd};
use super::{JournalError, Snapshot};
use crate::event::EditEvent;
use crate::hierarchy::State;
use crate::scene::Scene;

/// An edit event and where it lies in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct LocatedEvent {
    /// Byte offset of its MCAP record.
    pub offset: u64,
    /// The event.
    pub event: EditEvent,
}

/// A message on a channel this journal does not interpret (derived outputs, frames).
#[derive(Clone, Debug, PartialEq)]
pub struct RawMessage {
    /// Byte offset of its MCAP record.
    pub offset: u64,
    /// Its log time in nanoseconds.
    pub time_ns: u64,
    data: Range<usize>,
}

/// Whether reading accepts a file that was cut off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Completeness {
    /// A cut-off file is an error that tells the user to recover it.
    RequireComplete,
    /// Read every complete record of a cut-off file (for recovery).
    AllowTruncated,
}

/// A journal read into memory.
#[derive(Debug)]
pub struct Journal {
    name: String,
    bytes: Vec<u8>,
    /// The `tandem` metadata record: versions and settings.
    pub meta: BTreeMap<String, String>,
    /// The scene the journal starts from.
    pub scene: Scene,
    events: Vec<LocatedEvent>,
    snapshots: Vec<(u64, u64, Range<usize>)>,
    frames: Vec<RawMessage>,
    /// How the file ended.
    pub end: ScanEnd,
    /// Byte length of the complete records (the whole file when complete).
    pub valid_len: u64,
    /// The data section CRC as (recorded, computed), when the file records one.
    pub data_crc: Option<(u32, u32)>,
}

struct ChannelInfo {
    topic: String,
    schema_name: String,
    schema_encoding: String,
    message_encoding: String,
}

impl Journal {
    /// Reads and checks a journal file.
    pub fn open(path: &Path) -> Result<Journal, JournalError> {
        Self::open_with(path, Completeness::RequireComplete)
    }

    /// Reads a journal file, optionally accepting a cut-off one.
    pub fn open_with(path: &Path, completeness: Completeness) -> Result<Journal, JournalError> {
        let bytes =
            std::fs::read(path).map_err(|e| JournalError::Io { path: path.display().to_string(), source: e })?;
        Self::from_bytes(bytes, &path.display().to_string(), completeness)
    }

    /// Parses a journal held in memory; `name` is used in error messages.
    pub fn from_bytes(bytes: Vec<u8>, name: &str, completeness: Completeness) -> Result<Journal, JournalError> {
        let corrupt = |offset: u64, reason: String| JournalError::Corrupt { path: name.to_string(), offset, reason };
        let scanned = scan(&bytes).map_err(|reason| corrupt(0, reason))?;
        if let (ScanEnd::Truncated { offset, reason }, Completeness::RequireComplete) = (&scanned.end, completeness) {
            return Err(JournalError::Truncated { path: name.to_string(), offset: *offset, reason: reason.clone() });
        }
        let valid_len = match &scanned.end {
            ScanEnd::Complete => bytes.len() as u64,
            ScanEnd::Truncated { offset, .. } => *offset,
        };
        let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
        let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
        let mut meta = None;
        let mut scene_json = None;
        let mut edit_messages: Vec<(u64, Range<usize>)> = Vec::new();
        let mut snapshots = Vec::new();
        let mut frames = Vec::new();
        let mut data_crc = None;
        let mut saw_header = false;
        let base = bytes.as_ptr() as usize;
        for rec in &scanned.records {
            match &rec.record {
                Record::Header(h) => {
                    if h.profile != PROFILE {
                        return Err(corrupt(
                            rec.offset,
                            format!("its MCAP profile is {:?}, not {PROFILE:?}: not a Tandem journal", h.profile),
                        ));
                    }
                    saw_header = true;
                }
                Record::Metadata(m) if m.name == META_TANDEM => meta = Some((rec.offset, m.metadata.clone())),
                Record::Metadata(m) if m.name == META_SCENE => {
                    scene_json = Some((rec.offset, m.metadata.get("json").cloned().unwrap_or_default()))
                }
                Record::Schema { header, .. } => {
                    schemas.insert(header.id, (header.name.clone(), header.encoding.clone()));
                }
                Record::Channel(c) => {
                    let (schema_name, schema_encoding) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    channels.insert(
                        c.id,
                        ChannelInfo {
                            topic: c.topic.clone(),
                            schema_name,
                            schema_encoding,
                            message_encoding: c.message_encoding.clone(),
                        },
                    );
                    check_channel_schema(channels.get(&c.id), rec.offset, name)?;
                }
                Record::Message { header, data } => {
                    let ch = channels.get(&header.channel_id).ok_or_else(|| {
                        corrupt(rec.offset, format!("a message names channel {} that was never declared", header.channel_id))
                    })?;
                    let start = data.as_ptr() as usize - base;
                    let range = start..start + data.len();
                    match ch.topic.as_str() {
                        EDIT_TOPIC => edit_messages.push((rec.offset, range)),
                        SNAPSHOT_TOPIC => snapshots.push((u64::from(header.sequence), rec.offset, range)),
                        FRAME_TOPIC => frames.push(RawMessage { offset: rec.offset, time_ns: header.log_time, data: range }),
                        _ => {}
                    }
                }
                Record::DataEnd(d) if d.data_section_crc != 0 => {
                    let computed = crc32fast::hash(&bytes[..rec.offset as usize]);
                    data_crc = Some((d.data_section_crc, computed));
                }
                _ => {}
            }
        }
        let events = decode_events(&bytes, &edit_messages, name)?;
        if !saw_header {
            return Err(corrupt(8, "it has no MCAP header record".into()));
        }
        let (meta_offset, meta) =
            meta.ok_or_else(|| corrupt(8, format!("it has no {META_TANDEM:?} metadata record: not a Tandem journal")))?;
        let version = meta.get("format_version").map(String::as_str).unwrap_or("");
        if version != FORMAT_VERSION.to_string() {
            return Err(corrupt(
                meta_offset,
                format!("journal format version {version:?} is not supported (this build reads {FORMAT_VERSION})"),
            ));
        }
        let (scene_offset, scene_json) =
            scene_json.ok_or_else(|| corrupt(meta_offset, format!("it has no {META_SCENE:?} record with the scene")))?;
        let scene = Scene::try_from_json(&scene_json)
            .map_err(|e| corrupt(scene_offset, format!("the recorded scene is unusable: {e}")))?;
        let scene_hash = blake3::hash(scene_json.as_bytes()).to_hex().to_string();
        if meta.get("scene_hash") != Some(&scene_hash) {
            return Err(corrupt(scene_offset, "the recorded scene does not match its recorded hash".into()));
        }
        // snapshots carry the seq they follow in the MCAP sequence field (mod 2^32); fix up
        let mut fixed = Vec::with_capacity(snapshots.len());
        let mut ei = 0usize;
        for (seq32, offset, range) in snapshots {
            while ei < events.len() && events[ei].offset < offset {
                ei += 1;
            }
            let seq = ei as u64; // events before this snapshot in the file
            if seq as u32 != seq32 as u32 {
                return Err(corrupt(offset, format!("a snapshot claims seq {seq32} but follows {seq} events")));
            }
            fixed.push((seq, offset, range));
        }
        let end = scanned.end.clone();
        drop(scanned);
        Ok(Journal { name: name.to_string(), bytes, meta, scene, events, snapshots: fixed, frames, end, valid_len, data_crc })
    }

    /// The file name used in messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Every edit event, in order.
    pub fn events(&self) -> &[LocatedEvent] {
        &self.events
    }

    /// The number of edit events (the last seq).
    pub fn len(&self) -> u64 {
        self.events.len() as u64
    }

    /// Whether there are no edit events.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// The raw controller frames, in order.
    pub fn frames(&self) -> &[RawMessage] {
        &self.frames
    }

    /// The bytes of a raw message.
    pub fn message_bytes(&self, m: &RawMessage) -> &[u8] {
        &self.bytes[m.data.clone()]
    }

    /// Seqs at which the file holds snapshots.
    pub fn snapshot_seqs(&self) -> Vec<u64> {
        self.snapshots.iter().map(|s| s.0).collect()
    }

    /// The state before any event.
    pub fn initial_state(&self) -> State {
        State::new(&self.scene)
    }

    fn apply_events(&self, mut state: State, upto: u64, check_hashes: bool) -> Result<State, JournalError> {
        for le in &self.events[state.seq as usize..upto as usize] {
            state.try_apply(&le.event.edit).map_err(|rejection| JournalError::ReplayRejected {
                path: self.name.clone(),
                seq: le.event.seq,
                offset: le.offset,
                rejection,
            })?;
            if check_hashes {
                let replayed = state.hash_hex();
                if replayed != le.event.state_hash {
                    return Err(JournalError::HashMismatch {
                        path: self.name.clone(),
                        seq: le.event.seq,
                        offset: le.offset,
                        recorded: le.event.state_hash.clone(),
                        replayed,
                    });
                }
            }
        }
        Ok(state)
    }

    /// Folds every event from the initial state, checking each recorded hash.
    pub fn replay(&self) -> Result<State, JournalError> {
        self.apply_events(self.initial_state(), self.len(), true)
    }

    /// Folds every event without checking hashes (the fastest rebuild).
    pub fn rebuild(&self) -> Result<State, JournalError> {
        self.apply_events(self.initial_state(), self.len(), false)
    }

    fn decode_snapshot(&self, index: usize) -> Result<State, JournalError> {
        let (seq, offset, range) = &self.snapshots[index];
        let corrupt = |reason: String| JournalError::Corrupt { path: self.name.clone(), offset: *offset, reason };
        let snap: Snapshot = serde_json::from_slice(&self.bytes[range.clone()])
            .map_err(|e| corrupt(format!("the snapshot after event {seq} does not decode: {e}")))?;
        let mut state = snap.state;
        state.rebuild_name_index();
        if state.seq != *seq || state.hash_hex() != snap.state_hash {
            return Err(corrupt(format!("the snapshot after event {seq} does not match its own hash")));
        }
        if *seq > 0 && self.events[*seq as usize - 1].event.state_hash != snap.state_hash {
            return Err(corrupt(format!("the snapshot after event {seq} disagrees with event {seq}'s hash")));
        }
        Ok(state)
    }

    /// The hierarchy right after event `seq` (0: before any), from the nearest snapshot.
    pub fn state_at(&self, seq: u64) -> Result<State, JournalError> {
        if seq > self.len() {
            return Err(JournalError::NoSuchSeq { path: self.name.clone(), seq, last: self.len() });
        }
        let idx = self.snapshots.partition_point(|s| s.0 <= seq);
        let start = if idx == 0 { self.initial_state() } else { self.decode_snapshot(idx - 1)? };
        self.apply_events(start, seq, false)
    }

    /// Checks everything: completeness, CRC, every event replays to its recorded hash, and
    /// every snapshot equals the replayed state at its seq.
    pub fn verify(&self) -> Result<VerifyReport, JournalError> {
        if let ScanEnd::Truncated { offset, reason } = &self.end {
            return Err(JournalError::Truncated { path: self.name.clone(), offset: *offset, reason: reason.clone() });
        }
        if let Some((recorded, computed)) = self.data_crc {
            if recorded != computed {
                return Err(JournalError::Corrupt {
                    path: self.name.clone(),
                    offset: 0,
                    reason: format!(
                        "the data section CRC is {computed:#010x}, but the file records {recorded:#010x}: bytes were changed"
                    ),
                });
            }
        }
        let mut state = self.initial_state();
        for i in 0..self.snapshots.len() {
            let seq = self.snapshots[i].0;
            state = self.apply_events(state, seq, true)?;
            let snap = self.decode_snapshot(i)?;
            if snap != state {
                return Err(JournalError::Corrupt {
                    path: self.name.clone(),
                    offset: self.snapshots[i].1,
                    reason: format!("the snapshot after event {seq} differs from the replayed state"),
                });
            }
        }
        let state = self.apply_events(state, self.len(), true)?;
        Ok(VerifyReport {
            events: self.len(),
            frames: self.frames.len() as u64,
            snapshots: self.snapshots.len() as u64,
            final_hash: state.hash_hex(),
            crc_checked: self.data_crc.is_some(),
        })
    }
}

/// What `verify` checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VerifyReport {
    /// Edit events replayed.
    pub events: u64,
    /// Raw frames present.
    pub frames: u64,
    /// Snapshots compared.
    pub snapshots: u64,
    /// The final state hash.
    pub final_hash: String,
    /// Whether a data-section CRC was checked.
    pub crc_checked: bool,
}

/// Decodes edit events on all cores (JSON decoding dominates reading a journal), then checks
/// that their seqs run 1, 2, 3...
fn decode_events(bytes: &[u8], messages: &[(u64, Range<usize>)], name: &str) -> Result<Vec<LocatedEvent>, JournalError> {
    let decode = |chunk: &[(u64, Range<usize>)]| -> Result<Vec<LocatedEvent>, (u64, String)> {
        chunk
            .iter()
            .map(|(offset, range)| {
                serde_json::from_slice::<EditEvent>(&bytes[range.clone()])
                    .map(|event| LocatedEvent { offset: *offset, event })
                    .map_err(|e| (*offset, e.to_string()))
            })
            .collect()
    };
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).min(8);
    let parts: Vec<Result<Vec<LocatedEvent>, (u64, String)>> = if threads > 1 && messages.len() >= 4096 {
        let chunk = messages.len().div_ceil(threads);
        std::thread::scope(|scope| {
            let handles: Vec<_> = messages.chunks(chunk).map(|c| scope.spawn(move || decode(c))).collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err((0, "a decoding thread panicked".into()))))
                .collect()
        })
    } else {
        vec![decode(messages)]
    };
    let mut events = Vec::with_capacity(messages.len());
    for part in parts {
        match part {
            Ok(v) => events.extend(v),
            Err((offset, reason)) => {
                let n = messages.partition_point(|m| m.0 < offset) + 1;
                return Err(JournalError::Corrupt {
                    path: name.to_string(),
                    offset,
                    reason: format!("edit event #{n} does not decode: {reason}"),
                });
            }
        }
    }
    for (i, le) in events.iter().enumerate() {
        if le.event.seq != i as u64 + 1 {
            return Err(JournalError::Corrupt {
                path: name.to_string(),
                offset: le.offset,
                reason: format!("edit event has seq {}, expected {} (events must be consecutive)", le.event.seq, i + 1),
            });
        }
    }
    Ok(events)
}

fn check_channel_schema(ch: Option<&ChannelInfo>, offset: u64, name: &str) -> Result<(), JournalError> {
    let Some(ch) = ch else { return Ok(()) };
    let expected = match ch.topic.as_str() {
        EDIT_TOPIC => EDIT_SCHEMA_NAME,
        SNAPSHOT_TOPIC => SNAPSHOT_SCHEMA_NAME,
        FRAME_TOPIC => FRAME_SCHEMA_NAME,
        _ => return Ok(()),
    };
    if ch.schema_name != expected || ch.schema_encoding != "jsonschema" || ch.message_encoding != "json" {
        return Err(JournalError::WrongSchema {
            path: name.to_string(),
            offset,
            topic: ch.topic.clone(),
            found: format!("{:?} ({}, messages {})", ch.schema_name, ch.schema_encoding, ch.message_encoding),
            expected: format!("{expected:?} (jsonschema, messages json)"),
        });
    }
    Ok(())
}
