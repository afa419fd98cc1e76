//! Selection and visibility rules (docs/interaction.md explains them for people).
//!
//! - **Trigger ray → objects**: the nearest object whose exact geometry the aim ray hits.
//!   Hulls do not block it, so a grouped object is selected through its hull.
//! - **Grip ray → hulls**: the ray passes through hull colliders. Of the *visible* hulls it
//!   meets, the deepest (most nested) wins; among equally deep ones, the one it enters first
//!   (an origin inside a hull enters it at distance 0); then the lower group id.
//! - **Visibility**: root hulls are always visible; a child hull is visible while its parent
//!   is visible and a tracked controller (its grip position) is inside the parent's collider.
//!   A hull held by a grip stays visible while it is held.
//! - **Empty regions**: an ungrouped object whose origin lies inside a hull collider is
//!   flagged (with the deepest such hull), so that it is not mistaken for a member.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tandem_journal::{GroupId, State};

use crate::collider::Colliders;
use crate::geometry::Ray;

/// The hull the grip ray selects among `visible` (ascending ids), with its entry distance (m).
pub fn pick_hull(colliders: &Colliders, visible: &[GroupId], state: &State, ray: &Ray) -> Option<(GroupId, f64)> {
    let mut best: Option<(usize, f64, GroupId)> = None;
    for &g in visible {
        let Some(c) = colliders.get(g) else { continue };
        let Some((t0, _)) = c.ray_interval(ray) else { continue };
        let depth = state.depth(g);
        let better = match best {
            None => true,
            Some((bd, bt, bg)) => depth > bd || (depth == bd && (t0 < bt || (t0 == bt && g < bg))),
        };
        if better {
            best = Some((depth, t0, g));
        }
    }
    best.map(|(_, t, g)| (g, t))
}

/// The visible hulls, ascending, for controllers at `hand_positions` (tracked hands only).
pub fn visible_hulls(colliders: &Colliders, state: &State, hand_positions: &[DVec3]) -> Vec<GroupId> {
    let mut visible = Vec::new();
    let mut stack: Vec<GroupId> = state.roots();
    while let Some(g) = stack.pop() {
        visible.push(g);
        let Some(group) = state.group(g) else { continue };
        if group.children.is_empty() {
            continue;
        }
        let open = colliders.get(g).is_some_and(|c| hand_positions.iter().any(|p| c.contains(*p)));
        if open {
            stack.extend(group.children.iter().copied());
        }
    }
    visible.sort_unstable();
    visible
}

/// An ungrouped object that lies inside a hull (an "empty region" of it).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FlaggedObject {
    /// The object's name.
    pub object: String,
    /// The deepest hull its origin lies in.
    pub hull: GroupId,
}

/// Every ungrouped object whose origin lies inside a hull collider, in scene order.
pub fn flag_ungrouped_inside(colliders: &Colliders, state: &State) -> Vec<FlaggedObject> {
    let mut out = Vec::new();
    if state.groups().next().is_none() {
        return out;
    }
    for o in state.objects() {
        if o.group.is_some() {
            continue;
        }
        let p = o.pose.translation;
        let mut best: Option<(usize, GroupId)> = None;
        for (g, c) in colliders.groups() {
            if c.contains(p) {
                let d = state.depth(g);
                if best.is_none_or(|(bd, _)| d > bd) {
                    best = Some((d, g));
                }
            }
        }
        if let Some((_, hull)) = best {
            out.push(FlaggedObject { object: o.name.clone(), hull });
        }
    }
    out
}
