#![allow(clippy::unwrap_used)]
//! Kinematics properties: FK(IK(pose)) = pose on 10,000 random reachable poses, and FK against
//! an independent implementation (roboticstoolbox-python).

use std::io::Write;
use std::process::{Command, Stdio};

use glam::DVec3;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use tandem_robot::kinematics::{affine_error, joint_distance_rad};
use tandem_robot::{Joints, Kinematics};

fn ur5() -> Kinematics {
    Kinematics::try_ur5().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10_000, ..ProptestConfig::default() })]

    /// Random joints give a reachable TCP pose; every IK solution reproduces it, and one of them
    /// is the configuration we started from (modulo 2π).
    #[test]
    fn fk_of_ik_is_identity(q in prop::array::uniform6(-std::f64::consts::PI..std::f64::consts::PI)) {
        let k = ur5();
        let q: Joints = q;
        let tcp = k.fk_tcp(&q);
        let sols = k.ik_tcp(&tcp);
        prop_assert!(!sols.is_empty(), "no IK solution for FK of {q:?}");
        prop_assert!(sols.len() <= 8);
        for s in &sols {
            prop_assert!(k.within_limits(s));
            let err = affine_error(&k.fk_tcp(s), &tcp);
            prop_assert!(err < 1e-9, "FK(IK) error {err} for {q:?} -> {s:?}");
        }
        // The generating configuration is among the solutions unless the wrist is singular.
        if q[4].sin().abs() > 1e-6 {
            let found = sols.iter().any(|s| {
                let e = k.nearest_equivalent(s, &q);
                joint_distance_rad(&e, &q) < 1e-6
            });
            prop_assert!(found, "{q:?} not among {sols:?}");
        }
    }
}

#[test]
fn fk_matches_roboticstoolbox() {
    let k = ur5();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let qs: Vec<Joints> = (0..1000)
        .map(|_| std::array::from_fn(|_| rng.random_range(-6.2..6.2)))
        .collect();
    let manifest = env!("CARGO_MANIFEST_DIR");
    let toml = format!("{manifest}/../../assets/robots/ur5.toml");
    let script = format!("{manifest}/tests/python/fk_rtb.py");
    let python = std::env::var("TANDEM_PYTHON").unwrap_or_else(|_| "python3".into());
    let req = serde_json::json!({ "robot_toml": toml, "q": qs });
    let mut child = Command::new(&python)
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {python}: {e}; run the setup script"));
    child
        .stdin
        .take()
        .unwrap()
        .write_all(req.to_string().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{script} failed ({}): {}\nIf roboticstoolbox-python is missing, run the setup script \
         (pip install roboticstoolbox-python).",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let flanges = v["flange"].as_array().unwrap();
    assert_eq!(flanges.len(), qs.len());
    let mut worst_t = 0.0f64;
    let mut worst_r = 0.0f64;
    for (q, m) in qs.iter().zip(flanges) {
        let m: Vec<f64> = m
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let f = k.fk_flange(q);
        let t = DVec3::new(m[3], m[7], m[11]);
        worst_t = worst_t.max((t - f.translation).length());
        for r in 0..3 {
            for c in 0..3 {
                worst_r = worst_r.max((m[r * 4 + c] - f.matrix3.col(c)[r]).abs());
            }
        }
    }
    eprintln!(
        "rtb notes: {}; worst translation {worst_t:e} m, rotation {worst_r:e}",
        v["notes"]
    );
    assert!(worst_t < 1e-9, "translation disagrees by {worst_t} m");
    assert!(worst_r < 1e-9, "rotation disagrees by {worst_r}");
}
