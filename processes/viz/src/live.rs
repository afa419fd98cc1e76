//! The live session core of the tandem-viz process: the messages of a running session go in as
//! domain values (scene, hierarchy states, hull sets, controller frames with their commands,
//! acknowledgements, plans, sim states), and [`LiveViz`] logs them through a [`VizLogger`].
//! No IPC here: the process shell (`src/main.rs`) decodes the wire and calls these methods.
//!
//! - A state is logged once the hull set computed from it (same seq and hash) has arrived;
//!   states the hull process skipped (it works on the latest state it has) are logged with
//!   hulls computed here when a later hull set arrives.
//! - Journal events come from the hierarchy's event topic ([`LiveViz::on_event`]), which keeps
//!   a deep queue and history: each is logged once (TextLog at `events`), in seq order; a gap in
//!   the seqs (events that never arrived) is counted in [`LiveCounters::events_missed`].
//! - Frames and acknowledgements are handled in frame order ([`LiveViz::on_frames_and_acks`]):
//!   each frame goes through the interaction grammar (when the session's grammar settings are
//!   known), each acknowledged command is re-applied to a replica of the state (what the next
//!   frame is interpreted against), and a refused one is logged at `events/rejections`. Of the
//!   frames of one batch only the latest is logged; the others are counted in
//!   [`LiveCounters::frames_skipped`] (a backlog never grows: the logger catches up). Frames and
//!   acknowledgements may be dropped when a source runs far faster than the logger; events
//!   are not.
//! - A late joiner starts from whatever the publishers kept (the latest scene, state, hull set,
//!   plan and sim state); events before it joined are not in its recording.

use std::collections::BTreeMap;
use std::sync::Arc;

use glam::DVec3;
use re_sdk::RecordingStream;
use tandem_hull::{GroupHull, GroupPadding, HullSet};
use tandem_journal::{Command, Scene, State};
use tandem_robot::plan::Plan;
use tandem_xr::{ControllerFrame, Grammar, GrammarSettings, SceneGeometry};

use crate::{SceneHulls, VizError, VizLogger};

/// One group's hull as the hull process sent it.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupHullIn {
    /// The group.
    pub group: u32,
    /// The hull's version (increases whenever the group's hull is recomputed).
    pub version: u64,
    /// Its vertices, in metres.
    pub vertices_m: Vec<DVec3>,
}

/// A controller frame as xr sent it to the hierarchy.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameIn {
    /// 1 for the first frame of the session, then consecutive.
    pub frame_index: u64,
    /// The state version the frame was interpreted against.
    pub state_seq: u64,
    /// The frame.
    pub frame: ControllerFrame,
    /// The commands the grammar issued for it, in order.
    pub commands: Vec<Command>,
}

/// The hierarchy's acknowledgement of one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct AckIn {
    /// The frame answered.
    pub frame_index: u64,
    /// The state version after the frame's commands.
    pub state_seq: u64,
    /// One result per command: the event's seq, or why it was rejected.
    pub results: Vec<Result<u64, String>>,
}

/// What the live logger has done so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveCounters {
    /// Hierarchy states logged (with their hulls).
    pub states_logged: u64,
    /// Of those, states whose hull set never came (the hull process skipped them), logged
    /// with hulls computed here.
    pub states_with_local_hulls: u64,
    /// Controller frames received.
    pub frames_received: u64,
    /// Controller frames logged.
    pub frames_logged: u64,
    /// Frames received but not logged because a newer one was pending (backlog).
    pub frames_skipped: u64,
    /// Journal events logged (from the event topic).
    pub events_logged: u64,
    /// Journal events below the latest logged seq that never arrived (not in the recording).
    pub events_missed: u64,
    /// Rejections logged.
    pub rejections_logged: u64,
    /// Plans (or planning failures) logged.
    pub plans_logged: u64,
    /// Simulator states logged.
    pub sim_states_logged: u64,
    /// Simulator states of a run that never arrived (gaps in their indices).
    pub sim_states_missed: u64,
    /// Times the state replica disagreed with the hierarchy's state of the same seq and was
    /// replaced by it.
    pub resyncs: u64,
}

/// The live session logger. See the module docs.
#[derive(Debug)]
pub struct LiveViz {
    viz: VizLogger,
    scene: Scene,
    geometry: SceneGeometry,
    local_hulls: SceneHulls,
    grammar: Option<Grammar>,
    /// The state the next frame is interpreted against (the hierarchy's, advanced by the
    /// acknowledged commands).
    replica: Option<State>,
    /// Published states not logged yet, by seq, until their hull sets arrive.
    states: BTreeMap<u64, State>,
    hulls: Option<(u64, String, HullSet)>,
    logged: Option<(u64, String)>,
    /// Frames whose acknowledgement has not arrived yet: the grammar's issued commands.
    pending: BTreeMap<u64, (FrameIn, Vec<tandem_xr::IssuedCommand>)>,
    plan_logged: Option<(u64, String)>,
    /// The seq of the latest event logged (0: none yet).
    last_event_seq: u64,
    /// The export seq and index of the latest simulator state logged.
    last_sim_state: Option<(u64, u64)>,
    time_ns: u64,
    counters: LiveCounters,
}

/// States kept waiting for their hull sets at most (older ones are dropped).
const MAX_PENDING_STATES: usize = 64;

/// Frames kept waiting for their acknowledgement at most (older ones are dropped).
const MAX_PENDING_FRAMES: usize = 256;

impl LiveViz {
    /// A live logger for `scene` on `rec` (logs the static scene, the robot and the blueprint).
    /// Hulls it computes itself are padded by the scene's `hull_padding_m` until
    /// [`LiveViz::set_hull_padding`] gives the session's.
    pub fn try_new(rec: RecordingStream, scene: &Scene) -> Result<LiveViz, VizError> {
        let geometry = SceneGeometry::try_new(scene)?;
        let padding = geometry.padding;
        Ok(LiveViz {
            viz: VizLogger::try_new(rec, scene)?,
            scene: scene.clone(),
            geometry,
            local_hulls: SceneHulls::try_new(scene, padding)?,
            grammar: None,
            replica: None,
            states: BTreeMap::new(),
            hulls: None,
            logged: None,
            pending: BTreeMap::new(),
            plan_logged: None,
            last_event_seq: 0,
            last_sim_state: None,
            time_ns: 0,
            counters: LiveCounters::default(),
        })
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// What has been logged.
    pub fn counters(&self) -> LiveCounters {
        self.counters
    }

    /// The logger.
    pub fn logger(&self) -> &VizLogger {
        &self.viz
    }

    /// The session's hull padding (from the session spec's metadata, see
    /// `tandem_hull::padding_from_metadata`): the hulls computed here and the grammar's use it.
    pub fn set_hull_padding(&mut self, padding: GroupPadding) -> Result<(), VizError> {
        if *self.local_hulls.padding() == padding {
            return Ok(());
        }
        self.geometry = SceneGeometry::try_with_padding(&self.scene, padding)?;
        self.local_hulls = SceneHulls::try_new(&self.scene, padding)?;
        if let Some(g) = &self.grammar {
            self.grammar = Some(Grammar::new(self.geometry.clone(), g.settings().clone()));
        }
        Ok(())
    }

    /// The session's grammar settings (from the session spec): frames are interpreted with
    /// them from now on (selection, feedback, visibility of nested hulls).
    pub fn set_grammar_settings(&mut self, settings: GrammarSettings) {
        if self.grammar.is_none() {
            self.grammar = Some(Grammar::new(self.geometry.clone(), settings));
        }
    }

    /// A hierarchy state (the hierarchy's, with its hash in `state`).
    pub fn on_state(&mut self, state: State) -> Result<(), VizError> {
        // the replica runs ahead of the published states (acknowledgements come first); it
        // catches up with a newer state, and a disagreeing one is replaced
        let adopt = match &self.replica {
            None => true,
            Some(r) if r.seq < state.seq => true,
            Some(r) if r.seq == state.seq && r.hash_hex() != state.hash_hex() => {
                self.counters.resyncs += 1;
                true
            }
            Some(_) => false,
        };
        if adopt {
            self.replica = Some(state.clone());
        }
        if self.logged.as_ref().is_none_or(|(s, _)| *s < state.seq) {
            self.states.insert(state.seq, state);
            while self.states.len() > MAX_PENDING_STATES {
                self.states.pop_first();
            }
        }
        self.try_log_state()
    }

    /// A hull set computed from the state `state_seq` with hash `state_hash`.
    pub fn on_hulls(&mut self, state_seq: u64, state_hash: &str, groups: &[GroupHullIn]) -> Result<(), VizError> {
        let mut hulls = BTreeMap::new();
        for g in groups {
            let hull = tandem_hull::try_convex_hull(&g.vertices_m)?;
            let mut fingerprint = [0u8; 32];
            fingerprint[..4].copy_from_slice(&g.group.to_le_bytes());
            fingerprint[8..16].copy_from_slice(&g.version.to_le_bytes());
            hulls.insert(g.group, GroupHull { group: g.group, hull: Arc::new(hull), fingerprint, version: g.version });
        }
        self.hulls = Some((state_seq, state_hash.to_string(), HullSet { hulls, recomputed: Vec::new() }));
        self.try_log_state()
    }

    fn try_log_state(&mut self) -> Result<(), VizError> {
        let Some((seq, hash, set)) = &self.hulls else { return Ok(()) };
        let Some(state) = self.states.get(seq) else { return Ok(()) };
        let state_hash = state.hash_hex();
        if state_hash != *hash {
            return Ok(());
        }
        // the hull process computes hulls for the latest state it has seen only: the states it
        // skipped get hulls computed here, so that every state is on the `seq` timeline
        for (_, skipped) in self.states.range(..*seq) {
            let local = self.local_hulls.try_update(skipped)?;
            self.viz.log_state(skipped.seq, self.time_ns, skipped, &local)?;
            self.counters.states_logged += 1;
            self.counters.states_with_local_hulls += 1;
        }
        self.viz.log_state(state.seq, self.time_ns, state, set)?;
        self.logged = Some((*seq, state_hash));
        self.counters.states_logged += 1;
        let seq = *seq;
        self.states.retain(|s, _| *s > seq);
        Ok(())
    }

    /// One journal event from the hierarchy's event topic. An event already logged (the
    /// topic's history after a restart of either side) is ignored; a gap before it is counted
    /// in [`LiveCounters::events_missed`].
    pub fn on_event(&mut self, event: &tandem_journal::EditEvent) -> Result<(), VizError> {
        if event.seq <= self.last_event_seq {
            return Ok(());
        }
        self.counters.events_missed += event.seq - self.last_event_seq - 1;
        self.viz.log_event(event)?;
        self.last_event_seq = event.seq;
        self.counters.events_logged += 1;
        Ok(())
    }

    /// The frames and acknowledgements received since the last call, handled in frame order;
    /// the latest frame is logged.
    pub fn on_frames_and_acks(&mut self, frames: Vec<FrameIn>, acks: Vec<AckIn>) -> Result<(), VizError> {
        enum In {
            Frame(Box<FrameIn>),
            Ack(AckIn),
        }
        let mut all: Vec<(u64, u8, In)> = Vec::with_capacity(frames.len() + acks.len());
        all.extend(frames.into_iter().map(|f| (f.frame_index, 0, In::Frame(Box::new(f)))));
        all.extend(acks.into_iter().map(|a| (a.frame_index, 1, In::Ack(a))));
        all.sort_by_key(|(i, k, _)| (*i, *k));
        let mut latest: Option<(u64, ControllerFrame, Option<tandem_xr::FrameOutput>)> = None;
        for (_, _, item) in all {
            match item {
                In::Frame(f) => {
                    self.counters.frames_received += 1;
                    if latest.is_some() {
                        self.counters.frames_skipped += 1;
                    }
                    self.time_ns = self.time_ns.max(f.frame.time_ns);
                    let (output, issued) = match (&mut self.grammar, &self.replica) {
                        (Some(g), Some(state)) if state.seq == f.state_seq => {
                            let out = g.step(&f.frame, state);
                            let issued = out.commands.clone();
                            (Some(out), issued)
                        }
                        _ => (None, Vec::new()),
                    };
                    latest = Some((f.state_seq, f.frame, output));
                    self.pending.insert(f.frame_index, (*f, issued));
                    while self.pending.len() > MAX_PENDING_FRAMES {
                        self.pending.pop_first();
                    }
                }
                In::Ack(a) => self.on_ack(&a)?,
            }
        }
        if let Some((seq, frame, output)) = latest {
            self.viz.log_frame(seq, &frame, output.as_ref())?;
            self.counters.frames_logged += 1;
        }
        Ok(())
    }

    fn on_ack(&mut self, ack: &AckIn) -> Result<(), VizError> {
        let pending = self.pending.remove(&ack.frame_index);
        self.pending.retain(|i, _| *i > ack.frame_index);
        for (i, result) in ack.results.iter().enumerate() {
            let command = pending.as_ref().and_then(|(f, _)| f.commands.get(i));
            let issued = pending.as_ref().and_then(|(_, is)| is.get(i));
            let hand = issued.map(|is| is.hand);
            // what the replica says (the same deterministic reducer as the hierarchy's)
            let decided = match (command, &self.replica) {
                (Some(c), Some(r)) => Some(r.try_command(c)),
                _ => None,
            };
            match result {
                Ok(seq) => {
                    // the event itself is logged from the event topic ([`Self::on_event`])
                    match &decided {
                        Some(Ok((_, next))) if next.seq == *seq => self.replica = Some(next.clone()),
                        // the replica is behind or disagrees: the next published state resyncs it
                        _ => self.replica = None,
                    }
                    if let (Some(g), Some(is)) = (&mut self.grammar, issued) {
                        g.report(is, Ok(()));
                    }
                }
                Err(reason) => {
                    if let (Some(g), Some(is), Some(Err(r))) = (&mut self.grammar, issued, &decided) {
                        g.report(is, Err(r));
                    }
                    let seq = self.replica.as_ref().map_or(ack.state_seq, |r| r.seq);
                    self.viz.log_rejection(seq, self.time_ns, hand, reason)?;
                    self.counters.rejections_logged += 1;
                }
            }
        }
        Ok(())
    }

    /// The plan for the export at `spec_seq`, or why planning failed. The same answer again
    /// (a republished plan) is not logged twice.
    pub fn on_plan(&mut self, spec_seq: u64, plan: Result<&Plan, &str>) -> Result<(), VizError> {
        let key = match plan {
            Ok(p) => format!("plan {} {}", p.segments.len(), p.total_duration_secs),
            Err(r) => format!("failed {r}"),
        };
        if self.plan_logged.as_ref().is_some_and(|(s, k)| *s == spec_seq && *k == key) {
            return Ok(());
        }
        match plan {
            Ok(p) => self.viz.log_plan(spec_seq, self.time_ns, p)?,
            Err(reason) => self.viz.log_plan_failure(spec_seq, self.time_ns, reason)?,
        }
        self.plan_logged = Some((spec_seq, key));
        self.counters.plans_logged += 1;
        Ok(())
    }

    /// One simulator state of the run for export `spec_seq` (its `state_index`-th): simulated
    /// time, the UR5's joints, object poses by scene index. Indices skipped since the previous
    /// state of the same run (or from the start of a run joined late) count as missed.
    pub fn on_sim_state(
        &mut self,
        spec_seq: u64,
        state_index: u64,
        sim_time_secs: f64,
        joints_rad: &[f64; 6],
        poses: &[(u32, tandem_journal::Pose)],
    ) -> Result<(), VizError> {
        let mut named: Vec<(&str, tandem_journal::Pose)> = Vec::with_capacity(poses.len());
        for (i, p) in poses {
            let o = self.scene.objects.get(*i as usize).ok_or_else(|| {
                VizError::Input(format!("the simulator reports object {i}; the scene {:?} has {}", self.scene.name, self.scene.objects.len()))
            })?;
            named.push((o.name.as_str(), *p));
        }
        self.viz.log_sim_state(sim_time_secs, joints_rad, &named)?;
        self.counters.sim_states_logged += 1;
        let expected = match self.last_sim_state {
            Some((seq, last)) if seq == spec_seq => last + 1,
            _ => 0,
        };
        self.counters.sim_states_missed += state_index.saturating_sub(expected);
        self.last_sim_state = Some((spec_seq, state_index));
        Ok(())
    }

    /// The simulator's final word (its report, or why it could not run), at `sim_time_secs`.
    pub fn on_sim_report(&mut self, sim_time_secs: f64, message: &str, ok: bool) -> Result<(), VizError> {
        self.viz.log_sim_message(sim_time_secs, message, ok)
    }

    /// Blocks until everything logged has reached the sink.
    pub fn flush(&self) -> Result<(), VizError> {
        self.viz.flush()
    }
}
