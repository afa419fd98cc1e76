//! `bench-xr-render`: the cost of one stereo frame of the gear-train scene after nesting (the
//! busiest moment of Figure 1: objects, a translucent and a wireframe hull, two rays), on
//! whatever adapter wgpu finds (lavapipe on the CI machine). Per eye size it reports p50/p99
//! of: building the draw list (CPU), rendering both eyes (submit and wait), and rendering plus
//! reading the frame back. `--frames N` sets the samples per size.

use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use tandem_xr::render::gpu::StereoRenderer;
use tandem_xr::render::{draw_list, frame_view, script_moments};
use tandem_xr::script::Script;
use tandem_xr::SceneGeometry;

#[derive(Debug, Parser)]
#[command(name = "bench-xr-render", about = "Cost of a stereo frame (wgpu)")]
struct Args {
    /// Frames measured per eye size (after 3 warm-up frames).
    #[arg(long, default_value_t = 40)]
    frames: usize,
    /// Eye sizes, WIDTHxHEIGHT (Quest 3 renders 2064x2208 per eye at 1.0 resolution scale).
    #[arg(long, value_delimiter = ',', default_value = "512x384,1024x1024,2064x2208")]
    sizes: Vec<String>,
    /// Two frames of 128x96 (seconds; the test suite runs it).
    #[arg(long)]
    smoke: bool,
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = ((v.len() as f64 - 1.0) * p).round() as usize;
    v.get(k).copied().unwrap_or(f64::NAN)
}

fn main() -> anyhow::Result<()> {
    let mut args = Args::parse();
    if args.smoke {
        (args.frames, args.sizes) = (2, vec!["128x96".into()]);
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let script = Script::try_load(&root.join("tests/scripts/gear-train.script"))?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    let dir = tempfile::tempdir()?;
    let m = script_moments(&script, &dir.path().join("j.mcap"), &[6.65])?.into_iter().next().context("the script ends before 6.65 s")?;
    println!("| eye size | adapter | draw list p50 / p99 (ms) | render p50 / p99 (ms) | render + readback p50 / p99 (ms) | triangles | lines |");
    println!("|---|---|---|---|---|---|---|");
    for size in &args.sizes {
        let (w, h) = size.split_once('x').context("sizes are WIDTHxHEIGHT")?;
        let (w, h): (u32, u32) = (w.parse()?, h.parse()?);
        let renderer = StereoRenderer::try_new(w, h)?;
        let (list, eyes) = frame_view(&geometry, &m, 90f32.to_radians(), w as f32 / h as f32);
        let bar = ProgressBar::new((args.frames * 3 + 3) as u64).with_style(ProgressStyle::with_template("{msg} {bar:40} {pos}/{len}")?);
        bar.set_message(size.clone());
        for _ in 0..3 {
            renderer.render(&list, &eyes)?;
            bar.inc(1);
        }
        let mut build = Vec::new();
        for _ in 0..args.frames {
            let t = Instant::now();
            let l = draw_list(&geometry, &m.state, &m.output, &m.frame);
            build.push(t.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(l);
            bar.inc(1);
        }
        let mut render = Vec::new();
        for _ in 0..args.frames {
            let t = Instant::now();
            renderer.render(&list, &eyes)?;
            render.push(t.elapsed().as_secs_f64() * 1e3);
            bar.inc(1);
        }
        let mut readback = Vec::new();
        for _ in 0..args.frames {
            let t = Instant::now();
            std::hint::black_box(renderer.render_image(&list, &eyes)?);
            readback.push(t.elapsed().as_secs_f64() * 1e3);
            bar.inc(1);
        }
        bar.finish_and_clear();
        println!(
            "| {w}×{h} | {} | {:.2} / {:.2} | {:.1} / {:.1} | {:.1} / {:.1} | {} | {} |",
            renderer.adapter(),
            pct(&mut build, 0.5),
            pct(&mut build, 0.99),
            pct(&mut render, 0.5),
            pct(&mut render, 0.99),
            pct(&mut readback, 0.5),
            pct(&mut readback, 0.99),
            (list.opaque.len() + list.translucent.len()) / 3,
            list.lines.len() / 2
        );
    }
    Ok(())
}
