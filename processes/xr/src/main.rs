//! `tandem-xr`: the frame source of a multi-process session, from a script (`--script`) or a
//! live OpenXR runtime (`--xr openxr --scene NAME`, docs/xr.md: one Vulkan-bound session that
//! renders the current state to the headset and gives the controller frames; `--headless` for
//! input only; `--mirror` for a desktop window showing the left eye). Hands the session to the
//! hierarchy, then sends one frame at a time and waits for its acknowledgement (lockstep).
//! After its own restart or the hierarchy's, it resynchronises from the published state.
//! Blocks on a wait set; exits 0 when the journal is finished. On SIGINT or SIGTERM a scripted
//! session stops at once; a live one asks its runtime to end the session
//! (`xrRequestExitSession`), sends its last frames and the END, and exits 0 once the hierarchy
//! has finished the journal (a second signal stops at once). When the runtime goes away
//! (its service stopped), tandem-xr says so and exits non-zero; every edit acknowledged so far
//! is in the journal (the hierarchy writes it before it acknowledges).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use iceoryx2::prelude::*;
use tandem_hull::{scene_padding, PaddingOverrides};
use tandem_hull::GroupPadding;
use tandem_ipc_types::port::{fixed_inlet, fixed_outlet, json_outlet, slice_inlet, Inlet, JsonOutlet, Outlet, SliceInlet};
use tandem_ipc_types::runtime::{current_cpu, LockstepPoll};
use tandem_ipc_types::{EditAckMsg, FrameMsg, HullItem, HullSetHeader, Ipc, IpcError, LinkStatusMsg, Services, SessionHeader, StateHeader, StateItem, Topic, LAYOUT_VERSION};
use tandem_journal::Scene;
use tandem_xr::hulls::{HullAgreement, HullCheck};
use tandem_xr::link::{LinkChange, LinkView};
use tandem_xr::lockstep::{LockstepClient, Reply};
use tandem_xr::openxr_input::{runtime_offers, EndOnFailure, FailureSlot, OpenXrSettings, OpenXrSource};
use tandem_xr::render::headset::HeadsetSettings;
use tandem_xr::render::live::{InputQueue, MomentSlot, RenderingSource};
use tandem_xr::render::mirror::MirrorSettings;
use tandem_xr::render::Moment;
use tandem_xr::script::Script;
use tandem_xr::source::LockstepSource;
use tandem_xr::GrammarSettings;

/// Where the controller frames come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum XrMode {
    /// A script (`--script`).
    Script,
    /// A live OpenXR runtime through the system loader: a Vulkan-bound session that renders and
    /// gives input (XR_KHR_vulkan_enable2), or a headless one for input only (`--headless`, or
    /// when the runtime offers only XR_MND_headless).
    Openxr,
}

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-xr", version, about)]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// Frame source.
    #[arg(long, value_enum, default_value_t = XrMode::Script)]
    xr: XrMode,
    /// The script to play (`--xr script`).
    #[arg(long, required_if_eq("xr", "script"))]
    script: Option<PathBuf>,
    /// The scene of a live session (`--xr openxr`): a bundled name or a .toml path.
    #[arg(long, required_if_eq("xr", "openxr"))]
    scene: Option<String>,
    /// The name recorded in the journal of a live session.
    #[arg(long, default_value = "openxr-live")]
    name: String,
    /// With `--xr openxr`: input only (a headless session), no rendering.
    #[arg(long)]
    headless: bool,
    /// With `--xr openxr` (rendering): a desktop window mirroring the left eye (X11: needs
    /// DISPLAY; without one the session runs without the mirror).
    #[arg(long, conflicts_with = "headless")]
    mirror: bool,
    /// With `--xr openxr` (rendering): how many controller frames may wait for the hierarchy
    /// before the oldest is dropped (bounds how far the drawn state lags behind the display).
    #[arg(long, default_value_t = tandem_xr::render::live::DEFAULT_MAX_QUEUED_FRAMES)]
    max_lag_frames: usize,
    /// With `--xr openxr` (rendering): never drop a controller frame, however far the drawn
    /// state lags (playback through a test runtime that does not pace its frames).
    #[arg(long)]
    lossless_input: bool,
    /// With `--xr openxr --headless`: controller frames per second (a headless session has no
    /// frame loop to pace it; docs/xr.md).
    #[arg(long, default_value_t = tandem_xr::script::FRAME_RATE_HZ, value_parser = clap::value_parser!(u64).range(1..=1000))]
    headless_hz: u64,
    /// Tick of the connection upkeep, in milliseconds.
    #[arg(long, default_value_t = 100)]
    tick_ms: u64,
    /// After sending a frame, how long to poll for its acknowledgement before blocking
    /// (microseconds; 0: block at once).
    #[arg(long, default_value_t = 50)]
    poll_us: u64,
    /// Padding radius of group hulls around member geometry, in metres (default: the scene's
    /// `hull_padding_m`; give tandem-hull the same).
    #[arg(long)]
    member_radius_m: Option<f64>,
    /// Extra padding of group hulls per nesting level, in metres (default: the scene's
    /// `hull_padding_m`; give tandem-hull the same).
    #[arg(long)]
    level_step_m: Option<f64>,
}


/// The session's name, scene and (scripted) script, from the arguments.
fn session_of(args: &Args) -> anyhow::Result<(String, Scene, Option<Script>)> {
    Ok(match args.xr {
        XrMode::Script => {
            let path = args.script.as_ref().context("--script FILE is needed with --xr script")?;
            let script = Script::try_load(path)?;
            (script.name.clone(), script.scene.clone(), Some(script))
        }
        XrMode::Openxr => {
            let s = args.scene.as_deref().context("--scene NAME is needed with --xr openxr")?;
            let scene = if s.ends_with(".toml") {
                Scene::try_load(std::path::Path::new(s))?
            } else {
                tandem_journal::scene::load_bundled_scene(s)?
            };
            (args.name.clone(), scene, None)
        }
    })
}

/// A live session through the OpenXR runtime: rendering (with the slot the headset draws
/// from) when it offers Vulkan and `--headless` is not given, else input only. The session ends
/// when the runtime fails (it went away); the failure slot says why.
fn connect_live(args: &Args, name: &str, scene: &Scene, padding: GroupPadding) -> anyhow::Result<(LockstepClient, Option<MomentSlot>, FailureSlot)> {
    let (headless, vulkan) = runtime_offers()?;
    let (xr, slot): (Box<dyn tandem_xr::session::FrameSource>, _) = if vulkan && !args.headless {
        let geometry = tandem_xr::SceneGeometry::try_with_padding(scene, padding)?;
        let settings = HeadsetSettings { mirror: args.mirror.then(MirrorSettings::default), ..HeadsetSettings::default() };
        let queue = if args.lossless_input { InputQueue::Lossless } else { InputQueue::Bounded(args.max_lag_frames.max(1)) };
        let xr = RenderingSource::spawn(&settings, geometry, &tandem_journal::State::new(scene), queue)?;
        tracing::info!(runtime = xr.runtime_name(), adapter = xr.adapter(), eye = ?xr.eye_size(), input = ?queue, mirror = xr.mirror().is_some(), "OpenXR session (Vulkan: rendering and input)");
        let slot = xr.slot();
        (Box::new(xr), Some(slot))
    } else {
        if !args.headless && headless {
            tracing::warn!("the runtime offers no XR_KHR_vulkan_enable2: input only, nothing is rendered");
        }
        if args.mirror {
            tracing::warn!("--mirror: a headless session renders nothing to mirror");
        }
        let settings = OpenXrSettings { headless_period_ns: 1_000_000_000 / args.headless_hz, ..OpenXrSettings::default() };
        let xr = OpenXrSource::connect(&settings)?;
        tracing::info!(runtime = xr.runtime_name(), space = xr.reference_space(), "OpenXR session (headless: input only)");
        (Box::new(xr), None)
    };
    let (wrapped, failure) = EndOnFailure::new(xr);
    let source = LockstepSource::with_frames(name, scene, Box::new(wrapped), GrammarSettings::default(), padding)?;
    Ok((LockstepClient::live(source), slot, failure))
}

/// The services tandem-xr uses.
struct Ports {
    session: JsonOutlet<SessionHeader>,
    frames: Outlet<FrameMsg, ()>,
    acks: Inlet<EditAckMsg, ()>,
    state: SliceInlet<StateItem, StateHeader>,
    hull_sets: SliceInlet<HullItem, HullSetHeader>,
    /// The bridge's status of the link to the robot host (two hosts only).
    link: Inlet<LinkStatusMsg, ()>,
}

impl Ports {
    fn open(node: &Node<Ipc>, services: &Services) -> Result<Ports, IpcError> {
        Ok(Ports {
            session: json_outlet(node, services, Topic::Session)?,
            frames: fixed_outlet(node, services, Topic::Frames)?,
            acks: fixed_inlet(node, services, Topic::Acks)?,
            state: slice_inlet(node, services, Topic::State)?,
            hull_sets: slice_inlet(node, services, Topic::Hulls)?,
            link: fixed_inlet(node, services, Topic::Link)?,
        })
    }

    /// Sends a frame, saying which CPU it leaves from (for the hierarchy's [`LockstepPoll`]);
    /// the headset draws it against the replica it was interpreted on.
    fn send(&self, mut msg: FrameMsg, source: &LockstepSource, slot: &Option<MomentSlot>) -> Result<(), IpcError> {
        msg.sender_cpu = current_cpu();
        self.frames.send_value(msg)?;
        if let (Some(slot), Some((frame, out))) = (slot, source.pending_view()) {
            slot.publish(Moment { frame: *frame, output: out.clone(), state: source.state().clone() });
        }
        Ok(())
    }

    /// Checks the published hull sets against the digests xr remembered.
    fn check_hulls(&self, check: &mut HullCheck) -> anyhow::Result<()> {
        while let Some(sample) = self.hull_sets.subscriber.receive().context("receiving a hull set")? {
            let h = *sample.user_header();
            tandem_ipc_types::runtime::check_layout("the hull process", h.layout_version)?;
            let theirs = tandem_hull::process::wire_digest(sample.payload())?;
            let verdict = check.check(h.state_seq, h.state_hash.as_str().unwrap_or_default(), theirs);
            log_agreement(h.state_seq, &verdict);
        }
        Ok(())
    }
}

/// Takes the bridge's link statuses: says when the link to the robot host goes down or comes
/// back, and has the headset mark the last state while it is down.
fn watch_link(ports: &Ports, view: &mut LinkView, slot: &Option<MomentSlot>) -> anyhow::Result<()> {
    while let Some(sample) = ports.link.subscriber.receive().context("receiving the link status")? {
        let status = *sample.payload();
        tandem_ipc_types::runtime::check_layout("the bridge", status.layout_version)?;
        match view.update(&status) {
            Some(LinkChange::Down { peer, downs }) => tracing::warn!(
                downs,
                "the link to the {peer} host is down: the headset shows the last state (marked) until it is back; what you do meanwhile is sent when it is"
            ),
            Some(LinkChange::Up { peer, downs }) => tracing::info!(downs, "the link to the {peer} host is up"),
            None => {}
        }
        if let Some(slot) = slot {
            slot.set_link_down(view.is_down());
        }
    }
    Ok(())
}

/// Remembers the digest of the hulls of the source's current state (for the live check) and
/// logs the verdicts of the published sets that waited for it.
fn remember_hulls(source: &LockstepSource, check: &mut HullCheck) {
    let hulls = source.grammar().hulls().current();
    if hulls.state_seq == source.state().seq && !check.knows(hulls.state_seq) {
        for (seq, verdict) in check.record(hulls.state_seq, source.state().hash_hex(), hulls.selection_digest()) {
            log_agreement(seq, &verdict);
        }
    }
}

fn log_agreement(seq: u64, verdict: &HullAgreement) {
    match verdict {
        HullAgreement::Agreed => tracing::debug!(seq, "tandem-hull's hulls agree with xr's"),
        HullAgreement::Differed { ours, theirs } => tracing::error!(
            seq,
            %ours,
            %theirs,
            "tandem-hull's hulls differ from those xr selects with: are both given the same padding (--member-radius-m, --level-step-m)?"
        ),
        HullAgreement::Unmatched | HullAgreement::Waiting => {}
    }
}

fn main() -> anyhow::Result<()> {
    tandem_ipc_types::runtime::init_tracing();
    let args = Args::parse();
    let (name, scene, script) = session_of(&args)?;
    let padding = scene_padding(&scene, &PaddingOverrides { member_radius_m: args.member_radius_m, level_step_m: args.level_step_m });
    tracing::info!(member_radius_m = padding.member_radius_m, level_step_m = padding.level_step_m, "group hull padding");
    let services = Services::new(&args.prefix)?;
    let node = tandem_ipc_types::node::create_node()?;
    let ports = Ports::open(&node, &services)?;
    let live = script.is_none();
    let (mut client, slot, failure) = match script {
        Some(script) => (LockstepClient::scripted(script, GrammarSettings::default(), padding)?, None, FailureSlot::default()),
        None => connect_live(&args, &name, &scene, padding)?,
    };
    let mut hull_check = HullCheck::default();
    let spec = serde_json::to_vec(&client.source().session_spec()?)?;
    ports.session.send_bytes(SessionHeader { layout_version: LAYOUT_VERSION }, &spec)?;
    tracing::info!(session = %name, "session offered on {}", services.text(Topic::Session));
    let waitset = WaitSetBuilder::new().create::<Ipc>().context("creating the wait set")?;
    let acks_guard = waitset.attach_notification(&ports.acks.listener).context("attaching")?;
    let state_guard = waitset.attach_notification(&ports.state.listener).context("attaching")?;
    let hulls_guard = waitset.attach_notification(&ports.hull_sets.listener).context("attaching")?;
    let link_guard = waitset.attach_notification(&ports.link.listener).context("attaching")?;
    let mut link = LinkView::default();
    let tick = waitset.attach_interval(Duration::from_millis(args.tick_ms)).context("attaching")?;
    let mut lockstep = LockstepPoll::new(Duration::from_micros(args.poll_us), LockstepPoll::STEP_LIMIT);
    // set after a first SIGINT/SIGTERM in a live session: end the session, then the journal
    let end_asked = std::cell::Cell::new(false);
    let mut step = |id: WaitSetAttachmentId<Ipc>| -> anyhow::Result<bool> {
        lockstep.begin_step();
        if end_asked.get() {
            client.request_exit()?;
        }
        if id.has_event_from(&tick) {
            ports.session.refresh()?;
            ports.frames.refresh()?;
            if let Reply::Send(msg) = client.on_tick()? {
                ports.send(*msg, client.source(), &slot)?;
            }
        }
        if id.has_event_from(&acks_guard) {
            ports.acks.drain_wakeups()?;
        }
        if id.has_event_from(&state_guard) {
            ports.state.drain_wakeups()?;
        }
        if id.has_event_from(&hulls_guard) {
            ports.hull_sets.drain_wakeups()?;
        }
        if id.has_event_from(&link_guard) {
            ports.link.drain_wakeups()?;
            watch_link(&ports, &mut link, &slot)?;
        }
        // The hierarchy sends a frame's acknowledgement before the state that frame made, so an
        // acknowledgement that arrived after the acks were read but before a state is read first:
        // the state then reads as the journal's answer to the frame in flight, not as a restart.
        let mut state: Option<StateHeader> = None;
        loop {
            while let Some(sample) = ports.acks.subscriber.receive().context("receiving an acknowledgement")? {
                let ack = sample.payload();
                match client.on_ack(ack)? {
                    Reply::Finished => {
                        tracing::info!(seq = ack.state_seq, frames = ack.frame_index, "session complete: journal finished");
                        return Ok(true);
                    }
                    Reply::Send(msg) => {
                        lockstep.set_peer_cpu(ack.sender_cpu);
                        ports.send(*msg, client.source(), &slot)?;
                        // the hierarchy answers within microseconds: poll for the acknowledgement
                        // briefly instead of sleeping until the wake-up (LockstepPoll backs off when
                        // answers take longer, and returns to the wait set after its step limit)
                        lockstep.wait(|| ports.acks.subscriber.has_samples())?;
                    }
                    Reply::Wait => {}
                }
            }
            if let Some(h) = state.take() {
                match client.on_state(&h)? {
                    Reply::Finished => {
                        tracing::info!(seq = h.seq, "the journal is finished");
                        return Ok(true);
                    }
                    Reply::Send(msg) => ports.send(*msg, client.source(), &slot)?,
                    Reply::Wait => {}
                }
            }
            match ports.state.subscriber.receive().context("receiving the state")? {
                Some(sample) => state = Some(*sample.user_header()),
                None => break,
            }
        }
        remember_hulls(client.source(), &mut hull_check);
        ports.check_hulls(&mut hull_check)?;
        Ok(false)
    };
    // iceoryx2's signal handler is in place once the wait set has looked for a signal
    let _ = waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::ZERO);
    tandem_xr::openxr_input::restart_calls_interrupted_by_signals();
    let mut result = tandem_ipc_types::runtime::run_wait_set_until(&waitset, &mut step);
    if live && matches!(result, Ok(Some(_))) {
        tracing::info!("stopping: asking the OpenXR runtime to end the session (xrRequestExitSession); the journal is finished after its last frame (signal again to stop at once)");
        end_asked.set(true);
        // the signal is still pending in iceoryx2's handler (the wait set returned on the
        // interrupted wait): a look without waiting takes it (and handles nothing: what is ready
        // stays ready), so that only a second signal stops the drain
        let _ = waitset.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::ZERO);
        result = tandem_ipc_types::runtime::run_wait_set_until(&waitset, &mut step);
    }
    tracing::info!(agreed = hull_check.agreed, differed = hull_check.differed, unmatched = hull_check.unmatched, "tandem-hull's hull sets checked against xr's");
    let polls = lockstep.stats();
    tracing::info!(answered = polls.answered, ran_out = polls.ran_out, skipped = polls.skipped, shared_cpu = polls.shared_cpu, moved = polls.moved, "lockstep polls for acknowledgements");
    result?;
    if let Some(e) = failure.failure() {
        anyhow::bail!("{e}; the journal was finished with every frame and edit up to then (tandem journal verify checks it)");
    }
    Ok(())
}
