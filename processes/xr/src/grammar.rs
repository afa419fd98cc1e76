//! The bimanual interaction grammar: a state machine from controller frames to edit commands,
//! with every rule of the paper's section 3.1. It is pure: `step` reads a frame and the
//! hierarchy state and returns what to submit and what to draw; the caller submits the
//! commands and reports refusals back with [`Grammar::report`] (shown as feedback).
//!
//! The commands a frame yields depend only on the frame, the state it is interpreted against
//! and earlier frames, never on whether earlier commands were accepted; so replaying the raw
//! frames against the same state versions reproduces the same commands.

use serde::{Deserialize, Serialize};
use tandem_journal::{Command, GroupId, Pose, Rejection, State};

use tandem_journal::frame::{ControllerFrame, Hand, HandFrame};
use crate::geometry::{Ray, SceneGeometry};
use crate::hulls::{FrameHulls, XrHulls};
use crate::select::{flag_ungrouped_inside, pick_hull, visible_hulls, FlaggedObject};

/// The grammar's tunable settings (recorded in the journal's metadata).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrammarSettings {
    /// An analog trigger or squeeze counts as pressed once its value reaches this.
    pub press_threshold: f64,
    /// ... and as released once it falls to this (hysteresis).
    pub release_threshold: f64,
    /// How long the menu button must be held to export, in nanoseconds.
    pub export_hold_ns: u64,
    /// Thumbstick x beyond ±this undoes (left) or redoes (right).
    pub stick_threshold: f64,
    /// The thumbstick re-arms once |x| falls to this.
    pub stick_rearm: f64,
    /// A grab commits a move only if the target moved at least this far (m) ...
    pub move_commit_min_m: f64,
    /// ... or turned at least this much (rad).
    pub move_commit_min_rad: f64,
    /// How long a refusal message stays at the controller, in nanoseconds.
    pub feedback_duration_ns: u64,
    /// A grip press this soon (ns) after the same hand's last grip press selects the parent of
    /// the hull that press selected (gripping a parent through a visible child).
    #[serde(default = "default_reselect_window_ns")]
    pub reselect_window_ns: u64,
}

fn default_reselect_window_ns() -> u64 {
    500_000_000
}

impl Default for GrammarSettings {
    fn default() -> Self {
        Self {
            press_threshold: 0.7,
            release_threshold: 0.3,
            export_hold_ns: 1_000_000_000,
            stick_threshold: 0.7,
            stick_rearm: 0.3,
            move_commit_min_m: 0.002,
            move_commit_min_rad: 0.5f64.to_radians(),
            feedback_duration_ns: 2_000_000_000,
            reselect_window_ns: default_reselect_window_ns(),
        }
    }
}

/// Which rule of the grammar produced a command (the numbering of docs/interaction.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rule {
    /// 1: one object in each hand → a new group.
    PairObjects,
    /// 2: both hands on one object → a single-object group.
    SameObject,
    /// 3: holding a grouped object, trigger an ungrouped one → add it to that group.
    AddToHeldGroup,
    /// 4: gripping a hull, trigger an ungrouped object → add it to the hull's group.
    AddToGrippedHull,
    /// 5: gripping a hull, trigger an object of another group → wrap both in a new parent.
    WrapGroups,
    /// 6: grip hull P, then hull C → C becomes a child of P.
    Nest,
    /// 7: a button while gripping → toggle the mode.
    ToggleMode,
    /// 7: the other button while gripping → delete the hull.
    DeleteHull,
    /// 8: grab and move an object or a hull, committed at release.
    Move,
    /// 9: the menu button held → export.
    Export,
    /// 10: thumbstick left → undo.
    Undo,
    /// 10: thumbstick right → redo.
    Redo,
}

/// A command and where it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IssuedCommand {
    /// The hand whose action completed the gesture (feedback is shown there).
    pub hand: Hand,
    /// The rule.
    pub rule: Rule,
    /// The command to submit.
    pub command: Command,
}

/// A short message for the renderer to show at a controller.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Feedback {
    /// Where to show it.
    pub hand: Hand,
    /// The message, in plain words.
    pub message: String,
    /// Show until this session time (ns).
    pub until_ns: u64,
}

/// What is being moved, for the renderer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PreviewTarget {
    /// An object (by name).
    Object {
        /// Its name.
        name: String,
    },
    /// A group and everything in it.
    Group {
        /// Its id.
        group: GroupId,
    },
}

/// Where a grabbed thing is drawn this frame (not yet committed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preview {
    /// The hand holding it.
    pub hand: Hand,
    /// What.
    pub target: PreviewTarget,
    /// Its pose this frame (an object's pose, or a group's frame).
    pub pose: Pose,
}

/// What a hand is holding, for the renderer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum HeldView {
    /// Nothing.
    #[default]
    Nothing,
    /// An object, by trigger.
    Object {
        /// Its name.
        name: String,
    },
    /// A hull, by grip.
    Hull {
        /// The group.
        group: GroupId,
    },
}

/// What one hand's rays are over this frame (for highlighting), while it holds nothing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Hover {
    /// The object the trigger would select.
    pub object: Option<String>,
    /// The hull the grip would select.
    pub hull: Option<GroupId>,
}

/// Everything a frame yields.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameOutput {
    /// The frame's time.
    pub time_ns: u64,
    /// Commands to submit, in order.
    pub commands: Vec<IssuedCommand>,
    /// Hulls to draw, ascending.
    pub visible_hulls: Vec<GroupId>,
    /// Ungrouped objects inside a hull (mark them as not grouped).
    pub flagged_objects: Vec<FlaggedObject>,
    /// Messages to show at the controllers.
    pub feedback: Vec<Feedback>,
    /// Grabbed things being moved.
    pub previews: Vec<Preview>,
    /// What each hand holds, left then right.
    pub held: [HeldView; 2],
    /// What each hand's rays are over, left then right.
    pub hover: [Hover; 2],
    /// Whether every hull is shown (toggled by a thumbstick click), not only the outermost
    /// and those a controller opened.
    pub show_all_hulls: bool,
    /// The group hulls this frame selected with and draws (not serialized: the journal has
    /// the frames, and the hulls follow from them and the states).
    #[serde(skip)]
    pub hulls: FrameHulls,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Grab {
    grip0: Pose,
    target0: Pose,
    last: Pose,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Hold {
    None,
    /// Trigger held on an object.
    Object {
        object: u32,
        grab: Grab,
        paired: bool,
    },
    /// Grip held on a hull.
    Hull {
        group: GroupId,
        grab: Grab,
        paired: bool,
    },
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Analog {
    down: bool,
}

impl Analog {
    /// Returns (pressed now, released now). Values and thresholds are compared at the `f32`
    /// precision OpenXR reports analog inputs in, so a trigger at 0.7 presses.
    fn update(&mut self, value: f64, s: &GrammarSettings) -> (bool, bool) {
        let v = value as f32;
        if !self.down && v >= s.press_threshold as f32 {
            self.down = true;
            (true, false)
        } else if self.down && v <= s.release_threshold as f32 {
            self.down = false;
            (false, true)
        } else {
            (false, false)
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct HandState {
    trigger: Analog,
    squeeze: Analog,
    prev_buttons: tandem_journal::frame::Buttons,
    stick_armed: bool,
    menu_since_ns: Option<u64>,
    menu_fired: bool,
    hold: Hold,
    /// The hull this hand's last grip press selected, and when (ns).
    last_grip: Option<(GroupId, u64)>,
}

impl Default for HandState {
    fn default() -> Self {
        Self {
            trigger: Analog::default(),
            squeeze: Analog::default(),
            prev_buttons: tandem_journal::frame::Buttons::default(),
            stick_armed: true,
            menu_since_ns: None,
            menu_fired: false,
            hold: Hold::None,
            last_grip: None,
        }
    }
}

/// The grammar's state between frames.
#[derive(Clone, Debug)]
pub struct Grammar {
    settings: GrammarSettings,
    geometry: SceneGeometry,
    hulls: XrHulls,
    show_all_hulls: bool,
    hands: [HandState; 2],
    feedback: Vec<Feedback>,
    last_time_ns: u64,
}

fn ray_of(h: &HandFrame) -> Option<Ray> {
    if !h.tracking.aim {
        return None;
    }
    let direction = h.ray_direction();
    let origin = h.ray_origin();
    (origin.is_finite() && direction.is_finite() && direction != glam::DVec3::ZERO).then_some(Ray { origin, direction })
}

fn grip_of(h: &HandFrame) -> Option<Pose> {
    (h.tracking.grip && h.grip.is_valid()).then_some(h.grip)
}

impl Grammar {
    /// A grammar for a scene's geometry.
    pub fn new(geometry: SceneGeometry, settings: GrammarSettings) -> Grammar {
        let hulls = XrHulls::new(&geometry);
        Grammar {
            settings,
            geometry,
            hulls,
            show_all_hulls: false,
            hands: [HandState::default(); 2],
            feedback: Vec::new(),
            last_time_ns: 0,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &GrammarSettings {
        &self.settings
    }

    /// The scene geometry.
    pub fn geometry(&self) -> &SceneGeometry {
        &self.geometry
    }

    /// The group hulls as of the last step (or [`Grammar::sync_hulls`]).
    pub fn hulls(&self) -> &XrHulls {
        &self.hulls
    }

    /// Records the outcome of a submitted command: a refusal becomes feedback at its hand.
    pub fn report(&mut self, issued: &IssuedCommand, result: Result<(), &Rejection>) {
        if let Err(r) = result {
            self.push_feedback(issued.hand, r.to_string());
        }
    }

    fn push_feedback(&mut self, hand: Hand, message: String) {
        let until_ns = self.last_time_ns.saturating_add(self.settings.feedback_duration_ns);
        self.feedback.push(Feedback { hand, message, until_ns });
    }

    /// Brings the group hulls up to date with `state`. Drivers call it when a new state
    /// arrives (after a frame's commands were applied), so that computing hulls stays off the
    /// next frame's path; [`Grammar::step`] only checks that they are current (and computes
    /// them itself for a driver that did not call this).
    pub fn sync_hulls(&mut self, state: &State) {
        self.hulls.update(state);
    }

    /// [`Grammar::sync_hulls`], and the frame's output then names the hulls to draw with the
    /// state after its commands (those of that state; the preview if nothing was committed).
    pub fn sync_output_hulls(&mut self, state: &State, out: &mut FrameOutput) {
        self.hulls.update(state);
        out.hulls = self.hulls.current().clone();
    }

    /// Interprets one frame against the hierarchy state.
    pub fn step(&mut self, frame: &ControllerFrame, state: &State) -> FrameOutput {
        self.last_time_ns = frame.time_ns;
        self.hulls.update(state);
        let mut out = FrameOutput { time_ns: frame.time_ns, ..FrameOutput::default() };

        // holds on things that no longer exist end quietly (undo, delete)
        for hs in &mut self.hands {
            if let Hold::Hull { group, .. } = hs.hold {
                if state.group(group).is_none() {
                    hs.hold = Hold::None;
                }
            }
        }

        let positions: Vec<glam::DVec3> =
            Hand::BOTH.iter().filter_map(|&h| grip_of(frame.hand(h))).map(|p| p.translation).collect();
        // a thumbstick click (either hand) toggles show-all before this frame's selection
        for h in Hand::BOTH {
            let click = frame.hand(h).buttons.thumbstick_click;
            if click && !self.hands[h.index()].prev_buttons.thumbstick_click {
                self.show_all_hulls = !self.show_all_hulls;
            }
        }
        let visible = visible_hulls(self.hulls.current(), state, &positions, self.show_all_hulls);

        // analog edges for both hands first, then releases, then presses (left before right)
        let mut edges = [(false, false, false, false); 2];
        for h in Hand::BOTH {
            let hf = frame.hand(h);
            let hs = &mut self.hands[h.index()];
            let (tp, tr) = hs.trigger.update(hf.trigger, &self.settings);
            let (sp, sr) = hs.squeeze.update(hf.squeeze, &self.settings);
            edges[h.index()] = (tp, tr, sp, sr);
        }
        for h in Hand::BOTH {
            let (_, tr, _, sr) = edges[h.index()];
            let hold = self.hands[h.index()].hold;
            let ends = match hold {
                Hold::Object { .. } => tr,
                Hold::Hull { .. } => sr,
                Hold::None => false,
            };
            if ends {
                self.release(h, frame, state, &mut out);
            }
        }
        for h in Hand::BOTH {
            let (tp, _, sp, _) = edges[h.index()];
            if tp {
                self.trigger_pressed(h, frame, state, &mut out);
            }
            if sp {
                self.grip_pressed(h, frame, state, &visible, &mut out);
            }
        }

        self.buttons(frame, &mut out);
        self.preview_unpaired_grabs(frame, state, &mut out);

        // outputs for the renderer
        let mut shown = visible;
        for (i, hs) in self.hands.iter().enumerate() {
            out.held[i] = match hs.hold {
                Hold::None => HeldView::Nothing,
                Hold::Object { object, .. } => HeldView::Object { name: state.objects()[object as usize].name.clone() },
                Hold::Hull { group, .. } => {
                    if let Err(pos) = shown.binary_search(&group) {
                        shown.insert(pos, group);
                    }
                    HeldView::Hull { group }
                }
            };
        }
        for h in Hand::BOTH {
            if self.hands[h.index()].hold != Hold::None {
                continue;
            }
            if let Some(ray) = ray_of(frame.hand(h)) {
                out.hover[h.index()] = Hover {
                    object: self.geometry.pick_object(state, &ray).map(|(i, _)| state.objects()[i].name.clone()),
                    hull: pick_hull(self.hulls.current(), &shown, state, &ray).map(|(g, _)| g),
                };
            }
        }
        out.visible_hulls = shown;
        out.flagged_objects = flag_ungrouped_inside(self.hulls.current(), state);
        out.show_all_hulls = self.show_all_hulls;
        out.hulls = self.hulls.current().clone();
        let now = frame.time_ns;
        self.feedback.retain(|f| f.until_ns > now);
        out.feedback = self.feedback.clone();
        out
    }

    /// The buttons while gripping (rule 7), menu (rule 9), thumbstick (rule 10).
    fn buttons(&mut self, frame: &ControllerFrame, out: &mut FrameOutput) {
        for h in Hand::BOTH {
            let hf = frame.hand(h);
            let i = h.index();
            let prev = self.hands[i].prev_buttons;
            let b = hf.buttons;
            if let Hold::Hull { group, ref mut paired, .. } = self.hands[i].hold {
                if b.primary && !prev.primary {
                    out.commands.push(IssuedCommand {
                        hand: h,
                        rule: Rule::ToggleMode,
                        command: Command::ToggleMode { group },
                    });
                }
                if b.secondary && !prev.secondary {
                    *paired = true;
                    out.commands.push(IssuedCommand {
                        hand: h,
                        rule: Rule::DeleteHull,
                        command: Command::DeleteGroup { group },
                    });
                }
            }
            let hs = &mut self.hands[i];
            hs.prev_buttons = b;
            if b.menu {
                let since = *hs.menu_since_ns.get_or_insert(frame.time_ns);
                if !hs.menu_fired && frame.time_ns.saturating_sub(since) >= self.settings.export_hold_ns {
                    hs.menu_fired = true;
                    out.commands.push(IssuedCommand { hand: h, rule: Rule::Export, command: Command::Export });
                }
            } else {
                hs.menu_since_ns = None;
                hs.menu_fired = false;
            }
            let x = hf.thumbstick[0];
            if hs.stick_armed {
                if x <= -self.settings.stick_threshold {
                    hs.stick_armed = false;
                    out.commands.push(IssuedCommand { hand: h, rule: Rule::Undo, command: Command::Undo });
                } else if x >= self.settings.stick_threshold {
                    hs.stick_armed = false;
                    out.commands.push(IssuedCommand { hand: h, rule: Rule::Redo, command: Command::Redo });
                }
            } else if x.abs() <= self.settings.stick_rearm {
                hs.stick_armed = true;
            }
        }
    }

    /// Previews of unpaired grabs (rule 8: one hand, nothing else held); the hulls follow
    /// what is moved.
    fn preview_unpaired_grabs(&mut self, frame: &ControllerFrame, state: &State, out: &mut FrameOutput) {
        let both_busy = self.hands.iter().all(|hs| hs.hold != Hold::None);
        for h in Hand::BOTH {
            let i = h.index();
            let grip = grip_of(frame.hand(h));
            match &mut self.hands[i].hold {
                Hold::Object { object, grab, paired: false } if !both_busy && !state.is_exported() => {
                    if let Some(g) = grip {
                        grab.last = follow(grab, &g);
                    }
                    let name = state.objects()[*object as usize].name.clone();
                    out.previews.push(Preview { hand: h, target: PreviewTarget::Object { name }, pose: grab.last });
                }
                Hold::Hull { group, grab, paired: false } if !both_busy && !state.is_exported() => {
                    if let Some(g) = grip {
                        grab.last = follow(grab, &g);
                    }
                    out.previews.push(Preview {
                        hand: h,
                        target: PreviewTarget::Group { group: *group },
                        pose: grab.last,
                    });
                }
                _ => {}
            }
        }
        // the hulls follow what is moved (the state as the release would commit it)
        let moved = out.previews.iter().find_map(|p| match &p.target {
            PreviewTarget::Group { group } => Some(Command::SetGroupPose { group: *group, pose: p.pose }),
            PreviewTarget::Object { name } => state
                .object(name)
                .is_some_and(|o| o.group.is_some())
                .then(|| Command::SetObjectPose { object: name.clone(), pose: p.pose }),
        });
        match moved {
            Some(command) => self.hulls.set_preview(state, &command),
            None => self.hulls.clear_preview(),
        }
    }

    fn release(&mut self, h: Hand, frame: &ControllerFrame, state: &State, out: &mut FrameOutput) {
        let i = h.index();
        let hold = std::mem::replace(&mut self.hands[i].hold, Hold::None);
        let other_busy = self.hands[h.other().index()].hold != Hold::None;
        let grip = grip_of(frame.hand(h));
        let moved = |grab: &Grab, s: &GrammarSettings| -> Option<Pose> {
            let end = grip.map(|g| follow(grab, &g)).unwrap_or(grab.last);
            let dt = (end.translation - grab.target0.translation).length();
            let da = grab.target0.rotation.angle_between(end.rotation);
            (dt >= s.move_commit_min_m || da >= s.move_commit_min_rad).then_some(end)
        };
        match hold {
            Hold::Object { object, grab, paired: false } if !other_busy => {
                if let Some(pose) = moved(&grab, &self.settings) {
                    let object = state.objects()[object as usize].name.clone();
                    out.commands.push(IssuedCommand {
                        hand: h,
                        rule: Rule::Move,
                        command: Command::SetObjectPose { object, pose },
                    });
                }
            }
            Hold::Hull { group, grab, paired: false } if !other_busy => {
                if let Some(pose) = moved(&grab, &self.settings) {
                    out.commands.push(IssuedCommand {
                        hand: h,
                        rule: Rule::Move,
                        command: Command::SetGroupPose { group, pose },
                    });
                }
            }
            _ => {}
        }
    }

    fn pair_other(&mut self, h: Hand) {
        match &mut self.hands[h.other().index()].hold {
            Hold::Object { paired, .. } | Hold::Hull { paired, .. } => *paired = true,
            Hold::None => {}
        }
    }

    fn trigger_pressed(&mut self, h: Hand, frame: &ControllerFrame, state: &State, out: &mut FrameOutput) {
        let i = h.index();
        if self.hands[i].hold != Hold::None {
            return; // this hand already holds something
        }
        let Some(ray) = ray_of(frame.hand(h)) else { return };
        let Some((x, _)) = self.geometry.pick_object(state, &ray) else { return };
        let xo = &state.objects()[x];
        let x_name = xo.name.clone();
        let other = self.hands[h.other().index()].hold;
        let issued = match other {
            Hold::Object { object: y, .. } => {
                let yo = &state.objects()[y as usize];
                Some(if y as usize == x {
                    (Rule::SameObject, Command::CreateGroup { objects: vec![x_name.clone()] })
                } else if let (Some(g), None) = (yo.group, xo.group) {
                    (Rule::AddToHeldGroup, Command::AddObject { group: g, object: x_name.clone() })
                } else {
                    (Rule::PairObjects, Command::CreateGroup { objects: vec![yo.name.clone(), x_name.clone()] })
                })
            }
            Hold::Hull { group, .. } => Some(match xo.group {
                None => (Rule::AddToGrippedHull, Command::AddObject { group, object: x_name.clone() }),
                Some(g) => (Rule::WrapGroups, Command::Wrap { first: group, second: g }),
            }),
            Hold::None => None,
        };
        let grab = new_grab(frame.hand(h), xo.pose);
        let paired = issued.is_some();
        if let Some((rule, command)) = issued {
            self.pair_other(h);
            out.commands.push(IssuedCommand { hand: h, rule, command });
        }
        self.hands[i].hold = Hold::Object { object: x as u32, grab, paired };
    }

    fn grip_pressed(
        &mut self,
        h: Hand,
        frame: &ControllerFrame,
        state: &State,
        visible: &[GroupId],
        out: &mut FrameOutput,
    ) {
        let i = h.index();
        if self.hands[i].hold != Hold::None {
            return;
        }
        let Some(ray) = ray_of(frame.hand(h)) else { return };
        let Some((picked, _)) = pick_hull(self.hulls.current(), visible, state, &ray) else { return };
        // a second press soon after the last one selects the parent of what that one selected
        let now = frame.time_ns;
        let hull = match self.hands[i].last_grip {
            Some((prev, at))
                if now.saturating_sub(at) <= self.settings.reselect_window_ns
                    && state.group(prev).is_some()
                    && state.is_ancestor_or_self(prev, picked) =>
            {
                state.group(prev).and_then(|g| g.parent).unwrap_or(picked)
            }
            _ => picked,
        };
        self.hands[i].last_grip = Some((hull, now));
        let Some(g) = state.group(hull) else { return };
        let other = self.hands[h.other().index()].hold;
        let issued = match other {
            Hold::Hull { group: p, .. } => Some((Rule::Nest, Command::Nest { parent: p, child: hull })),
            Hold::Object { object: y, .. } => {
                let yo = &state.objects()[y as usize];
                Some(match yo.group {
                    None => (Rule::AddToGrippedHull, Command::AddObject { group: hull, object: yo.name.clone() }),
                    Some(gy) => (Rule::WrapGroups, Command::Wrap { first: hull, second: gy }),
                })
            }
            Hold::None => None,
        };
        let grab = new_grab(frame.hand(h), g.pose);
        let paired = issued.is_some();
        if let Some((rule, command)) = issued {
            self.pair_other(h);
            out.commands.push(IssuedCommand { hand: h, rule, command });
        }
        self.hands[i].hold = Hold::Hull { group: hull, grab, paired };
    }
}

fn new_grab(hf: &HandFrame, target: Pose) -> Grab {
    let grip0 = grip_of(hf).unwrap_or(hf.grip);
    Grab { grip0, target0: target, last: target }
}

/// The target's pose when the grip moves rigidly from `grab.grip0` to `grip`.
fn follow(grab: &Grab, grip: &Pose) -> Pose {
    let p = grip.mul_pose(&grab.grip0.inverse()).mul_pose(&grab.target0);
    if p.is_valid() {
        p
    } else {
        grab.last
    }
}
