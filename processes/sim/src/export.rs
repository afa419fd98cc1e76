//! The simulator's half of the export pipeline, in one place for tandem-sim, `tandem replay`,
//! the benches and the examples: the exported hierarchy's assembly spec is *settled* (authored
//! poses, then gravity and contact, then rest); the planner plans to the settled poses
//! ([`tandem_robot::problem::PlanningProblem::try_set_targets`]); the plan is then *executed*
//! against the same targets.

use tandem_journal::{Pose, Scene, State};
use tandem_robot::plan::Plan;
use tandem_robot::problem::{PlanningProblem, ProblemError};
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
    #[error("the settled targets do not fit the assembly spec: {0}")]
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

/// The assembly spec of the exported `state` of `scene`, with `targets` (settled poses) as the
/// poses the plan is made for when given.
pub fn try_export_problem(scene: &Scene, state: &State, targets: Option<&[Pose]>) -> Result<PlanningProblem, ExportError> {
    let mut problem = tandem_robot::spec::try_problem(scene, state).map_err(ExportError::Spec)?;
    if let Some(poses) = targets {
        problem.try_set_targets(poses).map_err(ExportError::Targets)?;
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
/// it), in the simulated scene of the exported `state` (objects at their start poses, the arm
/// at the plan's home); `observe` sees every published simulator state. The report checks
/// each object against those targets and lists the settling displacements.
pub fn try_execute_export(
    scene: &Scene,
    state: &State,
    settled: Option<&SettleResult>,
    plan: &Plan,
    opts: &SimOptions,
    observe: &mut dyn FnMut(&JointState, &[Pose]),
) -> Result<SimReport, ExportError> {
    let problem = try_export_problem(scene, state, settled.map(|s| s.poses.as_slice()))?;
    let sim_scene = SimScene::try_from_problem_and_scene(&problem, scene).map_err(ExportError::Scene)?;
    let robot = RobotModel::try_ur5().map_err(ExportError::Robot)?;
    try_simulate_observed(&sim_scene, &robot, plan, settled, opts, observe).map_err(ExportError::Execute)
}
