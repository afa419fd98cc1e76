//! Selection and visibility rules (docs/interaction.md explains them for people). The hulls
//! are `tandem-hull`'s group hulls ([`crate::hulls`]) and the queries its `query` module's.
//!
//! - **Trigger ray → objects**: the nearest object whose exact geometry the aim ray hits.
//!   Hulls do not block it, so a grouped object is selected through its hull.
//! - **Grip ray → hulls**: the ray passes through hulls. Of the *visible* hulls it meets, the
//!   deepest (most nested) wins; among equally deep ones, the one it enters first (an origin
//!   inside a hull enters it at distance 0); then the lower group id. A second grip press of
//!   the same hand soon after the first selects the parent of what the first selected (see
//!   [`crate::grammar::GrammarSettings::reselect_window_ns`]).
//! - **Visibility**: root hulls are always visible; a child hull is visible while its parent
//!   is visible and a tracked controller (its grip position) is inside the parent's hull, or
//!   while show-all is on (a thumbstick click toggles it). A hull held by a grip stays visible
//!   while it is held.
//! - **Empty regions**: an ungrouped object whose origin lies inside a hull is flagged (with
//!   the deepest such hull), so that it is not mistaken for a member.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use tandem_hull::query::INSIDE_TOLERANCE_M;
use tandem_hull::{contains_point, objects_inside, ray_hull, Inside, ObjectPoints};
use tandem_journal::{GroupId, State};

use crate::geometry::Ray;
use crate::hulls::FrameHulls;

/// The hull the grip ray selects among `visible` (ascending ids), with its entry distance (m).
pub fn pick_hull(hulls: &FrameHulls, visible: &[GroupId], state: &State, ray: &Ray) -> Option<(GroupId, f64)> {
    let mut best: Option<(usize, f64, GroupId)> = None;
    for &g in visible {
        let Some(h) = hulls.get(g) else { continue };
        let Some(hit) = ray_hull(h, ray.origin, ray.direction) else { continue };
        let t0 = hit.entry_m.max(0.0);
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

/// Whether `p` lies inside (or on) a group's hull.
pub fn inside_hull(hulls: &FrameHulls, group: GroupId, p: DVec3) -> bool {
    hulls.get(group).is_some_and(|h| contains_point(h, p, INSIDE_TOLERANCE_M))
}

/// The visible hulls, ascending, for controllers at `hand_positions` (tracked hands only);
/// every hull when `show_all`.
pub fn visible_hulls(hulls: &FrameHulls, state: &State, hand_positions: &[DVec3], show_all: bool) -> Vec<GroupId> {
    if show_all {
        return state.groups().map(|g| g.id).collect();
    }
    let mut visible = Vec::new();
    let mut stack: Vec<GroupId> = state.roots();
    while let Some(g) = stack.pop() {
        visible.push(g);
        let Some(group) = state.group(g) else { continue };
        if group.children.is_empty() {
            continue;
        }
        if hand_positions.iter().any(|p| inside_hull(hulls, g, *p)) {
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

/// Every ungrouped object whose origin lies inside a hull, in scene order.
pub fn flag_ungrouped_inside(hulls: &FrameHulls, state: &State) -> Vec<FlaggedObject> {
    let mut out = Vec::new();
    if state.groups().next().is_none() {
        return out;
    }
    let origins: Vec<[DVec3; 1]> = state.objects().iter().map(|o| [o.pose.translation]).collect();
    let ungrouped: Vec<ObjectPoints<'_>> = state
        .objects()
        .iter()
        .enumerate()
        .filter(|(_, o)| o.group.is_none())
        .map(|(i, _)| ObjectPoints { object: i as u32, points: &origins[i] })
        .collect();
    if ungrouped.is_empty() {
        return out;
    }
    // the deepest hull of each object inside one
    let mut best: std::collections::BTreeMap<u32, (usize, GroupId)> = Default::default();
    for (&g, h) in &hulls.selection.hulls {
        let g = GroupId(g);
        let d = state.depth(g);
        for o in objects_inside(&h.hull, &ungrouped, Inside::AllPoints, INSIDE_TOLERANCE_M) {
            let e = best.entry(o).or_insert((d, g));
            if d > e.0 {
                *e = (d, g);
            }
        }
    }
    for (o, (_, hull)) in best {
        out.push(FlaggedObject { object: state.objects()[o as usize].name.clone(), hull });
    }
    out
}
