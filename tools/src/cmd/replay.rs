//! `tandem replay JOURNAL --rrd OUT.rrd [--until SEQ] [--no-plan] [--no-sim] [--seed N]`:
//! rebuilds the session from a journal (hierarchy, hulls, controller frames through the
//! grammar, the plan of an exported hierarchy, and its execution in the simulator: UR5 and
//! object poses at the sim's state rate) and writes it as a Rerun recording on the `seq` and
//! `sim_time` timelines.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use tandem_journal::Journal;
use tandem_viz::{replay_journal, PlanOutcome, ReplayOptions, VizLogger};

/// Arguments of `tandem replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journal (.mcap).
    pub journal: PathBuf,
    /// Write the recording to this .rrd file (open it with `rerun OUT.rrd`).
    #[arg(long, value_name = "OUT.rrd")]
    pub rrd: PathBuf,
    /// Stop after this event (default: the last one).
    #[arg(long, value_name = "SEQ")]
    pub until: Option<u64>,
    /// Do not plan an exported hierarchy.
    #[arg(long)]
    pub no_plan: bool,
    /// Do not simulate the plan (faster; the recording then has no `sim_time` motion).
    #[arg(long)]
    pub no_sim: bool,
    /// Simulation states logged per simulated second.
    #[arg(long, default_value_t = 60.0)]
    pub sim_state_hz: f64,
    /// Seed of the planner's random choices.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// The replay's planner: tandem-planner's pipeline for the UR5 with `seed`.
fn plan_ur5(problem: &tandem_robot::problem::PlanningProblem, seed: u64) -> Result<tandem_robot::plan::Plan, String> {
    tandem_planner::plan::try_plan_ur5(problem, seed).map_err(|e| e.to_string())
}

/// Runs `tandem replay`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let journal = Journal::open(&args.journal).with_context(|| format!("reading {}", args.journal.display()))?;
    let rec = tandem_viz::recording_to_file("tandem", &args.rrd)
        .with_context(|| format!("creating {}", args.rrd.display()))?;
    let mut viz = VizLogger::try_new(rec, &journal.scene)?;
    let bar = ProgressBar::new(args.until.unwrap_or(journal.len()));
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} events")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("replaying");
    // As in the live pipeline, the plan is made for the simulator's settled poses.
    let settled = if args.no_plan { None } else { settle_exported(&journal, args.until)? };
    let poses = settled.as_ref().and_then(|s| s.as_ref().ok()).map(tandem_sim::SettleResult::settled_poses);
    if let Some(Err(reason)) = &settled {
        println!("settling failed, planning for the authored poses: {reason}");
    }
    let opts = ReplayOptions { until: args.until, skip_plan: args.no_plan, plan_seed: args.seed, settled: poses };
    let report = replay_journal(&journal, &mut viz, &opts, &plan_ur5, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
        if done == total {
            bar.set_message("planning / writing");
        }
    })?;
    let sim = match (&report.plan, args.no_sim) {
        (PlanOutcome::Planned(plan), false) => {
            bar.set_message("simulating");
            let settle = settled.as_ref().and_then(|s| s.as_ref().ok());
            Some(simulate_into(&mut viz, &journal, &report.state, settle, plan, args.sim_state_hz, &bar)?)
        }
        _ => None,
    };
    viz.flush()?;
    bar.finish_and_clear();
    println!(
        "{}: {} events, {} controller frames ({} refused commands) → {}",
        args.journal.display(),
        report.last_seq,
        report.frames,
        report.refused,
        args.rrd.display()
    );
    match &report.plan {
        PlanOutcome::NotExported => println!("plan: none (the hierarchy was not exported by seq {})", report.last_seq),
        PlanOutcome::Skipped => println!("plan: skipped (--no-plan)"),
        PlanOutcome::Planned(p) => println!(
            "plan: order {} ({} segments, {:.1} s of motion)",
            p.order.join(" → "),
            p.segments.len(),
            p.total_duration_secs
        ),
        PlanOutcome::Failed(reason) => println!("plan: failed, logged as an error in the recording: {reason}"),
    }
    match sim {
        Some((Ok(r), states)) => println!("sim: {}; {states} states logged", r.summary()),
        Some((Err(reason), _)) => println!("sim: not run, logged as an error in the recording: {reason}"),
        None if args.no_sim && matches!(report.plan, PlanOutcome::Planned(_)) => println!("sim: skipped (--no-sim)"),
        None => {}
    }
    Ok(ExitCode::SUCCESS)
}

/// Settles the hierarchy exported by `until` (the last event by default), as tandem-sim does
/// for an assembly spec. `None`: not exported (nothing to plan).
fn settle_exported(journal: &Journal, until: Option<u64>) -> anyhow::Result<Option<Result<tandem_sim::SettleResult, String>>> {
    let state = match until {
        Some(seq) => journal.state_at(seq.min(journal.len()))?,
        None => journal.replay()?,
    };
    if !state.is_exported() {
        return Ok(None);
    }
    let result = tandem_sim::try_settle_export(&journal.scene, &state, &tandem_sim::SimOptions::default()).map_err(|e| e.to_string());
    Ok(Some(result))
}

/// Executes `plan` for the exported `state` in the simulator (as tandem-sim does) and logs its
/// states on `sim_time` (UR5 joints and object poses) and its report at `events/sim`. Returns
/// the report (or why the simulation could not run, also logged) and the states logged.
fn simulate_into(
    viz: &mut VizLogger,
    journal: &Journal,
    state: &tandem_journal::State,
    settled: Option<&tandem_sim::SettleResult>,
    plan: &tandem_robot::plan::Plan,
    state_rate_hz: f64,
    bar: &ProgressBar,
) -> anyhow::Result<(Result<tandem_sim::SimReport, String>, u64)> {
    anyhow::ensure!(state_rate_hz.is_finite() && state_rate_hz > 0.0, "--sim-state-hz must be positive, got {state_rate_hz}");
    // the scene whose object names the states are logged under (also when the run fails)
    let sim_scene = match tandem_sim::try_export_problem(&journal.scene, state, None).and_then(|p| {
        tandem_sim::SimScene::try_from_problem_and_scene(&p, &journal.scene).map_err(tandem_sim::ExportError::Scene)
    }) {
        Ok(s) => s,
        Err(e) => {
            let reason = e.to_string();
            viz.log_sim_message(0.0, &format!("no simulation: {reason}"), false)?;
            return Ok((Err(reason), 0));
        }
    };
    let mut opts = tandem_sim::SimOptions::default();
    opts.driver.state_rate_hz = state_rate_hz;
    bar.set_length((plan.total_duration_secs * 1e3).max(1.0) as u64);
    bar.set_position(0);
    let names: Vec<String> = sim_scene.objects.iter().map(|o| o.name.clone()).collect();
    let mut clock = tandem_sim::export::ExecutionClock::new(plan, &opts);
    let mut logged = 0u64;
    let mut log_error: Option<tandem_viz::VizError> = None;
    let result = tandem_sim::try_execute_export(&journal.scene, state, settled, plan, &opts, &mut |j, poses| {
        // the same clock as tandem-sim's states: seconds since the plan started
        let since_s = clock.stamp(j.time_s).since_s;
        let named: Vec<(&str, tandem_journal::Pose)> = names.iter().map(String::as_str).zip(poses.iter().copied()).collect();
        if log_error.is_none() {
            match viz.log_sim_state(since_s, &j.positions_rad, &named) {
                Ok(()) => logged += 1,
                Err(e) => log_error = Some(e),
            }
        }
        bar.set_position((since_s * 1e3) as u64);
    });
    if let Some(e) = log_error {
        return Err(e.into());
    }
    let end_s = clock.elapsed_s();
    match result {
        Ok(r) => {
            viz.log_sim_message(end_s, &format!("simulation {}", r.summary()), r.success)?;
            Ok((Ok(r), logged))
        }
        Err(e) => {
            let reason = e.to_string();
            viz.log_sim_message(end_s, &reason, false)?;
            Ok((Err(reason), logged))
        }
    }
}
