//! The group hulls xr selects with and draws: `tandem-hull`'s own computation
//! ([`StateHulls`]: the incremental [`tandem_hull::HullCache`] with the session's padding), run
//! in this process once per accepted state, so a frame is always interpreted against the hulls
//! of the state version it was read against (lockstep determinism needs no wait for another
//! process). tandem-hull publishes the same computation; the live shell compares its
//! published set's [`HullDigest`] with ours for each state version (`main.rs`).
//!
//! While something is being moved (a grab before its release commits it), the hulls that
//! follow the hand — the preview — come from a second cache of the same computation, fed the
//! state as the release would commit it.

use std::sync::Arc;

use tandem_hull::process::{HullProcessError, StateHulls};
use tandem_hull::{GroupPadding, Hull, HullDigest, HullSet};
use tandem_journal::{Command, GroupId, State};

use crate::geometry::SceneGeometry;

fn empty_set() -> Arc<HullSet> {
    Arc::new(HullSet { hulls: Default::default(), recomputed: Vec::new() })
}

/// The hulls one frame used: those of its state (selection, visibility, flags) and, while a
/// grab is moving something, the preview drawn instead. Two are equal when they are of the
/// same state version and their hulls have the same digests (a cache's bookkeeping, versions
/// and which groups it recomputed, is not compared).
#[derive(Clone, Debug)]
pub struct FrameHulls {
    /// The seq of the state the hulls are of.
    pub state_seq: u64,
    /// The state's group hulls.
    pub selection: Arc<HullSet>,
    /// The group hulls of the state as the grab would commit it, if something is being moved.
    pub preview: Option<Arc<HullSet>>,
}

impl Default for FrameHulls {
    fn default() -> Self {
        FrameHulls { state_seq: 0, selection: empty_set(), preview: None }
    }
}

impl PartialEq for FrameHulls {
    fn eq(&self, other: &Self) -> bool {
        self.state_seq == other.state_seq
            && self.selection_digest() == other.selection_digest()
            && self.preview.as_deref().map(HullDigest::of_set) == other.preview.as_deref().map(HullDigest::of_set)
    }
}

impl FrameHulls {
    /// The hull of a group in the state (what selection uses).
    pub fn get(&self, group: GroupId) -> Option<&Hull> {
        self.selection.hulls.get(&group.0).map(|h| h.hull.as_ref())
    }

    /// The hulls to draw: the preview while there is one, else the state's.
    pub fn drawn(&self) -> &HullSet {
        self.preview.as_deref().unwrap_or(&self.selection)
    }

    /// The digest of the state's hulls.
    pub fn selection_digest(&self) -> HullDigest {
        HullDigest::of_set(&self.selection)
    }

    /// The digest of the drawn hulls.
    pub fn drawn_digest(&self) -> HullDigest {
        HullDigest::of_set(self.drawn())
    }
}

/// The group hulls of the states a grammar sees, kept incrementally.
#[derive(Clone, Debug)]
pub struct XrHulls {
    state: StateHulls,
    preview: StateHulls,
    /// The hash of the state `current` is of (a cheap key: same seq and hash, same hulls).
    key: Option<(u64, String)>,
    current: FrameHulls,
    last_error: Option<String>,
}

impl XrHulls {
    /// Hulls of the scene's states with the geometry's padding.
    pub fn new(geometry: &SceneGeometry) -> XrHulls {
        let state = StateHulls::from_points(geometry.hull_points(), geometry.padding);
        XrHulls { preview: state.clone(), state, key: None, current: FrameHulls::default(), last_error: None }
    }

    /// The padding in use.
    pub fn padding(&self) -> &GroupPadding {
        self.state.padding()
    }

    /// Brings the hulls up to date with `state` (nothing is recomputed, and a preview is kept,
    /// for the same state; otherwise only groups whose inputs changed are, and the preview
    /// ends). A state whose hulls cannot be computed has none
    /// (the reason is kept in [`XrHulls::last_error`]).
    pub fn update(&mut self, state: &State) {
        let hash = state.hash_hex();
        if self.key.as_ref().is_some_and(|(s, h)| *s == state.seq && *h == hash) {
            return;
        }
        let selection = match self.state.try_hull_set(state) {
            Ok(set) => {
                self.last_error = None;
                Arc::new(set)
            }
            Err(e) => {
                self.last_error = Some(e.to_string());
                empty_set()
            }
        };
        self.current = FrameHulls { state_seq: state.seq, selection, preview: None };
        self.key = Some((state.seq, hash));
    }

    /// Sets the preview: the hulls of `state` after `command` (the move a grab would commit).
    /// A command the state refuses has no preview (the state's hulls are drawn).
    pub fn set_preview(&mut self, state: &State, command: &Command) {
        self.current.preview = match state.try_command(command) {
            Ok((_, moved)) => self.try_hulls_of(&moved).ok().map(Arc::new),
            Err(_) => None,
        };
    }

    fn try_hulls_of(&mut self, state: &State) -> Result<HullSet, HullProcessError> {
        self.preview.try_hull_set(state)
    }

    /// Ends the preview (nothing is being moved).
    pub fn clear_preview(&mut self) {
        self.current.preview = None;
    }

    /// The hulls of the last update (and preview).
    pub fn current(&self) -> &FrameHulls {
        &self.current
    }

    /// Why the last state's hulls could not be computed, if they could not.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }
}

/// States whose hulls are remembered for [`HullCheck`] at most (and published sets waiting).
const CHECK_WINDOW: usize = 256;

/// The live check that tandem-hull's published hull set for a state version has the digest of
/// the hulls xr computed for it. A set may arrive before xr has that state's hulls (the hull
/// process and the acknowledgement race): it waits for [`HullCheck::record`].
#[derive(Clone, Debug, Default)]
pub struct HullCheck {
    recent: std::collections::BTreeMap<u64, (String, HullDigest)>,
    waiting: std::collections::BTreeMap<u64, (String, HullDigest)>,
    /// Published sets whose digest equals ours.
    pub agreed: u64,
    /// Published sets whose digest differs from ours.
    pub differed: u64,
    /// Published sets of a state xr never had (another hash, or too old).
    pub unmatched: u64,
}

/// What the check found for one published set.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HullAgreement {
    /// The digests are equal.
    Agreed,
    /// They differ.
    Differed {
        /// Ours.
        ours: HullDigest,
        /// tandem-hull's.
        theirs: HullDigest,
    },
    /// xr had no hulls of this state version.
    Unmatched,
    /// xr has not reached this state version yet.
    Waiting,
}

impl HullCheck {
    /// Whether the hulls of state `seq` are remembered already.
    pub fn knows(&self, seq: u64) -> bool {
        self.recent.contains_key(&seq)
    }

    /// Remembers the hulls xr uses for the state `seq` with hash `state_hash`; returns the
    /// verdicts of published sets that were waiting for it.
    pub fn record(&mut self, seq: u64, state_hash: String, digest: HullDigest) -> Vec<(u64, HullAgreement)> {
        self.recent.insert(seq, (state_hash, digest));
        while self.recent.len() > CHECK_WINDOW {
            self.recent.pop_first();
        }
        let due: Vec<u64> = self.waiting.range(..=seq).map(|(s, _)| *s).collect();
        let mut out = Vec::new();
        for s in due {
            if let Some((hash, theirs)) = self.waiting.remove(&s) {
                out.push((s, self.compare(s, &hash, theirs)));
            }
        }
        out
    }

    /// Compares a published set (for the state `seq` with hash `state_hash`) with ours.
    pub fn check(&mut self, seq: u64, state_hash: &str, theirs: HullDigest) -> HullAgreement {
        let newest = self.recent.keys().next_back().copied();
        if newest.is_none_or(|n| seq > n) {
            self.waiting.insert(seq, (state_hash.to_string(), theirs));
            while self.waiting.len() > CHECK_WINDOW {
                self.waiting.pop_first();
                self.unmatched += 1;
            }
            return HullAgreement::Waiting;
        }
        self.compare(seq, state_hash, theirs)
    }

    fn compare(&mut self, seq: u64, state_hash: &str, theirs: HullDigest) -> HullAgreement {
        match self.recent.get(&seq) {
            Some((hash, ours)) if hash == state_hash => {
                if *ours == theirs {
                    self.agreed += 1;
                    HullAgreement::Agreed
                } else {
                    self.differed += 1;
                    HullAgreement::Differed { ours: *ours, theirs }
                }
            }
            _ => {
                self.unmatched += 1;
                HullAgreement::Unmatched
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_check_compares_only_the_same_state_version() {
        let d = |b: u8| HullDigest([b; 32]);
        let mut c = HullCheck::default();
        assert!(c.record(3, "aa".into(), d(1)).is_empty());
        assert_eq!(c.check(3, "aa", d(1)), HullAgreement::Agreed);
        assert_eq!(c.check(3, "aa", d(2)), HullAgreement::Differed { ours: d(1), theirs: d(2) });
        assert_eq!(c.check(3, "bb", d(1)), HullAgreement::Unmatched);
        assert_eq!(c.check(2, "aa", d(1)), HullAgreement::Unmatched);
        // a set ahead of xr waits for xr's hulls of that state
        assert_eq!(c.check(5, "cc", d(7)), HullAgreement::Waiting);
        assert_eq!(c.record(4, "dd".into(), d(6)), vec![]);
        assert_eq!(c.record(5, "cc".into(), d(7)), vec![(5, HullAgreement::Agreed)]);
        assert_eq!((c.agreed, c.differed, c.unmatched), (2, 1, 2));
    }
}
