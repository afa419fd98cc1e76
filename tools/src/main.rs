//! `tandem`: the command-line tool. Each subcommand lives in its own module under `cmd/`;
//! docs/cli.md documents them, their JSON output and the exit codes ([`cmd::exit`]).

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Group parts in XR, nest and mark the groups relative or absolute, then plan and simulate
/// the assembly on a UR5: sessions, journals, hulls, plans and Rerun replays.
#[derive(Debug, Parser)]
#[command(
    name = "tandem",
    version,
    about = "Group parts into relative and absolute hulls in XR, then plan and simulate the assembly on a UR5",
    long_about = None,
    propagate_version = true,
    after_help = "Exit codes: 0 ok, 1 error, 2 usage, 3 plan failed, 4 check failed (docs/cli.md)."
)]
struct Cli {
    #[command(subcommand)]
    command: Commands,
}

/// The subcommands, in the order of a session: try it, author, look, plan, show.
#[derive(Debug, Subcommand)]
enum Commands {
    /// The main job: the bundled gear-train script through every process, with a report.
    Demo(cmd::demo::Args),
    /// Play a scripted session through the interaction grammar into DIR/journal.mcap.
    Run(cmd::run::Args),
    /// Start every process of a session under the supervisor (Ctrl-C stops all).
    Up(cmd::up::Args),
    /// Show the hierarchy of a journal at its end or at a seq.
    Inspect(cmd::inspect::Args),
    /// Read, check and repair journals.
    #[command(subcommand)]
    Journal(cmd::journal::JournalCommand),
    /// The convex hull of a point file (exact, or padded with --padding).
    Hull(cmd::hull::Args),
    /// Plan an exported journal for the UR5: placement, order, collision-free paths.
    Plan(cmd::plan::Args),
    /// Rebuild a journal's session as a Rerun recording (.rrd): hierarchy, hulls, frames, plan.
    Replay(cmd::replay::Args),
    /// Offscreen stereo frames (PNG) of a scripted session at given times.
    Render(cmd::render::Args),
    /// Study measures of sessions (per journal and by condition), as text, JSON or CSV, with plots.
    Stats(cmd::stats::Args),
    /// Write the OpenXR test runtime's session file of a script (TANDEM_XR_TEST_SESSION).
    XrSession(cmd::xr_session::Args),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // --help and --version print to stdout and exit 0; usage errors print the usage
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { cmd::exit::USAGE } else { cmd::exit::OK });
        }
    };
    let result = match cli.command {
        Commands::Demo(args) => cmd::demo::run(args),
        Commands::Run(args) => cmd::run::run(args),
        Commands::Up(args) => cmd::up::run(args),
        Commands::Inspect(args) => cmd::inspect::run(args),
        Commands::Journal(c) => cmd::journal::run(c),
        Commands::Hull(args) => cmd::hull::run(args),
        Commands::Plan(args) => cmd::plan::run(args),
        Commands::Replay(args) => cmd::replay::run(args),
        Commands::Render(args) => cmd::render::run(args),
        Commands::Stats(args) => cmd::stats::run(args),
        Commands::XrSession(args) => cmd::xr_session::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(cmd::exit::code_of(&e))
        }
    }
}
