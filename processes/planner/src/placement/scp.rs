//! Sequential convex programming: trust-region steps on the L1 merit, each a convex QP/SOCP
//! solved by Clarabel (see the module documentation of `placement`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use glam::DVec2;

use super::model::{Body, Circle, PlacementModel};
use super::{PlacementError, PlacementOptions};

/// An accepted SCP step that improves the merit by less than this fraction of it is a stall.
const STALL_RELATIVE: f64 = 1e-5;

/// After this many stalled steps in a row SCP counts as converged for its penalty.
const STALL_STEPS: usize = 3;

/// A subproblem whose predicted merit decrease is below this fraction of the merit counts as
/// converged for its penalty.
const PREDICTED_RELATIVE: f64 = 1e-7;

/// SCP gives up on a start when its trust region shrinks below this (metres).
const TRUST_MIN_M: f64 = 1e-5;

/// Initial L1 penalty weight and the largest one SCP raises it to (×10 per raise).
const PENALTY_START: f64 = 10.0;
const PENALTY_MAX: f64 = 1e3;

/// Penalty-stationary points violating a constraint by this much (metres) or more count as
/// locally infeasible: the penalty is not raised, the next start is tried. 25 mm: with the
/// outline model SCP stalls at 11 mm on dense instances (a part against the base keep-out or
/// a neighbour's gap) from which a raised penalty still finds a placement (bench-placement,
/// 2026-12-21: place-g20-s0, tight-shafts-g20/-g30, tight-mixed-g20); at 10 mm they failed.
const HOPELESS_VIOLATION_M: f64 = 0.025;

/// A start is given up when its largest violation is at least [`HOPELESS_VIOLATION_M`] and has
/// fallen by less than [`PLATEAU_RELATIVE`] of itself over this many accepted steps: it would
/// end at a locally infeasible point, only later.
pub const PLATEAU_STEPS: usize = 2;

/// See [`PLATEAU_STEPS`].
const PLATEAU_RELATIVE: f64 = 0.01;

/// Accepted steps whose actual merit decrease is at least this fraction of the predicted one
/// are extended (doubled up to `EXTEND_DOUBLINGS` times while the merit keeps falling).
const EXTEND_RHO: f64 = 0.9;
const EXTEND_DOUBLINGS: usize = 6;

/// Solves the placement program from its initial guess.
pub fn try_solve_model(
    model: &PlacementModel,
    opts: &PlacementOptions,
) -> Result<(Vec<f64>, usize), PlacementError> {
    solve_from(model, model.initial.clone(), opts)
}

/// SCP from `v`: trust-region steps on the L1 merit `objective + μ Σ violations`.
pub(super) fn solve_from(
    model: &PlacementModel,
    mut v: Vec<f64>,
    opts: &PlacementOptions,
) -> Result<(Vec<f64>, usize), PlacementError> {
    let nv = model.num_variables;
    if nv == 0 {
        return Ok((v, 0));
    }
    let mut tr_xy = 0.05;
    let mut tr_yaw = 0.2;
    let mut mu = PENALTY_START;
    let mut iterations = 0;
    // Accepted steps in a row that improved the merit by less than STALL_RELATIVE of it.
    let mut stalled = 0;
    // The largest violation after each accepted step.
    let mut violations: Vec<f64> = Vec::new();
    while iterations < opts.max_iterations {
        iterations += 1;
        let (step, predicted) = solve_subproblem(model, &v, tr_xy, tr_yaw, mu)?;
        let cur = model.merit(&v, mu);
        let mut cand: Vec<f64> = v.iter().zip(&step).map(|(a, b)| a + b).collect();
        let mut new = model.merit(&cand, mu);
        let pred = cur - predicted;
        let step_norm = step.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        if pred <= 1e-12f64.max(PREDICTED_RELATIVE * cur.abs())
            || step_norm < 1e-8
            || stalled >= STALL_STEPS
        {
            // Model sees no progress, or steps no longer improve: converged for this penalty.
            let (viol, _) = model.max_violation(&v);
            if viol > opts.tolerance_m * 0.1 && viol < HOPELESS_VIOLATION_M && mu < PENALTY_MAX {
                mu *= 10.0;
                stalled = 0;
                continue;
            }
            break;
        }
        let rho = (cur - new) / pred;
        if rho > 0.1 {
            // How far the accepted point is from `v` (the step times its extension).
            let mut taken = 1.0;
            if rho > EXTEND_RHO {
                // The model undershoots (it leaves out the constraints' curvature, so it is
                // stiffer than the problem along active constraints): go on along the step
                // while the true merit keeps falling. Merit evaluations are cheap next to a
                // subproblem.
                let mut alpha = 1.0;
                for _ in 0..EXTEND_DOUBLINGS {
                    alpha *= 2.0;
                    let far: Vec<f64> = v.iter().zip(&step).map(|(a, b)| a + alpha * b).collect();
                    let m = model.merit(&far, mu);
                    if m >= new {
                        break;
                    }
                    (cand, new) = (far, m);
                    taken = alpha;
                }
            }
            if cur - new <= STALL_RELATIVE * cur.abs().max(1e-9) {
                stalled += 1;
            } else {
                stalled = 0;
            }
            v = cand;
            violations.push(model.max_violation(&v).0);
            if hopeless_plateau(&violations) {
                break;
            }
            let (moved_xy, moved_yaw) =
                step.iter().enumerate().fold((0.0f64, 0.0f64), |m, (k, s)| {
                    let s = taken * s.abs();
                    if k % 3 == 2 {
                        (m.0, m.1.max(s))
                    } else {
                        (m.0.max(s), m.1)
                    }
                });
            let (tr_xy_new, tr_yaw_new) =
                next_trust_region(tr_xy, tr_yaw, rho, moved_xy, moved_yaw);
            (tr_xy, tr_yaw) = (tr_xy_new, tr_yaw_new);
        } else {
            tr_xy *= 0.5;
            tr_yaw *= 0.5;
            if tr_xy < TRUST_MIN_M {
                break;
            }
        }
    }
    Ok((v, iterations))
}

/// Whether the violations after the accepted steps so far (in order) show a start stuck
/// hopelessly infeasible ([`PLATEAU_STEPS`]).
pub(super) fn hopeless_plateau(violations: &[f64]) -> bool {
    let n = violations.len();
    if n <= PLATEAU_STEPS {
        return false;
    }
    let (now, then) = (violations[n - 1], violations[n - 1 - PLATEAU_STEPS]);
    now >= HOPELESS_VIOLATION_M && then - now < PLATEAU_RELATIVE * now
}

/// Largest trust region (metres in x and y, radians in yaw).
pub(super) const TRUST_MAX: (f64, f64) = (0.2, 0.8);

/// The trust region after a step taken interior to it follows the motion, this many times the
/// largest component moved, down to [`TRUST_FOLLOW_MIN`]: a subproblem holds only the rows that
/// can become active within its trust region, so a region much larger than the steps SCP takes
/// (which the active constraints limit, not the region) costs rows and solver time for nothing.
const TRUST_FOLLOW: f64 = 4.0;

/// The smallest trust region the following rule sets (metres, radians).
pub(super) const TRUST_FOLLOW_MIN: (f64, f64) = (0.01, 0.04);

/// The trust region after an accepted step with ratio `rho` (actual over predicted merit
/// decrease) that moved the variables by at most `moved_xy` (metres) and `moved_yaw` (radians),
/// extension included: doubled when the step was good and reached half the region in either
/// component, otherwise it follows the motion ([`TRUST_FOLLOW`]) but never grows.
pub(super) fn next_trust_region(
    tr_xy: f64,
    tr_yaw: f64,
    rho: f64,
    moved_xy: f64,
    moved_yaw: f64,
) -> (f64, f64) {
    if rho > 0.75 && (moved_xy >= 0.5 * tr_xy || moved_yaw >= 0.5 * tr_yaw) {
        return (
            (tr_xy * 2.0).min(TRUST_MAX.0),
            (tr_yaw * 2.0).min(TRUST_MAX.1),
        );
    }
    let follow = |tr: f64, moved: f64, min: f64| tr.min((TRUST_FOLLOW * moved).max(min));
    (
        follow(tr_xy, moved_xy, TRUST_FOLLOW_MIN.0),
        follow(tr_yaw, moved_yaw, TRUST_FOLLOW_MIN.1),
    )
}

/// Each moving circle's centre and its Jacobian at the linearisation point.
type Centers = [(DVec2, Vec<(usize, DVec2)>)];

/// A linearised constraint `g + ∇g·Δ ≤ σ`: (∇g sparse, g).
type Row = (Vec<(usize, f64)>, f64);

/// A disk `|d + J_d Δ| ≤ r (+ τ)` on the linearised centres: (d, J_d, r).
type Disk = (DVec2, Vec<(usize, DVec2)>, f64);

/// The subproblem's objective model in the step Δ: `constant + qᵀΔ + ½ ΔᵀPΔ`.
struct Quadratic {
    /// P, dense, row-major (nv × nv).
    pd: Vec<f64>,
    /// q.
    q: Vec<f64>,
    /// The constant.
    constant: f64,
}

/// One convex subproblem: returns the step and the model merit at that step.
fn solve_subproblem(
    model: &PlacementModel,
    v: &[f64],
    tr_xy: f64,
    tr_yaw: f64,
    mu: f64,
) -> Result<(Vec<f64>, f64), PlacementError> {
    let centers: Vec<(DVec2, Vec<(usize, DVec2)>)> = (0..model.moving.len())
        .map(|i| model.center_jac(i, v))
        .collect();
    let quad = objective_model(model, &centers);
    // How far any point of each moving object's bodies can move within the trust region: a
    // bound on |J Δ| (the centre's motion plus each turn times the bodies' extent about the
    // centre). A linearised row whose value plus the motions of its bodies stays negative
    // cannot become active in this subproblem and is left out (the merit and the final check
    // still see every constraint).
    let motion_m: Vec<f64> = centers
        .iter()
        .zip(&model.moving)
        .map(|((_, jac), m)| {
            let centre: f64 = jac
                .iter()
                .map(|&(col, d)| d.length() * if col % 3 == 2 { tr_yaw } else { tr_xy })
                .sum();
            let extent = m
                .zone_m
                .iter()
                .map(|z| (*z - m.authored_m).length())
                .fold(m.radius_m, f64::max);
            centre + extent * tr_yaw * m.chain.len() as f64
        })
        .collect();
    let rows = linear_rows(model, v, &centers, &motion_m);
    let disks = near_disks(model, &centers, &motion_m);
    let step = try_solve_convex(
        model.num_variables,
        &quad,
        &rows,
        &disks,
        (tr_xy, tr_yaw),
        mu,
    )?;
    // Model merit at the step, evaluated exactly (not from the solver's objective, which is only
    // as accurate as its tolerances): objective model + μ Σ linearised violations.
    let nv = model.num_variables;
    let mut model_merit = quad.constant;
    for a in 0..nv {
        model_merit += quad.q[a] * step[a];
        for b in 0..nv {
            model_merit += 0.5 * step[a] * quad.pd[a * nv + b] * step[b];
        }
    }
    for (grad, g) in &rows {
        let lin = g + grad.iter().map(|&(c, x)| x * step[c]).sum::<f64>();
        model_merit += mu * lin.max(0.0);
    }
    for (d, jd, r) in &disks {
        let moved = *d + jd.iter().map(|&(c, j)| j * step[c]).sum::<DVec2>();
        model_merit += mu * (moved.length() - r).max(0.0);
    }
    Ok((step, model_merit))
}

/// Centre of a circle at the linearisation point.
fn circle_at(centers: &Centers, c: &Circle) -> DVec2 {
    match *c {
        Circle::Moving(i) => centers[i].0,
        Circle::Fixed(p) => p,
    }
}

/// Jacobian of a circle's centre (empty for a fixed one).
fn circle_jac<'c>(centers: &'c Centers, c: &Circle) -> &'c [(usize, DVec2)] {
    match *c {
        Circle::Moving(i) => &centers[i].1,
        Circle::Fixed(_) => &[],
    }
}

/// How far a circle's centre can move within the trust region (0 for a fixed one).
fn circle_motion(motion_m: &[f64], c: &Circle) -> f64 {
    match *c {
        Circle::Moving(i) => motion_m[i],
        Circle::Fixed(_) => 0.0,
    }
}

/// The Gauss–Newton model of the objective: `Σ w |c + JΔ − target|²` for travel and comfort
/// targets, plus the positive part of each yaw's curvature and a small regularisation.
fn objective_model(model: &PlacementModel, centers: &Centers) -> Quadratic {
    let nv = model.num_variables;
    let mut pd = vec![0.0; nv * nv];
    let mut q = vec![0.0; nv];
    let mut constant = 0.0;
    for (i, (c, jac)) in centers.iter().enumerate() {
        let rel = *c - model.base_m;
        let dir = if rel.length() > 1e-9 {
            rel / rel.length()
        } else {
            DVec2::X
        };
        let comfort_target = model.base_m + dir * model.comfort_radius_m;
        for (target, w) in [
            (model.moving[i].start_m, 1.0),
            (comfort_target, model.comfort_weight),
        ] {
            let e = *c - target;
            constant += w * e.length_squared();
            for &(a, ja) in jac {
                q[a] += 2.0 * w * ja.dot(e);
                for &(b, jb) in jac {
                    pd[a * nv + b] += 2.0 * w * ja.dot(jb);
                }
            }
        }
    }
    {
        // The positive part of the objective's curvature in each yaw that Gauss–Newton leaves
        // out: Σ 2 w e · ∂²c/∂θ² (travel term), so that the model does not overshoot turns.
        // Exact: through a level p ↦ pivot + t + R(θ)(p − pivot), ∂c/∂θ is the outer levels'
        // rotation of ⊥(R(θ)(p − pivot)) and ∂²c/∂θ² that of −R(θ)(p − pivot): ⊥ of ∂c/∂θ.
        let mut extra = vec![0.0; nv];
        for (i, (c, jac)) in centers.iter().enumerate() {
            let e = *c - model.moving[i].start_m;
            for &(col, d) in jac.iter().filter(|(col, _)| col % 3 == 2) {
                extra[col] += 2.0 * e.dot(d.perp());
            }
        }
        for col in 0..nv {
            if extra[col] > 0.0 {
                pd[col * nv + col] += extra[col];
            }
        }
    }
    for a in 0..nv {
        pd[a * nv + a] += 1e-6;
    }
    Quadratic { pd, q, constant }
}

/// Linearised constraints `g + ∇g·Δ ≤ σ`, only those that are near active: separations (the
/// signed distance between two outlines, linearised at its witness points along its normal:
/// exact where the witnesses are unique) and each outline vertex's table bounds.
fn linear_rows(model: &PlacementModel, v: &[f64], centers: &Centers, motion_m: &[f64]) -> Vec<Row> {
    let motions = model.motions(v);
    let cs: Vec<DVec2> = centers.iter().map(|c| c.0).collect();
    let body_motion = |b: &Body| match b {
        Body::Outline(i) | Body::Zone(i) => motion_m[*i],
        Body::Fixed(_) => 0.0,
    };
    let mut rows: Vec<Row> = Vec::new();
    for s in &model.separations {
        let (ca, ra) = model.bounding_circle(&s.a, &cs, &motions);
        let (cb, rb) = model.bounding_circle(&s.b, &cs, &motions);
        let apart = (ca - cb).length() - ra - rb;
        if apart > s.gap_m + 0.4f64.min(body_motion(&s.a) + body_motion(&s.b)) {
            continue;
        }
        let c = model.contact(s, &motions);
        let mut grad: Vec<(usize, f64)> = Vec::new();
        for (body, point, sign) in [(&s.a, c.point_a, 1.0), (&s.b, c.point_b, -1.0)] {
            if let Body::Outline(i) | Body::Zone(i) = *body {
                // g = gap − n·(p_b − p_a): ∂g = n·∂p_a − n·∂p_b.
                for (col, d) in model.point_jac(i, point, v) {
                    match grad.iter_mut().find(|e| e.0 == col) {
                        Some(e) => e.1 += sign * c.normal.dot(d),
                        None => grad.push((col, sign * c.normal.dot(d))),
                    }
                }
            }
        }
        rows.push((grad, s.gap_m - c.distance_m));
    }
    for (i, m) in model.moving.iter().enumerate() {
        let near = -(0.3f64.min(motion_m[i]));
        for &p in &m.outline_m {
            let q = motions[i].apply(p);
            let mut jac: Option<Vec<(usize, DVec2)>> = None;
            for (sign, axis, bound) in [
                (-1.0, 0, model.table_min_m.x),
                (1.0, 0, model.table_max_m.x),
                (-1.0, 1, model.table_min_m.y),
                (1.0, 1, model.table_max_m.y),
            ] {
                let cv = if axis == 0 { q.x } else { q.y };
                let g = sign * (cv - bound);
                if g < near {
                    continue;
                }
                let jac = jac.get_or_insert_with(|| model.point_jac(i, q, v));
                let grad: Vec<(usize, f64)> = jac
                    .iter()
                    .map(|&(col, d)| (col, sign * if axis == 0 { d.x } else { d.y }))
                    .collect();
                rows.push((grad, g));
            }
        }
    }
    rows
}

/// Disks as second-order cones `|d + J_d Δ| ≤ r (+ τ)` on the linearised centres (exact in
/// the centres, so steps along a circle's edge are not misjudged): reach of each moving circle
/// and each containment that can become active within the trust region.
fn near_disks(model: &PlacementModel, centers: &Centers, motion_m: &[f64]) -> Vec<Disk> {
    let mut disks: Vec<Disk> = Vec::new();
    for (i, (c, jac)) in centers.iter().enumerate() {
        let d = *c - model.base_m;
        let reach = model.moving[i].reach_max_m;
        if d.length() + motion_m[i] < reach {
            continue;
        }
        disks.push((d, jac.clone(), reach));
    }
    for k in &model.containments {
        let (ca, ja) = (centers[k.object].0, &centers[k.object].1);
        let (cb, jb) = (
            circle_at(centers, &k.support),
            circle_jac(centers, &k.support),
        );
        let dist = (ca - cb).length();
        if dist - k.radius_m + motion_m[k.object] + circle_motion(motion_m, &k.support) < 0.0 {
            continue;
        }
        let mut jd: Vec<(usize, DVec2)> = ja.to_vec();
        for &(col, d) in jb {
            match jd.iter_mut().find(|e| e.0 == col) {
                Some(e) => e.1 -= d,
                None => jd.push((col, -d)),
            }
        }
        disks.push((ca - cb, jd, k.radius_m));
    }
    disks
}

/// The convex subproblem in Clarabel's form: `min ½xᵀPx + qᵀx` s.t. `Ax + s = b`, `s ∈ cones`.
struct ConvexProgram {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

/// The step Δ of the convex subproblem with the objective model, the rows, the disks and the
/// box trust region `tr` (metres, radians).
fn try_solve_convex(
    nv: usize,
    quad: &Quadratic,
    rows: &[Row],
    disks: &[Disk],
    tr: (f64, f64),
    mu: f64,
) -> Result<Vec<f64>, PlacementError> {
    let program = convex_program(nv, quad, rows, disks, tr, mu);
    // Loose tolerances and no iterative refinement first (the step only has to be good, its
    // merit is evaluated exactly by the caller); Clarabel's defaults if that does not solve.
    let fast = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-6,
        tol_gap_rel: 1e-6,
        tol_feas: 1e-6,
        iterative_refinement_enable: false,
        ..DefaultSettings::default()
    };
    let careful = DefaultSettings::<f64> {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut status = SolverStatus::Unsolved;
    for settings in [fast, careful] {
        let ConvexProgram { p, q, a, b, cones } = &program;
        let mut solver = DefaultSolver::new(p, q, a, b, cones, settings)
            .map_err(|e| PlacementError::Solver(format!("{e:?}")))?;
        solver.solve();
        status = solver.solution.status;
        if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            let x = std::mem::take(&mut solver.solution.x);
            return Ok(x[..nv].to_vec());
        }
    }
    Err(PlacementError::Solver(format!(
        "Clarabel status {status:?}"
    )))
}

/// Builds the convex program. Only rows that are violated at Δ = 0 get an L1 slack σ; the
/// others are kept exactly (the subproblem stays feasible: Δ = 0 meets them); likewise only
/// disks violated at Δ = 0 get a slack τ. Variables: Δ (nv), σ, τ.
fn convex_program(
    nv: usize,
    quad: &Quadratic,
    rows: &[Row],
    disks: &[Disk],
    (tr_xy, tr_yaw): (f64, f64),
    mu: f64,
) -> ConvexProgram {
    let mut slack_of = vec![None; rows.len()];
    let mut nl = 0;
    for (k, (_, g)) in rows.iter().enumerate() {
        if *g > 0.0 {
            slack_of[k] = Some(nl);
            nl += 1;
        }
    }
    let mut tau_of = vec![None; disks.len()];
    let mut nd = 0;
    for (k, (d, _, r)) in disks.iter().enumerate() {
        if d.length() > *r {
            tau_of[k] = Some(nl + nd);
            nd += 1;
        }
    }
    let nx = nv + nl + nd;
    let (mut ti, mut tj, mut tv) = (Vec::new(), Vec::new(), Vec::new());
    for a in 0..nv {
        for b in a..nv {
            let val = quad.pd[a * nv + b];
            if val != 0.0 {
                ti.push(a);
                tj.push(b);
                tv.push(val);
            }
        }
    }
    let p_mat = CscMatrix::new_from_triplets(nx, nx, ti, tj, tv);
    let mut qv = quad.q.clone();
    qv.extend(std::iter::repeat_n(mu, nl + nd));
    let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut row = 0;
    for (k, (grad, g)) in rows.iter().enumerate() {
        for &(col, val) in grad {
            ai.push(row);
            aj.push(col);
            av.push(val);
        }
        if let Some(j) = slack_of[k] {
            ai.push(row);
            aj.push(nv + j);
            av.push(-1.0);
        }
        b.push(-g);
        row += 1;
    }
    for k in 0..(nl + nd) {
        ai.push(row);
        aj.push(nv + k);
        av.push(-1.0);
        b.push(0.0);
        row += 1;
    }
    for col in 0..nv {
        let tr = if col % 3 == 2 { tr_yaw } else { tr_xy };
        ai.push(row);
        aj.push(col);
        av.push(1.0);
        b.push(tr);
        row += 1;
        ai.push(row);
        aj.push(col);
        av.push(-1.0);
        b.push(tr);
        row += 1;
    }
    let n_nonneg = row;
    let mut cones: Vec<SupportedConeT<f64>> = vec![NonnegativeConeT(n_nonneg)];
    for (k, (d, jd, r)) in disks.iter().enumerate() {
        // (r + τ, d + J_d Δ) ∈ SOC
        if let Some(t) = tau_of[k] {
            ai.push(row);
            aj.push(nv + t);
            av.push(-1.0);
        }
        b.push(*r);
        row += 1;
        for (axis, val) in [(0, d.x), (1, d.y)] {
            for &(col, j) in jd {
                ai.push(row);
                aj.push(col);
                av.push(-(if axis == 0 { j.x } else { j.y }));
            }
            b.push(val);
            row += 1;
        }
        cones.push(SecondOrderConeT(3));
    }
    let a_mat = CscMatrix::new_from_triplets(row, nx, ai, aj, av);
    ConvexProgram {
        p: p_mat,
        q: qv,
        a: a_mat,
        b,
        cones,
    }
}
