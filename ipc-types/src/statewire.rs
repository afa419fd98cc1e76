//! The hierarchy state on the wire: a slice of fixed-layout [`StateItem`]s (the layout is in
//! [`state_item`]), published after every edit and read in place by the hull process, xr and
//! the viewer. Everything a [`State`] is crosses (objects, groups, the next group id, the export
//! flag and the undo/redo history, which the viewer's replica replays and the state hash
//! covers); object names do not: the reader has the scene. A decoded state is checked against
//! the scene and the hierarchy's invariants, and its hash against the header's by the reader.

use tandem_journal::hierarchy::{Group, GroupId, Mode, ObjectState, Patch};
use tandem_journal::{Scene, State};

use crate::convert::{pose_from_wire, pose_to_wire};
use crate::wire::{state_item as k, StateHeader, StateItem};

/// Why a state's payload does not decode.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StateWireError {
    /// An item is not where the layout says.
    #[error("state item {index}: expected {expected}, found kind {kind}")]
    Unexpected {
        /// The item's index.
        index: usize,
        /// What was expected.
        expected: &'static str,
        /// The kind found.
        kind: u32,
    },
    /// An object index is outside the scene, or the objects are not the scene's in order.
    #[error("state item {index}: object {object} is not the scene's next object (it has {count})")]
    BadObject {
        /// The item's index.
        index: usize,
        /// The object index found.
        object: u32,
        /// The scene's objects.
        count: usize,
    },
    /// A mode is neither 0 nor 1.
    #[error("state item {index}: mode {mode} is neither relative (0) nor absolute (1)")]
    BadMode {
        /// The item's index.
        index: usize,
        /// The value found.
        mode: u32,
    },
    /// The decoded state breaks an invariant of the hierarchy.
    #[error("the decoded state is not a hierarchy: {0}")]
    Invalid(String),
    /// The decoded state does not hash to the hash its header gives.
    #[error("the state {seq} decodes to hash {decoded}, but its header says {header}")]
    HashMismatch {
        /// The state's seq.
        seq: u64,
        /// The header's hash.
        header: String,
        /// The decoded state's.
        decoded: String,
    },
}

/// The state a published sample carries (its header and items), for `scene`, checked against
/// the header's hash: what the hierarchy published, or an error.
pub fn try_decode_published(scene: &Scene, header: &StateHeader, items: &[StateItem]) -> Result<State, StateWireError> {
    let state = try_decode(scene, header.seq, items)?;
    let want = header.state_hash.as_str().unwrap_or_default();
    if state.hash_hex() != want {
        return Err(StateWireError::HashMismatch { seq: header.seq, header: want.to_string(), decoded: state.hash_hex() });
    }
    Ok(state)
}

/// The items of `state`, appended to `out`.
pub fn encode(state: &State, out: &mut Vec<StateItem>) {
    out.push(StateItem { kind: k::STATE, a: state.next_group_id().0, b: u32::from(state.is_exported()), ..StateItem::default() });
    for (i, o) in state.objects().iter().enumerate() {
        out.push(object_item(i as u32, o));
    }
    for g in state.groups() {
        push_group(g, out);
    }
    let (undo, redo) = state.history();
    for (kind, patch) in undo.map(|p| (k::UNDO, p)).chain(redo.iter().map(|p| (k::REDO, p))) {
        out.push(StateItem { kind, a: patch.next_group, b: u32::from(patch.exported), ..StateItem::default() });
        for (i, o) in &patch.objects {
            out.push(object_item(*i, o));
        }
        for (id, g) in &patch.groups {
            match g {
                Some(g) => push_group(g, out),
                None => out.push(StateItem { kind: k::GROUP_REMOVED, a: id.0, ..StateItem::default() }),
            }
        }
    }
}

fn object_item(index: u32, o: &ObjectState) -> StateItem {
    StateItem { kind: k::OBJECT, a: index, b: o.group.map_or(0, |g| g.0 + 1), pose: pose_to_wire(&o.pose), ..StateItem::default() }
}

fn push_group(g: &Group, out: &mut Vec<StateItem>) {
    let mode = match g.mode {
        Mode::Relative => 0,
        Mode::Absolute => 1,
    };
    out.push(StateItem { kind: k::GROUP, a: g.id.0, b: g.parent.map_or(0, |p| p.0 + 1), c: mode, pose: pose_to_wire(&g.pose) });
    out.extend(g.objects.iter().map(|&o| StateItem { kind: k::MEMBER, a: o, ..StateItem::default() }));
    out.extend(g.children.iter().map(|c| StateItem { kind: k::CHILD, a: c.0, ..StateItem::default() }));
}

/// Where decoded groups and objects go: the state itself, or the patch being read.
#[derive(Default)]
struct Part {
    next_group: u32,
    exported: bool,
    objects: Vec<(u32, ObjectState)>,
    groups: Vec<(GroupId, Option<Group>)>,
}

/// The state `items` carry, at `seq`, for `scene` (which names the objects).
pub fn try_decode(scene: &Scene, seq: u64, items: &[StateItem]) -> Result<State, StateWireError> {
    let name = |index: usize, object: u32| {
        scene.objects.get(object as usize).map(|o| o.name.clone()).ok_or(StateWireError::BadObject { index, object, count: scene.objects.len() })
    };
    let unexpected = |index: usize, expected: &'static str, kind: u32| StateWireError::Unexpected { index, expected, kind };
    let first = items.first().ok_or(unexpected(0, "STATE", 0))?;
    if first.kind != k::STATE {
        return Err(unexpected(0, "STATE", first.kind));
    }
    // parts[0] is the state; each UNDO or REDO opens a patch
    let mut parts: Vec<(u32, Part)> = vec![(k::STATE, Part { next_group: first.a, exported: first.b != 0, ..Part::default() })];
    for (index, item) in items.iter().enumerate().skip(1) {
        let (opened, part) = parts.last_mut().ok_or(unexpected(index, "STATE", item.kind))?;
        match item.kind {
            k::OBJECT if part.groups.is_empty() => {
                let group = item.b.checked_sub(1).map(GroupId);
                part.objects.push((item.a, ObjectState { name: name(index, item.a)?, group, pose: pose_from_wire(&item.pose) }));
            }
            k::GROUP => {
                let mode = match item.c {
                    0 => Mode::Relative,
                    1 => Mode::Absolute,
                    mode => return Err(StateWireError::BadMode { index, mode }),
                };
                let parent = item.b.checked_sub(1).map(GroupId);
                let g = Group { id: GroupId(item.a), mode, parent, objects: Vec::new(), children: Vec::new(), pose: pose_from_wire(&item.pose) };
                part.groups.push((g.id, Some(g)));
            }
            k::MEMBER | k::CHILD => {
                let Some((_, Some(g))) = part.groups.last_mut() else { return Err(unexpected(index, "GROUP before its members", item.kind)) };
                if item.kind == k::MEMBER {
                    g.objects.push(item.a);
                } else {
                    g.children.push(GroupId(item.a));
                }
            }
            k::GROUP_REMOVED if *opened != k::STATE => part.groups.push((GroupId(item.a), None)),
            k::UNDO | k::REDO if !(*opened == k::REDO && item.kind == k::UNDO) => {
                parts.push((item.kind, Part { next_group: item.a, exported: item.b != 0, ..Part::default() }));
            }
            kind => return Err(unexpected(index, "an item of the layout in its place", kind)),
        }
    }
    let mut parts = parts.into_iter();
    let Some((_, top)) = parts.next() else { return Err(unexpected(0, "STATE", 0)) };
    let mut objects = Vec::with_capacity(top.objects.len());
    for (position, (index, o)) in top.objects.into_iter().enumerate() {
        if index as usize != position {
            return Err(StateWireError::BadObject { index: position + 1, object: index, count: scene.objects.len() });
        }
        objects.push(o);
    }
    if objects.len() != scene.objects.len() {
        return Err(StateWireError::Invalid(format!("{} objects, the scene has {}", objects.len(), scene.objects.len())));
    }
    let groups = top.groups.into_iter().filter_map(|(_, g)| g).collect();
    let (mut undo, mut redo) = (Vec::new(), Vec::new());
    for (kind, p) in parts {
        let patch = Patch::new(p.objects, p.groups, p.next_group, p.exported);
        if kind == k::UNDO { undo.push(patch) } else { redo.push(patch) }
    }
    State::try_from_parts(seq, objects, groups, top.next_group, top.exported, undo, redo).map_err(|e| StateWireError::Invalid(e.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};
    use tandem_journal::{Command, Pose};

    /// The gear-train scene after edits that leave groups, nesting, an absolute group, a
    /// removed group in the history, and steps to undo and to redo.
    fn edited() -> (Scene, State) {
        let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
        let n = |i: usize| scene.objects[i].name.clone();
        let pose = Pose { translation: DVec3::new(0.1, -0.2, 0.3), rotation: DQuat::from_rotation_z(0.7) };
        let mut state = State::new(&scene);
        for c in [
            Command::CreateGroup { objects: vec![n(0), n(1)] },
            Command::CreateGroup { objects: vec![n(2)] },
            Command::Nest { parent: GroupId(1), child: GroupId(2) },
            Command::ToggleMode { group: GroupId(2) },
            Command::CreateGroup { objects: vec![n(3)] },
            Command::SetGroupPose { group: GroupId(3), pose },
            Command::DeleteGroup { group: GroupId(3) },
            Command::SetObjectPose { object: n(4), pose },
            Command::Undo,
            Command::Undo,
        ] {
            state = state.try_command(&c).expect("accepted").1;
        }
        (scene, state)
    }

    #[test]
    fn a_state_with_its_history_crosses_exactly_and_keeps_its_hash() {
        let (scene, state) = edited();
        assert_eq!(state.undo_redo_depth(), (6, 2));
        let mut items = Vec::new();
        encode(&state, &mut items);
        let back = try_decode(&scene, state.seq, &items).expect("decodes");
        assert_eq!(back, state);
        assert_eq!(back.hash_hex(), state.hash_hex());
        // and the replica goes on as the original does
        let redo = |s: &State| s.try_command(&Command::Redo).expect("redo").1;
        assert_eq!(redo(&back).hash_hex(), redo(&state).hash_hex());
    }

    #[test]
    fn a_payload_out_of_layout_is_an_error_not_a_state() {
        let (scene, state) = edited();
        let mut items = Vec::new();
        encode(&state, &mut items);
        assert!(matches!(try_decode(&scene, state.seq, &[]), Err(StateWireError::Unexpected { index: 0, .. })));
        // cut before the last object: too few objects
        assert!(try_decode(&scene, state.seq, &items[..scene.objects.len()]).is_err());
        let mut swapped = items.clone();
        swapped.swap(1, 2);
        assert!(matches!(try_decode(&scene, state.seq, &swapped), Err(StateWireError::BadObject { .. })));
        let group = items.iter().position(|i| i.kind == k::GROUP).expect("a group");
        let mut moded = items.clone();
        moded[group].c = 7;
        assert_eq!(try_decode(&scene, state.seq, &moded), Err(StateWireError::BadMode { index: group, mode: 7 }));
        let mut orphan = items.clone();
        orphan[1].b = 99;
        assert!(matches!(try_decode(&scene, state.seq, &orphan), Err(StateWireError::Invalid(_))));
        let mut unknown = items;
        unknown.push(StateItem { kind: 42, ..StateItem::default() });
        assert!(matches!(try_decode(&scene, state.seq, &unknown), Err(StateWireError::Unexpected { kind: 42, .. })));
    }
}
