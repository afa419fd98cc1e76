//! Tests of the logging core against the recorded gear-train journal (memory sink).

use std::path::PathBuf;

use tandem_journal::{GroupId, Journal};
use tandem_xr::{ControllerFrame, FrameOutput};

use super::*;

fn gear_train() -> Journal {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/gear-train.mcap");
    Journal::open(&p).expect("the gear-train journal opens")
}

/// The planner the replay is given: tandem-planner's pipeline for the UR5.
fn plan_ur5(problem: &tandem_robot::problem::PlanningProblem, seed: u64) -> Result<tandem_robot::plan::Plan, String> {
    let robot = tandem_robot::RobotModel::try_ur5().map_err(|e| e.to_string())?;
    let opts = tandem_planner::plan::PlanOptions { seed, ..Default::default() };
    tandem_planner::plan::try_plan(problem, &robot, &opts).map_err(|e| e.to_string())
}

fn logger(j: &Journal) -> (VizLogger, re_sdk::sink::MemorySinkStorage) {
    let (rec, storage) = recording_in_memory("tandem-test").expect("memory recording");
    (VizLogger::try_new(rec, &j.scene).expect("logger"), storage)
}

fn shown(v: &VizLogger) -> Vec<String> {
    v.shown_paths().map(str::to_string).collect()
}

#[test]
fn the_entity_tree_follows_the_hierarchy_through_the_session() {
    let j = gear_train();
    let (mut viz, _storage) = logger(&j);
    let mut hulls = SceneHulls::try_new(&j.scene, tandem_hull::padding_from_metadata(&j.meta, &j.scene).expect("padding")).expect("hulls");
    // seq 0: nothing grouped.
    let s0 = j.state_at(0).expect("state");
    viz.log_state(0, 0, &s0, &hulls.try_update(&s0).expect("hulls")).expect("log");
    let p = shown(&viz);
    assert!(p.contains(&"world/objects/shaft_in".to_string()), "{p:?}");
    assert!(!p.iter().any(|x| x.ends_with("/hull")), "{p:?}");
    // seq 9: two root groups, 1 relative and 2 absolute, both visible.
    let s9 = j.state_at(9).expect("state");
    viz.log_state(9, 9, &s9, &hulls.try_update(&s9).expect("hulls")).expect("log");
    let p = shown(&viz);
    for want in ["world/groups/1/hull", "world/groups/1/shaft_in", "world/groups/2/hull", "world/groups/2/gear_c"] {
        assert!(p.contains(&want.to_string()), "{want} missing from {p:?}");
    }
    assert!(!p.contains(&"world/objects/shaft_in".to_string()), "the old path is cleared: {p:?}");
    // seq 10: group 2 nested in 1: its members move under world/groups/1/2, and its hull is
    // hidden (no controller inside group 1's hull) but still logged.
    let s10 = j.state_at(10).expect("state");
    let set10 = hulls.try_update(&s10).expect("hulls");
    viz.log_state(10, 10, &s10, &set10).expect("log");
    let p = shown(&viz);
    assert!(p.contains(&"world/groups/1/2/gear_b".to_string()), "{p:?}");
    assert!(p.contains(&"world/hidden/groups/1/2/hull".to_string()), "{p:?}");
    assert!(!p.contains(&"world/groups/1/2/hull".to_string()), "{p:?}");
    // A frame whose grammar output shows the nested hull moves it to the visible tree.
    let out = FrameOutput { visible_hulls: vec![GroupId(1), GroupId(2)], ..FrameOutput::default() };
    viz.log_frame(10, &ControllerFrame::default(), Some(&out)).expect("frame");
    let p = shown(&viz);
    assert!(p.contains(&"world/groups/1/2/hull".to_string()), "{p:?}");
    assert!(!p.contains(&"world/hidden/groups/1/2/hull".to_string()), "{p:?}");
    // Undo back to seq 9 (time travel backwards): the old paths return.
    viz.log_state(12, 12, &s9, &hulls.try_update(&s9).expect("hulls")).expect("log");
    assert!(shown(&viz).contains(&"world/groups/2/hull".to_string()));
}

#[test]
fn a_nested_hull_lies_inside_its_parent() {
    let j = gear_train();
    let s = j.replay().expect("replay");
    let mut hulls = SceneHulls::try_new(&j.scene, tandem_hull::padding_from_metadata(&j.meta, &j.scene).expect("padding")).expect("hulls");
    let set = hulls.try_update(&s).expect("hulls");
    let parent = &set.hulls[&1].hull;
    let child = &set.hulls[&2].hull;
    for v in &child.vertices {
        assert!(tandem_hull::contains_point(parent, *v, 1e-9), "{v} of group 2's hull lies outside group 1's");
    }
}

#[test]
fn an_object_inside_a_hull_it_does_not_belong_to_is_flagged() {
    let j = gear_train();
    // seq 3: group 1 = {shaft_in, gear_a}; shaft_out, gear_b, gear_c are ungrouped.
    let mut s = j.state_at(3).expect("state");
    let mut hulls = SceneHulls::try_new(&j.scene, tandem_hull::padding_from_metadata(&j.meta, &j.scene).expect("padding")).expect("hulls");
    assert!(intruders(&s, &hulls.try_update(&s).expect("hulls")).is_empty());
    // Move gear_c to shaft_in's position: it lies inside group 1's hull without being in it.
    let at = s.object("shaft_in").expect("shaft_in").pose;
    let (_, next) = s
        .try_command(&tandem_journal::Command::SetObjectPose { object: "gear_c".into(), pose: at })
        .expect("the pose is accepted");
    s = next;
    let set = hulls.try_update(&s).expect("hulls");
    let flagged = intruders(&s, &set);
    let gear_c = s.object_index("gear_c").expect("gear_c") as usize;
    assert_eq!(flagged, vec![Intruder { object: gear_c, hull: GroupId(1) }]);
    let (mut viz, _storage) = logger(&j);
    viz.log_state(s.seq, 0, &s, &set).expect("log");
    assert!(shown(&viz).contains(&"world/objects/gear_c/flag".to_string()));
}

#[test]
fn absolute_hull_edges_skip_coplanar_diagonals() {
    // A cube: 12 triangles, 18 triangle edges, of which 6 are face diagonals.
    let mut pts = Vec::new();
    for x in [0.0, 1.0] {
        for y in [0.0, 1.0] {
            for z in [0.0, 1.0] {
                pts.push(glam::DVec3::new(x, y, z));
            }
        }
    }
    let hull = tandem_hull::try_convex_hull(&pts).expect("cube hull");
    assert_eq!(hull_edges(&hull).len(), 12);
}

#[test]
fn a_state_of_another_scene_is_refused() {
    let j = gear_train();
    let (mut viz, _storage) = logger(&j);
    let other = tandem_journal::scene::load_bundled_scene("fixture").expect("fixture scene");
    let s = tandem_journal::State::new(&other);
    let mut hulls = SceneHulls::try_new(&other, tandem_hull::scene_padding(&other, &Default::default())).expect("hulls");
    let err = viz.log_state(0, 0, &s, &hulls.try_update(&s).expect("hulls")).expect_err("refused");
    assert!(err.to_string().contains("not a state of this scene"), "{err}");
}

#[test]
fn the_replay_logs_every_event_and_reports_the_plan_outcome() {
    let j = gear_train();
    let (mut viz, storage) = logger(&j);
    let report = replay_journal(&j, &mut viz, &ReplayOptions::default(), &plan_ur5, &mut |_, _| {}).expect("replay");
    assert_eq!(report.last_seq, 14);
    assert_eq!(report.state.hash_hex(), j.events()[13].event.state_hash);
    match &report.plan {
        PlanOutcome::Planned(p) => assert!(!p.order.is_empty()),
        other => panic!("the gear-train journal is exported and plans, got {other:?}"),
    }
    viz.flush().expect("flush");
    assert!(!storage.take().is_empty());
    let (mut viz, _s) = logger(&j);
    let r = replay_journal(&j, &mut viz, &ReplayOptions { until: Some(9), ..ReplayOptions::default() }, &plan_ur5, &mut |_, _| {})
        .expect("replay");
    assert_eq!(r.last_seq, 9);
    assert!(matches!(r.plan, PlanOutcome::NotExported));
}

/// Fault switch `planner-fails`: the replay's plan fails, and the test above fails.
#[test]
fn the_replay_test_fails_when_the_planner_fails() {
    use tandem_journal::fault::{Fault, FAULT_ENV};
    tandem_tests::guard::assert_test_fails(
        "tests::the_replay_logs_every_event_and_reports_the_plan_outcome",
        &[(FAULT_ENV, Fault::PlannerFails.name())],
        "the gear-train journal is exported and plans, got Failed",
    );
}

mod live {
    use std::path::PathBuf;

    use tandem_journal::{EditEvent, Journal, State};
    use tandem_xr::session::META_GRAMMAR_SETTINGS;
    use tandem_xr::{FrameRecord, Grammar, GrammarSettings, SceneGeometry};

    use crate::{recording_in_memory, AckIn, FrameIn, GroupHullIn, LiveViz, SceneHulls};

    fn script_journal() -> Journal {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/journals/script-gear-train.mcap");
        Journal::open(&p).expect("the scripted gear-train journal opens")
    }

    fn wire_hulls(hulls: &mut SceneHulls, s: &State) -> Vec<GroupHullIn> {
        let set = hulls.try_update(s).expect("hulls");
        set.hulls
            .values()
            .map(|g| GroupHullIn { group: g.group, version: g.version, vertices_m: g.hull.vertices.clone() })
            .collect()
    }

    /// The session as the processes would deliver it: xr's frames (through the grammar), the
    /// hierarchy's acknowledgements and states, the hull process's sets.
    #[test]
    fn the_live_logger_logs_every_state_event_and_the_latest_frame_of_a_batch() {
        let j = script_journal();
        let settings: GrammarSettings =
            serde_json::from_str(j.meta.get(META_GRAMMAR_SETTINGS).expect("grammar settings")).expect("settings");
        let mut grammar = Grammar::new(SceneGeometry::try_new(&j.scene).expect("geometry"), settings.clone());
        let (rec, _storage) = recording_in_memory("tandem-test").expect("memory recording");
        let mut live = LiveViz::try_new(rec, &j.scene).expect("live");
        live.set_grammar_settings(settings);
        let mut hulls = SceneHulls::try_new(&j.scene, tandem_hull::padding_from_metadata(&j.meta, &j.scene).expect("padding")).expect("hulls");
        let mut state = j.initial_state();
        live.on_state(state.clone()).expect("state");
        live.on_hulls(0, &state.hash_hex(), &wire_hulls(&mut hulls, &state)).expect("hulls");
        let mut batch: Vec<(FrameIn, AckIn)> = Vec::new();
        let mut events: Vec<EditEvent> = Vec::new();
        let mut refused = 0;
        for (k, m) in j.frames().iter().enumerate() {
            let record: FrameRecord = serde_json::from_slice(j.message_bytes(m)).expect("record");
            assert_eq!(record.state_seq, state.seq, "frame {k} was interpreted against the state before it");
            let out = grammar.step(&record.frame, &state);
            let commands: Vec<_> = out.commands.iter().map(|c| c.command.clone()).collect();
            let before = state.seq;
            let mut results = Vec::new();
            for issued in &out.commands {
                match state.try_command(&issued.command) {
                    Ok((edit, next)) => {
                        events.push(EditEvent { seq: next.seq, time_ns: record.frame.time_ns, edit, state_hash: next.hash_hex() });
                        state = next;
                        grammar.report(issued, Ok(()));
                        results.push(Ok(state.seq));
                    }
                    Err(r) => {
                        grammar.report(issued, Err(&r));
                        refused += 1;
                        results.push(Err(r.to_string()));
                    }
                }
            }
            let frame = FrameIn { frame_index: k as u64 + 1, state_seq: record.state_seq, frame: record.frame, commands };
            let ack = AckIn { frame_index: k as u64 + 1, state_seq: state.seq, results };
            batch.push((frame, ack));
            // frames without edits pile up (a backlog); a frame with edits flushes the batch
            if state.seq != before || batch.len() == 10 {
                let (frames, acks): (Vec<_>, Vec<_>) = batch.drain(..).unzip();
                live.on_frames_and_acks(frames, acks).expect("frames");
                for e in events.drain(..) {
                    live.on_event(&e).expect("event");
                }
                if state.seq != before {
                    live.on_state(state.clone()).expect("state");
                    live.on_hulls(state.seq, &state.hash_hex(), &wire_hulls(&mut hulls, &state)).expect("hulls");
                }
            }
        }
        let (frames, acks): (Vec<_>, Vec<_>) = batch.drain(..).unzip();
        live.on_frames_and_acks(frames, acks).expect("frames");
        let c = live.counters();
        assert_eq!(state.hash_hex(), j.replay().expect("replay").hash_hex());
        assert_eq!(c.events_logged, j.len(), "{c:?}");
        assert_eq!(c.events_missed, 0, "{c:?}");
        assert_eq!(c.states_logged, j.len() + 1, "{c:?}");
        assert_eq!(c.rejections_logged, refused, "{c:?}");
        assert_eq!(c.frames_received, j.frames().len() as u64, "{c:?}");
        assert_eq!(c.frames_logged + c.frames_skipped, c.frames_received, "{c:?}");
        assert!(c.frames_skipped > 0 && c.frames_logged < c.frames_received, "{c:?}");
        assert_eq!(c.resyncs, 0, "the replica followed the acknowledgements: {c:?}");
        let shown: Vec<&str> = live.logger().shown_paths().collect();
        assert!(shown.iter().any(|p| p.ends_with("/hull")), "{shown:?}");
    }

    #[test]
    fn each_event_is_logged_once_and_a_gap_is_counted() {
        let j = script_journal();
        let (rec, _storage) = recording_in_memory("tandem-test").expect("memory recording");
        let mut live = LiveViz::try_new(rec, &j.scene).expect("live");
        let events: Vec<EditEvent> = j.events().iter().map(|e| e.event.clone()).collect();
        assert!(events.len() >= 4, "the scripted journal has events");
        live.on_event(&events[0]).expect("event");
        live.on_event(&events[1]).expect("event");
        // a restarted hierarchy publishes its latest events again: nothing is logged twice
        live.on_event(&events[0]).expect("event");
        live.on_event(&events[1]).expect("event");
        assert_eq!((live.counters().events_logged, live.counters().events_missed), (2, 0));
        // events[2] never arrives
        live.on_event(&events[3]).expect("event");
        assert_eq!((live.counters().events_logged, live.counters().events_missed), (3, 1));
        // it comes late (after a later one): it is not logged out of order
        live.on_event(&events[2]).expect("event");
        assert_eq!((live.counters().events_logged, live.counters().events_missed), (3, 1));
    }

    #[test]
    fn simulator_states_skipped_in_a_run_are_counted_as_missed() {
        let j = script_journal();
        let (rec, _storage) = recording_in_memory("tandem-test").expect("memory recording");
        let mut live = LiveViz::try_new(rec, &j.scene).expect("live");
        let joints = [0.0; 6];
        let pose = tandem_journal::Pose { translation: glam::DVec3::ZERO, rotation: glam::DQuat::IDENTITY };
        let poses = [(0u32, pose)];
        let missed = |live: &LiveViz| (live.counters().sim_states_logged, live.counters().sim_states_missed);
        for (i, t) in [(0u64, 0.0), (1, 0.01), (4, 0.04), (4, 0.04)] {
            live.on_sim_state(7, i, t, &joints, &poses).expect("state");
        }
        // 2 and 3 never came; the final state repeats the last index
        assert_eq!(missed(&live), (4, 2));
        // a new run (another export) starts at 0; joining one late misses its first states
        live.on_sim_state(9, 0, 0.0, &joints, &poses).expect("state");
        assert_eq!(missed(&live), (5, 2));
        live.on_sim_state(11, 3, 0.03, &joints, &poses).expect("state");
        assert_eq!(missed(&live), (6, 5));
    }

    #[test]
    fn states_wait_for_their_hull_sets_and_a_stale_hull_set_logs_nothing() {
        let j = script_journal();
        let (rec, _storage) = recording_in_memory("tandem-test").expect("memory recording");
        let mut live = LiveViz::try_new(rec, &j.scene).expect("live");
        let mut hulls = SceneHulls::try_new(&j.scene, tandem_hull::padding_from_metadata(&j.meta, &j.scene).expect("padding")).expect("hulls");
        let states: Vec<State> = (0..=3).map(|s| j.state_at(s).expect("state")).collect();
        for s in &states {
            live.on_state(s.clone()).expect("state");
        }
        assert_eq!(live.counters().states_logged, 0, "no hull set yet");
        // a hull set whose hash does not match its state's is not logged
        live.on_hulls(1, "not-the-hash", &wire_hulls(&mut hulls, &states[1])).expect("hulls");
        assert_eq!(live.counters().states_logged, 0);
        for s in &states[..2] {
            live.on_hulls(s.seq, &s.hash_hex(), &wire_hulls(&mut hulls, s)).expect("hulls");
        }
        assert_eq!(live.counters().states_logged, 2);
        // the hull process skipped state 2: it is logged with local hulls before state 3
        live.on_hulls(3, &states[3].hash_hex(), &wire_hulls(&mut hulls, &states[3])).expect("hulls");
        assert_eq!(live.counters().states_logged, 4);
        assert_eq!(live.counters().states_with_local_hulls, 1);
        // the same state again (a restarted hierarchy republishes it) is not logged twice
        live.on_state(states[3].clone()).expect("state");
        live.on_hulls(3, &states[3].hash_hex(), &wire_hulls(&mut hulls, &states[3])).expect("hulls");
        assert_eq!(live.counters().states_logged, 4);
    }
}
