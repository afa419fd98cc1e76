//! From a solution of the program to poses: the necessary conditions checked first, the group
//! and object poses, and gravity for nested groups.

use glam::{DQuat, DVec2, DVec3};
use tandem_journal::Pose;
use tandem_robot::plan::GroupPlacement;
use tandem_robot::problem::{GroupMode, PlanningProblem, ProblemIndex};

use super::model::{apply_chain, derive, PlacementModel};
use super::{Placement, PlacementError, PlacementOptions};
use crate::footprint::{footprint, Footprint};
use crate::outline::{area_m2, min_width_m};

/// Quick necessary conditions with clear reasons.
pub(super) fn precheck(
    problem: &PlanningProblem,
    model: &PlacementModel,
    opts: &PlacementOptions,
) -> Result<(), PlacementError> {
    let reach_area =
        std::f64::consts::PI * (opts.reach_max_m.powi(2) - opts.base_keepout_m.powi(2));
    let need: f64 = model.moving.iter().map(|m| area_m2(&m.outline_m)).sum();
    let table = model.table_max_m - model.table_min_m;
    let table_area = table.x * table.y;
    if need > reach_area.min(table_area) {
        return Err(PlacementError::Infeasible(format!(
            "the moving objects' footprints cover {need:.3} m², more than the {:.3} m² of table within reach",
            reach_area.min(table_area)
        )));
    }
    for m in &model.moving {
        // A convex set inside the table is no wider, in its narrowest direction, than the
        // table's short side.
        let (narrow, _) = min_width_m(&m.outline_m);
        if narrow > table.min_element() {
            return Err(PlacementError::Infeasible(format!(
                "object {:?} is wider than the table",
                problem.objects[m.object].name
            )));
        }
    }
    // Members of one rigid set farther apart than the reach diameter cannot all be in reach.
    for (i, a) in model.moving.iter().enumerate() {
        for b in model.moving.iter().skip(i + 1) {
            if a.chain == b.chain && (a.authored_m - b.authored_m).length() > 2.0 * opts.reach_max_m
            {
                return Err(PlacementError::Infeasible(format!(
                    "objects {:?} and {:?} are {:.2} m apart in their group, more than the reach diameter",
                    problem.objects[a.object].name,
                    problem.objects[b.object].name,
                    (a.authored_m - b.authored_m).length()
                )));
            }
        }
    }
    Ok(())
}

/// The group and object poses of the solution `v` (see [`rest_nested_groups`]).
pub(super) fn assemble(
    problem: &PlanningProblem,
    model: &PlacementModel,
    v: Vec<f64>,
    iterations: usize,
    viol: f64,
    tilts: &[DQuat],
) -> Placement {
    // The index and derived data are rebuilt (cheap) to map variables back to poses.
    let Ok(ix) = problem.try_index() else {
        return Placement {
            groups: vec![],
            object_poses: vec![],
            iterations,
            objective: model.objective(&v),
            max_violation_m: viol,
            variables: v,
        };
    };
    let d = derive(problem, &ix);
    let object_poses: Vec<Pose> = problem
        .objects
        .iter()
        .enumerate()
        .map(|(o, obj)| {
            if ix.owner[o].is_none() {
                return obj.start_pose;
            }
            let ch = &d.chain[o];
            if ch.is_empty() {
                // No relative ancestor: the authored pose, exactly.
                return obj.authored_pose;
            }
            let a = obj.authored_pose.translation;
            let xy = apply_chain(ch, &v, a.truncate());
            let yaw: f64 = ch.iter().map(|&(k, _)| v[k + 2]).sum();
            Pose::new(
                DVec3::new(xy.x, xy.y, a.z + d.dz[o]),
                (DQuat::from_rotation_z(yaw) * obj.authored_pose.rotation).normalize(),
            )
        })
        .collect();
    let object_poses = rest_nested_groups(problem, &ix, object_poses);
    let mut world = vec![Pose::IDENTITY; problem.groups.len()];
    let mut groups = Vec::with_capacity(problem.groups.len());
    for &g in &ix.topological {
        let ch: Vec<(usize, DVec2)> = ix
            .chain(g)
            .iter()
            .rev()
            .filter_map(|&h| d.group_var[h].map(|k| (k, d.pivot[h])))
            .collect();
        let objs = ix.subtree_objects(g);
        let zb = objs
            .iter()
            .map(|&o| footprint(&problem.objects[o].parts, &object_poses[o]).z_min_m)
            .fold(f64::INFINITY, f64::min);
        let zb = if zb.is_finite() { zb } else { 0.0 };
        let xy = apply_chain(&ch, &v, d.pivot[g]);
        let yaw: f64 = ch.iter().map(|&(k, _)| v[k + 2]).sum();
        let turned = Pose::from_xyz_yaw(DVec3::new(xy.x, xy.y, zb), yaw);
        // A group turned onto a resting face carries that turn in its frame.
        let tilt = tilts.get(g).copied().unwrap_or(DQuat::IDENTITY);
        world[g] = Pose::new(turned.translation, (turned.rotation * tilt).normalize());
    }
    for g in 0..problem.groups.len() {
        let pose = match ix.parent[g] {
            Some(pg) => world[pg].inverse().mul_pose(&world[g]),
            None => world[g],
        };
        groups.push(GroupPlacement {
            group: problem.groups[g].id.clone(),
            mode: problem.groups[g].mode,
            pose,
            world_pose: world[g],
        });
    }
    Placement {
        groups,
        object_poses,
        iterations,
        objective: model.objective(&v),
        max_violation_m: viol,
        variables: v,
    }
}

/// Gravity for nested relative groups: after their planar placement, each nested relative group
/// (parents first) is moved vertically so that it rests on what is under it, so it neither
/// floats above nor sinks into its support. Its support is the table (z = 0) and every object
/// outside its subtree whose circle overlaps one of its members' circles and whose centre lies
/// lower than that member's; the group moves by the smallest gap between a member's bottom and
/// a support's top (negative: it is lifted out of an interpenetration). Root relative groups
/// already rest on the table, absolute groups keep their authored pose in relation to their
/// parent (and move with it).
fn rest_nested_groups(
    problem: &PlanningProblem,
    ix: &ProblemIndex,
    mut poses: Vec<Pose>,
) -> Vec<Pose> {
    for &g in &ix.topological {
        if ix.parent[g].is_none() || problem.groups[g].mode != GroupMode::Relative {
            continue;
        }
        let subtree = ix.subtree_objects(g);
        if subtree.is_empty() {
            continue;
        }
        let fp: Vec<Footprint> = problem
            .objects
            .iter()
            .zip(&poses)
            .map(|(o, p)| footprint(&o.parts, p))
            .collect();
        let mut gap = f64::INFINITY;
        for &m in &subtree {
            let fm = &fp[m];
            let mid_m = (fm.z_min_m + fm.z_max_m) / 2.0;
            gap = gap.min(fm.z_min_m);
            for (s, fs) in fp.iter().enumerate() {
                if subtree.contains(&s) {
                    continue;
                }
                let overlap =
                    (fm.center_m - fs.center_m).length() < fm.radius_m + fs.radius_m - 1e-3;
                if overlap && (fs.z_min_m + fs.z_max_m) / 2.0 < mid_m {
                    gap = gap.min(fm.z_min_m - fs.z_max_m);
                }
            }
        }
        if gap.is_finite() && gap.abs() > 1e-12 {
            for &o in &subtree {
                poses[o].translation.z -= gap;
            }
        }
    }
    poses
}
