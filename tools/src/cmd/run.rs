//! `tandem run --script FILE --out DIR`: plays a scripted session through the interaction
//! grammar and writes DIR/journal.mcap (edit events and raw frames).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_xr::script::Script;
use tandem_xr::session::run_script;

use super::progress;

/// Arguments of `tandem run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The script (docs/scripts.md).
    #[arg(long)]
    pub script: PathBuf,
    /// The folder to write journal.mcap into (created if needed).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `tandem run`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let script = Script::try_load(&args.script)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join("journal.mcap");
    let bar = progress::spinner(format!("playing {} on scene {}", script.name, script.scene.name));
    let report = run_script(&script, &path).with_context(|| format!("running {}", args.script.display()))?;
    bar.finish_and_clear();
    println!(
        "{}: script {} on scene {} — {} frames, {} events, {} refused; final state {}",
        path.display(),
        script.name,
        script.scene.name,
        report.frames,
        report.events.len(),
        report.refusals.len(),
        report.final_state.hash_hex()
    );
    for e in &report.events {
        println!("  {:>4}  {:>8.3} s  {}", e.seq, e.time_ns as f64 * 1e-9, e.edit);
    }
    for r in &report.refusals {
        println!(
            "  refused at {:.3} s ({} hand, {:?}): {}",
            r.time_ns as f64 * 1e-9,
            r.issued.hand.as_str(),
            r.issued.rule,
            r.reason
        );
    }
    Ok(ExitCode::SUCCESS)
}
