//! The whole pipeline: placement → precedence → order → IK → paths → timed plan.
//!
//! Grasps: the four default top grasps first ([`default_grasp`] turned about the tool axis);
//! a part for which none works at both its start and its final pose (a shaft or screw lying on
//! its side that must stand up) gets the grasps across it of [`grasp_candidates`] (side and 45°
//! tilted grasps, held near one end), picked from above and turned over in the hand; the same
//! set is the fallback where the scene blocks every default grasp at planning time.
//!
//! Precedence: supports before what rests on them; parts another reaches into at its final
//! pose first ("insertion": the plate before the screw, the gear before the shaft); children
//! before parents, except where the gripper's clearance demands an ancestor's part before a
//! descendant's (every release of a gear would hit a standing shaft): the two groups then
//! share a visit and their parts interleave, the dropped edge is reported; "gripper_clearance"
//! edges inside a visit where they keep the order acyclic. Fingers keep the small
//! finger-to-table margin against the parts a handled part is set on or into.

#![allow(clippy::needless_range_loop, clippy::type_complexity)] // index loops over parallel arrays read more clearly here

use std::time::Instant;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};
use tandem_journal::fault::Fault;

use crate::collision::{Body, Carried, Environment, RobotCollision};
use crate::motion::{edge_free, path_length_rad, try_rrt_connect, MotionError, RrtOptions};
use crate::order::{try_order_within_group, try_tsp_order, OrderError, PickPlace};
use crate::placement::{try_place, PlacementError, PlacementOptions};
use crate::footprint::{footprint, Footprint};
use crate::grasp::{default_grasp, grasp_candidates};
use tandem_journal::Pose;
use tandem_robot::plan::{ObjectPlacement, Plan, Precedence, Segment, SegmentKind};
use tandem_robot::problem::{PlanningProblem, ProblemError, Shape, ShapePart};
use tandem_robot::trajectory::Trajectory;
use tandem_robot::{Joints, Kinematics, RobotError, RobotModel};

/// Settings of the whole pipeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanOptions {
    /// Placement settings.
    pub placement: PlacementOptions,
    /// Path planner settings.
    pub rrt: RrtOptions,
    /// Seed of every random choice.
    pub seed: u64,
    /// Collision margin added to every robot capsule and carried part (metres).
    pub collision_margin_m: f64,
    /// Margin of the gripper fingers against the table (metres), in place of
    /// `collision_margin_m` there (clamped to it). The default grasp closes at most 1 cm below a
    /// part's top (half its height for thinner parts), and the fingertips end 3 mm above the TCP
    /// (assets/robots/ur5.toml), so with the full 1 cm margin they would always reach into the
    /// table under a part thinner than about 2 cm; 2 mm keeps a 4 mm plate graspable (fingertips
    /// 5 mm above the table) while still requiring a real gap. Against the robot, obstacles,
    /// objects and a carried part the fingers keep the full margin.
    #[serde(default = "default_finger_table_margin_m")]
    pub finger_table_margin_m: f64,
    /// Approach and retreat distance along world z above pick and place (metres).
    pub approach_m: f64,
    /// Vertical tolerance for "rests on" contact (metres).
    pub contact_tolerance_m: f64,
    /// Joints that may turn by a full revolution to reach an equivalent angle; the shoulder lift
    /// and the elbow keep their canonical (−π, π] values (a 2π turn there folds the arm through
    /// itself).
    pub wrap_joints: [bool; 6],
}

fn default_finger_table_margin_m() -> f64 {
    0.002
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            placement: PlacementOptions::default(),
            rrt: RrtOptions::default(),
            seed: 0,
            collision_margin_m: 0.01,
            finger_table_margin_m: default_finger_table_margin_m(),
            approach_m: 0.08,
            contact_tolerance_m: 0.005,
            wrap_joints: [true, false, false, true, true, true],
        }
    }
}

/// Why planning failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A test turned on the fault switch `planner-fails` (`tandem_journal::fault`).
    #[error("the fault switch TANDEM_FAULT={0} is on: planning fails on purpose")]
    FaultInjected(&'static str),
    /// Malformed input.
    #[error(transparent)]
    Problem(#[from] ProblemError),
    /// Robot description problem.
    #[error("robot: {0}")]
    Robot(String),
    /// Placement failed.
    #[error(transparent)]
    Placement(#[from] PlacementError),
    /// No order exists.
    #[error(transparent)]
    Order(#[from] OrderError),
    /// An object cannot be picked or placed.
    #[error("object {object:?}: {reason}")]
    Unreachable {
        /// The object.
        object: String,
        /// Why.
        reason: String,
    },
    /// No path for a segment.
    #[error("object {object:?}, {kind:?} segment: {source}")]
    Motion {
        /// The object.
        object: String,
        /// Which segment.
        kind: SegmentKind,
        /// The cause.
        source: MotionError,
    },
}

impl From<RobotError> for PlanError {
    fn from(e: RobotError) -> Self {
        PlanError::Robot(e.to_string())
    }
}

/// Object `a` rests on object `b` (footprints).
pub fn rests_on(a: &Footprint, b: &Footprint, tol_m: f64) -> bool {
    (a.z_min_m - b.z_max_m).abs() <= tol_m
        && a.z_min_m > b.z_min_m + tol_m
        && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
}

/// True if `to` is reachable from `from` over "a before b" edges among `n` nodes.
fn local_reaches(edges: &[(usize, usize)], n: usize, from: usize, to: usize) -> bool {
    let mut adj = vec![Vec::new(); n];
    for &(a, b) in edges {
        adj[a].push(b);
    }
    reaches(&adj, from, to)
}

fn reaches(adj: &[Vec<usize>], from: usize, to: usize) -> bool {
    let mut seen = vec![false; adj.len()];
    let mut stack = vec![from];
    while let Some(x) = stack.pop() {
        if x == to {
            return true;
        }
        if !std::mem::replace(&mut seen[x], true) {
            stack.extend(&adj[x]);
        }
    }
    false
}

fn table_body(p: &PlanningProblem) -> Body {
    let t = &p.table;
    let part = ShapePart {
        shape: Shape::Box {
            half_extents_m: DVec3::new(t.half_extents_m.x, t.half_extents_m.y, t.thickness_m / 2.0),
        },
        pose: Pose::IDENTITY,
    };
    Body::from_part(
        &part,
        &Pose::from_translation(DVec3::new(t.center_m.x, t.center_m.y, -t.thickness_m / 2.0)),
        0.0,
    )
}

/// Static environment plus each object at a pose (skipping `skip`).
fn environment(
    p: &PlanningProblem,
    poses: &[Pose],
    skip: &[usize],
    static_bodies: &[Body],
) -> Environment {
    environment_with_surfaces(p, poses, skip, static_bodies, &[])
}

/// [`environment`] where the objects in `surfaces` count as surfaces for the fingers (they keep
/// the finger-to-table margin against them, like against the table): the parts a handled
/// object is set on or into, so fingers holding a screw by its head may come as close to the
/// plate it goes into as to the table.
fn environment_with_surfaces(
    p: &PlanningProblem,
    poses: &[Pose],
    skip: &[usize],
    static_bodies: &[Body],
    surfaces: &[usize],
) -> Environment {
    let mut bodies = static_bodies.to_vec();
    let mut table = vec![table_body(p)];
    for (o, obj) in p.objects.iter().enumerate() {
        if skip.contains(&o) {
            continue;
        }
        for part in &obj.parts {
            let b = Body::from_part(part, &poses[o], 0.0);
            if surfaces.contains(&o) {
                table.push(b);
            } else {
                bodies.push(b);
            }
        }
    }
    Environment { table, bodies }
}

/// The objects that `o` at its final pose rests on or reaches into: their circles overlap, their
/// centres lie lower and their vertical extents overlap or touch within `tol_m`.
fn surfaces_of(o: usize, fin_fp: &[Footprint], tol_m: f64) -> Vec<usize> {
    let a = &fin_fp[o];
    (0..fin_fp.len())
        .filter(|&s| {
            let b = &fin_fp[s];
            s != o
                && (a.center_m - b.center_m).length() < a.radius_m + b.radius_m - 1e-3
                && b.z_min_m + b.z_max_m < a.z_min_m + a.z_max_m
                && b.z_max_m >= a.z_min_m - tol_m
                && b.z_min_m <= a.z_max_m + tol_m
        })
        .collect()
}

/// Plans `problem` for `robot`.
pub fn try_plan(
    problem: &PlanningProblem,
    robot: &RobotModel,
    opts: &PlanOptions,
) -> Result<Plan, PlanError> {
    if Fault::PlannerFails.is_set() {
        return Err(PlanError::FaultInjected(Fault::PlannerFails.name()));
    }
    let ix = problem.try_index()?;
    let kin = Kinematics::try_new(robot)?;
    let placement = try_place(problem, &opts.placement)?;
    let finals = &placement.object_poses;
    let n = problem.objects.len();
    // Objects the robot handles: grouped ones not already at their final pose (a part that lies
    // where it must end up, such as a base plate left in place, is not picked up).
    let at_final = |o: usize| {
        let (dt, dr) = problem.objects[o].start_pose.distance(&finals[o]);
        dt <= 1e-6 && dr <= 1e-6
    };
    let grouped: Vec<usize> = (0..n)
        .filter(|&o| ix.owner[o].is_some() && !at_final(o))
        .collect();
    let fin_fp: Vec<Footprint> = (0..n)
        .map(|o| footprint(&problem.objects[o].parts, &finals[o]))
        .collect();
    let name = |o: usize| problem.objects[o].name.clone();

    // Robot set-up.
    let coll = RobotCollision::new(
        robot,
        kin.clone(),
        &problem.robot_base,
        opts.collision_margin_m,
    )
    .with_finger_table_margin(robot, opts.finger_table_margin_m);
    let base_inv = problem.robot_base.inverse();
    let home = robot.home_rad;
    let lo: Joints = std::array::from_fn(|i| robot.joints[i].min_position_rad);
    let hi: Joints = std::array::from_fn(|i| robot.joints[i].max_position_rad);
    let mut static_bodies = Vec::new();
    for ob in &problem.obstacles {
        for part in &ob.parts {
            static_bodies.push(Body::from_part(part, &ob.pose, 0.0));
        }
    }
    let bare_env = Environment {
        table: vec![table_body(problem)],
        bodies: static_bodies.clone(),
    };
    let up = DVec3::new(0.0, 0.0, opts.approach_m);
    // Approach heights tried in turn (multiples of `approach_m`): a carried part must clear
    // taller neighbours before the straight descent.
    let heights = [1.0, 1.5, 2.0, 3.0];
    let ik_world = |tcp: &Pose| -> Vec<Joints> { kin.ik_tcp(&base_inv.mul_pose(tcp).to_affine()) };

    // Candidates per grouped object: (pick, place) pairs for each grasp variant.
    let home_branch = kin.branch(&home);
    let mut cands: Vec<Vec<PickPlace>> = vec![Vec::new(); n];
    let mut grasp_of: Vec<Vec<Pose>> = vec![Vec::new(); n];
    // Candidates of one object; `extended`: only the grasps across the part (see
    // `grasp_candidates`), tried where the default ones fail.
    let gen = |o: usize, extended: bool| -> Vec<(PickPlace, Pose)> {
        let obj = &problem.objects[o];
        let g0 = obj.grasp.unwrap_or_else(|| default_grasp(&obj.parts));
        // Four grasps about the tool axis: fingers along the object's y or x, either way round.
        let variants: Vec<Pose> = (0..4)
            .map(|k| {
                g0.mul_pose(&Pose::new(
                    DVec3::ZERO,
                    DQuat::from_rotation_z(k as f64 * std::f64::consts::FRAC_PI_2),
                ))
            })
            .collect();
        let mut all = Vec::new();
        for pass in usize::from(extended)..2 {
            if pass == 1 && !all.is_empty() {
                break;
            }
            let variants = if pass == 0 {
                variants.clone()
            } else {
                // None of the default grasps works at both ends: grasps across the part,
                // tilted and from the side, kept where the tool does not point up at either.
                grasp_candidates(&obj.parts)
                    .into_iter()
                    .filter(|g| {
                        let down = |p: &Pose| (p.rotation * g.rotation * DVec3::Z).z <= 0.05;
                        down(&obj.start_pose) && down(&finals[o])
                    })
                    .collect()
            };
            for g in variants {
                let pick_tcp = obj.start_pose.mul_pose(&g);
                let place_tcp = finals[o].mul_pose(&g);
                let ok = |tcp: &Pose| -> Vec<Joints> {
                    let pre = Pose::new(tcp.translation + up, tcp.rotation);
                    ik_world(tcp)
                        .into_iter()
                        .filter(|q| !coll.in_collision(q, &bare_env, None))
                        .filter(|q| {
                            ik_world(&pre).iter().any(|p| {
                                let p = nearest_masked(&kin, opts.wrap_joints, p, q);
                                !coll.in_collision(&p, &bare_env, None)
                            })
                        })
                        .collect()
                };
                let picks = ok(&pick_tcp);
                let places = ok(&place_tcp);
                for p in &picks {
                    for q in &places {
                        all.push((
                            kin.branch(p) == home_branch && kin.branch(q) == home_branch,
                            crate::order::masked_joint_distance_rad(p, q, &opts.wrap_joints),
                            PickPlace {
                                pick: *p,
                                place: *q,
                            },
                            g,
                        ));
                    }
                }
            }
        }
        // Stay in the home's IK family where that is possible: changing family between
        // objects takes the arm through a singularity (see `IkBranch`).
        if all.iter().any(|c| c.0) {
            all.retain(|c| c.0);
        }
        all.sort_by(|a, b| a.1.total_cmp(&b.1));
        all.truncate(16);
        all.into_iter().map(|(_, _, pp, g)| (pp, g)).collect()
    };
    for &o in &grouped {
        let all = gen(o, false);
        if all.is_empty() {
            return Err(PlanError::Unreachable {
                object: name(o),
                reason: "no collision-free IK solution for both its grasp at the start pose and its release at the final pose".into(),
            });
        }
        cands[o] = all.iter().map(|(pp, _)| *pp).collect();
        grasp_of[o] = all.iter().map(|(_, g)| *g).collect();
    }

    // Object `b` alone at its final pose (as a surface for the fingers if it is in `surf`).
    let only_object = |b: usize, surf: &[usize]| -> Environment {
        let bodies: Vec<Body> = problem.objects[b]
            .parts
            .iter()
            .map(|part| Body::from_part(part, &finals[b], 0.0))
            .collect();
        if surf.contains(&b) {
            Environment {
                table: bodies,
                bodies: vec![],
            }
        } else {
            Environment {
                table: vec![],
                bodies,
            }
        }
    };
    // Precedence. Visits are groups with direct members; a group and one of its descendants
    // share a visit where the gripper's clearance demands an object of the ancestor before an
    // object of the descendant (every way of releasing it would touch the other: a gear that
    // must lie on the table before a tall shaft beside or through it is stood up), so their
    // objects interleave, and the dropped child-before-parent edge is reported.
    let hard_clearance = |a: usize, b: usize| -> bool {
        let only_b = only_object(b, &surfaces_of(a, &fin_fp, opts.contact_tolerance_m));
        !cands[a].is_empty()
            && cands[a]
                .iter()
                .all(|pp| coll.in_collision(&pp.place, &only_b, None))
    };
    let mut visit_id: Vec<usize> = (0..problem.groups.len()).collect();
    let mut merged_edges = Vec::new();
    for &a in &grouped {
        for &b in &grouped {
            let (Some(ga), Some(gb)) = (ix.owner[a], ix.owner[b]) else {
                continue;
            };
            if ga == gb || !ix.chain(gb).contains(&ga) || !hard_clearance(a, b) {
                continue;
            }
            let (va, vb) = (visit_id[ga], visit_id[gb]);
            if va != vb {
                for v in visit_id.iter_mut() {
                    if *v == vb {
                        *v = va;
                    }
                }
                merged_edges.push((gb, ga));
            }
        }
    }
    let visits: Vec<Vec<usize>> = {
        let mut ids: Vec<usize> = (0..problem.groups.len())
            .filter(|&g| ix.members[g].iter().any(|o| grouped.contains(o)))
            .map(|g| visit_id[g])
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids.iter()
            .map(|&v| {
                (0..problem.groups.len())
                    .filter(|&g| {
                        visit_id[g] == v && ix.members[g].iter().any(|o| grouped.contains(o))
                    })
                    .collect()
            })
            .collect()
    };
    let visit_of = |g: usize| visits.iter().position(|v| v.contains(&g));
    let visit_members = |vi: usize| -> Vec<usize> {
        visits[vi]
            .iter()
            .flat_map(|&g| ix.members[g].iter().copied())
            .filter(|o| grouped.contains(o))
            .collect()
    };
    let mut obj_edges: Vec<(usize, usize, &'static str)> = Vec::new();
    for &a in &grouped {
        for &b in &grouped {
            if a != b && rests_on(&fin_fp[a], &fin_fp[b], opts.contact_tolerance_m) {
                obj_edges.push((b, a, "support"));
            }
        }
    }
    let nvis = visits.len();
    let mut adj = vec![Vec::new(); nvis];
    let mut group_edges = Vec::new();
    for &(b, a, _) in &obj_edges {
        let (Some(gb), Some(ga)) = (
            ix.owner[b].and_then(visit_of),
            ix.owner[a].and_then(visit_of),
        ) else {
            continue;
        };
        if gb != ga && !adj[gb].contains(&ga) {
            adj[gb].push(ga);
            group_edges.push((gb, ga));
        }
    }
    let mut dropped: Vec<Precedence> = merged_edges
        .iter()
        .map(|&(c, p)| Precedence {
            before: problem.groups[c].id.clone(),
            after: problem.groups[p].id.clone(),
            reason: "child_before_parent".into(),
        })
        .collect();
    for (vi, &g) in visits
        .iter()
        .enumerate()
        .flat_map(|(vi, gs)| gs.iter().map(move |g| (vi, g)))
    {
        let mut anc = ix.parent[g];
        while let Some(h) = anc {
            if let Some(vh) = visit_of(h).filter(|&vh| vh != vi) {
                if reaches(&adj, vh, vi) {
                    dropped.push(Precedence {
                        before: problem.groups[g].id.clone(),
                        after: problem.groups[h].id.clone(),
                        reason: "child_before_parent".into(),
                    });
                } else if !adj[vi].contains(&vh) {
                    adj[vi].push(vh);
                    group_edges.push((vi, vh));
                }
            }
            anc = ix.parent[h];
        }
    }

    // Group order over centroids of final positions, from the home TCP.
    let centroids: Vec<DVec3> = (0..visits.len())
        .map(|vi| {
            let mem = visit_members(vi);
            mem.iter().map(|&o| finals[o].translation).sum::<DVec3>() / mem.len().max(1) as f64
        })
        .collect();
    let home_tcp = coll.tcp_world(&home).translation;
    let tour = try_tsp_order(home_tcp, &centroids, &group_edges)?;

    // Object order per group.
    let mut order: Vec<(usize, usize)> = Vec::new(); // (object, candidate)
    let mut obj_edges_clearance: Vec<(usize, usize)> = Vec::new();
    let mut obj_edges_insertion: Vec<(usize, usize)> = Vec::new();
    let mut cur = home;
    for &vi in &tour.order {
        let mem: &Vec<usize> = &visit_members(vi);
        let local: Vec<Vec<PickPlace>> = mem.iter().map(|&o| cands[o].clone()).collect();
        let before: Vec<(usize, usize)> = obj_edges
            .iter()
            .filter_map(|&(b, a, _)| {
                Some((
                    mem.iter().position(|&x| x == b)?,
                    mem.iter().position(|&x| x == a)?,
                ))
            })
            .collect();
        let mut before = before;
        // Insertion precedence: a part that another reaches into at its final pose (a plate a
        // screw goes through, a gear a shaft goes through) goes first, where that keeps the
        // order acyclic.
        for (la, &a) in mem.iter().enumerate() {
            for s in surfaces_of(a, &fin_fp, opts.contact_tolerance_m) {
                if let Some(ls) = mem.iter().position(|&x| x == s) {
                    if !before.contains(&(ls, la)) && !local_reaches(&before, mem.len(), la, ls) {
                        before.push((ls, la));
                        obj_edges_insertion.push((s, a));
                    }
                }
            }
        }
        // Clearance precedence: where releasing member a in some of its ways makes the robot
        // touch member b at b's final pose (a short part beside a taller one: the gripper
        // cannot come down beside it), a goes first. Pairs with more blocked ways come first;
        // an edge is added only where it keeps the order acyclic.
        let mut blocking: Vec<(usize, usize, usize)> = Vec::new(); // (blocked ways, la, lb)
        for (la, &a) in mem.iter().enumerate() {
            for (lb, &b) in mem.iter().enumerate() {
                if a == b {
                    continue;
                }
                let only_b = only_object(b, &surfaces_of(a, &fin_fp, opts.contact_tolerance_m));
                let blocked = cands[a]
                    .iter()
                    .filter(|pp| coll.in_collision(&pp.place, &only_b, None))
                    .count();
                if blocked > 0 {
                    blocking.push((blocked, la, lb));
                }
            }
        }
        // Pairs where a larger share of a's ways is blocked come first (a fully blocked
        // member cannot be released at all once the other stands there).
        blocking.sort_by(|x, y| {
            let share =
                |t: &(usize, usize, usize)| t.0 as f64 / cands[mem[t.1]].len().max(1) as f64;
            share(y)
                .total_cmp(&share(x))
                .then(y.0.cmp(&x.0))
                .then(x.1.cmp(&y.1))
                .then(x.2.cmp(&y.2))
        });
        for &(_, la, lb) in &blocking {
            if !local_reaches(&before, mem.len(), lb, la) {
                before.push((la, lb));
                obj_edges_clearance.push((mem[la], mem[lb]));
            }
        }
        let seq = try_order_within_group(&cur, &local, &before, &opts.wrap_joints)?;
        for (k, &li) in seq.order.iter().enumerate() {
            order.push((mem[li], seq.choice[k]));
        }
        if let Some(&(o, c)) = order.last() {
            cur = cands[o][c].place;
        }
    }

    // Motion. Each transit starts at the previous release (or home), retreats straight up,
    // plans in free space to above the grasp and approaches straight down; each transfer
    // retreats from the grasp, plans carrying the object, and approaches the release.
    let mut poses: Vec<Pose> = problem.objects.iter().map(|o| o.start_pose).collect();
    let mut segments = Vec::new();
    let mut q = home;
    let mut retreat: Option<Joints> = None;
    let ro = &opts.rrt;
    let mut seg_index = 0u64;
    let vmax = robot.max_velocity_rad_per_s();
    let amax = robot.max_acceleration_rad_per_s2();
    let seed_of = |k: u64| opts.seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    for (step, &(o, c0)) in order.iter().enumerate() {
        let obj = &problem.objects[o];
        let from = retreat.unwrap_or(q);
        if let (Some(r), Some(&(prev, _))) = (retreat, order.get(step.wrapping_sub(1))) {
            let env_prev = environment_with_surfaces(
                problem,
                &poses,
                &[prev],
                &static_bodies,
                &surfaces_of(prev, &fin_fp, opts.contact_tolerance_m),
            );
            if !edge_free(&q, &r, ro.check_resolution_rad, &|x: &Joints| {
                !coll.in_collision(x, &env_prev, None)
            }) {
                return Err(PlanError::Unreachable {
                    object: name(prev),
                    reason: "the retreat from the release collides".into(),
                });
            }
        }
        let env = environment(problem, &poses, &[], &static_bodies);
        let env_wo = environment(problem, &poses, &[o], &static_bodies);
        let env_place = environment_with_surfaces(
            problem,
            &poses,
            &[o],
            &static_bodies,
            &surfaces_of(o, &fin_fp, opts.contact_tolerance_m),
        );
        let free_place = |x: &Joints| !coll.in_collision(x, &env_place, None);
        let free = |x: &Joints| !coll.in_collision(x, &env, None);
        let free_wo = |x: &Joints| !coll.in_collision(x, &env_wo, None);
        // The ordered candidate first, then the others: the first whose approaches and
        // retreats are free in the current scene.
        let try_grasp = |pp: PickPlace, g: Pose| {
            let pick = nearest_masked(&kin, opts.wrap_joints, &pp.pick, &from);
            let carried = Carried {
                parts: obj.parts.clone(),
                tcp_to_object: g.inverse(),
            };
            // Above the grasp the robot is free with the gripper empty (transit) and holding the
            // part (transfer).
            let free_pre_pick =
                |x: &Joints| free(x) && !coll.in_collision(x, &env_wo, Some(&carried));
            let pre_pick = heights.iter().find_map(|&h| {
                pre_config(
                    &kin,
                    &ik_world,
                    &obj.start_pose.mul_pose(&g),
                    up * h,
                    &pick,
                    &free_pre_pick,
                    opts.wrap_joints,
                )
                .filter(|pre| edge_free(pre, &pick, ro.check_resolution_rad, &free_wo))
            })?;
            let place = nearest_masked(&kin, opts.wrap_joints, &pp.place, &pre_pick);
            let free_c = |x: &Joints| !coll.in_collision(x, &env_wo, Some(&carried));
            let pre_place = heights.iter().find_map(|&h| {
                pre_config(
                    &kin,
                    &ik_world,
                    &finals[o].mul_pose(&g),
                    up * h,
                    &place,
                    &free_c,
                    opts.wrap_joints,
                )
                .filter(|pre| edge_free(pre, &place, ro.check_resolution_rad, &free_place))
            })?;
            Some((pick, pre_pick, place, pre_place, carried))
        };
        let tries = std::iter::once(c0).chain((0..cands[o].len()).filter(|&c| c != c0));
        let mut chosen = tries
            .into_iter()
            .find_map(|c| try_grasp(cands[o][c], grasp_of[o][c]));
        if chosen.is_none() {
            // Where the scene now blocks every default grasp, grasps across the part.
            chosen = gen(o, true)
                .into_iter()
                .find_map(|(pp, g)| try_grasp(pp, g));
        }
        let (pick, pre_pick, place, pre_place, carried) =
            chosen.ok_or_else(|| PlanError::Unreachable {
                object: name(o),
                reason:
                    "no grasp has collision-free approaches above both the grasp and the release"
                        .into(),
            })?;
        let t0 = Instant::now();
        seg_index += 1;
        let (rrt, iters) =
            try_rrt_connect(&from, &pre_pick, &lo, &hi, &free, ro, seed_of(seg_index)).map_err(
                |source| PlanError::Motion {
                    object: name(o),
                    kind: SegmentKind::Transit,
                    source,
                },
            )?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut path = Vec::new();
        if retreat.is_some() {
            path.push(q);
        }
        let fs0 = path.len();
        path.extend(rrt);
        let fs1 = path.len() - 1;
        path.push(pick);
        segments.push(make_segment(
            name(o),
            SegmentKind::Transit,
            ms,
            iters,
            path,
            (fs0, fs1),
            &vmax,
            &amax,
        ));

        if !edge_free(&pick, &pre_pick, ro.check_resolution_rad, &free_wo) {
            return Err(PlanError::Unreachable {
                object: name(o),
                reason: "the retreat from the grasp collides".into(),
            });
        }
        let free = |x: &Joints| !coll.in_collision(x, &env_wo, Some(&carried));
        let t0 = Instant::now();
        seg_index += 1;
        let (rrt, iters) = try_rrt_connect(
            &pre_pick,
            &pre_place,
            &lo,
            &hi,
            &free,
            ro,
            seed_of(seg_index),
        )
        .map_err(|source| PlanError::Motion {
            object: name(o),
            kind: SegmentKind::Transfer,
            source,
        })?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut path = vec![pick];
        path.extend(rrt);
        let fs1 = path.len() - 1;
        path.push(place);
        segments.push(make_segment(
            name(o),
            SegmentKind::Transfer,
            ms,
            iters,
            path,
            (1, fs1),
            &vmax,
            &amax,
        ));
        poses[o] = finals[o];
        q = place;
        retreat = Some(pre_place);
    }
    if let (Some(&(o, _)), Some(r)) = (order.last(), retreat) {
        let env_last = environment_with_surfaces(
            problem,
            &poses,
            &[o],
            &static_bodies,
            &surfaces_of(o, &fin_fp, opts.contact_tolerance_m),
        );
        if !edge_free(&q, &r, ro.check_resolution_rad, &|x: &Joints| {
            !coll.in_collision(x, &env_last, None)
        }) {
            return Err(PlanError::Unreachable {
                object: name(o),
                reason: "the retreat from the release collides".into(),
            });
        }
        let env = environment(problem, &poses, &[], &static_bodies);
        let free = |x: &Joints| !coll.in_collision(x, &env, None);
        let t0 = Instant::now();
        seg_index += 1;
        let (rrt, iters) = try_rrt_connect(&r, &home, &lo, &hi, &free, ro, seed_of(seg_index))
            .map_err(|source| PlanError::Motion {
                object: name(o),
                kind: SegmentKind::Return,
                source,
            })?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let mut path = vec![q];
        path.extend(rrt);
        let fs1 = path.len() - 1;
        segments.push(make_segment(
            name(o),
            SegmentKind::Return,
            ms,
            iters,
            path,
            (1, fs1),
            &vmax,
            &amax,
        ));
    }
    let total_joint_travel_rad = segments.iter().map(|s| s.path_length_rad).sum();
    let total_duration_secs = segments.iter().map(|s| s.trajectory.duration_secs()).sum();
    let total_planning_ms = segments.iter().map(|s| s.planning_ms).sum();
    let mut precedence: Vec<Precedence> = obj_edges
        .iter()
        .map(|&(b, a, r)| Precedence {
            before: name(b),
            after: name(a),
            reason: r.into(),
        })
        .collect();
    for &(b, a) in &obj_edges_insertion {
        precedence.push(Precedence {
            before: name(b),
            after: name(a),
            reason: "insertion".into(),
        });
    }
    for &(b, a) in &obj_edges_clearance {
        precedence.push(Precedence {
            before: name(b),
            after: name(a),
            reason: "gripper_clearance".into(),
        });
    }
    for &(gb, ga) in &group_edges {
        for b in visit_members(gb) {
            for a in visit_members(ga) {
                precedence.push(Precedence {
                    before: name(b),
                    after: name(a),
                    reason: "group".into(),
                });
            }
        }
    }
    let order_names: Vec<String> = order.iter().map(|&(o, _)| name(o)).collect();
    Ok(Plan {
        placements: placement.groups.clone(),
        object_poses: (0..n)
            .map(|o| ObjectPlacement {
                object: name(o),
                pose: finals[o],
            })
            .collect(),
        placement_iterations: placement.iterations,
        placement_objective: placement.objective,
        max_violation_m: placement.max_violation_m,
        group_order: tour
            .order
            .iter()
            .map(|&vi| {
                visits[vi]
                    .iter()
                    .map(|&g| problem.groups[g].id.as_str())
                    .collect::<Vec<_>>()
                    .join("+")
            })
            .collect(),
        order: order_names,
        precedence,
        dropped_precedence: dropped,
        segments,
        total_joint_travel_rad,
        total_duration_secs,
        total_planning_ms,
        home_rad: home,
    })
}

fn pre_config(
    kin: &Kinematics,
    ik_world: &dyn Fn(&Pose) -> Vec<Joints>,
    tcp: &Pose,
    up: DVec3,
    at: &Joints,
    free: &dyn Fn(&Joints) -> bool,
    wrap: [bool; 6],
) -> Option<Joints> {
    let pre = Pose::new(tcp.translation + up, tcp.rotation);
    let mut best: Option<(f64, Joints)> = None;
    for s in ik_world(&pre) {
        let s = nearest_masked(kin, wrap, &s, at);
        if !free(&s) {
            continue;
        }
        let d = tandem_robot::kinematics::joint_l2_rad(&s, at);
        if best.is_none_or(|(b, _)| d < b) {
            best = Some((d, s));
        }
    }
    best.map(|(_, s)| s)
}

#[allow(clippy::too_many_arguments)]
fn make_segment(
    object: String,
    kind: SegmentKind,
    planning_ms: f64,
    rrt_iterations: usize,
    path: Vec<Joints>,
    free_space: (usize, usize),
    vmax: &Joints,
    amax: &Joints,
) -> Segment {
    let trajectory = Trajectory::from_path(&path, vmax, amax);
    Segment {
        object,
        kind,
        planning_ms,
        rrt_iterations,
        path_length_rad: path_length_rad(&path),
        trajectory,
        free_space,
    }
}

/// [`Kinematics::nearest_equivalent`] restricted to the joints in `mask`.
fn nearest_masked(kin: &Kinematics, mask: [bool; 6], q: &Joints, seed: &Joints) -> Joints {
    let e = kin.nearest_equivalent(q, seed);
    std::array::from_fn(|i| if mask[i] { e[i] } else { q[i] })
}
