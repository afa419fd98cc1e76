//! Placement against Drake and group order against OR-Tools, side by side on the same instances.
//!
//! Placement, two families (`--families`):
//! - `random`: the seeded instances of `tandem_planner::synth::placement_bench_problem` with 5,
//!   10, 15, 20 and 30 root relative groups (plus, on even seeds, the nested plate hierarchy:
//!   two more relative groups), two absolute groups and one obstacle;
//! - `tight`: `tandem_planner::synth::tight_problem`, plates / shafts / gears / mixed parts
//!   (`--kinds`) in 1–3-part groups that start in a staging strip on one half of the table and
//!   must go to the other half, sized to `--table-factor` (default: each kind's
//!   `TightKind::table_factor`) times the parts' footprint area: too small for the first
//!   release's circle model. Each is also placed once with `Footprints::Circles` (not timed),
//!   reported in the "circle model" column.
//!
//! All placements use the default `PlacementOptions` with the UR5's fingers
//! (`Fingers::of_robot(UR5, 0.01)`), for ours and in the model the peer reads. Each
//! instance's [`PlacementModel`] (variables, chains, outlines and finger zones, every
//! separation / containment / reach / table constraint, comfort radius and weight) and the
//! start guesses `try_place` tries in order are written as JSON; ours (`try_place`, timed end
//! to end, the median of `--reps`) runs here, then `tools/peers/drake_placement.py` poses the
//! identical nonlinear program in Drake's MathematicalProgram (SNOPT) as a Drake user would
//! for speed (numpy evaluators with analytic gradients and declared sparsity, a separating line
//! per separation), from the same initial guesses in the same order, stopping at the first
//! success as ours does, SNOPT's major iterations capped at ours' SCP iteration cap. The peer is
//! one long-lived Python process, warmed up (untimed) on a one-start, three-iteration copy of
//! the first instance; ours and Drake alternate instance by instance. Both solutions are scored
//! by ONE evaluator, ours (`PlacementModel::objective` and `max_violation`), on the returned
//! variables; ratios are taken only over the instances both solve. `--drake-max-groups N`
//! leaves instances of more than N root relative groups to ours alone (SNOPT takes minutes
//! there).
//!
//! Order: seeded random open-path TSPs over 4–16 group centroids in the robot's reach with a
//! random precedence DAG; ours (`try_tsp_order`: Held–Karp up to 12, heuristic beyond) against
//! the CP-SAT optimum (`tools/peers/ortools_order.py`) on the same cost matrix and precedence.
//!
//! `cargo run --release -p tandem-bench --bin bench-placement -- [--seeds N] [--sizes 5,10]
//! [--families random,tight] [--kinds plates,gears] [--table-factor F] [--drake-max-groups N]
//! [--out DIR] [--ours-only] [--smoke]` (`--ours-only`: time ours and print its table, no
//! peers; `--smoke`: one 5-group random instance and order instances of 4 and 8 visits, with
//! the peers, failing unless ours is feasible and within 1 % of Drake's objective and our exact
//! orders equal the CP-SAT optimum; run by the test suite).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Parser;
use glam::DVec3;
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tandem_planner::order::{path_length_m, respects, try_tsp_order, EXACT_TSP_MAX};
use tandem_planner::placement::{
    start_guess, try_build_model, try_place, Fingers, Footprints, PlacementModel, PlacementOptions,
    START_GUESSES,
};
use tandem_planner::synth::{
    placement_bench_name, placement_bench_problem, tight_name, tight_problem, TightKind,
    PLACEMENT_BENCH_SIZES, TIGHT_KINDS,
};
use tandem_robot::problem::PlanningProblem;
use tandem_robot::{Kinematics, RobotModel};

#[derive(Parser)]
#[command(about = "Placement vs Drake and order vs OR-Tools on the same instances")]
struct Args {
    /// Seeds per placement size.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Seeds per order size.
    #[arg(long, default_value_t = 3)]
    order_seeds: u64,
    /// Where instances and peer results are written (default: a fresh temporary directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Python interpreter with pydrake and ortools.
    #[arg(long, default_value = "python3")]
    python: String,
    /// Timed repetitions of ours per placement instance (the median is reported).
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Root relative-group counts of the placement instances.
    #[arg(long, value_delimiter = ',', default_values_t = PLACEMENT_BENCH_SIZES)]
    sizes: Vec<usize>,
    /// Time ours only (placement and order) and print its placement table; run no peer.
    #[arg(long)]
    ours_only: bool,
    /// Placement families: `random` (synth::placement_bench_problem) and `tight`
    /// (synth::tight_problem).
    #[arg(long, value_delimiter = ',', default_values_t = [String::from("random"), String::from("tight")])]
    families: Vec<String>,
    /// Part kinds of the tight family: plates, shafts, gears, mixed.
    #[arg(long, value_delimiter = ',', default_values_t = TIGHT_KINDS.map(|k| k.name().to_string()))]
    kinds: Vec<String>,
    /// Placement area of the tight family's table as a multiple of the parts' footprint area
    /// (default: each part's kind's own, TightKind::table_factor).
    #[arg(long)]
    table_factor: Option<f64>,
    /// Run Drake only on instances of at most this many root relative groups (ours runs on all).
    #[arg(long)]
    drake_max_groups: Option<usize>,
    /// Tiny sizes, every check enforced (seconds; the test suite runs it).
    #[arg(long)]
    smoke: bool,
}
const ORDER_SIZES: [usize; 7] = [4, 6, 8, 10, 12, 14, 16];

/// One placement instance as the Drake peer reads it.
#[derive(Serialize)]
struct PlacementInstance<'a> {
    name: String,
    relative_groups: usize,
    model: &'a PlacementModel,
    /// The initial guesses `try_place` tries in order ([`start_guess`]).
    starts: Vec<Vec<f64>>,
    /// Ours' iteration cap per start (`PlacementOptions::max_iterations`): SNOPT's major
    /// iterations limit.
    max_iterations: usize,
}

/// What the Drake peer writes back per instance.
#[derive(Deserialize)]
struct DrakeResult {
    name: String,
    solver: String,
    build_ms: f64,
    /// Rows of its program (separating-line rows, containments, reach, table) and decision
    /// variables (placement and lines).
    #[serde(default)]
    rows: usize,
    #[serde(default)]
    decision_variables: usize,
    /// One per start tried, in order; the peer stops at the first the solver calls a success.
    attempts: Vec<DrakeAttempt>,
}

#[derive(Deserialize)]
struct DrakeAttempt {
    status: String,
    solve_ms: f64,
    /// Initialising the separating lines at the start (not in `solve_ms`).
    #[serde(default)]
    init_ms: f64,
    /// Cost evaluations (and those with gradients) SNOPT asked for.
    evaluations: u64,
    gradient_evaluations: u64,
    variables: Vec<f64>,
}

/// The Drake peer: one Python process answering one instance per line.
struct DrakePeer {
    child: std::process::Child,
    stdin: std::process::ChildStdin,
    stdout: std::io::BufReader<std::process::ChildStdout>,
}

impl DrakePeer {
    fn start(python: &str, script: &Path) -> Result<DrakePeer> {
        let mut child = Command::new(python)
            .arg(script)
            .arg("--serve")
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {python} {}", script.display()))?;
        let stdin = child.stdin.take().context("peer stdin")?;
        let stdout = std::io::BufReader::new(child.stdout.take().context("peer stdout")?);
        Ok(DrakePeer { child, stdin, stdout })
    }

    fn ask(&mut self, line: &str) -> Result<String> {
        use std::io::{BufRead, Write};
        writeln!(self.stdin, "{line}")?;
        self.stdin.flush()?;
        let mut answer = String::new();
        if self.stdout.read_line(&mut answer)? == 0 {
            bail!("the Drake peer stopped (bash tools/setup.sh installs drake==1.51.1)");
        }
        Ok(answer)
    }

    fn solve(&mut self, path: &Path) -> Result<DrakeResult> {
        let answer = self.ask(&path.display().to_string())?;
        serde_json::from_str(&answer).with_context(|| format!("the Drake peer's answer: {answer}"))
    }
}

impl Drop for DrakePeer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One order instance as the OR-Tools peer reads it.
#[derive(Serialize)]
struct OrderInstance {
    name: String,
    n: usize,
    /// `cost_m[0][j + 1]`: start to visit j; `cost_m[i + 1][j + 1]`: visit i to visit j.
    cost_m: Vec<Vec<f64>>,
    /// (a, b): visit a before visit b.
    before: Vec<(usize, usize)>,
}

/// What the OR-Tools peer writes back per instance.
#[derive(Deserialize)]
struct OrToolsResult {
    name: String,
    status: String,
    solve_ms: f64,
    order: Vec<usize>,
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs.get(xs.len() / 2).copied().unwrap_or(f64::NAN)
}

fn run_peer(python: &str, script: &Path, dir: &Path) -> Result<()> {
    let status = Command::new(python)
        .arg(script)
        .arg(dir)
        .status()
        .with_context(|| format!("starting {python} {}", script.display()))?;
    if !status.success() {
        bail!(
            "{} failed ({status}); install the peers with `pip install drake ortools`",
            script.display()
        );
    }
    Ok(())
}

fn bar(len: u64, msg: &'static str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(msg);
    pb
}

struct OursPlacement {
    name: String,
    /// Family (`random` or `tight-KIND`).
    family: String,
    groups: usize,
    model: PlacementModel,
    result: Result<(Vec<f64>, usize), String>,
    ms: f64,
    /// The tight family: the table (parts' footprint area, placement area, circles' area) and
    /// what the circle model made of it.
    tight: Option<TightNote>,
    /// Drake's answer on the same instance, solved right after ours (none: not asked,
    /// `--drake-max-groups`).
    drake: Option<DrakeResult>,
}

struct TightNote {
    parts_m2: f64,
    placement_m2: f64,
    /// Of `placement_m2`, what the staging strip leaves free.
    free_m2: f64,
    circles_m2: f64,
    /// The circle model's verdict: Ok(violation) when it placed everything, Err(message).
    circles: Result<f64, String>,
}

/// One placement instance to run.
struct Case {
    name: String,
    family: String,
    size: usize,
    problem: PlanningProblem,
    tight: Option<(f64, f64, f64, f64)>,
}

/// The placement options of every run: the defaults with the UR5's fingers (1 cm margin).
fn placement_options() -> Result<PlacementOptions> {
    Ok(PlacementOptions {
        fingers: Fingers::of_robot(&RobotModel::try_ur5()?, 0.01),
        ..PlacementOptions::default()
    })
}

/// The instances of the families asked for; the tight instances that do not fit in the
/// robot's reach are listed in `skipped`.
fn placement_cases(args: &Args, skipped: &mut Vec<String>) -> Result<Vec<Case>> {
    let mut cases = Vec::new();
    for family in &args.families {
        match family.as_str() {
            "random" => {
                for &groups in &args.sizes {
                    for seed in 0..args.seeds {
                        cases.push(Case {
                            name: placement_bench_name(groups, seed),
                            family: "random".into(),
                            size: groups,
                            problem: placement_bench_problem(groups, seed),
                            tight: None,
                        });
                    }
                }
            }
            "tight" => {
                for kind in &args.kinds {
                    let kind = TightKind::from_name(kind)
                        .with_context(|| format!("--kinds: no kind {kind:?} (plates, shafts, gears, mixed)"))?;
                    for &groups in &args.sizes {
                        for seed in 0..args.seeds {
                            let name = tight_name(kind, groups, seed);
                            match tight_problem(kind, groups, seed, args.table_factor) {
                                Ok(t) => cases.push(Case {
                                    name,
                                    family: format!("tight-{}", kind.name()),
                                    size: groups,
                                    problem: t.problem,
                                    tight: Some((t.parts_area_m2, t.placement_area_m2, t.circles_area_m2, t.staging_free_m2)),
                                }),
                                Err(why) => skipped.push(format!("{name}: does not fit the UR5's reach (0.25–0.7 m): {why}")),
                            }
                        }
                    }
                }
            }
            other => bail!("--families: no family {other:?} (random, tight)"),
        }
    }
    Ok(cases)
}

fn placement_instances(
    args: &Args,
    dir: &Path,
    mut peer: Option<&mut DrakePeer>,
    skipped: &mut Vec<String>,
) -> Result<Vec<OursPlacement>> {
    let opts = placement_options()?;
    let circles = PlacementOptions { footprints: Footprints::Circles, ..opts.clone() };
    let cases = placement_cases(args, skipped)?;
    let pb = bar(cases.len() as u64, if peer.is_some() { "placement (ours, then Drake)" } else { "placement (ours)" });
    let mut out = Vec::new();
    let mut warmed_up = false;
    for case in cases {
        let problem = &case.problem;
        let model = try_build_model(problem, &opts)?;
        let name = case.name.clone();
        let starts: Vec<Vec<f64>> = (0..START_GUESSES).map(|k| start_guess(&model, k)).collect();
        let path = dir.join(format!("{name}.placement.json"));
        let inst = PlacementInstance {
            name: name.clone(),
            relative_groups: model.variable_groups.len(),
            model: &model,
            starts: starts.clone(),
            max_iterations: opts.max_iterations,
        };
        std::fs::write(&path, serde_json::to_vec(&inst)?)?;
        let ask_drake = args.drake_max_groups.is_none_or(|m| case.size <= m);
        if !warmed_up {
            // one untimed solve each: Python's imports and SNOPT's first call (on a one-start,
            // three-iteration copy of this instance), our caches
            if let Some(p) = peer.as_deref_mut() {
                let warm = dir.join("warmup.placement.json");
                let w = PlacementInstance {
                    name: "warmup".into(),
                    relative_groups: inst.relative_groups,
                    model: &model,
                    starts: starts[..1].to_vec(),
                    max_iterations: 3,
                };
                std::fs::write(&warm, serde_json::to_vec(&w)?)?;
                p.ask(&format!("warmup {}", warm.display()))?;
            }
            let _ = try_place(problem, &opts);
            warmed_up = true;
        }
        let mut times = Vec::new();
        let mut result = Err(String::new());
        for _ in 0..args.reps.max(1) {
            let t = Instant::now();
            let r = try_place(problem, &opts);
            times.push(t.elapsed().as_secs_f64() * 1e3);
            result = r.map(|p| (p.variables, p.iterations)).map_err(|e| e.to_string());
        }
        let drake = match peer.as_deref_mut() {
            Some(p) if ask_drake => Some(p.solve(&path)?),
            _ => None,
        };
        let tight = case.tight.map(|(parts_m2, placement_m2, circles_m2, free_m2)| TightNote {
            parts_m2,
            placement_m2,
            circles_m2,
            free_m2,
            circles: try_place(problem, &circles).map(|p| p.max_violation_m).map_err(|e| e.to_string()),
        });
        out.push(OursPlacement {
            name,
            family: case.family,
            groups: model.variable_groups.len(),
            model,
            result,
            ms: median(times),
            tight,
            drake,
        });
        pb.inc(1);
    }
    pb.finish();
    Ok(out)
}

struct OursOrder {
    name: String,
    n: usize,
    edges: usize,
    cost: Vec<Vec<f64>>,
    before: Vec<(usize, usize)>,
    length_m: f64,
    exact: bool,
    ms: f64,
}

/// Length of the open path under a cost matrix with the start as row 0.
fn matrix_length(cost: &[Vec<f64>], order: &[usize]) -> f64 {
    let mut prev = 0;
    let mut sum = 0.0;
    for &v in order {
        sum += cost[prev][v + 1];
        prev = v + 1;
    }
    sum
}

fn order_instances(args: &Args, dir: &Path) -> Result<Vec<OursOrder>> {
    let sizes: &[usize] = if args.smoke { &[4, 8] } else { &ORDER_SIZES };
    let pb = bar(sizes.len() as u64 * args.order_seeds, "order (ours)");
    let mut out = Vec::new();
    // The UR5's home TCP, where `try_plan` starts its tour.
    let robot = RobotModel::try_ur5()?;
    let start = Kinematics::try_new(&robot)?
        .fk_tcp(&robot.home_rad)
        .translation;
    for &n in sizes {
        for seed in 0..args.order_seeds {
            let mut rng = ChaCha8Rng::seed_from_u64(77 * n as u64 + seed);
            // Group centroids on the table within reach (0.3–0.68 m from the base axis).
            let points: Vec<DVec3> = (0..n)
                .map(|_| {
                    let r = rng.random_range(0.3..0.68);
                    let a = rng.random_range(-3.1..3.1f64);
                    DVec3::new(r * a.cos(), r * a.sin(), rng.random_range(0.0..0.08))
                })
                .collect();
            // A random precedence DAG over a random topological order: each later visit
            // depends on an earlier one with probability 0.15 (children before parents,
            // supports before what rests on them).
            let mut topo: Vec<usize> = (0..n).collect();
            for i in (1..n).rev() {
                topo.swap(i, rng.random_range(0..=i));
            }
            let mut before = Vec::new();
            for i in 0..n {
                for j in (i + 1)..n {
                    if rng.random_bool(0.15) {
                        before.push((topo[i], topo[j]));
                    }
                }
            }
            let mut all = vec![start];
            all.extend(&points);
            let cost: Vec<Vec<f64>> = all
                .iter()
                .map(|a| all.iter().map(|b| a.distance(*b)).collect())
                .collect();
            let name = format!("order-n{n}-s{seed}");
            std::fs::write(
                dir.join(format!("{name}.order.json")),
                serde_json::to_vec(&OrderInstance {
                    name: name.clone(),
                    n,
                    cost_m: cost.clone(),
                    before: before.clone(),
                })?,
            )?;
            let t = Instant::now();
            let tour = try_tsp_order(start, &points, &before)?;
            let ms = t.elapsed().as_secs_f64() * 1e3;
            if !respects(&tour.order, &before) {
                bail!("{name}: our order breaks precedence");
            }
            let length_m = path_length_m(start, &points, &tour.order);
            out.push(OursOrder {
                name,
                n,
                edges: before.len(),
                cost,
                before,
                length_m,
                exact: tour.exact,
                ms,
            });
            pb.inc(1);
        }
    }
    pb.finish();
    Ok(out)
}

fn read_results<T: for<'de> Deserialize<'de>>(
    path: &Path,
    key: impl Fn(&T) -> String,
) -> Result<BTreeMap<String, T>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let list: Vec<T> =
        serde_json::from_str(&text).with_context(|| format!("{}", path.display()))?;
    Ok(list.into_iter().map(|r| (key(&r), r)).collect())
}

/// The circle model's verdict on a tight instance, for the tables.
fn circle_cell(o: &OursPlacement, tol: f64) -> String {
    match &o.tight {
        None => "—".into(),
        Some(t) => {
            let head = format!(
                "parts {:.3} m², free {:.3} m² (staging {:.3}), circles {:.3} m²: ",
                t.parts_m2, t.placement_m2, t.free_m2, t.circles_m2
            );
            match &t.circles {
                Ok(v) if *v <= tol => format!("{head}**placed** (viol {:.3} mm)", v * 1e3),
                Ok(v) => format!("{head}infeasible ({:.1} mm)", v * 1e3),
                Err(e) => {
                    // "... is violated by 12.3 mm" is enough for the table
                    let short = e.rsplit(" is violated by ").next().filter(|_| e.contains(" is violated by "));
                    match short {
                        Some(mm) => format!("{head}fails ({mm})"),
                        None => format!("{head}fails ({e})"),
                    }
                }
            }
        }
    }
}

/// The placement table without a peer (`--ours-only`), and the order totals.
fn print_ours_only(ours_p: &[OursPlacement], ours_o: &[OursOrder], skipped: &[String]) {
    let tol = PlacementOptions::default().tolerance_m;
    println!("## Placement: ours (SCP + Clarabel), no peer");
    println!("| instance | rel. groups | seps | ours obj (m²) | ours ms | ours viol (mm) | SCP iterations | circle model (tight family) |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut ok = 0;
    for o in ours_p {
        match &o.result {
            Ok((v, iterations)) => {
                let viol = o.model.max_violation(v).0;
                ok += usize::from(viol <= tol);
                println!(
                    "| {} | {} | {} | {:.5} | {:.2} | {:.3} | {iterations} | {} |",
                    o.name,
                    o.groups,
                    o.model.separations.len(),
                    o.model.objective(v),
                    o.ms,
                    viol * 1e3,
                    circle_cell(o, tol),
                );
            }
            Err(e) => println!(
                "| {} | {} | {} | NaN | {:.2} | NaN | (failed: {e}) | {} |",
                o.name,
                o.groups,
                o.model.separations.len(),
                o.ms,
                circle_cell(o, tol),
            ),
        }
    }
    println!("\nfeasible (viol ≤ {:.0} mm): {ok}/{}", tol * 1e3, ours_p.len());
    print_circle_summary(ours_p, tol);
    for s in skipped {
        println!("not generated: {s}");
    }
    let order_ms: f64 = ours_o.iter().map(|o| o.ms).sum();
    println!("order: {} instances in {order_ms:.3} ms", ours_o.len());
}

/// How many tight instances the circle model fails and the outline model (ours) places.
fn print_circle_summary(ours_p: &[OursPlacement], tol: f64) {
    let tight: Vec<&OursPlacement> = ours_p.iter().filter(|o| o.tight.is_some()).collect();
    if tight.is_empty() {
        return;
    }
    let circles_fail = |o: &OursPlacement| {
        o.tight.as_ref().is_some_and(|t| !matches!(t.circles, Ok(v) if v <= tol))
    };
    let ours_ok = |o: &OursPlacement| matches!(&o.result, Ok((v, _)) if o.model.max_violation(v).0 <= tol);
    let tight_ok = tight.iter().filter(|o| circles_fail(o) && ours_ok(o)).count();
    println!(
        "tight family: the circle model fails on {}/{n}, the outline model (ours) places {}/{n}; both (circles fail, outlines placed): {tight_ok}/{n}",
        tight.iter().filter(|o| circles_fail(o)).count(),
        tight.iter().filter(|o| ours_ok(o)).count(),
        n = tight.len(),
    );
    for o in tight.iter().filter(|o| !circles_fail(o)) {
        println!("  the circle model places {} too", o.name);
    }
}

fn main() -> Result<()> {
    let mut args = Args::parse();
    if args.smoke {
        (args.sizes, args.seeds, args.order_seeds, args.reps) = (vec![5], 1, 1, 1);
        args.families = vec!["random".into()];
    }
    let tmp;
    let dir = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d)?;
            d.clone()
        }
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path().to_path_buf()
        }
    };
    let peers = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../peers");
    let mut drake_peer = if args.ours_only { None } else { Some(DrakePeer::start(&args.python, &peers.join("drake_placement.py"))?) };
    let mut skipped = Vec::new();
    let ours_p = placement_instances(&args, &dir, drake_peer.as_mut(), &mut skipped)?;
    drop(drake_peer);
    let ours_o = order_instances(&args, &dir)?;
    if args.ours_only {
        print_ours_only(&ours_p, &ours_o, &skipped);
        return Ok(());
    }
    eprintln!("running OR-Tools on {} instances ...", ours_o.len());
    run_peer(&args.python, &peers.join("ortools_order.py"), &dir)?;
    let ortools: BTreeMap<String, OrToolsResult> =
        read_results(&dir.join("ortools_results.json"), |r: &OrToolsResult| {
            r.name.clone()
        })?;

    let mut smoke_failures = Vec::new();
    report_placement(&args, &ours_p, &skipped, &mut smoke_failures)?;
    report_order(&args, &ours_o, &ortools, &mut smoke_failures)?;
    if !smoke_failures.is_empty() {
        bail!("--smoke: ours and the peers disagree:\n{}", smoke_failures.join("\n"));
    }
    Ok(())
}

/// One instance's row of the placement table, scored.
struct Scored {
    ours_feasible: bool,
    drake_feasible: bool,
    ratio: f64,
    speed: f64,
}

/// The placement table (ours against Drake, chosen as ours is) and its summary, per family
/// and over all.
/// Drake's answer, chosen as ours is: the first start that is feasible, else the least
/// violating one: (objective, violation, status); its time is the sum over all starts tried.
fn drake_pick(o: &OursPlacement, d: &DrakeResult, tol: f64) -> (f64, f64, String) {
    let per_start: Vec<(f64, f64)> = d
        .attempts
        .iter()
        .map(|a| {
            if a.variables.len() == o.model.num_variables {
                (o.model.objective(&a.variables), o.model.max_violation(&a.variables).0)
            } else {
                (f64::NAN, f64::INFINITY)
            }
        })
        .collect();
    let pick = per_start
        .iter()
        .position(|s| s.1 <= tol)
        .or_else(|| (0..per_start.len()).min_by(|&a, &b| per_start[a].1.total_cmp(&per_start[b].1)))
        .unwrap_or(0);
    let (dob, dv) = per_start.get(pick).copied().unwrap_or((f64::NAN, f64::NAN));
    let status = d
        .attempts
        .get(pick)
        .map(|a| format!("{} (start {pick} of {} tried)", a.status, d.attempts.len()))
        .unwrap_or_else(|| "no attempt".into());
    (dob, dv, status)
}

fn report_placement(args: &Args, ours_p: &[OursPlacement], skipped: &[String], smoke_failures: &mut Vec<String>) -> Result<()> {
    let tol = PlacementOptions::default().tolerance_m;
    println!("## Placement: ours (SCP + Clarabel) vs Drake ({})", {
        ours_p
            .iter()
            .find_map(|o| o.drake.as_ref())
            .map(|r| r.solver.clone())
            .unwrap_or_default()
    });
    println!(
        "| instance | rel. groups | seps | ours obj (m²) | ours ms | ours SCP iterations | ours viol (mm) | Drake rows / variables | Drake obj (m²) | Drake solve ms | Drake evaluations (with gradient) | Drake viol (mm) | Drake status | obj ours/Drake | Drake ms / ours ms | circle model (tight family) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut scored: Vec<(usize, Scored)> = Vec::new();
    for (idx, o) in ours_p.iter().enumerate() {
        let (oo, ov, iterations) = match &o.result {
            Ok((v, it)) => (o.model.objective(v), o.model.max_violation(v).0, *it),
            Err(_) => (f64::NAN, f64::NAN, 0),
        };
        let err = match &o.result {
            Err(e) => format!(" (ours failed: {e})"),
            Ok(_) => String::new(),
        };
        // Ours' columns, the same in both kinds of row.
        let ours_cells = format!(
            "{} | {} | {} | {:.5} | {:.2} | {iterations} | {:.3}",
            o.name,
            o.groups,
            o.model.separations.len(),
            oo,
            o.ms,
            ov * 1e3
        );
        let Some(d) = o.drake.as_ref() else {
            println!(
                "| {ours_cells} | — | — | — | — | — | not run (more than --drake-max-groups {} root groups) | — | —{err} | {} |",
                args.drake_max_groups.unwrap_or(0),
                circle_cell(o, tol),
            );
            continue;
        };
        if d.name != o.name {
            bail!("Drake answered {} for {}", d.name, o.name);
        }
        let (dob, dv, d_status) = drake_pick(o, d, tol);
        let d_ms: f64 = d.attempts.iter().map(|a| a.solve_ms).sum();
        let d_evals: u64 = d.attempts.iter().map(|a| a.evaluations).sum();
        let d_grads: u64 = d.attempts.iter().map(|a| a.gradient_evaluations).sum();
        let of = ov <= tol;
        let df = dv <= tol;
        let ratio = oo / dob;
        let speed = d_ms / o.ms;
        if args.smoke && !(of && df && ratio <= 1.01) {
            smoke_failures.push(format!("{}: ours feasible {of}, Drake feasible {df}, objective ours/Drake {ratio:.4}", o.name));
        }
        println!(
            "| {ours_cells} | {} / {} | {:.5} | {:.1} | {d_evals} ({d_grads}) | {:.3} | {} | {:.4} | {:.1}×{} | {} |",
            d.rows,
            d.decision_variables,
            dob,
            d_ms,
            dv * 1e3,
            d_status,
            ratio,
            speed,
            err,
            circle_cell(o, tol),
        );
        scored.push((idx, Scored { ours_feasible: of, drake_feasible: df, ratio, speed }));
    }
    let n_ours_feasible = ours_p
        .iter()
        .filter(|o| matches!(&o.result, Ok((v, _)) if o.model.max_violation(v).0 <= tol))
        .count();
    println!("\nours feasible (viol ≤ {:.0} mm) on {n_ours_feasible}/{} instances (Drake run on {}).", tol * 1e3, ours_p.len(), scored.len());
    let mut families: Vec<&str> = ours_p.iter().map(|o| o.family.as_str()).collect();
    families.dedup();
    families.push("all");
    for fam in families {
        let rows: Vec<&(usize, Scored)> =
            scored.iter().filter(|(i, _)| fam == "all" || ours_p[*i].family == fam).collect();
        if rows.is_empty() {
            continue;
        }
        let both: Vec<&Scored> = rows.iter().map(|(_, s)| s).filter(|s| s.ours_feasible && s.drake_feasible).collect();
        let mut ratios: Vec<f64> = both.iter().map(|s| s.ratio).collect();
        let mut speeds: Vec<f64> = both.iter().map(|s| s.speed).collect();
        ratios.sort_by(f64::total_cmp);
        speeds.sort_by(f64::total_cmp);
        println!(
            "{fam}: feasible ours {}/{n}, Drake {}/{n}; over the {b} both solved: objective ours/Drake median {:.4}, worst {:.4}, within 1 %: {}/{b}; speed (Drake solve ms / ours ms) median {:.1}×, min {:.1}×.",
            rows.iter().filter(|(_, s)| s.ours_feasible).count(),
            rows.iter().filter(|(_, s)| s.drake_feasible).count(),
            ratios.get(ratios.len() / 2).copied().unwrap_or(f64::NAN),
            ratios.last().copied().unwrap_or(f64::NAN),
            ratios.iter().filter(|&&r| r <= 1.01).count(),
            speeds.get(speeds.len() / 2).copied().unwrap_or(f64::NAN),
            speeds.first().copied().unwrap_or(f64::NAN),
            n = rows.len(),
            b = both.len(),
        );
    }
    println!(
        "Drake model build (Python, not in the ratio): median {:.1} ms; separating-line initialisation (not in the ratio): median {:.1} ms per start.",
        median(ours_p.iter().filter_map(|o| o.drake.as_ref().map(|d| d.build_ms)).collect()),
        median(ours_p.iter().filter_map(|o| o.drake.as_ref()).flat_map(|d| d.attempts.iter().map(|a| a.init_ms)).collect()),
    );
    let misses: Vec<String> = scored
        .iter()
        .filter(|(_, s)| s.ours_feasible && s.drake_feasible && (s.ratio > 1.01 || s.speed < 10.0))
        .map(|(i, s)| format!("{} (objective ours/Drake {:.4}, speed {:.1}×)", ours_p[*i].name, s.ratio, s.speed))
        .collect();
    println!(
        "instances both solve where ours is more than 1 % worse or less than 10× faster: {}",
        if misses.is_empty() { "none".to_string() } else { misses.join("; ") }
    );
    let one_sided: Vec<String> = scored
        .iter()
        .filter(|(_, s)| s.ours_feasible != s.drake_feasible)
        .map(|(i, s)| format!("{} ({} only)", ours_p[*i].name, if s.ours_feasible { "ours" } else { "Drake" }))
        .collect();
    if !one_sided.is_empty() {
        println!("solved by one side only: {}", one_sided.join("; "));
    }
    print_circle_summary(ours_p, tol);
    for s in skipped {
        println!("not generated: {s}");
    }
    Ok(())
}

/// The order table (ours against the OR-Tools CP-SAT optimum) and its summary.
fn report_order(args: &Args, ours_o: &[OursOrder], ortools: &BTreeMap<String, OrToolsResult>, smoke_failures: &mut Vec<String>) -> Result<()> {
    println!("\n## Order: ours vs the OR-Tools CP-SAT optimum");
    println!(
        "| instance | visits | precedence edges | ours (m) | ours method | ours ms | OR-Tools (m) | OR-Tools status | OR-Tools ms | ours − OR-Tools (m) | equal |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let (mut eq_small, mut n_small) = (0, 0);
    for o in ours_o {
        let Some(r) = ortools.get(&o.name) else {
            bail!("OR-Tools wrote no result for {}", o.name);
        };
        if !respects(&r.order, &o.before) || r.order.len() != o.n {
            bail!(
                "{}: the OR-Tools order is not a precedence-respecting tour",
                o.name
            );
        }
        let theirs = matrix_length(&o.cost, &r.order);
        let ours = o.length_m;
        // CP-SAT optimises the cost rounded to micrometres: equal within n µm.
        let equal = (ours - theirs).abs() <= 1e-6 * (o.n as f64 + 1.0);
        if o.n <= EXACT_TSP_MAX {
            n_small += 1;
            eq_small += usize::from(equal);
            if args.smoke && !equal {
                smoke_failures.push(format!("{}: our exact order {ours:.6} m, the CP-SAT optimum {theirs:.6} m", o.name));
            }
        }
        println!(
            "| {} | {} | {} | {:.6} | {} | {:.3} | {:.6} | {} | {:.1} | {:+.6} | {} |",
            o.name,
            o.n,
            o.edges,
            ours,
            if o.exact { "exact DP" } else { "heuristic" },
            o.ms,
            theirs,
            r.status,
            r.solve_ms,
            ours - theirs,
            if equal { "yes" } else { "no" }
        );
    }
    println!("\nequal to the OR-Tools optimum up to {EXACT_TSP_MAX} visits: {eq_small}/{n_small}");
    Ok(())
}
