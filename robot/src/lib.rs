//! The robot pipeline's shared data, below the processes: the planner writes it, the simulator
//! and the visualisation read it, none of them imports another.
//!
//! - [`robot`]: the UR5 description (DH chain, limits, collision capsules, tool) and
//!   [`kinematics`] (FK, analytic IK);
//! - [`shape`]: the collision shapes of planner and simulator, and the one mapping from a
//!   journal geometry to them ([`slabs`]: a mesh's convex pieces for the simulator;
//!   [`polygon`]: convex polygons in a plane);
//! - [`problem`]: the assembly spec as data (objects, groups, table, obstacles) and its
//!   validation; [`spec`] builds it from a journal's scene and exported state;
//! - [`plan`]: the plan (placements, order, precedence, segments), each segment's
//!   [`trajectory::Trajectory`] timed and sampled here;
//! - [`report`]: the simulator's report of the plan's execution, and its summary line.

pub mod kinematics;
pub mod plan;
pub mod polygon;
pub mod problem;
pub mod report;
pub mod robot;
pub mod shape;
pub mod slabs;
pub mod spec;
pub mod trajectory;

pub use kinematics::{IkError, Kinematics};
pub use robot::{Joints, RobotError, RobotModel, DOF};
