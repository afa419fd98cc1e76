//! Plans a random spec and prints a summary.
#![allow(clippy::unwrap_used)]
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::RobotModel;

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(4);
    let p = random_problem(
        seed,
        &SynthOptions {
            relative_groups: n,
            nested: true,
            absolute_groups: 2,
            obstacles: 1,
        },
    );
    let robot = RobotModel::try_ur5().unwrap();
    let t = std::time::Instant::now();
    match try_plan(&p, &robot, &PlanOptions::default()) {
        Ok(plan) => {
            println!("order {:?}", plan.order);
            println!(
                "groups {:?} dropped {:?}",
                plan.group_order, plan.dropped_precedence
            );
            for s in &plan.segments {
                println!(
                    "{:>8} {:?} {:.2} ms iters {} len {:.3} rad dur {:.2} s",
                    s.object,
                    s.kind,
                    s.planning_ms,
                    s.rrt_iterations,
                    s.path_length_rad,
                    s.trajectory.duration_secs()
                );
            }
            println!(
                "viol {:.2e} travel {:.2} rad total {:?}",
                plan.max_violation_m,
                plan.total_joint_travel_rad,
                t.elapsed()
            );
        }
        Err(e) => println!("error: {e}"),
    }
}
