//! `tandem`: the command-line tool. Each subcommand lives in its own module under `cmd/`.

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Tandem: bimanual XR specification of relative and absolute assembly hierarchies, and the
/// robot pipeline that builds them.
#[derive(Debug, Parser)]
#[command(name = "tandem", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Commands,
}

#[derive(Debug, Subcommand)]
enum Commands {
    /// Show the hierarchy of a journal at its end or at a seq.
    Inspect(cmd::inspect::Args),
    /// The convex hull of a point file (exact, or padded with --padding).
    Hull(cmd::hull::Args),
    /// Play a scripted session through the interaction grammar into DIR/journal.mcap.
    Run(cmd::run::Args),
    /// Plan an exported journal for the UR5: placement, order, collision-free paths.
    Plan(cmd::plan::Args),
    /// Rebuild a journal's session as a Rerun recording (.rrd): hierarchy, hulls, frames, plan.
    Replay(cmd::replay::Args),
    /// Offscreen stereo frames (PNG) of a scripted session at given times.
    Render(cmd::render::Args),
    /// Read, check and repair journals.
    #[command(subcommand)]
    Journal(cmd::journal::JournalCommand),
    /// Start every process of a session under the supervisor (Ctrl-C stops all).
    Up(cmd::up::Args),
    /// The main job: the bundled gear-train script through every process, with a report.
    Demo(cmd::demo::Args),
    /// Study measures of sessions (per journal and by condition), as text, JSON or CSV, with plots.
    Stats(cmd::stats::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Commands::Inspect(args) => cmd::inspect::run(args),
        Commands::Journal(c) => cmd::journal::run(c),
        Commands::Run(args) => cmd::run::run(args),
        Commands::Hull(args) => cmd::hull::run(args),
        Commands::Plan(args) => cmd::plan::run(args),
        Commands::Replay(args) => cmd::replay::run(args),
        Commands::Render(args) => cmd::render::run(args),
        Commands::Up(args) => cmd::up::run(args),
        Commands::Demo(args) => cmd::demo::run(args),
        Commands::Stats(args) => cmd::stats::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
