//! Appending to a journal: edit events are applied to the state first, written, flushed and
//! fsync'd before the call returns (the acknowledgement); frames are buffered.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{WriteOptions, Writer};

use super::format::*;
use super::JournalError;
use crate::event::{Command, Edit, EditEvent};
use crate::fault::Fault;
use crate::reducer::Rejection;
use crate::hierarchy::{State, UNDO_DEPTH};
use crate::scene::Scene;

/// Whether an edit is on disk before it is acknowledged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Flush and fsync after every edit event (the default; what the hierarchy process uses).
    Fsync,
    /// Leave edits in the write buffer (tests and benchmarks of the buffered path only).
    Buffered,
}

/// Settings recorded in the journal's metadata.
#[derive(Clone, Debug)]
pub struct JournalOptions {
    /// A snapshot after every this many events (0: none).
    pub snapshot_interval: u64,
    /// Durability of edit events.
    pub durability: Durability,
    /// JSON schema for the frame channel (name, schema text); a generic one if `None`.
    pub frame_schema: Option<String>,
    /// Extra key-value settings to record (seeds, tolerances, the script's name...).
    pub extra_metadata: BTreeMap<String, String>,
}

impl Default for JournalOptions {
    fn default() -> Self {
        Self {
            snapshot_interval: 256,
            durability: Durability::Fsync,
            frame_schema: None,
            extra_metadata: BTreeMap::new(),
        }
    }
}

/// An open journal being written. The state it holds is the fold of what it has written.
pub struct JournalWriter {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    sync: File,
    state: State,
    /// The hex hash of `state`, computed once per change (with the event that made it).
    state_hash: String,
    options: JournalOptions,
    edit_channel: u16,
    frame_channel: u16,
    snapshot_channel: u16,
    frames: u64,
    failed: Option<String>,
    /// The file's length when the last fsync returned: what is known to be on disk.
    synced_len: u64,
    /// [`Fault::JournalAckBeforeSync`] (tests only): acknowledge first, sync on the next append.
    ack_before_sync: bool,
    /// An acknowledged edit not yet synced (only with `ack_before_sync`).
    sync_pending: bool,
}

impl std::fmt::Debug for JournalWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JournalWriter").field("path", &self.path).field("seq", &self.state.seq).finish()
    }
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> JournalError + '_ {
    move |e| JournalError::Write { path: path.display().to_string(), reason: e.to_string() }
}

impl JournalWriter {
    /// Creates a new journal for a scene, replacing any file at `path`.
    pub fn create(path: &Path, scene: &Scene, options: JournalOptions) -> Result<JournalWriter, JournalError> {
        let io = |e: std::io::Error| JournalError::Io { path: path.display().to_string(), source: e };
        let file = File::create(path).map_err(io)?;
        let sync = file.try_clone().map_err(io)?;
        let merr = mcap_err(path);
        let opts = WriteOptions::new()
            .profile(PROFILE)
            .library(format!("tandem {}", env!("CARGO_PKG_VERSION")))
            .use_chunks(false)
            .compression(None);
        let mut w = opts.create(BufWriter::with_capacity(1 << 16, file)).map_err(&merr)?;
        let scene_json = scene
            .to_canonical_json()
            .map_err(|e| JournalError::Write { path: path.display().to_string(), reason: e.to_string() })?;
        let scene_hash = blake3::hash(scene_json.as_bytes()).to_hex().to_string();
        let mut meta = options.extra_metadata.clone();
        meta.insert("format_version".into(), FORMAT_VERSION.to_string());
        meta.insert("tandem_version".into(), env!("CARGO_PKG_VERSION").into());
        meta.insert("scene_name".into(), scene.name.clone());
        meta.insert("scene_hash".into(), scene_hash);
        meta.insert("snapshot_interval".into(), options.snapshot_interval.to_string());
        meta.insert("undo_depth".into(), UNDO_DEPTH.to_string());
        meta.insert("state_hash".into(), "blake3-canonical-v1".into());
        w.write_metadata(&Metadata { name: META_TANDEM.into(), metadata: meta }).map_err(&merr)?;
        let mut scene_meta = BTreeMap::new();
        scene_meta.insert("json".to_string(), scene_json);
        w.write_metadata(&Metadata { name: META_SCENE.into(), metadata: scene_meta }).map_err(&merr)?;
        let edit_schema = w.add_schema(EDIT_SCHEMA_NAME, "jsonschema", EDIT_SCHEMA.as_bytes()).map_err(&merr)?;
        let edit_channel = w.add_channel(edit_schema, EDIT_TOPIC, "json", &BTreeMap::new()).map_err(&merr)?;
        let frame_text = options.frame_schema.clone().unwrap_or_else(|| GENERIC_FRAME_SCHEMA.to_string());
        let frame_schema = w.add_schema(FRAME_SCHEMA_NAME, "jsonschema", frame_text.as_bytes()).map_err(&merr)?;
        let frame_channel = w.add_channel(frame_schema, FRAME_TOPIC, "json", &BTreeMap::new()).map_err(&merr)?;
        let snap_schema =
            w.add_schema(SNAPSHOT_SCHEMA_NAME, "jsonschema", SNAPSHOT_SCHEMA.as_bytes()).map_err(&merr)?;
        let snapshot_channel = w.add_channel(snap_schema, SNAPSHOT_TOPIC, "json", &BTreeMap::new()).map_err(&merr)?;
        let state = State::new(scene);
        let mut jw = JournalWriter {
            path: path.to_path_buf(),
            writer: Some(w),
            sync,
            state_hash: state.hash_hex(),
            state,
            options,
            edit_channel,
            frame_channel,
            snapshot_channel,
            frames: 0,
            failed: None,
            synced_len: 0,
            ack_before_sync: Fault::JournalAckBeforeSync.is_set(),
            sync_pending: false,
        };
        jw.sync_to_disk()?;
        Ok(jw)
    }

    /// The state after everything written so far.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The hex hash of [`Self::state`] (the one its last event carries), without hashing again.
    pub fn state_hash_hex(&self) -> &str {
        &self.state_hash
    }

    /// Where the journal is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames written so far.
    pub fn frame_count(&self) -> u64 {
        self.frames
    }

    /// The open writer and the journal's path (for errors), borrowed apart; nothing is
    /// allocated unless it fails (this runs once per frame).
    fn writer(&mut self) -> Result<(&mut Writer<BufWriter<File>>, &Path), JournalError> {
        match self.writer.as_mut() {
            Some(w) => Ok((w, &self.path)),
            None => Err(JournalError::Write {
                path: self.path.display().to_string(),
                reason: "the journal is already finished".into(),
            }),
        }
    }

    /// Bytes of the file known to be on disk: its length (after the flush) when the last
    /// fsync returned. With [`Durability::Fsync`], an acknowledged edit's record lies within
    /// them (the crash test checks this against the file).
    pub fn synced_len(&self) -> u64 {
        self.synced_len
    }

    fn sync_to_disk(&mut self) -> Result<(), JournalError> {
        let (w, path) = self.writer()?;
        w.flush().map_err(mcap_err(path))?;
        let io = |e: std::io::Error| JournalError::Io { path: self.path.display().to_string(), source: e };
        let len = self.sync.metadata().map_err(io)?.len();
        self.sync.sync_data().map_err(io)?;
        self.synced_len = len;
        self.sync_pending = false;
        Ok(())
    }

    fn write_message(&mut self, channel: u16, time_ns: u64, sequence: u32, data: &[u8]) -> Result<(), JournalError> {
        let header = MessageHeader { channel_id: channel, sequence, log_time: time_ns, publish_time: time_ns };
        let (w, path) = self.writer()?;
        w.write_to_known_channel(&header, data).map_err(mcap_err(path))
    }

    /// Validates an edit against the state and, if accepted, appends it; with
    /// [`Durability::Fsync`] it is on disk when this returns. A rejection writes nothing.
    pub fn append_edit(&mut self, time_ns: u64, edit: &Edit) -> Result<EditEvent, JournalError> {
        self.check_usable()?;
        self.state.try_apply(edit).map_err(JournalError::Rejected)?;
        self.commit(time_ns, edit.clone())
    }

    /// Decides a command (assigning ids), then appends it like [`Self::append_edit`].
    pub fn submit(&mut self, time_ns: u64, command: &Command) -> Result<EditEvent, JournalError> {
        self.check_usable()?;
        let edit = self.state.decide(command).map_err(JournalError::Rejected)?;
        self.state.try_apply(&edit).map_err(JournalError::Rejected)?;
        self.commit(time_ns, edit)
    }

    fn check_usable(&self) -> Result<(), JournalError> {
        match &self.failed {
            Some(reason) => Err(JournalError::Write {
                path: self.path.display().to_string(),
                reason: format!("an earlier write failed ({reason}); recover the journal and reopen it"),
            }),
            None => Ok(()),
        }
    }

    /// Writes the event for an edit already applied to the state. If writing fails the state
    /// is ahead of the file, so the writer refuses all further appends.
    fn commit(&mut self, time_ns: u64, edit: Edit) -> Result<EditEvent, JournalError> {
        self.state_hash = self.state.hash_hex();
        let event = EditEvent { seq: self.state.seq, time_ns, edit, state_hash: self.state_hash.clone() };
        let result = self.write_event(time_ns, &event);
        if let Err(e) = &result {
            self.failed = Some(e.to_string());
        }
        result.map(|()| event)
    }

    fn write_event(&mut self, time_ns: u64, event: &EditEvent) -> Result<(), JournalError> {
        if self.sync_pending {
            self.sync_to_disk()?;
        }
        let data = serde_json::to_vec(event)
            .map_err(|e| JournalError::Write { path: self.path.display().to_string(), reason: e.to_string() })?;
        self.write_message(self.edit_channel, time_ns, event.seq as u32, &data)?;
        let k = self.options.snapshot_interval;
        if k > 0 && self.state.seq.is_multiple_of(k) {
            self.write_snapshot(time_ns)?;
        }
        if self.options.durability == Durability::Fsync {
            if self.ack_before_sync {
                self.sync_pending = true;
            } else {
                self.sync_to_disk()?;
            }
        }
        Ok(())
    }

    /// Writes a snapshot of the current state now.
    pub fn write_snapshot(&mut self, time_ns: u64) -> Result<(), JournalError> {
        let snap = super::Snapshot { seq: self.state.seq, state_hash: self.state_hash.clone(), state: self.state.clone() };
        let data = serde_json::to_vec(&snap)
            .map_err(|e| JournalError::Write { path: self.path.display().to_string(), reason: e.to_string() })?;
        self.write_message(self.snapshot_channel, time_ns, self.state.seq as u32, &data)
    }

    /// Writes one controller frame: its commands submitted in order (each accepted one an edit
    /// event), then its frame record `frame_json`, which commits them (a resume keeps a frame's
    /// events only with its record, docs/journal.md). The one path by which `tandem run` and
    /// the hierarchy write a frame, so the one-process and the multi-process journals of a
    /// script are the same bytes. A refused command is its [`Rejection`] in the result (written
    /// nothing); any other failure is the error, and the frame record is then not written.
    pub fn commit_frame<'c>(
        &mut self,
        time_ns: u64,
        frame_json: &[u8],
        commands: impl IntoIterator<Item = &'c Command>,
    ) -> Result<Vec<Result<EditEvent, Rejection>>, JournalError> {
        let mut results = Vec::new();
        for command in commands {
            results.push(match self.submit(time_ns, command) {
                Ok(event) => Ok(event),
                Err(JournalError::Rejected(r)) => Err(r),
                Err(e) => return Err(e),
            });
        }
        self.append_frame(time_ns, frame_json)?;
        Ok(results)
    }

    /// Appends one raw controller frame (JSON), buffered: a crash may lose the buffered tail.
    /// A frame with commands goes through [`Self::commit_frame`].
    pub fn append_frame(&mut self, time_ns: u64, frame_json: &[u8]) -> Result<(), JournalError> {
        self.frames += 1;
        self.write_message(self.frame_channel, time_ns, self.frames as u32, frame_json)
    }

    /// Flushes buffered frames and fsyncs.
    pub fn sync(&mut self) -> Result<(), JournalError> {
        self.sync_to_disk()
    }

    /// Writes the summary and footer and syncs; the journal is then complete.
    pub fn finish(mut self) -> Result<State, JournalError> {
        let path = self.path.clone();
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(mcap_err(&path))?;
            drop(w);
        }
        self.sync.sync_all().map_err(|e| JournalError::Io { path: path.display().to_string(), source: e })?;
        Ok(self.state.clone())
    }
}
