//! Study labels given to the hierarchy are recorded in the journal's metadata, only when
//! given, and a resumed journal keeps its own.

use tandem_hierarchy::HierarchyCore;
use tandem_ipc_types::{frame_kind, FrameMsg, SessionSpec, LAYOUT_VERSION};
use tandem_journal::journal::{Completeness, StudyLabels};
use tandem_journal::Journal;

fn spec() -> SessionSpec {
    let scene = tandem_journal::scene::load_bundled_scene("gear-train").expect("scene");
    SessionSpec {
        scene_json: scene.to_canonical_json().expect("json"),
        frame_schema: None,
        extra_metadata: Default::default(),
    }
}

fn end() -> FrameMsg {
    FrameMsg {
        layout_version: LAYOUT_VERSION,
        kind: frame_kind::END,
        frame_index: 1,
        ..FrameMsg::default()
    }
}

fn record(path: &std::path::Path, labels: StudyLabels) {
    let mut core = HierarchyCore::new(path, 1);
    core.set_study(labels);
    core.start(&spec()).expect("start");
    core.handle(&end()).expect("end").expect("in sequence");
}

#[test]
fn labels_are_recorded_only_when_given_and_a_resume_keeps_them() {
    let dir = tempfile::tempdir().expect("tempdir");
    let plain = dir.path().join("plain.mcap");
    record(&plain, StudyLabels::default());
    let j = Journal::open(&plain).expect("open");
    assert!(
        j.meta.keys().all(|k| !k.starts_with("study.")),
        "{:?}",
        j.meta
    );

    let labelled = dir.path().join("labelled.mcap");
    let labels = StudyLabels::try_new(
        Some("P03".into()),
        Some("absolute".into()),
        Some("gear-train".into()),
    )
    .expect("labels");
    record(&labelled, labels.clone());
    let j = Journal::open(&labelled).expect("open");
    assert_eq!(j.study(), labels);
    assert_eq!(j.meta["study.condition"], "absolute");
    // the labels are the only difference in the metadata
    let mut without = j.meta.clone();
    without.retain(|k, _| !k.starts_with("study."));
    assert_eq!(without, Journal::open(&plain).expect("open").meta);

    // resuming with another condition is refused before the journal is touched
    let before = std::fs::read(&labelled).expect("read");
    let mut core = HierarchyCore::new(&labelled, 2);
    core.set_study(StudyLabels::try_new(None, Some("relative".into()), None).expect("labels"));
    let e = core.resume().expect_err("another condition");
    assert!(
        e.to_string().contains("records condition \"absolute\""),
        "{e}"
    );
    assert_eq!(std::fs::read(&labelled).expect("read"), before);
    // resuming without labels keeps the recorded ones
    let mut core = HierarchyCore::new(&labelled, 3);
    core.resume().expect("resume");
    drop(core);
    let j = Journal::open_with(&labelled, Completeness::AllowTruncated).expect("open");
    assert_eq!(j.study(), labels);
}
