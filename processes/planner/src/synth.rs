//! Synthetic assembly specs for tests and benchmarks (seeded, deterministic).

use glam::{DQuat, DVec2, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use tandem_journal::Pose;
use tandem_robot::problem::{
    GroupInput, GroupMode, ObjectInput, ObstacleInput, PlanningProblem, Table,
};
use tandem_robot::shape::{Shape, ShapePart};

/// Knobs of the generator.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// Number of root relative groups.
    pub relative_groups: usize,
    /// Whether to add nested hierarchies (a relative parent with an absolute and a relative child).
    pub nested: bool,
    /// Number of root absolute groups (one object each).
    pub absolute_groups: usize,
    /// Number of box obstacles.
    pub obstacles: usize,
}

struct Builder {
    rng: ChaCha8Rng,
    objects: Vec<ObjectInput>,
    groups: Vec<GroupInput>,
    taken: Vec<(DVec2, f64)>,
    /// Gap between the circles of parts lying on the table.
    gap_m: f64,
}

impl Builder {
    fn shape(&mut self) -> (Shape, f64, f64) {
        let r = self.rng.random_range(0.02..0.04);
        let hh = self.rng.random_range(0.015..0.04);
        if self.rng.random_bool(0.5) {
            (
                Shape::Cylinder {
                    radius_m: r,
                    half_height_m: hh,
                },
                r,
                hh,
            )
        } else {
            let h = DVec3::new(r * 0.7, r * 0.7, hh);
            (Shape::Box { half_extents_m: h }, h.truncate().length(), hh)
        }
    }

    /// A free spot on the table within reach, at least `gap_m` from anything taken: parts lie
    /// on the table with room for the gripper's fingers around each
    /// ([`crate::placement::GRIPPER_CLEARANCE_M`]), as a person laying out parts for a robot
    /// would leave them.
    fn free_spot(&mut self, radius: f64) -> Option<DVec2> {
        for _ in 0..2000 {
            let r = self.rng.random_range(0.3..0.68);
            let a = self.rng.random_range(-2.6..2.6f64);
            let c = DVec2::new(r * a.cos(), r * a.sin());
            if self
                .taken
                .iter()
                .all(|(p, q)| (*p - c).length() > q + radius + self.gap_m)
            {
                self.taken.push((c, radius));
                return Some(c);
            }
        }
        None
    }

    fn object(
        &mut self,
        name: String,
        shape: Shape,
        radius: f64,
        hh: f64,
        authored: Pose,
    ) -> Option<String> {
        let c = self.free_spot(radius)?;
        let yaw = self.rng.random_range(-3.1..3.1);
        self.objects.push(ObjectInput {
            name: name.clone(),
            parts: vec![ShapePart {
                shape,
                pose: Pose::IDENTITY,
            }],
            start_pose: Pose::from_xyz_yaw(DVec3::new(c.x, c.y, hh), yaw),
            authored_pose: authored,
            grasp: None,
        });
        Some(name)
    }
}

impl Builder {
    /// A plate (relative parent) carrying an absolute child (two pegs) and a relative child
    /// (one peg), authored off the table.
    fn nested_plate(&mut self) {
        let o = DVec2::new(-3.0, 3.0);
        let plate_h = DVec3::new(0.07, 0.05, 0.01);
        let plate = Shape::Box {
            half_extents_m: plate_h,
        };
        let pr = plate_h.truncate().length();
        let peg = |r: f64, hh: f64| Shape::Cylinder {
            radius_m: r,
            half_height_m: hh,
        };
        let pn = self.object(
            "plate".into(),
            plate,
            pr,
            plate_h.z,
            Pose::from_translation(DVec3::new(o.x, o.y, plate_h.z)),
        );
        let top = 2.0 * plate_h.z;
        let a1 = self.object(
            "peg_a".into(),
            peg(0.012, 0.02),
            0.012,
            0.02,
            Pose::from_translation(DVec3::new(o.x - 0.04, o.y - 0.02, top + 0.02)),
        );
        let a2 = self.object(
            "peg_b".into(),
            peg(0.012, 0.02),
            0.012,
            0.02,
            Pose::from_translation(DVec3::new(o.x - 0.04, o.y + 0.02, top + 0.02)),
        );
        let r1 = self.object(
            "peg_c".into(),
            peg(0.012, 0.02),
            0.012,
            0.02,
            Pose::from_translation(DVec3::new(o.x + 0.035, o.y, top + 0.02)),
        );
        if let (Some(pn), Some(a1), Some(a2), Some(r1)) = (pn, a1, a2, r1) {
            self.groups.push(GroupInput {
                id: "P".into(),
                mode: GroupMode::Relative,
                parent: None,
                objects: vec![pn],
                children: vec!["PA".into(), "PR".into()],
            });
            self.groups.push(GroupInput {
                id: "PA".into(),
                mode: GroupMode::Absolute,
                parent: Some("P".into()),
                objects: vec![a1, a2],
                children: vec![],
            });
            self.groups.push(GroupInput {
                id: "PR".into(),
                mode: GroupMode::Relative,
                parent: Some("P".into()),
                objects: vec![r1],
                children: vec![],
            });
        }
    }
}

/// A random, well-formed spec (deterministic in `seed`). Start and absolute poses keep the
/// gripper clearance from each other; relative groups are authored anywhere (the planner moves
/// them), their members side by side 5 mm apart or stacked.
pub fn random_problem(seed: u64, opts: &SynthOptions) -> PlanningProblem {
    let mut b = Builder {
        rng: ChaCha8Rng::seed_from_u64(seed),
        objects: vec![],
        groups: vec![],
        taken: vec![(DVec2::ZERO, 0.2)],
        gap_m: crate::placement::GRIPPER_CLEARANCE_M,
    };
    let mut obstacles = Vec::new();
    for i in 0..opts.obstacles {
        let half = DVec3::new(0.04, 0.06, 0.05);
        if let Some(c) = b.free_spot(half.truncate().length()) {
            obstacles.push(ObstacleInput {
                name: format!("obstacle{i}"),
                parts: vec![ShapePart {
                    shape: Shape::Box {
                        half_extents_m: half,
                    },
                    pose: Pose::IDENTITY,
                }],
                pose: Pose::from_translation(DVec3::new(c.x, c.y, half.z)),
            });
        }
    }
    for i in 0..opts.absolute_groups {
        let (shape, r, hh) = b.shape();
        let Some(c) = b.free_spot(r) else { continue };
        let yaw = b.rng.random_range(-3.0..3.0);
        let authored = Pose::from_xyz_yaw(DVec3::new(c.x, c.y, hh), yaw);
        if let Some(n) = b.object(format!("abs{i}"), shape, r, hh, authored) {
            b.groups.push(GroupInput {
                id: format!("A{i}"),
                mode: GroupMode::Absolute,
                parent: None,
                objects: vec![n],
                children: vec![],
            });
        }
    }
    for g in 0..opts.relative_groups {
        // Authored far off the table: the planner decides where the group goes.
        let origin = DVec2::new(3.0 + 0.5 * g as f64, 3.0);
        let mut names = Vec::new();
        let count = b.rng.random_range(1..=3);
        let stacked = count == 2 && b.rng.random_bool(0.4);
        let mut x = 0.0;
        let mut z_top = 0.0;
        for k in 0..count {
            let (shape, r, hh) = b.shape();
            let (pos, yaw) = if stacked && k == 1 {
                (DVec3::new(origin.x, origin.y, z_top + hh), 0.3)
            } else {
                x += r;
                let p = DVec3::new(origin.x + x, origin.y, hh);
                x += r + 0.005;
                z_top = 2.0 * hh;
                (p, 0.0)
            };
            if let Some(n) = b.object(
                format!("g{g}o{k}"),
                shape,
                r,
                hh,
                Pose::from_xyz_yaw(pos, yaw),
            ) {
                names.push(n);
            }
        }
        if !names.is_empty() {
            b.groups.push(GroupInput {
                id: format!("R{g}"),
                mode: GroupMode::Relative,
                parent: None,
                objects: names,
                children: vec![],
            });
        }
    }
    if opts.nested {
        b.nested_plate();
    }
    // Objects named by a failed group insertion remain ungrouped: they stay at their start.
    let _ = DQuat::IDENTITY;
    PlanningProblem {
        objects: b.objects,
        groups: b.groups,
        table: Table::default(),
        obstacles,
        robot_base: Pose::IDENTITY,
    }
}

/// Root relative-group counts of the placement benchmark of record (`bench-placement` in
/// tools/bench: ours against Drake on the same instances).
pub const PLACEMENT_BENCH_SIZES: [usize; 5] = [5, 10, 15, 20, 30];

/// One instance of the placement benchmark: `relative_groups` root relative groups (plus, on
/// even seeds, the nested plate hierarchy: two more relative groups), two absolute groups and
/// one obstacle, drawn by [`random_problem`] with seed `1000 · relative_groups + seed`. The one
/// definition of these instances, so that every tool measuring placement measures the same.
pub fn placement_bench_problem(relative_groups: usize, seed: u64) -> PlanningProblem {
    random_problem(
        1000 * relative_groups as u64 + seed,
        &SynthOptions {
            relative_groups,
            nested: seed.is_multiple_of(2),
            absolute_groups: 2,
            obstacles: 1,
        },
    )
}

/// The name of a [`placement_bench_problem`] instance in benchmark tables and files
/// (`place-g{relative_groups}-s{seed}`).
pub fn placement_bench_name(relative_groups: usize, seed: u64) -> String {
    format!("place-g{relative_groups}-s{seed}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placement_bench_problem_is_the_seeded_random_problem() {
        let p = placement_bench_problem(5, 2);
        let q = random_problem(
            5002,
            &SynthOptions {
                relative_groups: 5,
                nested: true,
                absolute_groups: 2,
                obstacles: 1,
            },
        );
        assert_eq!(p, q);
        assert_eq!(placement_bench_name(5, 2), "place-g5-s2");
        // Odd seeds have no nested plate hierarchy.
        let odd = placement_bench_problem(5, 1);
        assert!(odd.groups.iter().all(|g| g.parent.is_none()));
        assert!(p.groups.iter().any(|g| g.parent.is_some()));
    }
}
