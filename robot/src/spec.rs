//! The assembly spec that export produces, as a [`PlanningProblem`]: the journal's scene (parts,
//! table, obstacles) and its final hierarchy (groups, modes, authored poses).
//!
//! Geometry becomes the planner's simple collision shapes ([`PartsFor::Planning`]): they
//! contain the part.
//!
//! Group ids become `"G<n>"` from the journal's group numbers; the robot base is the world
//! origin (the design's world frame).

use std::path::Path;

use glam::{DVec2, DVec3};
use tandem_journal::{Geometry, Journal, JournalError, Mode, Pose, Scene, State};

use crate::problem::{GroupInput, GroupMode, ObjectInput, ObstacleInput, PlanningProblem, Table};
use crate::shape::{parts_of_geometry, PartsFor, Shape, ShapePart};

/// Why a journal gives no planning problem.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// The journal cannot be read or replayed.
    #[error(transparent)]
    Journal(#[from] JournalError),
    /// The hierarchy has not been exported (nothing has been handed to the robot yet).
    #[error(
        "the journal's hierarchy has not been exported (no export event): export it in XR or \
         with an Export command before planning"
    )]
    NotExported,
    /// A mesh has no vertices.
    #[error("object {0:?}: its mesh has no vertices")]
    EmptyMesh(String),
    /// The state and the scene disagree.
    #[error("the state has {state} objects but the scene has {scene}")]
    ObjectCount {
        /// Objects in the state.
        state: usize,
        /// Objects in the scene.
        scene: usize,
    },
}

/// The planner's collision parts of a journal geometry ([`PartsFor::Planning`]).
pub fn try_parts(name: &str, g: &Geometry) -> Result<Vec<ShapePart>, SpecError> {
    parts_of_geometry(g, PartsFor::Planning).ok_or_else(|| SpecError::EmptyMesh(name.to_string()))
}

/// The planning problem of an exported hierarchy over its scene.
pub fn try_problem(scene: &Scene, state: &State) -> Result<PlanningProblem, SpecError> {
    if !state.is_exported() {
        return Err(SpecError::NotExported);
    }
    if state.objects().len() != scene.objects.len() {
        return Err(SpecError::ObjectCount {
            state: state.objects().len(),
            scene: scene.objects.len(),
        });
    }
    let mut objects = Vec::with_capacity(scene.objects.len());
    for (so, st) in scene.objects.iter().zip(state.objects()) {
        objects.push(ObjectInput {
            name: so.name.clone(),
            parts: try_parts(&so.name, &so.geometry)?,
            start_pose: so.start_pose,
            authored_pose: st.pose,
            grasp: None,
        });
    }
    let gid = |g: tandem_journal::GroupId| format!("G{}", g.0);
    // `groups()` iterates in id order (a BTreeMap): deterministic.
    let groups = state
        .groups()
        .map(|g| GroupInput {
            id: gid(g.id),
            mode: match g.mode {
                Mode::Relative => GroupMode::Relative,
                Mode::Absolute => GroupMode::Absolute,
            },
            parent: g.parent.map(gid),
            objects: g
                .objects
                .iter()
                .filter_map(|&i| scene.objects.get(i as usize).map(|o| o.name.clone()))
                .collect(),
            children: g.children.iter().copied().map(gid).collect(),
        })
        .collect();
    Ok(PlanningProblem { objects, groups, table: table_of_scene(scene), obstacles: obstacles_of_scene(scene), robot_base: Pose::IDENTITY })
}

/// The table of a journal scene, as the planner and the simulator see it (the scene's top,
/// [`Table::default`]'s thickness below it).
pub fn table_of_scene(scene: &Scene) -> Table {
    Table {
        center_m: DVec2::from_array(scene.table.center_m),
        half_extents_m: DVec2::from_array(scene.table.size_m) / 2.0,
        ..Table::default()
    }
}

/// The fixed obstacles of a journal scene (each a box), as the planner and the simulator see
/// them.
pub fn obstacles_of_scene(scene: &Scene) -> Vec<ObstacleInput> {
    scene
        .obstacles
        .iter()
        .map(|ob| ObstacleInput {
            name: ob.name.clone(),
            parts: vec![ShapePart { shape: Shape::Box { half_extents_m: DVec3::from_array(ob.half_extents_m) }, pose: Pose::IDENTITY }],
            pose: ob.pose,
        })
        .collect()
}

/// Opens a journal, replays it (checking every recorded state hash) and converts its final,
/// exported hierarchy.
pub fn try_problem_from_journal(path: &Path) -> Result<PlanningProblem, SpecError> {
    let journal = Journal::open(path)?;
    let state = journal.replay()?;
    try_problem(&journal.scene, &state)
}
