//! The boundary between OpenXR's space and our world, as a pure core.
//!
//! OpenXR's stage space is y-up with −z forward (metres, `f32`); our world is z-up with the
//! robot base on the table at the origin, +y pointing from the operator to the robot.
//! The change of axes is the rotation by +90° about x,
//!
//! ```text
//!          | 1  0  0 |                      x_world =  x_stage
//!      M = | 0  0 -1 |   p_world = M p_stage:  y_world = −z_stage   (OpenXR forward −z → +y)
//!          | 0  1  0 |                      z_world =  y_stage   (OpenXR up +y → +z)
//! ```
//!
//! followed by the calibration: a yaw about the world's z and the position of the stage origin
//! in the world ([`Calibration`]). A pose maps as `world_from_stage ∘ pose`; the controller's
//! own axes are kept (its aim ray is still its local −z), so an orientation maps as
//! `q_world = q_cal ⊗ q_M ⊗ q_stage` with `q_M = (sin 45°, 0, 0, cos 45°)`.
//!
//! Scripted frames go through the same boundary ([`quantize`]): the player's poses are taken
//! to stage space, rounded to the `f32` OpenXR carries, and brought back, so a script and
//! its playback through an OpenXR runtime give bit-identical frames.

use glam::{DQuat, DVec3};
use tandem_journal::Pose;
use tandem_session_file::{FrameSample, HandSample, PoseF32};

use tandem_journal::frame::{ControllerFrame, HandFrame};

/// Where the stage is in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Calibration {
    /// The stage origin (the floor point OpenXR's STAGE space starts at) in world metres.
    pub stage_origin_m: DVec3,
    /// The stage's yaw about the world's z axis, radians (0: stage −z points along world +y).
    pub yaw_rad: f64,
}

/// The default calibration: the stage origin on the floor 0.75 m below the table top, under the
/// scripts' default head position, facing the robot. A seated head at 1.2 m above the floor is
/// then at the scripts' default head height (0.45 m above the table).
pub const DEFAULT_STAGE_ORIGIN_M: [f64; 3] = [0.45, -0.80, -0.75];

impl Default for Calibration {
    fn default() -> Self {
        Calibration { stage_origin_m: DVec3::from_array(DEFAULT_STAGE_ORIGIN_M), yaw_rad: 0.0 }
    }
}

/// `q_M`: the +90° rotation about x that takes OpenXR's axes to ours.
pub fn axes_rotation() -> DQuat {
    DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)
}

impl Calibration {
    /// The pose of the stage space in the world.
    pub fn world_from_stage(&self) -> Pose {
        Pose::new(self.stage_origin_m, DQuat::from_rotation_z(self.yaw_rad) * axes_rotation())
    }

    /// A stage-space pose in the world (f32 → f64 is exact; the quaternion is renormalised).
    pub fn to_world(&self, p: &PoseF32) -> Pose {
        let [x, y, z] = p.position.map(f64::from);
        let [qx, qy, qz, qw] = p.orientation.map(f64::from);
        let local = Pose::new(DVec3::new(x, y, z), DQuat::from_xyzw(qx, qy, qz, qw).normalize());
        self.world_from_stage().mul_pose(&local)
    }

    /// A world pose in stage space, rounded to `f32`; the orientation is a unit quaternion in
    /// `f32` as a runtime reports it ([`unit_quat_f32`]).
    pub fn to_stage(&self, p: &Pose) -> PoseF32 {
        let s = self.world_from_stage().inverse().mul_pose(p);
        PoseF32 {
            position: [s.translation.x as f32, s.translation.y as f32, s.translation.z as f32],
            orientation: unit_quat_f32(s.rotation),
        }
    }

    /// What OpenXR would report for a world-space hand, and the hand as it comes back.
    fn quantize_hand(&self, h: &HandFrame) -> (HandSample, HandFrame) {
        let s = HandSample {
            aim: self.to_stage(&h.aim),
            grip: self.to_stage(&h.grip),
            aim_valid: h.tracking.aim,
            grip_valid: h.tracking.grip,
            trigger: h.trigger as f32,
            squeeze: h.squeeze as f32,
            primary: h.buttons.primary,
            secondary: h.buttons.secondary,
            thumbstick: [h.thumbstick[0] as f32, h.thumbstick[1] as f32],
            thumbstick_click: h.buttons.thumbstick_click,
            menu: h.buttons.menu,
        };
        let mut back = *h;
        back.aim = self.to_world(&s.aim);
        back.grip = self.to_world(&s.grip);
        back.trigger = f64::from(s.trigger);
        back.squeeze = f64::from(s.squeeze);
        back.thumbstick = s.thumbstick.map(f64::from);
        (s, back)
    }
}

/// Display time of session time 0 in the samples written for the test runtime (OpenXR times
/// are positive).
pub const DISPLAY_TIME_ORIGIN_NS: i64 = 1_000_000_000;

/// A frame as OpenXR would carry it (the sample) and as it comes back into the world.
pub fn quantize(cal: &Calibration, f: &ControllerFrame) -> (FrameSample, ControllerFrame) {
    let (l, left) = cal.quantize_hand(&f.left);
    let (r, right) = cal.quantize_hand(&f.right);
    let head = cal.to_stage(&f.head);
    let sample = FrameSample { display_time_ns: DISPLAY_TIME_ORIGIN_NS + f.time_ns as i64, head, hands: [l, r] };
    (sample, ControllerFrame { time_ns: f.time_ns, head: cal.to_world(&head), left, right })
}

/// The squared norm of an `f32` quaternion as Monado computes it: Eigen's `normalize` on
/// x86-64 sums the squares in SSE pairs, `(x² + z²) + (y² + w²)`.
fn squared_norm_f32(q: [f32; 4]) -> f32 {
    let [x, y, z, w] = q;
    (x * x + z * z) + (y * y + w * w)
}

/// Whether normalising `q` in `f32` as Monado does (`m_relation_chain_resolve` ends with
/// `math_quat_normalize`: Eigen's division by the norm) leaves every bit of it as it is: its
/// squared norm is exactly 1. Runtimes that sum in another order or with fused multiply-adds
/// (aarch64) may still change a last bit.
pub fn is_unit_f32(q: [f32; 4]) -> bool {
    squared_norm_f32(q) == 1.0
}

/// How far [`unit_quat_f32`] looks: at most this many units in the last place in all.
const UNIT_SEARCH_MAX_ULPS: u32 = 12;

/// `c` moved by `k` units in the last place.
fn step_ulps(c: f32, k: i32) -> f32 {
    (0..k.unsigned_abs()).fold(c, |c, _| if k > 0 { c.next_up() } else { c.next_down() })
}

/// Calls `visit` with every move of the components in `free` whose ulps add up to `left`.
fn moves_of_size(free: &[usize], left: u32, moved: &mut [i32; 4], visit: &mut dyn FnMut(&[i32; 4])) {
    match free {
        [] => {
            if left == 0 {
                visit(moved);
            }
        }
        [last] => {
            for k in if left == 0 { vec![0] } else { vec![left as i32, -(left as i32)] } {
                moved[*last] = k;
                visit(moved);
            }
            moved[*last] = 0;
        }
        [first, rest @ ..] => {
            for used in 0..=left {
                for k in if used == 0 { vec![0] } else { vec![used as i32, -(used as i32)] } {
                    moved[*first] = k;
                    moves_of_size(rest, left - used, moved, visit);
                }
            }
            moved[*first] = 0;
        }
    }
}

/// The unit quaternion `q` as an OpenXR runtime reports it: `f32` components whose squared
/// norm is exactly 1 ([`is_unit_f32`]), the nearest such to `q` in units in the last place.
///
/// Runtimes normalise the orientations they report (Monado does, in `f32`): a quaternion
/// merely rounded to `f32` comes back from one with some of its last bits changed (a third of
/// the gear-train script's hand orientations did), so a script played through the runtime
/// would no longer be bit-identical to `tandem run`. One that is already unit in `f32` comes
/// back unchanged. Falls back to the rounded `q` if none
/// is within [`UNIT_SEARCH_MAX_ULPS`] (none in a million random rotations, tested).
pub fn unit_quat_f32(q: DQuat) -> [f32; 4] {
    let q = q.normalize();
    let want = [q.x, q.y, q.z, q.w];
    let rounded = want.map(|c| c as f32);
    if is_unit_f32(rounded) {
        return rounded;
    }
    // a tiny component moves the norm by nothing: only the others move
    let free: Vec<usize> = (0..4).filter(|k| rounded[*k].abs() >= 1e-3).collect();
    for size in 1..=UNIT_SEARCH_MAX_ULPS {
        let mut best: Option<([f32; 4], f64)> = None;
        moves_of_size(&free, size, &mut [0; 4], &mut |moved| {
            let cand: [f32; 4] = std::array::from_fn(|k| step_ulps(rounded[k], moved[k]));
            if is_unit_f32(cand) {
                let err: f64 = cand.iter().zip(want).map(|(c, w)| (f64::from(*c) - w).powi(2)).sum();
                if best.is_none_or(|(_, e)| err < e) {
                    best = Some((cand, err));
                }
            }
        });
        if let Some((cand, _)) = best {
            return cand;
        }
    }
    rounded
}

/// The poses a hand last reported while tracked (aim, grip).
pub type LastTracked = [(Option<Pose>, Option<Pose>); 2];

/// An untracked pose reports the last tracked one (identity before any): OpenXR gives no pose
/// for an untracked controller, so the scripted and the OpenXR sources both hold it.
pub fn hold_untracked(last: &mut LastTracked, f: &mut ControllerFrame) {
    for (k, h) in [&mut f.left, &mut f.right].into_iter().enumerate() {
        let (aim, grip) = &mut last[k];
        if h.tracking.aim {
            *aim = Some(h.aim);
        } else {
            h.aim = aim.unwrap_or(Pose::IDENTITY);
        }
        if h.tracking.grip {
            *grip = Some(h.grip);
        } else {
            h.grip = grip.unwrap_or(Pose::IDENTITY);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_axes_are_as_documented() {
        let m = Calibration { stage_origin_m: DVec3::ZERO, yaw_rad: 0.0 }.world_from_stage();
        let close = |a: DVec3, b: DVec3| (a - b).length() < 1e-12;
        assert!(close(m.rotation * DVec3::X, DVec3::X));
        assert!(close(m.rotation * DVec3::Y, DVec3::Z), "OpenXR up is our up");
        assert!(close(m.rotation * DVec3::NEG_Z, DVec3::Y), "OpenXR forward is toward the robot");
        // a controller held level and pointing forward aims at the robot
        let aim = Calibration::default().to_world(&PoseF32::IDENTITY);
        assert!(close(aim.rotation * tandem_journal::frame::AIM_FORWARD, DVec3::Y));
        assert!(close(aim.translation, DVec3::from_array(DEFAULT_STAGE_ORIGIN_M)));
    }

    #[test]
    fn every_rotation_has_a_unit_f32_quaternion_near_it() {
        use rand::{Rng, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(18);
        let cases = if cfg!(debug_assertions) { 20_000 } else { 1_000_000 };
        for _ in 0..cases {
            let v = [r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)];
            let q = DQuat::from_xyzw(v[0], v[1], v[2], v[3]).normalize();
            let u = unit_quat_f32(q);
            assert!(is_unit_f32(u), "{q:?}: no unit f32 quaternion found ({u:?})");
            let back = DQuat::from_xyzw(f64::from(u[0]), f64::from(u[1]), f64::from(u[2]), f64::from(u[3]));
            // within a few f32 ulps of q: the same rotation to ~1e-7 rad
            assert!(back.normalize().dot(q) > 1.0 - 1e-13, "{q:?} moved to {u:?}");
            assert!((back.length() - 1.0).abs() < 2e-7, "{u:?}");
            // normalising it in f32 (as Monado does) changes no bit
            let n = squared_norm_f32(u).sqrt();
            assert_eq!(u.map(|c| c / n), u);
        }
        // the scripts' most common orientations (axis-aligned, 45°) too
        for q in [DQuat::IDENTITY, DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2), DQuat::from_rotation_z(0.3)] {
            assert!(is_unit_f32(unit_quat_f32(q)));
        }
        // a quaternion only rounded to f32 is often not unit: the search is needed
        let rounded_not_unit = (0..1000)
            .filter(|k| {
                let q = DQuat::from_rotation_y(0.001 * f64::from(*k)) * DQuat::from_rotation_z(1.1);
                !is_unit_f32([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
            })
            .count();
        assert!(rounded_not_unit > 100, "{rounded_not_unit}");
    }

    #[test]
    fn quantizing_twice_changes_nothing_more() {
        let cal = Calibration::default();
        let mut f = ControllerFrame::default();
        f.left.aim = Pose::new(DVec3::new(0.321, -0.6, 0.2), DQuat::from_rotation_y(0.3) * DQuat::from_rotation_z(1.1));
        f.left.trigger = 0.65;
        let (s1, once) = quantize(&cal, &f);
        let (s2, twice) = quantize(&cal, &once);
        assert_eq!(s1.hands[0].trigger, s2.hands[0].trigger);
        assert!((once.left.aim.translation - f.left.aim.translation).length() < 1e-6);
        assert!((twice.left.aim.translation - once.left.aim.translation).length() < 1e-6);
    }
}
