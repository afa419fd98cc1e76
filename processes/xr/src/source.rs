//! The frame source of a multi-process session, as a pure core: it plays the frames of a
//! script (or of a live OpenXR session, [`LockstepSource::with_frames`]) through the grammar against a local replica of the hierarchy state (the same reducer), puts
//! each frame and its commands on the wire, and takes the hierarchy's acknowledgement before
//! the next frame (lockstep), so the journal is the one `run_script` writes in one process.
//! After a restart (its own or the hierarchy's) it replays the script locally up to the frames
//! the journal already has and goes on from there.

use tandem_ipc_types::{command_to_wire, frame_kind, frame_to_wire, EditAckMsg, FrameMsg, SessionSpec, LAYOUT_VERSION, MAX_COMMANDS_PER_FRAME};
use tandem_journal::{Scene, State};

use tandem_journal::frame::{ControllerFrame, FRAME_RECORD_SCHEMA};
use tandem_hull::GroupPadding;

use crate::geometry::SceneGeometry;
use crate::grammar::{FrameOutput, Grammar, GrammarSettings};
use crate::script::{Script, ScriptPlayer};
use crate::session::{journal_options, FrameSource, SessionError};

/// What went wrong driving a session over the wire.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The session could not be set up or played.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A value does not fit the wire.
    #[error("frame {frame}: {reason}")]
    Wire {
        /// The frame.
        frame: u64,
        /// Why.
        reason: String,
    },
    /// The hierarchy decided otherwise than the local replica: the processes disagree.
    #[error("frame {frame}: the hierarchy and xr disagree ({reason}); are they the same build?")]
    Diverged {
        /// The frame.
        frame: u64,
        /// How.
        reason: String,
    },
}

/// The frame source.
#[derive(Debug)]
pub struct LockstepSource {
    name: String,
    scene: Scene,
    settings: GrammarSettings,
    grammar: Grammar,
    player: Box<dyn FrameSource>,
    state: State,
    sent: u64,
    pending: Option<(FrameMsg, FrameOutput)>,
    pending_frame: Option<ControllerFrame>,
    ended: bool,
}

impl LockstepSource {
    /// A source at the start of the script; group hulls padded by `padding` (the session's:
    /// `tandem_hull::scene_padding` of the scene and the configuration's overrides).
    pub fn try_new(script: &Script, settings: GrammarSettings, padding: GroupPadding) -> Result<LockstepSource, SourceError> {
        let geometry = SceneGeometry::try_with_padding(&script.scene, padding).map_err(SessionError::from)?;
        let player = Box::new(ScriptPlayer::new(script.clone(), geometry));
        LockstepSource::with_frames(&script.name, &script.scene, player, settings, padding)
    }

    /// A source of frames from anywhere (a live OpenXR session), for a session named `name`.
    pub fn with_frames(
        name: &str,
        scene: &Scene,
        frames: Box<dyn FrameSource>,
        settings: GrammarSettings,
        padding: GroupPadding,
    ) -> Result<LockstepSource, SourceError> {
        let geometry = SceneGeometry::try_with_padding(scene, padding).map_err(SessionError::from)?;
        Ok(LockstepSource {
            grammar: Grammar::new(geometry, settings.clone()),
            player: frames,
            state: State::new(scene),
            name: name.to_string(),
            scene: scene.clone(),
            settings,
            sent: 0,
            pending: None,
            pending_frame: None,
            ended: false,
        })
    }

    /// The session the hierarchy creates the journal for.
    pub fn session_spec(&self) -> Result<SessionSpec, SourceError> {
        let o = journal_options(&self.name, &self.settings, self.grammar.hulls().padding())?;
        let scene_json = self.scene.to_canonical_json().map_err(|source| SessionError::Encode { what: "scene", source })?;
        Ok(SessionSpec { scene_json, frame_schema: o.frame_schema.or(Some(FRAME_RECORD_SCHEMA.to_string())), extra_metadata: o.extra_metadata })
    }

    /// Frames handed out so far (the END message counts as one).
    pub fn frames_sent(&self) -> u64 {
        self.sent
    }

    /// The grammar (its hulls are those of [`LockstepSource::state`]).
    pub fn grammar(&self) -> &Grammar {
        &self.grammar
    }

    /// The local replica of the state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The frame awaiting its acknowledgement and the grammar's output for it (interpreted
    /// against [`LockstepSource::state`]): what a headset shows now. `None` before the first
    /// frame and at END.
    pub fn pending_view(&self) -> Option<(&ControllerFrame, &FrameOutput)> {
        match (&self.pending, &self.pending_frame) {
            (Some((msg, out)), Some(frame)) if msg.kind == frame_kind::FRAME => Some((frame, out)),
            _ => None,
        }
    }

    /// Asks the frame source to end the session (a live one: `xrRequestExitSession`); the END
    /// message follows once it has.
    pub fn request_exit(&mut self) -> Result<(), SourceError> {
        Ok(self.player.request_exit()?)
    }

    /// Whether the END message has been handed out.
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// The next message to send (a frame, then END once the script is over), or the one still
    /// waiting for its acknowledgement. `None` after END.
    pub fn next_message(&mut self) -> Result<Option<FrameMsg>, SourceError> {
        if let Some((msg, _)) = &self.pending {
            return Ok(Some(*msg));
        }
        if self.ended {
            return Ok(None);
        }
        let index = self.sent + 1;
        let wire_err = |reason: String| SourceError::Wire { frame: index, reason };
        let mut msg = FrameMsg { layout_version: LAYOUT_VERSION, frame_index: index, state_seq: self.state.seq, ..FrameMsg::default() };
        let Some(frame) = self.player.next_frame(&self.state)? else {
            msg.kind = frame_kind::END;
            self.ended = true;
            self.sent = index;
            self.pending = Some((msg, FrameOutput::default()));
            return Ok(Some(msg));
        };
        // the hierarchy records the frame from the wire (tandem_ipc_types::frame_record): one
        // it could not record is refused here, before it is sent
        frame.check_finite().map_err(|e| wire_err(e.to_string()))?;
        msg.kind = frame_kind::FRAME;
        msg.frame = frame_to_wire(&frame);
        let out = self.grammar.step(&frame, &self.state);
        if out.commands.len() > MAX_COMMANDS_PER_FRAME {
            return Err(wire_err(format!("{} commands in one frame", out.commands.len())));
        }
        for (i, issued) in out.commands.iter().enumerate() {
            msg.commands[i] = command_to_wire(&issued.command).map_err(|e| wire_err(e.to_string()))?;
        }
        msg.command_count = out.commands.len() as u32;
        self.sent = index;
        self.pending = Some((msg, out));
        self.pending_frame = Some(frame);
        Ok(Some(msg))
    }

    /// Applies the pending frame's commands to the replica; with `ack`, checks each verdict and
    /// the resulting hash against the hierarchy's. Returns whether the session is finished.
    pub fn acknowledge(&mut self, ack: Option<&EditAckMsg>) -> Result<bool, SourceError> {
        let Some((msg, out)) = self.pending.take() else { return Ok(self.ended) };
        let diverged = |reason: String| SourceError::Diverged { frame: msg.frame_index, reason };
        if let Some(a) = ack {
            if a.frame_index != msg.frame_index {
                return Err(diverged(format!("acknowledgement of frame {}", a.frame_index)));
            }
        }
        for (i, issued) in out.commands.iter().enumerate() {
            let local = self.state.decide(&issued.command).and_then(|edit| {
                let mut next = self.state.clone();
                next.try_apply(&edit).map(|()| next)
            });
            let accepted = local.is_ok();
            if let Some(a) = ack {
                if (a.results[i].accepted == 1) != accepted {
                    return Err(diverged(format!("command {i}: hierarchy accepted={}, replica accepted={accepted}", a.results[i].accepted)));
                }
            }
            match local {
                Ok(next) => {
                    self.state = next;
                    self.grammar.report(issued, Ok(()));
                }
                Err(r) => self.grammar.report(issued, Err(&r)),
            }
        }
        if let Some(a) = ack {
            if a.state_hash.as_str() != Some(self.state.hash_hex().as_str()) {
                return Err(diverged("state hash".into()));
            }
        }
        // Between frames: the next frame finds its hulls ready.
        self.grammar.sync_hulls(&self.state);
        Ok(msg.kind == frame_kind::END)
    }

    /// Plays the first `frames` frames locally (they are in the journal already).
    pub fn fast_forward(&mut self, frames: u64) -> Result<(), SourceError> {
        while self.sent < frames {
            if self.next_message()?.is_none() {
                break;
            }
            self.acknowledge(None)?;
        }
        Ok(())
    }
}

