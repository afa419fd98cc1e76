//! Unit tests of the placement.

use super::scp::{hopeless_plateau, next_trust_region, TRUST_FOLLOW_MIN, TRUST_MAX};
use super::*;
use crate::synth::placement_bench_problem;

#[test]
fn trust_region_grows_on_good_steps_at_its_edge_and_follows_steps_inside_it() {
    // A good step that used half the region or more in x/y or in yaw doubles it, capped.
    assert_eq!(next_trust_region(0.05, 0.2, 0.9, 0.03, 0.0), (0.1, 0.4));
    assert_eq!(next_trust_region(0.05, 0.2, 0.9, 0.0, 0.1), (0.1, 0.4));
    assert_eq!(next_trust_region(0.2, 0.8, 0.9, 0.2, 0.0), TRUST_MAX);
    // A step inside the region: it follows the motion (4×), never grows, not below the floor.
    assert_eq!(next_trust_region(0.2, 0.8, 0.9, 0.01, 0.02), (0.04, 0.08));
    assert_eq!(
        next_trust_region(0.2, 0.8, 0.5, 1e-6, 1e-6),
        TRUST_FOLLOW_MIN
    );
    assert_eq!(
        next_trust_region(0.005, 0.02, 0.5, 1e-6, 1e-6),
        (0.005, 0.02)
    );
    // A step that reached the edge with a mediocre ratio does not grow it.
    assert_eq!(next_trust_region(0.05, 0.2, 0.5, 0.05, 0.2), (0.05, 0.2));
}

#[test]
fn the_greedy_start_is_overlap_free_and_deterministic() {
    let opts = PlacementOptions::default();
    for (groups, seed) in [(5, 0), (5, 1), (10, 2), (15, 1)] {
        let model = try_build_model(&placement_bench_problem(groups, seed), &opts).expect("model");
        assert_eq!(start_guess(&model, 0), model.initial);
        let greedy = start_guess(&model, 1);
        let (viol, label) = model.max_violation(&greedy);
        assert!(
            viol <= 1e-9,
            "g{groups}-s{seed}: {label} violated by {viol} m"
        );
        assert_eq!(greedy, start_guess(&model, 1), "deterministic");
    }
}

#[test]
fn a_start_is_given_up_when_a_large_violation_stops_falling() {
    // Falling by 1 % or more over the last two accepted steps: go on.
    assert!(!hopeless_plateau(&[0.2, 0.1, 0.06]));
    assert!(!hopeless_plateau(&[0.0600, 0.0595, 0.0590]));
    // Below 1 % over two steps at ≥ 25 mm: give up.
    assert!(hopeless_plateau(&[0.2, 0.05955, 0.05955, 0.05955]));
    assert!(hopeless_plateau(&[0.0600, 0.0599, 0.0598]));
    // Small violations are left to the penalty; too few steps say nothing.
    assert!(!hopeless_plateau(&[0.005, 0.005, 0.005]));
    assert!(!hopeless_plateau(&[0.011, 0.011, 0.011]), "an 11 mm stall is left to the penalty");
    assert!(!hopeless_plateau(&[0.05, 0.05]));
}

#[test]
fn the_procrustes_fit_puts_scattered_groups_into_the_base_keep_out() {
    // Why the Procrustes fit is not the first start: on the benchmark instances it is
    // infeasible, most often against the robot base.
    let opts = PlacementOptions::default();
    let model = try_build_model(&placement_bench_problem(10, 0), &opts).expect("model");
    let (viol, label) = model.max_violation(&model.initial);
    assert!(viol > 0.1, "{label}: {viol}");
    assert!(label.contains("robot base"), "{label}");
}

#[test]
fn parts_moving_rigidly_with_their_support_get_no_containment() {
    // Even seeds carry the plate (relative) with the absolute pegs a, b and the relative
    // peg c on it: a and b turn with the plate, only c can leave it.
    let opts = PlacementOptions::default();
    let model = try_build_model(&placement_bench_problem(5, 0), &opts).expect("model");
    let labels: Vec<&str> = model
        .containments
        .iter()
        .map(|c| c.label.as_str())
        .collect();
    assert_eq!(labels, vec!["\"peg_c\" on its support \"plate\""]);
    for c in &model.containments {
        if let Circle::Moving(j) = c.support {
            assert_ne!(model.moving[c.object].chain, model.moving[j].chain);
        }
    }
}

#[test]
fn bench_instances_reach_drakes_objective() {
    // Drake's (SNOPT's) objective on the same outline-model instances from the same starts,
    // with the UR5's finger zones (docs/benchmarks.md, 2026-12-21: outline footprints): ours
    // within 1 %, every constraint within 1 mm.
    let robot = tandem_robot::RobotModel::try_ur5().expect("the UR5");
    let opts = PlacementOptions { fingers: Fingers::of_robot(&robot, 0.01), ..PlacementOptions::default() };
    for (groups, drake) in [(5, 1.48074), (10, 2.60844)] {
        let p = try_place(&placement_bench_problem(groups, 0), &opts).expect("placed");
        assert!(p.max_violation_m <= opts.tolerance_m, "{}", p.max_violation_m);
        assert!(p.objective <= 1.01 * drake, "{groups} groups: {} vs {drake}", p.objective);
    }
}

#[test]
fn point_jacobians_and_yaw_curvatures_match_finite_differences() {
    // Even seeds carry a nested plate: chains two levels deep. The exact Jacobian of a point
    // through the chain, and its yaw curvature (⊥ of the yaw column, used by the SCP's
    // objective model), against central differences of `apply_chain`.
    let model = try_build_model(&placement_bench_problem(5, 0), &PlacementOptions::default()).expect("model");
    assert!(model.moving.iter().any(|m| m.chain.len() >= 2), "no nested chain to check");
    let v: Vec<f64> = (0..model.num_variables).map(|k| 0.1 * ((k * 7 % 5) as f64 - 2.0)).collect();
    let h = 1e-6;
    for (i, m) in model.moving.iter().enumerate() {
        let authored = m.authored_m + glam::DVec2::new(0.013, -0.021);
        let world = apply_chain(&m.chain, &v, authored);
        for (col, d) in model.point_jac(i, world, &v) {
            let at = |x: f64| {
                let mut w = v.clone();
                w[col] += x;
                apply_chain(&m.chain, &w, authored)
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!((fd - d).length() < 1e-8, "object {i} column {col}: {d:?} vs {fd:?}");
            if col % 3 == 2 {
                let hh = 1e-4;
                let fd2 = (at(hh) - 2.0 * world + at(-hh)) / (hh * hh);
                assert!((fd2 - d.perp()).length() < 1e-5, "object {i} column {col}: {:?} vs {fd2:?}", d.perp());
            }
        }
    }
}
