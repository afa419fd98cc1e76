//! `tandem plan JOURNAL [--json] [--seed N]`: plans the exported hierarchy of a journal for the
//! UR5 (placement, order, motion) and prints a summary or the plan as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_planner::plan::{try_plan, PlanError, PlanOptions};
use tandem_robot::plan::Plan;
use tandem_robot::spec::{try_problem_from_journal, SpecError};
use tandem_robot::RobotModel;

use super::{exit, progress};

/// Arguments of `tandem plan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journal (.mcap); its hierarchy must have been exported.
    pub journal: PathBuf,
    /// Print the whole plan as JSON (placements, order, max_violation_m, segments with their
    /// trajectories, totals).
    #[arg(long)]
    pub json: bool,
    /// Seed of the planner's random choices (the same seed gives the same plan).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `tandem plan`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let problem = match try_problem_from_journal(&args.journal) {
        Ok(p) => p,
        Err(SpecError::NotExported) => anyhow::bail!(
            "{} has not been exported: the planner only plans an exported assembly spec \
             (export the hierarchy first)",
            args.journal.display()
        ),
        Err(e) => return Err(e).with_context(|| format!("reading {}", args.journal.display())),
    };
    let robot = RobotModel::try_ur5().context("loading the UR5 description")?;
    let opts = PlanOptions {
        seed: args.seed,
        ..PlanOptions::default()
    };
    let bar = progress::spinner(format!("planning {}", args.journal.display()));
    let plan = match try_plan(&problem, &robot, &opts) {
        Ok(p) => p,
        // the input was fine and the planner found no plan (exit code 3)
        Err(e @ (PlanError::Placement(_) | PlanError::Order(_) | PlanError::Unreachable { .. } | PlanError::Motion { .. })) => {
            return Err(exit::plan_failed(format!("planning {} failed: {e}", args.journal.display())))
        }
        Err(e) => return Err(e).with_context(|| format!("planning {}", args.journal.display())),
    };
    bar.finish_and_clear();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&plan)?);
    } else {
        print!("{}", render(&plan));
    }
    Ok(ExitCode::SUCCESS)
}

/// A readable summary of a plan.
pub fn render(plan: &Plan) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "placement: {} iterations, objective {:.6} m², largest violation {:.3} mm",
        plan.placement_iterations,
        plan.placement_objective,
        plan.max_violation_m * 1e3
    );
    for g in &plan.placements {
        let t = g.pose.translation;
        // A group turned onto a resting face: the angle its vertical turned by.
        let tilt_deg = (g.pose.rotation * glam::DVec3::Z).z.clamp(-1.0, 1.0).acos().to_degrees();
        let _ = writeln!(
            out,
            "  {:<8} {:<8} x {:+.4} m  y {:+.4} m  z {:+.4} m  yaw {:+.1}°{}",
            g.group,
            format!("{:?}", g.mode).to_lowercase(),
            t.x,
            t.y,
            t.z,
            g.pose.yaw_rad().to_degrees(),
            if tilt_deg > 0.05 { format!("  tilted {tilt_deg:.1}° onto a resting face") } else { String::new() }
        );
    }
    for c in &plan.reachability_cuts {
        let _ = writeln!(out, "  placed again: {c}");
    }
    let _ = writeln!(out, "group order: {}", plan.group_order.join(" → "));
    let _ = writeln!(out, "object order: {}", plan.order.join(" → "));
    let _ = writeln!(out, "segments:");
    for s in &plan.segments {
        let _ = writeln!(
            out,
            "  {:<10} {:<9} {:>8.2} ms  {:>6} RRT iterations  {:>7.3} rad  {:>6.2} s",
            s.object,
            format!("{:?}", s.kind).to_lowercase(),
            s.planning_ms,
            s.rrt_iterations,
            s.path_length_rad,
            s.trajectory.duration_secs()
        );
    }
    let _ = writeln!(
        out,
        "total: {:.3} rad joint travel, {:.2} s of motion, {:.1} ms planning",
        plan.total_joint_travel_rad, plan.total_duration_secs, plan.total_planning_ms
    );
    out
}
