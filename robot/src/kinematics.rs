//! Forward kinematics and the closed-form inverse kinematics of UR-geometry arms
//! (all of up to 8 solutions).

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use glam::{DAffine3, DMat3, DVec3};

use tandem_journal::Pose;
use crate::robot::{Joints, RobotError, RobotModel, DOF};

/// Why an IK query has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The target pose has a NaN or infinite component.
    #[error("target pose is not finite")]
    NonFinite,
    /// No joint configuration within the limits reaches the target.
    #[error("target pose is out of reach (no IK solution within the joint limits)")]
    Unreachable,
}

/// Kinematics of a 6R arm with UR geometry and a tool on its flange.
#[derive(Debug, Clone, PartialEq)]
pub struct Kinematics {
    a_m: [f64; DOF],
    d_m: [f64; DOF],
    alpha_rad: [f64; DOF],
    offset_rad: [f64; DOF],
    min_rad: [f64; DOF],
    max_rad: [f64; DOF],
    tcp_offset_m: f64,
}

/// Largest FK error of an accepted IK solution (metres, and radians-equivalent for rotation).
const IK_ACCEPT_TOL: f64 = 1e-7;

impl Kinematics {
    /// Builds the kinematics of a validated robot model.
    pub fn try_new(model: &RobotModel) -> Result<Self, RobotError> {
        model.try_validate()?;
        let j = &model.joints;
        Ok(Self {
            a_m: std::array::from_fn(|i| j[i].a_m),
            d_m: std::array::from_fn(|i| j[i].d_m),
            alpha_rad: std::array::from_fn(|i| j[i].alpha_rad),
            offset_rad: std::array::from_fn(|i| j[i].theta_offset_rad),
            min_rad: std::array::from_fn(|i| j[i].min_position_rad),
            max_rad: std::array::from_fn(|i| j[i].max_position_rad),
            tcp_offset_m: model.tool.tcp_offset_m,
        })
    }

    /// The bundled UR5.
    pub fn try_ur5() -> Result<Self, RobotError> {
        Self::try_new(&RobotModel::try_ur5()?)
    }

    /// Distance of the TCP along the flange z axis (metres).
    pub fn tcp_offset_m(&self) -> f64 {
        self.tcp_offset_m
    }

    /// The DH transform of joint `i` at joint value `q_rad`.
    pub fn dh(&self, i: usize, q_rad: f64) -> DAffine3 {
        let th = q_rad + self.offset_rad[i];
        let (st, ct) = th.sin_cos();
        let (sa, ca) = self.alpha_rad[i].sin_cos();
        let a = self.a_m[i];
        DAffine3 {
            matrix3: DMat3::from_cols(
                DVec3::new(ct, st, 0.0),
                DVec3::new(-st * ca, ct * ca, sa),
                DVec3::new(st * sa, -ct * sa, ca),
            ),
            translation: DVec3::new(a * ct, a * st, self.d_m[i]),
        }
    }

    /// Frames 0 (base) to 6 (flange) in the base frame.
    pub fn fk_frames(&self, q: &Joints) -> [DAffine3; DOF + 1] {
        let mut out = [DAffine3::IDENTITY; DOF + 1];
        for i in 0..DOF {
            out[i + 1] = out[i] * self.dh(i, q[i]);
        }
        out
    }

    /// The flange frame in the base frame.
    pub fn fk_flange(&self, q: &Joints) -> DAffine3 {
        self.fk_frames(q)[DOF]
    }

    /// The flange-to-TCP transform.
    pub fn tool_transform(&self) -> DAffine3 {
        DAffine3::from_translation(DVec3::new(0.0, 0.0, self.tcp_offset_m))
    }

    /// The TCP frame in the base frame.
    pub fn fk_tcp(&self, q: &Joints) -> DAffine3 {
        self.fk_flange(q) * self.tool_transform()
    }

    /// The TCP pose in the base frame.
    pub fn fk_tcp_pose(&self, q: &Joints) -> Pose {
        Pose::from_affine(&self.fk_tcp(q))
    }

    /// True if `q` is within the position limits.
    pub fn within_limits(&self, q: &Joints) -> bool {
        (0..DOF).all(|i| q[i] >= self.min_rad[i] && q[i] <= self.max_rad[i])
    }

    /// All closed-form solutions (up to 8) reaching `flange` (in the base frame), each joint in
    /// (−π, π] shifted by 2π where that is needed to meet the limits. Solutions are verified by FK;
    /// an unreachable target yields an empty set, never NaN. At a wrist singularity (sin θ5 = 0)
    /// θ6 is set to 0 and θ4 takes up the rotation.
    pub fn ik_flange(&self, flange: &DAffine3) -> Vec<Joints> {
        let mut out: Vec<Joints> = Vec::with_capacity(8);
        if !(flange.translation.is_finite() && flange.matrix3.is_finite()) {
            return out;
        }
        let (d4, d6) = (self.d_m[3], self.d_m[5]);
        let (a2, a3) = (self.a_m[1], self.a_m[2]);
        let r = flange.matrix3;
        let (x, y, z, p) = (r.x_axis, r.y_axis, r.z_axis, flange.translation);
        let p05 = p - d6 * z;
        let rxy = p05.x.hypot(p05.y);
        if rxy < d4.abs() - 1e-12 || rxy == 0.0 {
            return out;
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (d4 / rxy).clamp(-1.0, 1.0).acos();
        for th1 in [psi + phi + FRAC_PI_2, psi - phi + FRAC_PI_2] {
            let (s1, c1) = th1.sin_cos();
            let z1 = DVec3::new(s1, -c1, 0.0);
            let c5 = z.dot(z1).clamp(-1.0, 1.0);
            let a5 = c5.acos();
            for th5 in [a5, -a5] {
                let s5 = th5.sin();
                let th6 = if s5.abs() < 1e-12 {
                    0.0
                } else {
                    let sg = s5.signum();
                    (-(y.dot(z1)) * sg).atan2(x.dot(z1) * sg)
                };
                // Undo joint offsets for the DH transforms of joints 1, 5, 6.
                let t01 = self.dh(0, th1 - self.offset_rad[0]);
                let t45 = self.dh(4, th5 - self.offset_rad[4]);
                let t56 = self.dh(5, th6 - self.offset_rad[5]);
                let t14 = t01.inverse() * *flange * (t45 * t56).inverse();
                let (px, py) = (t14.translation.x, t14.translation.y);
                let c3 = (px * px + py * py - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
                if !c3.is_finite() || c3.abs() > 1.0 + 1e-9 {
                    continue;
                }
                let a3c = c3.clamp(-1.0, 1.0).acos();
                for th3 in [a3c, -a3c] {
                    let (s3, c3v) = th3.sin_cos();
                    let th2 = py.atan2(px) - (a3 * s3).atan2(a2 + a3 * c3v);
                    let xa = t14.matrix3.x_axis;
                    let th4 = xa.y.atan2(xa.x) - th2 - th3;
                    let raw = [th1, th2, th3, th4, th5, th6];
                    let q: Joints = std::array::from_fn(|i| wrap_pi(raw[i] - self.offset_rad[i]));
                    let Some(q) = self.fit_limits(q) else {
                        continue;
                    };
                    if !q.iter().all(|v| v.is_finite()) {
                        continue;
                    }
                    if affine_error(&self.fk_flange(&q), flange) > IK_ACCEPT_TOL {
                        continue;
                    }
                    if !out.iter().any(|o| joint_distance_rad(o, &q) < 1e-9) {
                        out.push(q);
                    }
                }
            }
        }
        out
    }

    /// All IK solutions placing the TCP at `tcp` (in the base frame).
    pub fn ik_tcp(&self, tcp: &DAffine3) -> Vec<Joints> {
        self.ik_flange(&(*tcp * self.tool_transform().inverse()))
    }

    /// Like [`Self::ik_tcp`] for a [`Pose`], with a reason when there is no solution.
    pub fn try_ik_tcp_pose(&self, tcp: &Pose) -> Result<Vec<Joints>, IkError> {
        if !tcp.is_finite() {
            return Err(IkError::NonFinite);
        }
        let sols = self.ik_tcp(&tcp.to_affine());
        if sols.is_empty() {
            Err(IkError::Unreachable)
        } else {
            Ok(sols)
        }
    }

    /// Shifts each joint by a multiple of 2π into the limits (the smallest shift), if possible.
    pub fn fit_limits(&self, mut q: Joints) -> Option<Joints> {
        for (i, qi) in q.iter_mut().enumerate() {
            if *qi < self.min_rad[i] || *qi > self.max_rad[i] {
                let k = ((self.min_rad[i] - *qi) / TAU).ceil();
                let v = *qi + k * TAU;
                if v > self.max_rad[i] {
                    return None;
                }
                *qi = v;
            }
        }
        Some(q)
    }

    /// The configuration equivalent to `q` (joints shifted by multiples of 2π) nearest to `seed`
    /// within the limits.
    pub fn nearest_equivalent(&self, q: &Joints, seed: &Joints) -> Joints {
        std::array::from_fn(|i| {
            let mut best = q[i];
            let mut best_d = f64::INFINITY;
            let base = q[i] + ((seed[i] - q[i]) / TAU).round() * TAU;
            for k in [-1.0, 0.0, 1.0] {
                let v = base + k * TAU;
                if v >= self.min_rad[i] && v <= self.max_rad[i] && (v - seed[i]).abs() < best_d {
                    best = v;
                    best_d = (v - seed[i]).abs();
                }
            }
            best
        })
    }
}

/// Which of the (up to 8) closed-form IK families a configuration belongs to: the shoulder
/// solution (wrist centre in front of or behind the shoulder along the arm's x axis), the sign
/// of the elbow angle and the sign of the wrist-2 angle (both wrapped into (−π, π]). Moving
/// between families takes the arm through a singular configuration (the arm stretched, the
/// wrist centre over the shoulder axis, or θ5 = 0), which a joint-space planner finds hard to
/// do collision-free near a table; the planner prefers solutions in the family of its home.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct IkBranch {
    /// True if the wrist centre lies along +x of the frame after joint 1.
    pub shoulder_front: bool,
    /// True if the wrapped elbow angle is positive.
    pub elbow_positive: bool,
    /// True if the wrapped wrist-2 angle is positive.
    pub wrist_positive: bool,
}

impl Kinematics {
    /// The IK family of `q`.
    pub fn branch(&self, q: &Joints) -> IkBranch {
        let frames = self.fk_frames(q);
        let wrist_centre = frames[5].translation;
        let x1 = frames[1].matrix3.x_axis;
        IkBranch {
            shoulder_front: x1.dot(wrist_centre) > 0.0,
            elbow_positive: wrap_pi(q[2]) > 0.0,
            wrist_positive: wrap_pi(q[4]) > 0.0,
        }
    }
}

/// Wraps an angle into (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let mut v = (a + PI).rem_euclid(TAU) - PI;
    if v <= -PI {
        v += TAU;
    }
    v
}

/// Largest absolute joint difference (radians).
pub fn joint_distance_rad(a: &Joints, b: &Joints) -> f64 {
    (0..DOF).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}

/// Euclidean joint-space distance (radians).
pub fn joint_l2_rad(a: &Joints, b: &Joints) -> f64 {
    (0..DOF).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// Combined error of two frames: translation distance plus Frobenius norm of the rotation
/// difference.
pub fn affine_error(a: &DAffine3, b: &DAffine3) -> f64 {
    let dt = (a.translation - b.translation).length();
    let m = a.matrix3 - b.matrix3;
    let dr =
        (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt();
    dt + dr
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn home_fk_matches_hand_computation() {
        let k = Kinematics::try_ur5().unwrap();
        // All zeros: arm stretched along -x of the base (a2, a3 negative).
        let f = k.fk_flange(&[0.0; 6]);
        assert!((f.translation.x - (-0.425 - 0.39225)).abs() < 1e-12);
        assert!((f.translation.y - (-(0.10915 + 0.0823))).abs() < 1e-12);
        assert!((f.translation.z - (0.089159 - 0.09465)).abs() < 1e-12);
    }

    #[test]
    fn ik_recovers_a_configuration() {
        let k = Kinematics::try_ur5().unwrap();
        let q = [0.3, -1.2, 1.1, -0.4, 0.9, 2.0];
        let t = k.fk_flange(&q);
        let sols = k.ik_flange(&t);
        assert!(sols.len() >= 2, "{sols:?}");
        assert!(
            sols.iter().any(|s| joint_distance_rad(s, &q) < 1e-7),
            "{sols:?}"
        );
        for s in &sols {
            assert!(affine_error(&k.fk_flange(s), &t) < 1e-9);
        }
    }

    #[test]
    fn unreachable_and_nan_give_empty_sets() {
        let k = Kinematics::try_ur5().unwrap();
        let far = Pose::from_translation(DVec3::new(3.0, 0.0, 0.5));
        assert_eq!(k.try_ik_tcp_pose(&far), Err(IkError::Unreachable));
        let nan = Pose::from_translation(DVec3::new(f64::NAN, 0.0, 0.5));
        assert_eq!(k.try_ik_tcp_pose(&nan), Err(IkError::NonFinite));
    }

    #[test]
    fn wrist_singularity_is_handled() {
        let k = Kinematics::try_ur5().unwrap();
        let q = [0.3, -1.2, 1.1, -0.4, 0.0, 0.7];
        let t = k.fk_flange(&q);
        let sols = k.ik_flange(&t);
        assert!(!sols.is_empty());
        for s in &sols {
            assert!(s.iter().all(|v| v.is_finite()));
            assert!(affine_error(&k.fk_flange(s), &t) < 1e-8);
        }
    }

    #[test]
    fn ik_solutions_fall_in_distinct_branches() {
        let k = Kinematics::try_ur5().unwrap();
        let q = [0.3, -1.2, 1.1, -0.4, 0.9, 2.0];
        let sols = k.ik_flange(&k.fk_flange(&q));
        assert_eq!(sols.len(), 8);
        let mut b: Vec<IkBranch> = sols.iter().map(|s| k.branch(s)).collect();
        b.sort();
        b.dedup();
        assert_eq!(b.len(), 8, "{b:?}");
    }

    #[test]
    fn wrap_and_equivalents() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        let k = Kinematics::try_ur5().unwrap();
        let q = k.nearest_equivalent(&[-0.1; 6], &[6.0; 6]);
        assert!((q[0] - (-0.1 + TAU)).abs() < 1e-12);
        // 0.1 + 2π is past the +2π limit: stays at 0.1
        let q = k.nearest_equivalent(&[0.1; 6], &[6.0; 6]);
        assert!((q[0] - 0.1).abs() < 1e-12);
    }
}
