//! Khronos' hello_xr (Debian 12's `libopenxr-utils` 1.0.20, `hello_xr -g Vulkan2`) runs against
//! the test runtime through the system loader with the Khronos core validation layer on: the test
//! runtime is only useful if real clients accept it. hello_xr suggests bindings for five
//! interaction profiles (simple, Touch, Vive, Index, Mixed Reality), binds a haptic output,
//! names its bound sources, renders both eyes into one swapchain each and follows the session
//! to EXITING when the runtime's session file ends (270 frames: 3 s of display time).
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc::channel;
use std::time::Duration;

use tandem_openxr_test_runtime::session_file::{
    FrameSample, HandSample, PoseF32, SessionFile, FORMAT, SESSION_ENV, TOUCH_PROFILE,
};
use tandem_openxr_test_runtime::vulkan::{read_captured_frames, CAPTURE_ENV, VIEW_SIZE_ENV};

/// Generous: a loaded 2-core machine may be slow, but nothing here takes this long.
const TIMEOUT: Duration = Duration::from_secs(300);
const FRAMES: usize = 270;


fn session() -> SessionFile {
    let pose = |x: f32| PoseF32 {
        position: [x, 1.0, -0.3],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };
    let hand = |x: f32, k: usize| HandSample {
        aim: pose(x),
        grip: pose(x),
        aim_valid: true,
        grip_valid: true,
        trigger: 0.0,
        // squeeze past hello_xr's 0.9 now and then: it scales the cube and buzzes the controller
        squeeze: if k % 90 > 45 { 1.0 } else { 0.0 },
        primary: false,
        secondary: false,
        thumbstick: [0.0; 2],
        thumbstick_click: false,
        menu: false,
    };
    let head = PoseF32 {
        position: [0.0, 1.6, 0.0],
        orientation: [0.0, 0.0, 0.0, 1.0],
    };
    SessionFile {
        format: FORMAT.into(),
        interaction_profile: TOUCH_PROFILE.into(),
        reference_spaces: vec!["VIEW".into(), "LOCAL".into(), "STAGE".into()],
        display_period_ns: 11_111_111,
        frames: (0..FRAMES)
            .map(|k| FrameSample {
                display_time_ns: 1_000_000_000 + 11_111_111 * k as i64,
                head,
                hands: [hand(-0.2, k), hand(0.2, k)],
            })
            .collect(),
    }
}

#[test]
fn hello_xr_runs_its_session_to_the_end_against_the_test_runtime() {
    let hello = Path::new("/usr/bin/hello_xr");
    assert!(
        hello.exists(),
        "hello_xr is missing: install Debian's libopenxr-utils (bash tools/setup.sh does)"
    );
    let dir = std::env::temp_dir().join(format!("tandem-hello-xr-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("capture")).unwrap();
    session().write(&dir.join("session.json")).unwrap();
    let manifest = tandem_openxr_test_runtime::manifest::try_manifest_for_this_program(&dir).unwrap();
    let validation = dir.join("validation.txt");
    let log_file = std::fs::File::create(dir.join("hello_xr.log")).unwrap();
    let mut child = Command::new(hello)
        .args(["-g", "Vulkan2", "-v"])
        .env("XR_RUNTIME_JSON", &manifest)
        .env(SESSION_ENV, dir.join("session.json"))
        .env(VIEW_SIZE_ENV, "64x48")
        .env(CAPTURE_ENV, dir.join("capture"))
        .env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation")
        .env("XR_CORE_VALIDATION_EXPORT_TYPE", "text")
        .env("XR_CORE_VALIDATION_FILE_NAME", &validation)
        // hello_xr quits at the first key on stdin: keep it open and silent
        .stdin(Stdio::piped())
        .stdout(Stdio::from(log_file.try_clone().unwrap()))
        .stderr(Stdio::from(log_file))
        .spawn()
        .unwrap();
    let stdin = child.stdin.take();
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait());
    });
    let status = rx
        .recv_timeout(TIMEOUT)
        .expect("hello_xr did not finish")
        .unwrap();
    drop(stdin);
    let log = std::fs::read_to_string(dir.join("hello_xr.log")).unwrap();
    let lines: Vec<&str> = log
        .lines()
        .filter(|l| !l.contains("[Loader Message]"))
        .collect();
    let shown = lines.join("\n");
    assert!(status.success(), "hello_xr: {status}\n{shown}");
    assert!(
        log.contains("Core Validation output type: text"),
        "the validation layer was not loaded:\n{shown}"
    );
    let errors = std::fs::read_to_string(&validation).unwrap_or_default();
    let bad: Vec<&str> = errors.lines().filter(|l| l.contains("VALID_ERROR") || l.contains("VALID_WARNING")).collect();
    assert!(bad.is_empty(), "the validation layer reported:\n{}", bad.join("\n"));
    // the whole session: bound actions, the state machine to EXITING
    for want in [
        "Grab action is bound to 'Left Hand touch controller squeeze value'",
        "Vibrate action is bound to",
        "XR_SESSION_STATE_VISIBLE->XR_SESSION_STATE_FOCUSED",
        "XR_SESSION_STATE_SYNCHRONIZED->XR_SESSION_STATE_STOPPING",
        "XR_SESSION_STATE_IDLE->XR_SESSION_STATE_EXITING",
    ] {
        assert!(log.contains(want), "hello_xr never said {want:?}:\n{shown}");
    }
    assert!(!log.contains("[Error"), "{shown}");
    // every frame of the file was rendered and passed the runtime's xrEndFrame checks: one
    // projection layer, each eye its own swapchain
    let frames = read_captured_frames(&dir.join("capture")).unwrap();
    assert!(
        frames.len() >= FRAMES - 1,
        "{} frames rendered of {FRAMES}",
        frames.len()
    );
    for f in &frames {
        let [layer] = f.layers.as_slice() else {
            panic!("frame {}: {} layers", f.frame, f.layers.len())
        };
        assert_eq!(layer.len(), 2, "frame {}", f.frame);
        assert!(
            layer.iter().all(|v| v.rect == [0, 0, 64, 48]),
            "frame {}",
            f.frame
        );
    }
    assert!(
        frames
            .iter()
            .any(|f| f.layers[0].iter().any(|v| v.non_background > 0.0)),
        "hello_xr's cubes are in view"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
