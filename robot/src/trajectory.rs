//! A timed joint trajectory as data: the waypoints of a planned segment and the synchronised
//! trapezoidal profiles between them, sampled by the simulator and the visualisation.

use serde::{Deserialize, Serialize};

use crate::robot::{Joints, DOF};

/// Linear interpolation in joint space.
pub fn lerp(a: &Joints, b: &Joints, t: f64) -> Joints {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

/// A timed joint trajectory: rest-to-rest trapezoidal profiles between waypoints, synchronised
/// across joints (all joints of a segment start and stop together).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Waypoints (radians).
    pub waypoints: Vec<Joints>,
    /// Time at each waypoint (seconds), starting at 0.
    pub times_secs: Vec<f64>,
    /// Peak normalised speed per segment (fraction of the distance per second).
    seg_v: Vec<f64>,
    /// Normalised acceleration per segment.
    seg_a: Vec<f64>,
}

/// Duration of a rest-to-rest trapezoid over `d` with limits `v`, `a`.
fn trapezoid_secs(d: f64, v: f64, a: f64) -> f64 {
    if d <= 0.0 {
        0.0
    } else if d >= v * v / a {
        d / v + v / a
    } else {
        2.0 * (d / a).sqrt()
    }
}

impl Trajectory {
    /// Times a path under per-joint velocity and acceleration limits.
    pub fn from_path(path: &[Joints], vmax: &Joints, amax: &Joints) -> Trajectory {
        let mut times = vec![0.0];
        let (mut seg_v, mut seg_a) = (Vec::new(), Vec::new());
        for w in path.windows(2) {
            // The slowest joint sets the duration; the profile s(t) ∈ [0, 1] is a trapezoid whose
            // normalised limits are the tightest of v_j/d_j and a_j/d_j.
            let mut vs = f64::INFINITY;
            let mut as_ = f64::INFINITY;
            for j in 0..DOF {
                let d = (w[1][j] - w[0][j]).abs();
                if d > 0.0 {
                    vs = vs.min(vmax[j] / d);
                    as_ = as_.min(amax[j] / d);
                }
            }
            let t = if vs.is_finite() {
                trapezoid_secs(1.0, vs, as_)
            } else {
                0.0
            };
            // Peak normalised speed actually reached.
            let vpeak = if vs.is_finite() {
                vs.min((as_).sqrt())
            } else {
                0.0
            };
            seg_v.push(vpeak);
            seg_a.push(if as_.is_finite() { as_ } else { 0.0 });
            let last = times.last().copied().unwrap_or(0.0);
            times.push(last + t);
        }
        Trajectory {
            waypoints: path.to_vec(),
            times_secs: times,
            seg_v,
            seg_a,
        }
    }

    /// Total duration (seconds).
    pub fn duration_secs(&self) -> f64 {
        self.times_secs.last().copied().unwrap_or(0.0)
    }

    /// Position at time `t_secs` (clamped to the trajectory).
    pub fn sample(&self, t_secs: f64) -> Joints {
        let n = self.waypoints.len();
        if n == 0 {
            return [0.0; DOF];
        }
        if n == 1 || t_secs <= 0.0 {
            return self.waypoints[0];
        }
        let k = match self.times_secs.iter().rposition(|&t| t <= t_secs) {
            Some(k) if k + 1 < n => k,
            _ => return self.waypoints[n - 1],
        };
        let (t0, t1) = (self.times_secs[k], self.times_secs[k + 1]);
        let tau = t_secs - t0;
        let dur = t1 - t0;
        let (v, a) = (self.seg_v[k], self.seg_a[k]);
        let s = if dur <= 0.0 || a <= 0.0 {
            1.0
        } else {
            let ta = v / a;
            if tau < ta {
                0.5 * a * tau * tau
            } else if tau > dur - ta {
                let r = dur - tau;
                1.0 - 0.5 * a * r * r
            } else {
                0.5 * a * ta * ta + v * (tau - ta)
            }
        };
        lerp(
            &self.waypoints[k],
            &self.waypoints[k + 1],
            s.clamp(0.0, 1.0),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_respects_limits() {
        let path = vec![
            [0.0; 6],
            [1.0, 0.5, 0.0, 0.0, 0.0, 0.0],
            [1.0, 0.5, 2.0, 0.0, 0.0, 0.0],
        ];
        let v = [1.0; 6];
        let a = [2.0; 6];
        let t = Trajectory::from_path(&path, &v, &a);
        let dt = 1e-3;
        let n = (t.duration_secs() / dt) as usize;
        let mut prev = t.sample(0.0);
        let mut prev_v = [0.0; 6];
        for k in 1..=n {
            let q = t.sample(k as f64 * dt);
            for j in 0..6 {
                let vel = (q[j] - prev[j]) / dt;
                assert!(vel.abs() <= v[j] * 1.001 + 1e-9, "velocity {vel}");
                assert!(((vel - prev_v[j]) / dt).abs() <= a[j] * 1.05 + 2.0, "accel");
                prev_v[j] = vel;
            }
            prev = q;
        }
        let end = t.sample(t.duration_secs());
        assert!((end[2] - 2.0).abs() < 1e-12);
    }
}
