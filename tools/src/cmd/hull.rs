//! `tandem hull POINTS [--padding METRES] [--json] [--out MESH]`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use tandem_hull::pointfile::{try_read_points, try_write_mesh};
use tandem_hull::{try_convex_hull, try_padded_hull, Hull, PaddingParams};

use super::progress;

/// Arguments of `tandem hull`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The point file: ASCII `.xyz` (one `x y z` line per point) or `.ply` (binary or ASCII).
    pub points: PathBuf,
    /// Pad every point by this radius in metres (padded mode); default: the exact hull.
    #[arg(long, value_name = "METRES")]
    pub padding: Option<f64>,
    /// Spatial-hash cell edge in metres for padded mode (default: half the padding).
    #[arg(long, value_name = "METRES", requires = "padding")]
    pub cell: Option<f64>,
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
    let bar = progress::spinner(format!("reading {}", args.points.display()));
    let points = try_read_points(&args.points)?;
    bar.set_message(format!("hull of {} points", points.len()));
    let start = Instant::now();
    let (hull, padded) = match args.padding {
        Some(r) => {
            let params = PaddingParams {
                cell_m: args.cell,
                ..PaddingParams::new(r)
            };
            let p = try_padded_hull(&points, &params).with_context(|| format!("padded hull of {}", args.points.display()))?;
            let extra = serde_json::json!({
                "padding_m": p.radius_m,
                "effective_radius_m": p.effective_radius_m,
                "cluster_offset_m": p.cluster_offset_m,
                "cells": p.cells,
                "kept_points": p.kept_points,
            });
            (p.hull, Some(extra))
        }
        None => (try_convex_hull(&points).with_context(|| format!("hull of {}", args.points.display()))?, None),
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
