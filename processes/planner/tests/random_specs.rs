//! Properties of whole plans on 100 random specs: no overlaps, within reach, absolute poses
//! kept, precedence respected, collision-free paths on a fine recheck, determinism.
#![allow(clippy::unwrap_used)]

mod common;

use common::check_plan;
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::plan::Plan;
use tandem_robot::problem::PlanningProblem;
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::RobotModel;

fn spec(seed: u64) -> PlanningProblem {
    random_problem(
        seed,
        &SynthOptions {
            relative_groups: 2 + (seed % 4) as usize,
            nested: seed.is_multiple_of(2),
            absolute_groups: (seed % 3) as usize,
            obstacles: (seed % 2) as usize,
        },
    )
}

#[test]
fn hundred_random_specs() {
    let robot = RobotModel::try_ur5().unwrap();
    let opts = PlanOptions::default();
    let mut failures = Vec::new();
    for seed in 0..100 {
        let p = spec(seed);
        match try_plan(&p, &robot, &opts) {
            Ok(plan) => check_plan(&p, &plan, &robot, &opts),
            Err(e) => failures.push(format!("seed {seed}: {e}")),
        }
    }
    // Every spec plans, and every plan satisfies every property above.
    assert!(
        failures.is_empty(),
        "{} of 100 specs failed to plan:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn strip_times(mut p: Plan) -> Plan {
    for s in &mut p.segments {
        s.planning_ms = 0.0;
    }
    p.total_planning_ms = 0.0;
    p
}

#[test]
fn same_seed_same_plan() {
    let robot = RobotModel::try_ur5().unwrap();
    let opts = PlanOptions {
        seed: 42,
        ..PlanOptions::default()
    };
    for seed in [2, 4, 6] {
        let p = spec(seed);
        let a = strip_times(try_plan(&p, &robot, &opts).unwrap());
        let b = strip_times(try_plan(&p, &robot, &opts).unwrap());
        assert_eq!(a, b);
    }
}
