//! `bench-hull`: our hulls (CPU exact, GPU exact, CPU padded, GPU padded) against parry3d's convex hull and bare
//! Qhull (the `qhull` program of Debian's qhull-bin 2020.2, its own "CPU seconds to compute
//! hull (after input)", so no reading, array conversion or volume call of a wrapper is timed)
//! on the same points, plus the gear-train scene's group hulls after one edit. Qhull's
//! extreme points (`Fx`) must be our exact hull's vertices, the same set, and its volume
//! (`FS`) ours within 1e-9 (relative): the bench fails otherwise.
//!
//! Usage: `bench-hull [--sizes 10000,100000,1000000] [--reps N] [--skip-parry-above N] [--edit-only] [--edits N] [--smoke]`
//! (`--skip-parry-above` skips parry3d on sphere clouds larger than N points; it takes minutes
//! there; `--smoke`: 2,000-point clouds, 20 edits, every check, seconds; run by the tests).

use anyhow::{bail, Context, Result};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::process::Command;
use std::time::Instant;
use tandem_hull::pointfile::{try_read_points, try_write_ply};
use tandem_hull::{
    try_convex_hull, try_padded_hull, try_padded_hull_gpu, GpuContext, GroupHullInput,
    GroupPadding, HullCache, PaddingParams,
};

/// Bare Qhull's answer on one point set.
struct Qhull {
    /// The minimum over the reps of Qhull's own CPU time for the hull, after input.
    ms: f64,
    /// Its extreme points (input indices), sorted.
    vertices: Vec<usize>,
    /// Its hull volume.
    volume: f64,
}

/// Writes `points` in Qhull's input format, 17 significant digits (round-trips each `f64`).
fn write_qhull_input(path: &Path, points: &[DVec3]) -> Result<()> {
    use std::fmt::Write as _;
    let mut text = format!("3\n{}\n", points.len());
    for p in points {
        writeln!(text, "{:e} {:e} {:e}", p.x, p.y, p.z)?;
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Runs `qhull s Fx FS` on the points `reps` times: the summary (stderr) carries Qhull's own
/// CPU seconds after input, `Fx` the extreme points, `FS` the area and volume.
fn qhull(points: &[DVec3], input: &Path, reps: usize) -> Result<Qhull> {
    write_qhull_input(input, points)?;
    let mut best = f64::INFINITY;
    let mut answer = None;
    for _ in 0..reps.max(1) {
        let out = Command::new("qhull")
            .args(["s", "Fx", "FS"])
            .stdin(std::fs::File::open(input)?)
            .output()
            .context("running qhull (Debian's qhull-bin: bash tools/setup.sh)")?;
        if !out.status.success() {
            bail!("qhull failed: {}", String::from_utf8_lossy(&out.stderr));
        }
        let summary = String::from_utf8_lossy(&out.stderr);
        let secs: f64 = summary
            .lines()
            .find_map(|l| l.trim().strip_prefix("CPU seconds to compute hull (after input):"))
            .and_then(|v| v.trim().parse().ok())
            .context("qhull's summary has no CPU seconds")?;
        best = best.min(secs);
        let text = String::from_utf8_lossy(&out.stdout);
        let mut lines = text.lines();
        let n: usize = lines.next().and_then(|l| l.trim().parse().ok()).context("qhull Fx: count")?;
        let mut vertices = (0..n)
            .map(|_| lines.next().and_then(|l| l.trim().parse().ok()).context("qhull Fx: index"))
            .collect::<Result<Vec<usize>>>()?;
        vertices.sort_unstable();
        let _ = lines.next(); // FS: "0" (no integer statistics)
        let volume: f64 = lines
            .next()
            .and_then(|l| l.split_whitespace().nth(2))
            .and_then(|v| v.parse().ok())
            .context("qhull FS: volume")?;
        answer = Some((vertices, volume));
    }
    let (vertices, volume) = answer.context("no qhull run")?;
    Ok(Qhull { ms: best * 1e3, vertices, volume })
}

struct Row {
    case: String,
    n: usize,
    exact_ms: f64,
    exact_vertices: usize,
    padded_ms: f64,
    padded_vertices: usize,
    gpu_exact_ms: Option<f64>,
    gpu_padded_ms: Option<f64>,
    parry_ms: Option<f64>,
    parry_vertices: usize,
    qhull_ms: f64,
    qhull_vertices: usize,
}

fn cloud(kind: &str, n: usize, seed: u64) -> Vec<DVec3> {
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut u = || {
        DVec3::new(
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
            r.random_range(-1.0..1.0),
        )
    };
    match kind {
        "cube" => (0..n).map(|_| u()).collect(),
        _ => (0..n)
            .map(|_| loop {
                let p = u();
                let l = p.length();
                if l > 0.1 && l <= 1.0 {
                    break p / l;
                }
            })
            .collect(),
    }
}

fn time_min<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    match last {
        Some(v) => (best * 1e3, v),
        None => unreachable!(),
    }
}

fn parry(points: &[DVec3], reps: usize) -> Result<(f64, usize)> {
    let pts: Vec<parry3d::math::Vector3> = points
        .iter()
        .map(|p| parry3d::math::Vector3::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let r =
        std::panic::catch_unwind(|| time_min(reps, || parry3d::transformation::convex_hull(&pts)));
    match r {
        Ok((ms, (v, _))) => Ok((ms, v.len())),
        Err(_) => bail!("parry3d panicked"),
    }
}

fn bench_file(
    case: &str,
    path: &Path,
    padding: &PaddingParams,
    reps: usize,
    run_parry: bool,
    gpu: Option<&GpuContext>,
) -> Result<Row> {
    let points = try_read_points(path)?;
    let (exact_ms, exact) = time_min(reps, || try_convex_hull(&points));
    let exact = exact?;
    let (padded_ms, padded) = time_min(reps, || try_padded_hull(&points, padding));
    let padded = padded?;
    let same = |a: &tandem_hull::Hull, b: &tandem_hull::Hull| {
        a.input_index == b.input_index && ((a.volume_m3 - b.volume_m3) / b.volume_m3).abs() < 1e-12
    };
    let (gpu_exact_ms, gpu_padded_ms) = match gpu {
        Some(g) => {
            let (ms_exact, h) = time_min(reps, || g.try_convex_hull(&points));
            if !same(&h?, &exact) {
                bail!("{case}: GPU and CPU exact hulls differ (vertices or volume)");
            }
            let (ms, h) = time_min(reps, || try_padded_hull_gpu(g, &points, padding));
            if !same(&h?.hull, &padded.hull) {
                bail!("{case}: GPU and CPU padded hulls differ (vertices or volume)");
            }
            (Some(ms_exact), Some(ms))
        }
        None => (None, None),
    };
    let (parry_ms, parry_vertices) = if run_parry {
        let (ms, v) = parry(&points, if points.len() >= 1_000_000 { 1 } else { reps })?;
        (Some(ms), v)
    } else {
        (None, 0)
    };
    let q = qhull(&points, &path.with_extension("qhull.txt"), reps)?;
    // the same vertex set, compared by position (a cloud may hold a point twice)
    let at = |indices: &mut dyn Iterator<Item = usize>| -> Result<Vec<[u64; 3]>> {
        let mut v = indices
            .map(|i| points.get(i).map(|p| p.to_array().map(f64::to_bits)).context("a hull vertex index out of range"))
            .collect::<Result<Vec<_>>>()?;
        v.sort_unstable();
        v.dedup();
        Ok(v)
    };
    let ours = at(&mut exact.input_index.iter().map(|&i| i as usize))?;
    let theirs = at(&mut q.vertices.iter().copied())?;
    if ours != theirs {
        bail!("{case}: qhull's {} extreme points are not our exact hull's {} vertices", theirs.len(), ours.len());
    }
    if ((exact.volume_m3 - q.volume) / q.volume).abs() > 1e-9 {
        bail!("{case}: qhull's volume {} differs from ours {}", q.volume, exact.volume_m3);
    }
    let (qhull_ms, qhull_vertices) = (q.ms, q.vertices.len());
    Ok(Row {
        case: case.to_string(),
        n: points.len(),
        exact_ms,
        exact_vertices: exact.vertices.len(),
        padded_ms,
        padded_vertices: padded.hull.vertices.len(),
        gpu_exact_ms,
        gpu_padded_ms,
        parry_ms,
        parry_vertices,
        qhull_ms,
        qhull_vertices,
    })
}

/// The gear-train scene's groups as recorded in tests/journals/gear-train.mcap (the paper's
/// Figure 1: the output shaft with gears b and c nested in the input shaft's group), built as
/// tandem-hull builds them: member geometry tessellated once, shared, at each object's pose.
fn gear_train_groups() -> Result<Vec<GroupHullInput>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap");
    let journal = tandem_journal::Journal::open(&path)?;
    let state = journal.replay()?;
    let geometry = tandem_hull::process::try_tessellate_scene(&journal.scene)?;
    let inputs = tandem_hull::process::group_inputs(&state, &geometry);
    if inputs.is_empty() {
        bail!("the gear-train journal has no groups");
    }
    Ok(inputs)
}

/// Edit `k` of the benchmark: the leaf group's last member moves by +1 mm in x on even edits,
/// back on odd ones.
fn edit_leaf(groups: &mut [GroupHullInput], leaf: usize, k: usize) -> Result<()> {
    let dx = if k.is_multiple_of(2) { 0.001 } else { -0.001 };
    let m = groups[leaf].members.last_mut().context("leaf group has no member")?;
    m.pose.translation.x += dx;
    Ok(())
}

/// Median, p90 and max of `times_ms` (sorted in place; not empty).
fn spread_ms(times_ms: &mut [f64]) -> (f64, f64, f64) {
    times_ms.sort_by(f64::total_cmp);
    let n = times_ms.len();
    (times_ms[n / 2], times_ms[n * 9 / 10], times_ms[n - 1])
}

/// A group's member points in the world frame.
fn world_points(g: &GroupHullInput) -> Vec<DVec3> {
    g.members
        .iter()
        .flat_map(|m| m.points_m.iter().map(|&p| m.pose.transform_point(p)))
        .collect()
}

/// Our hull against parry and bare Qhull, and the gear-train hull edit.
#[derive(clap::Parser)]
struct Args {
    /// Point counts, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 100_000, 1_000_000])]
    sizes: Vec<usize>,
    /// Repetitions of each measurement.
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Leave parry out above this many points.
    #[arg(long, default_value_t = usize::MAX)]
    skip_parry_above: usize,
    /// Only the gear-train hull edit (no GPU adapter is opened).
    #[arg(long)]
    edit_only: bool,
    /// Edits timed in the edit benchmark.
    #[arg(long, default_value_t = 200)]
    edits: usize,
    /// Tiny sizes (seconds; the test suite runs it): 2,000 points, one rep, 20 edits.
    #[arg(long)]
    smoke: bool,
}

fn main() -> Result<()> {
    let mut args = <Args as clap::Parser>::parse();
    if args.smoke {
        (args.sizes, args.reps, args.edits) = (vec![2_000], 1, 20);
    }
    if args.edits == 0 {
        bail!("--edits needs at least 1");
    }
    // removed with everything in it when the run ends, also on an error
    let dir = tempfile::Builder::new().prefix("bench-hull-").tempdir().context("a temporary folder")?;
    // The edit benchmark uses no GPU: --edit-only does not open an adapter.
    let gpu = if args.edit_only { None } else { open_gpu() };
    let groups = gear_train_groups()?;
    if !args.edit_only {
        let rows = bench_files(&args, dir.path(), &groups, gpu.as_ref())?;
        print_table(&rows);
    }
    bench_edits(&groups, args.edits)
}

/// The GPU column's adapter, if there is one.
fn open_gpu() -> Option<GpuContext> {
    match GpuContext::try_new() {
        Ok(g) => {
            eprintln!(
                "GPU adapter: {}{}",
                g.adapter_name(),
                if g.is_software() { " (a CPU emulation: its times are not GPU figures)" } else { "" }
            );
            Some(g)
        }
        Err(e) => {
            eprintln!("no GPU column: {e}");
            None
        }
    }
}

/// The point files (cubes and spheres of each size, the gear-train groups' points), each
/// hulled by ours, parry3d and qhull.
fn bench_files(args: &Args, dir: &Path, groups: &[GroupHullInput], gpu: Option<&GpuContext>) -> Result<Vec<Row>> {
    let padding = PaddingParams { radius_m: 0.02, cell_m: Some(0.04), sphere_directions: 48 };
    let mut rows = Vec::new();
    for kind in ["cube", "sphere"] {
        for &n in &args.sizes {
            let path = dir.join(format!("{kind}-{n}.ply"));
            try_write_ply(&path, &cloud(kind, n, 7))?;
            let run_parry = !(kind == "sphere" && n > args.skip_parry_above);
            eprintln!("{kind} {n} ...");
            rows.push(bench_file(kind, &path, &padding, args.reps, run_parry, gpu)?);
        }
    }
    for g in groups {
        let path = dir.join(format!("gear-train-g{}.ply", g.group));
        try_write_ply(&path, &world_points(g))?;
        let pad = PaddingParams { radius_m: 0.01, cell_m: None, sphere_directions: 48 };
        rows.push(bench_file(&format!("gear-train group {}", g.group), &path, &pad, args.reps.max(20), true, gpu)?);
    }
    Ok(rows)
}

/// The table of docs/benchmarks.md.
fn print_table(rows: &[Row]) {
    println!("| case | points | ours exact (ms) | ours GPU exact (ms) | ours padded (ms) | ours GPU padded (ms) | parry3d (ms) | bare qhull, CPU (ms) | qhull / ours exact | parry3d / ours exact | hull vertices ours / qhull / parry3d | padded vertices |");
    println!("|---|---:|---:|---|---:|---|---:|---:|---:|---:|---|---:|");
    let ms = |m: Option<f64>| m.map_or("—".to_string(), |m| format!("{m:.2}"));
    for r in rows {
        let parry = r.parry_ms.map_or("skipped".to_string(), |m| format!("{m:.2}"));
        let parry_ratio = r.parry_ms.map_or("—".to_string(), |m| format!("{:.1}×", m / r.exact_ms));
        println!(
            "| {} | {} | {:.2} | {} | {:.2} | {} | {} | {:.2} | {:.1}× | {} | {} / {} / {} | {} |",
            r.case,
            r.n,
            r.exact_ms,
            ms(r.gpu_exact_ms),
            r.padded_ms,
            ms(r.gpu_padded_ms),
            parry,
            r.qhull_ms,
            r.qhull_ms / r.exact_ms,
            parry_ratio,
            r.exact_vertices,
            r.qhull_vertices,
            if r.parry_ms.is_some() { r.parry_vertices.to_string() } else { "—".into() },
            r.padded_vertices,
        );
    }
}

/// Incremental: all hulls of the gear-train scene after one edit (one member of the innermost
/// group moved by 1 mm, back and forth), sequential and on two threads (whose hulls must be
/// the sequential ones).
fn bench_edits(groups: &[GroupHullInput], edits: usize) -> Result<()> {
    let pad = GroupPadding { member_radius_m: 0.01, level_step_m: 0.01, sphere_directions: 32 };
    let mut cache = HullCache::new();
    let (full_ms, set) = time_min(1, || cache.try_update(groups, &pad));
    let set = set?;
    let leaf = groups
        .iter()
        .position(|g| g.children.is_empty() && !g.members.is_empty())
        .context("no leaf group with members")?;
    let mut edited = groups.to_vec();
    let mut times = Vec::new();
    let mut recomputed = 0;
    for k in 0..edits {
        edit_leaf(&mut edited, leaf, k)?;
        let t = Instant::now();
        let s = cache.try_update(&edited, &pad)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        recomputed = s.recomputed.len();
    }
    let (p50, p90, max) = spread_ms(&mut times);
    let unchanged_ms = {
        let t = Instant::now();
        let s = cache.try_update(&edited, &pad)?;
        if !s.recomputed.is_empty() {
            bail!("unchanged update recomputed {:?}", s.recomputed);
        }
        t.elapsed().as_secs_f64() * 1e3
    };
    println!();
    println!(
        "gear-train groups ({} groups, {} members, {} member points): first compute {:.3} ms; after one edit (group {}'s last member moved by 1 mm, {} groups recomputed): median {:.3} ms, p90 {:.3} ms, max {:.3} ms over {} edits; no change: {:.3} ms; hull vertices {}",
        set.hulls.len(),
        groups.iter().map(|g| g.members.len()).sum::<usize>(),
        groups.iter().map(|g| world_points(g).len()).sum::<usize>(),
        full_ms,
        groups[leaf].group,
        recomputed,
        p50,
        p90,
        max,
        times.len(),
        unchanged_ms,
        set.hulls.values().map(|g| g.hull.vertices.len().to_string()).collect::<Vec<_>>().join(" / "),
    );
    let mut parallel = HullCache::new();
    parallel.set_parallel(true);
    parallel.try_update(groups, &pad)?;
    let mut edited = groups.to_vec();
    let mut times = Vec::new();
    for k in 0..edits {
        edit_leaf(&mut edited, leaf, k)?;
        let t = Instant::now();
        let s = parallel.try_update(&edited, &pad)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        let sequential = cache.try_update(&edited, &pad)?;
        if s.hulls.iter().any(|(id, g)| sequential.hulls.get(id).map(|h| &h.hull) != Some(&g.hull)) {
            bail!("two-thread hulls differ from the sequential ones after edit {k}");
        }
    }
    let (p50, p90, max) = spread_ms(&mut times);
    println!(
        "same edits, hulls on two threads (HullCache::set_parallel): median {p50:.3} ms, p90 {p90:.3} ms, max {max:.3} ms over {} edits",
        times.len(),
    );
    Ok(())
}
