//! `tandem stats JOURNAL... [--json | --csv] [--plot DIR] [--idle-gap-s S]`: the study measures
//! of each session and their aggregates by condition (docs/stats.md), from tandem-study.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use tandem_journal::Journal;
use tandem_study::plot::{distributions_png, timeline_png};
use tandem_study::{aggregate, session_stats, to_csv, ConditionStats, SessionStats, StatsSettings};

/// Arguments of `tandem stats`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journals (.mcap), one session each.
    #[arg(required = true)]
    pub journals: Vec<PathBuf>,
    /// Print JSON: {"sessions": [...], "conditions": [...]}.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// Print CSV: one row per session, one column per measure.
    #[arg(long)]
    pub csv: bool,
    /// Also write PNG plots into DIR: timeline-<journal>.png per session and by-condition.png.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// A pause between edits at least this long counts as an idle gap (seconds).
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub idle_gap_s: f64,
}

/// Runs `tandem stats`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.idle_gap_s.is_finite() && args.idle_gap_s > 0.0,
        "--idle-gap-s must be a positive number of seconds, got {}",
        args.idle_gap_s
    );
    let settings = StatsSettings {
        idle_gap_s: args.idle_gap_s,
    };
    let mut sessions = Vec::with_capacity(args.journals.len());
    for path in &args.journals {
        let j = Journal::open(path).with_context(|| format!("reading {}", path.display()))?;
        sessions.push(session_stats(&j, &settings)?);
    }
    let conditions = aggregate(&sessions);
    if let Some(dir) = &args.plot {
        write_plots(dir, &args.journals, &sessions)?;
    }
    if args.json {
        let v = serde_json::json!({ "sessions": sessions, "conditions": conditions });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if args.csv {
        print!("{}", to_csv(&sessions));
    } else {
        print!("{}", render(&sessions, &conditions));
    }
    Ok(ExitCode::SUCCESS)
}

fn write_plots(dir: &Path, journals: &[PathBuf], sessions: &[SessionStats]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut names = std::collections::BTreeSet::new();
    for (path, s) in journals.iter().zip(sessions) {
        // journal.mcap in different folders: name the plot after the folder
        let stem = match path.file_stem().and_then(|s| s.to_str()) {
            Some("journal") | None => path
                .parent()
                .and_then(|p| p.file_name())
                .and_then(|s| s.to_str())
                .unwrap_or("session"),
            Some(stem) => stem,
        };
        let mut name = format!("timeline-{stem}.png");
        let mut k = 2;
        while !names.insert(name.clone()) {
            name = format!("timeline-{stem}-{k}.png");
            k += 1;
        }
        let out = dir.join(&name);
        timeline_png(s, &out)?;
        eprintln!("wrote {}", out.display());
    }
    let out = dir.join("by-condition.png");
    distributions_png(sessions, &out)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map(|v| format!("{v:.2} {unit}"))
        .unwrap_or_else(|| "—".into())
}

/// A readable report.
pub fn render(sessions: &[SessionStats], conditions: &[ConditionStats]) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    for s in sessions {
        let _ = writeln!(
            out,
            "{} — {} on {} ({})",
            s.journal, s.session, s.scene, s.study
        );
        let _ = writeln!(
            out,
            "  {} events, {} frames, {:.2} s; time to export {}",
            s.events,
            s.frames,
            s.duration_s,
            opt(s.time_to_export_s, "s")
        );
        let kinds: Vec<String> = s
            .edits_by_kind
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k} {n}"))
            .collect();
        let _ = writeln!(out, "  edits: {}", kinds.join(", "));
        match &s.refusals_by_reason {
            Some(r) => {
                let rs: Vec<String> = r
                    .iter()
                    .filter(|(_, n)| **n > 0)
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect();
                let _ = writeln!(
                    out,
                    "  refused: {} ({})",
                    s.refusals.unwrap_or(0),
                    if rs.is_empty() {
                        "none".into()
                    } else {
                        rs.join(", ")
                    }
                );
            }
            None => {
                let _ = writeln!(
                    out,
                    "  refused: unknown (the journal has no frames to replay)"
                );
            }
        }
        let m = &s.modes;
        let _ = writeln!(
            out,
            "  groups: {} made, {} nesting levels, mean span {}; at the end {} relative, {} absolute; toggles {} to absolute, {} to relative",
            s.groups_created,
            s.nesting_levels,
            opt(s.mean_group_span_s, "s"),
            m.final_relative,
            m.final_absolute,
            m.toggles_to_absolute,
            m.toggles_to_relative
        );
        if let Some(h) = &s.hands {
            let _ = writeln!(
                out,
                "  hands: commands {} left, {} right ({} two-handed); engaged {:.2} s left only, {:.2} s right only, {:.2} s both; travel {:.3} m left, {:.3} m right",
                h.commands_left, h.commands_right, h.commands_bimanual, h.left_only_s, h.right_only_s, h.both_s, h.travel_left_m, h.travel_right_m
            );
        }
        let i = &s.idle;
        let _ = writeln!(
            out,
            "  idle: {} gaps ≥ {:.1} s ({:.2} s in all), longest pause {:.2} s, median {:.2} s",
            i.gaps, i.threshold_s, i.total_s, i.longest_s, i.median_s
        );
    }
    for c in conditions {
        let _ = writeln!(out, "condition {}: {} sessions", c.condition, c.sessions);
        for key in [
            "time_to_export_s",
            "events",
            "refusals",
            "undo",
            "redo",
            "nesting_levels",
            "hands.travel_left_m",
            "hands.travel_right_m",
            "idle.total_s",
        ] {
            if let Some(m) = c.measures.get(key) {
                let sd =
                    m.sd.map(|v| format!("{v:.2}"))
                        .unwrap_or_else(|| "—".into());
                let _ = writeln!(
                    out,
                    "  {key:<22} n {}  mean {:.2}  sd {sd}  median {:.2}  [{:.2}, {:.2}]",
                    m.n, m.mean, m.median, m.min, m.max
                );
            }
        }
    }
    out
}
