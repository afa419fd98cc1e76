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
        Ok(plan) => println!(
            "order {:?} travel {:.2} rad",
            plan.order, plan.total_joint_travel_rad
        ),
        Err(e) => println!("error: {e}"),
    }
}
