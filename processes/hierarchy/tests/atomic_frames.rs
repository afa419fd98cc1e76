//! A hierarchy killed in the middle of a frame with several commands resumes to the state
//! before that frame (never half of it), and the resent frame gives the uncut run's state.

use tandem_hierarchy::HierarchyCore;
use tandem_ipc_types::{command_to_wire, frame_kind, FrameMsg, SessionSpec, LAYOUT_VERSION};
use tandem_journal::journal::Completeness;
use tandem_journal::{Command, GroupId, Journal};

fn frame(index: u64, commands: &[Command]) -> FrameMsg {
    let mut m = FrameMsg {
        layout_version: LAYOUT_VERSION,
        kind: frame_kind::FRAME,
        frame_index: index,
        command_count: commands.len() as u32,
        ..FrameMsg::default()
    };
    m.frame.time_ns = index * 11_111_111;
    for (i, c) in commands.iter().enumerate() {
        m.commands[i] = command_to_wire(c).expect("wire");
    }
    m
}

#[test]
fn a_frame_cut_between_its_commands_is_dropped_whole_and_replayed() {
    let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
    let names: Vec<String> = scene.objects.iter().map(|o| o.name.clone()).collect();
    let spec = SessionSpec { scene_json: scene.to_canonical_json().expect("json"), frame_schema: None, extra_metadata: Default::default() };
    let frames = [
        frame(1, &[Command::CreateGroup { objects: vec![names[0].clone()] }]),
        frame(2, &[]),
        // two commands in one frame: the crash falls between them
        frame(3, &[Command::CreateGroup { objects: vec![names[1].clone()] }, Command::AddObject { group: GroupId(1), object: names[2].clone() }]),
    ];
    let dir = tempfile::tempdir().expect("tempdir");
    let full = dir.path().join("full.mcap");
    let mut core = HierarchyCore::new(&full, 1);
    core.start(&spec).expect("start");
    let mut published = Vec::new();
    for f in &frames {
        let h = core.handle(f).expect("handle").expect("in sequence");
        assert!(h.ack.results[..f.command_count as usize].iter().all(|r| r.accepted == 1));
        // one event per accepted command, with the ack's seq and state hash
        assert_eq!(h.events.len(), f.command_count as usize);
        assert_eq!(h.events.last().map(|e| e.seq), (f.command_count > 0).then_some(h.ack.state_seq));
        if let Some(e) = h.events.last() {
            assert_eq!(Some(e.state_hash.as_str()), h.ack.state_hash.as_str());
        }
        published.extend(h.events);
    }
    let want = core.state().expect("state").clone();
    core.sync().expect("sync");
    drop(core);

    // the journal as a kill after frame 3's first event left it
    let j = Journal::open_with(&full, Completeness::AllowTruncated).expect("open");
    assert_eq!(j.events().len(), 3);
    // what the event topic carried is what the journal holds
    assert_eq!(published, j.events().iter().map(|e| e.event.clone()).collect::<Vec<_>>());
    let cut_at = j.events()[2].offset as usize;
    assert!(j.events()[1].offset < cut_at as u64 && j.frames()[2].offset > cut_at as u64, "events come before their frame");
    let bytes = std::fs::read(&full).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..cut_at]).expect("write");

    let mut core = HierarchyCore::new(&cut, 2);
    let report = core.resume().expect("resume");
    assert_eq!((report.events_kept, report.frames_kept, report.events_dropped), (1, 2, 1));
    assert_eq!(core.frames_journaled(), 2, "frame 3 is not in the journal");
    assert_eq!(core.state().expect("state").seq, 1, "none of frame 3's edits survived");
    // the kept events are published again after the restart; the dropped one is not
    assert_eq!(core.resumed_events(), &published[..1]);
    // a duplicate of an old frame is ignored; the resent frame 3 is applied whole
    assert!(core.handle(&frames[1]).expect("dup").is_none());
    let h = core.handle(&frames[2]).expect("handle").expect("in sequence");
    assert_eq!(h.ack.result_count, 2);
    assert_eq!(core.state().expect("state").hash_hex(), want.hash_hex());
    core.sync().expect("sync");
}

/// The hierarchy writes each frame's journal record from the binary frame on the wire; a frame
/// it could not record (a NaN from a peer) is refused whole, with the number named, and
/// neither its events nor its record reach the journal.
#[test]
fn a_frame_with_a_number_that_is_not_finite_is_refused_whole() {
    let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
    let spec = SessionSpec { scene_json: scene.to_canonical_json().expect("json"), frame_schema: None, extra_metadata: Default::default() };
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("j.mcap");
    let mut core = HierarchyCore::new(&path, 1);
    core.start(&spec).expect("start");
    core.handle(&frame(1, &[])).expect("handle").expect("in sequence");
    let mut bad = frame(2, &[Command::CreateGroup { objects: vec![scene.objects[0].name.clone()] }]);
    bad.frame.right.grip.translation_m[1] = f64::NAN;
    let err = core.handle(&bad).expect_err("refused");
    assert!(err.to_string().contains("frame 2: right.grip.translation is not a finite number"), "{err}");
    assert_eq!((core.frames_journaled(), core.state().expect("state").seq), (1, 0));
    core.sync().expect("sync");
    drop(core);
    let j = Journal::open_with(&path, Completeness::AllowTruncated).expect("open");
    assert_eq!((j.frames().len(), j.events().len()), (1, 0));
    // and the frame it did record is the wire's frame, as JSON
    let record: tandem_journal::FrameRecord = serde_json::from_slice(j.message_bytes(&j.frames()[0])).expect("a frame record");
    assert_eq!(record.frame.time_ns, 11_111_111);
}
