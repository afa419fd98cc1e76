//! `tandem demo [--scene NAME] [--out DIR]`: the main job on the built-in defaults. A bundled
//! scene's script (the gear train's by default) runs through every process (xr → hierarchy → hull, planner, sim) under the
//! supervisor, with tandem-viz recording the live session; the demo writes DIR/journal.mcap
//! (by the hierarchy process), DIR/recording.rrd (by tandem-viz: hierarchy, hulls, frames,
//! events, the plan, and the UR5 and object motion from the sim states), DIR/report.json
//! (journal summary, plan: placements, order, segments; `sim`: the simulator's report) and
//! prints a short summary and where it all went. Exit status (docs/cli.md): 0 when the plan
//! executed successfully in simulation, 3 when the session ran but planning or execution
//! failed (the report says why), 4 when the multi-process journal or the recording is not what
//! the one-process run gives, 1 on errors. The default output folder, `tandem-demo/` in the
//! working folder, is git-ignored in a checkout.

use std::ffi::OsString;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{json, Value};
use tandem_ipc_types::port::{Inlet, JsonInlet, SliceInlet};
use tandem_ipc_types::shell::{Shell, Wake};
use tandem_ipc_types::spec::PlanPayload;
use tandem_ipc_types::{
    HullItem, HullSetHeader, ObjectPoseWire, PlanHeader, SimReportHeader, SimStateHeader, StateHeader, StateItem, Topic,
    VizStatusMsg,
};
use tandem_journal::Journal;
use tandem_xr::script::Script;

use super::config::Config;
use super::exit::{self, CHECK_FAILED, PLAN_FAILED};
use super::progress;
use super::supervise::{locate_binaries, session_specs, viz_spec, with_viz, RerunSink, Supervisor, PROCESSES, VIZ};

/// The scripts the demo plays, by scene: one per bundled scene, each authoring that scene's
/// hierarchy with both hands and exporting it.
pub const DEMO_SCRIPTS: [(&str, &str); 3] = [
    ("gear-train", include_str!("../../../tests/scripts/gear-train.script")),
    ("fixture", include_str!("../../../tests/scripts/fixture.script")),
    ("plates-and-screw", include_str!("../../../tests/scripts/plates-and-screw.script")),
];

/// Arguments of `tandem demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The bundled scene whose script runs.
    #[arg(long, default_value = "gear-train", value_parser = clap::builder::PossibleValuesParser::new(DEMO_SCRIPTS.map(|(scene, _)| scene)))]
    pub scene: String,
    /// Output folder (journal.mcap, recording.rrd, report.json, logs/); the default is
    /// git-ignored in a checkout.
    #[arg(long, default_value = "tandem-demo")]
    pub out: PathBuf,
    /// Configuration file over the built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Service prefix (default: the configuration's, with `-demo-<pid>` appended).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Give up after this many seconds without the session, plan and simulation finishing.
    #[arg(long, default_value_t = 900)]
    pub timeout_s: u64,
}

/// What the demo saw.
#[derive(Debug, Default)]
struct Seen {
    state: Option<StateHeader>,
    hull_sets: u64,
    last_hulls: Option<HullSetHeader>,
    plan: Option<(PlanHeader, PlanPayload)>,
    sim_states: u64,
    sim_time_s: f64,
    report: Option<(SimReportHeader, Value)>,
    /// tandem-viz's latest status (what the recording holds).
    viz: Option<VizStatusMsg>,
}

impl Seen {
    fn finished(&self) -> bool {
        self.state.is_some_and(|s| s.finished == 1)
    }
    fn export_seq(&self) -> Option<u64> {
        self.state.filter(|s| s.exported == 1).map(|s| s.seq)
    }
    /// The session is over, and so is everything that follows from it.
    fn complete(&self) -> bool {
        if !self.finished() {
            return false;
        }
        let Some(state) = self.state else { return false };
        if state.exported == 0 {
            return true;
        }
        match &self.plan {
            Some((h, PlanPayload::Failed(_))) => h.ok == 0,
            Some((h, PlanPayload::Plan(_))) => self.report.as_ref().is_some_and(|(r, _)| r.spec_seq == h.spec_seq),
            None => false,
        }
    }
}

fn plan_summary(plan: &Value) -> Value {
    let segments: Vec<Value> = plan["segments"]
        .as_array()
        .map(|s| {
            s.iter()
                .map(|seg| {
                    let times = seg["trajectory"]["times_secs"].as_array();
                    let duration = times.and_then(|t| t.last()).and_then(Value::as_f64).unwrap_or(0.0);
                    json!({
                        "object": seg["object"], "kind": seg["kind"], "duration_secs": duration,
                        "planning_ms": seg["planning_ms"], "rrt_iterations": seg["rrt_iterations"],
                        "path_length_rad": seg["path_length_rad"],
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    json!({
        "ok": true,
        "placements": plan["placements"],
        "object_poses": plan["object_poses"],
        "group_order": plan["group_order"],
        "order": plan["order"],
        "segments": segments,
        "total_duration_secs": plan["total_duration_secs"],
        "total_joint_travel_rad": plan["total_joint_travel_rad"],
        "total_planning_ms": plan["total_planning_ms"],
        "max_violation_m": plan["max_violation_m"],
    })
}

/// The demo's inputs, made ready: the output folder, the script and its one-process run.
struct Prepared {
    config: Config,
    out: PathBuf,
    journal: PathBuf,
    script_path: PathBuf,
    script: Script,
    reference: tandem_xr::session::SessionReport,
}

/// Creates the output folder (removing a previous demo's files), writes the bundled script
/// into it and runs it in one process: the frame count for the progress bar, and the reference
/// the multi-process journal must equal.
fn prepare(args: &Args) -> anyhow::Result<Prepared> {
    let mut config = Config::load(args.config.as_deref())?;
    config.session.prefix = args.prefix.clone().unwrap_or_else(|| format!("{}-demo-{}", config.session.prefix, std::process::id()));
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let out = std::fs::canonicalize(&args.out)?;
    config.session.journal_dir = out.clone();
    let journal = out.join("journal.mcap");
    for old in [journal.clone(), tandem_journal::journal::resume_backup_path(&journal), out.join("report.json"), out.join("recording.rrd")] {
        if old.exists() {
            std::fs::remove_file(&old).with_context(|| format!("removing the previous {}", old.display()))?;
        }
    }
    let (scene, text) = DEMO_SCRIPTS
        .iter()
        .find(|(scene, _)| *scene == args.scene)
        .with_context(|| format!("no bundled script for the scene {:?}", args.scene))?;
    let script_path = out.join(format!("{scene}.script"));
    std::fs::write(&script_path, text).with_context(|| format!("writing {}", script_path.display()))?;
    let script = Script::try_load(&script_path)?;

    println!("tandem demo: writing to {}", out.display());
    let reference_dir = tempfile::tempdir().context("a temporary folder")?;
    let spinner = progress::spinner("the script in one process (the reference)");
    let reference = tandem_xr::session::run_script(&script, &reference_dir.path().join("one-process.mcap"))
        .context("running the script in one process")?;
    spinner.finish_and_clear();
    Ok(Prepared { config, out, journal, script_path, script, reference })
}

/// What watching the session under the supervisor gave.
struct Watched {
    seen: Seen,
    restarts: Vec<String>,
    viz_exit: Option<String>,
    killed: Vec<String>,
    started: Instant,
}

/// The inlets the demo watches.
struct Inlets {
    state: SliceInlet<StateItem, StateHeader>,
    hulls: SliceInlet<HullItem, HullSetHeader>,
    plan: JsonInlet<PlanHeader>,
    sim: SliceInlet<ObjectPoseWire, SimStateHeader>,
    report: JsonInlet<SimReportHeader>,
    viz: Inlet<VizStatusMsg, ()>,
}

impl Inlets {
    /// Takes every sample that arrived into `seen`.
    fn receive(&self, seen: &mut Seen) -> anyhow::Result<()> {
        while let Some(s) = self.state.subscriber.receive().context("receiving the state")? {
            seen.state = Some(*s.user_header());
        }
        while let Some(s) = self.hulls.subscriber.receive().context("receiving a hull set")? {
            seen.hull_sets += 1;
            seen.last_hulls = Some(*s.user_header());
        }
        while let Some(s) = self.plan.subscriber.receive().context("receiving the plan")? {
            let payload: PlanPayload = serde_json::from_slice(s.payload()).context("decoding the plan")?;
            seen.plan = Some((*s.user_header(), payload));
        }
        while let Some(s) = self.sim.subscriber.receive().context("receiving a sim state")? {
            seen.sim_states += 1;
            seen.sim_time_s = s.user_header().sim_time_ns as f64 * 1e-9;
        }
        while let Some(s) = self.report.subscriber.receive().context("receiving the sim report")? {
            let v: Value = serde_json::from_slice(s.payload()).context("decoding the sim report")?;
            seen.report = Some((*s.user_header(), v));
        }
        self.receive_viz(seen)
    }

    fn receive_viz(&self, seen: &mut Seen) -> anyhow::Result<()> {
        while let Some(s) = self.viz.subscriber.receive().context("receiving the viz status")? {
            seen.viz = Some(*s.payload());
        }
        Ok(())
    }
}

/// The progress bar through the demo's phases: frames journaled, planning, simulated time.
struct Phases {
    bar: ProgressBar,
    frames: u64,
    phase: u8,
}

impl Phases {
    fn new(frames: u64) -> Phases {
        let bar = ProgressBar::new(frames + 1);
        bar.set_style(ProgressStyle::with_template("{spinner} {msg:<28} [{bar:30}] {pos}/{len}").unwrap_or_else(|_| ProgressStyle::default_bar()));
        bar.set_message("session: frames journaled");
        bar.enable_steady_tick(Duration::from_millis(120));
        Phases { bar, frames, phase: 0 }
    }

    fn update(&mut self, seen: &Seen) {
        if let (0, Some(st)) = (self.phase, seen.state) {
            self.bar.set_position(if st.finished == 1 { self.frames + 1 } else { st.frames_journaled.min(self.frames) });
            if st.finished == 1 {
                self.phase = 1;
                self.bar.finish_with_message("session: journal finished");
                if st.exported == 1 {
                    self.bar.reset();
                    self.bar.set_length(1);
                    self.bar.set_message("planning");
                }
            }
        }
        if let (1, Some((_, p))) = (self.phase, &seen.plan) {
            self.phase = 2;
            if let PlanPayload::Plan(v) = p {
                let total_ms = (v["total_duration_secs"].as_f64().unwrap_or(0.0) * 1e3) as u64;
                self.bar.reset();
                self.bar.set_length(total_ms.max(1));
                self.bar.set_message("simulating (sim ms)");
            }
        }
        if self.phase == 2 {
            self.bar.set_position((seen.sim_time_s * 1e3) as u64);
        }
    }
}

/// Starts the six processes under the supervisor and watches them until the session, its plan
/// and its simulation are over (or the timeout), then stops them, tandem-viz first.
fn watch(args: &Args, p: &Prepared) -> anyhow::Result<Watched> {
    let mut names = PROCESSES.to_vec();
    names.push(VIZ);
    let bin = locate_binaries(&names)?;
    let xr: Vec<OsString> = vec!["--script".into(), p.script_path.clone().into_os_string()];
    let rrd = p.out.join("recording.rrd");
    let specs = with_viz(session_specs(&bin, &p.config, &p.journal, xr, &[]), viz_spec(&bin, &p.config, &RerunSink::Save(rrd)));
    let shell = Shell::open(&p.config.session.prefix)?;
    let inlets = Inlets {
        state: shell.slice_inlet::<StateItem, StateHeader>(Topic::State)?,
        hulls: shell.slice_inlet::<HullItem, HullSetHeader>(Topic::Hulls)?,
        plan: shell.json_inlet::<PlanHeader>(Topic::Plan)?,
        sim: shell.slice_inlet::<ObjectPoseWire, SimStateHeader>(Topic::Sim)?,
        report: shell.json_inlet::<SimReportHeader>(Topic::SimReport)?,
        viz: shell.fixed_inlet::<VizStatusMsg>(Topic::VizStatus)?,
    };
    let mut sup = Supervisor::new(specs, &p.out.join("logs"), &p.config)?;
    println!(
        "tandem demo: script {} on scene {} through 6 processes (prefix {}, logs in {})",
        p.script.name,
        p.script.scene.name,
        p.config.session.prefix,
        p.out.join("logs").display()
    );
    let mut phases = Phases::new(p.reference.frames);
    let started = Instant::now();
    let deadline = started + Duration::from_secs(args.timeout_s);
    let mut seen = Seen::default();
    let mut restarts: Vec<String> = Vec::new();
    let mut timed_out = false;
    let step = |wake: Wake| -> anyhow::Result<bool> {
        if wake.tick {
            for c in sup.poll()? {
                if matches!(c, super::supervise::Change::Exited { restart_in: Some(_), .. }) {
                    phases.bar.suspend(|| println!("tandem demo: {c}"));
                    restarts.push(c.to_string());
                }
            }
            if Instant::now() >= deadline {
                timed_out = true;
                return Ok(true);
            }
        }
        inlets.receive(&mut seen)?;
        phases.update(&seen);
        Ok(seen.complete())
    };
    let i = &inlets;
    let result = shell.run_until(&[&i.state, &i.hulls, &i.plan, &i.sim, &i.report], Duration::from_millis(p.config.rates.connect_interval_ms), step);
    phases.bar.finish_and_clear();
    // the viz first, while the others still run: it logs what is pending and closes the recording
    let viz_exit = sup.stop_one("viz");
    // its last status, sent after the recording was flushed and closed
    inlets.receive_viz(&mut seen)?;
    let killed = sup.stop_all();
    let why = result?;
    if !seen.complete() {
        let what = if timed_out { format!("timed out after {} s", args.timeout_s) } else { format!("interrupted ({why:?})") };
        anyhow::bail!("{what} before the session, plan and simulation finished; see the process logs in {}", p.out.join("logs").display());
    }
    Ok(Watched { seen, restarts, viz_exit, killed, started })
}

/// Runs `tandem demo`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let p = prepare(&args)?;
    let w = watch(&args, &p)?;
    // the journal the hierarchy process wrote, against the one-process run
    let j = Journal::open(&p.journal).with_context(|| format!("opening {}", p.journal.display()))?;
    j.verify().with_context(|| format!("verifying {}", p.journal.display()))?;
    let events: Vec<_> = j.events().iter().map(|e| e.event.clone()).collect();
    let final_hash = j.replay()?.hash_hex();
    let same = events == p.reference.events && final_hash == p.reference.final_state.hash_hex();
    let summary = JournalSummary { events: events.len(), frames: j.frames().len(), final_hash, same };
    let report = report_json(&p, &w, &summary);
    let report_path = p.out.join("report.json");
    std::fs::write(&report_path, serde_json::to_string_pretty(&report)?).with_context(|| format!("writing {}", report_path.display()))?;
    let code = print_summary(&p, &w, &summary, &report_path);
    if !same {
        return Err(exit::check_failed(format!(
            "the multi-process journal {} differs from the one-process run of the same script (see {})",
            p.journal.display(),
            report_path.display()
        )));
    }
    Ok(code)
}

/// The multi-process journal, against the one-process run.
struct JournalSummary {
    events: usize,
    frames: usize,
    final_hash: String,
    same: bool,
}

/// DIR/report.json.
fn report_json(p: &Prepared, w: &Watched, j: &JournalSummary) -> Value {
    let seen = &w.seen;
    let plan_json = match &seen.plan {
        Some((_, PlanPayload::Plan(v))) => plan_summary(v),
        Some((_, PlanPayload::Failed(r))) => json!({ "ok": false, "reason": r }),
        None => json!({ "ok": false, "reason": "the hierarchy was not exported: nothing to plan" }),
    };
    let sim_json = match &seen.report {
        Some((h, v)) if h.ok == 1 => v.clone(),
        Some((_, v)) => json!({ "error": v["error"] }),
        None => Value::Null,
    };
    json!({
        "script": p.script.name,
        "scene": p.script.scene.name,
        "prefix": p.config.session.prefix,
        "journal": {
            "path": p.journal.display().to_string(),
            "events": j.events,
            "frames": j.frames,
            "final_state_hash": j.final_hash,
            "export_seq": seen.export_seq(),
            "same_as_one_process_run": j.same,
        },
        "hulls": {
            "sets_received": seen.hull_sets,
            "groups": seen.last_hulls.map(|h| h.group_count),
            "state_seq": seen.last_hulls.map(|h| h.state_seq),
        },
        "plan": plan_json,
        "sim": sim_json,
        "sim_states_received": seen.sim_states,
        "recording": {
            "path": p.out.join("recording.rrd").display().to_string(),
            "viz_exit": w.viz_exit,
            // what tandem-viz says the recording holds (its last status; `closed`: after the
            // final flush)
            "status": seen.viz.map(|v| json!({
                "closed": v.closed == 1,
                "flush_failed": v.flush_failed == 1,
                "states_logged": v.states_logged,
                "events_logged": v.events_logged,
                "events_missed": v.events_missed,
                "rejections_logged": v.rejections_logged,
                "frames_received": v.frames_received,
                "frames_logged": v.frames_logged,
                "plans_logged": v.plans_logged,
                "sim_states_logged": v.sim_states_logged,
                "sim_states_missed": v.sim_states_missed,
            })),
        },
        "restarts": w.restarts,
        "killed_on_stop": w.killed,
        "wall_secs": w.started.elapsed().as_secs_f64(),
    })
}

/// Prints the summary lines; the exit code they amount to (without the journal check).
fn print_summary(p: &Prepared, w: &Watched, j: &JournalSummary, report_path: &std::path::Path) -> ExitCode {
    let seen = &w.seen;
    println!("journal   {} — {} events, {} frames; {}", p.journal.display(), j.events, j.frames,
        if j.same { "the same events and final state as the one-process run" } else { "DIFFERS from the one-process run" });
    println!("hulls     {} hull sets received; {} groups in the last", seen.hull_sets, seen.last_hulls.map_or(0, |h| h.group_count));
    let mut code = ExitCode::SUCCESS;
    match &seen.plan {
        Some((_, PlanPayload::Plan(v))) => println!(
            "plan      {} objects in order {}; {:.2} s of motion",
            v["order"].as_array().map_or(0, Vec::len),
            v["order"].as_array().map(|o| o.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(" → ")).unwrap_or_default(),
            v["total_duration_secs"].as_f64().unwrap_or(0.0)
        ),
        Some((_, PlanPayload::Failed(r))) => {
            println!("plan      FAILED: {r}");
            code = ExitCode::from(PLAN_FAILED);
        }
        None => {
            println!("plan      none: the script did not export");
            code = ExitCode::from(PLAN_FAILED);
        }
    }
    match &seen.report {
        Some((h, v)) if h.ok == 1 => match serde_json::from_value::<tandem_robot::report::SimReport>(v.clone()) {
            Ok(r) => {
                println!("sim       {}; {} states received", r.summary(), seen.sim_states);
                if !r.success {
                    code = ExitCode::from(PLAN_FAILED);
                }
            }
            Err(e) => {
                println!("sim       the report does not decode: {e}");
                code = ExitCode::from(exit::ERROR);
            }
        },
        Some((_, v)) => {
            println!("sim       not run: {}", v["error"].as_str().unwrap_or("unknown"));
            code = ExitCode::from(PLAN_FAILED);
        }
        None => println!("sim       not run (no plan)"),
    }
    println!("report    {}", report_path.display());
    if let Some(c) = print_recording(p, w, j.events as u64) {
        code = c;
    }
    println!("output    {} (journal.mcap, recording.rrd, report.json, logs/)", p.out.display());
    code
}

/// Prints what the recording holds; an exit code when it is not what the journal gives.
fn print_recording(p: &Prepared, w: &Watched, journal_events: u64) -> Option<ExitCode> {
    let rrd = p.out.join("recording.rrd");
    let viz_log = p.out.join("logs/viz.log");
    match (&w.viz_exit, std::fs::metadata(&rrd)) {
        (Some(how), Ok(m)) if how == "status 0" && m.len() > 0 => {
            println!(
                "recording {} — {:.1} MiB, logged live by tandem-viz (open it with `rerun FILE`)",
                rrd.display(),
                m.len() as f64 / (1024.0 * 1024.0),
            );
            let Some(v) = w.seen.viz else {
                println!("          tandem-viz sent no status: see {}", viz_log.display());
                return None;
            };
            println!(
                "          {} of {} events, {} states, {} of {} frames, {} sim states ({} missed){}",
                v.events_logged,
                journal_events,
                v.states_logged,
                v.frames_logged,
                v.frames_received,
                v.sim_states_logged,
                v.sim_states_missed,
                if v.closed == 1 { "" } else { " (tandem-viz's final status did not arrive: counts from before it stopped)" }
            );
            let (what, code) = match check_recording(&v, journal_events) {
                RecordingCheck::Complete => return None,
                RecordingCheck::Missing { events: n } => (format!("the recording MISSES {n} events"), CHECK_FAILED),
                RecordingCheck::Extra { events: n } => (format!("the recording holds {n} events more than the journal"), CHECK_FAILED),
                RecordingCheck::MissingSimStates { states: n } => (format!("the recording MISSES {n} simulator states"), CHECK_FAILED),
                RecordingCheck::FlushFailed => ("tandem-viz could not flush the recording".to_string(), exit::ERROR),
            };
            println!("          {what} (see {})", viz_log.display());
            Some(ExitCode::from(code))
        }
        (how, meta) => {
            println!(
                "recording FAILED: tandem-viz {}; {} ({})",
                how.as_deref().map_or("was not running at the end".to_string(), |h| format!("ended with {h}")),
                rrd.display(),
                meta.map_or_else(|e| e.to_string(), |m| format!("{} bytes", m.len()))
            );
            Some(ExitCode::from(exit::ERROR))
        }
    }
}

/// Whether tandem-viz's last status says the recording holds the journal's events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RecordingCheck {
    /// Every journal event, each once.
    Complete,
    /// Events of the journal that the recording lacks (missed or never received).
    Missing { events: u64 },
    /// More events logged than the journal has (a bug in the deduplication).
    Extra { events: u64 },
    /// Simulator states of a run that never reached the recording.
    MissingSimStates { states: u64 },
    /// The recording could not be written out.
    FlushFailed,
}

fn check_recording(status: &VizStatusMsg, journal_events: u64) -> RecordingCheck {
    if status.flush_failed != 0 {
        return RecordingCheck::FlushFailed;
    }
    if status.events_logged > journal_events {
        return RecordingCheck::Extra { events: status.events_logged - journal_events };
    }
    let missing = (journal_events - status.events_logged).max(status.events_missed);
    if missing > 0 {
        return RecordingCheck::Missing { events: missing };
    }
    if status.sim_states_missed > 0 {
        return RecordingCheck::MissingSimStates { states: status.sim_states_missed };
    }
    RecordingCheck::Complete
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(logged: u64, missed: u64) -> VizStatusMsg {
        VizStatusMsg { events_logged: logged, events_missed: missed, closed: 1, ..VizStatusMsg::default() }
    }

    /// Every bundled scene has a demo script, and each script authors the scene it is listed
    /// for and exports it.
    #[test]
    fn every_bundled_scene_has_a_demo_script_that_plays_it_and_exports() {
        let scenes: Vec<&str> = tandem_journal::scene::bundled_scene_names().collect();
        assert_eq!(scenes.len(), DEMO_SCRIPTS.len(), "{scenes:?}");
        for (scene, text) in DEMO_SCRIPTS {
            assert!(scenes.contains(&scene), "{scene} is not a bundled scene: {scenes:?}");
            let script = Script::try_parse(text, std::path::Path::new("."), scene, scene).expect("parses");
            assert_eq!(script.scene.name, scene);
            let dir = tempfile::tempdir().expect("tempdir");
            let report = tandem_xr::session::run_script(&script, &dir.path().join("j.mcap")).expect("plays");
            assert_eq!(report.events.last().map(|e| &e.edit), Some(&tandem_journal::Edit::Export), "{scene} does not export");
        }
    }

    #[test]
    fn the_recording_check_counts_missing_and_extra_events() {
        assert_eq!(check_recording(&status(10, 0), 10), RecordingCheck::Complete);
        assert_eq!(check_recording(&status(8, 0), 10), RecordingCheck::Missing { events: 2 });
        // a gap seen by viz counts even when a republished event filled the tally
        assert_eq!(check_recording(&status(10, 1), 10), RecordingCheck::Missing { events: 1 });
        assert_eq!(check_recording(&status(12, 0), 10), RecordingCheck::Extra { events: 2 });
        let failed = VizStatusMsg { flush_failed: 1, ..status(10, 0) };
        assert_eq!(check_recording(&failed, 10), RecordingCheck::FlushFailed);
        let gaps = VizStatusMsg { sim_states_missed: 3, ..status(10, 0) };
        assert_eq!(check_recording(&gaps, 10), RecordingCheck::MissingSimStates { states: 3 });
        assert_eq!(check_recording(&status(0, 0), 0), RecordingCheck::Complete);
    }
}
