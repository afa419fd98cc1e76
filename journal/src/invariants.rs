//! The invariants that hold after every event: the groups form a forest, an object is in at
//! most one group and both sides agree, no group is empty, and every pose is finite with a
//! unit quaternion.

use crate::hierarchy::State;

/// A broken invariant (a bug if it ever appears: the reducer must refuse such edits).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invariant broken: {0}")]
pub struct InvariantViolation(pub String);

/// Checks every invariant of the state.
pub fn check_invariants(state: &State) -> Result<(), InvariantViolation> {
    let bad = |s: String| Err(InvariantViolation(s));
    for (i, o) in state.objects.iter().enumerate() {
        if !o.pose.is_valid() {
            return bad(format!("{} has an invalid pose", o.name));
        }
        if let Some(g) = o.group {
            match state.groups.get(&g) {
                None => return bad(format!("{} names missing {g}", o.name)),
                Some(grp) if grp.objects.binary_search(&(i as u32)).is_err() => {
                    return bad(format!("{} says it is in {g}, which does not list it", o.name))
                }
                _ => {}
            }
        }
    }
    for (id, g) in &state.groups {
        if g.id != *id {
            return bad(format!("{id} is stored under the wrong key"));
        }
        if id.0 >= state.next_group {
            return bad(format!("{id} is not below the next id {}", state.next_group));
        }
        if g.objects.is_empty() && g.children.is_empty() {
            return bad(format!("{id} is empty"));
        }
        if !g.objects.windows(2).all(|w| w[0] < w[1]) || !g.children.windows(2).all(|w| w[0] < w[1]) {
            return bad(format!("{id}'s members are not sorted and unique"));
        }
        if !g.pose.is_valid() {
            return bad(format!("{id} has an invalid pose"));
        }
        for &o in &g.objects {
            match state.objects.get(o as usize) {
                Some(obj) if obj.group == Some(*id) => {}
                _ => return bad(format!("{id} lists object {o}, which is not in it")),
            }
        }
        for c in &g.children {
            match state.groups.get(c) {
                Some(cg) if cg.parent == Some(*id) => {}
                _ => return bad(format!("{id} lists child {c}, whose parent is not {id}")),
            }
        }
        if let Some(p) = g.parent {
            match state.groups.get(&p) {
                Some(pg) if pg.children.binary_search(id).is_ok() => {}
                _ => return bad(format!("{id}'s parent {p} does not list it")),
            }
        }
        // walking up must end at a root within as many steps as there are groups
        let mut cur = g.parent;
        let mut steps = 0;
        while let Some(p) = cur {
            steps += 1;
            if steps > state.groups.len() {
                return bad(format!("{id} is on a cycle"));
            }
            cur = state.groups.get(&p).and_then(|g| g.parent);
        }
    }
    Ok(())
}
