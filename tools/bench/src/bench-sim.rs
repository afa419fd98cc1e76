//! Real-time factor of the simulator on the gear-train scene with the UR5.
//!
//! Replays `tests/journals/gear-train.mcap`, converts its exported hierarchy with the planner's
//! adapter (`tandem_robot::spec`), settles the authored poses (the settled poses become the
//! planner's targets) and plans with a fixed seed. When the plan exists, each run executes it
//! with `tandem_sim::try_simulate_profiled`, alternating two model settings side by side:
//! `baseline` (`ModelOptions::issue8_baseline`, the settings before the speed work) and `now`
//! (`ModelOptions::default`). Both execute the same plan (planned from the `now` settling).
//! Per run: simulated and wall seconds, the thread's CPU seconds (`/proc/thread-self/schedstat`),
//! both real-time factors, contacts and solver iterations per step, MuJoCo's stage timers
//! (`mjData.timer`), success and the worst object errors. When the planner cannot plan the
//! scene, the error is printed and the runs fall back to the UR5 following a scripted joint
//! trajectory through eight configurations above the same scene (`"trajectory":"scripted"`).
//! Prints one JSON line per run, and the load average (`/proc/loadavg`) before and after.
//!
//! `cargo run --release -p tandem-bench --bin bench-sim [runs] [journal.mcap]` (runs per setting)

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use tandem_journal::Journal;
use tandem_robot::trajectory::Trajectory;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::spec::try_problem;
use tandem_robot::RobotModel;
use tandem_sim::driver::{RobotDriver, SimDriver, SimDriverOptions};
use tandem_sim::mjcf::ModelOptions;
use tandem_sim::profile::install_mujoco_clock;
use tandem_sim::{try_settle, try_simulate_profiled, SimOptions, SimScene};

/// The seed the benchmark plans with.
const SEED: u64 = 7;

/// CPU time of the calling thread (seconds), from `/proc/thread-self/schedstat` (nanoseconds
/// on CPU); MuJoCo steps on the calling thread.
fn thread_cpu_s() -> Result<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat")
        .context("read /proc/thread-self/schedstat")?;
    let ns: f64 = s
        .split_whitespace()
        .next()
        .context("empty schedstat")?
        .parse()
        .context("parse schedstat")?;
    Ok(ns * 1e-9)
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// The two settings compared, by name.
fn settings() -> [(&'static str, SimOptions); 2] {
    let mut baseline = SimOptions::default();
    baseline.driver.model = ModelOptions::issue8_baseline();
    [("baseline", baseline), ("now", SimOptions::default())]
}

/// The simulation of a planned journal, under the issue-8 baseline settings and today's.
#[derive(clap::Parser)]
struct Args {
    /// Runs of each setting.
    #[arg(default_value_t = 3)]
    runs: usize,
    /// The journal (default: tests/journals/gear-train.mcap).
    journal: Option<PathBuf>,
    /// One run (the test suite runs it).
    #[arg(long)]
    smoke: bool,
}

fn main() -> Result<()> {
    let args = <Args as clap::Parser>::parse();
    let runs = if args.smoke { 1 } else { args.runs };
    let path = args.journal.unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap"));
    let journal = Journal::open(&path).with_context(|| format!("open {}", path.display()))?;
    let state = journal.replay().context("replay")?;
    let mut problem = try_problem(&journal.scene, &state)?;
    let opts = SimOptions::default();
    let robot = RobotModel::try_ur5()?;
    install_mujoco_clock();
    println!("{{\"loadavg_before\":\"{}\"}}", loadavg());

    let scene = SimScene::try_from_problem_and_scene(&problem, &journal.scene)?;
    let mut settled = None;
    for (name, o) in settings() {
        let (wall, cpu) = (Instant::now(), thread_cpu_s()?);
        let s = try_settle(&scene, &o)?;
        let (wall_s, cpu_s) = (wall.elapsed().as_secs_f64(), thread_cpu_s()? - cpu);
        println!(
            "{{\"settle\":\"{name}\",\"rested\":{},\"sim_time_s\":{:.3},\"wall_s\":{wall_s:.4},\"cpu_s\":{cpu_s:.4},\"real_time_factor\":{:.1},\"per_cpu_s\":{:.1}}}",
            s.rested,
            s.time_s,
            s.time_s / wall_s,
            s.time_s / cpu_s
        );
        if o == opts {
            settled = Some(s);
        }
    }
    let settled = settled.context("no settling with the default settings")?;
    problem.try_set_settled(&settled.settled_poses())?;
    let geoms: usize = scene.objects.iter().map(|o| o.parts.len()).sum();

    match try_plan(
        &problem,
        &robot,
        &PlanOptions {
            seed: SEED,
            ..PlanOptions::default()
        },
    ) {
        Ok(plan) => {
            let scene = SimScene::try_from_problem_and_scene(&problem, &journal.scene)?;
            for run in 0..runs {
                for (name, o) in settings() {
                    let (wall, cpu) = (Instant::now(), thread_cpu_s()?);
                    let (r, d) = try_simulate_profiled(
                        &scene,
                        &robot,
                        &plan,
                        Some(&settled),
                        &o,
                        &mut |_, _| {},
                    )?;
                    let (wall_s, cpu_s) = (wall.elapsed().as_secs_f64(), thread_cpu_s()? - cpu);
                    let st = d.stats();
                    let (worst_mm, worst_deg) = r.worst_error();
                    let timers = d.mujoco_timers();
                    let step_s = timers.stages.first().map_or(0.0, |t| t.1).max(1e-12);
                    let shares: Vec<String> = timers
                        .stages
                        .iter()
                        .skip(1)
                        .map(|(n, t, _)| format!("\"{n}\":{:.3}", t / step_s))
                        .collect();
                    // wall_s and cpu_s include building the model; real_time_factor (the
                    // report's) covers the stepping loop only.
                    println!(
                        "{{\"run\":{run},\"settings\":\"{name}\",\"trajectory\":\"plan\",\"sim_time_s\":{:.3},\"wall_s\":{wall_s:.4},\"cpu_s\":{cpu_s:.4},\"real_time_factor\":{:.1},\"per_cpu_s\":{:.1},\"steps\":{},\"contacts_per_step\":{:.1},\"contacts_max\":{},\"solver_iterations_per_step\":{:.2},\"solver_iterations_max\":{},\"mujoco_step_s\":{step_s:.4},\"stage_share\":{{{}}},\"success\":{},\"worst_position_error_mm\":{worst_mm:.3},\"worst_angle_error_deg\":{worst_deg:.3},\"object_geoms\":{geoms}}}",
                        r.sim_time_s,
                        r.real_time_factor,
                        r.sim_time_s / cpu_s,
                        st.steps,
                        st.contacts_per_step(),
                        st.contacts_max,
                        st.solver_iterations_per_step(),
                        st.solver_iterations_max,
                        shares.join(","),
                        r.success
                    );
                }
            }
        }
        Err(e) => {
            println!(
                "{{\"plan_error\":{}}}",
                serde_json::to_string(&e.to_string())?
            );
            let h = robot.home_rad;
            let mut full = vec![h];
            full.extend((0..8).map(|k| {
                let a = f64::from(k) * 0.35;
                [
                    h[0] - 0.9 + a * 0.5,
                    h[1] + 0.3 * a.sin(),
                    h[2] - 0.2 * a.cos(),
                    h[3],
                    h[4],
                    h[5] + a,
                ]
            }));
            full.push(h);
            let traj = Trajectory::from_path(
                &full,
                &robot.max_velocity_rad_per_s(),
                &robot.max_acceleration_rad_per_s2(),
            );
            for run in 0..runs {
                let mut d =
                    SimDriver::try_new(&scene, &robot, &h, &[], &SimDriverOptions::default())?;
                let wall = Instant::now();
                d.send_trajectory(&traj, &mut |_| {})?;
                let wall_s = wall.elapsed().as_secs_f64();
                let sim_s = d.time_s();
                println!(
                    "{{\"run\":{run},\"trajectory\":\"scripted\",\"sim_time_s\":{sim_s:.3},\"wall_s\":{wall_s:.4},\"steps\":{},\"real_time_factor\":{:.1},\"object_geoms\":{geoms}}}",
                    d.steps(),
                    sim_s / wall_s
                );
            }
        }
    }
    println!("{{\"loadavg_after\":\"{}\"}}", loadavg());
    Ok(())
}
