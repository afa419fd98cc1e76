//! Tandem's hierarchy process as a library: the core that owns the journal (creates it from
//! a session, or resumes it after a crash), validates each frame's edit commands against the
//! state, appends accepted ones (fsync'd before the acknowledgement) and answers every frame.
//! The binary (`main.rs`) only moves messages between this core and iceoryx2.
//!
//! A frame is applied atomically: its accepted edit events are written first and its frame
//! record last, and the frame record (with the events before it) is fsync'd before the
//! acknowledgement goes out. The frame record commits the frame: resuming keeps everything up
//! to the last frame record and drops events after it (a frame cut off mid-way, never
//! acknowledged), so after a crash a frame is in the journal with all of its edits or none,
//! and the frame source sends it again.

use std::path::{Path, PathBuf};

use tandem_ipc_types::convert::{frame_commands, frame_record};
use tandem_ipc_types::{
    frame_kind, CommandResultWire, EditAckMsg, FrameMsg, HashText, ReasonText, SessionSpec, StateHeader, LAYOUT_VERSION,
};
use tandem_journal::journal::{resume_backup_path, resume_committed_frames};
use tandem_journal::journal::Durability;
use tandem_journal::journal::{StudyLabelError, StudyLabels};
use tandem_journal::{Edit, EditEvent, JournalError, JournalOptions, JournalWriter, Scene, State};

/// What the core could not do.
#[derive(Debug, thiserror::Error)]
pub enum HierarchyError {
    /// The journal failed.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// The session message's scene is unusable.
    #[error("the session from xr is unusable: {0}")]
    BadSession(#[source] tandem_journal::scene::SceneError),
    /// The study labels cannot be recorded, or disagree with the resumed journal's.
    #[error(transparent)]
    Study(#[from] StudyLabelError),
    /// A frame message is unusable.
    #[error("frame {frame}: {reason}")]
    BadFrame {
        /// The frame.
        frame: u64,
        /// Why.
        reason: String,
    },
}

/// What handling a frame message gave.
#[derive(Debug)]
pub struct Handled {
    /// The acknowledgement to send.
    pub ack: EditAckMsg,
    /// Whether the state changed (publish it).
    pub state_changed: bool,
    /// Whether an accepted edit was the export (publish the assembly spec).
    pub exported: bool,
    /// The events the frame's accepted commands became, in seq order (publish them).
    pub events: Vec<EditEvent>,
}

/// The journal owner.
#[derive(Debug)]
pub struct HierarchyCore {
    path: PathBuf,
    epoch: u64,
    writer: Option<JournalWriter>,
    scene: Option<Scene>,
    /// The final state and its hex hash, once the journal is finished.
    finished: Option<(State, String)>,
    /// The latest events of a resumed journal, for the event topic's history.
    resumed_events: Vec<EditEvent>,
    /// Study labels recorded in the journal's metadata (issue 24).
    study: StudyLabels,
}

impl HierarchyCore {
    /// A core for the journal at `path`; `epoch` names this instance in its messages.
    pub fn new(path: &Path, epoch: u64) -> HierarchyCore {
        HierarchyCore {
            path: path.to_path_buf(),
            epoch,
            writer: None,
            scene: None,
            finished: None,
            resumed_events: Vec::new(),
            study: StudyLabels::default(),
        }
    }

    /// Study labels for the session: recorded in the metadata of the journal [`Self::start`]
    /// creates; [`Self::resume`] refuses a journal that records other ones.
    pub fn set_study(&mut self, labels: StudyLabels) {
        self.study = labels;
    }

    /// Whether a journal (or an interrupted resume of one) is already at the path.
    pub fn journal_exists(&self) -> bool {
        self.path.exists() || resume_backup_path(&self.path).exists()
    }

    /// Resumes the journal at the path; returns what was kept.
    pub fn resume(&mut self) -> Result<tandem_journal::journal::ResumeReport, HierarchyError> {
        if !self.study.is_empty() && self.path.exists() {
            let j = tandem_journal::Journal::open_with(&self.path, tandem_journal::journal::Completeness::AllowTruncated)?;
            self.study.check_against(&j.study())?;
        }
        let options = JournalOptions { durability: Durability::Buffered, ..JournalOptions::default() };
        let (writer, report) = resume_committed_frames(&self.path, options)?;
        let j = tandem_journal::Journal::open_with(&self.path, tandem_journal::journal::Completeness::AllowTruncated)?;
        // the kept events only: those after the last frame record were dropped by the resume
        let kept = writer.state().seq;
        let events: Vec<EditEvent> =
            j.events().iter().map(|e| e.event.clone()).filter(|e| e.seq <= kept).collect();
        let from = events.len().saturating_sub(tandem_ipc_types::port::EVENT_QUEUE);
        self.resumed_events = events[from..].to_vec();
        self.scene = Some(j.scene);
        self.writer = Some(writer);
        Ok(report)
    }

    /// Creates the journal for a session.
    pub fn start(&mut self, spec: &SessionSpec) -> Result<(), HierarchyError> {
        let scene = Scene::try_from_json(&spec.scene_json).map_err(HierarchyError::BadSession)?;
        let options = JournalOptions {
            frame_schema: spec.frame_schema.clone(),
            extra_metadata: {
                let mut meta = spec.extra_metadata.clone();
                self.study.record(&mut meta);
                meta
            },
            // the core fsyncs once per frame, after the frame record (see the module docs)
            durability: Durability::Buffered,
            ..JournalOptions::default()
        };
        if let Some(dir) = self.path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| JournalError::Io { path: dir.display().to_string(), source: e })?;
        }
        self.writer = Some(JournalWriter::create(&self.path, &scene, options)?);
        self.scene = Some(scene);
        Ok(())
    }

    /// Whether the journal is open or finished (a session is under way or done).
    pub fn is_started(&self) -> bool {
        self.writer.is_some() || self.finished.is_some()
    }

    /// The scene, once started.
    pub fn scene(&self) -> Option<&Scene> {
        self.scene.as_ref()
    }

    /// The current state, once started.
    pub fn state(&self) -> Option<&State> {
        self.writer.as_ref().map(JournalWriter::state).or(self.finished.as_ref().map(|(s, _)| s))
    }

    /// Frames in the journal.
    pub fn frames_journaled(&self) -> u64 {
        match (&self.writer, &self.finished) {
            (Some(w), _) => w.frame_count(),
            (None, Some(_)) => u64::MAX,
            _ => 0,
        }
    }

    /// The latest events of the journal this core resumed (at most
    /// [`tandem_ipc_types::port::EVENT_QUEUE`], in seq order), to publish again after a
    /// restart: an observer that missed the ones accepted just before the crash gets them.
    pub fn resumed_events(&self) -> &[EditEvent] {
        &self.resumed_events
    }

    /// The current state's hash (hex): the journal writer keeps it (every acknowledgement
    /// carries it, and most frames change nothing, so it is never hashed again here).
    fn state_hash_hex(&self) -> Option<&str> {
        match (&self.writer, &self.finished) {
            (Some(w), _) => Some(w.state_hash_hex()),
            (None, Some((_, h))) => Some(h),
            _ => None,
        }
    }

    /// The header of the current state.
    pub fn state_header(&self) -> Option<StateHeader> {
        let hash = self.state_hash_hex()?;
        let s = self.state()?;
        Some(StateHeader {
            layout_version: LAYOUT_VERSION,
            epoch: self.epoch,
            seq: s.seq,
            frames_journaled: self.frames_journaled(),
            finished: u32::from(self.finished.is_some()),
            exported: u32::from(s.is_exported()),
            state_hash: HashText::lossy(hash),
        })
    }

    /// Handles one frame message. `None`: not the next frame (a duplicate or a gap; the
    /// sender resynchronises from the published state) or no session yet.
    pub fn handle(&mut self, msg: &FrameMsg) -> Result<Option<Handled>, HierarchyError> {
        let Some(writer) = self.writer.as_mut() else { return Ok(None) };
        let bad = |reason: String| HierarchyError::BadFrame { frame: msg.frame_index, reason };
        if msg.layout_version != LAYOUT_VERSION {
            return Err(bad(format!("layout version {} (ours is {LAYOUT_VERSION})", msg.layout_version)));
        }
        if msg.frame_index != writer.frame_count() + 1 {
            return Ok(None);
        }
        let mut ack = EditAckMsg { layout_version: LAYOUT_VERSION, epoch: self.epoch, frame_index: msg.frame_index, ..EditAckMsg::default() };
        let mut changed = false;
        let mut exported = false;
        let mut events = Vec::new();
        if msg.kind == frame_kind::END {
            if let Some(w) = self.writer.take() {
                let hash = w.state_hash_hex().to_owned();
                self.finished = Some((w.finish()?, hash));
            }
            ack.finished = 1;
            changed = true;
        } else {
            let commands = frame_commands(msg).map_err(|e| bad(e.to_string()))?;
            let n = commands.len();
            let record = frame_record(msg).try_to_json().map_err(|e| bad(e.to_string()))?;
            // the frame record, written after the frame's events, commits them; on disk before
            // the acknowledgement
            let results = writer.commit_frame(msg.frame.time_ns, &record, &commands)?;
            for (i, result) in results.into_iter().enumerate() {
                ack.results[i] = match result {
                    Ok(ev) => {
                        changed = true;
                        exported |= ev.edit == Edit::Export;
                        let seq = ev.seq;
                        events.push(ev);
                        CommandResultWire { accepted: 1, seq, ..CommandResultWire::default() }
                    }
                    Err(r) => CommandResultWire { accepted: 0, reason: ReasonText::lossy(&r.to_string()), ..CommandResultWire::default() },
                };
            }
            if changed {
                writer.sync()?;
            }
            ack.result_count = n as u32;
        }
        if let Some(hash) = self.state_hash_hex() {
            ack.state_hash = HashText::lossy(hash);
            ack.state_seq = self.state().map_or(0, |s| s.seq);
        }
        Ok(Some(Handled { ack, state_changed: changed, exported, events }))
    }

    /// Flushes buffered frames to disk (on a clean stop; the journal stays open for a resume).
    pub fn sync(&mut self) -> Result<(), HierarchyError> {
        if let Some(w) = self.writer.as_mut() {
            w.sync()?;
        }
        Ok(())
    }
}
