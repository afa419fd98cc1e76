//! The MCAP journal: the source of truth. Edit events (fsync'd before they are acknowledged),
//! raw controller frames (buffered) and periodic snapshots, each on its own JSON channel with
//! a jsonschema, plus metadata records with the format version and the scene.

pub mod format;
pub mod reader;
pub mod recover;
pub mod resume;
pub mod scan;
pub mod study;
pub mod writer;

use serde::{Deserialize, Serialize};

pub use reader::{Completeness, Journal, LocatedEvent, VerifyReport};
pub use recover::{recover, RecoveryReport};
pub use resume::{resume, resume_backup_path, resume_committed_frames, ResumeReport};
pub use scan::ScanEnd;
pub use study::{StudyLabelError, StudyLabels};
pub use writer::{Durability, JournalOptions, JournalWriter};

use crate::hierarchy::State;
use crate::reducer::Rejection;

/// A snapshot message.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Snapshot {
    /// Events applied.
    pub seq: u64,
    /// The state hash.
    pub state_hash: String,
    /// The state.
    pub state: State,
}

/// What went wrong reading or writing a journal. Each says what and where.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Writing failed.
    #[error("{path}: could not write the journal: {reason}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The file was cut off.
    #[error("{path} is cut off at byte {offset} ({reason}); run `tandem journal recover {path} OUT.mcap` to keep every complete record")]
    Truncated {
        /// The file.
        path: String,
        /// End of the last complete record.
        offset: u64,
        /// What was found there.
        reason: String,
    },
    /// The file is damaged or not a Tandem journal.
    #[error("{path} at byte {offset}: {reason}")]
    Corrupt {
        /// The file.
        path: String,
        /// Where.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// A channel of ours has a foreign schema.
    #[error("{path} at byte {offset}: channel {topic} has schema {found}, expected {expected}")]
    WrongSchema {
        /// The file.
        path: String,
        /// Where.
        offset: u64,
        /// The channel.
        topic: String,
        /// What was found.
        found: String,
        /// What was expected.
        expected: String,
    },
    /// A recorded event does not apply on replay.
    #[error("{path}: event {seq} (byte {offset}) is refused on replay: {rejection}")]
    ReplayRejected {
        /// The file.
        path: String,
        /// The event.
        seq: u64,
        /// Where.
        offset: u64,
        /// Why.
        rejection: Rejection,
    },
    /// Replay gives another hash than the recorded one.
    #[error("{path}: after event {seq} (byte {offset}) the replayed state hash is {replayed}, but the journal records {recorded}")]
    HashMismatch {
        /// The file.
        path: String,
        /// The event.
        seq: u64,
        /// Where.
        offset: u64,
        /// Recorded hash.
        recorded: String,
        /// Replayed hash.
        replayed: String,
    },
    /// A seq past the end.
    #[error("{path} has events 1..={last}; there is no seq {seq}")]
    NoSuchSeq {
        /// The file.
        path: String,
        /// Asked for.
        seq: u64,
        /// The last.
        last: u64,
    },
    /// An edit was refused (nothing was written).
    #[error("refused: {0}")]
    Rejected(Rejection),
}
