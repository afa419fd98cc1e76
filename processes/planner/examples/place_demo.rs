//! Places a random spec and prints the result.
#![allow(clippy::unwrap_used)]
use tandem_planner::placement::{try_place, PlacementOptions};
use tandem_planner::synth::{random_problem, SynthOptions};

fn main() {
    let seed: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let n: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let p = random_problem(
        seed,
        &SynthOptions {
            relative_groups: n,
            nested: true,
            absolute_groups: 2,
            obstacles: 1,
        },
    );
    let t = std::time::Instant::now();
    let r = try_place(&p, &PlacementOptions::default());
    let dt = t.elapsed();
    match r {
        Ok(pl) => println!(
            "iters {} obj {:.5} viol {:.2e} in {:?}",
            pl.iterations, pl.objective, pl.max_violation_m, dt
        ),
        Err(e) => println!("error: {e} in {dt:?}"),
    }
}
