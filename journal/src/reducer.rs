//! The pure reducer: `apply(state, edit)` gives the next state or a rejection that says, in
//! plain words, what was wrong. Validation happens before anything changes, so a rejected edit
//! leaves the state exactly as it was.

use std::collections::BTreeMap;

use crate::event::{Command, Edit};
use crate::hierarchy::{Group, GroupId, Mode, ObjectState, Patch, State, UNDO_DEPTH};
use crate::pose::{Pose, PoseError};

/// Why an edit was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// No object has this name.
    #[error("there is no object named {0}")]
    UnknownObject(String),
    /// No group has this id.
    #[error("there is no {0}")]
    UnknownGroup(GroupId),
    /// The object is in a group already.
    #[error("{object} is already in {group}")]
    AlreadyGrouped {
        /// The object.
        object: String,
        /// Its group.
        group: GroupId,
    },
    /// A group needs one or two distinct objects.
    #[error("a new group needs one or two different objects, got {0}")]
    BadObjectCount(usize),
    /// The new group's id is not the next one.
    #[error("the new group must be {expected}, not {got}")]
    WrongNewId {
        /// The next id.
        expected: GroupId,
        /// The id in the event.
        got: GroupId,
    },
    /// Nesting would make a cycle.
    #[error("nesting {child} into {parent} would make a cycle")]
    Cycle {
        /// The would-be parent.
        parent: GroupId,
        /// The would-be child.
        child: GroupId,
    },
    /// A group cannot be combined with itself.
    #[error("{0} cannot be nested in or wrapped with itself")]
    SameGroup(GroupId),
    /// The child is there already.
    #[error("{child} is already a child of {parent}")]
    AlreadyChild {
        /// The parent.
        parent: GroupId,
        /// The child.
        child: GroupId,
    },
    /// Moving a group out would leave its old parent with no members.
    #[error("moving {child} out of {parent} would leave {parent} empty")]
    WouldEmpty {
        /// The parent that would be emptied.
        parent: GroupId,
        /// The group moving out.
        child: GroupId,
    },
    /// The mode is already what was asked for.
    #[error("{group} is already {}", mode.as_str())]
    SameMode {
        /// The group.
        group: GroupId,
        /// Its mode.
        mode: Mode,
    },
    /// A pose is not finite or not a unit rotation.
    #[error("the pose for {what} is unusable: {reason}")]
    BadPose {
        /// The object or group.
        what: String,
        /// Why.
        reason: PoseError,
    },
    /// Editing ended at export.
    #[error("the hierarchy was exported; editing has ended")]
    Exported,
    /// Export with no groups.
    #[error("there is nothing to export: no group has been made")]
    NothingToExport,
    /// Undo with an empty history.
    #[error("there is nothing to undo")]
    NothingToUndo,
    /// Redo with nothing undone.
    #[error("there is nothing to redo")]
    NothingToRedo,
}

/// Applies an edit to a copy of the state: the pure form of [`State::try_apply`].
pub fn apply(state: &State, edit: &Edit) -> Result<State, Rejection> {
    let mut next = state.clone();
    next.try_apply(edit)?;
    Ok(next)
}

/// Collects the new values an edit writes, reading the current values through it.
struct PatchBuilder<'a> {
    state: &'a State,
    objects: BTreeMap<u32, ObjectState>,
    groups: BTreeMap<GroupId, Option<Group>>,
    next_group: u32,
    exported: bool,
}

impl<'a> PatchBuilder<'a> {
    fn new(state: &'a State) -> Self {
        Self {
            state,
            objects: BTreeMap::new(),
            groups: BTreeMap::new(),
            next_group: state.next_group,
            exported: state.exported,
        }
    }

    fn group(&mut self, id: GroupId) -> Result<&mut Group, Rejection> {
        if !self.groups.contains_key(&id) {
            let g = self.state.groups.get(&id).cloned().ok_or(Rejection::UnknownGroup(id))?;
            self.groups.insert(id, Some(g));
        }
        self.groups.get_mut(&id).and_then(|g| g.as_mut()).ok_or(Rejection::UnknownGroup(id))
    }

    fn object(&mut self, index: u32) -> &mut ObjectState {
        let state = self.state;
        self.objects.entry(index).or_insert_with(|| state.objects[index as usize].clone())
    }

    fn finish(self) -> Patch {
        Patch {
            objects: self.objects.into_iter().collect(),
            groups: self.groups.into_iter().collect(),
            next_group: self.next_group,
            exported: self.exported,
            digest: std::sync::OnceLock::new(),
        }
    }
}

fn insert_sorted<T: Ord>(v: &mut Vec<T>, x: T) {
    if let Err(pos) = v.binary_search(&x) {
        v.insert(pos, x);
    }
}

fn remove_item<T: Ord>(v: &mut Vec<T>, x: &T) {
    if let Ok(pos) = v.binary_search(x) {
        v.remove(pos);
    }
}

impl State {
    fn find_object(&self, name: &str) -> Result<u32, Rejection> {
        self.object_index(name).ok_or_else(|| Rejection::UnknownObject(name.to_string()))
    }

    fn find_group(&self, id: GroupId) -> Result<&Group, Rejection> {
        self.groups.get(&id).ok_or(Rejection::UnknownGroup(id))
    }

    fn ungrouped(&self, index: u32) -> Result<(), Rejection> {
        let o = &self.objects[index as usize];
        match o.group {
            Some(group) => Err(Rejection::AlreadyGrouped { object: o.name.clone(), group }),
            None => Ok(()),
        }
    }

    /// Turns a command into the edit to record, assigning new ids.
    pub fn decide(&self, command: &Command) -> Result<Edit, Rejection> {
        let next = self.next_group_id();
        Ok(match command.clone() {
            Command::CreateGroup { objects } => Edit::CreateGroup { group: next, objects, mode: Mode::Relative },
            Command::AddObject { group, object } => Edit::AddObject { group, object },
            Command::Nest { parent, child } => Edit::Nest { parent, child },
            Command::Wrap { first, second } => Edit::Wrap { group: next, first, second, mode: Mode::Relative },
            Command::DeleteGroup { group } => Edit::DeleteGroup { group },
            Command::ToggleMode { group } => Edit::SetMode { group, mode: self.find_group(group)?.mode.toggled() },
            Command::SetObjectPose { object, pose } => Edit::SetObjectPose { object, pose },
            Command::SetGroupPose { group, pose } => Edit::SetGroupPose { group, pose },
            Command::Export => Edit::Export,
            Command::Undo => Edit::Undo,
            Command::Redo => Edit::Redo,
        })
    }

    /// Checks a command and, if it would be accepted, returns the edit and the next state.
    pub fn try_command(&self, command: &Command) -> Result<(Edit, State), Rejection> {
        let edit = self.decide(command)?;
        let next = apply(self, &edit)?;
        Ok((edit, next))
    }

    /// Applies an edit in place. On a rejection nothing has changed.
    pub fn try_apply(&mut self, edit: &Edit) -> Result<(), Rejection> {
        if self.exported {
            return Err(Rejection::Exported);
        }
        match edit {
            Edit::Undo => {
                let patch = self.undo.pop_back().ok_or(Rejection::NothingToUndo)?;
                let inverse = self.swap_patch(patch);
                self.redo.push(inverse);
            }
            Edit::Redo => {
                let patch = self.redo.pop().ok_or(Rejection::NothingToRedo)?;
                let inverse = self.swap_patch(patch);
                self.push_undo(inverse);
            }
            _ => {
                let patch = self.build_patch(edit)?;
                let inverse = self.swap_patch(patch);
                if !self.exported {
                    self.push_undo(inverse);
                    self.redo.clear();
                }
            }
        }
        self.seq += 1;
        Ok(())
    }

    fn push_undo(&mut self, patch: Patch) {
        if self.undo.len() == UNDO_DEPTH {
            self.undo.pop_front();
        }
        self.undo.push_back(patch);
    }

    fn build_patch(&self, edit: &Edit) -> Result<Patch, Rejection> {
        let mut b = PatchBuilder::new(self);
        match edit {
            Edit::CreateGroup { group, objects, mode } => {
                self.check_new_id(*group)?;
                let mut idx = Vec::with_capacity(objects.len());
                for name in objects {
                    let i = self.find_object(name)?;
                    self.ungrouped(i)?;
                    idx.push(i);
                }
                idx.sort_unstable();
                idx.dedup();
                if idx.len() != objects.len() || idx.is_empty() || idx.len() > 2 {
                    return Err(Rejection::BadObjectCount(objects.len()));
                }
                let pose = Pose::from_translation(self.centroid(&idx, &[]));
                for &i in &idx {
                    b.object(i).group = Some(*group);
                }
                b.groups.insert(
                    *group,
                    Some(Group { id: *group, mode: *mode, parent: None, objects: idx, children: vec![], pose }),
                );
                b.next_group = group.0 + 1;
            }
            Edit::AddObject { group, object } => {
                let i = self.find_object(object)?;
                self.find_group(*group)?;
                self.ungrouped(i)?;
                insert_sorted(&mut b.group(*group)?.objects, i);
                b.object(i).group = Some(*group);
            }
            Edit::Nest { parent, child } => {
                self.find_group(*parent)?;
                let c = self.find_group(*child)?;
                if parent == child {
                    return Err(Rejection::SameGroup(*child));
                }
                if c.parent == Some(*parent) {
                    return Err(Rejection::AlreadyChild { parent: *parent, child: *child });
                }
                if self.is_ancestor_or_self(*child, *parent) {
                    return Err(Rejection::Cycle { parent: *parent, child: *child });
                }
                self.detach(&mut b, *child)?;
                insert_sorted(&mut b.group(*parent)?.children, *child);
                b.group(*child)?.parent = Some(*parent);
            }
            Edit::Wrap { group, first, second, mode } => {
                self.check_new_id(*group)?;
                let f = self.find_group(*first)?;
                self.find_group(*second)?;
                if first == second {
                    return Err(Rejection::SameGroup(*first));
                }
                if self.is_ancestor_or_self(*second, *first) {
                    return Err(Rejection::Cycle { parent: *group, child: *second });
                }
                if self.is_ancestor_or_self(*first, *second) {
                    return Err(Rejection::Cycle { parent: *group, child: *first });
                }
                let parent = f.parent;
                // `first` keeps its place: the new group takes it; `second` leaves its parent.
                if let Some(p) = parent {
                    let pg = b.group(p)?;
                    remove_item(&mut pg.children, first);
                    insert_sorted(&mut pg.children, *group);
                }
                if self.find_group(*second)?.parent != parent {
                    self.detach(&mut b, *second)?;
                } else if let Some(p) = parent {
                    remove_item(&mut b.group(p)?.children, second);
                }
                let mut children = vec![*first, *second];
                children.sort_unstable();
                let pose = Pose::from_translation(self.centroid(&[], &children));
                b.group(*first)?.parent = Some(*group);
                b.group(*second)?.parent = Some(*group);
                b.groups.insert(*group, Some(Group { id: *group, mode: *mode, parent, objects: vec![], children, pose }));
                b.next_group = group.0 + 1;
            }
            Edit::DeleteGroup { group } => {
                let g = self.find_group(*group)?.clone();
                if let Some(p) = g.parent {
                    let pg = b.group(p)?;
                    remove_item(&mut pg.children, group);
                    for &o in &g.objects {
                        insert_sorted(&mut pg.objects, o);
                    }
                    for &c in &g.children {
                        insert_sorted(&mut pg.children, c);
                    }
                }
                for &o in &g.objects {
                    b.object(o).group = g.parent;
                }
                for &c in &g.children {
                    b.group(c)?.parent = g.parent;
                }
                b.groups.insert(*group, None);
            }
            Edit::SetMode { group, mode } => {
                let g = self.find_group(*group)?;
                if g.mode == *mode {
                    return Err(Rejection::SameMode { group: *group, mode: *mode });
                }
                b.group(*group)?.mode = *mode;
            }
            Edit::SetObjectPose { object, pose } => {
                let i = self.find_object(object)?;
                let pose = pose
                    .try_normalized()
                    .map_err(|reason| Rejection::BadPose { what: object.clone(), reason })?;
                b.object(i).pose = pose;
            }
            Edit::SetGroupPose { group, pose } => {
                let g = self.find_group(*group)?;
                let pose = pose
                    .try_normalized()
                    .map_err(|reason| Rejection::BadPose { what: group.to_string(), reason })?;
                let delta = pose.mul_pose(&g.pose.inverse());
                for id in self.subtree(*group) {
                    let sub = b.group(id)?;
                    sub.pose = if id == *group { pose } else { delta.mul_pose(&sub.pose) };
                    let objs = sub.objects.clone();
                    for o in objs {
                        let obj = b.object(o);
                        obj.pose = delta.mul_pose(&obj.pose);
                    }
                }
            }
            Edit::Export => {
                if self.groups.is_empty() {
                    return Err(Rejection::NothingToExport);
                }
                b.exported = true;
            }
            Edit::Undo | Edit::Redo => unreachable_patch()?,
        }
        Ok(b.finish())
    }

    fn check_new_id(&self, got: GroupId) -> Result<(), Rejection> {
        let expected = self.next_group_id();
        if got == expected { Ok(()) } else { Err(Rejection::WrongNewId { expected, got }) }
    }

    /// Takes `child` out of its parent, refusing if that would leave the parent empty.
    fn detach(&self, b: &mut PatchBuilder<'_>, child: GroupId) -> Result<(), Rejection> {
        if let Some(old) = self.find_group(child)?.parent {
            let og = b.group(old)?;
            remove_item(&mut og.children, &child);
            if og.children.is_empty() && og.objects.is_empty() {
                return Err(Rejection::WouldEmpty { parent: old, child });
            }
        }
        Ok(())
    }
}

/// Undo and redo never build a patch; they swap recorded ones.
fn unreachable_patch() -> Result<(), Rejection> {
    Err(Rejection::NothingToUndo)
}
