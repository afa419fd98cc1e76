//! Plans the 100 random specs of the property test (or one: `sweep SEED`) and prints each
//! failure with its reason and the total planning time.
#![allow(clippy::unwrap_used)]
use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::RobotModel;

fn main() {
    let robot = RobotModel::try_ur5().unwrap();
    let opts = PlanOptions::default();
    let (mut ok, mut t_all) = (0, 0.0);
    let only: Option<u64> = std::env::args().nth(1).and_then(|s| s.parse().ok());
    for seed in 0..100u64 {
        if only.is_some_and(|x| x != seed) {
            continue;
        }
        let p = random_problem(
            seed,
            &SynthOptions {
                relative_groups: 2 + (seed % 4) as usize,
                nested: seed.is_multiple_of(2),
                absolute_groups: (seed % 3) as usize,
                obstacles: (seed % 2) as usize,
            },
        );
        let t = std::time::Instant::now();
        let r = try_plan(&p, &robot, &opts);
        let dt = t.elapsed().as_secs_f64();
        t_all += dt;
        match r {
            Ok(_) => ok += 1,
            Err(e) => println!("seed {seed}: {e} ({dt:.2} s)"),
        }
    }
    println!("{ok} of 100 planned, {t_all:.1} s");
}
