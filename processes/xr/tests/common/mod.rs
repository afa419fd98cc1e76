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


/// Writes a loader manifest for the test runtime into `dir` and returns its path (for
/// `XR_RUNTIME_JSON`). Also turns the Khronos core validation layer on for the instances created
/// from now on (Debian's `openxr-layer-corevalidation`), writing to `dir`/validation.txt:
/// [`assert_no_validation_errors`] checks it.
pub fn runtime_manifest(dir: &Path) -> std::path::PathBuf {
    // SAFETY (edition 2021: safe fn): the OpenXR tests run one at a time (their ENV lock)
    std::env::set_var("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation");
    std::env::set_var("XR_CORE_VALIDATION_EXPORT_TYPE", "text");
    std::env::set_var("XR_CORE_VALIDATION_FILE_NAME", dir.join("validation.txt"));
    tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(dir).expect("the test runtime's loader manifest")
}

#[cfg(feature = "device")]
/// The gear-train script's session as the test runtime plays it, cut to `frames` frames from
/// the first at or after `from_ns`, each head pose pitched down by `look_down_rad` about its
/// own x axis (the scripts' head looks level; a headset's field of view is wide). Returns the
/// script, the session and the moment of the first frame kept (what the grammar made of it).
pub fn gear_train_session_from(
    dir: &Path,
    from_ns: u64,
    frames: usize,
    look_down_rad: f32,
) -> (Script, tandem_openxr_test_runtime::session_file::SessionFile, tandem_xr::render::Moment) {
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let (_, mut session) = tandem_xr::session::record_openxr_session(&script, &dir.join("rec.mcap")).unwrap();
    let mut moment: Option<(usize, tandem_xr::render::Moment)> = None;
    let mut k = 0;
    tandem_xr::session::run_script_with(&script, &dir.join("run.mcap"), GrammarSettings::default(), |rec, out, state| {
        if moment.is_none() && rec.frame.time_ns >= from_ns {
            moment = Some((k, tandem_xr::render::Moment { frame: rec.frame, output: out.clone(), state: state.clone() }));
        }
        k += 1;
    })
    .unwrap();
    let (first, moment) = moment.unwrap();
    assert_eq!(k, session.frames.len());
    session.frames = session.frames[first..first + frames].to_vec();
    for f in &mut session.frames {
        let [x, y, z, w] = f.head.orientation;
        let q = glam::Quat::from_xyzw(x, y, z, w) * glam::Quat::from_rotation_x(-look_down_rad);
        f.head.orientation = q.to_array();
    }
    (script, session, moment)
}

/// The columns `x0..x0 + w` of an image.
#[cfg(feature = "device")]
pub fn crop(img: &tandem_xr::render::gpu::Image, x0: u32, w: u32) -> tandem_xr::render::gpu::Image {
    let mut rgba = Vec::with_capacity((w * img.height * 4) as usize);
    for y in 0..img.height {
        let start = ((y * img.width + x0) * 4) as usize;
        rgba.extend_from_slice(&img.rgba[start..start + (w * 4) as usize]);
    }
    tandem_xr::render::gpu::Image { width: w, height: img.height, rgba }
}

/// The validation layer (turned on by [`runtime_manifest`]) reported no error or warning for
/// `dir` (its report also holds debug lines, such as its start and end).
pub fn assert_no_validation_errors(dir: &Path) {
    let found = std::fs::read_to_string(dir.join("validation.txt")).unwrap_or_default();
    let bad: Vec<&str> = found.lines().filter(|l| l.contains("VALID_ERROR") || l.contains("VALID_WARNING")).collect();
    assert!(bad.is_empty(), "the OpenXR validation layer reported:\n{}", bad.join("\n"));
}
