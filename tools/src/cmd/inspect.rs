//! `tandem inspect JOURNAL [--at SEQ] [--json]`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use tandem_journal::{Journal, State};

use super::progress;

/// Arguments of `tandem inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The journal (.mcap).
    pub journal: PathBuf,
    /// Show the hierarchy right after this event (0: before any); default: the end.
    #[arg(long)]
    pub at: Option<u64>,
    /// Print JSON instead of a tree.
    #[arg(long)]
    pub json: bool,
}

/// Runs `tandem inspect`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let bar = progress::spinner(format!("reading {}", args.journal.display()));
    let journal = Journal::open(&args.journal)?;
    let seq = args.at.unwrap_or(journal.len());
    let state = journal.state_at(seq).with_context(|| format!("rebuilding {} at seq {seq}", args.journal.display()))?;
    bar.finish_and_clear();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&state.view())?);
    } else {
        print!("{}", render_tree(&journal, &state));
    }
    Ok(ExitCode::SUCCESS)
}

/// A readable tree of the hierarchy.
pub fn render_tree(journal: &Journal, state: &State) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} — scene {}, seq {} of {}, state {}{}",
        journal.name(),
        journal.scene.name,
        state.seq,
        journal.len(),
        &state.hash_hex()[..16],
        if state.is_exported() { ", exported" } else { "" }
    );
    fn walk(state: &State, id: tandem_journal::GroupId, depth: usize, out: &mut String) {
        let Some(g) = state.group(id) else { return };
        let pad = "  ".repeat(depth + 1);
        let _ = writeln!(out, "{pad}{} [{}]", g.id, g.mode.as_str());
        for &o in &g.objects {
            let obj = &state.objects()[o as usize];
            let t = obj.pose.translation;
            let _ = writeln!(out, "{pad}  - {} at [{:.3}, {:.3}, {:.3}] m", obj.name, t.x, t.y, t.z);
        }
        for &c in &g.children {
            walk(state, c, depth + 1, out);
        }
    }
    for root in state.roots() {
        walk(state, root, 0, &mut out);
    }
    let loose: Vec<&str> = state.objects().iter().filter(|o| o.group.is_none()).map(|o| o.name.as_str()).collect();
    if !loose.is_empty() {
        let _ = writeln!(out, "  ungrouped: {}", loose.join(", "));
    }
    out
}
