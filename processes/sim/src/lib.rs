//! Tandem's simulator: MuJoCo (through mujoco-rs) as a pure core.
//!
//! [`mjcf`] turns a [`scene::SimScene`] and the robot description into MJCF; [`try_settle`] lets
//! hand-placed poses come to rest under gravity and contact; [`try_simulate`] executes a planner
//! [`tandem_robot::plan::Plan`] through the [`driver::RobotDriver`] interface (the
//! simulator's [`driver::SimDriver`] is one implementation) and returns a [`SimReport`].
//! [`export`] is the simulator's half of the export pipeline (settle, then execute the plan
//! made for the settled poses). See `docs/sim.md`.

pub mod driver;
pub mod export;
pub mod mjcf;
#[cfg(feature = "bench")]
pub mod profile;
pub mod scene;
mod sim;

pub use tandem_robot::report::{ObjectError, RobotCollision, SettleEntry, SimReport, MAX_LISTED_COLLISIONS};
pub use export::{try_execute_export, try_export_problem, try_settle_export, ExportError};
pub use scene::{SimScene, Symmetry};
pub use sim::{
    angle_between_rad, planned_grasps, planned_targets, rest_speed, rested_targets, try_settle,
    try_simulate,
    try_simulate_observed, try_simulate_profiled,
    SettleResult, SimOptions,
};

/// Everything that can go wrong in the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scene is malformed.
    #[error("invalid scene: {0}")]
    InvalidScene(String),
    /// The MJCF could not be generated or MuJoCo rejected it.
    #[error("MuJoCo model: {0}")]
    Model(String),
    /// The plan does not fit the scene or the robot.
    #[error("invalid plan: {0}")]
    InvalidPlan(String),
    /// A grasp or release could not be carried out.
    #[error("gripper: {0}")]
    Gripper(String),
    /// The simulation became unstable (NaN or huge values).
    #[error("simulation diverged at t = {time_s} s")]
    Diverged {
        /// Simulated time (seconds).
        time_s: f64,
    },
}
