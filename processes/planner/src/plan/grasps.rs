//! The grasp candidates of each handled object: (pick, place) configuration pairs for each
//! grasp that is reachable and collision-free at both the start and the final pose, the four
//! default top grasps first, the grasps across the part where none of them works.

use glam::{DQuat, DVec3};
use tandem_journal::Pose;
use tandem_robot::Joints;

use super::context::Context;
use super::PlanError;
use crate::grasp::{default_grasp, grasp_candidates};
use crate::motion::ConfigCheck;
use crate::order::{masked_joint_distance_rad, PickPlace};

/// Candidates kept per object.
const CANDIDATES_MAX: usize = 16;

/// Per object (indexed like the problem's objects; empty for objects not handled): the
/// candidate (pick, place) pairs and the grasp (TCP in the object frame) of each.
pub(super) struct Grasps {
    /// Candidate pick and place configurations.
    pub cands: Vec<Vec<PickPlace>>,
    /// The grasp of each candidate.
    pub grasp_of: Vec<Vec<Pose>>,
}

impl Grasps {
    /// The default candidates of every object in `grouped`; an object without one is
    /// unreachable.
    pub fn try_new(cx: &Context<'_>, grouped: &[usize]) -> Result<Self, PlanError> {
        let n = cx.problem.objects.len();
        let mut cands: Vec<Vec<PickPlace>> = vec![Vec::new(); n];
        let mut grasp_of: Vec<Vec<Pose>> = vec![Vec::new(); n];
        for &o in grouped {
            let all = candidates(cx, o, false);
            if all.is_empty() {
                // Where the start is reachable with some grasp, it is the final pose that is not.
                let obj = &cx.problem.objects[o];
                let pick_ok = (0..2).any(|pass| {
                    grasps_of_pass(cx, o, pass)
                        .iter()
                        .any(|g| !reachable(cx, &obj.start_pose.mul_pose(g)).is_empty())
                });
                let reason = if pick_ok {
                    "no collision-free IK solution within the joint limits for any grasp at its final pose"
                } else {
                    "no collision-free IK solution within the joint limits for any grasp at its start pose"
                };
                return Err(PlanError::Unreachable {
                    object: cx.name(o),
                    reason: reason.into(),
                    at_final_pose: pick_ok,
                });
            }
            cands[o] = all.iter().map(|(pp, _)| *pp).collect();
            grasp_of[o] = all.iter().map(|(_, g)| *g).collect();
        }
        Ok(Grasps { cands, grasp_of })
    }
}

/// Candidates of object `o`, nearest pick-to-place first; `extended`: only the grasps across
/// the part (see [`grasp_candidates`]), tried where the default ones fail.
pub(super) fn candidates(cx: &Context<'_>, o: usize, extended: bool) -> Vec<(PickPlace, Pose)> {
    let obj = &cx.problem.objects[o];
    let home_branch = cx.kin.branch(&cx.home);
    let mut all = Vec::new();
    for pass in usize::from(extended)..2 {
        if pass == 1 && !all.is_empty() {
            break;
        }
        for g in grasps_of_pass(cx, o, pass) {
            let picks = reachable(cx, &obj.start_pose.mul_pose(&g));
            let places = reachable(cx, &cx.finals[o].mul_pose(&g));
            for p in &picks {
                for q in &places {
                    all.push((
                        cx.kin.branch(p) == home_branch && cx.kin.branch(q) == home_branch,
                        masked_joint_distance_rad(p, q, &cx.opts.wrap_joints),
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
    // Stay in the home's IK family where that is possible: changing family between objects
    // takes the arm through a singularity (see `IkBranch`).
    if all.iter().any(|c| c.0) {
        all.retain(|c| c.0);
    }
    all.sort_by(|a, b| a.1.total_cmp(&b.1));
    all.truncate(CANDIDATES_MAX);
    all.into_iter().map(|(_, _, pp, g)| (pp, g)).collect()
}

/// The grasps of a pass: 0, the four default ones about the tool axis (fingers along the
/// object's y or x, either way round); 1, the grasps across the part, tilted and from the
/// side, kept where the tool does not point up at either end.
fn grasps_of_pass(cx: &Context<'_>, o: usize, pass: usize) -> Vec<Pose> {
    let obj = &cx.problem.objects[o];
    if pass == 0 {
        let g0 = obj.grasp.unwrap_or_else(|| default_grasp(&obj.parts));
        (0..4)
            .map(|k| {
                g0.mul_pose(&Pose::new(
                    DVec3::ZERO,
                    DQuat::from_rotation_z(k as f64 * std::f64::consts::FRAC_PI_2),
                ))
            })
            .collect()
    } else {
        grasp_candidates(&obj.parts)
            .into_iter()
            .filter(|g| {
                let down = |p: &Pose| (p.rotation * g.rotation * DVec3::Z).z <= 0.05;
                down(&obj.start_pose) && down(&cx.finals[o])
            })
            .collect()
    }
}

/// The IK solutions at `tcp` free of the table and obstacles with a free one above them (by
/// the approach offset).
fn reachable(cx: &Context<'_>, tcp: &Pose) -> Vec<Joints> {
    let pre = Pose::new(tcp.translation + cx.up, tcp.rotation);
    let bare = cx.coll.check(&cx.bare_env, None);
    cx.ik_world(tcp)
        .into_iter()
        .filter(|q| bare.free(q))
        .filter(|q| {
            cx.ik_world(&pre)
                .iter()
                .any(|p| bare.free(&cx.nearest_masked(p, q)))
        })
        .collect()
}
