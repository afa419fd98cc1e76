//! Real-time factor of the simulator on the gear-train scene with the UR5.
//!
//! Replays `tests/journals/gear-train.mcap`, converts its exported hierarchy with the planner's
//! adapter (`tandem_planner::spec`), settles the authored poses (the settled poses become the
//! planner's targets) and plans with a fixed seed. When the plan exists, each run executes it
//! with `tandem_sim::try_simulate` and reports its real-time factor. When the planner cannot plan
//! the scene, the error is printed and the runs fall back to the UR5 following a scripted joint
//! trajectory through eight configurations above the same scene (marked `"trajectory":"scripted"`),
//! so the figure is still the gear-train scene with the UR5, but not its plan.
//! Prints one JSON line per run.
//!
//! `cargo run --release -p tandem-tools --bin bench-sim [runs] [journal.mcap]`

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use tandem_journal::Journal;
use tandem_planner::motion::Trajectory;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::spec::try_problem;
use tandem_planner::RobotModel;
use tandem_sim::driver::{RobotDriver, SimDriver, SimDriverOptions};
use tandem_sim::{try_settle, try_simulate, SimOptions, SimScene};

/// The seed the benchmark plans with.
const SEED: u64 = 7;

fn main() -> Result<()> {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(5);
    let path = std::env::args().nth(2).map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/journals/gear-train.mcap"),
        PathBuf::from,
    );
    let journal = Journal::open(&path).with_context(|| format!("open {}", path.display()))?;
    let state = journal.replay().context("replay")?;
    let mut problem = try_problem(&journal.scene, &state)?;
    let opts = SimOptions::default();
    let robot = RobotModel::try_ur5()?;

    let scene = SimScene::try_from_problem_and_scene(&problem, &journal.scene)?;
    let wall = Instant::now();
    let settled = try_settle(&scene, &opts)?;
    let settle_wall_s = wall.elapsed().as_secs_f64();
    println!(
        "{{\"settle\":true,\"sim_time_s\":{:.3},\"wall_s\":{settle_wall_s:.4},\"real_time_factor\":{:.1}}}",
        settled.time_s,
        settled.time_s / settle_wall_s
    );
    for (o, p) in problem.objects.iter_mut().zip(&settled.poses) {
        o.authored_pose = *p;
    }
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
                let r = try_simulate(&scene, &robot, &plan, Some(&settled), &opts)?;
                println!(
                    "{{\"run\":{run},\"trajectory\":\"plan\",\"sim_time_s\":{:.3},\"real_time_factor\":{:.1},\"success\":{},\"object_geoms\":{geoms}}}",
                    r.sim_time_s, r.real_time_factor, r.success
                );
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
    Ok(())
}
