//! MuJoCo's own profiling timers (`mjData.timer`), for benchmarks and diagnostics.
//!
//! MuJoCo measures each stage of a step (collision, constraint building, solver, ...) only when
//! the global callback `mjcb_time` gives it a clock; [`install_mujoco_clock`] installs one
//! (seconds since first use). The timers cost a clock read per stage and change no physics.

use std::sync::OnceLock;
use std::time::Instant;

use mujoco_rs::mujoco_c::{mjcb_time, mjtNum, mjtTimer};
use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

static EPOCH: OnceLock<Instant> = OnceLock::new();

extern "C" fn clock_s() -> mjtNum {
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// Installs a monotonic clock as MuJoCo's `mjcb_time`, which turns on `mjData.timer` for every
/// model of the process. Idempotent.
#[allow(unsafe_code)] // FFI: MuJoCo reads its profiling clock from a global C function pointer.
pub fn install_mujoco_clock() {
    EPOCH.get_or_init(Instant::now);
    // SAFETY: `mjcb_time` is a plain function pointer that MuJoCo only reads; `clock_s` is a
    // thread-safe `extern "C"` function taking nothing. Writing the same value from several
    // threads is benign, and the benchmarks call this once before building any model.
    unsafe {
        mjcb_time = Some(clock_s);
    }
}

/// The timers this crate reports, in MuJoCo's order.
pub const TIMERS: [(mjtTimer, &str); 11] = [
    (mjtTimer::mjTIMER_STEP, "step"),
    (mjtTimer::mjTIMER_POS_KINEMATICS, "kinematics"),
    (mjtTimer::mjTIMER_POS_INERTIA, "inertia"),
    (mjtTimer::mjTIMER_POS_COLLISION, "collision"),
    (mjtTimer::mjTIMER_COL_BROAD, "collision_broad"),
    (mjtTimer::mjTIMER_COL_NARROW, "collision_narrow"),
    (mjtTimer::mjTIMER_POS_MAKE, "constraint_make"),
    (mjtTimer::mjTIMER_POS_PROJECT, "constraint_project"),
    (mjtTimer::mjTIMER_CONSTRAINT, "solver"),
    (mjtTimer::mjTIMER_ACTUATION, "actuation"),
    (mjtTimer::mjTIMER_ADVANCE, "integration"),
];

/// Accumulated seconds per MuJoCo stage (see [`TIMERS`]), wall clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MujocoTimers {
    /// (stage name, total seconds, number of calls).
    pub stages: Vec<(String, f64, i64)>,
}

impl MujocoTimers {
    /// Reads `data`'s timers.
    pub fn of<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(data: &MjData<M>) -> Self {
        let t = data.timer();
        Self {
            stages: TIMERS
                .iter()
                .map(|(k, name)| {
                    let s = &t[*k as usize];
                    ((*name).to_string(), s.duration, i64::from(s.number))
                })
                .collect(),
        }
    }
}
