//! End to end through OpenXR: the system loader (libopenxr-loader1) loads the test runtime
//! (tools/openxr-test-runtime) through XR_RUNTIME_JSON; the runtime plays a session file
//! recorded from a script; the OpenXR source turns it back into controller frames, which run
//! through the grammar into a journal. It must be the journal `tandem run` writes, from a
//! headless session and from a Vulkan-bound one that renders every frame as well.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;
use std::sync::Mutex;

use common::{assert_no_validation_errors, repo_root, runtime_manifest};
use tandem_journal::Journal;
use tandem_openxr_test_runtime::session_file::{FrameSample, HandSample, PoseF32, SessionFile, FORMAT, SESSION_ENV, SIMPLE_PROFILE};
use tandem_xr::openxr_input::{OpenXrSettings, OpenXrSource};
use tandem_xr::script::Script;
use tandem_xr::session::{record_openxr_session, run_script, run_session};
use tandem_openxr_test_runtime::vulkan::{read_captured_frames, CAPTURE_ENV, VIEW_SIZE_ENV};
use tandem_xr::render::headset::HeadsetSettings;
use tandem_xr::render::live::{InputQueue, RenderingSource, INPUT_CHANGE_BACKLOG};
use tandem_xr::render::Moment;
use tandem_xr::{GrammarSettings, Hand, SceneGeometry};

/// The environment is process-wide: one OpenXR test at a time.
static ENV: Mutex<()> = Mutex::new(());

/// The headless source paced as fast as the test runtime answers (it has no display to wait for).
fn fast() -> OpenXrSettings {
    OpenXrSettings { headless_period_ns: 1, ..OpenXrSettings::default() }
}

fn use_runtime(dir: &Path, session: &SessionFile) {
    let manifest = runtime_manifest(dir);
    let file = dir.join("session.json");
    session.write(&file).unwrap();
    // SAFETY (edition 2021: safe fn): guarded by ENV; nothing else here reads the environment
    std::env::set_var("XR_RUNTIME_JSON", &manifest);
    std::env::set_var(SESSION_ENV, &file);
}

#[test]
fn the_gear_train_script_through_openxr_gives_the_tandem_run_journal() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    // `tandem run`
    let run = dir.path().join("run.mcap");
    let expected = run_script(&script, &run).unwrap();
    // the same session as OpenXR would report it
    let (recorded, session) = record_openxr_session(&script, &dir.path().join("rec.mcap")).unwrap();
    assert_eq!(recorded.final_state.hash_hex(), expected.final_state.hash_hex());
    assert_eq!(session.frames.len() as u64, expected.frames);
    use_runtime(dir.path(), &session);
    let mut source = OpenXrSource::connect(&fast()).unwrap();
    assert_eq!(source.runtime_name(), tandem_openxr_test_runtime::RUNTIME_NAME);
    assert_eq!(source.reference_space(), "STAGE");
    let xr = dir.path().join("openxr.mcap");
    let got = run_session(&mut source, &script.scene, &script.name, &xr, GrammarSettings::default(), |_, _, _| {}).unwrap();
    assert_eq!(source.interaction_profile(Hand::Right).as_deref(), Some(tandem_openxr_test_runtime::session_file::TOUCH_PROFILE));
    drop(source);
    assert_eq!(got.frames, expected.frames);
    assert_eq!(got.events, expected.events);
    assert_eq!(got.refusals.len(), expected.refusals.len());
    let golden = std::fs::read_to_string(repo_root().join("tests/journals/script-gear-train.hash")).unwrap();
    assert_eq!(got.final_state.hash_hex(), golden.trim());
    // same events, same frames, same metadata: the very same file
    assert!(std::fs::read(&xr).unwrap() == std::fs::read(&run).unwrap(), "the OpenXR journal differs from tandem run's");
    let j = Journal::open(&xr).unwrap();
    assert_eq!(tandem_xr::replay::check_frames(&j).unwrap().events, j.len());
    assert_no_validation_errors(dir.path());
}

/// The same session through one Vulkan-bound OpenXR session that renders (lavapipe here) and
/// gives the input: the journal is again `tandem run`'s, and the runtime checked a valid
/// projection layer (two views, each its half of the swapchain image) at every frame.
#[test]
fn the_gear_train_through_a_rendering_session_gives_the_tandem_run_journal() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let run = dir.path().join("run.mcap");
    let expected = run_script(&script, &run).unwrap();
    let (_, session) = record_openxr_session(&script, &dir.path().join("rec.mcap")).unwrap();
    use_runtime(dir.path(), &session);
    let capture = dir.path().join("capture");
    std::fs::create_dir_all(&capture).unwrap();
    std::env::set_var(CAPTURE_ENV, &capture);
    std::env::set_var(VIEW_SIZE_ENV, "64x48");
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    let mut source = RenderingSource::spawn(&HeadsetSettings::default(), geometry, &tandem_journal::State::new(&script.scene), InputQueue::Lossless).unwrap();
    assert_eq!(source.runtime_name(), tandem_openxr_test_runtime::RUNTIME_NAME);
    assert_eq!(source.eye_size(), [64, 48]);
    let slot = source.slot();
    let xr = dir.path().join("openxr.mcap");
    let got = run_session(&mut source, &script.scene, &script.name, &xr, GrammarSettings::default(), |rec, out, state| {
        slot.publish(Moment { frame: rec.frame, output: out.clone(), state: state.clone() });
    })
    .unwrap();
    let stats = source.stats().unwrap();
    eprintln!("rendering session: {stats:?}, adapter {}", source.adapter());
    drop(source);
    std::env::remove_var(CAPTURE_ENV);
    std::env::remove_var(VIEW_SIZE_ENV);
    assert_eq!(got.frames, expected.frames);
    assert_eq!(got.final_state.hash_hex(), expected.final_state.hash_hex());
    assert!(std::fs::read(&xr).unwrap() == std::fs::read(&run).unwrap(), "the rendering session's journal differs from tandem run's");
    assert_eq!(stats.input_frames, expected.frames);
    // every frame the runtime played was rendered and checked at xrEndFrame
    let captured = read_captured_frames(&capture).unwrap();
    assert_eq!(stats.skipped, 0);
    assert_eq!(captured.len() as u64, stats.rendered);
    assert!(stats.rendered >= expected.frames, "{} frames rendered, {} played", stats.rendered, expected.frames);
    for (k, f) in captured.iter().enumerate() {
        assert_eq!(f.frame, k as u64);
        let [layer] = f.layers.as_slice() else { panic!("frame {k}: {} layers", f.layers.len()) };
        let [l, r] = layer.as_slice() else { panic!("frame {k}: {} views", layer.len()) };
        assert_eq!((l.rect, r.rect), ([0, 0, 64, 48], [64, 0, 64, 48]), "frame {k}");
    }
    // something of the scene is in view in some frame
    assert!(captured.iter().any(|f| f.layers[0].iter().any(|v| v.non_background > 0.0)));
    assert_no_validation_errors(dir.path());
}

/// A frame source side that falls behind: it takes nothing until the session has ended. With
/// a bound of 4 the render thread keeps only the 4 newest controller frames, drops and counts
/// the others, and has rendered every frame the runtime gave (it never waits for the consumer).
#[test]
fn a_consumer_that_falls_behind_gets_the_newest_frames_and_the_drops_are_counted() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let script = Script::try_load(&repo_root().join("tests/scripts/gear-train.script")).unwrap();
    let (_, mut session) = record_openxr_session(&script, &dir.path().join("rec.mcap")).unwrap();
    const FRAMES: usize = 40;
    const BOUND: usize = 4;
    session.frames.truncate(FRAMES);
    use_runtime(dir.path(), &session);
    std::env::set_var(VIEW_SIZE_ENV, "32x24");
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    let mut source = RenderingSource::spawn(&HeadsetSettings::default(), geometry, &tandem_journal::State::new(&script.scene), InputQueue::Bounded(BOUND)).unwrap();
    let stats = source.wait_finished().unwrap();
    std::env::remove_var(VIEW_SIZE_ENV);
    eprintln!("falling behind: {stats:?}");
    assert_eq!(stats.input_frames, FRAMES as u64);
    assert!(stats.rendered >= FRAMES as u64, "the display never waited: {stats:?}");
    let mut got = Vec::new();
    while let Some(f) = source.next_xr_frame().unwrap() {
        got.push(f.time_ns);
    }
    // every frame was either taken or dropped; the lag stayed bounded: frames that only move
    // poses went first, input changes are kept (a backlog of them alone is bounded too)
    assert_eq!(got.len() as u64 + stats.dropped_input, FRAMES as u64, "{stats:?}");
    assert!(stats.dropped_input > 0 && got.len() < FRAMES, "the consumer fell behind: {stats:?}");
    assert!(stats.max_queued <= (INPUT_CHANGE_BACKLOG * BOUND + 1) as u64, "{stats:?}");
    assert_eq!(stats.dropped_input_changes, 0, "a few input changes in 40 frames fit the backlog: {stats:?}");
    // in order, from the first frame (nothing before it to compare with) to the newest; session
    // time is the display time since the first frame
    let t0 = session.frames[0].display_time_ns;
    let time = |i: usize| (session.frames[i].display_time_ns - t0) as u64;
    assert!(got.windows(2).all(|w| w[0] < w[1]), "{got:?}");
    assert_eq!(got.first().copied(), Some(time(0)));
    assert_eq!(got.last().copied(), Some(time(FRAMES - 1)));
    assert_no_validation_errors(dir.path());
}

fn hand(trigger: f32) -> HandSample {
    HandSample {
        aim: PoseF32 { position: [0.1, 1.0, -0.3], orientation: [0.0, 0.0, 0.0, 1.0] },
        grip: PoseF32 { position: [0.1, 1.0, -0.3], orientation: [0.0, 0.0, 0.0, 1.0] },
        aim_valid: true,
        grip_valid: false,
        trigger,
        squeeze: 1.0,
        primary: true,
        secondary: false,
        thumbstick: [1.0, 0.0],
        thumbstick_click: false,
        menu: true,
    }
}

#[test]
fn a_simple_controller_without_a_stage_space_still_gives_frames() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let head = PoseF32 { position: [0.0, 1.2, 0.0], orientation: [0.0, 0.0, 0.0, 1.0] };
    let session = SessionFile {
        format: FORMAT.into(),
        interaction_profile: SIMPLE_PROFILE.into(),
        reference_spaces: vec!["VIEW".into(), "LOCAL".into()],
        display_period_ns: 11_111_111,
        frames: vec![
            FrameSample { display_time_ns: 5_000_000, head, hands: [hand(0.0), hand(0.0)] },
            FrameSample { display_time_ns: 5_011_111, head, hands: [hand(0.0), hand(1.0)] },
        ],
    };
    use_runtime(dir.path(), &session);
    let mut source = OpenXrSource::connect(&fast()).unwrap();
    assert_eq!(source.reference_space(), "LOCAL");
    let a = source.next_xr_frame().unwrap().unwrap();
    let b = source.next_xr_frame().unwrap().unwrap();
    assert!(source.next_xr_frame().unwrap().is_none(), "the session ends after the file's frames");
    assert_eq!((a.time_ns, b.time_ns), (0, 11_111));
    assert_eq!((a.right.trigger, b.right.trigger), (0.0, 1.0), "select/click drives the trigger");
    // the simple controller has no squeeze, A/X or thumbstick; its menu is on both hands
    assert_eq!((b.right.squeeze, b.right.buttons.primary, b.right.thumbstick), (0.0, false, [0.0, 0.0]));
    assert!(b.left.buttons.menu && b.right.buttons.menu);
    assert!(b.right.tracking.aim && !b.right.tracking.grip);
    // the aim pose came through the boundary: forward in OpenXR is +y in the world
    let dir_w = b.right.ray_direction();
    assert!((dir_w - glam::DVec3::Y).length() < 1e-6, "{dir_w}");
    // the head: 1.2 m above the stage floor is the default seated height above the table
    assert!((b.head.translation.z - 0.45).abs() < 1e-6, "{}", b.head.translation);
    assert_no_validation_errors(dir.path());
}

fn two_frames(profile: &str) -> SessionFile {
    let head = PoseF32 { position: [0.0, 1.2, 0.0], orientation: [0.0, 0.0, 0.0, 1.0] };
    let mut off = hand(0.0);
    off.primary = false;
    off.menu = false;
    SessionFile {
        format: FORMAT.into(),
        interaction_profile: profile.into(),
        reference_spaces: vec!["VIEW".into(), "LOCAL".into(), "STAGE".into()],
        display_period_ns: 11_111_111,
        frames: vec![
            FrameSample { display_time_ns: 5_000_000, head, hands: [off, off] },
            FrameSample { display_time_ns: 5_011_111, head, hands: [hand(0.0), hand(0.75)] },
        ],
    }
}

/// The Index controller (Monado's remote driver, SteamVR) and the Quest 3's Touch Plus
/// controllers (`XR_META_touch_controller_plus`, offered by the test runtime as WiVRn does) are
/// bound like the Touch controllers: A/B (X/Y) and the menu (the Index's left system button).
#[test]
fn the_index_and_touch_plus_controllers_give_the_same_frames_as_touch() {
    use tandem_openxr_test_runtime::profiles::{INDEX_PROFILE, TOUCH_PLUS_PROFILE, TOUCH_PRO_PROFILE};
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let mut seen = Vec::new();
    for profile in [tandem_openxr_test_runtime::session_file::TOUCH_PROFILE, INDEX_PROFILE, TOUCH_PLUS_PROFILE, TOUCH_PRO_PROFILE] {
        let dir = tempfile::tempdir().unwrap();
        use_runtime(dir.path(), &two_frames(profile));
        let mut source = OpenXrSource::connect(&fast()).unwrap();
        let a = source.next_xr_frame().unwrap().unwrap();
        let b = source.next_xr_frame().unwrap().unwrap();
        assert_eq!(source.interaction_profile(Hand::Left).as_deref(), Some(profile));
        assert!(source.next_xr_frame().unwrap().is_none());
        drop(source);
        assert!(!a.left.buttons.primary && !a.left.buttons.menu, "{profile}");
        let r = &b.right;
        assert_eq!((r.trigger, r.squeeze, r.buttons.primary, r.thumbstick), (0.75, 1.0, true, [1.0, 0.0]), "{profile}");
        assert!(b.left.buttons.menu && b.left.buttons.primary, "{profile}: menu and X (A on the Index)");
        assert!(!r.buttons.menu, "{profile}: the menu is the left hand's");
        seen.push(b);
        assert_no_validation_errors(dir.path());
    }
    assert!(seen.windows(2).all(|w| w[0] == w[1]), "the profiles give different frames");
}

/// The validation layer is really on in these tests: an invalid call (a form factor the
/// specification does not define) is reported in the file the tests check.
#[test]
// FFI: calls the OpenXR API directly (loading the loader, a raw xrGetSystem)
#[allow(unsafe_code)]
fn the_validation_layer_reports_an_invalid_call() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    use_runtime(dir.path(), &two_frames(SIMPLE_PROFILE));
    // SAFETY: the system loader implements the loader ABI
    let entry = unsafe { openxr::Entry::load(&()) }.unwrap();
    let app = openxr::ApplicationInfo { application_name: "validation", api_version: openxr::Version::new(1, 0, 0), ..Default::default() };
    let mut exts = openxr::ExtensionSet::default();
    exts.mnd_headless = true;
    let instance = entry.create_instance(&app, &exts, &[], &()).unwrap();
    let info = openxr::sys::SystemGetInfo { ty: openxr::sys::SystemGetInfo::TYPE, next: std::ptr::null(), form_factor: openxr::sys::FormFactor::from_raw(12345) };
    let mut system = openxr::sys::SystemId::NULL;
    // SAFETY: valid pointers; the form factor is invalid on purpose
    let r = unsafe { (instance.fp().get_system)(instance.as_raw(), &info, &mut system) };
    assert!(r.into_raw() < 0, "{r:?}");
    drop(instance);
    let found = std::fs::read_to_string(dir.path().join("validation.txt")).unwrap_or_default();
    assert!(found.lines().any(|l| l.contains("VALID_ERROR") && l.contains("formFactor")), "the validation layer did not report the invalid form factor:\n{found}");
}
