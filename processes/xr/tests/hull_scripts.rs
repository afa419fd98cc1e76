//! The hull scripts of tests/scripts/: the visibility toggle, gripping a parent through a
//! visible child, grab-move previews, nesting five levels deep. Each runs into a journal whose
//! frames replay to its events (so replay reproduces the toggle and the selections).
#![allow(clippy::unwrap_used)]

mod common;

use common::repo_root;
use tandem_journal::{Command, GroupId, Journal, Mode, State};
use tandem_xr::grammar::{FrameOutput, Rule};
use tandem_xr::replay::check_frames;
use tandem_xr::script::Script;
use tandem_xr::FrameRecord;

struct Played {
    frames: Vec<(FrameRecord, FrameOutput, State)>,
    journal: Journal,
    _dir: tempfile::TempDir,
}

fn play(name: &str) -> Played {
    let script = Script::try_load(&repo_root().join(format!("tests/scripts/{name}.script"))).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.mcap");
    let mut frames = Vec::new();
    let report = tandem_xr::session::run_script_with(&script, &path, Default::default(), |rec, out, state| {
        frames.push((rec.clone(), out.clone(), state.clone()));
    })
    .unwrap();
    assert!(report.refusals.is_empty(), "{name}: {:?}", report.refusals);
    let journal = Journal::open(&path).unwrap();
    let replayed = check_frames(&journal).unwrap();
    assert_eq!(replayed.events, journal.len(), "{name}: the frames replay to the events");
    Played { frames, journal, _dir: dir }
}

fn at(p: &Played, t_s: f64) -> &(FrameRecord, FrameOutput, State) {
    let t = (t_s * 1e9).round() as u64;
    p.frames.iter().find(|f| f.0.frame.time_ns >= t).unwrap()
}

fn commands(p: &Played) -> Vec<(Rule, Command)> {
    p.frames.iter().flat_map(|f| f.1.commands.iter().map(|c| (c.rule, c.command.clone()))).collect()
}

#[test]
fn a_thumbstick_click_shows_every_hull_until_the_next_click() {
    let p = play("hull-visibility");
    let g2 = GroupId(2);
    // nested and hidden (no hand inside hull 1), shown after the click, hidden after the next
    let before = &at(&p, 3.6).1;
    assert!(!before.show_all_hulls && !before.visible_hulls.contains(&g2), "{:?}", before.visible_hulls);
    let during = &at(&p, 4.1).1;
    assert!(during.show_all_hulls && during.visible_hulls.contains(&g2), "{:?}", during.visible_hulls);
    let after = &at(&p, 5.6).1;
    assert!(!after.show_all_hulls && !after.visible_hulls.contains(&g2), "{:?}", after.visible_hulls);
    // the hidden hull was gripped while shown: A made group 2 absolute
    assert!(commands(&p).contains(&(Rule::ToggleMode, Command::ToggleMode { group: g2 })));
    let last = &p.frames.last().unwrap().2;
    assert_eq!(last.group(g2).unwrap().mode, Mode::Absolute);
    assert_eq!(last.group(g2).unwrap().parent, Some(GroupId(1)));
    // the toggle is a recorded frame input: the journal's frames carry the clicks
    let clicks = p.frames.iter().filter(|f| f.0.frame.left.buttons.thumbstick_click || f.0.frame.right.buttons.thumbstick_click).count();
    assert!(clicks >= 2, "{clicks}");
}

#[test]
fn a_second_grip_press_at_once_selects_the_parent_of_the_visible_child() {
    let p = play("grip-parent");
    let toggles: Vec<GroupId> = commands(&p)
        .into_iter()
        .filter_map(|(r, c)| match (r, c) {
            (Rule::ToggleMode, Command::ToggleMode { group }) => Some(group),
            _ => None,
        })
        .collect();
    // the first press (hull 2 visible on the ray) selects the child; the quick second press
    // the parent
    assert_eq!(toggles, vec![GroupId(2), GroupId(1)]);
    // at the second press the ray's hover (what one press selects) is still the child
    let o = &at(&p, 5.35).1;
    assert!(o.visible_hulls.contains(&GroupId(2)), "{:?}", o.visible_hulls);
    let last = &p.frames.last().unwrap().2;
    assert_eq!(last.group(GroupId(1)).unwrap().mode, Mode::Absolute);
    assert_eq!(last.group(GroupId(2)).unwrap().mode, Mode::Absolute);
}

#[test]
fn grab_move_previews_follow_the_hand_and_end_as_the_committed_hulls() {
    let p = play("grab-preview");
    let release = p
        .frames
        .iter()
        .position(|f| f.1.commands.iter().any(|c| matches!(c.command, Command::SetGroupPose { group: GroupId(2), .. })))
        .expect("the release commits a move");
    // the drag: the frames before the release, against the state the release changes
    let seq = p.frames[release].0.state_seq;
    let dragging: Vec<&(FrameRecord, FrameOutput, State)> =
        p.frames[..release].iter().filter(|f| f.0.state_seq == seq && f.1.hulls.preview.is_some()).collect();
    assert!(dragging.len() > 90, "a preview on every frame of the drag: {}", dragging.len());
    // the drawn hulls change while the hand moves: group 2's and its parent's
    let distinct = |g: u32| {
        let mut v: Vec<_> = dragging.iter().map(|f| f.1.hulls.drawn().hulls[&g].hull.vertices.clone()).collect();
        v.dedup();
        v.len()
    };
    assert!(distinct(2) > 60 && distinct(1) > 60, "group 2: {}, group 1: {}", distinct(2), distinct(1));
    // the state's hulls (selection) do not move before the release
    let first = dragging[0].1.hulls.selection_digest();
    assert!(dragging.iter().all(|f| f.1.hulls.selection_digest() == first));
    // the frame before the release draws exactly the hulls of the committed state after it
    let before = &p.frames[release - 1].1.hulls;
    let after = &p.frames[release].1.hulls;
    assert!(before.preview.is_some());
    assert_eq!(after.state_seq, p.journal.len());
    assert_eq!(before.drawn_digest(), after.selection_digest());
    // and they are the hulls of that state, computed afresh
    let state = p.journal.state_at(p.journal.len()).unwrap();
    let padding = tandem_hull::padding_from_metadata(&p.journal.meta, &p.journal.scene).unwrap();
    let mut fresh = tandem_hull::process::StateHulls::try_new(&p.journal.scene, padding).unwrap();
    assert_eq!(tandem_hull::HullDigest::of_set(&fresh.try_hull_set(&state).unwrap()), before.drawn_digest());
}

#[test]
fn five_levels_nest_and_each_hull_contains_its_child() {
    let p = play("nest-five");
    let s = &p.frames.last().unwrap().2;
    let chain: Vec<GroupId> = (1..=5).map(GroupId).collect();
    for w in chain.windows(2) {
        assert_eq!(s.group(w[0]).unwrap().parent, Some(w[1]), "{:?}", s.group(w[0]));
    }
    assert_eq!(s.depth(GroupId(1)), 4, "five levels: depth 0 to 4");
    let hulls = &p.frames.last().unwrap().1.hulls;
    assert_eq!(hulls.state_seq, s.seq);
    let pad = tandem_hull::padding_from_metadata(&p.journal.meta, &p.journal.scene).unwrap();
    for w in chain.windows(2) {
        let (child, parent) = (hulls.get(w[0]).unwrap(), hulls.get(w[1]).unwrap());
        for v in &child.vertices {
            assert!(parent.planes.iter().all(|pl| pl.distance_m(*v) <= -pad.level_step_m + 1e-10), "{} leaves {}", w[0], w[1]);
        }
    }
    // after the last click only the outermost hull shows
    assert_eq!(p.frames.last().unwrap().1.visible_hulls, vec![GroupId(5)]);
}
