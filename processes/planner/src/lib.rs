//! Tandem's robot planner: a pure library (data in, data out).
//!
//! Pipeline: [`placement`] of relative groups (sequential convex programming with Clarabel) →
//! [`order`] (precedence-aware TSP over groups, joint-space order inside a group) →
//! [`motion`] (UR5 kinematics, RRT-Connect with parry3d collision checks, shortcutting, time
//! parameterisation). [`plan::try_plan`] runs all of it on a [`problem::PlanningProblem`].

pub mod collision;
pub mod kinematics;
pub mod motion;
pub mod order;
pub mod placement;
pub mod plan;
pub mod problem;
pub mod robot;
pub mod spec;
pub mod synth;

pub use kinematics::{IkError, Kinematics};
pub use robot::{Joints, RobotError, RobotModel, DOF};
