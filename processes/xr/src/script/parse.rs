//! Parsing a script (docs/scripts.md): its header (scene, poses) and its timed actions.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, EulerRot};
use tandem_journal::Scene;

use tandem_journal::frame::Hand;

use super::*;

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
