//! `tandem xr-session SCRIPT OUT.json`: writes the session file the OpenXR test runtime plays
//! (tools/openxr-test-runtime; point `TANDEM_XR_TEST_SESSION` at it): what an OpenXR runtime
//! would report for each frame of the scripted session (head and controller poses, buttons),
//! in OpenXR's own conventions. docs/xr.md, "Checking a runtime without a headset".

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_xr::script::Script;

use super::progress;

/// Arguments of `tandem xr-session`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The script (docs/scripts.md).
    pub script: PathBuf,
    /// The session file to write (JSON, format `tandem-openxr-test-session/1`).
    #[arg(value_name = "OUT.json")]
    pub out: PathBuf,
}

/// Runs `tandem xr-session`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let script = Script::try_load(&args.script)?;
    let dir = tempfile::tempdir().context("a temporary folder")?;
    let bar = progress::spinner(format!("playing {}", script.name));
    let (report, session) =
        tandem_xr::session::record_openxr_session(&script, &dir.path().join("journal.mcap"))
            .with_context(|| format!("playing {}", args.script.display()))?;
    bar.finish_and_clear();
    session
        .write(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{}: {} frames of script {} on scene {} ({} events); play it with TANDEM_XR_TEST_SESSION={}",
        args.out.display(),
        session.frames.len(),
        script.name,
        script.scene.name,
        report.events.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
