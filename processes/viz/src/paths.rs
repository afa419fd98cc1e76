//! Entity paths: the Rerun entity tree mirrors the hierarchy.
//!
//! ```text
//! world/table, world/obstacles/<name>          static scene
//! world/objects/<name>                         an ungrouped object (Transform3D + Mesh3D)
//! world/groups/<id>/<child id>/…               a group, nested under its parent
//! world/groups/<id>/…/hull                     its visible hull (relative: mesh, absolute: wireframe)
//! world/groups/<id>/…/<object name>            a member object (Transform3D + Mesh3D)
//! world/groups/<id>/…/<object name>/flag       (objects) lying inside a hull they do not belong to
//! world/hidden/groups/<id>/…/hull              a hull hidden by the visibility rule (logged, not drawn)
//! world/controllers/<hand>/{aim,grip,ray,label} controller poses, rays and what they select
//! world/head                                   the head pose
//! world/plan/{order,arrows,paths/<k>,targets}  the plan: order labels, arrows, end-effector paths
//! world/robot/link_<i>                         UR5 DH frames (Transform3D) with capsule meshes
//! world/sim/objects/<name>                     object poses from the simulator (`sim_time`)
//! events, events/rejections, events/feedback, events/plan, events/sim   TextLogs
//! ```

use tandem_journal::{GroupId, State};

/// Root of the 3D world.
pub const WORLD: &str = "world";
/// The table.
pub const TABLE: &str = "world/table";
/// Root of the obstacles.
pub const OBSTACLES: &str = "world/obstacles";
/// Root of the ungrouped objects.
pub const OBJECTS: &str = "world/objects";
/// Root of the group tree.
pub const GROUPS: &str = "world/groups";
/// Root of the hidden hulls (excluded from the default 3D view).
pub const HIDDEN: &str = "world/hidden";
/// Root of the controllers.
pub const CONTROLLERS: &str = "world/controllers";
/// The head pose.
pub const HEAD: &str = "world/head";
/// Root of the plan.
pub const PLAN: &str = "world/plan";
/// Root of the robot.
pub const ROBOT: &str = "world/robot";
/// Root of the simulated objects.
pub const SIM_OBJECTS: &str = "world/sim/objects";
/// Journal events (TextLog).
pub const EVENTS: &str = "events";
/// Rejected commands (TextLog, WARN).
pub const REJECTIONS: &str = "events/rejections";
/// Controller feedback messages (TextLog).
pub const FEEDBACK: &str = "events/feedback";
/// Planner messages (TextLog).
pub const PLAN_LOG: &str = "events/plan";
/// Simulator messages (TextLog).
pub const SIM_LOG: &str = "events/sim";

/// A name made safe as one entity path part (letters, digits, `_`, `-`, `.`; others become `_`).
pub fn part(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' { c } else { '_' })
        .collect();
    if s.is_empty() {
        "_".into()
    } else {
        s
    }
}

/// The chain of group ids from the root down to `group` (`"1/2"`), or `None` for an unknown
/// group (or a parent cycle, which the journal's invariants exclude).
pub fn group_chain(state: &State, group: GroupId) -> Option<String> {
    let mut ids = Vec::new();
    let mut g = Some(group);
    while let Some(id) = g {
        if ids.len() > 4096 {
            return None;
        }
        let node = state.group(id)?;
        ids.push(id.0.to_string());
        g = node.parent;
    }
    ids.reverse();
    Some(ids.join("/"))
}

/// The entity path of a group: `world/groups/<root id>/…/<id>`.
pub fn group_path(state: &State, group: GroupId) -> Option<String> {
    group_chain(state, group).map(|c| format!("{GROUPS}/{c}"))
}

/// The entity path of a group's visible hull.
pub fn hull_path(state: &State, group: GroupId) -> Option<String> {
    group_path(state, group).map(|p| format!("{p}/hull"))
}

/// The entity path of a group's hull while the visibility rule hides it.
pub fn hidden_hull_path(state: &State, group: GroupId) -> Option<String> {
    group_chain(state, group).map(|c| format!("{HIDDEN}/groups/{c}/hull"))
}

/// The entity path of an object (by index into the state's objects): under its group, or
/// under `world/objects` while ungrouped.
pub fn object_path(state: &State, index: usize) -> Option<String> {
    let o = state.objects().get(index)?;
    match o.group {
        Some(g) => group_path(state, g).map(|p| format!("{p}/{}", part(&o.name))),
        None => Some(format!("{OBJECTS}/{}", part(&o.name))),
    }
}
