//! RRT-Connect on the three bundled scenes: per-segment planning time (median, p95) and the
//! success rate of whole plans over seeds (median, p95, p99 and max per scene).
//!
//! Each journal (`tests/journals/{gear-train,plates-and-screw,fixture}.mcap`) is replayed and
//! converted with the planner's adapter, then planned with seeds `0..runs` (default 20). A
//! seed that plans contributes every transit, transfer and return segment's `planning_ms`
//! (wall clock of RRT-Connect with shortcutting for that segment; placement, order and IK are
//! not included). Prints one JSON line per scene and one for all scenes together.
//!
//! `cargo run --release -p tandem-bench --bin bench-planner [runs | --smoke]` (`--smoke`: one
//! seed; run by the test suite)
//!
//! The placement comparison against Drake and the order comparison against OR-Tools are
//! `bench-placement`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::spec::try_problem_from_journal;
use tandem_robot::RobotModel;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// The planner over the bundled journals, one seed per run.
#[derive(clap::Parser)]
struct Args {
    /// Seeds per scene.
    #[arg(default_value_t = 20)]
    runs: u64,
    /// One seed per scene (the test suite runs it).
    #[arg(long)]
    smoke: bool,
    /// Also print every segment (scene, seed, object, kind, milliseconds, RRT iterations) to
    /// stderr.
    #[arg(long)]
    segments: bool,
}

fn main() -> Result<()> {
    let args = <Args as clap::Parser>::parse();
    let runs = if args.smoke { 1 } else { args.runs };
    let robot = RobotModel::try_ur5()?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals");
    let mut all = Vec::new();
    let (mut ok_all, mut tried_all) = (0u64, 0u64);
    for name in ["gear-train", "plates-and-screw", "fixture"] {
        let path = root.join(format!("{name}.mcap"));
        let problem =
            try_problem_from_journal(&path).with_context(|| format!("{}", path.display()))?;
        let mut times = Vec::new();
        let mut ok = 0u64;
        for seed in 0..runs {
            let opts = PlanOptions {
                seed,
                ..PlanOptions::default()
            };
            if let Ok(plan) = try_plan(&problem, &robot, &opts) {
                ok += 1;
                if args.segments {
                    for s in &plan.segments {
                        eprintln!(
                            "{name} seed {seed} {} {:?}: {:.3} ms, {} RRT iterations",
                            s.object, s.kind, s.planning_ms, s.rrt_iterations
                        );
                    }
                }
                times.extend(plan.segments.iter().map(|s| s.planning_ms));
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{{\"scene\":\"{name}\",\"seeds\":{runs},\"planned\":{ok},\"segments\":{},\"median_ms\":{:.4},\"p95_ms\":{:.3},\"p99_ms\":{:.3},\"max_ms\":{:.3}}}",
            times.len(),
            percentile(&times, 0.5),
            percentile(&times, 0.95),
            percentile(&times, 0.99),
            times.last().copied().unwrap_or(f64::NAN)
        );
        all.extend(times);
        ok_all += ok;
        tried_all += runs;
    }
    all.sort_by(f64::total_cmp);
    println!(
        "{{\"scene\":\"all\",\"plans\":{tried_all},\"planned\":{ok_all},\"segments\":{},\"median_ms\":{:.4},\"p95_ms\":{:.3},\"p99_ms\":{:.3}}}",
        all.len(),
        percentile(&all, 0.5),
        percentile(&all, 0.95),
        percentile(&all, 0.99)
    );
    Ok(())
}
