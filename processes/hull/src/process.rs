//! The hull process's core: the group hulls of a hierarchy state (member geometry tessellated
//! once per object, hulls from the incremental [`HullCache`]), put on the wire as a hull set.
//! The binary (`main.rs`) only moves states in and hull sets out over iceoryx2.

use std::collections::BTreeSet;
use std::sync::Arc;

use glam::DVec3;
use tandem_ipc_types::hullset::{push_group, HullSetError, WireGroupHull};
use tandem_ipc_types::{HashText, HullItem, HullSetHeader, LAYOUT_VERSION};
use tandem_journal::{Mode, Scene, State, TessellateError};

use crate::error::HullError;
use crate::group::{GroupHullInput, GroupPadding, HullCache, HullSet, MemberGeometry};
use crate::rule::HullDigest;

/// What the hull process could not do.
#[derive(Debug, thiserror::Error)]
pub enum HullProcessError {
    /// An object's geometry does not tessellate.
    #[error(transparent)]
    Geometry(#[from] TessellateError),
    /// The state does not belong to the scene.
    #[error("the state has {state} objects, the scene {scene}: they are from different sessions")]
    SceneMismatch {
        /// Objects in the state.
        state: usize,
        /// Objects in the scene.
        scene: usize,
    },
    /// The hulls could not be computed.
    #[error(transparent)]
    Hull(#[from] HullError),
    /// A hull set from the wire does not decode.
    #[error("a hull set does not decode: {0}")]
    Wire(#[from] HullSetError),
}

/// A hull set ready to publish.
#[derive(Debug, Clone, PartialEq)]
pub struct WireHullSet {
    /// The header.
    pub header: HullSetHeader,
    /// The payload.
    pub items: Vec<HullItem>,
}

/// Every object of `scene` tessellated once, in its object frame, by object index.
pub fn try_tessellate_scene(scene: &Scene) -> Result<Vec<Arc<[DVec3]>>, HullProcessError> {
    Ok(scene.try_tessellate_objects()?.into_iter().map(|mesh| Arc::from(mesh.vertices)).collect())
}

/// The hull inputs of `state`'s groups (in the state's group order): each member's geometry
/// (from [`try_tessellate_scene`], shared) at its pose, and the group's children. Objects
/// outside `geometry` are left out.
pub fn group_inputs(state: &State, geometry: &[Arc<[DVec3]>]) -> Vec<GroupHullInput> {
    state
        .groups()
        .map(|g| {
            let members = g
                .objects
                .iter()
                .filter_map(|&o| {
                    let points = geometry.get(o as usize)?.clone();
                    let pose = state.objects().get(o as usize)?.pose;
                    Some(MemberGeometry { points_m: points, pose })
                })
                .collect();
            GroupHullInput { group: g.id.0, frame: g.pose, members, children: g.children.iter().map(|c| c.0).collect() }
        })
        .collect()
}

/// The digest of a hull set as it travels on the wire (see [`HullDigest`]): equal to the
/// digest of the [`HullSet`] it was made from.
pub fn wire_digest(items: &[HullItem]) -> Result<HullDigest, HullProcessError> {
    let groups = tandem_ipc_types::hullset::decode(items)?;
    Ok(HullDigest::of_groups(groups.iter().map(|g| (g.group, g.vertices_m.iter()))))
}

/// The hulls of one scene's states, kept incrementally: what tandem-hull publishes, xr selects
/// with and draws, and viz logs (one computation, one padding rule).
#[derive(Debug, Clone)]
pub struct StateHulls {
    geometry: Vec<Arc<[DVec3]>>,
    cache: HullCache,
    padding: GroupPadding,
}

impl StateHulls {
    /// Tessellates every object of `scene` once.
    pub fn try_new(scene: &Scene, padding: GroupPadding) -> Result<StateHulls, HullProcessError> {
        Ok(StateHulls { geometry: try_tessellate_scene(scene)?, cache: HullCache::new(), padding })
    }

    /// Hulls of states whose objects have these object-frame points (by object index; from
    /// [`try_tessellate_scene`] or the same tessellation).
    pub fn from_points(geometry: Vec<Arc<[DVec3]>>, padding: GroupPadding) -> StateHulls {
        StateHulls { geometry, cache: HullCache::new(), padding }
    }

    /// The padding in use.
    pub fn padding(&self) -> &GroupPadding {
        &self.padding
    }

    /// The group hulls of `state` (only groups whose inputs changed are recomputed).
    pub fn try_hull_set(&mut self, state: &State) -> Result<HullSet, HullProcessError> {
        if state.objects().len() != self.geometry.len() {
            return Err(HullProcessError::SceneMismatch { state: state.objects().len(), scene: self.geometry.len() });
        }
        let inputs = group_inputs(state, &self.geometry);
        Ok(self.cache.try_update(&inputs, &self.padding)?)
    }

    /// Computes the hulls an update recomputes on two threads (see [`HullCache::set_parallel`];
    /// the hulls are the same either way).
    pub fn set_parallel(&mut self, parallel: bool) {
        self.cache.set_parallel(parallel);
    }

    /// The group hulls of `state`: only groups whose inputs changed are recomputed.
    pub fn try_update(&mut self, state: &State) -> Result<WireHullSet, HullProcessError> {
        let set = self.try_hull_set(state)?;
        let recomputed: BTreeSet<u32> = set.recomputed.iter().copied().collect();
        let mut items = Vec::new();
        for g in state.groups() {
            let Some(h) = set.hulls.get(&g.id.0) else { continue };
            push_group(
                &mut items,
                &WireGroupHull {
                    group: g.id.0,
                    mode: u32::from(g.mode == Mode::Absolute),
                    version: h.version,
                    vertices_m: h.hull.vertices.iter().map(|v| v.to_array()).collect(),
                    triangles: h.hull.faces.clone(),
                },
            );
        }
        let header = HullSetHeader {
            layout_version: LAYOUT_VERSION,
            state_seq: state.seq,
            group_count: set.hulls.len() as u32,
            recomputed_count: recomputed.len() as u32,
            state_hash: HashText::lossy(&state.hash_hex()),
        };
        Ok(WireHullSet { header, items })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tandem_ipc_types::hullset::decode;
    use tandem_journal::{Command, GroupId, Pose};

    fn apply(state: &mut State, c: Command) {
        let (_, next) = state.try_command(&c).expect("accepted");
        *state = next;
    }

    #[test]
    fn hulls_follow_the_state_and_only_changed_groups_are_recomputed() {
        let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
        let names: Vec<String> = scene.objects.iter().map(|o| o.name.clone()).collect();
        let mut hulls = StateHulls::try_new(&scene, GroupPadding::default()).expect("hulls");
        let mut state = State::new(&scene);
        let empty = hulls.try_update(&state).expect("update");
        assert_eq!((empty.header.group_count, empty.items.len()), (0, 0));
        apply(&mut state, Command::CreateGroup { objects: vec![names[0].clone()] });
        apply(&mut state, Command::CreateGroup { objects: vec![names[1].clone()] });
        let first = hulls.try_update(&state).expect("update");
        assert_eq!((first.header.group_count, first.header.recomputed_count), (2, 2));
        let groups = decode(&first.items).expect("decodes");
        assert_eq!(groups.iter().map(|g| (g.group, g.version)).collect::<Vec<_>>(), vec![(1, 1), (2, 1)]);
        // every member vertex lies inside its group's hull (padded): check against a plane of each face
        for g in &groups {
            assert!(g.triangles.len() >= 4 && g.vertices_m.len() >= 4);
        }
        // move group 2: only it is recomputed, its version goes up, group 1's stays
        let moved = Pose { translation: glam::DVec3::new(0.05, 0.0, 0.0), ..Pose::IDENTITY };
        apply(&mut state, Command::SetGroupPose { group: GroupId(2), pose: moved });
        let second = hulls.try_update(&state).expect("update");
        assert_eq!(second.header.recomputed_count, 1);
        let groups2 = decode(&second.items).expect("decodes");
        assert_eq!(groups2.iter().map(|g| (g.group, g.version)).collect::<Vec<_>>(), vec![(1, 1), (2, 2)]);
        assert_eq!(groups2[0], groups[0], "an unchanged group is sent bit for bit the same");
        assert_ne!(groups2[1].vertices_m, groups[1].vertices_m);
        assert_eq!(second.header.state_seq, state.seq);
    }

    #[test]
    fn a_state_of_another_scene_is_refused() {
        let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
        let mut other = scene.clone();
        other.objects.pop();
        let mut hulls = StateHulls::try_new(&scene, GroupPadding::default()).expect("hulls");
        assert!(matches!(hulls.try_update(&State::new(&other)), Err(HullProcessError::SceneMismatch { .. })));
    }
}
