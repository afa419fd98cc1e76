//! The grasp candidates of each handled object: (pick, place) configuration pairs for each
//! grasp that is reachable and collision-free at both the start and the final pose, the four
//! default top grasps first, the grasps across the part where none of them works.

use glam::{DQuat, DVec3};
use tandem_journal::Pose;
use tandem_robot::Joints;

use super::context::Context;
use super::PlanError;
use crate::collision::Body;
use crate::grasp::{default_grasp, grasp_candidates, FingerPads};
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
    let all = all.into_iter().map(|(_, d, pp, g)| ((d, pp), g)).collect();
    let mut all = prefer_finger_friendly(cx, o, all);
    all.truncate(CANDIDATES_MAX);
    all.into_iter().map(|((_, pp), g)| (pp, g)).collect()
}

/// Of the candidates `all` (grasp last), those the gripper's real fingers take best: those
/// whose part fits the opening, if any, and of them those whose open fingers clear the other
/// objects at the start and the final pose, if any.
fn prefer_finger_friendly<T>(cx: &Context<'_>, o: usize, all: Vec<(T, Pose)>) -> Vec<(T, Pose)> {
    let Some(pads) = cx.finger_pads else {
        return all;
    };
    let parts = &cx.problem.objects[o].parts;
    let (fit, wide): (Vec<_>, Vec<_>) = all.into_iter().partition(|c| pads.fit(parts, &c.1));
    if fit.is_empty() {
        return wide;
    }
    // Many candidates share a grasp (one per pick and place configuration).
    let mut known: Vec<(Pose, bool)> = Vec::new();
    let (clear, blocked): (Vec<_>, Vec<_>) = fit.into_iter().partition(|c| {
        if let Some(k) = known.iter().find(|k| k.0 == c.1) {
            return k.1;
        }
        let ok = fingers_clear(cx, o, &pads, &c.1);
        known.push((c.1, ok));
        ok
    });
    if clear.is_empty() {
        blocked
    } else {
        clear
    }
}

/// Whether the open fingers at grasp `g` of object `o` clear every other object, at its start
/// pose (the others at theirs) and at its final pose (the others at theirs).
fn fingers_clear(cx: &Context<'_>, o: usize, pads: &FingerPads, g: &Pose) -> bool {
    let objects = &cx.problem.objects;
    let at = |own: &Pose, pose_of: &dyn Fn(usize) -> Pose| {
        let fingers: Vec<Body> = pads
            .capsules_world(&objects[o].parts, g, own)
            .into_iter()
            .map(|(a, b, r)| Body::capsule(a, b, r))
            .collect();
        (0..objects.len()).filter(|&k| k != o).all(|k| {
            let pose = pose_of(k);
            objects[k].parts.iter().all(|part| {
                let body = Body::from_part(part, &pose, 0.0);
                fingers.iter().all(|f| !f.intersects(&body))
            })
        })
    };
    at(&objects[o].start_pose, &|k| objects[k].start_pose)
        && at(&cx.finals[o], &|k| cx.finals[k])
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
