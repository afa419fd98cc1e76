//! Resuming a journal after a crash (cut-off file) or a clean stop keeps every acknowledged
//! edit and goes on appending.

use tandem_journal::journal::resume;
use tandem_journal::scene::load_bundled_scene;
use tandem_journal::{Command, Journal, JournalOptions, JournalWriter};

fn write_session(path: &std::path::Path) -> Vec<u64> {
    let scene = load_bundled_scene("gear-train").expect("bundled scene");
    let mut w = JournalWriter::create(path, &scene, JournalOptions::default()).expect("create");
    let names: Vec<String> = scene.objects.iter().map(|o| o.name.clone()).collect();
    let mut ends = Vec::new();
    w.append_frame(1, b"{\"f\":1}").expect("frame");
    w.submit(1, &Command::CreateGroup { objects: vec![names[0].clone(), names[1].clone()] }).expect("edit 1");
    ends.push(std::fs::metadata(path).expect("len").len());
    w.append_frame(2, b"{\"f\":2}").expect("frame");
    w.submit(2, &Command::CreateGroup { objects: vec![names[2].clone()] }).expect("edit 2");
    ends.push(std::fs::metadata(path).expect("len").len());
    w.append_frame(3, b"{\"f\":3}").expect("frame");
    w.sync().expect("sync");
    ends.push(std::fs::metadata(path).expect("len").len());
    ends
}

#[test]
fn a_cut_off_journal_resumes_with_every_acknowledged_edit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let reference = dir.path().join("reference.mcap");
    let ends = write_session(&reference);
    let full = std::fs::read(&reference).expect("read");
    // cut after edit 2 plus a few bytes of the next frame: both edits must survive
    for (cut, expect_events) in [(ends[1] as usize + 5, 2u64), (ends[0] as usize, 1), (ends[2] as usize, 2)] {
        let path = dir.path().join(format!("cut-{cut}.mcap"));
        std::fs::write(&path, &full[..cut]).expect("write cut");
        let (mut w, report) = resume(&path, JournalOptions::default(), true).expect("resume");
        assert_eq!(report.events_kept, expect_events);
        assert!(!report.was_complete);
        assert_eq!(w.state().seq, expect_events);
        assert_eq!(report.frames_kept, expect_events, "frames up to the last edit are kept");
        w.submit(9, &Command::Export).expect("append after resume");
        w.finish().expect("finish");
        let j = Journal::open(&path).expect("resumed journal is complete");
        j.verify().expect("verifies");
        assert_eq!(j.len(), expect_events + 1);
        assert_eq!(j.meta.get("resumed").map(String::as_str), Some("1"));
        assert!(!tandem_journal::journal::resume_backup_path(&path).exists());
    }
}

#[test]
fn a_finished_journal_resumes_and_keeps_trailing_frames_when_asked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("j.mcap");
    write_session(&path);
    // the writer was dropped unfinished above; finish a copy properly by resuming once
    let (w, _) = resume(&path, JournalOptions::default(), false).expect("resume 1");
    w.finish().expect("finish");
    let (w, report) = resume(&path, JournalOptions::default(), false).expect("resume 2");
    assert!(report.was_complete);
    assert_eq!((report.events_kept, report.frames_kept, report.frames_dropped), (2, 3, 0));
    w.finish().expect("finish");
    let j = Journal::open(&path).expect("open");
    assert_eq!(j.meta.get("resumed").map(String::as_str), Some("2"));
    assert_eq!(j.frames().len(), 3);
}

#[test]
fn an_interrupted_resume_starts_again_from_the_backup() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("j.mcap");
    write_session(&path);
    // simulate a resume cut off after the rename: the backup holds the journal, the path a stub
    let backup = tandem_journal::journal::resume_backup_path(&path);
    std::fs::rename(&path, &backup).expect("rename");
    std::fs::write(&path, b"\x89MCAP0\r\n").expect("stub");
    let (w, report) = resume(&path, JournalOptions::default(), true).expect("resume");
    assert_eq!(report.events_kept, 2);
    w.finish().expect("finish");
    assert!(!backup.exists());
}
