//! Plans for random specs of the planner's generator (`tandem_planner::synth`), executed in
//! MuJoCo: every object within 5 mm and 5° of its target at rest, no robot collision and no
//! unintended robot contact, on at least 20 specs.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::RobotModel;
use tandem_sim::{planned_targets, rested_targets, try_simulate, SimOptions, SimScene};

/// Specs without the nested plate (its 140 mm plate is also wider than the gripper opens): 1 to
/// 3 root relative groups of 1 to 3 parts, up to one absolute part and one obstacle.
fn spec(seed: u64) -> tandem_robot::problem::PlanningProblem {
    random_problem(
        seed,
        &SynthOptions {
            relative_groups: 1 + (seed % 3) as usize,
            nested: false,
            absolute_groups: (seed % 2) as usize,
            obstacles: ((seed / 2) % 2) as usize,
        },
    )
}

const SEEDS: u64 = 30;

/// A planned arrangement whose part moves farther than this when it comes to rest (metres) is
/// unstable: the planner put it where it does not stay (a wide cylinder stacked on a narrow
/// box falls and rolls); such plans are skipped and counted, like plans that fail.
const UNSTABLE_SHIFT_M: f64 = 0.005;
const EXECUTED_MIN: usize = 20;

#[test]
fn twenty_random_specs_execute_within_tolerance_without_unintended_contact() {
    let robot = RobotModel::try_ur5().unwrap();
    let opts = SimOptions::default();
    let mut executed = 0;
    let mut skipped = Vec::new();
    let mut failures = Vec::new();
    for seed in 0..SEEDS {
        let problem = spec(seed);
        // Plans that fail are the planner's business (its own tests cover them): skipped, counted.
        let plan = match try_plan(&problem, &robot, &PlanOptions { seed, ..PlanOptions::default() }) {
            Ok(p) => p,
            Err(e) => {
                skipped.push(format!("seed {seed}: {e}"));
                continue;
            }
        };
        let scene = SimScene::try_from_problem(&problem).unwrap();
        let planned = planned_targets(&scene, &plan);
        let rested = rested_targets(&scene, &planned, &opts).unwrap();
        let shift = planned
            .iter()
            .zip(&rested)
            .map(|(p, r)| (p.translation - r.translation).length())
            .fold(0.0, f64::max);
        if shift > UNSTABLE_SHIFT_M {
            skipped.push(format!("seed {seed}: unstable arrangement, a part moves {:.0} mm at rest", shift * 1e3));
            continue;
        }
        let r = match try_simulate(&scene, &robot, &plan, None, &opts) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("seed {seed}: {e}"));
                continue;
            }
        };
        executed += 1;
        let (mm, deg) = r.worst_error();
        eprintln!(
            "seed {seed}: {} objects, worst {mm:.2} mm {deg:.2} deg, {} unintended contacts",
            r.objects.len(),
            r.unintended_contacts
        );
        let bad = r.robot_collisions > 0
            || r.unintended_contacts > 0
            || r.objects.iter().any(|e| e.position_error_mm > 5.0 || e.angle_error_deg > 5.0);
        if bad || !r.success {
            failures.push(format!(
                "seed {seed}: {:?} {:?} {:?}",
                r.objects, r.unintended_contact_list, r.collisions
            ));
        }
    }
    eprintln!("executed {executed}, skipped {}: {skipped:?}", skipped.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(executed >= EXECUTED_MIN, "only {executed} of {SEEDS} specs planned: {skipped:?}");
}
