//! Shared helpers: play a script (or hand-built frames) through the grammar against an
//! in-memory hierarchy, collecting what was accepted and refused.
#![allow(clippy::unwrap_used, dead_code)]

use std::path::Path;

use tandem_journal::{Edit, State};
use tandem_xr::grammar::{FrameOutput, Grammar, GrammarSettings, Rule};
use tandem_xr::script::{Script, ScriptPlayer};
use tandem_xr::{ControllerFrame, SceneGeometry};

/// What a played session gave.
pub struct Outcome {
    pub state: State,
    pub accepted: Vec<(u64, Rule, Edit)>,
    pub refused: Vec<(u64, Rule, String)>,
    pub outputs: Vec<FrameOutput>,
    pub frames: Vec<ControllerFrame>,
}

impl Outcome {
    pub fn rules(&self) -> Vec<Rule> {
        self.accepted.iter().map(|a| a.1).collect()
    }

    /// The output of the first frame at or after `t_s`.
    pub fn output_at(&self, t_s: f64) -> &FrameOutput {
        let t = (t_s * 1e9).round() as u64;
        self.outputs.iter().find(|o| o.time_ns >= t).unwrap()
    }
}

pub fn parse(text: &str) -> Script {
    Script::try_parse(text, Path::new("."), "inline", "inline").unwrap()
}

/// Plays script text.
pub fn play(text: &str) -> Outcome {
    let script = parse(text);
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    let mut state = State::new(&script.scene);
    let mut grammar = Grammar::new(geometry.clone(), GrammarSettings::default());
    let mut player = ScriptPlayer::new(script, geometry);
    let mut out = Outcome { state: state.clone(), accepted: vec![], refused: vec![], outputs: vec![], frames: vec![] };
    while let Some(frame) = player.next_frame(&state).unwrap() {
        let o = grammar.step(&frame, &state);
        for issued in &o.commands {
            match state.try_command(&issued.command) {
                Ok((edit, next)) => {
                    grammar.report(issued, Ok(()));
                    out.accepted.push((frame.time_ns, issued.rule, edit));
                    state = next;
                }
                Err(r) => {
                    assert!(!r.to_string().is_empty());
                    grammar.report(issued, Err(&r));
                    out.refused.push((frame.time_ns, issued.rule, r.to_string()));
                }
            }
        }
        out.outputs.push(o);
        out.frames.push(frame);
    }
    out.state = state;
    out
}

/// The hierarchy as (id, mode, parent, objects, children), in id order.
/// (id, mode, parent, objects, children).
pub type GroupRow = (u32, &'static str, Option<u32>, Vec<String>, Vec<u32>);

pub fn tree(state: &State) -> Vec<GroupRow> {
    state.view().groups.into_iter().map(|g| (g.id, g.mode.as_str(), g.parent, g.objects, g.children)).collect()
}

pub fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

pub fn repo_root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
