//! Colours (RGBA) and sizes.

/// Relative hull: translucent orange (the paper's style).
pub const RELATIVE_HULL: [u8; 4] = [255, 140, 0, 70];
/// Absolute hull: blue wireframe.
pub const ABSOLUTE_HULL: [u8; 4] = [30, 100, 255, 255];
/// An ungrouped object.
pub const UNGROUPED: [u8; 4] = [175, 175, 175, 255];
/// A member object.
pub const MEMBER: [u8; 4] = [205, 200, 190, 255];
/// An object inside a hull it does not belong to.
pub const FLAGGED: [u8; 4] = [230, 30, 30, 255];
/// The table.
pub const TABLE: [u8; 4] = [125, 100, 75, 255];
/// Obstacles.
pub const OBSTACLE: [u8; 4] = [110, 110, 120, 255];
/// UR5 links.
pub const ROBOT: [u8; 4] = [80, 150, 170, 255];
/// Gripper fingers.
pub const ROBOT_TOOL: [u8; 4] = [60, 60, 60, 255];
/// The TCP.
pub const TCP: [u8; 4] = [255, 255, 0, 255];
/// Left controller.
pub const LEFT: [u8; 4] = [0, 200, 120, 255];
/// Right controller.
pub const RIGHT: [u8; 4] = [220, 0, 200, 255];
/// Plan order labels and arrows.
pub const ORDER: [u8; 4] = [255, 220, 0, 255];
/// Transit segments (empty gripper).
pub const TRANSIT: [u8; 4] = [0, 190, 255, 255];
/// Transfer segments (carrying).
pub const TRANSFER: [u8; 4] = [255, 60, 160, 255];
/// The return home.
pub const RETURN: [u8; 4] = [150, 150, 150, 255];
/// Final object poses of the plan.
pub const TARGET: [u8; 4] = [120, 230, 120, 90];
/// Objects as the simulator reports them.
pub const SIM_OBJECT: [u8; 4] = [190, 190, 230, 255];
/// Length of a drawn selection ray, in metres.
pub const RAY_LENGTH_M: f64 = 0.6;
