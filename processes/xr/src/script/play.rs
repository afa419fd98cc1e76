//! Playing a script into controller frames at 90 Hz, one at a time, against the current
//! hierarchy state (aiming actions resolved when their time comes).

use glam::{DQuat, DVec3};
use tandem_journal::{GroupId, Pose, State};

use tandem_journal::frame::{ControllerFrame, Hand, HandFrame, AIM_FORWARD};
use crate::geometry::{Ray, SceneGeometry};
use crate::hulls::XrHulls;
use crate::openxr_space::{hold_untracked, quantize, Calibration, LastTracked};
use crate::select::{pick_hull, visible_hulls};
use tandem_session_file::FrameSample;

use super::*;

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
