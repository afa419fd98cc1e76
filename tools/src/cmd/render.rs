//! `tandem render --script FILE --at SECONDS[,SECONDS...] --out DIR`: offscreen stereo frames
//! (both eyes side by side, PNG) of a scripted session at the given times, with wgpu (lavapipe
//! when there is no GPU).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_xr::render::gpu::StereoRenderer;
use tandem_xr::render::{frame_view, script_moments};
use tandem_xr::script::Script;
use tandem_xr::SceneGeometry;

use super::progress;

/// Arguments of `tandem render`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The script (docs/scripts.md).
    #[arg(long)]
    pub script: PathBuf,
    /// Script times in seconds (the first frame at or after each).
    #[arg(long, value_delimiter = ',', required = true)]
    pub at: Vec<f64>,
    /// The folder to write frame-SECONDS.png into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Width of one eye in pixels.
    #[arg(long, default_value_t = 512)]
    pub eye_width: u32,
    /// Height in pixels.
    #[arg(long, default_value_t = 384)]
    pub height: u32,
}

/// Runs `tandem render`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let script = Script::try_load(&args.script)?;
    let geometry = SceneGeometry::try_new(&script.scene)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let tmp = tempfile::tempdir()?;
    let bar = progress::spinner(format!("playing {} to the requested times", script.name));
    let moments = script_moments(&script, &tmp.path().join("journal.mcap"), &args.at)?;
    if moments.len() < args.at.len() {
        anyhow::bail!("the script ends at {:.3} s; ask for earlier times", script.end_ns as f64 * 1e-9);
    }
    bar.set_message("opening the GPU adapter");
    let renderer = StereoRenderer::try_new(args.eye_width, args.height)?;
    bar.finish_and_clear();
    let aspect = args.eye_width as f32 / args.height as f32;
    let bar = progress::bar(moments.len() as u64, "rendering", "frames");
    for (t, m) in args.at.iter().zip(&moments) {
        let (list, eyes) = frame_view(&geometry, m, 32f32.to_radians(), aspect);
        let path = args.out.join(format!("frame-{t:.3}.png"));
        renderer.render_image(&list, &eyes)?.write_png(&path)?;
        bar.suspend(|| println!("{}: {:.3} s, {} hulls drawn ({})", path.display(), m.frame.time_ns as f64 * 1e-9, list.hulls.len(), renderer.adapter()));
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(ExitCode::SUCCESS)
}
