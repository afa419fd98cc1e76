//! RRT-Connect on the three bundled scenes: per-segment planning time (median, p95) and the
//! success rate of whole plans over seeds (median, p95, p99 and max per scene).
//!
//! Each journal (`tests/journals/{gear-train,plates-and-screw,fixture}.mcap`) is replayed and
//! converted with the planner's adapter, then planned with seeds `0..runs` (default 20). A
//! seed that plans contributes every transit, transfer and return segment's `planning_ms`
//! (wall clock of RRT-Connect with shortcutting for that segment; placement, order and IK are
//! not included). Prints one JSON line per scene and one for all scenes together.
//!
//! `cargo run --release -p tandem-bench --bin bench-planner [runs | --smoke | --checks]`
//! (`--smoke`: one seed, run by the test suite; `--checks`: collision checks per second, fast
//! and exact)
//!
//! The placement comparison against Drake and the order comparison against OR-Tools are
//! `bench-placement`.

use std::path::PathBuf;

use std::f64::consts::PI;
use std::time::Instant;

use anyhow::{Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tandem_journal::Pose;
use tandem_planner::collision::{Environment, RobotCollision};
use tandem_planner::motion::ConfigCheck;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::problem::PlanningProblem;
use tandem_robot::trajectory::lerp;
use tandem_robot::{Joints, Kinematics};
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
    /// Instead: collision checks per second, fast and exact, per scene (see `checks_per_s`).
    #[arg(long)]
    checks: bool,
}

/// Collision checks per second on one scene (its objects at their start poses): the fast check
/// eight at a time (`all_free`, on free configurations, where a batch decides all eight) and
/// one at a time (`free`), and the exact check one at a time, alternating, three rounds, on
/// the same configurations: along the plans of seeds 0–4 (their waypoints and 63 points on each
/// edge: mostly free, the planner's own load) and uniformly random (mostly colliding).
fn checks_per_s(name: &str, problem: &PlanningProblem, robot: &RobotModel) -> Result<()> {
    let opts = PlanOptions::default();
    let coll = RobotCollision::new(robot, Kinematics::try_new(robot)?, &problem.robot_base, opts.collision_margin_m)
        .with_finger_table_margin(robot, opts.finger_table_margin_m);
    let starts: Vec<Pose> = problem.objects.iter().map(|o| o.start_pose).collect();
    let env = Environment::of_scene(problem, &starts, &[], &[]);
    let fast = coll.check(&env, None);
    let exact = coll.exact(&env, None);
    let mut along = Vec::new();
    for seed in 0..5 {
        let plan = try_plan(problem, robot, &PlanOptions { seed, ..PlanOptions::default() })?;
        for s in &plan.segments {
            for w in s.trajectory.waypoints.windows(2) {
                along.extend((0..64).map(|k| lerp(&w[0], &w[1], f64::from(k) / 64.0)));
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let random: Vec<Joints> = (0..along.len())
        .map(|_| std::array::from_fn(|_| rng.random_range(-PI..PI)))
        .collect();
    for (set, qs) in [("along the plan", &along), ("random", &random)] {
        let (mut t_batch, mut t_single, mut t_exact) = (0.0, 0.0, 0.0);
        let (mut free_fast, mut free_exact) = (0usize, 0usize);
        for _round in 0..3 {
            let t = Instant::now();
            let free: Vec<Joints> = qs.iter().filter(|q| fast.free(q)).copied().collect();
            std::hint::black_box(&free);
            let t_filter = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let batched = free.chunks(8).filter(|b| fast.all_free(b)).count();
            t_batch += t.elapsed().as_secs_f64() / free.len().max(1) as f64;
            std::hint::black_box(t_filter);
            let t = Instant::now();
            free_fast = qs.iter().filter(|q| fast.free(q)).count();
            t_single += t.elapsed().as_secs_f64();
            let t = Instant::now();
            free_exact = qs.iter().filter(|q| exact.free(q)).count();
            t_exact += t.elapsed().as_secs_f64();
            std::hint::black_box(batched);
        }
        let n = 3.0 * qs.len() as f64;
        // The batched rate is over the free configurations only.
        let t_batch = t_batch * qs.len() as f64;
        println!(
            "{{\"scene\":\"{name}\",\"configurations\":\"{set}\",\"count\":{},\"free_fast\":{free_fast},\"free_exact\":{free_exact},\"fast_batched_free_per_s\":{:.0},\"fast_single_per_s\":{:.0},\"exact_per_s\":{:.0}}}",
            qs.len(),
            n / t_batch,
            n / t_single,
            n / t_exact
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    let args = <Args as clap::Parser>::parse();
    if args.checks {
        let robot = RobotModel::try_ur5()?;
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals");
        for name in ["gear-train", "plates-and-screw", "fixture"] {
            let path = root.join(format!("{name}.mcap"));
            let problem = try_problem_from_journal(&path).with_context(|| format!("{}", path.display()))?;
            checks_per_s(name, &problem, &robot)?;
        }
        return Ok(());
    }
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
