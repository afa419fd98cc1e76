//! Times `try_place` on the placement instances of `bench-placement` (same seeds and options)
//! and prints objective, violation, iterations and milliseconds per instance, so that the
//! placement can be tuned without building tandem-tools.
//! Usage: `place_bench [SIZES,...] [SEEDS] [REPS]` (defaults: 5,10,15,20,30 3 1).
use tandem_planner::placement::{try_build_model, try_place, PlacementOptions};
use tandem_planner::synth::{random_problem, SynthOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sizes: Vec<usize> = args
        .get(1)
        .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![5, 10, 15, 20, 30]);
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let opts = PlacementOptions::default();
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
            let seps = try_build_model(&problem, &opts)
                .map(|m| m.separations.len())
                .unwrap_or(0);
            let mut times = Vec::new();
            let mut line = String::new();
            for _ in 0..reps.max(1) {
                let t = std::time::Instant::now();
                let r = try_place(&problem, &opts);
                times.push(t.elapsed().as_secs_f64() * 1e3);
                line = match r {
                    Ok(p) => format!(
                        "obj {:.5} viol_mm {:.3} iters {}",
                        p.objective,
                        p.max_violation_m * 1e3,
                        p.iterations
                    ),
                    Err(e) => format!("error: {e}"),
                };
            }
            times.sort_by(f64::total_cmp);
            println!(
                "place-g{groups}-s{seed} seps {seps} ms {:.1} {line}",
                times[times.len() / 2]
            );
        }
    }
}
