//! `tandem hull POINTS [--padding METRES] [--json] [--out MESH]`: the hull of a point file;
//! `tandem hull --journal JOURNAL [--seq N] [--json]`: the group hulls of a journal's state,
//! computed as tandem-hull, xr and viz compute them (the hull library's `StateHulls` with the
//! padding the journal records), with their digest.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use tandem_hull::pointfile::{try_read_points, try_write_mesh};
use tandem_hull::process::StateHulls;
use tandem_hull::{padding_from_metadata, try_convex_hull, try_padded_hull, Hull, HullDigest, PaddingParams};
use tandem_journal::Journal;

use super::progress;

/// Arguments of `tandem hull`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The point file: ASCII `.xyz` (one `x y z` line per point) or `.ply` (binary or ASCII).
    #[arg(required_unless_present = "journal", conflicts_with = "journal")]
    pub points: Option<PathBuf>,
    /// Pad every point by this radius in metres (padded mode); default: the exact hull.
    #[arg(long, value_name = "METRES")]
    pub padding: Option<f64>,
    /// Spatial-hash cell edge in metres for padded mode (default: half the padding).
    #[arg(long, value_name = "METRES", requires = "padding")]
    pub cell: Option<f64>,
    /// Instead of a point file: the group hulls of this journal's state (.mcap).
    #[arg(long, value_name = "JOURNAL", conflicts_with_all = ["padding", "cell", "out"])]
    pub journal: Option<PathBuf>,
    /// With --journal: the state after this event (default: the last).
    #[arg(long, value_name = "SEQ", requires = "journal")]
    pub seq: Option<u64>,
    /// Print the hull as JSON: `vertices` (coordinates), `input_index`, `faces` (index
    /// triples), `volume`, `area` (docs/cli.md).
    #[arg(long)]
    pub json: bool,
    /// Write the hull mesh to this `.obj` or `.stl` file.
    #[arg(long, value_name = "MESH")]
    pub out: Option<PathBuf>,
}

/// Runs `tandem hull`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if let Some(journal) = &args.journal {
        return run_journal(journal, args.seq, args.json);
    }
    let path = args.points.as_ref().context("give a point file, or --journal JOURNAL")?;
    let bar = progress::spinner(format!("reading {}", path.display()));
    let points = try_read_points(path)?;
    bar.set_message(format!("hull of {} points", points.len()));
    let start = Instant::now();
    let (hull, padded) = match args.padding {
        Some(r) => {
            let params = PaddingParams {
                cell_m: args.cell,
                ..PaddingParams::new(r)
            };
            let p = try_padded_hull(&points, &params).with_context(|| format!("padded hull of {}", path.display()))?;
            let extra = serde_json::json!({
                "padding_m": p.radius_m,
                "effective_radius_m": p.effective_radius_m,
                "cluster_offset_m": p.cluster_offset_m,
                "cells": p.cells,
                "kept_points": p.kept_points,
            });
            (p.hull, Some(extra))
        }
        None => (try_convex_hull(&points).with_context(|| format!("hull of {}", path.display()))?, None),
    };
    let elapsed_secs = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(out) = &args.out {
        try_write_mesh(out, &hull)?;
    }
    let area_m2 = area_m2(&hull);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&to_json(&hull, points.len(), area_m2, padded, elapsed_secs))?);
    } else {
        println!("points:   {}", points.len());
        println!("vertices: {}", hull.vertices.len());
        println!("faces:    {}", hull.faces.len());
        println!("volume:   {:.9e} m³", hull.volume_m3);
        println!("area:     {:.9e} m²", area_m2);
        println!("time:     {:.3} ms", elapsed_secs * 1e3);
    }
    Ok(ExitCode::SUCCESS)
}

/// `tandem hull --journal`: the group hulls of a journal's state and their digest.
fn run_journal(path: &std::path::Path, seq: Option<u64>, json: bool) -> anyhow::Result<ExitCode> {
    let journal = Journal::open(path).with_context(|| format!("reading {}", path.display()))?;
    let seq = seq.unwrap_or(journal.len());
    anyhow::ensure!(seq <= journal.len(), "{}: --seq {seq} is past the last event ({})", path.display(), journal.len());
    let state = journal.state_at(seq)?;
    let padding = padding_from_metadata(&journal.meta, &journal.scene).with_context(|| path.display().to_string())?;
    let mut hulls = StateHulls::try_new(&journal.scene, padding)?;
    let set = hulls.try_hull_set(&state)?;
    let digest = HullDigest::of_set(&set);
    if json {
        let groups: Vec<serde_json::Value> = set
            .hulls
            .iter()
            .map(|(g, h)| {
                let vertices: Vec<[f64; 3]> = h.hull.vertices.iter().map(|v| v.to_array()).collect();
                serde_json::json!({
                    "group": g,
                    "vertex_count": h.hull.vertices.len(),
                    "face_count": h.hull.faces.len(),
                    "vertices": vertices,
                    "faces": h.hull.faces,
                    "volume": h.hull.volume_m3,
                    "area": area_m2(&h.hull),
                })
            })
            .collect();
        let v = serde_json::json!({
            "seq": seq,
            "member_radius_m": padding.member_radius_m,
            "level_step_m": padding.level_step_m,
            "digest": digest.to_hex(),
            "groups": groups,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("state:   seq {seq} of {}", path.display());
        println!("padding: member radius {} m, level step {} m", padding.member_radius_m, padding.level_step_m);
        for (g, h) in &set.hulls {
            println!("group {g}: {} vertices, {} faces, {:.9e} m³", h.hull.vertices.len(), h.hull.faces.len(), h.hull.volume_m3);
        }
        println!("digest:  {}", digest.to_hex());
    }
    Ok(ExitCode::SUCCESS)
}

/// The surface area of a hull: the sum of its triangles' areas (square metres).
pub fn area_m2(hull: &Hull) -> f64 {
    hull.faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| hull.vertices[i as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum()
}

/// The JSON of `tandem hull --json` (docs/cli.md, "tandem hull"): `vertices` as coordinates,
/// `input_index` (the input point of each vertex; exact mode only), `faces` as triples of
/// indices into `vertices`, `volume` (m³) and `area` (m²), counts under `*_count`.
fn to_json(hull: &Hull, points: usize, area_m2: f64, padded: Option<serde_json::Value>, elapsed_secs: f64) -> serde_json::Value {
    let vertices: Vec<[f64; 3]> = hull.vertices.iter().map(|v| v.to_array()).collect();
    let mut v = serde_json::json!({
        "format": "tandem-hull/1",
        "mode": if padded.is_some() { "padded" } else { "exact" },
        "point_count": points,
        "vertex_count": hull.vertices.len(),
        "face_count": hull.faces.len(),
        "vertices": vertices,
        // the padded hull's vertices are not input points
        "input_index": if padded.is_some() { serde_json::Value::Null } else { serde_json::json!(hull.input_index) },
        "faces": hull.faces,
        "volume": hull.volume_m3,
        "area": area_m2,
        "time_secs": elapsed_secs,
    });
    if let (Some(obj), Some(serde_json::Value::Object(extra))) = (v.as_object_mut(), padded) {
        obj.insert("padding".into(), serde_json::Value::Object(extra));
    }
    v
}
