//! The simulator's half of the export pipeline, in one place for tandem-sim, `tandem replay`,
//! the benches and the examples: the exported hierarchy's assembly spec is *settled* (authored
//! poses, then gravity and contact, then rest, and the same from the start poses); the planner
//! plans from the settled starts to the settled targets
//! ([`tandem_robot::problem::PlanningProblem::try_set_settled`]); the plan is then *executed*
//! from the same starts against the same targets.

use tandem_journal::{Pose, Scene, State};
use tandem_robot::plan::Plan;
use tandem_robot::problem::{PlanningProblem, ProblemError, SettledPoses};
use tandem_robot::spec::SpecError;
use tandem_robot::report::SimReport;
use tandem_robot::{RobotError, RobotModel};

use crate::driver::JointState;
use crate::scene::SimScene;
use crate::sim::{try_settle, try_simulate_observed, SettleResult, SimOptions};
use crate::SimError;

/// Why the export pipeline's simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The exported state is not a planning problem.
    #[error("the assembly spec is not a planning problem: {0}")]
    Spec(#[source] SpecError),
    /// The settled poses do not fit the spec.
    #[error("the settled poses do not fit the assembly spec: {0}")]
    Targets(#[source] ProblemError),
    /// The simulated scene could not be built from the spec and the scene.
    #[error("the simulated scene: {0}")]
    Scene(#[source] SimError),
    /// Settling failed.
    #[error("settling failed: {0}")]
    Settle(#[source] SimError),
    /// The UR5 description did not load.
    #[error("the UR5 description: {0}")]
    Robot(#[source] RobotError),
    /// Executing the plan failed.
    #[error("executing the plan failed: {0}")]
    Execute(#[source] SimError),
}

/// The assembly spec of the exported `state` of `scene`, with the settled starts and targets
/// as the poses the plan is made for when given.
pub fn try_export_problem(scene: &Scene, state: &State, settled: Option<&SettledPoses>) -> Result<PlanningProblem, ExportError> {
    let mut problem = tandem_robot::spec::try_problem(scene, state).map_err(ExportError::Spec)?;
    if let Some(poses) = settled {
        problem.try_set_settled(poses).map_err(ExportError::Targets)?;
    }
    Ok(problem)
}

/// Settles the spec of the exported `state`: where its parts come to rest (the planner's
/// targets).
pub fn try_settle_export(scene: &Scene, state: &State, opts: &SimOptions) -> Result<SettleResult, ExportError> {
    let problem = try_export_problem(scene, state, None)?;
    let sim_scene = SimScene::try_from_problem_and_scene(&problem, scene).map_err(ExportError::Scene)?;
    try_settle(&sim_scene, opts).map_err(ExportError::Settle)
}

/// Executes `plan`, made for the settled poses of `settled` (for the authored poses without
/// it), in the simulated scene of the exported `state` (objects at their settled start poses,
/// the arm at the plan's home); `observe` sees every published simulator state. The report checks
/// each object against those targets and lists the settling displacements.
pub fn try_execute_export(
    scene: &Scene,
    state: &State,
    settled: Option<&SettleResult>,
    plan: &Plan,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&JointState, &[Pose]),
) -> Result<SimReport, ExportError> {
    let problem = try_export_problem(scene, state, settled.map(SettleResult::settled_poses).as_ref())?;
    let sim_scene = SimScene::try_from_problem_and_scene(&problem, scene).map_err(ExportError::Scene)?;
    let robot = RobotModel::try_ur5().map_err(ExportError::Robot)?;
    try_simulate_observed(&sim_scene, &robot, plan, settled, opts, observe).map_err(ExportError::Execute)
}

/// Where a published simulator state lies in the plan: the clock tandem-sim's states carry and
/// `tandem replay` logs on `sim_time` (the first state at one state period, as if the plan
/// started one period before it), the segment it belongs to and its index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateStamp {
    /// Seconds since the plan started.
    pub since_s: f64,
    /// The plan segment the state belongs to (the last one after the plan's end).
    pub segment: usize,
    /// The state's index in the run, from 0.
    pub index: u64,
}

/// Stamps the states of one execution ([`try_execute_export`]'s observer sees them).
#[derive(Debug, Clone)]
pub struct ExecutionClock {
    /// Each segment's end in plan time (its trajectory, then the driver's dwell).
    segment_ends_s: Vec<f64>,
    state_period_s: f64,
    start_s: Option<f64>,
    next_index: u64,
}

impl ExecutionClock {
    /// The clock of `plan` executed with `opts` (its state rate and dwell).
    pub fn new(plan: &Plan, opts: &SimOptions) -> ExecutionClock {
        Self::from_segment_durations(plan.segments.iter().map(|s| s.trajectory.duration_secs()), opts)
    }

    /// The clock of a plan whose segments' trajectories last `durations_s`.
    pub fn from_segment_durations(durations_s: impl IntoIterator<Item = f64>, opts: &SimOptions) -> ExecutionClock {
        let mut t = 0.0;
        let segment_ends_s = durations_s
            .into_iter()
            .map(|d| {
                t += d + opts.driver.dwell_s;
                t
            })
            .collect();
        ExecutionClock { segment_ends_s, state_period_s: 1.0 / opts.driver.state_rate_hz, start_s: None, next_index: 0 }
    }

    /// The stamp of the next state, simulated at `time_s`.
    pub fn stamp(&mut self, time_s: f64) -> StateStamp {
        let start = *self.start_s.get_or_insert(time_s - self.state_period_s);
        let since_s = (time_s - start).max(0.0);
        let ends = &self.segment_ends_s;
        let segment = ends.partition_point(|&e| e < since_s).min(ends.len().saturating_sub(1));
        let index = self.next_index;
        self.next_index += 1;
        StateStamp { since_s, segment, index }
    }

    /// Seconds of the run stamped so far (states times the state period; 0 before the first).
    pub fn elapsed_s(&self) -> f64 {
        self.next_index as f64 * self.state_period_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_are_stamped_from_one_period_before_the_first_with_their_segment() {
        let mut opts = SimOptions::default();
        opts.driver.state_rate_hz = 10.0;
        opts.driver.dwell_s = 0.5;
        let mut clock = ExecutionClock::from_segment_durations([1.0, 2.0], &opts);
        // the simulator's clock starts wherever settling left it
        let a = clock.stamp(7.1);
        assert!((a.since_s - 0.1).abs() < 1e-9, "{a:?}");
        assert_eq!((a.segment, a.index), (0, 0));
        // segment 0 ends at 1.0 + 0.5 s
        assert_eq!(clock.stamp(8.5).segment, 0);
        let b = clock.stamp(8.7);
        assert_eq!((b.segment, b.index), (1, 2));
        // past the plan's end: the last segment
        assert_eq!(clock.stamp(20.0).segment, 1);
        assert!((clock.elapsed_s() - 0.4).abs() < 1e-9);
    }
}
