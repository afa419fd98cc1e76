//! Group hulls of a hierarchy state (through `tandem-hull`'s incremental cache) and the
//! objects that lie inside a hull they do not belong to.

use std::collections::BTreeSet;

use tandem_hull::process::StateHulls;
use tandem_hull::{contains_point, GroupPadding, HullSet};
use tandem_journal::{GroupId, Scene, State};

use crate::VizError;

pub use tandem_hull::query::INSIDE_TOLERANCE_M;

/// Hulls of the groups of a scene's states: tandem-hull's computation ([`StateHulls`]) with
/// the session's padding, for the states the hull process did not publish a set for and in
/// replay.
#[derive(Debug, Clone)]
pub struct SceneHulls {
    hulls: StateHulls,
}

impl SceneHulls {
    /// Tessellates every object of `scene` once (as tandem-hull does); hulls padded by
    /// `padding` (the session's: `tandem_hull::padding_from_metadata` of its journal or spec).
    pub fn try_new(scene: &Scene, padding: GroupPadding) -> Result<SceneHulls, VizError> {
        let hulls = StateHulls::try_new(scene, padding)?;
        Ok(SceneHulls { hulls })
    }

    /// The padding in use.
    pub fn padding(&self) -> &GroupPadding {
        self.hulls.padding()
    }

    /// The hulls of every group of `state` (unchanged groups keep their hull).
    pub fn try_update(&mut self, state: &State) -> Result<HullSet, VizError> {
        Ok(self.hulls.try_hull_set(state)?)
    }
}

/// An object lying inside a hull it does not belong to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Intruder {
    /// Index of the object in the state's objects.
    pub object: usize,
    /// The deepest such hull.
    pub hull: GroupId,
}

/// Every object whose origin lies inside the hull of a group it is not a member of (neither
/// directly nor through a subgroup), with the deepest such hull, in object order.
pub fn intruders(state: &State, hulls: &HullSet) -> Vec<Intruder> {
    let mut out = Vec::new();
    let subtrees: Vec<(GroupId, usize, BTreeSet<u32>)> = hulls
        .hulls
        .keys()
        .map(|&g| {
            let id = GroupId(g);
            (id, state.depth(id), state.subtree_objects(id).into_iter().collect())
        })
        .collect();
    for (i, o) in state.objects().iter().enumerate() {
        let p = o.pose.translation;
        let mut best: Option<(usize, GroupId)> = None;
        for (g, depth, members) in &subtrees {
            if members.contains(&(i as u32)) {
                continue;
            }
            let Some(h) = hulls.hulls.get(&g.0) else { continue };
            if contains_point(&h.hull, p, INSIDE_TOLERANCE_M) && best.is_none_or(|(d, _)| *depth > d) {
                best = Some((*depth, *g));
            }
        }
        if let Some((_, hull)) = best {
            out.push(Intruder { object: i, hull });
        }
    }
    out
}
