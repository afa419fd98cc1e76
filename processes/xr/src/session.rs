//! Running a scripted session: frames from the script player go through the grammar, the
//! commands go to the journal (which validates them), refusals come back as feedback, and
//! every raw frame is recorded with the state version it was interpreted against. The
//! session runs in lockstep: each frame is interpreted against the state after every
//! command of the previous frame.

use std::collections::BTreeMap;
use std::path::Path;

use tandem_journal::{EditEvent, JournalError, JournalOptions, JournalWriter, Scene, State};
use tandem_session_file::{FrameSample, SessionFile, FORMAT, TOUCH_PROFILE};

use tandem_journal::frame::{ControllerFrame, FrameError, FrameRecord, FRAME_RECORD_SCHEMA};
use crate::geometry::{GeometryPrepError, SceneGeometry};
use crate::grammar::{FrameOutput, Grammar, GrammarSettings, IssuedCommand};
use crate::script::{Script, ScriptError, ScriptPlayer, FRAME_RATE_HZ};

/// Metadata key: the script's name.
pub const META_SCRIPT: &str = "xr.script";
/// Metadata key: the grammar settings as JSON.
pub const META_GRAMMAR_SETTINGS: &str = "xr.grammar_settings";
/// Metadata key: the frame rate.
pub const META_FRAME_RATE: &str = "xr.frame_rate_hz";

/// Why a session could not be run.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The script is wrong.
    #[error(transparent)]
    Script(#[from] ScriptError),
    /// The scene's geometry is unusable.
    #[error(transparent)]
    Geometry(#[from] GeometryPrepError),
    /// The journal could not be written.
    #[error("journal: {0}")]
    Journal(JournalError),
    /// A frame cannot be recorded (a number that is not finite).
    #[error("a frame cannot be recorded: {0}")]
    Frame(#[from] FrameError),
    /// The session's settings or scene could not be encoded.
    #[error("could not encode the session's {what}: {source}")]
    Encode {
        /// What: `settings` or `scene`.
        what: &'static str,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// The frame source failed (e.g. the OpenXR runtime).
    #[error("frame source: {0}")]
    Source(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// Where a session's controller frames come from: a script, or a live OpenXR runtime.
pub trait FrameSource: std::fmt::Debug {
    /// The next frame, interpreted against `state`; `None` when the session is over.
    fn next_frame(&mut self, state: &State) -> Result<Option<ControllerFrame>, SessionError>;

    /// Asks the source to end the session (a live one asks its runtime: `xrRequestExitSession`);
    /// [`FrameSource::next_frame`] returns `None` once it has ended. A script ends on its own.
    fn request_exit(&mut self) -> Result<(), SessionError> {
        Ok(())
    }
}

impl FrameSource for ScriptPlayer {
    fn next_frame(&mut self, state: &State) -> Result<Option<ControllerFrame>, SessionError> {
        Ok(ScriptPlayer::next_frame(self, state)?)
    }
}

/// A command that was refused, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// Frame time (ns).
    pub time_ns: u64,
    /// The command.
    pub issued: IssuedCommand,
    /// The reason, in plain words.
    pub reason: String,
}

/// What a session produced.
#[derive(Clone, Debug)]
pub struct SessionReport {
    /// Frames played.
    pub frames: u64,
    /// Accepted edits, in order.
    pub events: Vec<EditEvent>,
    /// Refused commands, in order.
    pub refusals: Vec<Refusal>,
    /// The final state.
    pub final_state: State,
}

/// The journal options of a session (the grammar settings and the hull rule and padding,
/// `tandem_hull::padding_metadata`, recorded in the metadata).
pub fn journal_options(
    script_name: &str,
    settings: &GrammarSettings,
    padding: &tandem_hull::GroupPadding,
) -> Result<JournalOptions, SessionError> {
    let mut extra = BTreeMap::new();
    extra.insert(META_SCRIPT.to_string(), script_name.to_string());
    extra.insert(
        META_GRAMMAR_SETTINGS.to_string(),
        serde_json::to_string(settings).map_err(|source| SessionError::Encode { what: "settings", source })?,
    );
    extra.insert(META_FRAME_RATE.to_string(), FRAME_RATE_HZ.to_string());
    extra.extend(tandem_hull::padding_metadata(padding));
    Ok(JournalOptions {
        frame_schema: Some(FRAME_RECORD_SCHEMA.to_string()),
        extra_metadata: extra,
        ..JournalOptions::default()
    })
}

/// Runs a script into a new journal at `journal_path`.
pub fn run_script(script: &Script, journal_path: &Path) -> Result<SessionReport, SessionError> {
    run_script_with(script, journal_path, GrammarSettings::default(), |_, _, _| {})
}

/// Runs a script, calling `observe(record, output, state_after)` after every frame.
pub fn run_script_with(
    script: &Script,
    journal_path: &Path,
    settings: GrammarSettings,
    observe: impl FnMut(&FrameRecord, &FrameOutput, &State),
) -> Result<SessionReport, SessionError> {
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let mut player = ScriptPlayer::new(script.clone(), geometry);
    run_session(&mut player, &script.scene, &script.name, journal_path, settings, observe)
}

/// Runs a script and also returns what an OpenXR runtime would report for each of its frames:
/// the session file the test runtime plays (tools/openxr-test-runtime).
pub fn record_openxr_session(script: &Script, journal_path: &Path) -> Result<(SessionReport, SessionFile), SessionError> {
    #[derive(Debug)]
    struct Recording {
        player: ScriptPlayer,
        samples: Vec<FrameSample>,
    }
    impl FrameSource for Recording {
        fn next_frame(&mut self, state: &State) -> Result<Option<ControllerFrame>, SessionError> {
            let f = self.player.next_frame(state)?;
            if let (Some(_), Some(s)) = (&f, self.player.last_sample()) {
                self.samples.push(*s);
            }
            Ok(f)
        }
    }
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let mut rec = Recording { player: ScriptPlayer::new(script.clone(), geometry), samples: Vec::new() };
    let report = run_session(&mut rec, &script.scene, &script.name, journal_path, GrammarSettings::default(), |_, _, _| {})?;
    let file = SessionFile {
        format: FORMAT.to_string(),
        interaction_profile: TOUCH_PROFILE.to_string(),
        reference_spaces: vec!["VIEW".into(), "LOCAL".into(), "STAGE".into()],
        display_period_ns: (1_000_000_000 / FRAME_RATE_HZ) as i64,
        frames: rec.samples,
    };
    Ok((report, file))
}

/// Runs a session from any frame source into a new journal: each frame is recorded with the
/// state version it is interpreted against, its commands are submitted (the journal validates
/// them) and refusals go back to the grammar as feedback.
pub fn run_session(
    source: &mut dyn FrameSource,
    scene: &Scene,
    name: &str,
    journal_path: &Path,
    settings: GrammarSettings,
    observe: impl FnMut(&FrameRecord, &FrameOutput, &State),
) -> Result<SessionReport, SessionError> {
    let padding = tandem_hull::scene_padding(scene, &tandem_hull::PaddingOverrides::default());
    let options = journal_options(name, &settings, &padding)?;
    run_session_with_options(source, scene, journal_path, options, settings, observe)
}

/// [`run_session`] with the journal options given (those of [`journal_options`] with more
/// metadata, e.g. a study's labels).
pub fn run_session_with_options(
    source: &mut dyn FrameSource,
    scene: &Scene,
    journal_path: &Path,
    options: JournalOptions,
    settings: GrammarSettings,
    mut observe: impl FnMut(&FrameRecord, &FrameOutput, &State),
) -> Result<SessionReport, SessionError> {
    let geometry = SceneGeometry::try_new(scene)?;
    let mut journal = JournalWriter::create(journal_path, scene, options).map_err(SessionError::Journal)?;
    let mut grammar = Grammar::new(geometry, settings);
    let player = source;
    let mut events = Vec::new();
    let mut refusals = Vec::new();
    let mut frames = 0u64;
    while let Some(frame) = player.next_frame(journal.state())? {
        let record = FrameRecord { state_seq: journal.state().seq, frame };
        let json = record.try_to_json()?;
        frames += 1;
        let mut out = grammar.step(&frame, journal.state());
        // the hierarchy's writer path: the frame's events, then its frame record
        let results = journal
            .commit_frame(frame.time_ns, &json, out.commands.iter().map(|issued| &issued.command))
            .map_err(SessionError::Journal)?;
        for (issued, result) in out.commands.iter().zip(results) {
            match result {
                Ok(ev) => {
                    grammar.report(issued, Ok(()));
                    events.push(ev);
                }
                Err(r) => {
                    grammar.report(issued, Err(&r));
                    refusals.push(Refusal { time_ns: frame.time_ns, issued: issued.clone(), reason: r.to_string() });
                }
            }
        }
        grammar.sync_output_hulls(journal.state(), &mut out);
        observe(&record, &out, journal.state());
    }
    let final_state = journal.finish().map_err(SessionError::Journal)?;
    Ok(SessionReport { frames, events, refusals, final_state })
}
