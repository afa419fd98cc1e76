//! The measures of one session, from its journal: the edit events, the raw controller frames,
//! and the commands the frames issue when they are replayed through the grammar (a refused
//! command is not an event; replay is how refusals are found). docs/stats.md defines each.

use std::collections::BTreeMap;

use serde::Serialize;
use tandem_journal::journal::StudyLabels;
use tandem_journal::{Edit, GroupId, Journal, Mode, Rejection, State};
use tandem_xr::replay::replay_frames;
use tandem_xr::{ControllerFrame, FrameRecord, Hand, HandFrame, Rule};

use crate::StatsError;

/// Edit kinds, in the order of the journal's schema.
pub const EDIT_KINDS: [&str; 11] = [
    "create_group",
    "add_object",
    "nest",
    "wrap",
    "delete_group",
    "set_mode",
    "set_object_pose",
    "set_group_pose",
    "export",
    "undo",
    "redo",
];

/// Refusal reasons (one per [`Rejection`] variant), in the reducer's order.
pub const REFUSAL_REASONS: [&str; 15] = [
    "unknown_object",
    "unknown_group",
    "already_grouped",
    "bad_object_count",
    "wrong_new_id",
    "cycle",
    "same_group",
    "already_child",
    "would_empty",
    "same_mode",
    "bad_pose",
    "exported",
    "nothing_to_export",
    "nothing_to_undo",
    "nothing_to_redo",
];

/// A control counts as engaged from this value on (trigger, squeeze, thumbstick deflection).
pub const ENGAGED_AT: f64 = 0.5;

/// Settings of the measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatsSettings {
    /// A pause between consecutive edits this long or longer is an idle gap (seconds).
    pub idle_gap_s: f64,
}

impl Default for StatsSettings {
    fn default() -> Self {
        Self { idle_gap_s: 2.0 }
    }
}

/// The key of an edit's kind (as in the journal's JSON).
pub fn edit_kind(edit: &Edit) -> &'static str {
    match edit {
        Edit::CreateGroup { .. } => "create_group",
        Edit::AddObject { .. } => "add_object",
        Edit::Nest { .. } => "nest",
        Edit::Wrap { .. } => "wrap",
        Edit::DeleteGroup { .. } => "delete_group",
        Edit::SetMode { .. } => "set_mode",
        Edit::SetObjectPose { .. } => "set_object_pose",
        Edit::SetGroupPose { .. } => "set_group_pose",
        Edit::Export => "export",
        Edit::Undo => "undo",
        Edit::Redo => "redo",
    }
}

/// The key of a refusal's reason.
pub fn refusal_reason(r: &Rejection) -> &'static str {
    match r {
        Rejection::UnknownObject(_) => "unknown_object",
        Rejection::UnknownGroup(_) => "unknown_group",
        Rejection::AlreadyGrouped { .. } => "already_grouped",
        Rejection::BadObjectCount(_) => "bad_object_count",
        Rejection::WrongNewId { .. } => "wrong_new_id",
        Rejection::Cycle { .. } => "cycle",
        Rejection::SameGroup(_) => "same_group",
        Rejection::AlreadyChild { .. } => "already_child",
        Rejection::WouldEmpty { .. } => "would_empty",
        Rejection::SameMode { .. } => "same_mode",
        Rejection::BadPose { .. } => "bad_pose",
        Rejection::Exported => "exported",
        Rejection::NothingToExport => "nothing_to_export",
        Rejection::NothingToUndo => "nothing_to_undo",
        Rejection::NothingToRedo => "nothing_to_redo",
    }
}

/// Whether a rule of the grammar takes both hands (rules 1–6: pairing, both hands on one
/// object, adding while holding or gripping, wrapping, nesting).
pub fn is_bimanual(rule: Rule) -> bool {
    matches!(
        rule,
        Rule::PairObjects
            | Rule::SameObject
            | Rule::AddToHeldGroup
            | Rule::AddToGrippedHull
            | Rule::WrapGroups
            | Rule::Nest
    )
}

/// One refused command.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Refusal {
    /// Session time (s).
    pub time_s: f64,
    /// The hand that completed the gesture.
    pub hand: &'static str,
    /// The grammar's rule, e.g. `PairObjects`.
    pub rule: String,
    /// The reason's key ([`REFUSAL_REASONS`]).
    pub reason: &'static str,
    /// The reason in plain words.
    pub message: String,
}

/// One group's edit time.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GroupTiming {
    /// The group's id.
    pub group: u32,
    /// When it got its first member (was created), session time (s).
    pub created_s: f64,
    /// The last edit that changed it, its members or their poses (s).
    pub last_edit_s: f64,
    /// `last_edit_s - created_s`.
    pub span_s: f64,
    /// Events that changed it (its creation included).
    pub edits: u64,
    /// Whether it exists at the end of the session.
    pub at_end: bool,
}

/// Relative and absolute.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ModeStats {
    /// Groups created relative (create_group and wrap events).
    pub created_relative: u64,
    /// Groups created absolute.
    pub created_absolute: u64,
    /// set_mode events to absolute.
    pub toggles_to_absolute: u64,
    /// set_mode events to relative.
    pub toggles_to_relative: u64,
    /// Relative groups at the end (after undo: what was chosen).
    pub final_relative: u64,
    /// Absolute groups at the end.
    pub final_absolute: u64,
}

/// Hands, from the raw frames and the issued commands.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HandStats {
    /// Commands issued (accepted or refused) whose gesture the left hand completed.
    pub commands_left: u64,
    /// ... the right hand.
    pub commands_right: u64,
    /// Commands of a two-handed rule (1–6).
    pub commands_bimanual: u64,
    /// Commands of a one-handed rule (7–10).
    pub commands_one_hand: u64,
    /// Time with only the left hand's controls engaged (s).
    pub left_only_s: f64,
    /// Time with only the right hand's controls engaged (s).
    pub right_only_s: f64,
    /// Time with both hands' controls engaged (s).
    pub both_s: f64,
    /// Path length of the left grip (m), over frames where it is tracked.
    pub travel_left_m: f64,
    /// Path length of the right grip (m).
    pub travel_right_m: f64,
    /// Path length of the head (m).
    pub travel_head_m: f64,
}

/// Pauses between edits.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct IdleStats {
    /// The threshold (s).
    pub threshold_s: f64,
    /// Pauses at least the threshold long (from the session start to the first edit, and
    /// between consecutive edits).
    pub gaps: u64,
    /// Their total (s).
    pub total_s: f64,
    /// The longest pause (s), whatever its length.
    pub longest_s: f64,
    /// The median pause (s).
    pub median_s: f64,
}

/// One edit on the timeline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimelineEdit {
    /// Session time (s).
    pub time_s: f64,
    /// Its kind.
    pub kind: &'static str,
}

/// The measures of one session.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SessionStats {
    /// The journal file as given.
    pub journal: String,
    /// The session's name (the script's, or the live session's).
    pub session: String,
    /// The scene.
    pub scene: String,
    /// Study labels.
    pub study: StudyLabels,
    /// Raw frames.
    pub frames: u64,
    /// Edit events.
    pub events: u64,
    /// From the first to the last frame (or event, without frames), s.
    pub duration_s: f64,
    /// Time of the first edit (s), if any.
    pub first_edit_s: Option<f64>,
    /// Time of the export (s), if exported.
    pub time_to_export_s: Option<f64>,
    /// Events by kind (every kind listed).
    pub edits_by_kind: BTreeMap<&'static str, u64>,
    /// Undo events.
    pub undo: u64,
    /// Redo events.
    pub redo: u64,
    /// Refused commands (`None` without frames: they cannot be found).
    pub refusals: Option<u64>,
    /// Refusals by reason (every reason listed), `None` without frames.
    pub refusals_by_reason: Option<BTreeMap<&'static str, u64>>,
    /// Each refusal.
    pub refusal_list: Vec<Refusal>,
    /// Relative and absolute.
    pub modes: ModeStats,
    /// Groups ever made.
    pub groups_created: u64,
    /// Each group's edit time.
    pub groups: Vec<GroupTiming>,
    /// Mean of the groups' `span_s` (s).
    pub mean_group_span_s: Option<f64>,
    /// The most nesting levels any state of the session had (1: groups without children).
    pub nesting_levels: u64,
    /// Hands (`None` without frames).
    pub hands: Option<HandStats>,
    /// Pauses between edits.
    pub idle: IdleStats,
    /// Every edit, for the timeline plot.
    #[serde(skip)]
    pub timeline: Vec<TimelineEdit>,
    /// Engaged intervals (start, end, s) of the left and right hand, for the timeline plot.
    #[serde(skip)]
    pub engaged: [Vec<(f64, f64)>; 2],
}

fn secs(ns: u64, t0: u64) -> f64 {
    ns.saturating_sub(t0) as f64 * 1e-9
}

/// Whether any control of a hand is engaged.
pub fn engaged(h: &HandFrame) -> bool {
    let b = h.buttons;
    h.trigger >= ENGAGED_AT
        || h.squeeze >= ENGAGED_AT
        || b.primary
        || b.secondary
        || b.menu
        || b.thumbstick_click
        || h.thumbstick[0].hypot(h.thumbstick[1]) >= ENGAGED_AT
}

fn decode_frames(journal: &Journal) -> Result<Vec<ControllerFrame>, StatsError> {
    journal
        .frames()
        .iter()
        .enumerate()
        .map(|(i, m)| {
            serde_json::from_slice::<FrameRecord>(journal.message_bytes(m))
                .map(|r| r.frame)
                .map_err(|e| StatsError::Frame {
                    journal: journal.name().to_string(),
                    index: i,
                    reason: e.to_string(),
                })
        })
        .collect()
}

/// Computes the measures of a session.
pub fn session_stats(
    journal: &Journal,
    settings: &StatsSettings,
) -> Result<SessionStats, StatsError> {
    let frames = decode_frames(journal)?;
    let events = journal.events();
    let t0 = frames.first().map(|f| f.time_ns).unwrap_or(0);
    let end_ns = frames
        .last()
        .map(|f| f.time_ns)
        .or(events.last().map(|e| e.event.time_ns))
        .unwrap_or(t0);
    let mut edits_by_kind: BTreeMap<&'static str, u64> =
        EDIT_KINDS.iter().map(|k| (*k, 0)).collect();
    let mut modes = ModeStats::default();
    let mut timeline = Vec::new();
    let mut time_to_export_s = None;
    for le in events {
        let e = &le.event;
        let kind = edit_kind(&e.edit);
        *edits_by_kind.entry(kind).or_default() += 1;
        timeline.push(TimelineEdit {
            time_s: secs(e.time_ns, t0),
            kind,
        });
        match &e.edit {
            Edit::CreateGroup { mode, .. } | Edit::Wrap { mode, .. } => match mode {
                Mode::Relative => modes.created_relative += 1,
                Mode::Absolute => modes.created_absolute += 1,
            },
            Edit::SetMode {
                mode: Mode::Absolute,
                ..
            } => modes.toggles_to_absolute += 1,
            Edit::SetMode {
                mode: Mode::Relative,
                ..
            } => modes.toggles_to_relative += 1,
            Edit::Export => time_to_export_s = time_to_export_s.or(Some(secs(e.time_ns, t0))),
            _ => {}
        }
    }
    let (groups, nesting_levels, final_state) = group_timings(journal, t0)?;
    for g in final_state.groups() {
        match g.mode {
            Mode::Relative => modes.final_relative += 1,
            Mode::Absolute => modes.final_absolute += 1,
        }
    }
    let (refusals, refusal_list, commands) = if frames.is_empty() {
        (None, Vec::new(), None)
    } else {
        replayed(journal, t0)?
    };
    let hands = commands.map(|c| hand_stats(&frames, c));
    let refusal_count: Option<u64> = refusals.as_ref().map(|r| r.values().sum());
    let spans: Vec<f64> = groups.iter().map(|g| g.span_s).collect();
    Ok(SessionStats {
        journal: journal.name().to_string(),
        session: journal
            .meta
            .get(tandem_xr::session::META_SCRIPT)
            .cloned()
            .unwrap_or_else(|| journal.scene.name.clone()),
        scene: journal.scene.name.clone(),
        study: journal.study(),
        frames: frames.len() as u64,
        events: events.len() as u64,
        duration_s: secs(end_ns, t0),
        first_edit_s: events.first().map(|e| secs(e.event.time_ns, t0)),
        time_to_export_s,
        undo: edits_by_kind["undo"],
        redo: edits_by_kind["redo"],
        edits_by_kind,
        refusals: refusal_count,
        refusals_by_reason: refusals,
        refusal_list,
        modes,
        groups_created: groups.len() as u64,
        mean_group_span_s: (!spans.is_empty())
            .then(|| spans.iter().sum::<f64>() / spans.len() as f64),
        groups,
        nesting_levels,
        hands,
        idle: idle_stats(
            events.iter().map(|e| secs(e.event.time_ns, t0)),
            settings.idle_gap_s,
        ),
        timeline,
        engaged: engaged_intervals(&frames, t0),
    })
}

/// Groups an edit changed: those it adds, removes or alters, and the groups (before or after)
/// of objects whose state it changes.
fn touched(before: &State, after: &State) -> Vec<GroupId> {
    let mut out: Vec<GroupId> = Vec::new();
    for g in before.groups() {
        if after.group(g.id) != Some(g) {
            out.push(g.id);
        }
    }
    for g in after.groups() {
        if before.group(g.id).is_none() {
            out.push(g.id);
        }
    }
    for (a, b) in before.objects().iter().zip(after.objects()) {
        if a != b {
            out.extend(a.group);
            out.extend(b.group);
        }
    }
    out.sort();
    out.dedup();
    out
}

type Timings = (Vec<GroupTiming>, u64, State);

fn group_timings(journal: &Journal, t0: u64) -> Result<Timings, StatsError> {
    let mut state = journal.initial_state();
    let mut by_id: BTreeMap<GroupId, GroupTiming> = BTreeMap::new();
    let mut levels = 0u64;
    for le in journal.events() {
        let before = state.clone();
        state
            .try_apply(&le.event.edit)
            .map_err(|r| StatsError::Replay {
                journal: journal.name().to_string(),
                reason: format!(
                    "event {} is refused on replay: {r} (run `tandem journal verify`)",
                    le.event.seq
                ),
            })?;
        let t = secs(le.event.time_ns, t0);
        for id in touched(&before, &state) {
            let g = by_id.entry(id).or_insert(GroupTiming {
                group: id.0,
                created_s: t,
                last_edit_s: t,
                span_s: 0.0,
                edits: 0,
                at_end: false,
            });
            g.last_edit_s = t;
            g.span_s = t - g.created_s;
            g.edits += 1;
        }
        let deepest = state
            .groups()
            .map(|g| state.depth(g.id) as u64 + 1)
            .max()
            .unwrap_or(0);
        levels = levels.max(deepest);
    }
    for g in by_id.values_mut() {
        g.at_end = state.group(GroupId(g.group)).is_some();
    }
    Ok((by_id.into_values().collect(), levels, state))
}

/// Counts of issued commands: by hand (left, right), bimanual, one hand.
#[derive(Clone, Copy, Debug, Default)]
struct Commands {
    by_hand: [u64; 2],
    bimanual: u64,
    one_hand: u64,
}

type Replayed = (
    Option<BTreeMap<&'static str, u64>>,
    Vec<Refusal>,
    Option<Commands>,
);

fn replayed(journal: &Journal, t0: u64) -> Result<Replayed, StatsError> {
    let mut by_reason: BTreeMap<&'static str, u64> =
        REFUSAL_REASONS.iter().map(|k| (*k, 0)).collect();
    let mut list = Vec::new();
    let mut commands = Commands::default();
    replay_frames(journal, |c| {
        commands.by_hand[c.issued.hand.index()] += 1;
        if is_bimanual(c.issued.rule) {
            commands.bimanual += 1;
        } else {
            commands.one_hand += 1;
        }
        if let Err(r) = c.outcome {
            let reason = refusal_reason(r);
            *by_reason.entry(reason).or_default() += 1;
            list.push(Refusal {
                time_s: secs(c.frame.time_ns, t0),
                hand: c.issued.hand.as_str(),
                rule: format!("{:?}", c.issued.rule),
                reason,
                message: r.to_string(),
            });
        }
    })
    .map_err(|e| StatsError::Replay {
        journal: journal.name().to_string(),
        reason: e.to_string(),
    })?;
    Ok((Some(by_reason), list, Some(commands)))
}

fn hand_stats(frames: &[ControllerFrame], c: Commands) -> HandStats {
    let mut h = HandStats {
        commands_left: c.by_hand[0],
        commands_right: c.by_hand[1],
        commands_bimanual: c.bimanual,
        commands_one_hand: c.one_hand,
        ..HandStats::default()
    };
    for w in frames.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let dt = secs(b.time_ns, a.time_ns);
        match (engaged(&a.left), engaged(&a.right)) {
            (true, true) => h.both_s += dt,
            (true, false) => h.left_only_s += dt,
            (false, true) => h.right_only_s += dt,
            (false, false) => {}
        }
        for (hand, travel) in [
            (Hand::Left, &mut h.travel_left_m),
            (Hand::Right, &mut h.travel_right_m),
        ] {
            let (p, q) = (a.hand(hand), b.hand(hand));
            if p.tracking.grip && q.tracking.grip {
                *travel += p.grip.translation.distance(q.grip.translation);
            }
        }
        h.travel_head_m += a.head.translation.distance(b.head.translation);
    }
    h
}

fn engaged_intervals(frames: &[ControllerFrame], t0: u64) -> [Vec<(f64, f64)>; 2] {
    let mut out: [Vec<(f64, f64)>; 2] = [Vec::new(), Vec::new()];
    for hand in Hand::BOTH {
        let mut start: Option<f64> = None;
        for f in frames {
            let t = secs(f.time_ns, t0);
            match (engaged(f.hand(hand)), start) {
                (true, None) => start = Some(t),
                (false, Some(s)) => {
                    out[hand.index()].push((s, t));
                    start = None;
                }
                _ => {}
            }
        }
        if let (Some(s), Some(last)) = (start, frames.last()) {
            out[hand.index()].push((s, secs(last.time_ns, t0)));
        }
    }
    out
}

/// Median of values (mean of the middle two for an even count); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some((v[n / 2 - 1] + v[n / 2]) / 2.0),
    }
}

fn idle_stats(edit_times_s: impl Iterator<Item = f64>, threshold_s: f64) -> IdleStats {
    let mut prev = 0.0;
    let mut pauses = Vec::new();
    for t in edit_times_s {
        pauses.push(t - prev);
        prev = t;
    }
    let long: Vec<f64> = pauses
        .iter()
        .copied()
        .filter(|p| *p >= threshold_s)
        .collect();
    IdleStats {
        threshold_s,
        gaps: long.len() as u64,
        total_s: long.iter().sum(),
        longest_s: pauses.iter().copied().fold(0.0, f64::max),
        median_s: median(&pauses).unwrap_or(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_gaps_count_pauses_from_the_start_and_between_edits() {
        let s = idle_stats([1.0, 1.5, 4.0, 4.1].into_iter(), 2.0);
        assert_eq!(s.gaps, 1);
        assert!((s.total_s - 2.5).abs() < 1e-12);
        assert!((s.longest_s - 2.5).abs() < 1e-12);
        // pauses 1.0, 0.5, 2.5, 0.1 -> median (0.5 + 1.0) / 2
        assert!((s.median_s - 0.75).abs() < 1e-12);
        assert_eq!(idle_stats(std::iter::empty(), 2.0).gaps, 0);
    }

    #[test]
    fn every_refusal_reason_and_edit_kind_has_a_key() {
        assert_eq!(refusal_reason(&Rejection::Exported), "exported");
        assert!(REFUSAL_REASONS.contains(&refusal_reason(&Rejection::NothingToRedo)));
        assert_eq!(edit_kind(&Edit::Undo), "undo");
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[]), None);
    }
}
