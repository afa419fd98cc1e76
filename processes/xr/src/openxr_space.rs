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
use tandem_openxr_test_runtime::session_file::{FrameSample, HandSample, PoseF32};

use crate::frame::{ControllerFrame, HandFrame};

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

    /// A world pose in stage space, rounded to `f32`.
    pub fn to_stage(&self, p: &Pose) -> PoseF32 {
        let s = self.world_from_stage().inverse().mul_pose(p);
        let q = s.rotation;
        PoseF32 {
            position: [s.translation.x as f32, s.translation.y as f32, s.translation.z as f32],
            orientation: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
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
        assert!(close(aim.rotation * crate::frame::AIM_FORWARD, DVec3::Y));
        assert!(close(aim.translation, DVec3::from_array(DEFAULT_STAGE_ORIGIN_M)));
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
