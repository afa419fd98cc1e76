//! Journal benchmarks: append 1M events (buffered, and fsync'd per event), rebuild the state
//! from a 1M-event journal, and `state_at` at random seqs; with Python's `mcap` reading the
//! same file as the peer. Usage:
//! `cargo run --release -p tandem-bench --bin bench-journal -- [--events N] [--durable-events N]`

use std::path::Path;
use std::process::Command as Proc;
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

fn main() -> anyhow::Result<()> {
    let mut events: u64 = 1_000_000;
    let mut durable: u64 = 2_000;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--events" => events = args.next().context("--events N")?.parse()?,
            "--durable-events" => durable = args.next().context("--durable-events N")?.parse()?,
            other => bail!("unknown argument {other}; use --events N and --durable-events N"),
        }
    }
    let dir = tempfile::tempdir()?;
    let big = dir.path().join("big.mcap");
    println!("# bench-journal: {events} events (buffered), {durable} events (fsync each)");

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

    let t = Instant::now();
    let journal = Journal::open(&big)?;
    let open = t.elapsed();
    let t = Instant::now();
    let state = journal.rebuild()?;
    let fold = t.elapsed();
    if state.hash_hex() != journal.events().last().map(|e| e.event.state_hash.clone()).unwrap_or_default() {
        bail!("the rebuilt state does not match the journal's last hash");
    }
    println!(
        "rebuild           read+decode {:.3} s, fold {:.3} s (target ≤ 0.5 s), total {:.3} s",
        open.as_secs_f64(),
        fold.as_secs_f64(),
        (open + fold).as_secs_f64()
    );

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let n = 2000;
    let pb = bar(n, "state_at");
    let mut times = Vec::with_capacity(n as usize);
    for i in 0..n {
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
        "state_at          {n} random seqs: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs (target ≤ 1 ms)",
        percentile(&times, 0.5).as_secs_f64() * 1e6,
        percentile(&times, 0.99).as_secs_f64() * 1e6,
        times.last().map(|d| d.as_secs_f64() * 1e6).unwrap_or(0.0)
    );

    // the peer: Python's mcap reading and JSON-decoding every message of the same file
    let py = r#"
import json, sys, time
from mcap.reader import make_reader
t = time.perf_counter(); n = 0
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages():
        json.loads(message.data); n += 1
print(n, time.perf_counter() - t)
"#;
    match Proc::new("python3").arg("-c").arg(py).arg(&big).output() {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            let mut parts = text.split_whitespace();
            let msgs = parts.next().unwrap_or("?");
            let secs: f64 = parts.next().and_then(|s| s.parse().ok()).unwrap_or(f64::NAN);
            println!(
                "peer              python mcap read+json of the same file: {msgs} messages in {secs:.3} s; ours {:.3} s ({:.1}× faster)",
                open.as_secs_f64(),
                secs / open.as_secs_f64()
            );
        }
        _ => println!("peer              python mcap is not installed: run `bash tools/setup.sh`"),
    }
    Ok(())
}
