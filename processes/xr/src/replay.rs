//! Replaying a journal's raw frames through the grammar: every frame is interpreted against
//! the state version it records, the commands are applied in order, and the edits must be
//! exactly the journal's events (edit, time and state hash), no more and no fewer.

use tandem_journal::{Edit, Journal, Rejection, State};

use tandem_journal::frame::{ControllerFrame, FrameRecord};
use crate::geometry::SceneGeometry;
use crate::grammar::{Grammar, GrammarSettings, IssuedCommand};
use crate::session::META_GRAMMAR_SETTINGS;

/// Why the frames do not reproduce the events.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The metadata lacks or garbles the grammar settings.
    #[error("{path}: {reason}")]
    Settings {
        /// The journal.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A frame record does not decode.
    #[error("{path}: frame {index} (byte {offset}) does not decode: {source}")]
    Frame {
        /// The journal.
        path: String,
        /// 0-based frame index.
        index: usize,
        /// Byte offset.
        offset: u64,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A frame names a state version the journal does not have.
    #[error("{path}: frame {index} was interpreted against seq {seq}, which the journal does not reach")]
    BadSeq {
        /// The journal.
        path: String,
        /// 0-based frame index.
        index: usize,
        /// The seq.
        seq: u64,
    },
    /// Replay yields an edit the journal does not record (or a different one).
    #[error(
        "{path}: frame {index} at {time_s:.4} s yields {replayed} as event {seq}, but the journal records {recorded}"
    )]
    Mismatch {
        /// The journal.
        path: String,
        /// 0-based frame index.
        index: usize,
        /// Frame time in seconds.
        time_s: f64,
        /// The seq.
        seq: u64,
        /// What replay produced.
        replayed: String,
        /// What the journal has.
        recorded: String,
    },
    /// The frames produce fewer events than the journal has.
    #[error("{path}: the frames reproduce {replayed} events, but the journal has {recorded}")]
    Missing {
        /// The journal.
        path: String,
        /// Produced.
        replayed: u64,
        /// Recorded.
        recorded: u64,
    },
    /// The scene's geometry is unusable.
    #[error("{path}: {source}")]
    Geometry {
        /// The journal.
        path: String,
        /// Why.
        #[source]
        source: crate::geometry::GeometryPrepError,
    },
}

/// What the replay checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramesReport {
    /// Frames replayed.
    pub frames: u64,
    /// Events reproduced.
    pub events: u64,
    /// Commands refused during replay (as they were in the session).
    pub refused: u64,
}

/// One command the grammar issued during a replay, and what became of it.
#[derive(Debug)]
pub struct ReplayedCommand<'a> {
    /// 0-based frame index.
    pub frame_index: usize,
    /// The frame that completed the gesture.
    pub frame: &'a ControllerFrame,
    /// The command, its rule and hand.
    pub issued: &'a IssuedCommand,
    /// The recorded edit it became, or why it was refused (refusals are not events: replaying
    /// the frames is how they are found).
    pub outcome: Result<&'a Edit, &'a Rejection>,
}

/// Replays the raw frames through the grammar and checks they reproduce the events exactly.
pub fn check_frames(journal: &Journal) -> Result<FramesReport, ReplayError> {
    replay_frames(journal, |_| {})
}

/// [`check_frames`], calling `visit` for every command the grammar issues, accepted or refused.
pub fn replay_frames(journal: &Journal, mut visit: impl FnMut(&ReplayedCommand<'_>)) -> Result<FramesReport, ReplayError> {
    let path = journal.name().to_string();
    let settings: GrammarSettings = match journal.meta.get(META_GRAMMAR_SETTINGS) {
        Some(json) => serde_json::from_str(json).map_err(|e| ReplayError::Settings {
            path: path.clone(),
            reason: format!("the recorded grammar settings do not decode: {e}"),
        })?,
        None => {
            return Err(ReplayError::Settings {
                path,
                reason: format!("the journal has frames but no {META_GRAMMAR_SETTINGS:?} metadata"),
            })
        }
    };
    // the session's hull rule and padding, as recorded
    let padding = tandem_hull::padding_from_metadata(&journal.meta, &journal.scene)
        .map_err(|e| ReplayError::Settings { path: path.clone(), reason: e.to_string() })?;
    let geometry = SceneGeometry::try_with_padding(&journal.scene, padding)
        .map_err(|source| ReplayError::Geometry { path: path.clone(), source })?;
    let mut grammar = Grammar::new(geometry, settings);
    let recorded = journal.events();
    let mut current: State = journal.initial_state();
    let mut view: State = current.clone();
    let mut refused = 0u64;
    for (index, m) in journal.frames().iter().enumerate() {
        let record: FrameRecord = serde_json::from_slice(journal.message_bytes(m)).map_err(|source| ReplayError::Frame {
            path: path.clone(),
            index,
            offset: m.offset,
            source,
        })?;
        let seq = record.state_seq;
        if seq > recorded.len() as u64 {
            return Err(ReplayError::BadSeq { path, index, seq });
        }
        if seq < view.seq {
            view = journal.state_at(seq).map_err(|_| ReplayError::BadSeq { path: path.clone(), index, seq })?;
        }
        while view.seq < seq {
            let edit = &recorded[view.seq as usize].event.edit;
            view.try_apply(edit).map_err(|_| ReplayError::BadSeq { path: path.clone(), index, seq })?;
        }
        let frame = record.frame;
        let out = grammar.step(&frame, &view);
        for issued in &out.commands {
            match current.try_command(&issued.command) {
                Ok((edit, next)) => {
                    let want = recorded.get(current.seq as usize);
                    let hash = next.hash_hex();
                    let same = want.is_some_and(|w| {
                        w.event.edit == edit && w.event.time_ns == frame.time_ns && w.event.state_hash == hash
                    });
                    if !same {
                        return Err(ReplayError::Mismatch {
                            path,
                            index,
                            time_s: frame.time_ns as f64 * 1e-9,
                            seq: next.seq,
                            replayed: describe(&edit, frame.time_ns),
                            recorded: want
                                .map(|w| describe(&w.event.edit, w.event.time_ns))
                                .unwrap_or_else(|| "nothing".into()),
                        });
                    }
                    grammar.report(issued, Ok(()));
                    visit(&ReplayedCommand { frame_index: index, frame: &frame, issued, outcome: Ok(&edit) });
                    current = next;
                }
                Err(r) => {
                    refused += 1;
                    grammar.report(issued, Err(&r));
                    visit(&ReplayedCommand { frame_index: index, frame: &frame, issued, outcome: Err(&r) });
                }
            }
        }
    }
    if current.seq != recorded.len() as u64 {
        return Err(ReplayError::Missing { path, replayed: current.seq, recorded: recorded.len() as u64 });
    }
    Ok(FramesReport { frames: journal.frames().len() as u64, events: current.seq, refused })
}

fn describe(edit: &Edit, time_ns: u64) -> String {
    format!("\"{edit}\" at {:.4} s", time_ns as f64 * 1e-9)
}
