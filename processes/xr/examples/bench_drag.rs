//! Per-frame cost in xr of the hull work while the nested group 2 of the gear train is dragged
//! inside group 1 (docs/benchmarks.md): each frame the preview moves group 2, so group 2's and
//! its parent's hulls are recomputed (a root group's drag would be a rigid transform).
//!
//! Plays tests/scripts/grab-preview.script through the grammar and times, for every frame of
//! the drag, (a) the hull work alone (`XrHulls::set_preview`: the moved state and the hulls of
//! group 2 and group 1 from the library) and (b) the whole `Grammar::step`. Prints median, p99
//! and max per frame against the 11.1 ms frame budget at 90 Hz.
//!
//! `taskset -c 0 cargo run --release -p tandem-xr --example bench_drag [-- --repeats N]`

use std::time::Instant;

use anyhow::Context;
use tandem_journal::{Command, State};
use tandem_xr::grammar::PreviewTarget;
use tandem_xr::hulls::XrHulls;
use tandem_xr::script::{Script, ScriptPlayer};
use tandem_xr::{Grammar, GrammarSettings, SceneGeometry};

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = ((v.len() as f64 - 1.0) * p).round() as usize;
    v.get(k).copied().unwrap_or(f64::NAN)
}

/// Per-frame hull work while group 2 of the gear train is dragged inside group 1.
#[derive(clap::Parser)]
struct Args {
    /// Plays of the drag.
    #[arg(long, default_value_t = 20)]
    repeats: usize,
}

fn main() -> anyhow::Result<()> {
    let repeats = <Args as clap::Parser>::parse().repeats;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let script = Script::try_load(&root.join("tests/scripts/grab-preview.script"))?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    // the drag's frames and states, as the session plays them
    let mut drag: Vec<(tandem_xr::ControllerFrame, State, Command)> = Vec::new();
    let mut all_frames: Vec<(tandem_xr::ControllerFrame, State)> = Vec::new();
    {
        let mut grammar = Grammar::new(geometry.clone(), GrammarSettings::default());
        let mut player = ScriptPlayer::new(script.clone(), geometry.clone());
        let mut state = State::new(&script.scene);
        while let Some(frame) = player.next_frame(&state)? {
            let out = grammar.step(&frame, &state);
            all_frames.push((frame, state.clone()));
            for p in &out.previews {
                // the nested group's drag; the one-handed grips before the nesting move a root
                // group (a rigid transform: not what this measures) and are left out
                if let PreviewTarget::Group { group } = p.target {
                    if state.group(group).is_some_and(|g| g.parent.is_some()) {
                        drag.push((frame, state.clone(), Command::SetGroupPose { group, pose: p.pose }));
                    }
                }
            }
            for issued in &out.commands {
                if let Ok((_, next)) = state.try_command(&issued.command) {
                    state = next;
                }
            }
            grammar.sync_hulls(&state);
        }
    }
    anyhow::ensure!(drag.len() > 50, "the script has only {} drag frames", drag.len());
    let first_drag = all_frames.iter().position(|(f, _)| f.time_ns == drag[0].0.time_ns).context("drag start")?;
    let last_drag = all_frames.iter().position(|(f, _)| f.time_ns == drag[drag.len() - 1].0.time_ns).context("drag end")?;

    let mut hull_ms = Vec::new();
    let mut step_ms = Vec::new();
    for _ in 0..repeats {
        // (a) the hull work of the preview, alone: one cache kept across frames, as the grammar does
        let mut hulls = XrHulls::new(&geometry);
        hulls.update(&drag[0].1);
        for (_, state, command) in &drag {
            let t = Instant::now();
            hulls.update(state);
            hulls.set_preview(state, command);
            hull_ms.push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(hulls.current());
        }
        // (b) the whole grammar step on the drag's frames (the grammar replayed up to the drag)
        let mut grammar = Grammar::new(geometry.clone(), GrammarSettings::default());
        for (frame, state) in &all_frames[..first_drag] {
            grammar.step(frame, state);
        }
        for (frame, state) in &all_frames[first_drag..=last_drag] {
            let t = Instant::now();
            let out = grammar.step(frame, state);
            step_ms.push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(out);
        }
    }
    let budget_ms = 1e3 / 90.0;
    println!("bench_drag: group 2 of the gear train dragged inside group 1, {} frames x {repeats} runs", drag.len());
    for (name, v) in [("hull work (XrHulls::set_preview)", &mut hull_ms), ("whole grammar step", &mut step_ms)] {
        let (p50, p99, max) = (pct(v, 0.5), pct(v, 0.99), pct(v, 1.0));
        println!(
            "  {name}: median {p50:.3} ms, p99 {p99:.3} ms, max {max:.3} ms per frame ({:.1} % of the {budget_ms:.1} ms budget at p99)",
            p99 / budget_ms * 100.0
        );
    }
    Ok(())
}
