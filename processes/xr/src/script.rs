//! Scripted sessions: a human-writable timeline of controller actions (docs/scripts.md),
//! played into controller frames at 90 Hz. Aiming actions ("point at gear_a", "grip hull of
//! shaft_in") are resolved when their time comes, against the hierarchy as it is then, using
//! the grammar's own selection rules, so the frames select exactly what the script names.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, EulerRot};
use tandem_journal::{GroupId, Pose, Scene, State};

use crate::frame::{ControllerFrame, Hand, HandFrame, AIM_FORWARD};
use crate::geometry::{Ray, SceneGeometry};
use crate::hulls::XrHulls;
use crate::openxr_space::{hold_untracked, quantize, Calibration, LastTracked};
use tandem_session_file::FrameSample;
use crate::select::{pick_hull, visible_hulls};

/// Frames per second of a scripted session.
pub const FRAME_RATE_HZ: u64 = 90;
/// How long a script runs past its last action, in nanoseconds.
pub const TAIL_NS: u64 = 500_000_000;
/// How long `stick left|right` pushes the thumbstick, in nanoseconds.
pub const STICK_FLICK_NS: u64 = 100_000_000;
/// Default head position (metres): in front of the table, seated.
pub const DEFAULT_HEAD_M: [f64; 3] = [0.45, -0.80, 0.45];
/// Default left hand position (metres).
pub const DEFAULT_LEFT_M: [f64; 3] = [0.35, -0.60, 0.20];
/// Default right hand position (metres).
pub const DEFAULT_RIGHT_M: [f64; 3] = [0.55, -0.60, 0.20];

/// The time of frame `k` of a scripted session, in nanoseconds.
pub fn frame_time_ns(k: u64) -> u64 {
    k * 1_000_000_000 / FRAME_RATE_HZ
}

/// A script that could not be read, parsed or played; it names the line.
#[derive(Debug, thiserror::Error)]
pub enum ScriptError {
    /// The file could not be read.
    #[error("could not read script {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A line is wrong.
    #[error("{origin} line {line}: {message}")]
    Line {
        /// The script's name or path.
        origin: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong, and how to write it instead.
        message: String,
    },
    /// The script names no scene, or the scene does not load.
    #[error("{origin}: {message}")]
    Scene {
        /// The script.
        origin: String,
        /// What is wrong.
        message: String,
    },
}

/// A button the script can press.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Control {
    /// The trigger (value 1 when pressed).
    Trigger,
    /// The grip (squeeze value 1 when pressed).
    Grip,
    /// A or X.
    Primary,
    /// B or Y.
    Secondary,
    /// Menu.
    Menu,
    /// Thumbstick click.
    StickClick,
}

/// What a hand aims at.
#[derive(Clone, Debug, PartialEq)]
pub enum AimTarget {
    /// An object, by name (for the trigger).
    Object(String),
    /// The hull of the object's group, `up` levels above it (for the grip).
    HullOf {
        /// The object.
        object: String,
        /// How many parents up from the object's own group.
        up: u32,
    },
    /// A point in the world.
    Point(DVec3),
}

/// One action of the timeline.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Move the hand to a position, over a duration (0: at once).
    MoveTo {
        /// Target position.
        position: DVec3,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Move the hand by an offset.
    MoveBy {
        /// Offset.
        offset: DVec3,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Turn the hand to an orientation (roll, pitch, yaw in degrees, like scene files).
    TurnTo {
        /// Target orientation.
        rotation: DQuat,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Turn the hand by a world-frame rotation.
    TurnBy {
        /// The rotation.
        rotation: DQuat,
        /// Duration in ns.
        over_ns: u64,
    },
    /// Aim the ray at something.
    Point(AimTarget),
    /// Press a control (and keep it pressed).
    Press(Control),
    /// Release a control.
    Release(Control),
    /// Press a control and release it after a duration.
    HoldFor(Control, u64),
    /// Set the trigger or grip to an analog value.
    SetAnalog(Control, f64),
    /// Push the thumbstick left (−1) or right (+1) briefly.
    Stick(f64),
    /// Lose or regain tracking of the hand.
    Tracking(bool),
    /// Move the head.
    Head(DVec3),
    /// End the session.
    End,
}

/// A timed action and the line it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedAction {
    /// When, in ns of script time.
    pub at_ns: u64,
    /// Which hands (both for `both`).
    pub hands: Vec<Hand>,
    /// What.
    pub action: Action,
    /// 1-based line number in the script.
    pub line: usize,
}

/// A parsed script.
#[derive(Clone, Debug)]
pub struct Script {
    /// The script's name (`name` line, or the file stem).
    pub name: String,
    /// Where it came from (for messages).
    pub origin: String,
    /// The scene as named in the script.
    pub scene_ref: String,
    /// The loaded scene.
    pub scene: Scene,
    /// Initial head position.
    pub head_m: DVec3,
    /// Initial hand positions, left then right.
    pub hands_m: [DVec3; 2],
    /// The timeline, in time order.
    pub actions: Vec<TimedAction>,
    /// When the session ends (ns).
    pub end_ns: u64,
}

fn tokens(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut in_vec = false;
    let mut in_quote = false;
    for c in line.chars() {
        if in_quote {
            if c == '"' {
                in_quote = false;
                out.push(std::mem::take(&mut cur));
            } else {
                cur.push(c);
            }
            continue;
        }
        match c {
            '#' if !in_vec => break,
            '"' if !in_vec => in_quote = true,
            '[' if !in_vec => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                in_vec = true;
                cur.push('[');
            }
            ']' if in_vec => {
                cur.push(']');
                in_vec = false;
                out.push(std::mem::take(&mut cur));
            }
            c if c.is_whitespace() && !in_vec => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
            c => cur.push(c),
        }
    }
    if in_vec {
        return Err("a '[' is not closed by ']'".into());
    }
    if in_quote {
        return Err("a '\"' is not closed".into());
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    Ok(out)
}

fn parse_vec3(tok: &str, what: &str) -> Result<DVec3, String> {
    let inner = tok
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'))
        .ok_or_else(|| format!("{what} must be written [x, y, z], got {tok:?}"))?;
    let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("{what} needs three numbers [x, y, z], got {} in {tok}", parts.len()));
    }
    let mut v = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        v[k] = p.parse::<f64>().map_err(|_| format!("{what}: {p:?} is not a number"))?;
        if !v[k].is_finite() {
            return Err(format!("{what}: {p} is not finite"));
        }
    }
    Ok(DVec3::from_array(v))
}

fn parse_seconds_ns(tok: &str, what: &str) -> Result<u64, String> {
    let t = tok.strip_suffix('s').unwrap_or(tok);
    let secs: f64 = t.parse().map_err(|_| format!("{what} {tok:?} is not a number of seconds"))?;
    if !(0.0..1.0e6).contains(&secs) {
        return Err(format!("{what} {tok} must be between 0 and 1e6 seconds"));
    }
    Ok((secs * 1e9).round() as u64)
}

fn rpy_quat(v: DVec3) -> DQuat {
    DQuat::from_euler(EulerRot::ZYX, v.z.to_radians(), v.y.to_radians(), v.x.to_radians())
}

fn parse_control(tok: &str, hands: &[Hand]) -> Result<Control, String> {
    let side = |h: Hand, want: Hand, name: &str| {
        if h == want {
            Ok(())
        } else {
            Err(format!(
                "the {} controller has no {name} button (A and B are on the right, X and Y on the left; or write primary/secondary)",
                h.as_str()
            ))
        }
    };
    Ok(match tok {
        "trigger" => Control::Trigger,
        "grip" | "squeeze" => Control::Grip,
        "primary" => Control::Primary,
        "secondary" => Control::Secondary,
        "a" | "b" | "x" | "y" => {
            let want = if tok == "a" || tok == "b" { Hand::Right } else { Hand::Left };
            for &h in hands {
                side(h, want, &tok.to_uppercase())?;
            }
            if tok == "a" || tok == "x" {
                Control::Primary
            } else {
                Control::Secondary
            }
        }
        "menu" => Control::Menu,
        "stick-click" => Control::StickClick,
        other => {
            return Err(format!(
                "unknown control {other:?}: use trigger, grip, a, b, x, y, primary, secondary, menu or stick-click"
            ))
        }
    })
}

fn parse_over(rest: &[String]) -> Result<u64, String> {
    match rest {
        [] => Ok(0),
        [o, s] if o == "over" => parse_seconds_ns(s, "duration"),
        _ => Err(format!("expected nothing or `over SECONDS` here, got {:?}", rest.join(" "))),
    }
}

fn parse_aim(rest: &[String], scene: &Scene) -> Result<AimTarget, String> {
    let known = |name: &str| -> Result<(), String> {
        if scene.object_index(name).is_some() {
            Ok(())
        } else {
            let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
            Err(format!("scene {} has no object {name:?} (it has {})", scene.name, names.join(", ")))
        }
    };
    match rest {
        [v] if v.starts_with('[') => Ok(AimTarget::Point(parse_vec3(v, "point")?)),
        [h, of, name, tail @ ..] if h == "hull" && of == "of" => {
            known(name)?;
            let up = match tail {
                [] => 0,
                [u, n] if u == "up" => {
                    n.parse::<u32>().map_err(|_| format!("`up {n}`: {n:?} is not a whole number"))?
                }
                _ => {
                    return Err(format!("after `hull of {name}` expected nothing or `up N`, got {:?}", tail.join(" ")))
                }
            };
            Ok(AimTarget::HullOf { object: name.clone(), up })
        }
        [name] => {
            known(name)?;
            Ok(AimTarget::Object(name.clone()))
        }
        _ => Err(format!("expected `OBJECT`, `hull of OBJECT [up N]` or `[x, y, z]`, got {:?}", rest.join(" "))),
    }
}

/// Parses one action; returns the actions it expands to.
fn parse_action(words: &[String], hands: &[Hand], scene: &Scene) -> Result<Vec<Action>, String> {
    let Some((verb, rest)) = words.split_first() else {
        return Err("the line has a time and a hand but no action".into());
    };
    let one = |a: Action| Ok(vec![a]);
    match verb.as_str() {
        "at" => match rest {
            [v] => one(Action::MoveTo { position: parse_vec3(v, "position")?, over_ns: 0 }),
            _ => Err("write `at [x, y, z]`".into()),
        },
        "move" => match rest {
            [to, v, tail @ ..] if to == "to" => {
                one(Action::MoveTo { position: parse_vec3(v, "position")?, over_ns: parse_over(tail)? })
            }
            [by, v, tail @ ..] if by == "by" => {
                one(Action::MoveBy { offset: parse_vec3(v, "offset")?, over_ns: parse_over(tail)? })
            }
            _ => Err("write `move to [x, y, z] [over S]` or `move by [dx, dy, dz] [over S]`".into()),
        },
        "turn" => match rest {
            [to, v, tail @ ..] if to == "to" => {
                one(Action::TurnTo { rotation: rpy_quat(parse_vec3(v, "roll, pitch, yaw")?), over_ns: parse_over(tail)? })
            }
            [by, v, tail @ ..] if by == "by" => {
                one(Action::TurnBy { rotation: rpy_quat(parse_vec3(v, "roll, pitch, yaw")?), over_ns: parse_over(tail)? })
            }
            _ => Err("write `turn to [roll, pitch, yaw] [over S]` or `turn by [...]` (degrees)".into()),
        },
        "point" => match rest {
            [at, tail @ ..] if at == "at" => one(Action::Point(parse_aim(tail, scene)?)),
            _ => Err("write `point at OBJECT`, `point at hull of OBJECT [up N]` or `point at [x, y, z]`".into()),
        },
        "press" | "release" => match rest {
            [c] => {
                let c = parse_control(c, hands)?;
                one(if verb == "press" { Action::Press(c) } else { Action::Release(c) })
            }
            _ => Err(format!("write `{verb} CONTROL` (trigger, grip, a, b, x, y, menu, stick-click)")),
        },
        "hold" => match rest {
            [c, f, s] if f == "for" => one(Action::HoldFor(parse_control(c, hands)?, parse_seconds_ns(s, "duration")?)),
            _ => Err("write `hold CONTROL for SECONDS`".into()),
        },
        "set" => match rest {
            [c, v] => {
                let c = parse_control(c, hands)?;
                if !matches!(c, Control::Trigger | Control::Grip) {
                    return Err("only trigger and grip have analog values".into());
                }
                let x: f64 = v.parse().map_err(|_| format!("{v:?} is not a number"))?;
                if !(0.0..=1.0).contains(&x) {
                    return Err(format!("analog value {x} must be between 0 and 1"));
                }
                one(Action::SetAnalog(c, x))
            }
            _ => Err("write `set trigger VALUE` or `set grip VALUE` (0 to 1)".into()),
        },
        "trigger" => Ok(vec![Action::Point(parse_aim(rest, scene)?), Action::Press(Control::Trigger)]),
        "grip" => {
            let aim = parse_aim(rest, scene)?;
            if !matches!(aim, AimTarget::HullOf { .. }) {
                return Err("the grip selects hulls: write `grip hull of OBJECT [up N]`".into());
            }
            Ok(vec![Action::Point(aim), Action::Press(Control::Grip)])
        }
        "stick" => match rest {
            [d] if d == "left" => one(Action::Stick(-1.0)),
            [d] if d == "right" => one(Action::Stick(1.0)),
            _ => Err("write `stick left` (undo) or `stick right` (redo)".into()),
        },
        "lose" if rest == ["tracking"] => one(Action::Tracking(false)),
        "regain" if rest == ["tracking"] => one(Action::Tracking(true)),
        other => Err(format!(
            "unknown action {other:?}: use at, move, turn, point, press, release, hold, set, trigger, grip, stick, lose tracking, regain tracking"
        )),
    }
}

impl Script {
    /// Reads and parses a script file; a scene path in it is relative to the file's folder.
    pub fn try_load(path: &Path) -> Result<Script, ScriptError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ScriptError::Io { path: path.display().to_string(), source })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("script");
        Script::try_parse(&text, dir, &path.display().to_string(), stem)
    }

    /// Parses script text; `base_dir` resolves a scene path, `origin` names it in errors.
    pub fn try_parse(text: &str, base_dir: &Path, origin: &str, default_name: &str) -> Result<Script, ScriptError> {
        let err = |line: usize, message: String| ScriptError::Line { origin: origin.to_string(), line, message };
        let mut name = default_name.to_string();
        let mut scene: Option<(String, Scene)> = None;
        let mut head_m = DVec3::from_array(DEFAULT_HEAD_M);
        let mut hands_m = [DVec3::from_array(DEFAULT_LEFT_M), DVec3::from_array(DEFAULT_RIGHT_M)];
        let mut actions: Vec<TimedAction> = Vec::new();
        // where the scene, head, left and right hand are set (0: not set)
        let mut header_lines = [0usize; 4];
        let mut end_ns: Option<u64> = None;
        let mut last_ns = 0u64;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let words = tokens(raw).map_err(|m| err(line, m))?;
            let Some(first) = words.first() else { continue };
            let starts_with_time = first.chars().next().is_some_and(|c| c.is_ascii_digit());
            if !starts_with_time {
                if !actions.is_empty() {
                    return Err(err(line, format!("{first:?} is a header line; put it before the timeline")));
                }
                match (first.as_str(), &words[1..]) {
                    ("scene", [s]) => {
                        if scene.is_some() {
                            return Err(err(line, "the scene is named twice".into()));
                        }
                        let loaded = if s.ends_with(".toml") {
                            Scene::try_load(&resolve(base_dir, s))
                        } else {
                            tandem_journal::scene::load_bundled_scene(s)
                        };
                        let sc = loaded.map_err(|e| err(line, format!("scene {s:?}: {e}")))?;
                        scene = Some((s.clone(), sc));
                        header_lines[0] = line;
                    }
                    ("name", [n]) => name = n.clone(),
                    ("head", [v]) => {
                        head_m = parse_vec3(v, "head position").map_err(|m| err(line, m))?;
                        header_lines[1] = line;
                    }
                    ("left", [v]) => {
                        hands_m[0] = parse_vec3(v, "left hand position").map_err(|m| err(line, m))?;
                        header_lines[2] = line;
                    }
                    ("right", [v]) => {
                        hands_m[1] = parse_vec3(v, "right hand position").map_err(|m| err(line, m))?;
                        header_lines[3] = line;
                    }
                    (h, _) => {
                        return Err(err(
                            line,
                            format!(
                                "expected a header (`scene NAME`, `name NAME`, `head [x, y, z]`, `left [x, y, z]`, `right [x, y, z]`) or a timeline line `SECONDS HAND ACTION`, got {h:?}"
                            ),
                        ))
                    }
                }
                continue;
            }
            let Some((_, sc)) = &scene else {
                return Err(err(line, "name the scene (`scene gear-train`) before the timeline".into()));
            };
            let at_ns = parse_seconds_ns(first, "time").map_err(|m| err(line, m))?;
            if at_ns < last_ns {
                return Err(err(
                    line,
                    format!(
                        "time {} s is before the previous line's {} s; keep the timeline in order",
                        at_ns as f64 * 1e-9,
                        last_ns as f64 * 1e-9
                    ),
                ));
            }
            last_ns = at_ns;
            let Some(who) = words.get(1) else {
                return Err(err(line, "expected a hand (left, right, both) or `end` after the time".into()));
            };
            if who == "end" {
                if words.len() > 2 {
                    return Err(err(line, "`end` takes nothing after it".into()));
                }
                end_ns = Some(at_ns);
                actions.push(TimedAction { at_ns, hands: vec![], action: Action::End, line });
                continue;
            }
            if who == "head" {
                let a = match &words[2..] {
                    [at, v] if at == "at" => Action::Head(parse_vec3(v, "head position").map_err(|m| err(line, m))?),
                    _ => return Err(err(line, "write `SECONDS head at [x, y, z]`".into())),
                };
                actions.push(TimedAction { at_ns, hands: vec![], action: a, line });
                continue;
            }
            let hands = match who.as_str() {
                "left" => vec![Hand::Left],
                "right" => vec![Hand::Right],
                "both" => vec![Hand::Left, Hand::Right],
                other => return Err(err(line, format!("{other:?} is not a hand: use left, right or both"))),
            };
            for action in parse_action(&words[2..], &hands, sc).map_err(|m| err(line, m))? {
                actions.push(TimedAction { at_ns, hands: hands.clone(), action, line });
            }
        }
        let Some((scene_ref, scene)) = scene else {
            return Err(ScriptError::Scene {
                origin: origin.to_string(),
                message: "the script names no scene (`scene gear-train`)".into(),
            });
        };
        // every position the script writes stays within reach of the table (refused plainly
        // here; `move by` targets when the session plays them)
        let headers = [("head position", head_m), ("left hand position", hands_m[0]), ("right hand position", hands_m[1])];
        for (k, (what, p)) in headers.into_iter().enumerate() {
            let line = if header_lines[k + 1] > 0 { header_lines[k + 1] } else { header_lines[0] };
            scene.table.check_reach(what, p).map_err(|m| err(line, m))?;
        }
        for a in &actions {
            match a.action {
                Action::MoveTo { position, .. } => scene.table.check_reach("hand position", position),
                Action::Head(p) => scene.table.check_reach("head position", p),
                _ => Ok(()),
            }
            .map_err(|m| err(a.line, m))?;
        }
        let last_effect = actions
            .iter()
            .map(|a| {
                a.at_ns
                    + match a.action {
                        Action::MoveTo { over_ns, .. }
                        | Action::MoveBy { over_ns, .. }
                        | Action::TurnTo { over_ns, .. }
                        | Action::TurnBy { over_ns, .. }
                        | Action::HoldFor(_, over_ns) => over_ns,
                        Action::Stick(_) => STICK_FLICK_NS,
                        _ => 0,
                    }
            })
            .max()
            .unwrap_or(0);
        let end_ns = end_ns.unwrap_or(last_effect + TAIL_NS);
        Ok(Script { name, origin: origin.to_string(), scene_ref, scene, head_m, hands_m, actions, end_ns })
    }
}

fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

#[derive(Clone, Copy, Debug)]
struct Motion<T> {
    from: T,
    to: T,
    start_ns: u64,
    over_ns: u64,
}

impl<T: Copy> Motion<T> {
    fn fraction(&self, t: u64) -> f64 {
        if self.over_ns == 0 || t >= self.start_ns + self.over_ns {
            1.0
        } else {
            (t.saturating_sub(self.start_ns)) as f64 / self.over_ns as f64
        }
    }
}

#[derive(Clone, Debug)]
struct PlayerHand {
    position: DVec3,
    rotation: DQuat,
    frame: HandFrame,
    moving: Option<Motion<DVec3>>,
    turning: Option<Motion<DQuat>>,
    releases: Vec<(u64, Control)>,
    stick_until: Option<u64>,
}

/// Plays a script into frames, one at a time, against the current hierarchy state.
#[derive(Debug)]
pub struct ScriptPlayer {
    script: Script,
    geometry: SceneGeometry,
    hulls: XrHulls,
    /// Whether the grammar shows every hull (the player follows the thumbstick clicks it plays).
    show_all_hulls: bool,
    hands: [PlayerHand; 2],
    head: DVec3,
    next_action: usize,
    k: u64,
    ended: bool,
    calibration: Calibration,
    last_tracked: LastTracked,
    last_sample: Option<FrameSample>,
}

/// Straight down: the hands' starting orientation (the aim ray along −z of the world).
fn down() -> DQuat {
    DQuat::IDENTITY
}

impl ScriptPlayer {
    /// A player at the start of the script.
    pub fn new(script: Script, geometry: SceneGeometry) -> ScriptPlayer {
        let hulls = XrHulls::new(&geometry);
        let hand = |p: DVec3| PlayerHand {
            position: p,
            rotation: down(),
            frame: HandFrame::default(),
            moving: None,
            turning: None,
            releases: Vec::new(),
            stick_until: None,
        };
        let hands = [hand(script.hands_m[0]), hand(script.hands_m[1])];
        let head = script.head_m;
        ScriptPlayer {
            script,
            geometry,
            hulls,
            show_all_hulls: false,
            hands,
            head,
            next_action: 0,
            k: 0,
            ended: false,
            calibration: Calibration::default(),
            last_tracked: Default::default(),
            last_sample: None,
        }
    }

    /// The script being played.
    pub fn script(&self) -> &Script {
        &self.script
    }

    /// The last frame as an OpenXR runtime reports it (stage space, `f32`), for the test
    /// runtime's session file.
    pub fn last_sample(&self) -> Option<&FrameSample> {
        self.last_sample.as_ref()
    }

    /// The next frame, or `None` when the script has ended. `state` is the hierarchy the frame
    /// will be interpreted against.
    pub fn next_frame(&mut self, state: &State) -> Result<Option<ControllerFrame>, ScriptError> {
        let t = frame_time_ns(self.k);
        if self.ended || t > self.script.end_ns {
            return Ok(None);
        }
        self.hulls.update(state);
        // timed releases first, then the actions that are due, in file order
        for ph in &mut self.hands {
            let due: Vec<Control> = ph.releases.iter().filter(|(at, _)| *at <= t).map(|(_, c)| *c).collect();
            ph.releases.retain(|(at, _)| *at > t);
            for c in due {
                set_control(&mut ph.frame, c, false);
            }
            if ph.stick_until.is_some_and(|u| u <= t) {
                ph.frame.thumbstick = [0.0, 0.0];
                ph.stick_until = None;
            }
        }
        for ph in &mut self.hands {
            advance(ph, t);
        }
        while let Some(a) = self.script.actions.get(self.next_action) {
            if a.at_ns > t {
                break;
            }
            let a = a.clone();
            self.next_action += 1;
            self.apply(&a, t, state)?;
            if self.ended {
                return Ok(None);
            }
        }
        for ph in &mut self.hands {
            advance(ph, t);
        }
        // the frame as OpenXR would deliver it (f32 in stage space, see openxr_space)
        let (mut sample, mut frame) = quantize(&self.calibration, &self.frame_at(t));
        hold_untracked(&mut self.last_tracked, &mut frame);
        for (k, h) in [&frame.left, &frame.right].into_iter().enumerate() {
            // an untracked hand's sample holds the pose it reports (the runtime does not serve it)
            if !h.tracking.aim {
                sample.hands[k].aim = self.calibration.to_stage(&h.aim);
            }
            if !h.tracking.grip {
                sample.hands[k].grip = self.calibration.to_stage(&h.grip);
            }
        }
        self.last_sample = Some(sample);
        self.k += 1;
        Ok(Some(frame))
    }

    fn frame_at(&self, t: u64) -> ControllerFrame {
        let mut f = ControllerFrame {
            time_ns: t,
            head: Pose::new(self.head, DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2)),
            ..ControllerFrame::default()
        };
        for h in Hand::BOTH {
            let ph = &self.hands[h.index()];
            let mut hf = ph.frame;
            let pose = Pose::new(ph.position, ph.rotation.normalize());
            hf.aim = pose;
            hf.grip = pose;
            *f.hand_mut(h) = hf;
        }
        f
    }

    fn apply(&mut self, a: &TimedAction, t: u64, state: &State) -> Result<(), ScriptError> {
        let err = |message: String| ScriptError::Line { origin: self.script.origin.clone(), line: a.line, message };
        match &a.action {
            Action::End => {
                self.ended = true;
                return Ok(());
            }
            Action::Head(p) => {
                self.head = *p;
                return Ok(());
            }
            _ => {}
        }
        for &h in &a.hands {
            advance(&mut self.hands[h.index()], t);
            match &a.action {
                Action::MoveTo { position, over_ns } => {
                    let ph = &mut self.hands[h.index()];
                    ph.moving = Some(Motion { from: ph.position, to: *position, start_ns: t, over_ns: *over_ns });
                }
                Action::MoveBy { offset, over_ns } => {
                    let to = self.hands[h.index()].position + *offset;
                    self.script.scene.table.check_reach(&format!("the {} hand's position", h.as_str()), to).map_err(&err)?;
                    let ph = &mut self.hands[h.index()];
                    ph.moving =
                        Some(Motion { from: ph.position, to: ph.position + *offset, start_ns: t, over_ns: *over_ns });
                }
                Action::TurnTo { rotation, over_ns } => {
                    let ph = &mut self.hands[h.index()];
                    ph.turning = Some(Motion { from: ph.rotation, to: *rotation, start_ns: t, over_ns: *over_ns });
                }
                Action::TurnBy { rotation, over_ns } => {
                    let ph = &mut self.hands[h.index()];
                    ph.turning = Some(Motion {
                        from: ph.rotation,
                        to: (*rotation * ph.rotation).normalize(),
                        start_ns: t,
                        over_ns: *over_ns,
                    });
                }
                Action::Point(target) => {
                    let dir = self.aim_direction(h, target, state).map_err(&err)?;
                    let ph = &mut self.hands[h.index()];
                    ph.turning = None;
                    ph.rotation = DQuat::from_rotation_arc(AIM_FORWARD, dir);
                }
                Action::Press(c) => {
                    toggle_on_click(&mut self.show_all_hulls, &self.hands[h.index()].frame, *c);
                    set_control(&mut self.hands[h.index()].frame, *c, true)
                }
                Action::Release(c) => set_control(&mut self.hands[h.index()].frame, *c, false),
                Action::HoldFor(c, d) => {
                    toggle_on_click(&mut self.show_all_hulls, &self.hands[h.index()].frame, *c);
                    let ph = &mut self.hands[h.index()];
                    set_control(&mut ph.frame, *c, true);
                    ph.releases.push((t + d, *c));
                }
                Action::SetAnalog(Control::Grip, v) => self.hands[h.index()].frame.squeeze = *v,
                Action::SetAnalog(_, v) => self.hands[h.index()].frame.trigger = *v,
                Action::Stick(x) => {
                    let ph = &mut self.hands[h.index()];
                    ph.frame.thumbstick = [*x, 0.0];
                    ph.stick_until = Some(t + STICK_FLICK_NS);
                }
                Action::Tracking(on) => {
                    let tr = &mut self.hands[h.index()].frame.tracking;
                    tr.aim = *on;
                    tr.grip = *on;
                }
                Action::End | Action::Head(_) => {}
            }
        }
        Ok(())
    }

    /// A unit direction from the hand that makes the grammar select `target`.
    fn aim_direction(&self, h: Hand, target: &AimTarget, state: &State) -> Result<DVec3, String> {
        let origin = self.hands[h.index()].position;
        match target {
            AimTarget::Point(p) => {
                let d = *p - origin;
                if d.length() < 1e-9 {
                    return Err("the hand is at the point it should aim at".into());
                }
                Ok(d.normalize())
            }
            AimTarget::Object(name) => {
                let idx = state.object_index(name).ok_or_else(|| format!("there is no object {name}"))? as usize;
                let pose = state.objects()[idx].pose;
                let shape = &self.geometry.shapes[idx];
                let mut candidates = vec![pose.translation];
                let mut tri: Vec<(f64, usize, DVec3)> = shape
                    .triangles
                    .iter()
                    .enumerate()
                    .map(|(k, t)| {
                        let c = t.iter().map(|&i| shape.vertices[i as usize]).sum::<DVec3>() / 3.0;
                        let w = pose.transform_point(c);
                        ((w - origin).length(), k, w)
                    })
                    .collect();
                tri.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                candidates.extend(tri.iter().map(|c| c.2));
                for c in candidates {
                    let d = c - origin;
                    if d.length() < 1e-9 {
                        continue;
                    }
                    let ray = Ray { origin, direction: d.normalize() };
                    if self.geometry.pick_object(state, &ray).map(|(i, _)| i) == Some(idx) {
                        return Ok(ray.direction);
                    }
                }
                Err(format!(
                    "no ray from the {} hand at {} m reaches {name} before another object; move the hand first",
                    h.as_str(),
                    tandem_journal::human::vec3(origin)
                ))
            }
            AimTarget::HullOf { object, up } => {
                let o = state.object(object).ok_or_else(|| format!("there is no object {object}"))?;
                let mut g: GroupId = o.group.ok_or_else(|| format!("{object} is in no group, so it has no hull"))?;
                for k in 0..*up {
                    g = state
                        .group(g)
                        .and_then(|gr| gr.parent)
                        .ok_or_else(|| format!("{g} has no parent ({k} levels above {object}'s group)"))?;
                }
                let hulls = self.hulls.current();
                let hull = hulls.get(g).ok_or_else(|| format!("{g} has no hull"))?;
                // the frame this hand will produce, for visibility
                let mut positions = Vec::new();
                for other in Hand::BOTH {
                    let ph = &self.hands[other.index()];
                    if ph.frame.tracking.grip {
                        positions.push(ph.position);
                    }
                }
                let visible = visible_hulls(hulls, state, &positions, self.show_all_hulls);
                if visible.binary_search(&g).is_err() {
                    return Err(format!(
                        "{g} (the hull of {object}{}) is not visible: bring a hand inside its parent's hull first",
                        if *up > 0 { format!(" up {up}") } else { String::new() }
                    ));
                }
                let centre = hull.vertices.iter().copied().sum::<DVec3>() / hull.vertices.len().max(1) as f64;
                let mut candidates = vec![centre];
                candidates.extend(hull.vertices.iter().map(|v| centre.lerp(*v, 0.8)));
                candidates.extend(hull.vertices.iter().map(|v| centre.lerp(*v, 0.4)));
                for c in candidates {
                    let d = c - origin;
                    if d.length() < 1e-9 {
                        continue;
                    }
                    let ray = Ray { origin, direction: d.normalize() };
                    if pick_hull(hulls, &visible, state, &ray).map(|(x, _)| x) == Some(g) {
                        return Ok(ray.direction);
                    }
                }
                Err(format!(
                    "no ray from the {} hand selects {g}: a deeper visible hull is in the way (grip that one, release, and grip again at once to select its parent; docs/interaction.md)",
                    h.as_str()
                ))
            }
        }
    }
}

/// A thumbstick click about to be pressed toggles the grammar's show-all (as it will see it).
fn toggle_on_click(show_all: &mut bool, f: &HandFrame, c: Control) {
    if c == Control::StickClick && !f.buttons.thumbstick_click {
        *show_all = !*show_all;
    }
}

fn set_control(f: &mut HandFrame, c: Control, on: bool) {
    let v = if on { 1.0 } else { 0.0 };
    match c {
        Control::Trigger => f.trigger = v,
        Control::Grip => f.squeeze = v,
        Control::Primary => f.buttons.primary = on,
        Control::Secondary => f.buttons.secondary = on,
        Control::Menu => f.buttons.menu = on,
        Control::StickClick => f.buttons.thumbstick_click = on,
    }
}

fn advance(ph: &mut PlayerHand, t: u64) {
    if let Some(m) = ph.moving {
        let s = m.fraction(t);
        ph.position = m.from.lerp(m.to, s);
        if s >= 1.0 {
            ph.moving = None;
        }
    }
    if let Some(m) = ph.turning {
        let s = m.fraction(t);
        ph.rotation = m.from.slerp(m.to, s).normalize();
        if s >= 1.0 {
            ph.turning = None;
        }
    }
}
