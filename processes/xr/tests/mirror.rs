//! The desktop mirror window for real: the test starts an X server (Xvfb, on a free display
//! number that it reports through `-displayfd`), runs the headset session through the OpenXR
//! test runtime with the mirror, and checks what the window presented against what the runtime
//! received for the left eye. Then it resizes the window and closes it through the X server, as
//! a window manager would, and checks that the session goes on. Without a display, the session
//! runs without the mirror and says why.
#![allow(clippy::unwrap_used)]

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::{mpsc, Mutex, OnceLock};
use std::time::Duration;

use common::crop;
use tandem_journal::State;
use tandem_openxr_test_runtime::session_file::SESSION_ENV;
use tandem_openxr_test_runtime::vulkan::{read_captured_frames, CapturedFrame, CAPTURE_ENV, VIEW_SIZE_ENV};
use tandem_xr::render::gpu::Image;
use tandem_xr::render::headset::{FrameStep, HeadsetRenderer, HeadsetSettings};
use tandem_xr::render::live::{InputQueue, RenderingSource};
use tandem_xr::render::mirror::{MirrorObserver, MirrorSettings, MirrorStats};
use tandem_xr::render::moment_draw_list;
use tandem_xr::SceneGeometry;
use x11rb::connection::Connection as _;
use x11rb::protocol::xproto::{AtomEnum, ClientMessageEvent, ConfigureWindowAux, ConnectionExt as _, EventMask};

/// The environment is process-wide: one test at a time.
static ENV: Mutex<()> = Mutex::new(());

/// Generous: the machine may be loaded; nothing here takes this long.
const TIMEOUT: Duration = Duration::from_secs(300);
const EYE: [u32; 2] = [128, 96];
/// Group 1 relative, group 2 absolute (as in tests/headset.rs).
const FROM_NS: u64 = 4_800_000_000;
const LOOK_DOWN_RAD: f32 = 0.5;

/// One X server for this test binary (winit opens one event loop per process, on the display
/// it finds first): Xvfb on a free display number, which it writes to the pipe given as
/// `-displayfd` once it accepts connections. `-terminate`: it ends when its last client
/// disconnects; this test keeps a connection open until the process exits (clients such as
/// wgpu's adapter setup connect and disconnect before the mirror window does), so Xvfb ends
/// with the tests.
fn xvfb() -> &'static (String, x11rb::rust_connection::RustConnection) {
    static DISPLAY: OnceLock<(String, x11rb::rust_connection::RustConnection)> = OnceLock::new();
    DISPLAY
        .get_or_init(|| {
            let mut child = Command::new("Xvfb")
                .args(["-displayfd", "1", "-nolisten", "tcp", "-terminate", "-screen", "0", "640x480x24"])
                .stdin(Stdio::null())
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .expect("cannot start Xvfb: install it (tools/setup.sh installs the apt package xvfb)");
            let out = child.stdout.take().unwrap();
            // reaps Xvfb when it ends (with this process, or early if it fails)
            std::thread::spawn(move || child.wait());
            let (tx, rx) = mpsc::channel();
            std::thread::spawn(move || {
                let mut line = String::new();
                let _ = BufReader::new(out).read_line(&mut line);
                let _ = tx.send(line);
            });
            let line = rx.recv_timeout(TIMEOUT).expect("Xvfb did not report its display number");
            let n: u32 = line.trim().parse().unwrap_or_else(|_| panic!("Xvfb reported {line:?}, not a display number"));
            let display = format!(":{n}");
            let (conn, _) = x11rb::connect(Some(&display)).expect("connecting to Xvfb");
            (display, conn)
        })
}

struct Setup {
    dir: tempfile::TempDir,
    geometry: SceneGeometry,
    initial: State,
    list: tandem_xr::render::DrawList,
}

/// The gear-train session from 4.8 s, `frames` frames, captured by the runtime; the X display
/// (or none) in the environment.
fn setup(frames: usize, display: Option<&str>) -> Setup {
    let dir = tempfile::tempdir().unwrap();
    let (script, session, moment) = common::gear_train_session_from(dir.path(), FROM_NS, frames, LOOK_DOWN_RAD);
    let file = dir.path().join("session.json");
    session.write(&file).unwrap();
    let capture = dir.path().join("capture");
    std::fs::create_dir_all(&capture).unwrap();
    let geometry = SceneGeometry::try_new(&script.scene).unwrap();
    // SAFETY (edition 2021: safe fn): guarded by ENV; nothing else here reads the environment
    std::env::set_var("XR_RUNTIME_JSON", common::runtime_manifest(dir.path()));
    std::env::set_var(SESSION_ENV, &file);
    std::env::set_var(CAPTURE_ENV, &capture);
    std::env::set_var(VIEW_SIZE_ENV, format!("{}x{}", EYE[0], EYE[1]));
    std::env::remove_var("WAYLAND_DISPLAY");
    match display {
        Some(d) => std::env::set_var("DISPLAY", d),
        None => std::env::remove_var("DISPLAY"),
    }
    let list = moment_draw_list(&geometry, &moment);
    Setup { dir, initial: State::new(&script.scene), geometry, list }
}

impl Setup {
    /// The validation layer (on in every OpenXR test) reported nothing.
    fn check_validation(&self) {
        common::assert_no_validation_errors(self.dir.path());
    }

    fn captured(&self) -> Vec<CapturedFrame> {
        read_captured_frames(&self.dir.path().join("capture")).unwrap()
    }

    /// The left eye of the frame at `display_time_ns`, as the runtime received it.
    fn left_eye(&self, display_time_ns: i64) -> Image {
        let frames = self.captured();
        let f = frames.iter().find(|f| f.display_time_ns == display_time_ns).expect("the runtime has the mirrored frame");
        let view = &f.layers[0][0];
        assert!(view.non_background > 0.01, "only {:.1}% of the left eye is not background", view.non_background * 100.0);
        let rgba = std::fs::read(self.dir.path().join("capture").join(&view.file)).unwrap();
        Image { width: EYE[0], height: EYE[1], rgba }
    }
}

fn mirror_settings(title: &str) -> HeadsetSettings {
    HeadsetSettings {
        mirror: Some(MirrorSettings { title: title.into(), size: None, capture: true }),
        ..HeadsetSettings::default()
    }
}

/// The same within the tolerance of the reference-image tests.
fn assert_same(got: &Image, want: &Image, what: &str) {
    let (over, mean) = got.difference(want, 16);
    assert!(over < 0.01 && mean < 1.0, "{what}: {:.2}% of pixels differ by more than 16 levels, mean {mean:.2}", over * 100.0);
}

#[test]
fn the_rendering_session_shows_the_left_eye_in_the_mirror_window() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    const FRAMES: u64 = 60;
    let s = setup(FRAMES as usize, Some(&xvfb().0));
    let mut source = RenderingSource::spawn(&mirror_settings("tandem mirror test: session"), s.geometry.clone(), &s.initial, InputQueue::Lossless).unwrap();
    assert_eq!(source.mirror_error(), None);
    let mirror: MirrorObserver = source.mirror().cloned().expect("the mirror window opened");
    // the render thread draws the state it starts with (4.8 s); this consumer only takes frames
    let mut frames = 0;
    while source.next_xr_frame().unwrap().is_some() {
        frames += 1;
    }
    let stats = source.stats().unwrap();
    drop(source);
    let m = mirror.stats();
    eprintln!("rendering session: {stats:?}; mirror: {m:?}");
    assert_eq!(frames, FRAMES);
    assert!(stats.rendered >= FRAMES, "{stats:?}");
    // every frame rendered went to the window or was skipped while it was busy, never waited for
    assert_eq!(m.offered + m.busy, stats.rendered, "{m:?}");
    assert!(m.presented >= 1, "{m:?}");
    assert_eq!(m.offered, m.presented + m.not_presented, "{m:?}");
    assert!(!m.closed);
    let shown = mirror.last_presented().expect("a captured presentation");
    assert_eq!([shown.image.width, shown.image.height], EYE, "the window has the eye's size");
    assert_same(&shown.image, &s.left_eye(shown.display_time_ns), "the presented mirror image vs the left eye the runtime received");
    s.check_validation();
}

/// The X window of the mirror, found by its title.
fn find_window(conn: &impl x11rb::connection::Connection, root: u32, title: &str) -> u32 {
    let tree = conn.query_tree(root).unwrap().reply().unwrap();
    for w in tree.children {
        let name = conn.get_property(false, w, AtomEnum::WM_NAME, AtomEnum::ANY, 0, 1024).unwrap().reply().unwrap();
        if name.value == title.as_bytes() {
            return w;
        }
    }
    panic!("no window titled {title:?} on the display");
}

/// One headset frame, then waits until the window thread has handled what was offered.
fn step(headset: &mut HeadsetRenderer, mirror: &MirrorObserver, list: &tandem_xr::render::DrawList) -> (i64, MirrorStats) {
    let t = match headset.frame(|_, _| list.clone()).unwrap() {
        FrameStep::Rendered { display_time_ns, .. } => display_time_ns,
        other => panic!("expected a rendered frame, got {other:?}"),
    };
    let m = mirror.wait_until(TIMEOUT, |m| m.offered == m.presented + m.not_presented).unwrap();
    (t, m)
}

#[test]
fn the_mirror_window_follows_a_resize_and_a_close_leaves_the_session_running() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    let (display, conn) = xvfb();
    let s = setup(12, Some(display));
    let title = "tandem mirror test: resize and close";
    let mut headset = HeadsetRenderer::connect(&mirror_settings(title)).unwrap();
    let mirror = headset.mirror_observer().expect("the mirror window opened");
    // the session starts: frames before FOCUSED are idle
    let mut idle = 0;
    while headset.frames_rendered() == 0 {
        match headset.frame(|_, _| s.list.clone()).unwrap() {
            FrameStep::Idle => idle += 1,
            FrameStep::Rendered { .. } => {}
            other => panic!("{other:?}"),
        }
        assert!(idle < 1000, "the session never started");
    }
    mirror.wait_until(TIMEOUT, |m| m.offered == m.presented + m.not_presented).unwrap();
    let (t, m) = step(&mut headset, &mirror, &s.list);
    assert_eq!((m.offered, m.busy), (2, 0), "{m:?}");
    let shown = mirror.last_presented().unwrap();
    assert_eq!(shown.display_time_ns, t);
    assert_same(&shown.image, &s.left_eye(t), "before the resize");

    // resize through the X server (as a window manager or the user would)
    let root = conn.setup().roots[0].root;
    let window = find_window(conn, root, title);
    conn.configure_window(window, &ConfigureWindowAux::new().width(2 * EYE[0]).height(EYE[1])).unwrap();
    conn.flush().unwrap();
    mirror.wait_until(TIMEOUT, |m| m.reconfigured >= 1).expect("the mirror saw the resize");
    let (t, m) = step(&mut headset, &mirror, &s.list);
    assert_eq!(m.not_presented, 0, "{m:?}");
    let shown = mirror.last_presented().unwrap();
    assert_eq!((shown.display_time_ns, shown.image.width, shown.image.height), (t, 2 * EYE[0], EYE[1]));
    // letterboxed: the eye in the middle, black bars at the sides
    assert_same(&crop(&shown.image, EYE[0] / 2, EYE[0]), &s.left_eye(t), "after the resize (the middle)");
    let bars = [crop(&shown.image, 0, EYE[0] / 2), crop(&shown.image, EYE[0] * 3 / 2, EYE[0] / 2)];
    for bar in &bars {
        assert!(bar.rgba.chunks_exact(4).all(|p| p[..3] == [0, 0, 0]), "the bars are black");
    }

    // close it as a window manager does (WM_DELETE_WINDOW)
    let atom = |name: &[u8]| conn.intern_atom(false, name).unwrap().reply().unwrap().atom;
    let (protocols, delete) = (atom(b"WM_PROTOCOLS"), atom(b"WM_DELETE_WINDOW"));
    let event = ClientMessageEvent::new(32, window, protocols, [delete, 0, 0, 0, 0]);
    conn.send_event(false, window, EventMask::NO_EVENT, event).unwrap();
    conn.flush().unwrap();
    let m = mirror.wait_until(TIMEOUT, |m| m.closed).expect("the mirror saw the close");
    // the session goes on without it
    let mut rendered_after = 0;
    loop {
        match headset.frame(|_, _| s.list.clone()).unwrap() {
            FrameStep::Rendered { .. } => rendered_after += 1,
            FrameStep::Finished => break,
            FrameStep::Idle | FrameStep::Skipped { .. } => {}
        }
    }
    assert!(rendered_after >= 1);
    let after = mirror.stats();
    assert_eq!(after.offered, m.offered, "nothing is offered to a closed window");
    assert!(headset.frames_rendered() >= 12, "every frame of the session was rendered");
    s.check_validation();
    drop(headset);
}

#[test]
fn without_a_display_the_session_runs_without_the_mirror_and_says_why() {
    let _guard = ENV.lock().unwrap_or_else(|e| e.into_inner());
    const FRAMES: u64 = 10;
    let s = setup(FRAMES as usize, None);
    let mut source = RenderingSource::spawn(&mirror_settings("tandem mirror test: no display"), s.geometry.clone(), &s.initial, InputQueue::Lossless).unwrap();
    let e = source.mirror_error().expect("no mirror without a display").to_string();
    assert!(e.contains("DISPLAY") && e.contains("--mirror"), "the error says what to do: {e}");
    assert!(source.mirror().is_none());
    let mut frames = 0;
    while source.next_xr_frame().unwrap().is_some() {
        frames += 1;
    }
    let stats = source.stats().unwrap();
    assert_eq!(frames, FRAMES);
    assert_eq!(s.captured().len() as u64, stats.rendered);
    assert!(stats.rendered >= FRAMES);
    s.check_validation();
}
