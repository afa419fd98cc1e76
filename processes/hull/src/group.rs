//! Group hulls: padded hulls of a group's members, nested so that a parent contains its
//! children's hulls plus one more padding step, with an incremental cache that recomputes
//! only groups whose inputs (members, children, padding) changed, and their ancestors.

use crate::error::HullError;
use crate::padded::{minkowski_of_hull, try_padded_hull, PaddingParams, SpherePolyhedron};
use crate::quickhull::{check_finite, try_convex_hull, Hull};
use glam::DVec3;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The input of one group's hull.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupHullInput {
    /// The group's id.
    pub group: u32,
    /// The member objects' geometry in the world frame (tessellated points), in metres.
    pub member_points: Vec<DVec3>,
    /// Ids of the child groups.
    pub children: Vec<u32>,
}

/// Padding of group hulls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroupPadding {
    /// Radius around member geometry, in metres.
    pub member_radius_m: f64,
    /// Extra radius around each child's hull, per nesting level, in metres.
    pub level_step_m: f64,
    /// Spatial-hash cell edge for member points; `None`: half the member radius.
    pub cell_m: Option<f64>,
    /// Directions of the sphere polyhedron.
    pub sphere_directions: usize,
}

impl Default for GroupPadding {
    fn default() -> Self {
        Self {
            member_radius_m: 0.01,
            level_step_m: 0.01,
            cell_m: None,
            sphere_directions: 32,
        }
    }
}

/// One group's hull with its fingerprint and version.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupHull {
    /// The group.
    pub group: u32,
    /// The hull, shared: an unchanged group returns the same allocation.
    pub hull: Arc<Hull>,
    /// BLAKE3 of the inputs that determine the hull (members, children's fingerprints, padding).
    pub fingerprint: [u8; 32],
    /// Starts at 1; increases by one whenever the group's hull is recomputed.
    pub version: u64,
}

/// The hulls of all groups after an update.
#[derive(Debug, Clone, PartialEq)]
pub struct HullSet {
    /// Hull per group id.
    pub hulls: BTreeMap<u32, GroupHull>,
    /// Groups recomputed by this update (ascending).
    pub recomputed: Vec<u32>,
}

/// Incremental group-hull cache.
#[derive(Debug, Default, Clone)]
pub struct HullCache {
    entries: BTreeMap<u32, GroupHull>,
    /// Per group: fingerprint of its members and padding, and the padded members' hull
    /// vertices (reused when only children changed).
    members: BTreeMap<u32, ([u8; 32], Arc<Vec<DVec3>>)>,
}

fn hash_f64(h: &mut blake3::Hasher, x: f64) {
    h.update(&x.to_bits().to_le_bytes());
}

impl HullCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The cached hull of `group`, if any.
    pub fn get(&self, group: u32) -> Option<&GroupHull> {
        self.entries.get(&group)
    }

    /// Computes the hulls of all `inputs` (a forest of groups), reusing every hull whose
    /// fingerprint is unchanged (same `Arc`, bit for bit). Groups absent from `inputs` are
    /// dropped from the cache. Fails on duplicate ids, unknown children, a child with two
    /// parents, cycles, groups without any geometry, and bad padding.
    pub fn try_update(
        &mut self,
        inputs: &[GroupHullInput],
        padding: &GroupPadding,
    ) -> Result<HullSet, HullError> {
        for (name, v) in [
            ("member radius", padding.member_radius_m),
            ("level step", padding.level_step_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(HullError::InvalidParameter(format!(
                    "{name} must be positive and finite, got {v}"
                )));
            }
        }
        let order = topological_order(inputs)?;
        let sphere = SpherePolyhedron::try_new(padding.sphere_directions)?;
        let mut fresh: BTreeMap<u32, GroupHull> = BTreeMap::new();
        let mut fresh_members = BTreeMap::new();
        let mut recomputed = Vec::new();
        for &i in &order {
            let input = &inputs[i];
            check_finite(&input.member_points)?;
            let mut children = input.children.clone();
            children.sort_unstable();
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull members v1");
            hash_f64(&mut h, padding.member_radius_m);
            hash_f64(&mut h, padding.cell_m.unwrap_or(-1.0));
            h.update(&(padding.sphere_directions as u64).to_le_bytes());
            h.update(&(input.member_points.len() as u64).to_le_bytes());
            for p in &input.member_points {
                hash_f64(&mut h, p.x);
                hash_f64(&mut h, p.y);
                hash_f64(&mut h, p.z);
            }
            let member_fingerprint = *h.finalize().as_bytes();
            let mut h = blake3::Hasher::new();
            h.update(b"tandem-hull group v1");
            h.update(&input.group.to_le_bytes());
            hash_f64(&mut h, padding.level_step_m);
            h.update(&member_fingerprint);
            h.update(&(children.len() as u64).to_le_bytes());
            for c in &children {
                let child = fresh
                    .get(c)
                    .ok_or(HullError::Internal("child hull missing in order"))?;
                h.update(&c.to_le_bytes());
                h.update(&child.fingerprint);
            }
            let fingerprint = *h.finalize().as_bytes();
            let previous = self.entries.get(&input.group);
            if let Some(prev) = previous.filter(|p| p.fingerprint == fingerprint) {
                fresh.insert(input.group, prev.clone());
                if let Some(m) = self.members.get(&input.group) {
                    fresh_members.insert(input.group, m.clone());
                }
                continue;
            }
            let child_hulls: Vec<Arc<Hull>> = children
                .iter()
                .filter_map(|c| fresh.get(c).map(|g| g.hull.clone()))
                .collect();
            let member_vertices = match self.members.get(&input.group) {
                Some((fp, v)) if *fp == member_fingerprint => v.clone(),
                _ => Arc::new(padded_members(&input.member_points, padding)?),
            };
            fresh_members.insert(input.group, (member_fingerprint, member_vertices.clone()));
            let hull = compute_group_hull(
                input.group,
                &member_vertices,
                &child_hulls,
                padding,
                &sphere,
            )?;
            let version = previous.map_or(1, |p| p.version + 1);
            fresh.insert(
                input.group,
                GroupHull {
                    group: input.group,
                    hull: Arc::new(hull),
                    fingerprint,
                    version,
                },
            );
            recomputed.push(input.group);
        }
        recomputed.sort_unstable();
        self.entries = fresh.clone();
        self.members = fresh_members;
        Ok(HullSet {
            hulls: fresh,
            recomputed,
        })
    }
}

/// Vertices of the members' padded hull (empty without members).
fn padded_members(members: &[DVec3], padding: &GroupPadding) -> Result<Vec<DVec3>, HullError> {
    if members.is_empty() {
        return Ok(Vec::new());
    }
    let params = PaddingParams {
        radius_m: padding.member_radius_m,
        cell_m: padding.cell_m,
        sphere_directions: padding.sphere_directions,
    };
    Ok(try_padded_hull(members, &params)?.hull.vertices)
}

/// The hull of one group: its padded members' hull vertices, and each child's hull padded by
/// one level step.
fn compute_group_hull(
    group: u32,
    member_vertices: &[DVec3],
    children: &[Arc<Hull>],
    padding: &GroupPadding,
    sphere: &SpherePolyhedron,
) -> Result<Hull, HullError> {
    let mut points: Vec<DVec3> = member_vertices.to_vec();
    for child in children {
        let max_abs = child
            .vertices
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs().max_element()));
        let radius = padding.level_step_m * (1.0 + 1e-9) + 8.0 * f64::EPSILON * max_abs;
        points.extend(minkowski_of_hull(child, sphere, radius));
    }
    if points.is_empty() {
        return Err(HullError::GroupTree(format!(
            "group {group} has neither members nor children"
        )));
    }
    try_convex_hull(&points)
}

/// Indices of `inputs` with children before parents; validates the forest.
fn topological_order(inputs: &[GroupHullInput]) -> Result<Vec<usize>, HullError> {
    let mut index: BTreeMap<u32, usize> = BTreeMap::new();
    for (i, g) in inputs.iter().enumerate() {
        if index.insert(g.group, i).is_some() {
            return Err(HullError::GroupTree(format!("duplicate group {}", g.group)));
        }
    }
    let mut parent: BTreeMap<u32, u32> = BTreeMap::new();
    for g in inputs {
        for &c in &g.children {
            if !index.contains_key(&c) {
                return Err(HullError::GroupTree(format!(
                    "group {} has unknown child {c}",
                    g.group
                )));
            }
            if let Some(p) = parent.insert(c, g.group) {
                return Err(HullError::GroupTree(format!(
                    "group {c} has two parents: {p} and {}",
                    g.group
                )));
            }
        }
    }
    // Depth-first post-order from the roots, in ascending id order.
    let mut order = Vec::with_capacity(inputs.len());
    let mut state = vec![0u8; inputs.len()]; // 0 new, 1 on stack, 2 done
    for (&id, &root) in &index {
        if parent.contains_key(&id) {
            continue;
        }
        let mut stack = vec![(root, 0usize)];
        state[root] = 1;
        while let Some(&mut (i, ref mut k)) = stack.last_mut() {
            let mut kids = inputs[i].children.clone();
            kids.sort_unstable();
            if *k < kids.len() {
                let c = index[&kids[*k]];
                *k += 1;
                if state[c] == 1 {
                    return Err(HullError::GroupTree(format!(
                        "cycle through group {}",
                        kids[*k - 1]
                    )));
                }
                if state[c] == 0 {
                    state[c] = 1;
                    stack.push((c, 0));
                }
            } else {
                state[i] = 2;
                order.push(i);
                stack.pop();
            }
        }
    }
    if order.len() != inputs.len() {
        // Groups not reachable from a root lie on a cycle.
        let on_cycle = inputs
            .iter()
            .enumerate()
            .find(|(i, _)| state[*i] != 2)
            .map_or(0, |(_, g)| g.group);
        return Err(HullError::GroupTree(format!(
            "cycle through group {on_cycle}"
        )));
    }
    Ok(order)
}
