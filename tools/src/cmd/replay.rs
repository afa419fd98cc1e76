//! `tandem replay JOURNAL --rrd OUT.rrd [--until SEQ] [--no-plan] [--seed N]`: rebuilds the
//! session from a journal (hierarchy, hulls, controller frames through the grammar, and the
//! plan of an exported hierarchy) and writes it as a Rerun recording on the `seq` timeline.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use tandem_journal::Journal;
use tandem_viz::{replay_journal, PlanOutcome, ReplayOptions, VizLogger};

/// Arguments of `tandem replay`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journal (.mcap).
    pub journal: PathBuf,
    /// Write the recording to this .rrd file (open it with `rerun OUT.rrd`).
    #[arg(long, value_name = "OUT.rrd")]
    pub rrd: PathBuf,
    /// Stop after this event (default: the last one).
    #[arg(long, value_name = "SEQ")]
    pub until: Option<u64>,
    /// Do not plan an exported hierarchy.
    #[arg(long)]
    pub no_plan: bool,
    /// Seed of the planner's random choices.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Runs `tandem replay`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let journal = Journal::open(&args.journal).with_context(|| format!("reading {}", args.journal.display()))?;
    let rec = tandem_viz::recording_to_file("tandem", &args.rrd)
        .with_context(|| format!("creating {}", args.rrd.display()))?;
    let mut viz = VizLogger::try_new(rec, &journal.scene)?;
    let bar = ProgressBar::new(args.until.unwrap_or(journal.len()));
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} events")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message("replaying");
    let opts = ReplayOptions { until: args.until, skip_plan: args.no_plan, plan_seed: args.seed };
    let report = replay_journal(&journal, &mut viz, &opts, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
        if done == total {
            bar.set_message("planning / writing");
        }
    })?;
    viz.flush()?;
    bar.finish_and_clear();
    println!(
        "{}: {} events, {} controller frames ({} refused commands) → {}",
        args.journal.display(),
        report.last_seq,
        report.frames,
        report.refused,
        args.rrd.display()
    );
    match &report.plan {
        PlanOutcome::NotExported => println!("plan: none (the hierarchy was not exported by seq {})", report.last_seq),
        PlanOutcome::Skipped => println!("plan: skipped (--no-plan)"),
        PlanOutcome::Planned(p) => println!(
            "plan: order {} ({} segments, {:.1} s of motion); simulation is not replayed yet",
            p.order.join(" → "),
            p.segments.len(),
            p.total_duration_secs
        ),
        PlanOutcome::Failed(reason) => println!("plan: failed, logged as an error in the recording: {reason}"),
    }
    Ok(ExitCode::SUCCESS)
}
