//! Plans an exported journal and prints a summary (diagnostics; `tandem plan` is the tool).
#![allow(clippy::unwrap_used)]
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::spec::try_problem_from_journal;
use tandem_planner::RobotModel;

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let p = try_problem_from_journal(std::path::Path::new(&path)).unwrap();
    for o in &p.objects {
        println!(
            "{} {:?} start {:.3?} authored {:.3?}",
            o.name, o.parts[0].shape, o.start_pose.translation_m, o.authored_pose.translation_m
        );
    }
    for g in &p.groups {
        println!("{:?}", g);
    }
    match try_plan(&p, &RobotModel::try_ur5().unwrap(), &PlanOptions::default()) {
        Ok(plan) => {
            for e in &plan.precedence {
                println!("  {} before {} ({})", e.before, e.after, e.reason);
            }
            for e in &plan.dropped_precedence {
                println!("  dropped: {} before {} ({})", e.before, e.after, e.reason);
            }
            for o in &plan.object_poses {
                println!("  final {} {:.4?}", o.object, o.pose.translation_m);
            }
            println!(
                "order {:?} travel {:.2} rad, planning {:.1} ms",
                plan.order, plan.total_joint_travel_rad, plan.total_planning_ms
            )
        }
        Err(e) => println!("error: {e}"),
    }
}
