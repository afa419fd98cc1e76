//! The motion of the plan, segment by segment. Each transit starts at the previous release (or
//! home), retreats straight up, plans in free space to above the grasp and approaches it in a
//! straight line; each transfer retreats from the grasp, plans carrying the object, and
//! approaches the release; the return goes from above the last release to home. Approaches and
//! retreats are straight up, or slanted where a straight descent is blocked
//! ([`Context::approach_offsets`]); while the part is held they are checked with it, allowed to
//! touch only what it rests on ([`Carried::resting`]).

use std::time::Instant;

use tandem_journal::Pose;
use tandem_robot::plan::{Segment, SegmentKind};
use tandem_robot::trajectory::Trajectory;
use tandem_robot::Joints;

use super::context::Context;
use super::grasps::{candidates, Grasps};
use super::PlanError;
use crate::collision::Carried;
use crate::motion::{edge_free, path_length_rad, try_rrt_connect, ConfigCheck};
use crate::order::PickPlace;

/// The timed segments that handle the objects in `order` ((object, candidate) pairs) and
/// return home.
pub(super) fn try_segments(
    cx: &Context<'_>,
    grasps: &Grasps,
    order: &[(usize, usize)],
) -> Result<Vec<Segment>, PlanError> {
    let mut m = Motion {
        cx,
        poses: cx.problem.objects.iter().map(|o| o.start_pose).collect(),
        segments: Vec::new(),
        q: cx.home,
        retreat: None,
        seg_index: 0,
    };
    for (step, &(o, c0)) in order.iter().enumerate() {
        if let (Some(r), Some(&(prev, _))) = (m.retreat, order.get(step.wrapping_sub(1))) {
            m.check_release_retreat(prev, &r)?;
        }
        m.try_handle(grasps, o, c0)?;
    }
    if let (Some(&(o, _)), Some(r)) = (order.last(), m.retreat) {
        m.check_release_retreat(o, &r)?;
        m.try_return(o, &r)?;
    }
    Ok(m.segments)
}

/// A grasp that works in the current scene: configurations at and above the pick and the
/// place, and the part as carried.
struct Chosen {
    pick: Joints,
    pre_pick: Joints,
    place: Joints,
    pre_place: Joints,
    carried: Carried,
}

/// The motion planned so far.
struct Motion<'c, 'a> {
    cx: &'c Context<'a>,
    /// Current world pose of each object.
    poses: Vec<Pose>,
    segments: Vec<Segment>,
    /// The configuration the robot is at (the last release, or home).
    q: Joints,
    /// Above the last release, where the next segment starts.
    retreat: Option<Joints>,
    /// Segments planned (the seed of each path).
    seg_index: u64,
}

impl Motion<'_, '_> {
    /// The straight retreat from the release of `prev` (at `self.q`) to `r` is free.
    fn check_release_retreat(&self, prev: usize, r: &Joints) -> Result<(), PlanError> {
        let cx = self.cx;
        let env_prev = cx.environment_with_surfaces(&self.poses, &[prev], &cx.surfaces_of(prev));
        if !edge_free(
            &self.q,
            r,
            cx.opts.rrt.check_resolution_m,
            &cx.coll.check(&env_prev, None),
        ) {
            return Err(PlanError::Unreachable {
                object: cx.name(prev),
                reason: "the retreat from the release collides".into(),
                at_final_pose: true,
            });
        }
        Ok(())
    }

    /// The transit to object `o` and its transfer to its final pose, candidate `c0` first.
    fn try_handle(&mut self, grasps: &Grasps, o: usize, c0: usize) -> Result<(), PlanError> {
        let cx = self.cx;
        let from = self.retreat.unwrap_or(self.q);
        let env = cx.environment(&self.poses, &[]);
        let env_wo = cx.environment(&self.poses, &[o]);
        let free = cx.coll.check(&env, None);
        let c = self.try_choose(grasps, o, c0, &from)?;
        let mut path = Vec::new();
        if self.retreat.is_some() {
            path.push(self.q);
        }
        let (rrt, iters, ms) = self.try_path(&from, &c.pre_pick, &free, o, SegmentKind::Transit)?;
        let fs0 = path.len();
        path.extend(rrt);
        let fs1 = path.len() - 1;
        path.push(c.pick);
        self.push(o, SegmentKind::Transit, ms, iters, path, (fs0, fs1));
        // The lift from the grasp (holding the part) was checked with the grasp (`try_choose`).
        let free = cx.coll.check(&env_wo, Some(&c.carried));
        let (rrt, iters, ms) =
            self.try_path(&c.pre_pick, &c.pre_place, &free, o, SegmentKind::Transfer)?;
        let mut path = vec![c.pick];
        path.extend(rrt);
        let fs1 = path.len() - 1;
        path.push(c.place);
        self.push(o, SegmentKind::Transfer, ms, iters, path, (1, fs1));
        self.poses[o] = cx.finals[o];
        self.q = c.place;
        self.retreat = Some(c.pre_place);
        Ok(())
    }

    /// The return from `r` (above the release of the last object `o`) home.
    fn try_return(&mut self, o: usize, r: &Joints) -> Result<(), PlanError> {
        let cx = self.cx;
        let env = cx.environment(&self.poses, &[]);
        let free = cx.coll.check(&env, None);
        let (rrt, iters, ms) = self.try_path(r, &cx.home, &free, o, SegmentKind::Return)?;
        let mut path = vec![self.q];
        path.extend(rrt);
        let fs1 = path.len() - 1;
        self.push(o, SegmentKind::Return, ms, iters, path, (1, fs1));
        Ok(())
    }

    /// The ordered candidate `c0` of object `o` first, then the others, then the grasps across
    /// the part: the first whose approaches and retreats are free in the current scene.
    fn try_choose(
        &self,
        grasps: &Grasps,
        o: usize,
        c0: usize,
        from: &Joints,
    ) -> Result<Chosen, PlanError> {
        let cx = self.cx;
        let obj = &cx.problem.objects[o];
        let env = cx.environment(&self.poses, &[]);
        let env_wo = cx.environment(&self.poses, &[o]);
        let env_place = cx.environment_with_surfaces(&self.poses, &[o], &cx.surfaces_of(o));
        let env_pick =
            cx.environment_with_surfaces(&self.poses, &[o], &cx.surfaces_at(o, &self.poses));
        let free = cx.coll.check(&env, None);
        let res = cx.opts.rrt.check_resolution_m;
        // How far each grasp got, for the message when none works: [no free configuration
        // above the grasp, the descent to it blocked, none above the release, the descent to
        // it blocked].
        let stuck = std::cell::RefCell::new([0usize; 4]);
        let try_grasp = |pp: PickPlace, g: Pose| {
            let pick = cx.nearest_masked(&pp.pick, from);
            let carried = Carried::new(obj.parts.clone(), g.inverse());
            // Above the grasp the robot is free with the gripper empty (transit) and holding
            // the part (transfer); the straight line between is free holding it.
            let held = cx.coll.check(&env_wo, Some(&carried));
            let free_pre_pick = |x: &Joints| free.free(x) && held.free(x);
            let lift = cx.coll.check(&env_pick, Some(&carried.resting()));
            let mut any_pre = false;
            let pre_pick = cx.approach_offsets(&obj.start_pose.mul_pose(&g)).find_map(|up| {
                cx.pre_config(&obj.start_pose.mul_pose(&g), up, &pick, &free_pre_pick)
                    .inspect(|_| any_pre = true)
                    .filter(|pre| edge_free(pre, &pick, res, &lift))
            });
            let Some(pre_pick) = pre_pick else {
                stuck.borrow_mut()[usize::from(any_pre)] += 1;
                return None;
            };
            let place = cx.nearest_masked(&pp.place, &pre_pick);
            let set_down = cx.coll.check(&env_place, Some(&carried.resting()));
            let mut any_pre = false;
            let pre_place = cx.approach_offsets(&cx.finals[o].mul_pose(&g)).find_map(|up| {
                cx.pre_config(&cx.finals[o].mul_pose(&g), up, &place, &held)
                    .inspect(|_| any_pre = true)
                    .filter(|pre| edge_free(pre, &place, res, &set_down))
            });
            let Some(pre_place) = pre_place else {
                stuck.borrow_mut()[2 + usize::from(any_pre)] += 1;
                return None;
            };
            Some(Chosen {
                pick,
                pre_pick,
                place,
                pre_place,
                carried,
            })
        };
        let tries = std::iter::once(c0).chain((0..grasps.cands[o].len()).filter(|&c| c != c0));
        let mut chosen = tries
            .into_iter()
            .find_map(|c| try_grasp(grasps.cands[o][c], grasps.grasp_of[o][c]));
        if chosen.is_none() {
            // Where the scene now blocks every default grasp, grasps across the part.
            chosen = candidates(cx, o, true)
                .into_iter()
                .find_map(|(pp, g)| try_grasp(pp, g));
        }
        let [no_pre_pick, pick_blocked, no_pre_place, place_blocked] = *stuck.borrow();
        chosen.ok_or_else(|| PlanError::Unreachable {
            object: cx.name(o),
            reason: format!(
                "no grasp has collision-free approaches above both the grasp and the release \
                 (of the grasps tried: {no_pre_pick} have no free configuration above the grasp, \
                 {pick_blocked} a blocked descent to it, {no_pre_place} no free configuration \
                 above the release, {place_blocked} a blocked descent to it)"
            ),
            at_final_pose: no_pre_place + place_blocked > 0,
        })
    }

    /// A free path from `a` to `b` for a segment of object `o`: its waypoints, RRT iterations
    /// and planning time (milliseconds); each path has its own seed.
    fn try_path(
        &mut self,
        a: &Joints,
        b: &Joints,
        free: &dyn ConfigCheck,
        o: usize,
        kind: SegmentKind,
    ) -> Result<(Vec<Joints>, usize, f64), PlanError> {
        let cx = self.cx;
        let t0 = Instant::now();
        self.seg_index += 1;
        let seed = cx.opts.seed ^ self.seg_index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let (rrt, iters) = try_rrt_connect(a, b, &cx.lo, &cx.hi, free, &cx.opts.rrt, seed)
            .map_err(|source| PlanError::Motion {
                object: cx.name(o),
                kind,
                source,
            })?;
        Ok((rrt, iters, t0.elapsed().as_secs_f64() * 1e3))
    }

    /// Times `path` and appends it as a segment.
    fn push(
        &mut self,
        o: usize,
        kind: SegmentKind,
        planning_ms: f64,
        rrt_iterations: usize,
        path: Vec<Joints>,
        free_space: (usize, usize),
    ) {
        let trajectory = Trajectory::from_path(&path, &self.cx.vmax, &self.cx.amax);
        self.segments.push(Segment {
            object: self.cx.name(o),
            kind,
            planning_ms,
            rrt_iterations,
            path_length_rad: path_length_rad(&path),
            trajectory,
            free_space,
        });
    }
}
