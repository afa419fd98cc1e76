//! Whether the Rerun logging core keeps up with a live session: 90 Hz controller frames and
//! 60 Hz simulator states, delivered in real time by a producer thread to one logging thread
//! (what the tandem-viz process does), written to an .rrd file sink.
//!
//! Frames are the recorded frames of tests/journals/script-gear-train.mcap with the grammar's
//! output for each (poses, rays, selection, visibility), looped; every state change of that
//! session is logged with its hulls when the frames reach it. Simulator states move the UR5's
//! joints and the five gear-train objects. Prints the logging cost per call (p50 / p99 / max,
//! microseconds) per kind, and the backlog (messages sent but not yet logged) sampled every
//! 100 ms: a logger that keeps up has a backlog that stays near zero and does not grow.
//!
//! `cargo run --release -p tandem-tools --bin bench-viz [-- --secs N | --smoke]` (`--smoke`: one
//! second; run by the test suite)

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::Context;
use glam::{DQuat, DVec3};
use tandem_hull::HullSet;
use tandem_journal::{Journal, State};
use tandem_xr::session::META_GRAMMAR_SETTINGS;
use tandem_xr::{ControllerFrame, FrameOutput, FrameRecord, Grammar, GrammarSettings, SceneGeometry};
use tandem_viz::{SceneHulls, VizLogger};

const FRAME_HZ: f64 = 90.0;
const SIM_HZ: f64 = 60.0;

enum Msg {
    State(Box<(State, HullSet)>),
    Frame(Box<(u64, ControllerFrame, FrameOutput)>),
    Sim(f64, [f64; 6], Vec<(usize, tandem_journal::Pose)>),
}

fn percentile(v: &mut [u64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable();
    let i = ((v.len() as f64 - 1.0) * p).round() as usize;
    v[i.min(v.len() - 1)] as f64 / 1e3
}

/// Options of bench-viz.
#[derive(Debug, clap::Parser)]
#[command(about = "Whether the Rerun logging core keeps up with a live session")]
struct Args {
    /// Seconds of live session to deliver.
    #[arg(long, default_value_t = 20.0)]
    secs: f64,
    /// One second (the test suite runs it).
    #[arg(long)]
    smoke: bool,
}

/// The recorded session, ready to replay: frames with the grammar's output, every state with
/// its hulls, and the final object poses (which the simulator states wobble).
struct Session {
    journal: Journal,
    states: Vec<(State, HullSet)>,
    frames: Vec<(u64, ControllerFrame, FrameOutput)>,
    last_poses: Vec<tandem_journal::Pose>,
}

fn load_session(path: &Path) -> anyhow::Result<Session> {
    let journal = Journal::open(path)?;
    let settings: GrammarSettings = serde_json::from_str(
        journal.meta.get(META_GRAMMAR_SETTINGS).context("the script journal has no grammar settings")?,
    )?;
    let padding = tandem_hull::padding_from_metadata(&journal.meta, &journal.scene)?;
    let mut grammar = Grammar::new(SceneGeometry::try_with_padding(&journal.scene, padding)?, settings);
    let mut hulls = SceneHulls::try_new(&journal.scene, padding)?;
    let mut states: Vec<(State, HullSet)> = Vec::new();
    for seq in 0..=journal.len() {
        let s = journal.state_at(seq)?;
        let set = hulls.try_update(&s)?;
        states.push((s, set));
    }
    let mut frames: Vec<(u64, ControllerFrame, FrameOutput)> = Vec::new();
    for m in journal.frames() {
        let r: FrameRecord = serde_json::from_slice(journal.message_bytes(m))?;
        let (state, _) = states.get(r.state_seq as usize).context("a frame's seq is past the journal")?;
        let out = grammar.step(&r.frame, state);
        frames.push((r.state_seq, r.frame, out));
    }
    anyhow::ensure!(!frames.is_empty(), "the script journal has no frames");
    let last_poses = states
        .last()
        .map(|(s, _)| s.objects().iter().map(|o| tandem_journal::Pose::new(o.pose.translation, o.pose.rotation)).collect())
        .unwrap_or_default();
    Ok(Session { journal, states, frames, last_poses })
}

/// The producer thread: frames at 90 Hz (each new state before the first frame against it)
/// and simulator states at 60 Hz, in real time, for `secs`; counts what it sent in `sent`.
fn spawn_producer(
    secs: f64,
    states: Vec<(State, HullSet)>,
    frames: Vec<(u64, ControllerFrame, FrameOutput)>,
    last_poses: Vec<tandem_journal::Pose>,
    tx: mpsc::Sender<Msg>,
    sent: Arc<AtomicU64>,
) -> std::thread::JoinHandle<anyhow::Result<()>> {
    std::thread::spawn(move || -> anyhow::Result<()> {
        let start = Instant::now();
        let total = Duration::from_secs_f64(secs);
        let (mut k_frame, mut k_sim) = (0u64, 0u64);
        let mut last_seq = u64::MAX;
        loop {
            let t_frame = Duration::from_secs_f64(k_frame as f64 / FRAME_HZ);
            let t_sim = Duration::from_secs_f64(k_sim as f64 / SIM_HZ);
            let next = t_frame.min(t_sim);
            if next >= total {
                break;
            }
            if let Some(wait) = next.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            if t_frame <= t_sim {
                let (seq, mut frame, out) = frames[k_frame as usize % frames.len()].clone();
                frame.time_ns = (k_frame as f64 / FRAME_HZ * 1e9) as u64;
                if seq != last_seq {
                    last_seq = seq;
                    let (s, h) = states[seq as usize].clone();
                    tx.send(Msg::State(Box::new((s, h))))?;
                    sent.fetch_add(1, Ordering::SeqCst);
                }
                tx.send(Msg::Frame(Box::new((seq, frame, out))))?;
                k_frame += 1;
            } else {
                let t = k_sim as f64 / SIM_HZ;
                let q = [0.0, -1.2, 1.0, -1.4, -1.57, 0.0].map(|x: f64| x + 0.3 * (t * 0.7 + x).sin());
                let objects = last_poses
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let wobble = DVec3::new(0.0, 0.0, 0.01 * (t + i as f64).sin());
                        (i, tandem_journal::Pose::new(p.translation + wobble, DQuat::from_rotation_z(0.1 * t) * p.rotation))
                    })
                    .collect();
                tx.send(Msg::Sim(t, q, objects))?;
                k_sim += 1;
            }
            sent.fetch_add(1, Ordering::SeqCst);
        }
        Ok(())
    })
}

/// The logging costs per kind (nanoseconds per call) and the backlog samples.
#[derive(Default)]
struct Costs {
    frame: Vec<u64>,
    sim: Vec<u64>,
    state: Vec<u64>,
    backlog: Vec<u64>,
}

/// The logging thread's loop: logs every message until the producer is done.
fn consume(viz: &mut VizLogger, names: &[String], rx: &mpsc::Receiver<Msg>, sent: &AtomicU64) -> anyhow::Result<Costs> {
    let mut costs = Costs::default();
    let mut received = 0u64;
    let started = Instant::now();
    let mut next_sample = Duration::from_millis(100);
    loop {
        let msg = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(m) => Some(m),
            Err(mpsc::RecvTimeoutError::Timeout) => None,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        };
        if let Some(msg) = msg {
            received += 1;
            let t0 = Instant::now();
            match msg {
                Msg::State(b) => {
                    let (s, h) = *b;
                    viz.log_state(s.seq, 0, &s, &h)?;
                    costs.state.push(t0.elapsed().as_nanos() as u64);
                }
                Msg::Frame(b) => {
                    let (seq, frame, out) = *b;
                    viz.log_frame(seq, &frame, Some(&out))?;
                    costs.frame.push(t0.elapsed().as_nanos() as u64);
                }
                Msg::Sim(t, q, objects) => {
                    let named: Vec<(&str, tandem_journal::Pose)> =
                        objects.iter().map(|(i, p)| (names[*i].as_str(), *p)).collect();
                    viz.log_sim_state(t, &q, &named)?;
                    costs.sim.push(t0.elapsed().as_nanos() as u64);
                }
            }
        }
        if started.elapsed() >= next_sample {
            costs.backlog.push(sent.load(Ordering::SeqCst).saturating_sub(received));
            next_sample += Duration::from_millis(100);
        }
    }
    Ok(costs)
}

fn main() -> anyhow::Result<()> {
    let args = <Args as clap::Parser>::parse();
    let secs = if args.smoke { 1.0 } else { args.secs };
    anyhow::ensure!(secs > 0.0 && secs.is_finite(), "--secs needs a positive number of seconds, not {secs}");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/journals/script-gear-train.mcap");
    let Session { journal, states, frames, last_poses } = load_session(&path)?;
    let names: Vec<String> = journal.scene.objects.iter().map(|o| o.name.clone()).collect();

    let dir = tempfile::tempdir()?;
    let rrd = dir.path().join("bench-viz.rrd");
    let rec = tandem_viz::recording_to_file("tandem-bench", &rrd)?;
    let mut viz = VizLogger::try_new(rec, &journal.scene)?;

    let sent = Arc::new(AtomicU64::new(0));
    let (tx, rx) = mpsc::channel::<Msg>();
    let producer = spawn_producer(secs, states, frames, last_poses, tx, sent.clone());
    let started = Instant::now();
    let mut costs = consume(&mut viz, &names, &rx, &sent)?;
    producer.join().map_err(|_| anyhow::anyhow!("the producer thread panicked"))??;
    let flush_start = Instant::now();
    viz.flush()?;
    let flush_ms = flush_start.elapsed().as_secs_f64() * 1e3;
    let wall_s = started.elapsed().as_secs_f64();
    let rrd_bytes = std::fs::metadata(&rrd).map(|m| m.len()).unwrap_or(0);

    let n = (costs.frame.len(), costs.sim.len(), costs.state.len());
    println!("bench-viz: {secs:.0} s at {FRAME_HZ} Hz frames + {SIM_HZ} Hz sim states, one logging thread, .rrd file sink");
    println!("  frames logged {}, sim states {}, hierarchy states {}; wall {wall_s:.2} s", n.0, n.1, n.2);
    for (name, v) in [("log_frame", &mut costs.frame), ("log_sim_state", &mut costs.sim), ("log_state", &mut costs.state)] {
        let max = v.iter().copied().max().unwrap_or(0) as f64 / 1e3;
        println!(
            "  {name:<14} p50 {:>8.1} µs   p99 {:>8.1} µs   max {:>8.1} µs",
            percentile(v, 0.5),
            percentile(v, 0.99),
            max
        );
    }
    let backlog = &costs.backlog;
    let half = backlog.len() / 2;
    let max_first = backlog[..half].iter().copied().max().unwrap_or(0);
    let max_second = backlog[half..].iter().copied().max().unwrap_or(0);
    let mean = backlog.iter().sum::<u64>() as f64 / backlog.len().max(1) as f64;
    println!(
        "  backlog (sent − logged, every 100 ms, {} samples): mean {mean:.2}, max first half {max_first}, max second half {max_second}, last {}",
        backlog.len(),
        backlog.last().copied().unwrap_or(0)
    );
    println!("  final flush {flush_ms:.1} ms; .rrd {:.1} MiB", rrd_bytes as f64 / (1024.0 * 1024.0));
    let budget_us = 1e6 / (FRAME_HZ + SIM_HZ);
    println!("  budget per message at {:.0} msg/s: {budget_us:.0} µs", FRAME_HZ + SIM_HZ);
    Ok(())
}
