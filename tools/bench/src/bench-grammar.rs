//! Per-frame cost of the interaction grammar on the gear-train script (the paper's Figure 1):
//! every frame of the script is timed through `Grammar::step` (selection, visibility, the
//! empty-region check), against the hierarchy as the session builds it. Group hulls are
//! recomputed between frames by `Grammar::sync_hulls` when a frame's commands changed the state,
//! as the session drivers do; that is timed separately, per accepted edit. Prints p50 / p99 /
//! max in microseconds.
//!
//! `cargo run --release -p tandem-bench --bin bench-grammar [-- --repeats N | --smoke]`
//! (`--smoke`: one pass; run by the test suite)

use std::path::Path;
use std::time::Instant;

use tandem_journal::State;
use tandem_xr::grammar::{Grammar, GrammarSettings};
use tandem_xr::script::{Script, ScriptPlayer};
use tandem_xr::SceneGeometry;

/// The grammar's step time over the gear-train script's frames.
#[derive(clap::Parser)]
struct Args {
    /// Plays of the script.
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// One play (seconds; the test suite runs it).
    #[arg(long)]
    smoke: bool,
}

fn main() -> anyhow::Result<()> {
    let args = <Args as clap::Parser>::parse();
    let repeats = if args.smoke { 1 } else { args.repeats };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scripts/gear-train.script");
    let script = Script::try_load(&path)?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let mut all_ns: Vec<u64> = Vec::new();
    let mut changed_ns: Vec<u64> = Vec::new();
    let mut sync_ns: Vec<u64> = Vec::new();
    let mut frames = 0usize;
    let setup = Instant::now();
    let template = Grammar::new(geometry.clone(), GrammarSettings::default());
    let setup_ms = setup.elapsed().as_secs_f64() * 1e3;
    for _ in 0..repeats {
        let mut grammar = template.clone();
        let mut player = ScriptPlayer::new(script.clone(), geometry.clone());
        let mut state = State::new(&script.scene);
        let mut last_seq = u64::MAX;
        frames = 0;
        while let Some(frame) = player.next_frame(&state)? {
            let start = Instant::now();
            let out = grammar.step(&frame, &state);
            let ns = start.elapsed().as_nanos() as u64;
            all_ns.push(ns);
            if state.seq != last_seq {
                changed_ns.push(ns);
                last_seq = state.seq;
            }
            frames += 1;
            let before = state.seq;
            for issued in &out.commands {
                if let Ok((_, next)) = state.try_command(&issued.command) {
                    state = next;
                }
            }
            if state.seq != before {
                let start = Instant::now();
                grammar.sync_hulls(&state);
                sync_ns.push(start.elapsed().as_nanos() as u64);
            }
            std::hint::black_box(&out);
        }
    }
    let pct = |v: &mut Vec<u64>, p: f64| -> f64 {
        v.sort_unstable();
        let i = ((v.len() as f64 - 1.0) * p).round() as usize;
        v[i] as f64 / 1000.0
    };
    let mean = all_ns.iter().sum::<u64>() as f64 / all_ns.len() as f64 / 1000.0;
    println!(
        "grammar step, gear-train script: {frames} frames x {repeats} runs; per frame p50 {:.2} µs, p99 {:.2} µs, max {:.2} µs, mean {:.2} µs",
        pct(&mut all_ns, 0.5),
        pct(&mut all_ns, 0.99),
        pct(&mut all_ns, 1.0),
        mean
    );
    println!("  grammar set-up (once per scene): {setup_ms:.2} ms");
    println!(
        "  frames right after a state change: {} samples, p50 {:.2} µs, max {:.2} µs",
        changed_ns.len(),
        pct(&mut changed_ns, 0.5),
        pct(&mut changed_ns, 1.0)
    );
    println!(
        "  group hulls recomputed between frames after an accepted edit (Grammar::sync_hulls): {} samples, p50 {:.2} µs, p99 {:.2} µs, max {:.2} µs",
        sync_ns.len(),
        pct(&mut sync_ns, 0.5),
        pct(&mut sync_ns, 0.99),
        pct(&mut sync_ns, 1.0)
    );
    Ok(())
}
