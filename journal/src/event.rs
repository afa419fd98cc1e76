//! Edit commands (what a person asks for) and edit events (what was accepted and recorded).

use serde::{Deserialize, Serialize};

use crate::hierarchy::{GroupId, Mode};
use crate::pose::Pose;

/// An edit as recorded in the journal: every id it creates is spelled out, so that the event
/// reads on its own and replays without guessing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Edit {
    /// A new group around one object (both hands on it) or two objects (one in each hand).
    CreateGroup {
        /// The new group's id (must be the state's next id).
        group: GroupId,
        /// One or two ungrouped objects.
        objects: Vec<String>,
        /// The new group's mode.
        mode: Mode,
    },
    /// Adds an ungrouped object to a group.
    AddObject {
        /// The group.
        group: GroupId,
        /// The object.
        object: String,
    },
    /// Makes `child` a child of `parent` (the first gripped hull is the parent).
    Nest {
        /// The new parent.
        parent: GroupId,
        /// The group that moves into it.
        child: GroupId,
    },
    /// A new group holding two groups as its children.
    Wrap {
        /// The new group's id (must be the state's next id).
        group: GroupId,
        /// The first gripped group: the new group takes its parent.
        first: GroupId,
        /// The other group.
        second: GroupId,
        /// The new group's mode.
        mode: Mode,
    },
    /// Deletes a group; its objects and children move to its parent.
    DeleteGroup {
        /// The group.
        group: GroupId,
    },
    /// Sets a group's mode in relation to its parent.
    SetMode {
        /// The group.
        group: GroupId,
        /// The mode.
        mode: Mode,
    },
    /// Sets an object's authored pose (world frame).
    SetObjectPose {
        /// The object.
        object: String,
        /// Its new pose.
        pose: Pose,
    },
    /// Moves a group rigidly with everything in it, so that its frame lands at `pose`.
    SetGroupPose {
        /// The group.
        group: GroupId,
        /// Its new frame in the world.
        pose: Pose,
    },
    /// Hands the hierarchy to the robot pipeline; editing ends.
    Export,
    /// Undoes the last edit that has not been undone.
    Undo,
    /// Redoes the last undone edit.
    Redo,
}

/// A command from the interaction grammar: an [`Edit`] before the hierarchy assigns ids.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Group one or two objects.
    CreateGroup {
        /// The objects.
        objects: Vec<String>,
    },
    /// Add an object to a group.
    AddObject {
        /// The group.
        group: GroupId,
        /// The object.
        object: String,
    },
    /// Nest `child` into `parent`.
    Nest {
        /// The new parent.
        parent: GroupId,
        /// The child.
        child: GroupId,
    },
    /// Wrap two groups into a new parent.
    Wrap {
        /// The first gripped group.
        first: GroupId,
        /// The other group.
        second: GroupId,
    },
    /// Delete a group.
    DeleteGroup {
        /// The group.
        group: GroupId,
    },
    /// Toggle a group between relative and absolute.
    ToggleMode {
        /// The group.
        group: GroupId,
    },
    /// Set an object's pose.
    SetObjectPose {
        /// The object.
        object: String,
        /// Its new pose.
        pose: Pose,
    },
    /// Move a group.
    SetGroupPose {
        /// The group.
        group: GroupId,
        /// Its new frame.
        pose: Pose,
    },
    /// Export.
    Export,
    /// Undo.
    Undo,
    /// Redo.
    Redo,
}

/// One record of the journal's edit channel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EditEvent {
    /// 1 for the first event, then consecutive.
    pub seq: u64,
    /// Session time in nanoseconds (script time, or the frame time of a live session).
    pub time_ns: u64,
    /// The edit.
    pub edit: Edit,
    /// The state hash after applying it (hex).
    pub state_hash: String,
}

impl std::fmt::Display for Edit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Edit::CreateGroup { group, objects, mode } => {
                write!(f, "create {group} ({}) around {}", mode.as_str(), objects.join(" and "))
            }
            Edit::AddObject { group, object } => write!(f, "add {object} to {group}"),
            Edit::Nest { parent, child } => write!(f, "nest {child} into {parent}"),
            Edit::Wrap { group, first, second, mode } => {
                write!(f, "wrap {first} and {second} into new {group} ({})", mode.as_str())
            }
            Edit::DeleteGroup { group } => write!(f, "delete {group}"),
            Edit::SetMode { group, mode } => write!(f, "set {group} to {}", mode.as_str()),
            Edit::SetObjectPose { object, pose } => write!(
                f,
                "move {object} to [{:.4}, {:.4}, {:.4}] m",
                pose.translation.x, pose.translation.y, pose.translation.z
            ),
            Edit::SetGroupPose { group, pose } => write!(
                f,
                "move {group} to [{:.4}, {:.4}, {:.4}] m",
                pose.translation.x, pose.translation.y, pose.translation.z
            ),
            Edit::Export => write!(f, "export"),
            Edit::Undo => write!(f, "undo"),
            Edit::Redo => write!(f, "redo"),
        }
    }
}
