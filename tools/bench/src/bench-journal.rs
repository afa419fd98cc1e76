//! Journal benchmarks: append 1M events (buffered, and fsync'd per event), rebuild the state
//! from a 1M-event journal (reading and decoding on two threads, as `Journal::open` does on
//! this machine, and on one), `state_at` at random seqs warm (journal open) and cold (open +
//! seek, as `tandem inspect --at` pays it); the peer, Python's `mcap`, reads the same file and
//! decodes what ours decodes: the edit topic's JSON (snapshots and frames are read past, by
//! both), alternating with ours. The peer's event count and last state hash must equal ours.
//! Usage:
//! `cargo run --release -p tandem-bench --bin bench-journal -- [--events N] [--durable-events N] [--reps N] [--smoke]`
//! (`--smoke`: 3,000 events, every check, seconds; run by the test suite).

use std::path::Path;
use std::process::Command as Proc;

use nix::sched::{sched_setaffinity, CpuSet};
use nix::unistd::Pid;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use glam::{DQuat, DVec3};
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use tandem_journal::journal::{Durability, JournalOptions};
use tandem_journal::scene::load_bundled_scene;
use tandem_journal::{Command, GroupId, Journal, JournalWriter, Pose};

fn bar(n: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(n);
    if let Ok(style) = ProgressStyle::with_template("{msg:>24} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})") {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(what.to_string());
    pb
}

/// A deterministic stream of commands that the hierarchy accepts, as a session would make:
/// mostly pose edits, with groups made, toggled, undone and redone.
fn command(i: u64, state: &tandem_journal::State, rng: &mut rand_chacha::ChaCha8Rng) -> Command {
    let names = ["shaft_in", "shaft_out", "gear_a", "gear_b", "gear_c"];
    let have1 = state.group(GroupId(1)).is_some();
    match i % 10 {
        0 if !have1 => Command::CreateGroup { objects: vec!["gear_a".into(), "gear_b".into()] },
        3 if have1 => Command::ToggleMode { group: GroupId(1) },
        5 if state.undo_redo_depth().0 > 0 => Command::Undo,
        6 if state.undo_redo_depth().1 > 0 => Command::Redo,
        _ => Command::SetObjectPose {
            object: names[rng.random_range(0..names.len())].into(),
            pose: Pose::new(
                DVec3::new(rng.random_range(0.2..0.6), rng.random_range(-0.4..0.4), rng.random_range(0.0..0.1)),
                DQuat::from_rotation_z(rng.random_range(-3.0..3.0)),
            ),
        },
    }
}

fn write_journal(path: &Path, n: u64, durability: Durability) -> anyhow::Result<Duration> {
    let scene = load_bundled_scene("gear-train")?;
    let opts = JournalOptions { durability, ..JournalOptions::default() };
    let mut w = JournalWriter::create(path, &scene, opts)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let pb = bar(n, if durability == Durability::Fsync { "append (fsync each)" } else { "append (buffered)" });
    let t = Instant::now();
    for i in 0..n {
        let c = command(i, w.state(), &mut rng);
        w.submit(i * 1_000_000, &c).with_context(|| format!("command {i}: {c:?}"))?;
        if i % 4096 == 0 {
            pb.set_position(i);
        }
    }
    w.finish()?;
    let dt = t.elapsed();
    pb.finish_and_clear();
    Ok(dt)
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The peer: Python's `mcap` reads the file and `json.loads` every edit message (the topic ours
/// decodes); prints the count, the last event's state hash and the seconds.
const PEER: &str = r#"
import json, sys, time
from mcap.reader import make_reader
t = time.perf_counter(); n = 0; last = None
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages(topics=["/tandem/edit"]):
        last = json.loads(message.data); n += 1
dt = time.perf_counter() - t
print(n, last["state_hash"] if last else "-", dt)
"#;

fn run_peer(path: &Path) -> anyhow::Result<(u64, String, f64)> {
    let out = Proc::new("python3").arg("-c").arg(PEER).arg(path).output().context("python3 runs")?;
    if !out.status.success() {
        bail!("the Python mcap peer failed (run `bash tools/setup.sh`): {}", String::from_utf8_lossy(&out.stderr));
    }
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut parts = text.split_whitespace();
    let n = parts.next().and_then(|s| s.parse().ok()).context("peer: count")?;
    let hash = parts.next().context("peer: hash")?.to_string();
    let secs = parts.next().and_then(|s| s.parse().ok()).context("peer: seconds")?;
    Ok((n, hash, secs))
}

/// Opens (reads and decodes) the journal on the calling thread restricted to one CPU, so that
/// `Journal::open` decodes on one thread (it uses the thread's available parallelism).
fn open_on_one_cpu(path: &Path) -> anyhow::Result<(Journal, Duration)> {
    let path = path.to_path_buf();
    std::thread::spawn(move || -> anyhow::Result<(Journal, Duration)> {
        let mut one = CpuSet::new();
        one.set(nix::sched::sched_getcpu().unwrap_or(0))?;
        sched_setaffinity(Pid::from_raw(0), &one)?;
        if std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) != 1 {
            bail!("could not restrict the decoding thread to one CPU");
        }
        let t = Instant::now();
        let j = Journal::open(&path)?;
        Ok((j, t.elapsed()))
    })
    .join()
    .map_err(|_| anyhow::anyhow!("the one-CPU thread panicked"))?
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The journal's writes, replays and seeks against the same-work Python mcap peer.
#[derive(clap::Parser)]
struct Args {
    /// Events in the big journal.
    #[arg(long, default_value_t = 1_000_000)]
    events: u64,
    /// Events written durably (an fsync each).
    #[arg(long, default_value_t = 2_000)]
    durable_events: u64,
    /// Repetitions of each measurement.
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Tiny sizes (seconds; the test suite runs it).
    #[arg(long)]
    smoke: bool,
}

fn main() -> anyhow::Result<()> {
    let mut args = <Args as clap::Parser>::parse();
    // warm and cold seeks per measurement
    let (seeks, cold_seeks): (u64, usize) = if args.smoke { (50, 2) } else { (2000, 5) };
    if args.smoke {
        (args.events, args.durable_events, args.reps) = (3_000, 20, 1);
    }
    let Args { events, durable_events: durable, reps, .. } = args;
    if reps == 0 {
        bail!("--reps needs at least 1");
    }
    let dir = tempfile::tempdir()?;
    let big = dir.path().join("big.mcap");
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    println!("# bench-journal: {events} events (buffered), {durable} events (fsync each), {reps} alternating reps of read + decode; {cpus} CPUs");

    let buffered = write_journal(&big, events, Durability::Buffered)?;
    let size = std::fs::metadata(&big)?.len();
    println!(
        "append buffered   {events} events in {:.3} s = {:.2} µs/event ({:.0} events/s), file {:.1} MB",
        buffered.as_secs_f64(),
        buffered.as_secs_f64() * 1e6 / events as f64,
        events as f64 / buffered.as_secs_f64(),
        size as f64 / 1e6
    );
    let small = dir.path().join("durable.mcap");
    let d = write_journal(&small, durable, Durability::Fsync)?;
    let per = d.as_secs_f64() / durable as f64;
    println!(
        "append durable    {durable} events in {:.3} s = {:.3} ms/event (each fsync'd); 1M events would take {:.0} s at this rate",
        d.as_secs_f64(),
        per * 1e3,
        per * 1e6
    );

    // read + decode, alternating: ours on all CPUs, ours on one, the peer (same file, the
    // edit topic decoded by each)
    let (mut ours_all, mut ours_one, mut peer) = (Vec::new(), Vec::new(), Vec::new());
    let mut journal = None;
    for _ in 0..reps {
        let t = Instant::now();
        let j = Journal::open(&big)?;
        ours_all.push(t.elapsed().as_secs_f64());
        let (j1, dt1) = open_on_one_cpu(&big)?;
        ours_one.push(dt1.as_secs_f64());
        let (n, hash, secs) = run_peer(&big)?;
        peer.push(secs);
        let last = j.events().last().map(|e| e.event.state_hash.clone()).unwrap_or_default();
        if n != j.len() || hash != last {
            bail!("the peer decoded {n} edit events ending in {hash}; ours {} ending in {last}", j.len());
        }
        if j1.len() != j.len() || j1.events().last().map(|e| &e.event) != j.events().last().map(|e| &e.event) {
            bail!("decoding on one CPU gave another journal than on {cpus}");
        }
        journal = Some(j);
    }
    let journal = journal.context("no rep")?;
    let t = Instant::now();
    let state = journal.rebuild()?;
    let fold = t.elapsed();
    if state.hash_hex() != journal.events().last().map(|e| e.event.state_hash.clone()).unwrap_or_default() {
        bail!("the rebuilt state does not match the journal's last hash");
    }
    let (all, one, py) = (median(&mut ours_all), median(&mut ours_one), median(&mut peer));
    println!("rebuild           fold {:.3} s (target ≤ 0.5 s); read+decode median of {reps}: {all:.3} s on {cpus} threads, {one:.3} s on one", fold.as_secs_f64());
    println!(
        "peer              python mcap read + json.loads of the {} edit messages (median of {reps}): {py:.3} s; ours {:.1}× faster on {cpus} threads, {:.1}× on one",
        journal.len(),
        py / all,
        py / one
    );

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let pb = bar(seeks, "state_at");
    let mut times = Vec::with_capacity(seeks as usize);
    for i in 0..seeks {
        let seq = rng.random_range(0..=journal.len());
        let t = Instant::now();
        let s = journal.state_at(seq)?;
        times.push(t.elapsed());
        if seq > 0 && s.hash_hex() != journal.events()[seq as usize - 1].event.state_hash {
            bail!("state_at({seq}) is wrong");
        }
        pb.set_position(i);
    }
    pb.finish_and_clear();
    times.sort();
    println!(
        "state_at warm     {seeks} random seqs, journal open: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (target ≤ 1 ms)",
        percentile(&times, 0.5).as_secs_f64() * 1e6,
        percentile(&times, 0.99).as_secs_f64() * 1e6,
        times.last().map(|d| d.as_secs_f64() * 1e6).unwrap_or(0.0)
    );
    // cold: open the file and seek, as `tandem inspect JOURNAL --at SEQ` does
    let mut cold = Vec::new();
    for _ in 0..cold_seeks {
        let seq = rng.random_range(0..=journal.len());
        let t = Instant::now();
        let j = Journal::open(&big)?;
        let s = j.state_at(seq)?;
        cold.push(t.elapsed().as_secs_f64());
        if seq > 0 && s.hash_hex() != journal.events()[seq as usize - 1].event.state_hash {
            bail!("cold state_at({seq}) is wrong");
        }
    }
    println!("state_at cold     open + seek, {cold_seeks} random seqs: median {:.3} s (the open decodes every event)", median(&mut cold));
    Ok(())
}
