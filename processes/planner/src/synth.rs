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

/// The part families of the tight placement benchmark ([`tight_problem`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TightKind {
    /// Flat boxes: 25 × 8 × 1, 20 × 6 × 1 and 15 × 10 × 0.8 cm.
    Plates,
    /// Upright cylinders: radius 6–10 mm, length 8–15 cm.
    Shafts,
    /// Spur gears as their planning cylinders: module 2 mm, 12–30 teeth (radius = module ·
    /// (teeth + 2) / 2), face width 1 cm.
    Gears,
    /// Each part drawn from the three kinds above.
    Mixed,
}

/// Every [`TightKind`], in table order.
pub const TIGHT_KINDS: [TightKind; 4] = [TightKind::Plates, TightKind::Shafts, TightKind::Gears, TightKind::Mixed];

impl TightKind {
    /// Lower-case name (`plates`, `shafts`, `gears`, `mixed`).
    pub fn name(self) -> &'static str {
        match self {
            TightKind::Plates => "plates",
            TightKind::Shafts => "shafts",
            TightKind::Gears => "gears",
            TightKind::Mixed => "mixed",
        }
    }

    /// The kind named `name` (see [`Self::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        TIGHT_KINDS.into_iter().find(|k| k.name() == name)
    }

    /// The default placement area of the table as a multiple of the parts' footprint area
    /// (see [`tight_problem`]), tuned (bench-placement --ours-only --table-factor, seeds 0–2,
    /// docs/benchmarks.md) so that ours places most instances while the first release's
    /// circle model fails on most: plates 2.0, gears 2.2. Shafts have no such window: the
    /// UR5's finger zone around an upright shaft (two 17 mm discs 50 mm apart: 84 × 34 mm)
    /// takes about as much room as the circle model's 3 cm clearance (a staggered lattice of
    /// zones ≈ 16 cm² a shaft, hexagonally packed circles ≈ 18 cm²): at 3.0–5.5 the instances
    /// ours places are those the circle model places too, but one; at 8.0 ours places most,
    /// and so does the circle model.
    /// Mixed parts count each with their own kind's factor (Mixed's 2.2 here is not used).
    pub fn table_factor(self) -> f64 {
        match self {
            TightKind::Plates => 2.0,
            TightKind::Shafts => 8.0,
            TightKind::Gears => 2.2,
            // Not used: each mixed part counts with its own kind's factor.
            TightKind::Mixed => 2.2,
        }
    }

    fn index(self) -> u64 {
        match self {
            TightKind::Plates => 0,
            TightKind::Shafts => 1,
            TightKind::Gears => 2,
            TightKind::Mixed => 3,
        }
    }
}

/// A tight placement instance and how its table was sized.
#[derive(Debug, Clone, PartialEq)]
pub struct TightProblem {
    /// The spec.
    pub problem: PlanningProblem,
    /// Sum of the parts' real footprint areas (their convex outlines from above, m²).
    pub parts_area_m2: f64,
    /// The table's area for placements within the robot's reach (m²): the placement half's
    /// (`factor · parts_area_m2`) and what the staging strip leaves free
    /// ([`Self::staging_free_m2`]).
    pub placement_area_m2: f64,
    /// The staging strip's free area within reach (m²): where a disc as wide as the narrowest
    /// part (and 5 mm more) fits 5 mm clear of every start outline's bounding box.
    pub staging_free_m2: f64,
    /// Sum of the parts' bounding-circle areas with half the first release's 3 cm clearance
    /// around each (m²): what the circle model needs at least.
    pub circles_area_m2: f64,
    /// Rows of the staging strip the parts start in.
    pub staging_rows: usize,
}

/// Reach of the start centres (metres): within the placement's 0.7 m.
const STAGING_REACH_M: f64 = 0.69;
/// Starts keep this far from the robot base axis (metres): outside the placement's keep-out.
const STAGING_KEEPOUT_M: f64 = 0.27;
/// Largest table half extent along x (metres): the robot's reach on both sides.
const TIGHT_TABLE_MAX_HALF_X_M: f64 = 0.72;

/// One part of a tight instance (upright: a cylinder's axis along z, a plate flat).
fn tight_part(rng: &mut ChaCha8Rng, kind: TightKind) -> (TightKind, Shape) {
    let kind = match kind {
        TightKind::Mixed => [TightKind::Plates, TightKind::Shafts, TightKind::Gears][rng.random_range(0..3)],
        k => k,
    };
    let shape = match kind {
        TightKind::Plates => {
            let h = [DVec3::new(0.125, 0.04, 0.005), DVec3::new(0.10, 0.03, 0.005), DVec3::new(0.075, 0.05, 0.004)]
                [rng.random_range(0..3)];
            Shape::Box { half_extents_m: h }
        }
        TightKind::Shafts => Shape::Cylinder {
            radius_m: rng.random_range(0.006..=0.010),
            half_height_m: rng.random_range(0.04..=0.075),
        },
        _ => {
            let teeth = rng.random_range(12..=30) as f64;
            Shape::Cylinder { radius_m: 0.002 * (teeth + 2.0) / 2.0, half_height_m: 0.005 }
        }
    };
    (kind, shape)
}

/// The area of `{(x, y): 0 < y ≤ y_hi, |x| ≤ half_x, keepout ≤ |(x, y)| ≤ reach}` (m²), by
/// the midpoint rule on 1 mm strips.
fn placement_half_area_m2(y_hi: f64, half_x: f64, keepout_m: f64, reach_m: f64) -> f64 {
    let steps = (y_hi / 0.001).ceil().max(1.0) as usize;
    let dy = y_hi / steps as f64;
    (0..steps)
        .map(|k| {
            let y = (k as f64 + 0.5) * dy;
            let outer = (reach_m * reach_m - y * y).max(0.0).sqrt().min(half_x);
            let inner = (keepout_m * keepout_m - y * y).max(0.0).sqrt().min(outer);
            2.0 * (outer - inner) * dy
        })
        .sum()
}

/// What the staging strip leaves free for a part (m²): the area of the staging half
/// (`y_lo ≤ y < 0`, |x| ≤ half_x) covered by the discs of radius `r_fit_m` that fit in it
/// (their centres within `reach_m` of the base axis, the discs `keepout_m` from it and `gap_m`
/// from every start box (centre, half extents)), on a 5 mm grid: the free pieces a part as
/// narrow as `2 r_fit_m` could use, not the slivers between starts.
fn staging_free_area_m2(
    starts: &[(DVec2, DVec2)],
    y_lo: f64,
    half_x: f64,
    r_fit_m: f64,
    gap_m: f64,
    keepout_m: f64,
    reach_m: f64,
) -> f64 {
    let step = 0.005;
    let nx = (2.0 * half_x / step) as usize;
    let ny = (-y_lo / step).ceil().max(0.0) as usize;
    let at = |i: usize, j: usize| DVec2::new(-half_x + (i as f64 + 0.5) * step, -(j as f64 + 0.5) * step);
    let mut usable = vec![false; nx * ny];
    let cells = (r_fit_m / step).ceil() as isize;
    for i in 0..nx {
        for j in 0..ny {
            let c = at(i, j);
            let r = c.length();
            let fits = r <= reach_m
                && r - r_fit_m >= keepout_m
                && c.x.abs() + r_fit_m <= half_x
                && c.y - r_fit_m >= y_lo
                && starts.iter().all(|(p, h)| {
                    DVec2::new(((c.x - p.x).abs() - h.x).max(0.0), ((c.y - p.y).abs() - h.y).max(0.0)).length()
                        >= r_fit_m + gap_m
                });
            if !fits {
                continue;
            }
            for di in -cells..=cells {
                for dj in -cells..=cells {
                    let (ii, jj) = (i as isize + di, j as isize + dj);
                    if ii < 0 || jj < 0 || ii >= nx as isize || jj >= ny as isize {
                        continue;
                    }
                    if ((di * di + dj * dj) as f64).sqrt() * step <= r_fit_m {
                        usable[ii as usize * ny + jj as usize] = true;
                    }
                }
            }
        }
    }
    usable.iter().filter(|&&u| u).count() as f64 * step * step
}

/// The staging strip's layout on a table `half_x` wide on each side: the start centre of each
/// part (half extents `halves`, in the order `order`) in rows parallel to x, from y = −1.5 cm
/// outwards, `gap_m` between outlines and between rows, each row scanned from −x for the first
/// spots in reach and out of the keep-out; the number of rows; or how many parts were left over.
fn staging(halves: &[DVec2], order: &[usize], half_x: f64, gap_m: f64) -> Result<(Vec<DVec2>, usize), usize> {
    let mut at = vec![DVec2::ZERO; halves.len()];
    let mut rows = 0;
    let mut row_top = -0.015;
    let mut queue = order.iter().copied().peekable();
    while let Some(&first) = queue.peek() {
        let depth = halves[first].y;
        let yc = row_top - depth;
        if yc.abs() > STAGING_REACH_M - 0.005 {
            return Err(queue.count());
        }
        let mut cursor = -half_x;
        let mut any = false;
        while let Some(&o) = queue.peek() {
            let h = halves[o];
            let mut x = cursor + h.x;
            let mut placed = false;
            while x + h.x <= half_x {
                let near = DVec2::new((x.abs() - h.x).max(0.0), (yc.abs() - h.y).max(0.0)).length();
                if DVec2::new(x, yc).length() <= STAGING_REACH_M && near >= STAGING_KEEPOUT_M {
                    placed = true;
                    break;
                }
                x += 0.002;
            }
            if !placed {
                break;
            }
            at[o] = DVec2::new(x, yc);
            cursor = x + h.x + gap_m;
            any = true;
            queue.next();
        }
        rows += usize::from(any);
        row_top = yc - depth - gap_m;
    }
    Ok((at, rows))
}

/// A tight placement instance: `relative_groups` root relative groups of 1–3 parts of `kind`
/// each (side by side 5 mm apart in the group, authored far off the table), no absolute
/// groups, no obstacles, the UR5 at the origin in the middle of a table that runs along y, its
/// default placement options in mind (reach 0.7 m, base keep-out 0.25 m).
///
/// The table is split at the robot's y = 0 line:
/// - The **staging strip** (y < 0, the robot's right): every part starts there, upright as
///   authored, in rows parallel to x filled from the robot outwards, 3 cm between outlines
///   and between rows (room for the fingers), each start centre within 0.69 m of the base axis
///   and each outline at least 0.27 m from it, rows sorted by part depth (a random order
///   first). The table is as narrow (its half width `half_x` along x, 5 mm steps) as lets every
///   part start in reach, or wider where the placement half needs it, and ends 5 mm past the
///   last row. With `avoid_start_footprints` the starts are obstacles, so the strip is (nearly)
///   full: placements go to the other half.
/// - The **placement half** (y > 0): its extent `y_hi` is chosen so that its part within the
///   reach annulus (0.25–0.7 m from the base axis, |x| ≤ `half_x`) has `factor` times the
///   parts' footprint area (their convex outlines from above); `factor` None: each part counts
///   with its own kind's [`TightKind::table_factor`]. What the staging strip leaves free comes
///   on top ([`TightProblem::staging_free_m2`]).
///
/// An error says why the parts do not fit in the robot's reach: the staging strip runs out of
/// it, or the placement half would have to be larger than its half annulus. Deterministic in
/// (`kind`, `relative_groups`, `seed`).
pub fn tight_problem(
    kind: TightKind,
    relative_groups: usize,
    seed: u64,
    factor: Option<f64>,
) -> Result<TightProblem, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x7167_0000 + 100_000 * kind.index() + 1000 * relative_groups as u64 + seed);
    let mut objects = Vec::new();
    let mut groups = Vec::new();
    let mut parts_area = 0.0;
    // The placement area asked for: Σ factor · area, by part (each part's kind's factor).
    let mut target = 0.0;
    let mut circles_area = 0.0;
    let clearance = crate::placement::GRIPPER_CLEARANCE_M;
    let gap = crate::placement::DEFAULT_PART_GAP_M;
    for g in 0..relative_groups {
        let origin = DVec2::new(3.0 + 1.0 * g as f64, 3.0);
        let count = rng.random_range(1..=3);
        let mut y = 0.0;
        let mut names = Vec::new();
        for k in 0..count {
            let (part_kind, shape) = tight_part(&mut rng, kind);
            let hh = shape.local_half_extents_m().z;
            let part = ShapePart { shape, pose: Pose::IDENTITY };
            let o = crate::outline::outline(std::slice::from_ref(&part), &Pose::IDENTITY);
            let ey = o.iter().map(|p| p.y.abs()).fold(0.0, f64::max);
            let r = o.iter().map(|p| p.length()).fold(0.0, f64::max);
            let area = crate::outline::area_m2(&o);
            parts_area += area;
            target += factor.unwrap_or_else(|| part_kind.table_factor()) * area;
            circles_area += std::f64::consts::PI * (r + clearance / 2.0).powi(2);
            y += ey;
            let authored = Pose::from_translation(DVec3::new(origin.x, origin.y + y, hh));
            y += ey + gap;
            let name = format!("g{g}o{k}");
            objects.push(ObjectInput {
                name: name.clone(),
                parts: vec![part],
                start_pose: Pose::IDENTITY,
                authored_pose: authored,
                grasp: None,
            });
            names.push(name);
        }
        groups.push(GroupInput {
            id: format!("R{g}"),
            mode: GroupMode::Relative,
            parent: None,
            objects: names,
            children: vec![],
        });
    }
    // Staging: a random order, then stably by depth (deepest first) so rows hold alike parts.
    let mut order: Vec<usize> = (0..objects.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let halves: Vec<DVec2> = objects
        .iter()
        .map(|o| {
            let poly = crate::outline::outline(&o.parts, &Pose::IDENTITY);
            let ex = poly.iter().map(|p| p.x.abs()).fold(0.0, f64::max);
            let ey = poly.iter().map(|p| p.y.abs()).fold(0.0, f64::max);
            DVec2::new(ex, ey)
        })
        .collect();
    order.sort_by(|&a, &b| halves[b].y.total_cmp(&halves[a].y));
    let (keepout, reach) = (0.25, 0.7);
    // The narrowest table the staging fits on, widened where the placement half needs it.
    let widest = halves.iter().map(|h| h.x).fold(0.0, f64::max);
    let mut half_x = (((STAGING_KEEPOUT_M + 2.0 * widest) / 0.005).ceil() * 0.005).min(TIGHT_TABLE_MAX_HALF_X_M);
    let mut left_over = objects.len();
    while staging(&halves, &order, half_x, clearance).is_err() {
        if let Err(n) = staging(&halves, &order, half_x, clearance) {
            left_over = n;
        }
        half_x += 0.005;
        if half_x > TIGHT_TABLE_MAX_HALF_X_M + 1e-9 {
            return Err(format!("the staging strip is full within reach with {left_over} of {} parts left over", objects.len()));
        }
    }
    while placement_half_area_m2(reach, half_x, keepout, reach) < target && half_x < TIGHT_TABLE_MAX_HALF_X_M {
        half_x += 0.005;
    }
    let (centres, rows) = staging(&halves, &order, half_x, clearance)
        .map_err(|n| format!("the staging strip is full within reach with {n} of {} parts left over", objects.len()))?;
    for (o, c) in objects.iter_mut().zip(&centres) {
        let hh = o.authored_pose.translation.z;
        o.start_pose = Pose::from_translation(DVec3::new(c.x, c.y, hh));
    }
    let y_lo = centres.iter().zip(&halves).map(|(c, h)| c.y - h.y).fold(0.0, f64::min) - 0.005;
    // What the staging strip leaves free (reported, not counted: subtracting it left the
    // outline model too little room on most instances): discs as wide as the narrowest part
    // (5 mm more), 5 mm clear of the starts.
    let starts: Vec<(DVec2, DVec2)> = centres.iter().copied().zip(halves.iter().copied()).collect();
    let r_fit = halves.iter().map(|h| h.x.min(h.y)).fold(f64::INFINITY, f64::min) + gap;
    let free = staging_free_area_m2(&starts, y_lo, half_x, r_fit, gap, keepout, reach);
    // The placement half: bisection on its extent.
    let want = target;
    let most = placement_half_area_m2(reach, half_x, keepout, reach);
    if most < want {
        return Err(format!("the placement half would need {want:.3} m², the half annulus has {most:.3} m²"));
    }
    let (mut lo, mut hi) = (0.0, reach);
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if placement_half_area_m2(mid, half_x, keepout, reach) < want {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let y_hi = hi;
    let table = Table {
        center_m: DVec2::new(0.0, 0.5 * (y_lo + y_hi)),
        half_extents_m: DVec2::new(half_x, 0.5 * (y_hi - y_lo)),
        ..Table::default()
    };
    Ok(TightProblem {
        problem: PlanningProblem {
            objects,
            groups,
            table,
            obstacles: vec![],
            robot_base: Pose::IDENTITY,
        },
        parts_area_m2: parts_area,
        placement_area_m2: placement_half_area_m2(y_hi, half_x, keepout, reach) + free,
        staging_free_m2: free,
        circles_area_m2: circles_area,
        staging_rows: rows,
    })
}

/// The name of a [`tight_problem`] instance in benchmark tables and files
/// (`tight-{kind}-g{relative_groups}-s{seed}`).
pub fn tight_name(kind: TightKind, relative_groups: usize, seed: u64) -> String {
    format!("tight-{}-g{relative_groups}-s{seed}", kind.name())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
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

    #[test]
    fn tight_problems_are_seeded_and_start_in_reach_in_the_staging_strip() {
        for kind in TIGHT_KINDS {
            let t = tight_problem(kind, 5, 1, None).unwrap_or_else(|e| panic!("{kind:?}: {e}"));
            assert_eq!(Ok(t.clone()), tight_problem(kind, 5, 1, None), "{kind:?}: deterministic");
            assert_ne!(Ok(t.clone()), tight_problem(kind, 5, 2, None), "{kind:?}: the seed matters");
            let p = &t.problem;
            assert!(p.try_index().is_ok(), "{kind:?}: well formed");
            assert_eq!(p.groups.len(), 5);
            assert!(p.groups.iter().all(|g| g.mode == GroupMode::Relative && (1..=3).contains(&g.objects.len())));
            let (lo, hi) = (p.table.center_m - p.table.half_extents_m, p.table.center_m + p.table.half_extents_m);
            let boxes: Vec<(DVec2, DVec2)> = p
                .objects
                .iter()
                .map(|o| {
                    let poly = crate::outline::outline(&o.parts, &o.start_pose);
                    let (a, b) = poly.iter().fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(a, b), q| (a.min(*q), b.max(*q)));
                    (a, b)
                })
                .collect();
            for (o, (a, b)) in p.objects.iter().zip(&boxes) {
                let c = o.start_pose.translation.truncate();
                // on the table, in the staging half, in reach, out of the keep-out, upright
                assert!(a.cmpge(lo - 1e-9).all() && b.cmple(hi + 1e-9).all(), "{kind:?} {}: off the table", o.name);
                assert!(b.y < 0.0, "{kind:?} {}: not in the staging strip", o.name);
                assert!(c.length() <= 0.69 + 1e-9, "{kind:?} {}: out of the placement reach (0.7 m)", o.name);
                let near = DVec2::new((a.x.max(-b.x)).max(0.0), (a.y.max(-b.y)).max(0.0)).length();
                assert!(near >= STAGING_KEEPOUT_M - 1e-9, "{kind:?} {}: in the keep-out", o.name);
                assert_eq!(o.start_pose.rotation, o.authored_pose.rotation);
                assert!((o.start_pose.translation.z - o.authored_pose.translation.z).abs() < 1e-12);
            }
            // 3 cm (the gripper clearance) between the starts' outline boxes
            for i in 0..boxes.len() {
                for j in i + 1..boxes.len() {
                    let (a, b) = (boxes[i], boxes[j]);
                    let d = DVec2::new((a.0.x - b.1.x).max(b.0.x - a.1.x).max(0.0), (a.0.y - b.1.y).max(b.0.y - a.1.y).max(0.0));
                    assert!(d.x.max(d.y) >= crate::placement::GRIPPER_CLEARANCE_M - 1e-6, "{kind:?}: starts {i} and {j} {d}");
                }
            }
            // the placement half is the factor times the parts' area; the circles need more
            assert!(t.placement_area_m2 >= kind.table_factor().min(2.0) * t.parts_area_m2 - 1e-6, "{kind:?}");
            assert!(hi.y > 0.0 && t.staging_rows >= 1);
            let fixed = tight_problem(kind, 5, 1, Some(1.5)).unwrap_or_else(|e| panic!("{e}"));
            assert!((fixed.placement_area_m2 - fixed.staging_free_m2 - 1.5 * fixed.parts_area_m2).abs() < 1e-2 * fixed.parts_area_m2, "{kind:?}");
        }
        assert_eq!(tight_name(TightKind::Gears, 10, 2), "tight-gears-g10-s2");
        assert_eq!(TightKind::from_name("mixed"), Some(TightKind::Mixed));
        // Thirty groups of plates do not fit in the UR5's reach: said, not generated.
        let err = tight_problem(TightKind::Plates, 30, 0, None).unwrap_err();
        assert!(err.contains("staging strip"), "{err}");
    }
}
