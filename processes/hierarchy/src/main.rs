//! `tandem-hierarchy`: owns the journal. Waits for a session from xr (or resumes the journal
//! it finds), answers every frame with an acknowledgement, publishes the state (kept for late
//! joiners), the scene, and the assembly spec on export. Blocks on a wait set; stops cleanly
//! on SIGINT or SIGTERM.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;
use tandem_hierarchy::HierarchyCore;
use tandem_ipc_types::runtime::{current_cpu, LockstepPoll};
use tandem_ipc_types::port::{event_outlet, JsonOutlet, Outlet, SliceOutlet};
use tandem_ipc_types::shell::{Shell, Wake};
use tandem_ipc_types::{
    AssemblySpecHeader, EditAckMsg, EventHeader, FrameMsg, SceneHeader, SessionHeader, SessionSpec,
    StateHeader, StateItem, Topic, LAYOUT_VERSION,
};
use tandem_journal::EditEvent;

/// Command-line arguments.
#[derive(Debug, Parser)]
#[command(name = "tandem-hierarchy", version, about)]
struct Args {
    /// Service prefix of the session.
    #[arg(long, default_value = "tandem")]
    prefix: String,
    /// The journal file (resumed if it exists).
    #[arg(long)]
    journal: PathBuf,
    /// How often late joiners are connected, in milliseconds.
    #[arg(long, default_value_t = 100)]
    connect_interval_ms: u64,
    /// After answering a frame, how long to poll for the next one before blocking again
    /// (microseconds; 0: block at once). A lockstep source answers within microseconds.
    #[arg(long, default_value_t = 50)]
    poll_us: u64,
    /// Study label: the participant, recorded in the journal's metadata (`study.participant`).
    #[arg(long)]
    participant: Option<String>,
    /// Study label: the condition (`study.condition`).
    #[arg(long)]
    condition: Option<String>,
    /// Study label: the task (`study.task`).
    #[arg(long)]
    task: Option<String>,
}


struct Outlets {
    acks: Outlet<EditAckMsg, ()>,
    events: JsonOutlet<EventHeader>,
    state: SliceOutlet<StateItem, StateHeader>,
    scene: JsonOutlet<SceneHeader>,
    spec: JsonOutlet<AssemblySpecHeader>,
}

fn publish_events(out: &Outlets, epoch: u64, frame_index: u64, events: &[EditEvent]) -> anyhow::Result<()> {
    for e in events {
        let header = EventHeader { layout_version: LAYOUT_VERSION, epoch, seq: e.seq, frame_index };
        out.events.send_bytes(header, &serde_json::to_vec(e)?)?;
    }
    Ok(())
}

fn publish_state(core: &HierarchyCore, out: &Outlets) -> anyhow::Result<()> {
    if let (Some(h), Some(s)) = (core.state_header(), core.state()) {
        let mut items = Vec::new();
        tandem_ipc_types::statewire::encode(s, &mut items);
        out.state.send_slice(h, &items)?;
    }
    Ok(())
}

fn publish_scene(core: &HierarchyCore, out: &Outlets, epoch: u64) -> anyhow::Result<()> {
    if let Some(scene) = core.scene() {
        out.scene.send_bytes(SceneHeader { layout_version: LAYOUT_VERSION, epoch }, scene.to_canonical_json()?.as_bytes())?;
    }
    Ok(())
}

fn publish_spec(core: &HierarchyCore, out: &Outlets) -> anyhow::Result<()> {
    if let (Some(h), Some(s), Some(scene)) = (core.state_header(), core.state(), core.scene()) {
        let header = AssemblySpecHeader { layout_version: LAYOUT_VERSION, seq: h.seq, state_hash: h.state_hash };
        out.spec.send_bytes(header, &tandem_ipc_types::spec::encode_spec(scene, s)?)?;
    }
    Ok(())
}

fn main() -> anyhow::Result<()> {
    tandem_ipc_types::runtime::init_tracing();
    let args = Args::parse();
    let epoch = u64::from(std::process::id());
    let shell = Shell::open(&args.prefix)?;
    let session = shell.json_inlet::<SessionHeader>(Topic::Session)?;
    let frames = shell.fixed_inlet::<FrameMsg>(Topic::Frames)?;
    let out = Outlets {
        acks: shell.fixed_outlet::<EditAckMsg>(Topic::Acks)?,
        events: event_outlet::<EventHeader>(shell.node(), shell.services())?,
        state: shell.slice_outlet::<StateItem, StateHeader>(Topic::State)?,
        scene: shell.json_outlet::<SceneHeader>(Topic::Scene)?,
        spec: shell.json_outlet::<AssemblySpecHeader>(Topic::Spec)?,
    };
    let mut core = HierarchyCore::new(&args.journal, epoch);
    core.set_study(
        tandem_journal::journal::StudyLabels::try_new(args.participant.clone(), args.condition.clone(), args.task.clone())
            .context("the study labels (--participant, --condition, --task)")?,
    );
    if core.journal_exists() {
        let r = core.resume().with_context(|| format!("resuming {}", args.journal.display()))?;
        tracing::info!(
            events = r.events_kept,
            frames = r.frames_kept,
            frames_dropped = r.frames_dropped,
            "resumed {}",
            args.journal.display()
        );
        publish_scene(&core, &out, epoch)?;
        // the events before the crash again (frame 0: republished), for observers that missed
        // the last ones; they skip the seqs they already have
        publish_events(&out, epoch, 0, core.resumed_events())?;
        publish_state(&core, &out)?;
        if core.state().is_some_and(|s| s.is_exported()) {
            publish_spec(&core, &out)?;
        }
    } else {
        tracing::info!("waiting for a session on {}", shell.services().text(Topic::Session));
    }
    let mut lockstep = LockstepPoll::new(Duration::from_micros(args.poll_us), LockstepPoll::STEP_LIMIT);
    let step = |wake: Wake| -> anyhow::Result<()> {
        if wake.tick {
            out.acks.refresh()?;
            out.events.refresh()?;
            out.state.refresh()?;
            out.scene.refresh()?;
            out.spec.refresh()?;
        }
        if !core.is_started() {
            if let Some(sample) = session.subscriber.receive().context("receiving the session")? {
                tandem_ipc_types::runtime::check_layout("xr", sample.user_header().layout_version)?;
                let spec: SessionSpec = serde_json::from_slice(sample.payload()).context("decoding the session")?;
                core.start(&spec)?;
                tracing::info!("journal {} created", args.journal.display());
                publish_scene(&core, &out, epoch)?;
                publish_state(&core, &out)?;
            }
        }
        // a lockstep source sends its next frame right after our acknowledgement: poll for it
        // briefly instead of sleeping until the wake-up (LockstepPoll backs off from a source
        // that does not answer that fast, and returns to the wait set after its step limit)
        lockstep.begin_step();
        loop {
            let mut handled = false;
            while let Some(sample) = frames.subscriber.receive().context("receiving a frame")? {
                // handled where it lies in shared memory: only the parts used are read
                let msg = sample.payload();
                handled = true;
                lockstep.set_peer_cpu(msg.sender_cpu);
                match core.handle(msg)? {
                    Some(mut h) => {
                        h.ack.sender_cpu = current_cpu();
                        out.acks.send_value(h.ack)?;
                        publish_events(&out, epoch, msg.frame_index, &h.events)?;
                        if h.state_changed {
                            publish_state(&core, &out)?;
                            tracing::debug!(frame = msg.frame_index, seq = h.ack.state_seq, "state published");
                        }
                        if h.exported {
                            publish_spec(&core, &out)?;
                            tracing::info!(seq = h.ack.state_seq, "exported: assembly spec published");
                        }
                        if h.ack.finished == 1 {
                            tracing::info!(seq = h.ack.state_seq, "journal finished");
                        }
                    }
                    None => {
                        tracing::debug!(frame = msg.frame_index, expected = core.frames_journaled() + 1, "out-of-sequence frame ignored");
                        publish_state(&core, &out)?;
                    }
                }
            }
            if !handled || !lockstep.wait(|| frames.subscriber.has_samples())? {
                break;
            }
        }
        Ok(())
    };
    let result = shell.run(&[&session, &frames], Duration::from_millis(args.connect_interval_ms), step);
    let polls = lockstep.stats();
    tracing::info!(answered = polls.answered, ran_out = polls.ran_out, skipped = polls.skipped, shared_cpu = polls.shared_cpu, moved = polls.moved, "lockstep polls for the next frame");
    // what was journaled reaches the disk whether the loop stopped on a signal or an error
    core.sync()?;
    result?;
    Ok(())
}
