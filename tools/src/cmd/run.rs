//! `tandem run --script FILE --out DIR`: plays a scripted session through the interaction
//! grammar and writes DIR/journal.mcap (edit events and raw frames).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_xr::geometry::SceneGeometry;
use tandem_xr::grammar::GrammarSettings;
use tandem_xr::script::{Script, ScriptPlayer};
use tandem_xr::session::{journal_options, run_session_with_options};

use super::config::Config;
use super::study::StudyArgs;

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
    /// Study labels recorded in the journal.
    #[command(flatten)]
    pub study: StudyArgs,
    /// Configuration file whose `[study]` gives labels the flags leave out.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs `tandem run`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let script = Script::try_load(&args.script)?;
    let study = args.study.resolve(&Config::load(args.config.as_deref())?.study)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let path = args.out.join("journal.mcap");
    let settings = GrammarSettings::default();
    let padding = tandem_hull::scene_padding(&script.scene, &tandem_hull::PaddingOverrides::default());
    let mut options = journal_options(&script.name, &settings, &padding)?;
    study.record(&mut options.extra_metadata);
    let mut player = ScriptPlayer::new(script.clone(), SceneGeometry::try_new(&script.scene)?);
    let bar = progress::spinner(format!("playing {} on scene {}", script.name, script.scene.name));
    let report = run_session_with_options(&mut player, &script.scene, &path, options, settings, |_, _, _| {})
        .with_context(|| format!("running {}", args.script.display()))?;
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
