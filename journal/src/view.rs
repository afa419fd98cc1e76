//! The hierarchy as a plain, readable view: what `tandem inspect --json` prints and the
//! planner's spec reads (names instead of indices, with the state hash).

use serde::{Deserialize, Serialize};

use crate::hierarchy::{Mode, State};
use crate::pose::Pose;

impl State {
    /// The state as a plain, readable view (what `tandem inspect --json` prints).
    pub fn view(&self) -> HierarchyView {
        HierarchyView {
            seq: self.seq,
            state_hash: self.hash_hex(),
            exported: self.exported,
            groups: self
                .groups
                .values()
                .map(|g| GroupView {
                    id: g.id.0,
                    mode: g.mode,
                    parent: g.parent.map(|p| p.0),
                    objects: g.objects.iter().map(|&o| self.objects[o as usize].name.clone()).collect(),
                    children: g.children.iter().map(|c| c.0).collect(),
                    pose: g.pose,
                })
                .collect(),
            objects: self
                .objects
                .iter()
                .map(|o| ObjectView { name: o.name.clone(), group: o.group.map(|g| g.0), pose: o.pose })
                .collect(),
        }
    }}

/// A readable view of the hierarchy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HierarchyView {
    /// Events applied.
    pub seq: u64,
    /// The state hash (hex).
    pub state_hash: String,
    /// Whether it has been exported.
    pub exported: bool,
    /// Groups in id order.
    pub groups: Vec<GroupView>,
    /// Objects in scene order.
    pub objects: Vec<ObjectView>,
}

/// A group in a [`HierarchyView`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupView {
    /// Group id.
    pub id: u32,
    /// `relative` or `absolute`.
    pub mode: Mode,
    /// Parent id or null.
    pub parent: Option<u32>,
    /// Member object names.
    pub objects: Vec<String>,
    /// Child group ids.
    pub children: Vec<u32>,
    /// The group frame in the world.
    pub pose: Pose,
}

/// An object in a [`HierarchyView`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectView {
    /// Its name.
    pub name: String,
    /// Its group id or null.
    pub group: Option<u32>,
    /// Its authored pose.
    pub pose: Pose,
}
