//! The lockstep protocol of xr with the hierarchy, as a pure core: [`LockstepClient`] takes what
//! arrives (acknowledgements, published states, ticks of the connection upkeep) and says what to
//! send. It sends one frame at a time and waits for its acknowledgement; a frame whose
//! acknowledgement does not come is sent again after [`RESEND_TICKS`] ticks (the hierarchy
//! ignores duplicates and publishes its state instead). A published state from another
//! hierarchy instance (a restart: another epoch) or one that has journaled the awaited frame
//! already (a lost acknowledgement, or this xr restarted) resynchronises: a scripted source
//! plays its script again up to the frames the journal has (fast-forward) and checks that its
//! state hash is the journal's. A live source cannot be replayed: it fails instead.
//! The shell (main.rs) moves the messages; no decision is taken there.

use tandem_hull::GroupPadding;
use tandem_ipc_types::{EditAckMsg, FrameMsg, IpcError, StateHeader};

use crate::grammar::GrammarSettings;
use crate::script::Script;
use crate::source::{LockstepSource, SourceError};

/// Ticks without an acknowledgement after which the awaited frame is sent again.
pub const RESEND_TICKS: u32 = 10;

/// Why the session cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum LockstepError {
    /// The frame source failed, or the hierarchy acknowledged otherwise than the replica.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The hierarchy's messages have another layout.
    #[error(transparent)]
    Layout(#[from] IpcError),
    /// The hierarchy (or xr) restarted in a live session.
    #[error("a live OpenXR session cannot resume after a restart (its frames cannot be replayed); start a new journal")]
    LiveRestart,
    /// After resynchronising, the journal's state is not the one the script reaches.
    #[error("after {frames} frames the journal's state {journal:?} differs from the script's {local}")]
    Diverged {
        /// Frames in the journal.
        frames: u64,
        /// The journal's state hash (hex), as published.
        journal: Option<String>,
        /// The replica's state hash (hex) after those frames.
        local: String,
    },
}

/// What to do after a message or a tick.
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    /// Nothing: wait for the next message.
    Wait,
    /// Send this frame message (the one now awaiting its acknowledgement).
    Send(Box<FrameMsg>),
    /// The journal is finished: the session is over.
    Finished,
}

/// How a scripted source is built again to replay its frames.
#[derive(Clone, Debug)]
struct Replay {
    script: Script,
    settings: GrammarSettings,
    padding: GroupPadding,
}

impl Replay {
    fn fresh(&self) -> Result<LockstepSource, SourceError> {
        LockstepSource::try_new(&self.script, self.settings.clone(), self.padding)
    }
}

/// The lockstep client: a frame source and what it knows of the hierarchy.
#[derive(Debug)]
pub struct LockstepClient {
    source: LockstepSource,
    replay: Option<Replay>,
    epoch: Option<u64>,
    idle_ticks: u32,
    exit_requested: bool,
}

impl LockstepClient {
    /// A client playing `script` (it can replay it after a restart).
    pub fn scripted(script: Script, settings: GrammarSettings, padding: GroupPadding) -> Result<LockstepClient, LockstepError> {
        let replay = Replay { script, settings, padding };
        Ok(LockstepClient::new(replay.fresh()?, Some(replay)))
    }

    /// A client of a live source (one that cannot be replayed).
    pub fn live(source: LockstepSource) -> LockstepClient {
        LockstepClient::new(source, None)
    }

    fn new(source: LockstepSource, replay: Option<Replay>) -> LockstepClient {
        LockstepClient { source, replay, epoch: None, idle_ticks: 0, exit_requested: false }
    }

    /// The frame source (its replica of the state, its pending frame).
    pub fn source(&self) -> &LockstepSource {
        &self.source
    }

    /// The hierarchy instance this client is in step with; `None` before the first state.
    pub fn epoch(&self) -> Option<u64> {
        self.epoch
    }

    /// Asks the frame source to end the session (once; later calls do nothing).
    pub fn request_exit(&mut self) -> Result<(), LockstepError> {
        if !self.exit_requested {
            self.exit_requested = true;
            self.source.request_exit()?;
        }
        Ok(())
    }

    /// A tick of the connection upkeep: after [`RESEND_TICKS`] ticks without an
    /// acknowledgement, the awaited frame again (it may have gone out before the hierarchy
    /// listened; sending it again is harmless, the hierarchy ignores duplicates).
    pub fn on_tick(&mut self) -> Result<Reply, LockstepError> {
        self.idle_ticks += 1;
        if self.epoch.is_none() || self.idle_ticks < RESEND_TICKS {
            return Ok(Reply::Wait);
        }
        self.idle_ticks = 0;
        Ok(self.next_reply()?)
    }

    /// An acknowledgement: one of the awaited frame from the hierarchy in step is applied to
    /// the replica (checked against the hierarchy's verdicts and hash) and the next frame is
    /// sent; any other (another epoch, another frame) is ignored.
    pub fn on_ack(&mut self, ack: &EditAckMsg) -> Result<Reply, LockstepError> {
        let Some(pending) = self.source.next_message()? else { return Ok(Reply::Wait) };
        if Some(ack.epoch) != self.epoch || ack.frame_index != pending.frame_index {
            return Ok(Reply::Wait);
        }
        self.idle_ticks = 0;
        if self.source.acknowledge(Some(ack))? {
            return Ok(Reply::Finished);
        }
        Ok(self.next_reply()?)
    }

    /// A published state: a finished journal ends the session; a state from another hierarchy
    /// instance, or one with the awaited frame journaled already, resynchronises (see the
    /// module's documentation) and sends the next frame the journal lacks.
    pub fn on_state(&mut self, h: &StateHeader) -> Result<Reply, LockstepError> {
        tandem_ipc_types::runtime::check_layout("hierarchy", h.layout_version)?;
        if h.finished == 1 {
            return Ok(Reply::Finished);
        }
        let awaited = self.source.next_message()?.map_or(u64::MAX, |m| m.frame_index);
        if Some(h.epoch) == self.epoch && h.frames_journaled < awaited {
            return Ok(Reply::Wait);
        }
        tracing::info!(epoch = h.epoch, frames = h.frames_journaled, seq = h.seq, "synchronising with the hierarchy");
        match &self.replay {
            // (a live source has already taken its first frame from the runtime here, for
            // `awaited`: what tells a restart is a journal with frames or an earlier epoch)
            None if h.frames_journaled > 0 || self.epoch.is_some() => return Err(LockstepError::LiveRestart),
            None => {}
            Some(replay) => {
                self.source = replay.fresh()?;
                self.source.fast_forward(h.frames_journaled)?;
            }
        }
        let local = self.source.state().hash_hex();
        if h.state_hash.as_str() != Some(local.as_str()) || self.source.state().seq != h.seq {
            return Err(LockstepError::Diverged { frames: h.frames_journaled, journal: h.state_hash.as_str().map(str::to_string), local });
        }
        self.epoch = Some(h.epoch);
        self.idle_ticks = 0;
        Ok(self.next_reply()?)
    }

    fn next_reply(&mut self) -> Result<Reply, SourceError> {
        Ok(self.source.next_message()?.map_or(Reply::Wait, |m| Reply::Send(Box::new(m))))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests;
