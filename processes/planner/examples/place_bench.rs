//! Times `try_place` on the placement instances of `bench-placement` (same seeds, options and
//! timing: median of `REPS` runs of `try_place` end to end) and prints objective, violation,
//! iterations and milliseconds per instance, so that the placement can be tuned without building
//! tandem-tools (and its Rerun SDK).
//!
//! Usage: `place_bench [SIZES,...] [SEEDS] [REPS] [DRAKE_DIR]` (defaults: 5,10,15,20,30 3 1).
//! With `DRAKE_DIR` it also does bench-placement's placement half: it writes each instance as
//! bench-placement does (`NAME.placement.json`: the model and the `START_GUESSES` start guesses),
//! runs `python3 tools/peers/drake_placement.py DRAKE_DIR` (run from the repository root), scores
//! Drake's answers with our evaluator exactly as bench-placement does (the first feasible start,
//! else the least violating; Drake's time is the sum of its `Solve()` times over the starts it
//! tried) and prints bench-placement's markdown table and summary line.
use serde::{Deserialize, Serialize};
use tandem_planner::placement::{
    start_guess, try_build_model, try_place, PlacementModel, PlacementOptions, START_GUESSES,
};
use tandem_planner::synth::{random_problem, SynthOptions};

#[derive(Serialize)]
struct PlacementInstance<'a> {
    name: String,
    relative_groups: usize,
    model: &'a PlacementModel,
    starts: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct DrakeResult {
    name: String,
    solver: String,
    build_ms: f64,
    attempts: Vec<DrakeAttempt>,
}

#[derive(Deserialize)]
struct DrakeAttempt {
    status: String,
    solve_ms: f64,
    variables: Vec<f64>,
}

struct Ours {
    name: String,
    groups: usize,
    model: PlacementModel,
    result: Result<Vec<f64>, String>,
    ms: f64,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.get(xs.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let sizes: Vec<usize> = args
        .get(1)
        .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![5, 10, 15, 20, 30]);
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let drake_dir = args.get(4).map(std::path::PathBuf::from);
    if let Some(d) = &drake_dir {
        std::fs::create_dir_all(d)?;
    }
    let opts = PlacementOptions::default();
    let mut ours = Vec::new();
    for &groups in &sizes {
        for seed in 0..seeds {
            let problem = random_problem(
                1000 * groups as u64 + seed,
                &SynthOptions {
                    relative_groups: groups,
                    nested: seed % 2 == 0,
                    absolute_groups: 2,
                    obstacles: 1,
                },
            );
            let model = try_build_model(&problem, &opts)?;
            let name = format!("place-g{groups}-s{seed}");
            if let Some(d) = &drake_dir {
                let inst = PlacementInstance {
                    name: name.clone(),
                    relative_groups: model.variable_groups.len(),
                    model: &model,
                    starts: (0..START_GUESSES).map(|k| start_guess(&model, k)).collect(),
                };
                std::fs::write(
                    d.join(format!("{name}.placement.json")),
                    serde_json::to_vec(&inst)?,
                )?;
            }
            let mut times = Vec::new();
            let mut result = Err(String::new());
            let mut line = String::new();
            for _ in 0..reps.max(1) {
                let t = std::time::Instant::now();
                let r = try_place(&problem, &opts);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                line = match &r {
                    Ok(p) => format!(
                        "obj {:.5} viol_mm {:.3} iters {}",
                        p.objective,
                        p.max_violation_m * 1e3,
                        p.iterations
                    ),
                    Err(e) => format!("error: {e}"),
                };
                result = r.map(|p| p.variables).map_err(|e| e.to_string());
            }
            let ms = median(times);
            eprintln!("{name} seps {} ms {ms:.1} {line}", model.separations.len());
            ours.push(Ours {
                name,
                groups: model.variable_groups.len(),
                model,
                result,
                ms,
            });
        }
    }
    let Some(dir) = drake_dir else {
        return Ok(());
    };
    let status = std::process::Command::new("python3")
        .arg("tools/peers/drake_placement.py")
        .arg(&dir)
        .status()?;
    if !status.success() {
        return Err(format!("drake_placement.py failed ({status})").into());
    }
    let drake: Vec<DrakeResult> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("drake_results.json"))?)?;
    let tol = opts.tolerance_m;
    println!(
        "#### Placement: ours (SCP + Clarabel) vs Drake ({})",
        drake.first().map(|r| r.solver.clone()).unwrap_or_default()
    );
    println!(
        "| instance | rel. groups | seps | ours obj (m²) | ours ms | ours viol (mm) | Drake obj (m²) | Drake solve ms | Drake viol (mm) | Drake status | obj ours/Drake | Drake ms / ours ms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut ratios, mut speedups) = (Vec::new(), Vec::new());
    let (mut both_feasible, mut ours_ok, mut drake_ok) = (0, 0, 0);
    for o in &ours {
        let (oo, ov) = match &o.result {
            Ok(v) => (o.model.objective(v), o.model.max_violation(v).0),
            Err(_) => (f64::NAN, f64::NAN),
        };
        let d = drake
            .iter()
            .find(|d| d.name == o.name)
            .ok_or_else(|| format!("Drake wrote no result for {}", o.name))?;
        let scored: Vec<(f64, f64)> = d
            .attempts
            .iter()
            .map(|a| {
                if a.variables.len() == o.model.num_variables {
                    (
                        o.model.objective(&a.variables),
                        o.model.max_violation(&a.variables).0,
                    )
                } else {
                    (f64::NAN, f64::INFINITY)
                }
            })
            .collect();
        let pick = scored
            .iter()
            .position(|s| s.1 <= tol)
            .or_else(|| (0..scored.len()).min_by(|&a, &b| scored[a].1.total_cmp(&scored[b].1)))
            .unwrap_or(0);
        let (dob, dv) = scored.get(pick).copied().unwrap_or((f64::NAN, f64::NAN));
        let d_status = d
            .attempts
            .get(pick)
            .map(|a| format!("{} (start {pick} of {} tried)", a.status, d.attempts.len()))
            .unwrap_or_else(|| "no attempt".into());
        let d_ms: f64 = d.attempts.iter().map(|a| a.solve_ms).sum();
        let (of, df) = (ov <= tol, dv <= tol);
        ours_ok += usize::from(of);
        drake_ok += usize::from(df);
        let ratio = oo / dob;
        let speed = d_ms / o.ms;
        if of && df {
            both_feasible += 1;
            ratios.push(ratio);
        }
        speedups.push(speed);
        let err = match &o.result {
            Err(e) => format!(" (ours failed: {e})"),
            Ok(_) => String::new(),
        };
        println!(
            "| {} | {} | {} | {:.5} | {:.2} | {:.3} | {:.5} | {:.1} | {:.3} | {} | {:.4} | {:.1}×{} |",
            o.name,
            o.groups,
            o.model.separations.len(),
            oo,
            o.ms,
            ov * 1e3,
            dob,
            d_ms,
            dv * 1e3,
            d_status,
            ratio,
            speed,
            err
        );
    }
    ratios.sort_by(f64::total_cmp);
    speedups.sort_by(f64::total_cmp);
    println!(
        "\nfeasible (viol ≤ {:.0} mm): ours {ours_ok}/{n}, Drake {drake_ok}/{n}; over the {both_feasible} instances both solved: \
         objective ours/Drake median {:.4}, worst {:.4}; within 1 %: {}/{both_feasible}. Speed (Drake solve ms / ours ms): median {:.1}×, min {:.1}×. \
         Drake model build (Python, not in the ratio): median {:.0} ms.",
        tol * 1e3,
        ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN),
        ratios.last().copied().unwrap_or(f64::NAN),
        ratios.iter().filter(|&&r| r <= 1.01).count(),
        speedups.get(speedups.len() / 2).copied().unwrap_or(f64::NAN),
        speedups.first().copied().unwrap_or(f64::NAN),
        median(drake.iter().map(|d| d.build_ms).collect()),
        n = ours.len(),
    );
    Ok(())
}
