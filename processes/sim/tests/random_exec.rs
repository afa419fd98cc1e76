//! Plans for random specs of the planner's generator (`tandem_planner::synth`), executed in
//! MuJoCo: every object within 5 mm and 5° of its planned pose, no robot collision and no
//! unintended robot contact, on at least 20 specs; a spec that does not plan fails the test.
//! With the weld grasp every stable spec must pass; with the finger grasp at least 20 must.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{off_target, spec};

use tandem_planner::plan::{try_plan, PlanOptions};
use tandem_robot::RobotModel;
use tandem_sim::mjcf::GraspMode;
use tandem_sim::{planned_targets, rested_targets, try_simulate, SimOptions, SimScene};

const SEEDS: u64 = 30;

/// A planned arrangement whose part moves farther than this when it comes to rest (metres) is
/// unstable: the planner put it where it does not stay (a wide cylinder stacked on a narrow
/// box falls and rolls): such plans are skipped and counted (the planner's open problem, see
/// docs/sim.md), and at most `SEEDS - EXECUTED_MIN` of them may be.
const UNSTABLE_SHIFT_M: f64 = 0.005;
const EXECUTED_MIN: usize = 20;

/// What the random specs gave under `opts`.
struct Outcome {
    /// Specs executed within tolerance and without unintended contact.
    passed: usize,
    /// What went wrong with the others (not planned, not executed, off target).
    failures: Vec<String>,
    /// The specs skipped for an unstable planned arrangement.
    skipped: Vec<String>,
}

fn run_specs(opts: &SimOptions) -> Outcome {
    let robot = RobotModel::try_ur5().unwrap();
    let mut out = Outcome { passed: 0, failures: Vec::new(), skipped: Vec::new() };
    for seed in 0..SEEDS {
        let problem = spec(seed);
        let plan = match try_plan(&problem, &robot, &PlanOptions { seed, ..PlanOptions::default() }) {
            Ok(p) => p,
            Err(e) => {
                out.failures.push(format!("seed {seed} does not plan: {e}"));
                continue;
            }
        };
        let scene = SimScene::try_from_problem(&problem).unwrap();
        let planned = planned_targets(&scene, &plan);
        let rested = rested_targets(&scene, &planned, opts).unwrap();
        let shift = planned
            .iter()
            .zip(&rested)
            .map(|(p, r)| (p.translation - r.translation).length())
            .fold(0.0, f64::max);
        if shift > UNSTABLE_SHIFT_M {
            out.skipped.push(format!("seed {seed}: unstable arrangement, a part moves {:.0} mm at rest", shift * 1e3));
            continue;
        }
        let r = match try_simulate(&scene, &robot, &plan, None, opts) {
            Ok(r) => r,
            Err(e) => {
                out.failures.push(format!("seed {seed}: {e}"));
                continue;
            }
        };
        assert_eq!(r.grasp_mode, opts.driver.model.grasp);
        let (mm, deg) = r.worst_error();
        eprintln!(
            "seed {seed}: {} objects, worst {mm:.2} mm {deg:.2} deg, {} unintended contacts",
            r.objects.len(),
            r.unintended_contacts
        );
        match off_target(&r) {
            Some(why) => out.failures.push(format!("seed {seed}: {why}")),
            None => out.passed += 1,
        }
    }
    eprintln!(
        "passed {}, failed {}, skipped {}: {:?}",
        out.passed,
        out.failures.len(),
        out.skipped.len(),
        out.skipped
    );
    out
}

#[test]
fn twenty_random_specs_execute_within_tolerance_without_unintended_contact() {
    let out = run_specs(&SimOptions::default());
    assert!(out.failures.is_empty(), "{}", out.failures.join("\n"));
    assert!(out.passed >= EXECUTED_MIN, "only {} of {SEEDS} specs executed: {:?}", out.passed, out.skipped);
}

#[test]
fn twenty_random_specs_execute_with_finger_grasps_within_tolerance() {
    let mut opts = SimOptions::default();
    opts.driver.model.grasp = GraspMode::Fingers;
    let out = run_specs(&opts);
    eprintln!("{}", out.failures.join("\n"));
    assert!(
        out.passed >= EXECUTED_MIN,
        "only {} of {SEEDS} specs executed with the fingers within 5 mm / 5 deg and without unintended contact:\n{}",
        out.passed,
        out.failures.join("\n")
    );
}
