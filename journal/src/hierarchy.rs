//! The hierarchy: objects with their authored poses, and constraint groups that nest into a
//! forest. This is the state the journal's events fold into.

use std::collections::{BTreeMap, VecDeque};
use std::fmt;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::pose::Pose;
use crate::scene::Scene;

/// How many edits can be undone.
pub const UNDO_DEPTH: usize = 64;

/// A group's identifier: assigned in creation order from 1, never reused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct GroupId(pub u32);

impl fmt::Display for GroupId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "group {}", self.0)
    }
}

/// A group's relation to its parent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The robot chooses the group's 6DoF pose (drawn as a translucent orange hull).
    #[default]
    Relative,
    /// The group's authored 6DoF pose is fixed in its parent (drawn as a blue wireframe).
    Absolute,
}

impl Mode {
    /// The other mode.
    pub fn toggled(self) -> Mode {
        match self {
            Mode::Relative => Mode::Absolute,
            Mode::Absolute => Mode::Relative,
        }
    }

    /// `"relative"` or `"absolute"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Relative => "relative",
            Mode::Absolute => "absolute",
        }
    }
}

/// An object's part of the state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectState {
    /// The object's name (from the scene).
    pub name: String,
    /// The group it belongs to, if any.
    pub group: Option<GroupId>,
    /// Its authored pose in the world.
    pub pose: Pose,
}

/// A constraint group.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// Its id.
    pub id: GroupId,
    /// Relative or absolute, in relation to its parent.
    pub mode: Mode,
    /// The group it is nested in.
    pub parent: Option<GroupId>,
    /// Member objects, as indices into the scene's objects, ascending.
    pub objects: Vec<u32>,
    /// Child groups, ascending.
    pub children: Vec<GroupId>,
    /// The group's frame in the world: moving it moves every member.
    pub pose: Pose,
}

/// The values an edit changes, and the values to restore to undo it: applying a patch swaps
/// its values into the state and returns the previous ones as the inverse patch.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Patch {
    /// Objects by index, with their new states.
    pub objects: Vec<(u32, ObjectState)>,
    /// Groups by id; `None` removes the group.
    pub groups: Vec<(GroupId, Option<Group>)>,
    /// The id the next new group gets.
    pub next_group: u32,
    /// Whether the hierarchy has been exported.
    pub exported: bool,
    /// Hash of the patch's content, computed the first time the state is hashed and kept, so
    /// that hashing a state with a deep history stays cheap (derived; not serialised).
    #[serde(skip)]
    pub(crate) digest: std::sync::OnceLock<[u8; 32]>,
}

impl Patch {
    /// A patch that sets `objects` (by index) and `groups` (by id; `None` removes one), the
    /// next group id and the export flag.
    pub fn new(objects: Vec<(u32, ObjectState)>, groups: Vec<(GroupId, Option<Group>)>, next_group: u32, exported: bool) -> Patch {
        Patch { objects, groups, next_group, exported, digest: std::sync::OnceLock::new() }
    }
}

impl PartialEq for Patch {
    fn eq(&self, other: &Self) -> bool {
        self.objects == other.objects
            && self.groups == other.groups
            && self.next_group == other.next_group
            && self.exported == other.exported
    }
}

/// The whole hierarchy state after some number of events.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Number of events applied so far (not part of the state hash).
    pub seq: u64,
    pub(crate) objects: Vec<ObjectState>,
    pub(crate) groups: BTreeMap<GroupId, Group>,
    pub(crate) next_group: u32,
    pub(crate) exported: bool,
    pub(crate) undo: VecDeque<Patch>,
    pub(crate) redo: Vec<Patch>,
    #[serde(skip)]
    pub(crate) names: BTreeMap<String, u32>,
}

impl State {
    /// The initial state of a scene: every object ungrouped at its authored pose, no groups.
    pub fn new(scene: &Scene) -> State {
        let objects: Vec<ObjectState> = scene
            .objects
            .iter()
            .map(|o| ObjectState { name: o.name.clone(), group: None, pose: o.authored_pose })
            .collect();
        let mut state = State {
            seq: 0,
            objects,
            groups: BTreeMap::new(),
            next_group: 1,
            exported: false,
            undo: VecDeque::new(),
            redo: Vec::new(),
            names: BTreeMap::new(),
        };
        state.rebuild_name_index();
        state
    }

    /// Rebuilds the derived name index after deserialising a snapshot.
    pub fn rebuild_name_index(&mut self) {
        self.names = self.objects.iter().enumerate().map(|(i, o)| (o.name.clone(), i as u32)).collect();
    }

    /// Objects in scene order.
    pub fn objects(&self) -> &[ObjectState] {
        &self.objects
    }

    /// Groups in id order.
    pub fn groups(&self) -> impl Iterator<Item = &Group> {
        self.groups.values()
    }

    /// A group by id.
    pub fn group(&self, id: GroupId) -> Option<&Group> {
        self.groups.get(&id)
    }

    /// An object's index by name.
    pub fn object_index(&self, name: &str) -> Option<u32> {
        self.names.get(name).copied()
    }

    /// An object by name.
    pub fn object(&self, name: &str) -> Option<&ObjectState> {
        self.object_index(name).map(|i| &self.objects[i as usize])
    }

    /// The id the next created group will get.
    pub fn next_group_id(&self) -> GroupId {
        GroupId(self.next_group)
    }

    /// Whether the hierarchy has been exported (editing has ended).
    pub fn is_exported(&self) -> bool {
        self.exported
    }

    /// How many edits can be undone and redone now.
    pub fn undo_redo_depth(&self) -> (usize, usize) {
        (self.undo.len(), self.redo.len())
    }

    /// The patches that undo the last edits, oldest first (at most [`UNDO_DEPTH`]), and those
    /// that redo undone ones, the next redo last: with the objects, groups, next group id and
    /// export flag, everything a state is (its wire form, `tandem_ipc_types::statewire`).
    pub fn history(&self) -> (impl ExactSizeIterator<Item = &Patch>, &[Patch]) {
        (self.undo.iter(), &self.redo)
    }

    /// A state from its parts (a state's wire form, decoded): `objects` in scene order, the
    /// groups, the next group id, whether exported, and the history as [`State::history`]
    /// gives it. The parts are checked: at most [`UNDO_DEPTH`] undo patches, groups keyed by
    /// their ids, and every invariant of [`crate::check_invariants`].
    #[allow(clippy::too_many_arguments)]
    pub fn try_from_parts(
        seq: u64,
        objects: Vec<ObjectState>,
        groups: Vec<Group>,
        next_group: u32,
        exported: bool,
        undo: Vec<Patch>,
        redo: Vec<Patch>,
    ) -> Result<State, crate::invariants::InvariantViolation> {
        let bad = |s: String| crate::invariants::InvariantViolation(s);
        if undo.len() > UNDO_DEPTH {
            return Err(bad(format!("{} undo steps, more than the {UNDO_DEPTH} kept", undo.len())));
        }
        let count = groups.len();
        let groups: BTreeMap<GroupId, Group> = groups.into_iter().map(|g| (g.id, g)).collect();
        if groups.len() != count {
            return Err(bad("two groups have the same id".into()));
        }
        let mut state = State { seq, objects, groups, next_group, exported, undo: undo.into(), redo, names: BTreeMap::new() };
        state.rebuild_name_index();
        crate::check_invariants(&state)?;
        Ok(state)
    }

    /// Groups without a parent, ascending.
    pub fn roots(&self) -> Vec<GroupId> {
        self.groups.values().filter(|g| g.parent.is_none()).map(|g| g.id).collect()
    }

    /// Whether `ancestor` is `group` or one of its ancestors.
    pub fn is_ancestor_or_self(&self, ancestor: GroupId, group: GroupId) -> bool {
        let mut cur = Some(group);
        let mut steps = 0usize;
        while let Some(g) = cur {
            if g == ancestor {
                return true;
            }
            steps += 1;
            if steps > self.groups.len() {
                return false; // a cycle; cannot happen in a checked state
            }
            cur = self.groups.get(&g).and_then(|g| g.parent);
        }
        false
    }

    /// The group and all groups nested in it, parents before children, ascending per level.
    pub fn subtree(&self, root: GroupId) -> Vec<GroupId> {
        let mut out = vec![root];
        let mut i = 0;
        while i < out.len() {
            if let Some(g) = self.groups.get(&out[i]) {
                out.extend(g.children.iter().copied());
            }
            i += 1;
        }
        out
    }

    /// Every object in the group or its descendants, ascending.
    pub fn subtree_objects(&self, root: GroupId) -> Vec<u32> {
        let mut objs: Vec<u32> = self
            .subtree(root)
            .iter()
            .filter_map(|g| self.groups.get(g))
            .flat_map(|g| g.objects.iter().copied())
            .collect();
        objs.sort_unstable();
        objs
    }

    /// Nesting depth of a group (0 for a root).
    pub fn depth(&self, group: GroupId) -> usize {
        let mut d = 0;
        let mut cur = self.groups.get(&group).and_then(|g| g.parent);
        while let Some(p) = cur {
            d += 1;
            if d > self.groups.len() {
                break;
            }
            cur = self.groups.get(&p).and_then(|g| g.parent);
        }
        d
    }

    /// The centroid of a set of object positions.
    pub(crate) fn centroid(&self, objects: &[u32], groups: &[GroupId]) -> DVec3 {
        let mut sum = DVec3::ZERO;
        let mut n = 0.0;
        for &o in objects {
            sum += self.objects[o as usize].pose.translation;
            n += 1.0;
        }
        for g in groups {
            if let Some(g) = self.groups.get(g) {
                sum += g.pose.translation;
                n += 1.0;
            }
        }
        if n > 0.0 { sum / n } else { DVec3::ZERO }
    }

    /// Swaps the patch's values into the state and returns the previous values.
    pub(crate) fn swap_patch(&mut self, patch: Patch) -> Patch {
        let mut inverse = Patch {
            objects: Vec::with_capacity(patch.objects.len()),
            groups: Vec::with_capacity(patch.groups.len()),
            next_group: self.next_group,
            exported: self.exported,
            digest: std::sync::OnceLock::new(),
        };
        for (i, obj) in patch.objects {
            let old = std::mem::replace(&mut self.objects[i as usize], obj);
            inverse.objects.push((i, old));
        }
        for (id, g) in patch.groups {
            let old = match g {
                Some(g) => self.groups.insert(id, g),
                None => self.groups.remove(&id),
            };
            inverse.groups.push((id, old));
        }
        // restore in reverse order so that repeated entries for one key undo correctly
        inverse.objects.reverse();
        inverse.groups.reverse();
        self.next_group = patch.next_group;
        self.exported = patch.exported;
        inverse
    }
}
