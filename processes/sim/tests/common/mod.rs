//! What the execution tests share: the random specs they run and the test of a run.
#![allow(dead_code)]

use tandem_planner::synth::{random_problem, SynthOptions};
use tandem_robot::problem::PlanningProblem;
use tandem_sim::SimReport;

/// The planner's random spec `seed` without the nested plate (its 140 mm plate is also wider
/// than the gripper opens): 1 to 3 root relative groups of 1 to 3 parts, up to one absolute
/// part and one obstacle.
pub fn spec(seed: u64) -> PlanningProblem {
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

/// What is wrong with an executed run, if anything: a robot collision, an unintended contact,
/// an object beyond 5 mm or 5° of its target, or a run that did not succeed.
pub fn off_target(r: &SimReport) -> Option<String> {
    if r.robot_collisions > 0 {
        return Some(format!("robot collisions: {:?}", r.collisions));
    }
    if r.unintended_contacts > 0 {
        return Some(format!("unintended contacts: {:?}", r.unintended_contact_list));
    }
    if let Some(e) = r
        .objects
        .iter()
        .find(|e| e.position_error_mm > 5.0 || e.angle_error_deg > 5.0)
    {
        return Some(format!("off target: {e:?}"));
    }
    (!r.success).then(|| format!("not a success: {r:?}"))
}
