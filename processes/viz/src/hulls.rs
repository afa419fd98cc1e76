//! Group hulls of a hierarchy state (through `tandem-hull`'s incremental cache) and the
//! objects that lie inside a hull they do not belong to.

use std::collections::BTreeSet;
use std::sync::Arc;

use glam::DVec3;
use tandem_hull::{contains_point, GroupHullInput, GroupPadding, HullCache, HullSet};
use tandem_journal::{GroupId, Scene, State};

use crate::VizError;

/// Tolerance of the point-in-hull test for flagging, in metres.
pub const INSIDE_TOLERANCE_M: f64 = 1e-9;

/// The padding the viz uses for a scene: the scene's `hull_padding_m` for members and for each
/// nesting level (the hull library's rule: a parent contains its children's hulls plus one step).
pub fn scene_padding(scene: &Scene) -> GroupPadding {
    GroupPadding {
        member_radius_m: scene.hull_padding_m,
        level_step_m: scene.hull_padding_m,
        ..GroupPadding::default()
    }
}

/// Hulls of the groups of a scene's states, recomputed incrementally.
#[derive(Debug, Clone)]
pub struct SceneHulls {
    cache: HullCache,
    points: Vec<Arc<[DVec3]>>,
    padding: GroupPadding,
}

impl SceneHulls {
    /// Tessellates every object of `scene` once (as tandem-hull does).
    pub fn try_new(scene: &Scene) -> Result<SceneHulls, VizError> {
        let points = tandem_hull::process::try_tessellate_scene(scene).map_err(|e| match e {
            tandem_hull::process::HullProcessError::Geometry { name, reason } => VizError::Geometry { object: name, reason },
            other => VizError::Input(other.to_string()),
        })?;
        Ok(SceneHulls { cache: HullCache::new(), points, padding: scene_padding(scene) })
    }

    /// The padding in use.
    pub fn padding(&self) -> &GroupPadding {
        &self.padding
    }

    /// The hull inputs of a state: each group's members (object-frame points, world pose) and
    /// children.
    pub fn inputs(&self, state: &State) -> Vec<GroupHullInput> {
        tandem_hull::process::group_inputs(state, &self.points)
    }

    /// The hulls of every group of `state` (unchanged groups keep their hull).
    pub fn try_update(&mut self, state: &State) -> Result<HullSet, VizError> {
        let inputs = self.inputs(state);
        Ok(self.cache.try_update(&inputs, &self.padding)?)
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
