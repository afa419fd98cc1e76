//! `tandem-viz`: logs a running session to Rerun. Subscribes to the session spec (grammar
//! settings), the hierarchy's scene and state, xr's frames, the hierarchy's acknowledgements,
//! the hull sets, the plan, and the simulator's states and report, and logs them through
//! [`tandem_viz::LiveViz`] on the `seq` and `sim_time` timelines to a recording saved as
//! `--save FILE` (.rrd) or streamed to a viewer with `--connect [URL]`. A late joiner starts
//! from the latest sample of each topic. Blocks on a wait set and drains every pending sample
//! per wake-up; stops cleanly on SIGINT or SIGTERM (pending samples are logged, the recording
//! is flushed and closed, so the .rrd is complete).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use tandem_ipc_types::convert::{ack_results, frame_commands, frame_from_wire, object_poses};
use tandem_ipc_types::port::{event_inlet, Inlet, JsonInlet, SliceInlet};
use tandem_ipc_types::runtime::{check_layout, init_tracing};
use tandem_ipc_types::shell::{Shell, Wakeable};
use tandem_ipc_types::spec::PlanPayload;
use tandem_ipc_types::statewire::try_decode_published;
use tandem_ipc_types::{
    EditAckMsg, EventHeader, FrameMsg, HullItem, HullSetHeader, ObjectPoseWire, PlanHeader, SceneHeader, SessionHeader,
    SessionSpec, SimReportHeader, SimStateHeader, StateHeader, StateItem, Topic, VizStatusMsg, LAYOUT_VERSION,
};
use tandem_journal::Scene;
use tandem_viz::{AckIn, FrameIn, GroupHullIn, LiveViz};
use tandem_xr::session::META_GRAMMAR_SETTINGS;
use tandem_xr::GrammarSettings;

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-viz", version, about)]
#[command(group(clap::ArgGroup::new("sink").required(true).args(["save", "connect"])))]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// Write the recording to this .rrd file.
    #[arg(long, value_name = "FILE")]
    save: Option<PathBuf>,
    /// Stream to a running viewer (`rerun`) at URL (default: Rerun's local viewer,
    /// rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, value_name = "URL", num_args = 0..=1)]
    connect: Option<Option<String>>,
    /// How often a status line is logged (debug level), in milliseconds.
    #[arg(long, default_value_t = 1000)]
    status_interval_ms: u64,
    /// Once stopped, how long to wait for the recording to reach its sink, in milliseconds.
    #[arg(long, default_value_t = 10_000)]
    flush_timeout_ms: u64,
}

struct Inlets {
    session: JsonInlet<SessionHeader>,
    scene: JsonInlet<SceneHeader>,
    state: SliceInlet<StateItem, StateHeader>,
    events: JsonInlet<EventHeader>,
    hulls: SliceInlet<HullItem, HullSetHeader>,
    frames: Inlet<FrameMsg, ()>,
    acks: Inlet<EditAckMsg, ()>,
    plan: JsonInlet<PlanHeader>,
    sim: SliceInlet<ObjectPoseWire, SimStateHeader>,
    report: JsonInlet<SimReportHeader>,
}

/// The shell: the inlets, the recording, and (once the scene is known) the live logger.
struct VizShell<'a> {
    inlets: &'a Inlets,
    rec: re_sdk::RecordingStream,
    live: Option<LiveViz>,
    scene_json: Option<String>,
    settings: Option<GrammarSettings>,
    /// The session spec's metadata (its hull rule and padding), until the scene is known.
    session_meta: Option<std::collections::BTreeMap<String, String>>,
}

impl VizShell<'_> {
    /// Receives and logs everything pending, topic by topic in the order the data depends on.
    fn drain(&mut self) -> anyhow::Result<()> {
        while let Some(s) = self.inlets.session.subscriber.receive().context("receiving the session")? {
            check_layout("xr", s.user_header().layout_version)?;
            let spec: SessionSpec = serde_json::from_slice(s.payload()).context("decoding the session spec")?;
            if let Some(json) = spec.extra_metadata.get(META_GRAMMAR_SETTINGS) {
                self.settings = Some(serde_json::from_str(json).context("decoding the grammar settings")?);
            }
            self.session_meta = Some(spec.extra_metadata.clone());
        }
        while let Some(s) = self.inlets.scene.subscriber.receive().context("receiving the scene")? {
            check_layout("the hierarchy", s.user_header().layout_version)?;
            let json = std::str::from_utf8(s.payload()).context("the scene is not UTF-8")?;
            match &self.scene_json {
                Some(j) if j == json => {}
                Some(_) => tracing::warn!("another scene was published; this recording stays with the first (restart tandem-viz for a new session)"),
                None => {
                    let scene = Scene::try_from_json(json).context("decoding the scene")?;
                    tracing::info!(scene = %scene.name, objects = scene.objects.len(), "scene received: logging");
                    self.live = Some(LiveViz::try_new(self.rec.clone(), &scene)?);
                    self.scene_json = Some(json.to_string());
                }
            }
        }
        let Some(live) = self.live.as_mut() else { return Ok(()) };
        if let Some(meta) = self.session_meta.take() {
            let padding = tandem_hull::padding_from_metadata(&meta, live.scene()).context("the session's hull padding")?;
            live.set_hull_padding(padding)?;
        }
        if let Some(settings) = self.settings.take() {
            live.set_grammar_settings(settings);
        }
        while let Some(s) = self.inlets.state.subscriber.receive().context("receiving the state")? {
            check_layout("the hierarchy", s.user_header().layout_version)?;
            match try_decode_published(live.scene(), s.user_header(), s.payload()) {
                Ok(state) => live.on_state(state)?,
                Err(e) => tracing::warn!(seq = s.user_header().seq, "a state from the hierarchy is not logged: {e}"),
            }
        }
        while let Some(s) = self.inlets.events.subscriber.receive().context("receiving a journal event")? {
            check_layout("the hierarchy", s.user_header().layout_version)?;
            let event: tandem_journal::EditEvent =
                serde_json::from_slice(s.payload()).context("decoding a journal event")?;
            live.on_event(&event)?;
        }
        while let Some(s) = self.inlets.hulls.subscriber.receive().context("receiving a hull set")? {
            let h = *s.user_header();
            check_layout("the hull process", h.layout_version)?;
            let groups: Vec<GroupHullIn> = tandem_ipc_types::hullset::decode(s.payload())
                .context("decoding a hull set")?
                .into_iter()
                .map(|g| GroupHullIn {
                    group: g.group,
                    version: g.version,
                    vertices_m: g.vertices_m.iter().map(|&p| glam::DVec3::from_array(p)).collect(),
                })
                .collect();
            if let Err(e) = live.on_hulls(h.state_seq, h.state_hash.as_str().unwrap_or_default(), &groups) {
                tracing::error!(seq = h.state_seq, "this hull set is not logged: {e}");
            }
        }
        let mut frames = Vec::new();
        while let Some(s) = self.inlets.frames.subscriber.receive().context("receiving a frame")? {
            let m = *s.payload();
            check_layout("xr", m.layout_version)?;
            if m.kind != tandem_ipc_types::frame_kind::FRAME {
                continue;
            }
            let commands = frame_commands(&m).with_context(|| format!("frame {}: the commands do not decode", m.frame_index))?;
            frames.push(FrameIn { frame_index: m.frame_index, state_seq: m.state_seq, frame: frame_from_wire(&m.frame), commands });
        }
        let mut acks = Vec::new();
        while let Some(s) = self.inlets.acks.subscriber.receive().context("receiving an acknowledgement")? {
            let a = *s.payload();
            check_layout("the hierarchy", a.layout_version)?;
            acks.push(AckIn { frame_index: a.frame_index, state_seq: a.state_seq, results: ack_results(&a) });
        }
        if !frames.is_empty() || !acks.is_empty() {
            live.on_frames_and_acks(frames, acks)?;
        }
        while let Some(s) = self.inlets.plan.subscriber.receive().context("receiving the plan")? {
            let h = *s.user_header();
            check_layout("the planner", h.layout_version)?;
            match serde_json::from_slice::<PlanPayload>(s.payload()).context("decoding the plan")? {
                PlanPayload::Plan(v) => match serde_json::from_value::<tandem_robot::plan::Plan>(v) {
                    Ok(p) => {
                        tracing::info!(seq = h.spec_seq, segments = p.segments.len(), "plan logged");
                        live.on_plan(h.spec_seq, Ok(&p))?;
                    }
                    Err(e) => live.on_plan(h.spec_seq, Err(&format!("the plan does not decode: {e}")))?,
                },
                PlanPayload::Failed(reason) => live.on_plan(h.spec_seq, Err(&reason))?,
            }
        }
        while let Some(s) = self.inlets.sim.subscriber.receive().context("receiving a sim state")? {
            let h = *s.user_header();
            check_layout("the simulator", h.layout_version)?;
            let poses = object_poses(s.payload());
            live.on_sim_state(h.spec_seq, h.state_index, h.sim_time_ns as f64 * 1e-9, &h.joint_positions_rad, &poses)?;
        }
        while let Some(s) = self.inlets.report.subscriber.receive().context("receiving the sim report")? {
            let h = *s.user_header();
            check_layout("the simulator", h.layout_version)?;
            if h.ok == 1 {
                let r: tandem_robot::report::SimReport = serde_json::from_slice(s.payload()).context("decoding the sim report")?;
                live.on_sim_report(r.sim_time_s, &format!("simulation {}", r.summary()), r.success)?;
            } else {
                let v: serde_json::Value = serde_json::from_slice(s.payload()).context("decoding the sim report")?;
                live.on_sim_report(0.0, &format!("no simulation: {}", v["error"].as_str().unwrap_or("unknown")), false)?;
            }
        }
        Ok(())
    }
}

fn main() -> anyhow::Result<()> {
    init_tracing();
    let args = Args::parse();
    let ipc = Shell::open(&args.prefix)?;
    let rec = match (&args.save, &args.connect) {
        (Some(path), _) => tandem_viz::recording_to_file("tandem", path).with_context(|| format!("creating {}", path.display()))?,
        (None, Some(url)) => tandem_viz::recording_connected("tandem", url.as_deref()).context("connecting to the viewer")?,
        (None, None) => anyhow::bail!("give --save FILE or --connect [URL]"),
    };
    let inlets = Inlets {
        session: ipc.json_inlet(Topic::Session)?,
        scene: ipc.json_inlet(Topic::Scene)?,
        state: ipc.slice_inlet(Topic::State)?,
        events: event_inlet(ipc.node(), ipc.services())?,
        hulls: ipc.slice_inlet(Topic::Hulls)?,
        frames: ipc.fixed_inlet(Topic::Frames)?,
        acks: ipc.fixed_inlet(Topic::Acks)?,
        plan: ipc.json_inlet(Topic::Plan)?,
        sim: ipc.slice_inlet(Topic::Sim)?,
        report: ipc.json_inlet(Topic::SimReport)?,
    };
    let status = ipc.fixed_outlet::<VizStatusMsg>(Topic::VizStatus)?;
    tracing::info!(prefix = ipc.services().prefix(), "waiting for the session's scene on {}", ipc.services().text(Topic::Scene));
    let mut shell = VizShell { inlets: &inlets, rec, live: None, scene_json: None, settings: None, session_meta: None };
    let i = &inlets;
    let woken: [&dyn Wakeable; 10] = [&i.session, &i.scene, &i.state, &i.events, &i.hulls, &i.frames, &i.acks, &i.plan, &i.sim, &i.report];
    let result = ipc.run(&woken, Duration::from_millis(args.status_interval_ms.max(1)), |wake| -> anyhow::Result<()> {
        if wake.tick {
            status.refresh()?;
            if let Some(l) = &shell.live {
                tracing::debug!(counters = ?l.counters(), "status");
                status.send_value(status_msg(l, false, false))?;
            }
            return Ok(());
        }
        shell.drain()
    });
    // what arrived before the stop is still logged, then the recording is closed
    let result = result.and_then(|why| shell.drain().map(|()| why));
    if let Some(l) = &shell.live {
        let c = l.counters();
        tracing::info!(
            states = c.states_logged,
            states_with_local_hulls = c.states_with_local_hulls,
            frames_received = c.frames_received,
            frames_logged = c.frames_logged,
            frames_skipped = c.frames_skipped,
            events = c.events_logged,
            events_missed = c.events_missed,
            rejections = c.rejections_logged,
            plans = c.plans_logged,
            sim_states = c.sim_states_logged,
            sim_states_missed = c.sim_states_missed,
            resyncs = c.resyncs,
            "logged"
        );
    }
    let flushed = match shell.rec.flush_with_timeout(Duration::from_millis(args.flush_timeout_ms)) {
        Ok(()) => {
            tracing::info!("recording flushed and closed");
            true
        }
        Err(e) => {
            tracing::error!("the recording could not be flushed: {e}");
            false
        }
    };
    if let Some(l) = &shell.live {
        // the supervisor (`tandem demo`) reads what the closed recording holds
        if let Err(e) = status.send_value(status_msg(l, true, !flushed)) {
            tracing::warn!("the final status could not be sent: {e}");
        }
    }
    drop(shell);
    result.map(|_| ())
}

/// What the recording holds, for the supervisor.
fn status_msg(live: &LiveViz, closed: bool, flush_failed: bool) -> VizStatusMsg {
    let c = live.counters();
    VizStatusMsg {
        layout_version: LAYOUT_VERSION,
        states_logged: c.states_logged,
        events_logged: c.events_logged,
        events_missed: c.events_missed,
        rejections_logged: c.rejections_logged,
        frames_received: c.frames_received,
        frames_logged: c.frames_logged,
        plans_logged: c.plans_logged,
        sim_states_logged: c.sim_states_logged,
        sim_states_missed: c.sim_states_missed,
        closed: u32::from(closed),
        flush_failed: u32::from(flush_failed),
    }
}
