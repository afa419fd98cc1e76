//! The planner's input: an assembly spec as data (objects, groups, table, obstacles, robot
//! base), independent of the journal. World frame: z-up, origin at the robot base on the table
//! plane (the table top is z = 0), SI units.

use std::collections::{BTreeMap, BTreeSet};

use glam::DVec2;
use serde::{Deserialize, Serialize};

use tandem_journal::Pose;

use crate::shape::ShapePart;

/// An object to be moved from its start pose to its final pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectInput {
    /// Unique name.
    pub name: String,
    /// Collision geometry in the object frame.
    pub parts: Vec<ShapePart>,
    /// Where the physical part lies now (world frame).
    pub start_pose: Pose,
    /// Where the user put the replica (world frame).
    pub authored_pose: Pose,
    /// TCP pose in the object frame for grasping; default: from above, at the top of the
    /// object's bounding box, fingers along the object's y axis.
    #[serde(default)]
    pub grasp: Option<Pose>,
}

/// A group's relation to its parent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroupMode {
    /// The planner chooses the pose in the parent's frame.
    Relative,
    /// The authored pose in the parent's frame is kept.
    Absolute,
}

/// A constraint group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupInput {
    /// Unique id.
    pub id: String,
    /// Relative or absolute, in relation to the parent (the world for a root group).
    pub mode: GroupMode,
    /// Parent group id, `None` for a root group.
    #[serde(default)]
    pub parent: Option<String>,
    /// Names of the member objects.
    #[serde(default)]
    pub objects: Vec<String>,
    /// Ids of the child groups.
    #[serde(default)]
    pub children: Vec<String>,
}

/// The table: its top is the plane z = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Centre of the top in the world xy plane (metres).
    pub center_m: DVec2,
    /// Half extents of the top (metres).
    pub half_extents_m: DVec2,
    /// Thickness below z = 0 (metres).
    pub thickness_m: f64,
}

impl Default for Table {
    fn default() -> Self {
        Self {
            center_m: DVec2::new(0.3, 0.0),
            half_extents_m: DVec2::new(0.8, 0.9),
            thickness_m: 0.05,
        }
    }
}

/// A fixed obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObstacleInput {
    /// Name.
    pub name: String,
    /// Geometry in the obstacle frame.
    pub parts: Vec<ShapePart>,
    /// Pose in the world.
    pub pose: Pose,
}

/// Everything the planner needs: the assembly spec that export produces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanningProblem {
    /// All objects (grouped or not; ungrouped objects stay where they are).
    pub objects: Vec<ObjectInput>,
    /// The group forest.
    pub groups: Vec<GroupInput>,
    /// The table.
    #[serde(default)]
    pub table: Table,
    /// Fixed obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleInput>,
    /// The robot base frame in the world (normally the identity).
    #[serde(default)]
    pub robot_base: Pose,
}

/// Why a problem is malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// Two objects, groups or obstacles share a name.
    #[error("duplicate {kind} name {name:?}")]
    Duplicate {
        /// "object", "group" or "obstacle".
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A reference to something that does not exist.
    #[error("group {group:?} refers to unknown {kind} {name:?}")]
    Unknown {
        /// The referring group.
        group: String,
        /// "object", "group" or "parent".
        kind: &'static str,
        /// The missing name.
        name: String,
    },
    /// An object is a member of two groups.
    #[error("object {object:?} is in groups {first:?} and {second:?}")]
    ObjectInTwoGroups {
        /// The object.
        object: String,
        /// One group.
        first: String,
        /// The other group.
        second: String,
    },
    /// `parent` and `children` disagree.
    #[error("group {0:?}: parent and children lists disagree")]
    InconsistentTree(String),
    /// The group graph has a cycle.
    #[error("the group hierarchy has a cycle through {0:?}")]
    Cycle(String),
    /// A pose, dimension or extent is NaN, infinite, or not positive where it must be.
    #[error("{0} is not finite or not positive")]
    BadNumber(String),
    /// An object has no geometry.
    #[error("object {0:?} has no collision parts")]
    NoGeometry(String),
    /// Settled poses given for another number of objects.
    #[error("{poses} {what} poses for {objects} objects")]
    PoseCount {
        /// Which poses: "target" or "start".
        what: &'static str,
        /// Poses given.
        poses: usize,
        /// Objects in the problem.
        objects: usize,
    },
}

/// Where the simulator's parts come to rest, one pose per object in problem order: from their
/// authored starts (`starts`) and from the arrangement the person made (`targets`). The export
/// pipeline plans from and to these poses (tandem-sim settles, tandem-planner plans).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SettledPoses {
    /// Each object's start at rest.
    pub starts: Vec<Pose>,
    /// Each object's target at rest.
    pub targets: Vec<Pose>,
}

/// Index of a validated problem: names resolved to positions, tree in deterministic order.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemIndex {
    /// Object name to index.
    pub object_by_name: BTreeMap<String, usize>,
    /// Group id to index.
    pub group_by_id: BTreeMap<String, usize>,
    /// Parent group index per group.
    pub parent: Vec<Option<usize>>,
    /// Child group indices per group (in input order).
    pub children: Vec<Vec<usize>>,
    /// Direct member object indices per group (in input order).
    pub members: Vec<Vec<usize>>,
    /// Owning group per object (`None`: ungrouped).
    pub owner: Vec<Option<usize>>,
    /// Groups sorted parents first.
    pub topological: Vec<usize>,
}

impl ProblemIndex {
    /// All objects in the subtree of group `g` (members and descendants' members).
    pub fn subtree_objects(&self, g: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![g];
        while let Some(h) = stack.pop() {
            out.extend(&self.members[h]);
            stack.extend(self.children[h].iter().rev());
        }
        out.sort_unstable();
        out
    }

    /// Ancestors of group `g` from the root down to `g` itself.
    pub fn chain(&self, g: usize) -> Vec<usize> {
        let mut v = vec![g];
        let mut c = g;
        while let Some(p) = self.parent[c] {
            v.push(p);
            c = p;
        }
        v.reverse();
        v
    }
}

fn check_pose(what: &str, p: &Pose) -> Result<(), ProblemError> {
    if !p.is_finite() || (p.rotation.length() - 1.0).abs() > 1e-6 {
        return Err(ProblemError::BadNumber(format!("{what} pose")));
    }
    Ok(())
}

fn check_parts(what: &str, parts: &[ShapePart]) -> Result<(), ProblemError> {
    for (i, p) in parts.iter().enumerate() {
        check_pose(&format!("{what} part {i}"), &p.pose)?;
        if !p.shape.is_valid() {
            return Err(ProblemError::BadNumber(format!(
                "{what} part {i} dimension"
            )));
        }
    }
    Ok(())
}

impl PlanningProblem {
    /// Makes `poses` (one per object, in order: the simulator's settled poses) the targets the
    /// plan is made for, in place of the authored poses. The export pipeline plans to where the
    /// parts come to rest, and the simulator checks the execution against the same poses.
    pub fn try_set_targets(&mut self, poses: &[Pose]) -> Result<(), ProblemError> {
        self.try_set_poses("target", poses, |o| &mut o.authored_pose)
    }

    /// Makes `poses` (one per object, in order: where the simulator's parts came to rest from
    /// their authored starts) the start poses the plan picks the parts from. An authored start
    /// is rarely a rest: plates-and-screw's screw, authored level, lies on its head and tip 9.8°
    /// from level, and a grasp planned for the authored pose holds it 10° off.
    pub fn try_set_starts(&mut self, poses: &[Pose]) -> Result<(), ProblemError> {
        self.try_set_poses("start", poses, |o| &mut o.start_pose)
    }

    /// Both settled pose sets of `settled` ([`Self::try_set_starts`], [`Self::try_set_targets`]).
    pub fn try_set_settled(&mut self, settled: &SettledPoses) -> Result<(), ProblemError> {
        self.try_set_starts(&settled.starts)?;
        self.try_set_targets(&settled.targets)
    }

    fn try_set_poses(
        &mut self,
        what: &'static str,
        poses: &[Pose],
        field: impl Fn(&mut ObjectInput) -> &mut Pose,
    ) -> Result<(), ProblemError> {
        if poses.len() != self.objects.len() {
            return Err(ProblemError::PoseCount { what, poses: poses.len(), objects: self.objects.len() });
        }
        for (o, p) in self.objects.iter_mut().zip(poses) {
            *field(o) = *p;
        }
        Ok(())
    }

    /// Validates names, references, the tree and all numbers; returns the resolved index.
    pub fn try_index(&self) -> Result<ProblemIndex, ProblemError> {
        let mut object_by_name = BTreeMap::new();
        for (i, o) in self.objects.iter().enumerate() {
            if object_by_name.insert(o.name.clone(), i).is_some() {
                return Err(ProblemError::Duplicate {
                    kind: "object",
                    name: o.name.clone(),
                });
            }
            if o.parts.is_empty() {
                return Err(ProblemError::NoGeometry(o.name.clone()));
            }
            check_parts(&format!("object {:?}", o.name), &o.parts)?;
            check_pose(&format!("object {:?} start", o.name), &o.start_pose)?;
            check_pose(&format!("object {:?} authored", o.name), &o.authored_pose)?;
            if let Some(g) = &o.grasp {
                check_pose(&format!("object {:?} grasp", o.name), g)?;
            }
        }
        let mut names = BTreeSet::new();
        for o in &self.obstacles {
            if !names.insert(o.name.clone()) {
                return Err(ProblemError::Duplicate {
                    kind: "obstacle",
                    name: o.name.clone(),
                });
            }
            check_parts(&format!("obstacle {:?}", o.name), &o.parts)?;
            check_pose(&format!("obstacle {:?}", o.name), &o.pose)?;
        }
        check_pose("robot base", &self.robot_base)?;
        let t = &self.table;
        if !(t.center_m.is_finite()
            && t.half_extents_m.min_element() > 0.0
            && t.half_extents_m.is_finite()
            && t.thickness_m > 0.0
            && t.thickness_m.is_finite())
        {
            return Err(ProblemError::BadNumber("table".into()));
        }
        let mut group_by_id = BTreeMap::new();
        for (i, g) in self.groups.iter().enumerate() {
            if group_by_id.insert(g.id.clone(), i).is_some() {
                return Err(ProblemError::Duplicate {
                    kind: "group",
                    name: g.id.clone(),
                });
            }
        }
        let n = self.groups.len();
        let mut parent = vec![None; n];
        let mut children = vec![Vec::new(); n];
        let mut members = vec![Vec::new(); n];
        let mut owner: Vec<Option<usize>> = vec![None; self.objects.len()];
        for (gi, g) in self.groups.iter().enumerate() {
            if let Some(p) = &g.parent {
                let pi = *group_by_id.get(p).ok_or_else(|| ProblemError::Unknown {
                    group: g.id.clone(),
                    kind: "parent",
                    name: p.clone(),
                })?;
                parent[gi] = Some(pi);
            }
            for c in &g.children {
                let ci = *group_by_id.get(c).ok_or_else(|| ProblemError::Unknown {
                    group: g.id.clone(),
                    kind: "group",
                    name: c.clone(),
                })?;
                children[gi].push(ci);
            }
            for o in &g.objects {
                let oi = *object_by_name.get(o).ok_or_else(|| ProblemError::Unknown {
                    group: g.id.clone(),
                    kind: "object",
                    name: o.clone(),
                })?;
                if let Some(prev) = owner[oi] {
                    return Err(ProblemError::ObjectInTwoGroups {
                        object: o.clone(),
                        first: self.groups[prev].id.clone(),
                        second: g.id.clone(),
                    });
                }
                owner[oi] = Some(gi);
                members[gi].push(oi);
            }
        }
        for gi in 0..n {
            for &ci in &children[gi] {
                if parent[ci] != Some(gi) {
                    return Err(ProblemError::InconsistentTree(self.groups[ci].id.clone()));
                }
            }
            if let Some(p) = parent[gi] {
                if !children[p].contains(&gi) {
                    return Err(ProblemError::InconsistentTree(self.groups[gi].id.clone()));
                }
            }
        }
        // Cycle check and topological order (parents first), roots in input order.
        let mut topological = Vec::with_capacity(n);
        let mut stack: Vec<usize> = (0..n).rev().filter(|&g| parent[g].is_none()).collect();
        while let Some(g) = stack.pop() {
            topological.push(g);
            stack.extend(children[g].iter().rev());
        }
        if topological.len() != n {
            let seen: BTreeSet<usize> = topological.iter().copied().collect();
            let first = (0..n).find(|g| !seen.contains(g)).unwrap_or(0);
            return Err(ProblemError::Cycle(self.groups[first].id.clone()));
        }
        Ok(ProblemIndex {
            object_by_name,
            group_by_id,
            parent,
            children,
            members,
            owner,
            topological,
        })
    }
}
