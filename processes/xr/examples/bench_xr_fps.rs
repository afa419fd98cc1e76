//! Frames per second of tandem-xr's rendering session on the runtime the loader finds: Monado
//! (in the Debian 13 root) or the test runtime (`--test-runtime`, which this example sets up to
//! play the gear-train session). `tools/bench-xr-fps.sh` runs both in one run, alternating, at
//! the same eye size (Monado's), and docs/benchmarks.md has the figures.
//!
//! Each frame is the whole `HeadsetRenderer::frame` (`xrWaitFrame`, `xrBeginFrame`,
//! `xrLocateViews`, the draw list of the gear-train scene — the moments of the script from 4.8 s,
//! in turn —, both eyes rendered into the swapchain, release, `xrEndFrame`); the frame-loop time
//! is from one frame's start to the next's. The first frame (pipeline warm-up) is left out.
//!
//! `bench_xr_fps [--test-runtime] [--frames N]` prints one line of `key=value` fields.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context as _};
use tandem_openxr_test_runtime::session_file::SESSION_ENV;
use tandem_xr::render::headset::{FrameStep, HeadsetRenderer, HeadsetSettings};
use tandem_xr::render::{draw_list, Moment};
use tandem_xr::script::Script;
use tandem_xr::session::{record_openxr_session, run_script_with};
use tandem_xr::{GrammarSettings, SceneGeometry};

const FROM_NS: u64 = 4_800_000_000;


fn percentile(sorted: &[f64], p: f64) -> f64 {
    let k = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(k).copied().unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let test_runtime = args.iter().any(|a| a == "--test-runtime");
    let frames: usize = match args.iter().position(|a| a == "--frames") {
        Some(k) => args.get(k + 1).context("--frames N")?.parse().context("--frames N")?,
        None => 150,
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let script = Script::try_load(&root.join("tests/scripts/gear-train.script"))?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let dir = tempfile::tempdir()?;
    let mut moments: Vec<Moment> = Vec::new();
    run_script_with(&script, &dir.path().join("run.mcap"), GrammarSettings::default(), |rec, out, state| {
        moments.push(Moment { frame: rec.frame, output: out.clone(), state: state.clone() });
    })?;
    let first = moments.iter().position(|m| m.frame.time_ns >= FROM_NS).context("script too short")?;
    let moments: Vec<Moment> = moments.drain(first..).collect();
    if test_runtime {
        // the gear-train session from 4.8 s, repeated until it holds `frames` + a few frames
        let (_, mut session) = record_openxr_session(&script, &dir.path().join("rec.mcap"))?;
        let tail: Vec<_> = session.frames[first..].to_vec();
        let period = session.display_period_ns;
        session.frames = (0..frames + 10)
            .map(|k| {
                let mut f = tail[k % tail.len()];
                f.display_time_ns = 1_000_000_000 + period * k as i64;
                f
            })
            .collect();
        let file = dir.path().join("session.json");
        session.write(&file)?;
        let manifest = tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(dir.path()).map_err(anyhow::Error::msg)?;
        std::env::set_var("XR_RUNTIME_JSON", &manifest);
        std::env::set_var(SESSION_ENV, &file);
    }
    let mut headset = HeadsetRenderer::connect(&HeadsetSettings::default())?;
    let mut starts: Vec<Instant> = Vec::new();
    let mut exit_asked = false;
    let mut rendered = 0usize;
    let began = Instant::now();
    loop {
        if rendered > frames && !exit_asked {
            headset.request_exit()?;
            exit_asked = true;
        }
        let start = Instant::now();
        let step = headset.frame(|_, _| {
            let m = &moments[rendered % moments.len()];
            // the moment's output carries the group hulls the grammar used (the hull library's)
            draw_list(&geometry, &m.state, &m.output, &m.frame)
        })?;
        match step {
            FrameStep::Rendered { .. } => {
                if !exit_asked {
                    starts.push(start);
                }
                rendered += 1;
            }
            FrameStep::Finished => break,
            FrameStep::Idle if exit_asked => break,
            FrameStep::Idle => std::thread::sleep(std::time::Duration::from_millis(5)),
            FrameStep::Skipped { .. } => {}
        }
        if began.elapsed().as_secs() > 600 {
            bail!("no end after 10 minutes ({rendered} frames rendered)");
        }
    }
    let [w, h] = headset.eye_size();
    let name = headset.runtime_name().to_string();
    let adapter = headset.adapter();
    drop(headset);
    // frame-loop times between consecutive rendered frames, the first (warm-up) left out
    let mut loop_ms: Vec<f64> = starts.windows(2).skip(1).map(|p| (p[1] - p[0]).as_secs_f64() * 1e3).collect();
    let n = loop_ms.len();
    let total_s: f64 = loop_ms.iter().sum::<f64>() / 1e3;
    loop_ms.sort_by(f64::total_cmp);
    println!(
        "runtime={:?} adapter={:?} eye={w}x{h} frames={n} fps={:.2} loop_ms_median={:.2} loop_ms_p95={:.2} loop_ms_max={:.2}",
        name,
        adapter,
        n as f64 / total_s,
        percentile(&loop_ms, 0.5),
        percentile(&loop_ms, 0.95),
        loop_ms.last().copied().unwrap_or(f64::NAN),
    );
    Ok(())
}
