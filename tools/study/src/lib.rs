//! Sessions as study data: the measures `tandem stats` reports for each journal (time to
//! export, time per group, edits by kind, refusals by reason, undo/redo, relative and absolute
//! choices, nesting depth, hand usage and travel, idle gaps), their aggregates by study
//! condition, the same as CSV, and PNG plots (a per-session timeline, distributions by
//! condition). docs/stats.md defines every measure.

pub mod aggregate;
pub mod plot;
pub mod session;

pub use aggregate::{aggregate, flatten, to_csv, ConditionStats, Summary, NO_CONDITION};
pub use session::{session_stats, SessionStats, StatsSettings};

/// Why a session's measures could not be computed or plotted.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    /// A frame record does not decode.
    #[error("{journal}: frame {index} does not decode: {reason}")]
    Frame {
        /// The journal.
        journal: String,
        /// 0-based frame index.
        index: usize,
        /// Why.
        reason: String,
    },
    /// The events or frames do not replay.
    #[error("{journal}: {reason}")]
    Replay {
        /// The journal.
        journal: String,
        /// Why.
        reason: String,
    },
    /// A plot could not be drawn or written.
    #[error("plot {path}: {reason}")]
    Plot {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
}
