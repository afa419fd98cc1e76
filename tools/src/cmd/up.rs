//! `tandem up [--script FILE | --xr openxr] [--rerun save FILE | --rerun connect [URL]]`: starts
//! every process of a session (hierarchy, hull, planner, sim, xr, and tandem-viz when a Rerun
//! output is asked for: `save FILE` writes an .rrd, `connect [URL]` streams to a running
//! viewer, by default Rerun's local one), shows their status,
//! restarts one that crashed (with back-off) and stops all on Ctrl-C (or SIGTERM).

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use iceoryx2::prelude::*;

use super::config::Config;
use super::supervise::{locate_binaries, session_specs, viz_spec, with_viz, RerunSink, Supervisor, PROCESSES, VIZ};

/// Arguments of `tandem up`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Play this script (docs/scripts.md) as the controller source.
    #[arg(long, conflicts_with = "xr")]
    pub script: Option<PathBuf>,
    /// Live controllers through this runtime (`openxr`), passed on to tandem-xr.
    #[arg(long, value_name = "RUNTIME")]
    pub xr: Option<String>,
    /// Rerun output through tandem-viz: `save FILE` (.rrd) or `connect [URL]` (a running
    /// viewer; default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, num_args = 1..=2, value_names = ["MODE", "TARGET"])]
    pub rerun: Option<Vec<String>>,
    /// Configuration file over the built-in defaults (assets/config/tandem.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Service prefix (overrides the configuration's session.prefix).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Session folder: journal.mcap and logs/ (overrides session.journal_dir).
    #[arg(long)]
    pub journal_dir: Option<PathBuf>,
    /// Continue the journal already in the session folder instead of refusing to touch it.
    #[arg(long)]
    pub resume: bool,
}

/// The controller source's arguments for tandem-xr.
pub fn xr_args(script: Option<&PathBuf>, xr: Option<&String>) -> anyhow::Result<Vec<OsString>> {
    match (script, xr) {
        (Some(s), None) => {
            let s = std::fs::canonicalize(s).with_context(|| format!("the script {}", s.display()))?;
            Ok(vec!["--script".into(), s.into_os_string()])
        }
        (None, Some(rt)) => Ok(vec!["--xr".into(), rt.into()]),
        _ => anyhow::bail!("give the controller source: --script FILE or --xr openxr"),
    }
}

/// Checks `--rerun save FILE | --rerun connect [URL]`.
pub fn rerun_args(rerun: Option<&Vec<String>>) -> anyhow::Result<Option<RerunSink>> {
    match rerun.map(Vec::as_slice) {
        None => Ok(None),
        Some([mode, file]) if mode == "save" => {
            let path = PathBuf::from(file);
            let path = if path.is_absolute() { path } else { std::env::current_dir().context("the current folder")?.join(path) };
            Ok(Some(RerunSink::Save(path)))
        }
        Some([mode]) if mode == "connect" => Ok(Some(RerunSink::Connect(None))),
        Some([mode, url]) if mode == "connect" => Ok(Some(RerunSink::Connect(Some(url.clone())))),
        Some(other) => anyhow::bail!("--rerun takes `save FILE` or `connect [URL]`, not {:?}", other.join(" ")),
    }
}

/// Runs `tandem up`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut config = Config::load(args.config.as_deref())?;
    if let Some(p) = &args.prefix {
        config.session.prefix = p.clone();
    }
    if let Some(d) = &args.journal_dir {
        config.session.journal_dir = d.clone();
    }
    let xr = xr_args(args.script.as_ref(), args.xr.as_ref())?;
    let sink = rerun_args(args.rerun.as_ref())?;
    let dir = &config.session.journal_dir;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let dir = std::fs::canonicalize(dir)?;
    let journal = dir.join("journal.mcap");
    if journal.exists() && !args.resume {
        anyhow::bail!("{} exists: pass --resume to continue that session, or choose another --journal-dir", journal.display());
    }
    let mut names = PROCESSES.to_vec();
    if sink.is_some() {
        names.push(VIZ);
    }
    let bin = locate_binaries(&names)?;
    let mut specs = session_specs(&bin, &config, &journal, xr, &[]);
    if let Some(sink) = &sink {
        specs = with_viz(specs, viz_spec(&bin, &config, sink));
        match sink {
            RerunSink::Save(p) => println!("tandem up: recording to {}", p.display()),
            RerunSink::Connect(url) => println!("tandem up: streaming to the Rerun viewer at {}", url.as_deref().unwrap_or("rerun+http://127.0.0.1:9876/proxy")),
        }
    }
    let mut sup = Supervisor::new(specs, &dir.join("logs"), &config)?;
    println!("tandem up: prefix {}, journal {}, logs {}", config.session.prefix, journal.display(), dir.join("logs").display());
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().context("creating the wait set")?;
    let tick = waitset.attach_interval(Duration::from_millis(config.rates.connect_interval_ms)).context("attaching")?;
    let mut failure: Option<anyhow::Error> = None;
    let result = waitset.wait_and_process(|id| {
        if !id.has_event_from(&tick) {
            return CallbackProgression::Continue;
        }
        match sup.poll() {
            Ok(changes) => {
                for c in &changes {
                    println!("tandem up: {c}");
                }
                if !changes.is_empty() {
                    for line in sup.status() {
                        println!("    {line}");
                    }
                }
                CallbackProgression::Continue
            }
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    println!("tandem up: stopping all processes");
    if sink.is_some() {
        // the viz first, while the others still run: it logs what is pending and closes the recording
        if let Some(how) = sup.stop_one("viz") {
            println!("tandem up: viz stopped ({how})");
        }
    }
    let killed = sup.stop_all();
    if !killed.is_empty() {
        println!("tandem up: killed after the grace period: {}", killed.join(", "));
    }
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| anyhow::anyhow!("waiting: {e:?}"))?;
    println!("tandem up: stopped");
    Ok(ExitCode::SUCCESS)
}
