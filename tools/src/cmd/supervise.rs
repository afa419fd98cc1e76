//! The supervisor of a session's processes: starts them, watches them on every tick, restarts
//! a crashed one after a back-off (doubling per crash, reset once it has run stably), and
//! stops all (SIGTERM, then SIGKILL after a grace period). Each process logs to
//! `LOGS/<name>.log`. Shared by `tandem up` and `tandem demo`.

use std::ffi::OsString;
use std::fs::OpenOptions;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tandem_ipc_types::runtime::without_crate_env;

use super::config::Config;

/// The process binaries of a session, in start order.
pub const PROCESSES: [&str; 5] = ["tandem-hierarchy", "tandem-hull", "tandem-planner", "tandem-sim", "tandem-xr"];
/// The visualisation process (started when a Rerun output is asked for).
pub const VIZ: &str = "tandem-viz";

/// How a process is started.
#[derive(Clone, Debug)]
pub struct ProcessSpec {
    /// Short name (`hierarchy`, `xr`, ...).
    pub name: String,
    /// The binary.
    pub program: PathBuf,
    /// Its arguments.
    pub args: Vec<OsString>,
    /// Whether a clean exit (status 0) ends it for good (xr, once the script is done).
    pub done_on_success: bool,
    /// Extra time it gets on stop, before SIGKILL, on top of the supervisor's grace (viz: its
    /// recording's flush timeout).
    pub extra_grace: Duration,
}

/// What happened to a process on a tick.
#[derive(Clone, Debug, PartialEq)]
pub enum Change {
    /// Started (first time or after a crash).
    Started {
        /// Name.
        name: String,
        /// Process id.
        pid: u32,
        /// Restarts so far.
        restarts: u32,
    },
    /// Exited.
    Exited {
        /// Name.
        name: String,
        /// How.
        status: String,
        /// Whether it will be restarted, after how long.
        restart_in: Option<Duration>,
    },
}

impl std::fmt::Display for Change {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Change::Started { name, pid, restarts: 0 } => write!(f, "{name} started (pid {pid})"),
            Change::Started { name, pid, restarts } => write!(f, "{name} restarted (pid {pid}, restart {restarts})"),
            Change::Exited { name, status, restart_in: Some(d) } => {
                write!(f, "{name} exited ({status}); restarting in {} ms", d.as_millis())
            }
            Change::Exited { name, status, restart_in: None } => write!(f, "{name} exited ({status}); done"),
        }
    }
}

#[derive(Debug)]
enum Run {
    Running { child: Child, since: Instant },
    Waiting { until: Instant },
    Done,
}

#[derive(Debug)]
struct Proc {
    spec: ProcessSpec,
    run: Run,
    restarts: u32,
    backoff: Duration,
    last_status: String,
}

/// The supervisor.
#[derive(Debug)]
pub struct Supervisor {
    procs: Vec<Proc>,
    logs: PathBuf,
    initial: Duration,
    max: Duration,
    stable: Duration,
    grace: Duration,
    follow: bool,
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("status {c}"),
        (None, Some(s)) => match Signal::try_from(s) {
            Ok(sig) => format!("signal {}", sig.as_str()),
            Err(_) => format!("signal {s}"),
        },
        _ => "unknown".into(),
    }
}

impl Supervisor {
    /// A supervisor of `specs`, logging to `logs/`.
    pub fn new(specs: Vec<ProcessSpec>, logs: &Path, config: &Config) -> anyhow::Result<Supervisor> {
        std::fs::create_dir_all(logs).with_context(|| format!("creating {}", logs.display()))?;
        let s = &config.supervisor;
        let initial = Duration::from_millis(s.restart_initial_ms);
        Ok(Supervisor {
            procs: specs
                .into_iter()
                .map(|spec| Proc { spec, run: Run::Waiting { until: Instant::now() }, restarts: 0, backoff: initial, last_status: String::new() })
                .collect(),
            logs: logs.to_path_buf(),
            initial,
            max: Duration::from_millis(s.restart_max_ms.max(s.restart_initial_ms)),
            stable: Duration::from_millis(s.stable_ms),
            grace: Duration::from_millis(s.stop_grace_ms),
            follow: false,
        })
    }

    /// Also prints every line a process writes to its log on stdout, prefixed with its name
    /// (`tandem up --follow`), as it comes.
    pub fn following(mut self, follow: bool) -> Supervisor {
        self.follow = follow;
        self
    }

    fn spawn(&self, spec: &ProcessSpec) -> anyhow::Result<Child> {
        let log = self.logs.join(format!("{}.log", spec.name));
        let file = OpenOptions::new().create(true).append(true).open(&log).with_context(|| format!("opening {}", log.display()))?;
        let mut cmd = Command::new(&spec.program);
        cmd.args(&spec.args).stdin(Stdio::null());
        if !self.follow {
            let err = file.try_clone().context("log file")?;
            return cmd.stdout(file).stderr(err).spawn().with_context(|| format!("starting {}", spec.program.display()));
        }
        let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().with_context(|| format!("starting {}", spec.program.display()))?;
        let file = std::sync::Arc::new(std::sync::Mutex::new(file));
        let pipes: [Option<Box<dyn std::io::Read + Send>>; 2] =
            [child.stdout.take().map(|p| Box::new(p) as _), child.stderr.take().map(|p| Box::new(p) as _)];
        for pipe in pipes.into_iter().flatten() {
            let (file, name) = (file.clone(), spec.name.clone());
            std::thread::spawn(move || follow_lines(pipe, &*file, &name, &mut std::io::stdout()));
        }
        Ok(child)
    }

    /// Checks every process: notes exits, schedules restarts, starts those that are due.
    pub fn poll(&mut self) -> anyhow::Result<Vec<Change>> {
        let now = Instant::now();
        let mut changes = Vec::new();
        for i in 0..self.procs.len() {
            let exited = match &mut self.procs[i].run {
                Run::Running { child, since } => child.try_wait().context("checking a process")?.map(|st| (st, *since)),
                _ => None,
            };
            if let Some((status, since)) = exited {
                let p = &mut self.procs[i];
                if now.duration_since(since) >= self.stable {
                    p.backoff = self.initial;
                }
                p.last_status = describe(status);
                if status.success() && p.spec.done_on_success {
                    p.run = Run::Done;
                    changes.push(Change::Exited { name: p.spec.name.clone(), status: p.last_status.clone(), restart_in: None });
                } else {
                    let wait = p.backoff;
                    p.backoff = (p.backoff * 2).min(self.max);
                    p.run = Run::Waiting { until: now + wait };
                    changes.push(Change::Exited { name: p.spec.name.clone(), status: p.last_status.clone(), restart_in: Some(wait) });
                }
            }
            if let Run::Waiting { until } = self.procs[i].run {
                if until <= now {
                    let child = self.spawn(&self.procs[i].spec)?;
                    let p = &mut self.procs[i];
                    let pid = child.id();
                    let restarts = p.restarts;
                    p.run = Run::Running { child, since: now };
                    p.restarts += 1;
                    changes.push(Change::Started { name: p.spec.name.clone(), pid, restarts });
                }
            }
        }
        Ok(changes)
    }

    /// One line per process: name, state, restarts.
    pub fn status(&self) -> Vec<String> {
        self.procs
            .iter()
            .map(|p| {
                let state = match &p.run {
                    Run::Running { child, .. } => format!("running (pid {})", child.id()),
                    Run::Waiting { .. } => format!("restarting (last exit: {})", p.last_status),
                    Run::Done => format!("done ({})", p.last_status),
                };
                format!("{:<10} {:<40} restarts {}", p.spec.name, state, p.restarts.saturating_sub(1))
            })
            .collect()
    }

    /// Stops the process `name` (SIGTERM, then SIGKILL after the grace period) and waits for it;
    /// it is not restarted. Returns how it ended, or `None` if it was not running.
    pub fn stop_one(&mut self, name: &str) -> Option<String> {
        let p = self.procs.iter_mut().find(|p| p.spec.name == name)?;
        let grace = self.grace + p.spec.extra_grace;
        let Run::Running { child, .. } = &mut p.run else {
            p.run = Run::Done;
            return None;
        };
        let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
        let deadline = Instant::now() + grace;
        let how = loop {
            match child.try_wait() {
                Ok(Some(st)) => break describe(st),
                Err(e) => break format!("unknown ({e})"),
                Ok(None) if Instant::now() >= deadline => {
                    let _ = child.kill();
                    let _ = child.wait();
                    break "killed after the grace period".to_string();
                }
                // shutting down: a short poll for the exit, bounded by the grace period
                Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            }
        };
        p.run = Run::Done;
        Some(how)
    }

    /// Stops every process: SIGTERM, then SIGKILL after the grace period (plus the process's
    /// extra grace). Returns the names of those that had to be killed.
    pub fn stop_all(&mut self) -> Vec<String> {
        for p in &self.procs {
            if let Run::Running { child, .. } = &p.run {
                let _ = kill(Pid::from_raw(child.id() as i32), Signal::SIGTERM);
            }
        }
        let stopped = Instant::now();
        let mut killed = Vec::new();
        for p in &mut self.procs {
            let deadline = stopped + self.grace + p.spec.extra_grace;
            if let Run::Running { child, .. } = &mut p.run {
                loop {
                    match child.try_wait() {
                        Ok(Some(_)) | Err(_) => break,
                        Ok(None) if Instant::now() >= deadline => {
                            let _ = child.kill();
                            let _ = child.wait();
                            killed.push(p.spec.name.clone());
                            break;
                        }
                        // shutting down: a short poll for the exit, bounded by the grace period
                        Ok(None) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            }
            p.run = Run::Done;
        }
        killed
    }
}

/// Copies the lines of a process's output to its log file and to `out` (stdout: `[NAME] line`)
/// until the process closes it. A log that cannot be written is said once on stderr; the lines
/// still reach `out`.
fn follow_lines<W: std::io::Write>(pipe: Box<dyn std::io::Read + Send>, file: &std::sync::Mutex<W>, name: &str, out: &mut dyn std::io::Write) {
    use std::io::BufRead;
    let mut failed = false;
    for line in std::io::BufReader::new(pipe).split(b'\n').map_while(Result::ok) {
        let text = String::from_utf8_lossy(&line);
        let written = file.lock().map_err(|_| std::io::Error::other("poisoned")).and_then(|mut f| writeln!(f, "{text}"));
        if let (Err(e), false) = (written, failed) {
            eprintln!("tandem up: cannot write {name}'s log: {e}");
            failed = true;
        }
        // stdout closed (tandem up piped into a pager that quit): the log keeps the lines
        let _ = writeln!(out, "[{name}] {text}");
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        if self.procs.iter().any(|p| matches!(p.run, Run::Running { .. })) {
            self.stop_all();
        }
    }
}

/// Where the process binaries are: next to this executable. If any is missing and this
/// `tandem` runs from the cargo target folder of a source tree, builds them first (same
/// profile); an installed or copied `tandem` needs them installed next to it.
///
/// The build selects the whole workspace (`--workspace --bin NAME`…) with the environment the
/// outer cargo saw ([`without_crate_env`]): the feature set and build-script inputs of
/// `cargo run --bin tandem`, so it reuses every compiled crate and only links the missing
/// binaries. (`-p NAME` subsets resolve other features, and an inherited `CARGO_MANIFEST_DIR`
/// reruns ring's build script: either recompiled the Rerun SDK and more, 6 min on 2 cores.)
pub fn locate_binaries(names: &[&str]) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the tandem executable")?;
    let dir = exe.parent().context("the tandem executable has no folder")?.to_path_buf();
    let missing: Vec<&str> = names.iter().copied().filter(|n| !dir.join(n).exists()).collect();
    if missing.is_empty() {
        return Ok(dir);
    }
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
    let target = dir.parent().context("no target folder")?;
    anyhow::ensure!(
        manifest.exists() && target.join("CACHEDIR.TAG").exists(),
        "the process binaries {} are not next to {}: install them there too \
         (README.md, \"Install\"; in a checkout, `cargo build --release --workspace --bins` builds them next to target/release/tandem)",
        missing.join(", "),
        exe.display()
    );
    eprintln!("building the process binaries ({}) ...", missing.join(", "));
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.args(build_args(&manifest, target, &dir, &missing));
    without_crate_env(&mut cmd);
    let status = cmd.status().context("running cargo build")?;
    anyhow::ensure!(status.success(), "building the process binaries failed");
    let still: Vec<&str> = names.iter().copied().filter(|n| !dir.join(n).exists()).collect();
    anyhow::ensure!(still.is_empty(), "cargo built the process binaries, but {} are still not in {}", still.join(", "), dir.display());
    Ok(dir)
}

/// The `cargo` arguments that build the binaries `missing` into `dir` (a profile folder of the
/// target folder `target`): the whole workspace's feature set (`--workspace`, never `-p`, so the
/// build reuses what `cargo build --workspace` and the test suite built, and compiles each crate
/// once), the profile that `dir` is, and one `--bin` per binary.
fn build_args(manifest: &Path, target: &Path, dir: &Path, missing: &[&str]) -> Vec<OsString> {
    let mut args: Vec<OsString> = vec!["build".into(), "--manifest-path".into(), manifest.into(), "--target-dir".into(), target.into(), "--workspace".into()];
    if dir.file_name().is_some_and(|n| n == "release") {
        args.push("--release".into());
    }
    for n in missing {
        args.extend(["--bin".into(), OsString::from(n)]);
    }
    args
}

/// The processes of a session under `config`, journal at `journal`, xr playing `xr_args`.
pub fn session_specs(bin: &Path, config: &Config, journal: &Path, xr_args: Vec<OsString>, extra: &[(&str, Vec<OsString>)]) -> Vec<ProcessSpec> {
    let prefix: OsString = config.session.prefix.clone().into();
    let tick: OsString = config.rates.connect_interval_ms.to_string().into();
    let common = |flag: &str| -> Vec<OsString> { vec!["--prefix".into(), prefix.clone(), flag.into(), tick.clone()] };
    let spec = |name: &str, program: &str, mut args: Vec<OsString>, done_on_success: bool| {
        if let Some((_, more)) = extra.iter().find(|(n, _)| *n == name) {
            args.extend(more.iter().cloned());
        }
        ProcessSpec { name: name.to_string(), program: bin.join(program), args, done_on_success, extra_grace: Duration::ZERO }
    };
    let mut hierarchy = common("--connect-interval-ms");
    let poll: OsString = config.rates.lockstep_poll_us.to_string().into();
    hierarchy.extend(["--journal".into(), journal.as_os_str().to_owned(), "--poll-us".into(), poll.clone()]);
    // the padding overrides go to both processes that compute group hulls (xr records them)
    let mut padding: Vec<OsString> = Vec::new();
    if let Some(r) = config.hull.member_radius_m {
        padding.extend(["--member-radius-m".into(), format!("{r:?}").into()]);
    }
    if let Some(s) = config.hull.level_step_m {
        padding.extend(["--level-step-m".into(), format!("{s:?}").into()]);
    }
    let mut hull = common("--connect-interval-ms");
    hull.extend(padding.iter().cloned());
    hull.extend(["--threads".into(), config.hull.threads.to_string().into()]);
    let mut planner = common("--connect-interval-ms");
    planner.extend(["--seed".into(), config.planner.seed.to_string().into()]);
    let mut sim = common("--connect-interval-ms");
    sim.extend(["--state-rate-hz".into(), config.rates.sim_state_hz.to_string().into()]);
    let mut xr = common("--tick-ms");
    xr.extend(["--poll-us".into(), poll]);
    xr.extend(padding);
    xr.extend(xr_args);
    vec![
        spec("hierarchy", "tandem-hierarchy", hierarchy, false),
        spec("hull", "tandem-hull", hull, false),
        spec("planner", "tandem-planner", planner, false),
        spec("sim", "tandem-sim", sim, false),
        spec("xr", "tandem-xr", xr, true),
    ]
}

/// How tandem-viz records: to an .rrd file, or streamed to a viewer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RerunSink {
    /// `--save FILE`.
    Save(PathBuf),
    /// `--connect [URL]` (Rerun's default local viewer when `None`).
    Connect(Option<String>),
}

/// The tandem-viz process of a session under `config`, recording to `sink`; it goes before
/// xr in the start order (see [`with_viz`]). On stop it gets its flush timeout on top of the
/// supervisor's grace, so that the tail of its recording is not cut off.
pub fn viz_spec(bin: &Path, config: &Config, sink: &RerunSink) -> ProcessSpec {
    let flush_ms = config.viz.flush_timeout_ms;
    let mut args: Vec<OsString> =
        vec!["--prefix".into(), config.session.prefix.clone().into(), "--flush-timeout-ms".into(), flush_ms.to_string().into()];
    match sink {
        RerunSink::Save(path) => args.extend(["--save".into(), path.as_os_str().to_owned()]),
        RerunSink::Connect(Some(url)) => args.extend(["--connect".into(), url.into()]),
        RerunSink::Connect(None) => args.push("--connect".into()),
    }
    ProcessSpec { name: "viz".to_string(), program: bin.join(VIZ), args, done_on_success: false, extra_grace: Duration::from_millis(flush_ms) }
}

/// `specs` with tandem-viz started just before xr (so that it sees the session from its start).
pub fn with_viz(mut specs: Vec<ProcessSpec>, viz: ProcessSpec) -> Vec<ProcessSpec> {
    let at = specs.iter().position(|s| s.name == "xr").unwrap_or(specs.len());
    specs.insert(at, viz);
    specs
}

#[cfg(test)]
mod follow_tests {
    use super::follow_lines;

    /// A log that refuses every write.
    struct Full;
    impl std::io::Write for Full {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("disk full"))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn each_line_goes_to_the_log_and_out_with_the_process_name() {
        let output: &[u8] = b"ready\nnot utf-8: \xff\nlast line without a newline";
        let log = std::sync::Mutex::new(Vec::<u8>::new());
        let mut out = Vec::new();
        follow_lines(Box::new(output), &log, "hull", &mut out);
        let log = String::from_utf8(log.into_inner().unwrap_or_default()).unwrap_or_default();
        assert_eq!(log, "ready\nnot utf-8: \u{fffd}\nlast line without a newline\n");
        assert_eq!(
            String::from_utf8(out).unwrap_or_default(),
            "[hull] ready\n[hull] not utf-8: \u{fffd}\n[hull] last line without a newline\n"
        );
    }

    #[test]
    fn a_log_that_cannot_be_written_does_not_stop_the_lines() {
        let output: &[u8] = b"one\ntwo\n";
        let mut out = Vec::new();
        follow_lines(Box::new(output), &std::sync::Mutex::new(Full), "sim", &mut out);
        assert_eq!(String::from_utf8(out).unwrap_or_default(), "[sim] one\n[sim] two\n");
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A process's arguments as strings (the unit tests of the argument builders).
    pub(crate) fn strings(args: &[OsString]) -> Vec<&str> {
        args.iter().map(|a| a.to_str().unwrap_or("<not UTF-8>")).collect()
    }

    #[test]
    fn viz_gets_its_flush_timeout_as_an_argument_and_on_top_of_the_stop_grace() {
        let mut config = Config::load(None).expect("the built-in configuration");
        config.viz.flush_timeout_ms = 12_345;
        let spec = viz_spec(Path::new("/bin"), &config, &RerunSink::Save("/s/r.rrd".into()));
        let args = strings(&spec.args);
        let at = args.iter().position(|a| *a == "--flush-timeout-ms").expect("--flush-timeout-ms");
        assert_eq!(args[at + 1], "12345");
        assert_eq!(spec.extra_grace, Duration::from_millis(12_345));
        let others = session_specs(Path::new("/bin"), &config, Path::new("/s/j.mcap"), Vec::new(), &[]);
        assert!(others.iter().all(|s| s.extra_grace.is_zero()), "only the recorder waits longer");
    }

    #[test]
    fn build_args_build_the_missing_binaries_in_the_workspace_feature_set() {
        let (manifest, target) = (Path::new("/src/Cargo.toml"), Path::new("/src/target"));
        let args = build_args(manifest, target, &target.join("debug"), &["tandem-xr", "tandem-viz"]);
        assert_eq!(
            strings(&args),
            ["build", "--manifest-path", "/src/Cargo.toml", "--target-dir", "/src/target", "--workspace", "--bin", "tandem-xr", "--bin", "tandem-viz"]
        );
        assert!(!strings(&args).iter().any(|a| *a == "-p" || a.starts_with("--package")), "a -p build resolves other features and recompiles");
    }

    #[test]
    fn build_args_keep_the_profile_of_the_folder() {
        let target = Path::new("/src/target");
        let release = build_args(Path::new("/src/Cargo.toml"), target, &target.join("release"), &["tandem-sim"]);
        assert!(strings(&release).contains(&"--release"));
        let debug = build_args(Path::new("/src/Cargo.toml"), target, &target.join("debug"), &["tandem-sim"]);
        assert!(!strings(&debug).contains(&"--release"));
    }
}
