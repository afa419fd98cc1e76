//! `tandem up [--script FILE | --xr openxr [--headless | --mirror] [--lossless-input]]
//! [--rerun save FILE | --rerun connect [URL]] [--role xr|robot --peer ENDPOINT]`: starts
//! every process of a session (hierarchy, hull, planner, sim, xr, and tandem-viz when a Rerun
//! output is asked for: `save FILE` writes an .rrd, `connect [URL]` streams to a running
//! viewer, by default Rerun's local one), shows their status,
//! restarts one that crashed (with back-off) and stops all on Ctrl-C (or SIGTERM). The default
//! session folder, `tandem-session/` in the working folder (session.journal_dir), is
//! git-ignored in a checkout. With `--role` the session spans two hosts (docs/bridge.md):
//! each starts its own processes and tandem-bridge ([`super::roles`]).

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use iceoryx2::prelude::*;

use super::config::{Config, XrConfig};
use super::progress;
use super::roles::{host_specs, hosts, Hosts, Role, BRIDGE};
use super::supervise::{locate_binaries, session_specs, viz_spec, with_viz, RerunSink, Supervisor, PROCESSES, VIZ};

/// Arguments of `tandem up`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Play this script (docs/scripts.md) as the controller source.
    #[arg(long, conflicts_with = "xr")]
    pub script: Option<PathBuf>,
    /// Live controllers through this runtime (`openxr`), passed on to tandem-xr.
    #[arg(long, value_name = "RUNTIME", requires = "scene")]
    pub xr: Option<String>,
    /// With `--xr openxr`: the scene of the live session (a bundled name or a .toml path).
    #[arg(long, requires = "xr")]
    pub scene: Option<String>,
    /// With `--xr openxr`: the session name recorded in the journal (tandem-xr's default:
    /// openxr-live).
    #[arg(long, requires = "xr")]
    pub name: Option<String>,
    /// With `--xr openxr`: input only, nothing rendered (tandem-xr --headless; or xr.headless
    /// in the configuration).
    #[arg(long, requires = "xr")]
    pub headless: bool,
    /// With `--xr openxr`: a desktop window mirroring the headset's left eye (tandem-xr
    /// --mirror; or xr.mirror in the configuration). Needs an X11 display (DISPLAY).
    #[arg(long, requires = "xr", conflicts_with = "headless")]
    pub mirror: bool,
    /// With `--xr openxr`: never drop a controller frame, however far the drawn state lags
    /// (tandem-xr --lossless-input; otherwise xr.max_lag_frames bounds the lag).
    #[arg(long, requires = "xr")]
    pub lossless_input: bool,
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
    /// Study labels recorded in the journal.
    #[command(flatten)]
    pub study: super::study::StudyArgs,
    /// A session on two hosts: this host's role, `robot` (hierarchy, hull, planner, sim, the
    /// journal) or `xr` (tandem-xr, and tandem-viz with --rerun); or bridge.role.
    #[arg(long, value_name = "xr|robot")]
    pub role: Option<String>,
    /// With --role: the robot host's endpoint, `tls/ADDRESS:PORT` (the robot's bridge listens
    /// there, the xr host's connects to it); or bridge.peer.
    #[arg(long, value_name = "ENDPOINT")]
    pub peer: Option<String>,
    /// With --role: the folder of tools/dev-certs.sh's certificates (ca.pem, ROLE.pem,
    /// ROLE.key); or bridge.certs_dir.
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Also print every process's log lines on stdout as they come, prefixed with its name
    /// (they still go to logs/NAME.log).
    #[arg(long)]
    pub follow: bool,
}

/// What names a live session (`--xr`): its scene and journal name.
#[derive(Clone, Debug, Default)]
pub struct LiveArgs {
    /// `--scene`.
    pub scene: Option<String>,
    /// `--name`.
    pub name: Option<String>,
}

/// The controller source's arguments for tandem-xr: a script, or a live runtime with the
/// options of `xr` (the configuration's `[xr]` with the flags of `tandem up` over it).
pub fn xr_args(script: Option<&PathBuf>, runtime: Option<&String>, live: &LiveArgs, xr: &XrConfig) -> anyhow::Result<Vec<OsString>> {
    match (script, runtime) {
        (Some(s), None) => {
            let s = std::fs::canonicalize(s).with_context(|| format!("the script {}", s.display()))?;
            Ok(vec!["--script".into(), s.into_os_string()])
        }
        (None, Some(rt)) => {
            anyhow::ensure!(
                !(xr.headless && xr.mirror),
                "a headless session renders nothing to mirror: choose --headless or --mirror (xr.headless and xr.mirror in the configuration)"
            );
            let scene = live.scene.as_deref().context("--xr needs --scene NAME (a bundled scene or a .toml path)")?;
            let scene = if scene.ends_with(".toml") {
                std::fs::canonicalize(scene).with_context(|| format!("the scene {scene}"))?.into_os_string()
            } else {
                scene.into()
            };
            let mut args: Vec<OsString> = vec!["--xr".into(), rt.into(), "--scene".into(), scene];
            if let Some(name) = &live.name {
                args.extend(["--name".into(), name.into()]);
            }
            if xr.headless {
                args.push("--headless".into());
            }
            if xr.mirror {
                args.push("--mirror".into());
            }
            if xr.lossless_input {
                args.push("--lossless-input".into());
            } else {
                args.extend(["--max-lag-frames".into(), xr.max_lag_frames.to_string().into()]);
            }
            Ok(args)
        }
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

/// Runs `tandem-bridge --check-config` with the bridge's arguments: a bad setting or an
/// unreadable certificate stops `tandem up` before anything starts, in the bridge's words.
fn check_bridge(bin: &std::path::Path, specs: &[super::supervise::ProcessSpec]) -> anyhow::Result<()> {
    let bridge = specs.iter().find(|s| s.name == "bridge").context("no bridge among the processes")?;
    let out = std::process::Command::new(bin.join(BRIDGE))
        .args(&bridge.args)
        .arg("--check-config")
        // its error is the message, not a backtrace of where anyhow made it
        .env("RUST_BACKTRACE", "0")
        .env("RUST_LIB_BACKTRACE", "0")
        .output()
        .with_context(|| format!("running {}", bin.join(BRIDGE).display()))?;
    let text = |b: &[u8]| String::from_utf8_lossy(b).trim().to_string();
    anyhow::ensure!(out.status.success(), "the bridge's settings ([bridge] and --role/--peer/--certs): {}", text(&out.stderr));
    println!("tandem up: {}", text(&out.stdout));
    Ok(())
}

/// Says what this host of a two-host session does.
fn print_hosts(h: &Hosts, journal: &std::path::Path) {
    match h.role {
        Role::Robot => println!("tandem up: the robot host of a two-host session (journal {}); the xr host connects to {}", journal.display(), h.peer),
        Role::Xr => println!("tandem up: the xr host of a two-host session, connecting to the robot host at {} (the journal is kept there)", h.peer),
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
    config.xr.headless |= args.headless;
    config.xr.mirror |= args.mirror;
    config.xr.lossless_input |= args.lossless_input;
    let two = hosts(&config, args.role.as_deref(), args.peer.as_deref(), args.certs.as_deref())?;
    let runs = |process: &str| two.as_ref().is_none_or(|h| h.role.runs(process));
    let live = LiveArgs { scene: args.scene.clone(), name: args.name.clone() };
    let xr = if runs("xr") {
        xr_args(args.script.as_ref(), args.xr.as_ref(), &live, &config.xr)?
    } else {
        anyhow::ensure!(
            args.script.is_none() && args.xr.is_none(),
            "--role robot runs no controller source: give --script or --xr to the xr host's tandem up"
        );
        Vec::new()
    };
    let sink = rerun_args(args.rerun.as_ref())?;
    anyhow::ensure!(sink.is_none() || runs("viz"), "--rerun: tandem-viz runs on the xr host (tandem up --role xr --rerun ...)");
    let study = args.study.resolve(&config.study)?;
    let dir = &config.session.journal_dir;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let dir = std::fs::canonicalize(dir)?;
    let journal = dir.join("journal.mcap");
    if journal.exists() && !args.resume && runs("hierarchy") {
        anyhow::bail!("{} exists: pass --resume to continue that session, or choose another --journal-dir", journal.display());
    }
    let mut names: Vec<&str> = PROCESSES.iter().copied().filter(|p| runs(p.trim_start_matches("tandem-"))).collect();
    if sink.is_some() {
        names.push(VIZ);
    }
    if two.is_some() {
        names.push(BRIDGE);
    }
    let bin = locate_binaries(&names)?;
    let mut specs = session_specs(&bin, &config, &journal, xr, &[("hierarchy", super::study::hierarchy_args(&study))]);
    if let Some(h) = &two {
        specs = host_specs(&bin, &config, h, specs);
        check_bridge(&bin, &specs)?;
        print_hosts(h, &journal);
    }
    if let Some(sink) = &sink {
        specs = with_viz(specs, viz_spec(&bin, &config, sink));
        match sink {
            RerunSink::Save(p) => println!("tandem up: recording to {}", p.display()),
            RerunSink::Connect(url) => println!("tandem up: streaming to the Rerun viewer at {}", url.as_deref().unwrap_or("rerun+http://127.0.0.1:9876/proxy")),
        }
    }
    let mut sup = Supervisor::new(specs, &dir.join("logs"), &config)?.following(args.follow);
    if two.as_ref().is_none_or(|h| h.role.keeps_journal()) {
        println!("tandem up: writing to {} (journal.mcap, logs/)", dir.display());
        println!("tandem up: prefix {}, journal {}, logs {}", config.session.prefix, journal.display(), dir.join("logs").display());
    } else {
        println!("tandem up: prefix {}, logs {}", config.session.prefix, dir.join("logs").display());
    }
    // the followed lines would tear a spinner apart
    let bar = if args.follow {
        indicatif::ProgressBar::hidden()
    } else {
        progress::spinner(format!("session {} running; Ctrl-C stops every process", config.session.prefix))
    };
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().context("creating the wait set")?;
    let tick = waitset.attach_interval(Duration::from_millis(config.rates.connect_interval_ms)).context("attaching")?;
    let mut failure: Option<anyhow::Error> = None;
    let result = waitset.wait_and_process(|id| {
        if !id.has_event_from(&tick) {
            return CallbackProgression::Continue;
        }
        match sup.poll() {
            Ok(changes) => {
                if !changes.is_empty() {
                    bar.suspend(|| {
                        for c in &changes {
                            println!("tandem up: {c}");
                        }
                        for line in sup.status() {
                            println!("    {line}");
                        }
                    });
                }
                CallbackProgression::Continue
            }
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    bar.finish_and_clear();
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
    println!("tandem up: stopped; the session is in {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmd::supervise::tests::strings;

    #[test]
    fn the_live_options_reach_tandem_xr() {
        let rt = "openxr".to_string();
        let live = LiveArgs { scene: Some("gear-train".into()), name: Some("s".into()) };
        let mut xr = Config::load(None).expect("defaults").xr;
        let args = xr_args(None, Some(&rt), &live, &xr).expect("args");
        assert_eq!(strings(&args), ["--xr", "openxr", "--scene", "gear-train", "--name", "s", "--max-lag-frames", "8"]);
        xr.mirror = true;
        xr.lossless_input = true;
        let args = xr_args(None, Some(&rt), &live, &xr).expect("args");
        assert_eq!(strings(&args)[6..], ["--mirror", "--lossless-input"]);
        xr.headless = true;
        let e = xr_args(None, Some(&rt), &live, &xr).expect_err("headless and mirror");
        assert!(e.to_string().contains("--headless or --mirror"), "{e}");
        xr.mirror = false;
        let args = xr_args(None, Some(&rt), &live, &xr).expect("args");
        assert_eq!(strings(&args)[6..], ["--headless", "--lossless-input"]);
        let e = xr_args(None, Some(&rt), &LiveArgs::default(), &xr).expect_err("no scene");
        assert!(e.to_string().contains("--scene"), "{e}");
    }
}
