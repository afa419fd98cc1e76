//! One test per rule of the grammar and per refusal, driven by frames (from inline scripts
//! and from hand-built frames), asserting the exact resulting hierarchy.
#![allow(clippy::unwrap_used)]

mod common;

use common::{play, strings, tree};
use glam::{DQuat, DVec3};
use tandem_journal::{Edit, Pose, State};
use tandem_xr::grammar::{Grammar, GrammarSettings, HeldView, PreviewTarget, Rule};
use tandem_xr::{ControllerFrame, SceneGeometry};

const GEAR: &str = "scene gear-train\nleft [0.32, -0.60, 0.20]\nright [0.50, -0.60, 0.20]\n";
const FIX: &str = "scene fixture\nleft [0.35, -0.60, 0.20]\nright [0.55, -0.60, 0.20]\n";
const PLATES: &str = "scene plates-and-screw\nleft [0.35, -0.10, 0.25]\nright [0.50, -0.10, 0.25]\n";

/// Two groups in the gear train: 1 {shaft_in, gear_a}, 2 {shaft_out, gear_b}.
const TWO_GROUPS: &str = "
0.5 left trigger shaft_in
0.7 right trigger gear_a
0.9 both release trigger
1.1 left trigger shaft_out
1.3 right trigger gear_b
1.5 both release trigger
";

#[test]
fn rule_1_one_object_in_each_hand_makes_a_group() {
    let o = play(&format!("{GEAR}0.5 left trigger shaft_in\n0.8 right trigger gear_a\n1.0 both release trigger\n"));
    assert_eq!(o.rules(), vec![Rule::PairObjects]);
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["shaft_in", "gear_a"]), vec![])]);
    assert!(o.refused.is_empty());
}

#[test]
fn rule_1_from_hand_built_frames() {
    // no script: aim both rays straight down onto the objects and squeeze the triggers
    let scene = tandem_journal::scene::load_bundled_scene("gear-train").unwrap();
    let geometry = SceneGeometry::try_new(&scene).unwrap();
    let mut grammar = Grammar::new(geometry, GrammarSettings::default());
    let mut state = State::new(&scene);
    let above = |name: &str, dy: f64| {
        let p = state.object(name).unwrap().pose.translation + DVec3::new(0.0, dy, 0.3);
        Pose::new(p, DQuat::IDENTITY) // identity: the ray runs along −z, straight down
    };
    let (left_pose, right_pose) = (above("shaft_in", 0.003), above("gear_b", 0.015));
    let mut frame = ControllerFrame::default();
    frame.left.aim = left_pose;
    frame.left.grip = left_pose;
    frame.right.aim = right_pose;
    frame.right.grip = right_pose;
    let mut edits = vec![];
    for (k, (lt, rt)) in [(0.0, 0.0), (0.9, 0.0), (0.9, 0.5), (0.9, 0.8), (0.2, 0.2)].into_iter().enumerate() {
        frame.time_ns = k as u64 * 11_111_111;
        frame.left.trigger = lt;
        frame.right.trigger = rt;
        for c in grammar.step(&frame, &state).commands {
            let (edit, next) = state.try_command(&c.command).unwrap();
            edits.push(edit);
            state = next;
        }
    }
    assert_eq!(edits.len(), 1);
    assert_eq!(tree(&state), vec![(1, "relative", None, strings(&["shaft_in", "gear_b"]), vec![])]);
}

#[test]
fn rule_2_both_hands_on_one_object_make_a_single_object_group() {
    let o = play(&format!("{GEAR}0.5 left trigger gear_c\n0.8 right trigger gear_c\n1.0 both release trigger\n"));
    assert_eq!(o.rules(), vec![Rule::SameObject]);
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["gear_c"]), vec![])]);
}

#[test]
fn rule_2_both_triggers_in_the_same_frame() {
    let o = play(&format!(
        "{GEAR}0.5 left point at gear_c\n0.5 right point at gear_c\n0.6 both press trigger\n0.9 both release trigger\n"
    ));
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["gear_c"]), vec![])]);
}

#[test]
fn rule_3_holding_a_grouped_object_adds_an_ungrouped_one() {
    let o = play(&format!(
        "{GEAR}0.5 left trigger shaft_out\n0.7 right trigger gear_b\n0.9 right release trigger\n1.1 right trigger gear_c\n1.4 both release trigger\n"
    ));
    assert_eq!(o.rules(), vec![Rule::PairObjects, Rule::AddToHeldGroup]);
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["shaft_out", "gear_b", "gear_c"]), vec![])]);
}

#[test]
fn rule_4_gripping_a_hull_and_triggering_an_ungrouped_object_adds_it() {
    let o = play(&format!(
        "{GEAR}0.5 left trigger shaft_in\n0.7 right trigger gear_a\n0.9 both release trigger\n\
         1.2 left grip hull of gear_a\n1.5 right trigger gear_c\n1.8 right release trigger\n1.9 left release grip\n"
    ));
    assert_eq!(o.rules(), vec![Rule::PairObjects, Rule::AddToGrippedHull]);
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["shaft_in", "gear_a", "gear_c"]), vec![])]);
}

#[test]
fn rule_4_in_the_other_order_holding_the_object_first() {
    let o = play(&format!(
        "{GEAR}0.5 left trigger shaft_in\n0.7 right trigger gear_a\n0.9 both release trigger\n\
         1.2 right trigger gear_c\n1.5 left grip hull of gear_a\n1.8 right release trigger\n1.9 left release grip\n"
    ));
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["shaft_in", "gear_a", "gear_c"]), vec![])]);
}

#[test]
fn rule_5_gripping_a_hull_and_triggering_an_object_of_another_group_wraps_both() {
    let o = play(&format!("{GEAR}{TWO_GROUPS}2.0 left grip hull of shaft_in\n2.3 right trigger gear_b\n2.6 both release trigger\n2.7 left release grip\n"));
    assert_eq!(o.accepted.last().unwrap().1, Rule::WrapGroups);
    assert_eq!(
        tree(&o.state),
        vec![
            (1, "relative", Some(3), strings(&["shaft_in", "gear_a"]), vec![]),
            (2, "relative", Some(3), strings(&["shaft_out", "gear_b"]), vec![]),
            (3, "relative", None, vec![], vec![1, 2]),
        ]
    );
}

#[test]
fn rule_6_the_first_gripped_hull_becomes_the_parent() {
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 right grip hull of gear_b\n2.3 left grip hull of shaft_in\n2.6 both release grip\n"
    ));
    let (_, rule, edit) = o.accepted.last().unwrap();
    assert_eq!(*rule, Rule::Nest);
    assert_eq!(*edit, Edit::Nest { parent: tandem_journal::GroupId(2), child: tandem_journal::GroupId(1) });
    assert_eq!(
        tree(&o.state),
        vec![
            (1, "relative", Some(2), strings(&["shaft_in", "gear_a"]), vec![]),
            (2, "relative", None, strings(&["shaft_out", "gear_b"]), vec![1]),
        ]
    );
}

#[test]
fn refusal_cycle_is_refused_with_feedback_and_changes_nothing() {
    // nest 2 into 1, then grip the child (hand inside hull 1) and the parent: a cycle
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 left grip hull of shaft_in\n2.3 right grip hull of gear_b\n2.6 both release grip\n\
         3.0 right move to [0.40, -0.30, 0.02] over 0.3\n3.5 right grip hull of gear_b\n3.8 left grip hull of shaft_in\n4.1 both release grip\n6.5 end\n"
    ));
    assert_eq!(o.refused.len(), 1, "{:?}", o.refused);
    assert_eq!(o.refused[0].1, Rule::Nest);
    assert_eq!(o.refused[0].2, "nesting group 1 into group 2 would make a cycle");
    assert_eq!(
        tree(&o.state),
        vec![
            (1, "relative", None, strings(&["shaft_in", "gear_a"]), vec![2]),
            (2, "relative", Some(1), strings(&["shaft_out", "gear_b"]), vec![]),
        ]
    );
    let fb = &o.output_at(3.9).feedback;
    assert_eq!(fb.len(), 1);
    assert_eq!(fb[0].hand, tandem_xr::Hand::Left);
    assert!(fb[0].message.contains("cycle"));
    // feedback expires after its duration (2 s)
    assert!(o.output_at(6.0).feedback.is_empty());
}

#[test]
fn refusal_object_already_grouped() {
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 left trigger gear_a\n2.3 right trigger gear_b\n2.6 both release trigger\n"
    ));
    assert_eq!(o.refused.len(), 1);
    assert_eq!(o.refused[0].2, "gear_a is already in group 1");
    assert_eq!(tree(&o.state).len(), 2);
    // holding an ungrouped object and triggering a grouped one is the same refusal
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 left trigger gear_c\n2.3 right trigger gear_b\n2.6 both release trigger\n"
    ));
    assert_eq!(o.refused[0].2, "gear_b is already in group 2");
}

#[test]
fn rule_7_a_button_while_gripping_toggles_the_mode() {
    let o = play(&format!("{GEAR}{TWO_GROUPS}2.0 right grip hull of gear_b\n2.2 right press a\n2.3 right release a\n2.4 right press a\n2.5 right release a\n2.6 right press a\n2.7 right release a\n2.8 right release grip\n"));
    assert_eq!(o.rules()[2..], [Rule::ToggleMode, Rule::ToggleMode, Rule::ToggleMode]);
    assert_eq!(tree(&o.state)[1].1, "absolute");
    assert_eq!(tree(&o.state)[0].1, "relative");
}

#[test]
fn rule_7_the_other_button_deletes_the_hull_and_its_children_move_to_its_parent() {
    let o = play(&format!(
        "{FIX}0.5 left trigger shaft_1\n0.7 right trigger gear_1\n0.9 both release trigger\n\
         1.1 left trigger shaft_2\n1.3 right trigger gear_2\n1.5 both release trigger\n\
         1.8 left grip hull of shaft_1\n2.0 right trigger gear_2\n2.2 right release trigger\n2.3 left release grip\n\
         2.5 left trigger fixture_plate\n2.7 right trigger cover\n2.9 both release trigger\n\
         3.2 left grip hull of cover\n3.5 right grip hull of gear_1 up 1\n3.8 both release grip\n"
    ));
    assert_eq!(tree(&o.state)[2], (3, "relative", Some(4), vec![], vec![1, 2]));
    let o2 = play(&format!(
        "{FIX}0.5 left trigger shaft_1\n0.7 right trigger gear_1\n0.9 both release trigger\n\
         1.1 left trigger shaft_2\n1.3 right trigger gear_2\n1.5 both release trigger\n\
         1.8 left grip hull of shaft_1\n2.0 right trigger gear_2\n2.2 right release trigger\n2.3 left release grip\n\
         2.5 left trigger fixture_plate\n2.7 right trigger cover\n2.9 both release trigger\n\
         3.2 left grip hull of cover\n3.5 right grip hull of gear_1 up 1\n3.8 both release grip\n\
         4.0 left move to [0.58, 0.00, 0.01] over 0.2\n4.5 left grip hull of gear_1 up 1\n4.7 left press y\n4.8 left release y\n4.9 left release grip\n"
    ));
    assert_eq!(o2.accepted.last().unwrap().1, Rule::DeleteHull);
    assert_eq!(
        tree(&o2.state),
        vec![
            (1, "relative", Some(4), strings(&["shaft_1", "gear_1"]), vec![]),
            (2, "relative", Some(4), strings(&["shaft_2", "gear_2"]), vec![]),
            (4, "relative", None, strings(&["fixture_plate", "cover"]), vec![1, 2]),
        ]
    );
    // the deleted hull's hold ends quietly; nothing is moved at release
    assert!(o2.refused.is_empty(), "{:?}", o2.refused);
}

#[test]
fn rule_8_a_held_object_moves_with_the_hand_and_commits_once_at_release() {
    let o = play(&format!(
        "{GEAR}0.5 right trigger gear_c\n0.6 right move by [0.05, 0.02, 0.0] over 0.5\n1.3 right release trigger\n"
    ));
    assert_eq!(o.accepted.len(), 1);
    let (t, rule, edit) = &o.accepted[0];
    assert_eq!(*rule, Rule::Move);
    assert!(*t >= 1_300_000_000);
    let Edit::SetObjectPose { object, pose } = edit else { panic!("{edit:?}") };
    assert_eq!(object, "gear_c");
    let moved = pose.translation - DVec3::new(0.48, -0.14, 0.005);
    // frames carry OpenXR's f32 precision (docs/xr.md)
    assert!((moved - DVec3::new(0.05, 0.02, 0.0)).length() < 1e-6, "{moved}");
    assert!(pose.rotation.angle_between(DQuat::IDENTITY) < 1e-6);
    // during the drag there are previews, and the state is unchanged until release
    let mid = o.output_at(0.9);
    assert_eq!(mid.previews.len(), 1);
    assert_eq!(mid.previews[0].target, PreviewTarget::Object { name: "gear_c".into() });
    assert_eq!(mid.held[1], HeldView::Object { name: "gear_c".into() });
    assert!(tree(&o.state).is_empty());
}

#[test]
fn rule_8_a_gripped_hull_moves_its_whole_group() {
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 right grip hull of gear_b\n2.1 right move by [0.0, 0.03, 0.0] over 0.3\n2.1 right turn by [0, 0, 20] over 0.3\n2.6 right release grip\n"
    ));
    assert_eq!(o.accepted.len(), 3);
    let Edit::SetGroupPose { group, pose } = &o.accepted[2].2 else { panic!() };
    assert_eq!(group.0, 2);
    assert!((pose.rotation.angle_between(DQuat::IDENTITY) - 20f64.to_radians()).abs() < 1e-6);
    // both members moved rigidly: their distance is unchanged
    let d = |s: &State| {
        (s.object("shaft_out").unwrap().pose.translation - s.object("gear_b").unwrap().pose.translation).length()
    };
    let scene = tandem_journal::scene::load_bundled_scene("gear-train").unwrap();
    assert!((d(&o.state) - d(&State::new(&scene))).abs() < 1e-12);
}

#[test]
fn rule_8_no_move_while_the_other_hand_holds_something() {
    // the first hand's drag is discarded when the second hand pairs it into a group
    let o = play(&format!("{GEAR}0.5 left trigger shaft_in\n0.6 left move by [0.0, 0.05, 0.0] over 0.2\n1.0 right trigger gear_a\n1.3 both release trigger\n"));
    assert_eq!(o.rules(), vec![Rule::PairObjects]);
    assert_eq!(o.state.object("shaft_in").unwrap().pose.translation, DVec3::new(0.30, -0.35, 0.006));
}

#[test]
fn rule_9_export_needs_the_menu_held_for_a_second() {
    let o = play(&format!("{GEAR}{TWO_GROUPS}2.0 left hold menu for 0.9\n"));
    assert!(!o.state.is_exported());
    let o = play(&format!("{GEAR}{TWO_GROUPS}2.0 left hold menu for 1.1\n"));
    assert!(o.state.is_exported());
    assert_eq!(o.rules().last(), Some(&Rule::Export));
}

#[test]
fn rule_10_undo_and_redo_with_the_thumbstick() {
    let o = play(&format!("{GEAR}{TWO_GROUPS}2.0 left stick left\n2.4 left stick left\n2.8 right stick right\n"));
    assert_eq!(o.rules()[2..], [Rule::Undo, Rule::Undo, Rule::Redo]);
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["shaft_in", "gear_a"]), vec![])]);
}

#[test]
fn refusal_edit_after_export() {
    let o = play(&format!(
        "{GEAR}{TWO_GROUPS}2.0 left hold menu for 1.1\n3.5 right trigger gear_c\n3.6 right move by [0.02, 0.0, 0.0] over 0.2\n4.0 right release trigger\n\
         4.2 left trigger gear_c\n4.4 right trigger gear_b\n4.6 both release trigger\n5.0 right stick left\n"
    ));
    assert!(o.state.is_exported());
    let reasons: Vec<&str> = o.refused.iter().map(|r| r.2.as_str()).collect();
    assert_eq!(reasons, vec!["the hierarchy was exported; editing has ended"; 3]);
    assert_eq!(o.refused.iter().map(|r| r.1).collect::<Vec<_>>(), vec![Rule::Move, Rule::PairObjects, Rule::Undo]);
    assert_eq!(tree(&o.state).len(), 2);
    // after export a drag shows no preview
    assert!(o.output_at(3.7).previews.is_empty());
}

#[test]
fn trigger_hysteresis_presses_at_0_7_and_releases_at_0_3() {
    // 0.69 does not press; 0.7 presses; 0.31 keeps it pressed; 0.3 releases
    let o = play(&format!(
        "{GEAR}0.5 left point at gear_a\n0.5 right point at gear_b\n0.6 left set trigger 0.69\n0.7 right set trigger 0.9\n0.8 left set trigger 0.70\n\
         1.0 both set trigger 0.31\n1.2 left trigger gear_c\n"
    ));
    // left pressed at 0.8 on gear_a while right held gear_b: a group; then at 0.31 both still
    // hold, so pointing and pressing again does not make a second press
    assert_eq!(o.rules(), vec![Rule::PairObjects]);
    assert_eq!(o.output_at(1.1).held[0], HeldView::Object { name: "gear_a".into() });
    let o = play(&format!("{GEAR}0.5 left point at gear_a\n0.6 left set trigger 0.8\n0.8 left set trigger 0.3\n"));
    assert_eq!(o.output_at(0.7).held[0], HeldView::Object { name: "gear_a".into() });
    assert_eq!(o.output_at(0.9).held[0], HeldView::Nothing);
}

#[test]
fn only_outermost_hulls_show_until_a_controller_is_inside() {
    let nest = format!("{GEAR}{TWO_GROUPS}2.0 left grip hull of shaft_in\n2.3 right grip hull of gear_b\n2.6 both release grip\n\
                        3.0 right move to [0.40, -0.30, 0.02] over 0.3\n3.6 right move to [0.50, -0.60, 0.20] over 0.3\n");
    let o = play(&nest);
    let ids = |t: f64| o.output_at(t).visible_hulls.iter().map(|g| g.0).collect::<Vec<_>>();
    assert_eq!(ids(1.8), vec![1, 2]); // two roots
    assert_eq!(ids(2.9), vec![1]); // nested: only the outermost
    assert_eq!(ids(3.4), vec![1, 2]); // a controller inside hull 1 shows its child
    assert_eq!(ids(4.2), vec![1]);
}

#[test]
fn an_ungrouped_object_inside_a_hull_is_flagged() {
    let o = play(&format!(
        "{PLATES}0.5 left trigger plate_a\n0.8 right trigger plate_b\n1.1 both release trigger\n\
         1.5 right trigger screw\n1.6 right move by [0.005, -0.12, 0.0] over 0.6\n2.4 right release trigger\n\
         3.2 left grip hull of plate_a\n3.5 right trigger screw\n3.9 right release trigger\n4.0 left release grip\n"
    ));
    assert!(o.output_at(1.3).flagged_objects.is_empty());
    let f = &o.output_at(2.6).flagged_objects;
    assert_eq!(f.len(), 1);
    assert_eq!((f[0].object.as_str(), f[0].hull.0), ("screw", 1));
    assert!(o.output_at(4.2).flagged_objects.is_empty());
    assert_eq!(tree(&o.state), vec![(1, "relative", None, strings(&["plate_a", "plate_b", "screw"]), vec![])]);
}

#[test]
fn lost_tracking_selects_nothing() {
    let o = play(&format!(
        "{GEAR}0.5 left lose tracking\n0.6 left trigger shaft_in\n0.8 right trigger gear_a\n1.0 both release trigger\n"
    ));
    assert!(o.accepted.is_empty());
    assert_eq!(o.output_at(0.9).held[0], HeldView::Nothing);
}
