//! `tandem hull POINTS [--padding METRES] [--json] [--out MESH]`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use tandem_hull::pointfile::{try_read_points, try_write_mesh};
use tandem_hull::{try_convex_hull, try_padded_hull, PaddingParams};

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
    /// Print JSON (`vertices`, `faces`, `volume`) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the hull mesh to this `.obj` or `.stl` file.
    #[arg(long, value_name = "MESH")]
    pub out: Option<PathBuf>,
}

/// Runs `tandem hull`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let points = try_read_points(&args.points)?;
    let start = Instant::now();
    let hull = match args.padding {
        Some(r) => {
            let params = PaddingParams {
                cell_m: args.cell,
                ..PaddingParams::new(r)
            };
            try_padded_hull(&points, &params)?.hull
        }
        None => try_convex_hull(&points)
            .with_context(|| format!("hull of {}", args.points.display()))?,
    };
    let elapsed_secs = start.elapsed().as_secs_f64();
    if let Some(out) = &args.out {
        try_write_mesh(out, &hull)?;
    }
    if args.json {
        let v = serde_json::json!({
            "points": points.len(),
            "vertices": hull.vertices.len(),
            "faces": hull.faces.len(),
            "volume": hull.volume_m3,
            "time_secs": elapsed_secs,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("points:   {}", points.len());
        println!("vertices: {}", hull.vertices.len());
        println!("faces:    {}", hull.faces.len());
        println!("volume:   {:.9e} m³", hull.volume_m3);
        println!("time:     {:.3} ms", elapsed_secs * 1e3);
    }
    Ok(ExitCode::SUCCESS)
}
