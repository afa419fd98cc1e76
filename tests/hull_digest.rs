//! One group-hull computation everywhere: for the three bundled scripts, at every state a frame
//! was interpreted against, the digest of the hulls xr selected with and drew equals the digest
//! of the hulls tandem-viz logs for that state and of the hull set tandem-hull's core makes for
//! it. For the gear-train session the real processes run (tandem-hierarchy, tandem-hull,
//! tandem-xr over iceoryx2): every hull set tandem-hull publishes names its state version, and
//! its digest equals xr's for that state; xr's own live check agrees and finds no difference.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use iceoryx2::prelude::*;
use tandem_hull::process::{wire_digest, StateHulls};
use tandem_hull::{padding_from_metadata, HullDigest};
use tandem_ipc_types::port::slice_inlet;
use tandem_ipc_types::{HullItem, HullSetHeader, Ipc, Services, Topic};
use tandem_journal::Journal;
use tandem_viz::{recording_in_memory, replay_journal, ReplayOptions, VizLogger};
use tandem_xr::script::Script;

mod support;
use support::{bin_dir, build_bins, script, TIMEOUT};

/// The digests xr used, by state seq, from an in-process run of `name` (its journal at `path`).
fn xr_digests(name: &str, path: &Path) -> BTreeMap<u64, HullDigest> {
    let s = Script::try_load(&script(name)).expect("script");
    let mut used: BTreeMap<u64, HullDigest> = BTreeMap::new();
    let mut frames_per_seq: BTreeMap<u64, u64> = BTreeMap::new();
    tandem_xr::session::run_script_with(&s, path, Default::default(), |rec, out, _| {
        *frames_per_seq.entry(rec.state_seq).or_default() += 1;
        let h = &out.hulls;
        let d = h.selection_digest();
        if let Some(before) = used.insert(h.state_seq, d) {
            assert_eq!(before, d, "{name}: xr used two different hull sets for seq {}", h.state_seq);
        }
        if h.preview.is_none() {
            assert_eq!(h.drawn_digest(), d, "{name}: without a preview xr draws the state's hulls");
        }
    })
    .expect("run");
    for seq in frames_per_seq.keys() {
        assert!(used.contains_key(seq), "{name}: no hulls recorded for seq {seq}, which frames were read against");
    }
    used
}

/// The digests tandem-viz logs for each state of the journal (its replay).
fn viz_digests(journal: &Journal) -> BTreeMap<u64, HullDigest> {
    let (rec, _storage) = recording_in_memory("hull-digest-test").expect("recording");
    let mut viz = VizLogger::try_new(rec, &journal.scene).expect("viz");
    let opts = ReplayOptions { until: None, skip_plan: true, plan_seed: 0, settled: None };
    replay_journal(journal, &mut viz, &opts, &|_, _| Err("no planning".into()), &mut |_, _| {}).expect("replay");
    viz.hull_digests().clone()
}

/// The digests of the wire sets tandem-hull's core makes for each state of the journal.
fn hull_core_digests(journal: &Journal) -> BTreeMap<u64, HullDigest> {
    let padding = padding_from_metadata(&journal.meta, &journal.scene).expect("padding");
    let mut core = StateHulls::try_new(&journal.scene, padding).expect("core");
    (0..=journal.len())
        .map(|seq| {
            let state = journal.state_at(seq).expect("state");
            let set = core.try_update(&state).expect("hull set");
            assert_eq!(set.header.state_seq, seq);
            (seq, wire_digest(&set.items).expect("decodes"))
        })
        .collect()
}

fn check_in_process(name: &str) {
    let dir = tempfile::tempdir().expect("dir");
    let path = dir.path().join("j.mcap");
    let xr = xr_digests(name, &path);
    let journal = Journal::open(&path).expect("journal");
    let viz = viz_digests(&journal);
    let core = hull_core_digests(&journal);
    assert!(xr.len() > 5, "{name}: too few states to mean anything: {}", xr.len());
    // every state the session accepted has one digest in viz and in the hull core
    assert_eq!(viz.keys().copied().collect::<Vec<_>>(), (0..=journal.len()).collect::<Vec<_>>(), "{name}: viz logs every state");
    for (seq, d) in &xr {
        assert_eq!(viz.get(seq), Some(d), "{name}: seq {seq}: viz logs other hulls than xr used");
        assert_eq!(core.get(seq), Some(d), "{name}: seq {seq}: tandem-hull's core makes other hulls than xr used");
    }
    assert_eq!(viz, core, "{name}: viz and tandem-hull's core disagree");
}

#[test]
fn plates_and_screw_hulls_are_the_same_in_xr_viz_and_tandem_hull() {
    check_in_process("plates-and-screw");
}

#[test]
fn fixture_hulls_are_the_same_in_xr_viz_and_tandem_hull() {
    check_in_process("fixture");
}

#[test]
fn gear_train_hulls_are_the_same_in_xr_viz_and_tandem_hull() {
    check_in_process("gear-train");
}

/// Collects every hull set published on `prefix` until `stop` (then drains what is left).
fn collect_hull_sets(prefix: String, ready: mpsc::Sender<()>, stop: Arc<AtomicBool>) -> Vec<(u64, String, HullDigest)> {
    let services = Services::new(&prefix).expect("services");
    let node = tandem_ipc_types::node::create_node().expect("node");
    let inlet = slice_inlet::<HullItem, HullSetHeader>(&node, &services, Topic::Hulls).expect("hull inlet");
    let waitset = WaitSetBuilder::new().create::<Ipc>().expect("waitset");
    let _guard = waitset.attach_notification(&inlet.listener).expect("attach");
    let tick = waitset.attach_interval(Duration::from_millis(50)).expect("tick");
    ready.send(()).expect("ready");
    let mut sets = Vec::new();
    let drain = |sets: &mut Vec<(u64, String, HullDigest)>| {
        inlet.drain_wakeups().expect("wake-ups");
        while let Some(s) = inlet.subscriber.receive().expect("receive") {
            let h = *s.user_header();
            sets.push((h.state_seq, h.state_hash.as_str().unwrap_or_default().to_string(), wire_digest(s.payload()).expect("decodes")));
        }
    };
    let mut done = false;
    while !done {
        waitset
            .wait_and_process_once(|id| {
                if id.has_event_from(&tick) && stop.load(Ordering::SeqCst) {
                    done = true;
                }
                CallbackProgression::Continue
            })
            .expect("wait");
        drain(&mut sets);
    }
    drain(&mut sets);
    sets
}

/// The real processes: tandem-hull's published sets (each naming its state version) have the
/// digest of the hulls xr used for that state, and xr's live check reports no difference.
#[test]
fn gear_train_real_processes_publish_the_hulls_xr_uses() {
    build_bins();
    let dir = tempfile::tempdir().expect("dir");
    let prefix = format!("tandem-test-hull-digest-{}", std::process::id());
    let reference = xr_digests("gear-train", &dir.path().join("single.mcap"));
    let (ready_tx, ready_rx) = mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let collector = {
        let (prefix, stop) = (prefix.clone(), stop.clone());
        std::thread::spawn(move || collect_hull_sets(prefix, ready_tx, stop))
    };
    ready_rx.recv_timeout(TIMEOUT).expect("the collector subscribes");
    let journal = dir.path().join("journal.mcap");
    let mut hierarchy = Command::new(bin_dir().join("tandem-hierarchy"))
        .args(["--prefix", &prefix, "--journal"])
        .arg(&journal)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start hierarchy");
    let mut hull = Command::new(bin_dir().join("tandem-hull"))
        .args(["--prefix", &prefix])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start hull");
    let xr = Command::new(bin_dir().join("tandem-xr"))
        .args(["--prefix", &prefix, "--script"])
        .arg(script("gear-train"))
        .env("RUST_LOG", "info")
        .env("NO_COLOR", "1")
        .output()
        .expect("run xr");
    for child in [&mut hull, &mut hierarchy] {
        let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
        let _ = child.wait();
    }
    stop.store(true, Ordering::SeqCst);
    let sets = collector.join().expect("collector");
    let log = String::from_utf8_lossy(&xr.stderr).to_string() + &String::from_utf8_lossy(&xr.stdout);
    assert!(xr.status.success(), "xr failed:\n{log}");

    let j = Journal::open(&journal).expect("the journal is complete");
    assert!(!sets.is_empty(), "tandem-hull published no hull set");
    let mut checked = 0;
    for (seq, hash, digest) in &sets {
        let state = j.state_at(*seq).expect("the set names a state of the journal");
        assert_eq!(*hash, state.hash_hex(), "the set for seq {seq} names another state");
        assert_eq!(reference.get(seq), Some(digest), "seq {seq}: tandem-hull published other hulls than xr used");
        checked += 1;
    }
    assert_eq!(sets.last().map(|s| s.0), Some(j.len()), "the last set is of the final state");
    // xr compared the published sets with its own as they came (main.rs)
    let summary = log.lines().find(|l| l.contains("hull sets checked against xr's")).unwrap_or_else(|| panic!("xr did not report its hull check:\n{log}"));
    assert!(summary.contains("differed=0"), "{summary}");
    assert!(!summary.contains("agreed=0"), "xr checked no set: {summary}");
    eprintln!("{checked} published hull sets checked; xr: {summary}");
}

