//! Tandem's robot planner: a pure library (data in, data out).
//!
//! Pipeline: [`placement`] of relative groups (sequential convex programming with Clarabel) →
//! [`order`] (precedence-aware TSP over groups, joint-space order inside a group) →
//! [`motion`] (RRT-Connect with parry3d collision checks, shortcutting; time parameterisation
//! and the UR5 kinematics are `tandem_robot`'s). [`plan::try_plan`] runs all of it on a
//! [`tandem_robot::problem::PlanningProblem`] and returns a [`tandem_robot::plan::Plan`].

pub mod collision;
pub mod footprint;
pub mod grasp;
pub mod motion;
pub mod order;
pub mod outline;
pub mod placement;
pub mod plan;
#[cfg(any(test, feature = "bench"))]
pub mod synth;
