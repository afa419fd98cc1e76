//! The call-order rules of the frame loop and the session, the clock of a session without a frame
//! loop, and suggested bindings for every profile: the entry points called as the loader would.
#![allow(clippy::unwrap_used)]

use std::ffi::{c_char, CString};
use std::sync::Once;

use openxr_sys as xr;
use openxr_sys::Handle as _;

use super::*;
use crate::session_file::{
    FrameSample, HandSample, PoseF32, SessionFile, FORMAT, SESSION_ENV, TOUCH_PROFILE,
};
use crate::{actions, create_instance, string_to_path, HEADLESS_EXT};

const FRAMES: usize = 3;

fn session_file() -> SessionFile {
    let hand = HandSample {
        aim: PoseF32::IDENTITY,
        grip: PoseF32::IDENTITY,
        aim_valid: true,
        grip_valid: true,
        trigger: 0.0,
        squeeze: 0.0,
        primary: false,
        secondary: false,
        thumbstick: [0.0; 2],
        thumbstick_click: false,
        menu: false,
    };
    let frames = (0..FRAMES)
        .map(|k| FrameSample {
            display_time_ns: 1_000 + 10 * k as i64,
            head: PoseF32::IDENTITY,
            hands: [hand; 2],
        })
        .collect();
    SessionFile {
        format: FORMAT.into(),
        interaction_profile: TOUCH_PROFILE.into(),
        reference_spaces: vec!["VIEW".into(), "LOCAL".into(), "STAGE".into()],
        display_period_ns: 10,
        frames,
    }
}

/// Every test here uses the same session file (the environment is process-wide).
fn use_file() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let path = std::env::temp_dir().join(format!(
            "tandem-openxr-test-runtime-unit-{}.json",
            std::process::id()
        ));
        session_file().write(&path).unwrap();
        // SAFETY (edition 2021: safe fn): set once, before any test reads it
        std::env::set_var(SESSION_ENV, &path);
    });
}

fn instance(extensions: &[&str]) -> xr::Instance {
    use_file();
    let names: Vec<CString> = extensions
        .iter()
        .map(|e| CString::new(*e).unwrap())
        .collect();
    let ptrs: Vec<*const c_char> = names.iter().map(|n| n.as_ptr()).collect();
    let mut app = xr::ApplicationInfo {
        application_name: [0; 128],
        application_version: 1,
        engine_name: [0; 128],
        engine_version: 1,
        api_version: xr::Version::new(1, 0, 0),
    };
    crate::put_str(&mut app.application_name, "unit");
    let info = xr::InstanceCreateInfo {
        ty: xr::InstanceCreateInfo::TYPE,
        next: std::ptr::null(),
        create_flags: xr::InstanceCreateFlags::EMPTY,
        application_info: app,
        enabled_api_layer_count: 0,
        enabled_api_layer_names: std::ptr::null(),
        enabled_extension_count: ptrs.len() as u32,
        enabled_extension_names: ptrs.as_ptr(),
    };
    let mut out = xr::Instance::NULL;
    assert_eq!(
        unsafe { create_instance(&info, &mut out) },
        xr::Result::SUCCESS
    );
    out
}

fn headless_session(instance: xr::Instance) -> xr::Session {
    let info = xr::SessionCreateInfo {
        ty: xr::SessionCreateInfo::TYPE,
        next: std::ptr::null(),
        create_flags: xr::SessionCreateFlags::EMPTY,
        system_id: xr::SystemId::from_raw(SYSTEM_ID),
    };
    let mut out = xr::Session::NULL;
    assert_eq!(
        unsafe { create_session(instance, &info, &mut out) },
        xr::Result::SUCCESS
    );
    out
}

fn begin(s: xr::Session) -> xr::Result {
    let info = xr::SessionBeginInfo {
        ty: xr::SessionBeginInfo::TYPE,
        next: std::ptr::null(),
        primary_view_configuration_type: xr::ViewConfigurationType::from_raw(0),
    };
    unsafe { begin_session(s, &info) }
}

fn wait(s: xr::Session) -> xr::Result {
    let mut st: xr::FrameState = unsafe { std::mem::zeroed() };
    unsafe { wait_frame(s, std::ptr::null(), &mut st) }
}

fn begin_f(s: xr::Session) -> xr::Result {
    unsafe { begin_frame(s, std::ptr::null()) }
}

fn end_f(s: xr::Session) -> xr::Result {
    let info = xr::FrameEndInfo {
        ty: xr::FrameEndInfo::TYPE,
        next: std::ptr::null(),
        display_time: xr::Time::from_nanos(1_000),
        environment_blend_mode: xr::EnvironmentBlendMode::OPAQUE,
        layer_count: 0,
        layers: std::ptr::null(),
    };
    unsafe { end_frame(s, &info) }
}

/// The session states the instance has queued, in order.
fn states(instance: xr::Instance) -> Vec<xr::SessionState> {
    let mut out = Vec::new();
    loop {
        let mut buf: xr::EventDataBuffer = unsafe { std::mem::zeroed() };
        let r = unsafe { poll_event(instance, &mut buf) };
        if r == xr::Result::EVENT_UNAVAILABLE {
            return out;
        }
        assert_eq!(r, xr::Result::SUCCESS);
        if buf.ty == xr::StructureType::EVENT_DATA_SESSION_STATE_CHANGED {
            let e = unsafe {
                &*(&buf as *const xr::EventDataBuffer).cast::<xr::EventDataSessionStateChanged>()
            };
            out.push(e.state);
        }
    }
}

#[test]
fn frame_and_session_calls_out_of_order_get_the_specifications_codes() {
    use xr::Result as R;
    use xr::SessionState as S;
    let i = instance(&[HEADLESS_EXT]);
    let s = headless_session(i);
    // not running yet
    assert_eq!(wait(s), R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(begin_f(s), R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(end_f(s), R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(unsafe { end_session(s) }, R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(
        unsafe { request_exit_session(s) },
        R::ERROR_SESSION_NOT_RUNNING
    );
    assert_eq!(states(i), [S::IDLE, S::READY]);
    assert_eq!(begin(s), R::SUCCESS);
    assert_eq!(begin(s), R::ERROR_SESSION_RUNNING);
    assert_eq!(states(i), [S::SYNCHRONIZED, S::VISIBLE, S::FOCUSED]);
    // the frame loop's order, in a headless session too
    assert_eq!(
        end_f(s),
        R::ERROR_CALL_ORDER_INVALID,
        "xrEndFrame without xrBeginFrame"
    );
    assert_eq!(
        begin_f(s),
        R::ERROR_CALL_ORDER_INVALID,
        "xrBeginFrame without xrWaitFrame"
    );
    assert_eq!(wait(s), R::SUCCESS);
    assert_eq!(
        wait(s),
        R::ERROR_CALL_ORDER_INVALID,
        "a second xrWaitFrame before xrBeginFrame"
    );
    assert_eq!(begin_f(s), R::SUCCESS);
    assert_eq!(wait(s), R::SUCCESS);
    assert_eq!(
        begin_f(s),
        R::FRAME_DISCARDED,
        "the begun frame was never ended"
    );
    assert_eq!(end_f(s), R::SUCCESS);
    assert_eq!(
        end_f(s),
        R::ERROR_CALL_ORDER_INVALID,
        "the frame has ended already"
    );
    // the session: only a STOPPING session ends
    assert_eq!(unsafe { end_session(s) }, R::ERROR_SESSION_NOT_STOPPING);
    assert_eq!(unsafe { request_exit_session(s) }, R::SUCCESS);
    assert_eq!(
        states(i),
        [S::VISIBLE, S::SYNCHRONIZED, S::STOPPING],
        "down through the states between"
    );
    assert_eq!(unsafe { end_session(s) }, R::SUCCESS);
    assert_eq!(states(i), [S::IDLE, S::EXITING]);
    assert_eq!(wait(s), R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(unsafe { end_session(s) }, R::ERROR_SESSION_NOT_RUNNING);
    assert_eq!(unsafe { destroy_session(s) }, R::SUCCESS);
    assert_eq!(unsafe { crate::destroy_instance(i) }, R::SUCCESS);
}

fn path(i: xr::Instance, s: &str) -> xr::Path {
    let c = CString::new(s).unwrap();
    let mut p = xr::Path::NULL;
    assert_eq!(
        unsafe { string_to_path(i, c.as_ptr(), &mut p) },
        xr::Result::SUCCESS,
        "{s}"
    );
    p
}

fn action_set(i: xr::Instance) -> xr::ActionSet {
    let mut info = xr::ActionSetCreateInfo {
        ty: xr::ActionSetCreateInfo::TYPE,
        next: std::ptr::null(),
        action_set_name: [0; 64],
        localized_action_set_name: [0; 128],
        priority: 0,
    };
    crate::put_str(&mut info.action_set_name, "set");
    crate::put_str(&mut info.localized_action_set_name, "Set");
    let mut out = xr::ActionSet::NULL;
    assert_eq!(
        unsafe { actions::create_action_set(i, &info, &mut out) },
        xr::Result::SUCCESS
    );
    out
}

fn action(set: xr::ActionSet, name: &str, ty: xr::ActionType) -> xr::Action {
    let mut info = xr::ActionCreateInfo {
        ty: xr::ActionCreateInfo::TYPE,
        next: std::ptr::null(),
        action_name: [0; 64],
        action_type: ty,
        count_subaction_paths: 0,
        subaction_paths: std::ptr::null(),
        localized_action_name: [0; 128],
    };
    crate::put_str(&mut info.action_name, name);
    crate::put_str(&mut info.localized_action_name, name);
    let mut out = xr::Action::NULL;
    assert_eq!(
        unsafe { actions::create_action(set, &info, &mut out) },
        xr::Result::SUCCESS
    );
    out
}

fn suggest(i: xr::Instance, profile: &str, bindings: &[(xr::Action, &str)]) -> xr::Result {
    let list: Vec<xr::ActionSuggestedBinding> = bindings
        .iter()
        .map(|(a, p)| xr::ActionSuggestedBinding {
            action: *a,
            binding: path(i, p),
        })
        .collect();
    let info = xr::InteractionProfileSuggestedBinding {
        ty: xr::InteractionProfileSuggestedBinding::TYPE,
        next: std::ptr::null(),
        interaction_profile: path(i, profile),
        count_suggested_bindings: list.len() as u32,
        suggested_bindings: list.as_ptr(),
    };
    unsafe { actions::suggest_bindings(i, &info) }
}

fn sync(s: xr::Session, set: xr::ActionSet) -> xr::Result {
    let active = xr::ActiveActionSet {
        action_set: set,
        subaction_path: xr::Path::NULL,
    };
    let info = xr::ActionsSyncInfo {
        ty: xr::ActionsSyncInfo::TYPE,
        next: std::ptr::null(),
        count_active_action_sets: 1,
        active_action_sets: &active,
    };
    unsafe { actions::sync_actions(s, &info) }
}

fn now(i: xr::Instance) -> Result<i64, xr::Result> {
    let ts = libc::timespec {
        tv_sec: 5,
        tv_nsec: 0,
    };
    let mut t = xr::Time::from_nanos(0);
    match unsafe { convert_timespec_to_time(i, &ts, &mut t) } {
        xr::Result::SUCCESS => Ok(t.as_nanos()),
        e => Err(e),
    }
}

#[test]
fn every_profile_of_the_specification_takes_suggested_bindings() {
    use xr::Result as R;
    let i = instance(&[HEADLESS_EXT, crate::profiles::TOUCH_PLUS_EXT]);
    let set = action_set(i);
    let grab = action(set, "grab", xr::ActionType::FLOAT_INPUT);
    let quit = action(set, "quit", xr::ActionType::BOOLEAN_INPUT);
    let pose = action(set, "pose", xr::ActionType::POSE_INPUT);
    let buzz = action(set, "buzz", xr::ActionType::VIBRATION_OUTPUT);
    let hands = |select: &'static str, menu: &'static str| {
        vec![
            (grab, select),
            (quit, menu),
            (pose, "/user/hand/left/input/aim/pose"),
            (pose, "/user/hand/right/input/grip/pose"),
            (buzz, "/user/hand/left/output/haptic"),
        ]
    };
    // what hello_xr suggests, and a path of each other core profile
    for (profile, bindings) in [
        (
            "/interaction_profiles/khr/simple_controller",
            hands(
                "/user/hand/left/input/select/click",
                "/user/hand/left/input/menu/click",
            ),
        ),
        (
            "/interaction_profiles/oculus/touch_controller",
            hands(
                "/user/hand/left/input/squeeze/value",
                "/user/hand/left/input/menu/click",
            ),
        ),
        (
            "/interaction_profiles/htc/vive_controller",
            hands(
                "/user/hand/left/input/squeeze/click",
                "/user/hand/right/input/menu/click",
            ),
        ),
        (
            "/interaction_profiles/valve/index_controller",
            hands(
                "/user/hand/left/input/squeeze/force",
                "/user/hand/right/input/b/click",
            ),
        ),
        (
            "/interaction_profiles/microsoft/motion_controller",
            hands(
                "/user/hand/left/input/squeeze/click",
                "/user/hand/right/input/menu/click",
            ),
        ),
        (
            "/interaction_profiles/google/daydream_controller",
            vec![(quit, "/user/hand/right/input/select/click")],
        ),
        (
            "/interaction_profiles/oculus/go_controller",
            vec![(quit, "/user/hand/right/input/back/click")],
        ),
        (
            "/interaction_profiles/htc/vive_pro",
            vec![(quit, "/user/head/input/system/click")],
        ),
        (
            "/interaction_profiles/microsoft/xbox_controller",
            vec![
                (quit, "/user/gamepad/input/menu/click"),
                (grab, "/user/gamepad/input/trigger_left/value"),
            ],
        ),
        (
            crate::profiles::TOUCH_PLUS_PROFILE,
            hands(
                "/user/hand/left/input/trigger/force",
                "/user/hand/left/input/menu/click",
            ),
        ),
    ] {
        assert_eq!(suggest(i, profile, &bindings), R::SUCCESS, "{profile}");
    }
    // a path the profile does not have, an extension's profile without the extension, no profile
    assert_eq!(
        suggest(
            i,
            "/interaction_profiles/valve/index_controller",
            &[(quit, "/user/hand/left/input/menu/click")]
        ),
        R::ERROR_PATH_UNSUPPORTED
    );
    assert_eq!(
        suggest(
            i,
            "/interaction_profiles/oculus/touch_controller",
            &[(quit, "/user/hand/right/input/x/click")]
        ),
        R::ERROR_PATH_UNSUPPORTED
    );
    assert_eq!(
        suggest(
            i,
            crate::profiles::TOUCH_PRO_PROFILE,
            &[(quit, "/user/hand/left/input/menu/click")]
        ),
        R::ERROR_PATH_UNSUPPORTED
    );
    assert_eq!(
        suggest(
            i,
            "/interaction_profiles/acme/wand",
            &[(quit, "/user/hand/left/input/menu/click")]
        ),
        R::ERROR_PATH_UNSUPPORTED
    );
    assert_eq!(unsafe { crate::destroy_instance(i) }, R::SUCCESS);
}

#[test]
fn a_session_without_a_frame_loop_plays_one_sample_per_sync() {
    use xr::Result as R;
    use xr::SessionState as S;
    let without = instance(&[HEADLESS_EXT]);
    assert_eq!(
        now(without),
        Err(R::ERROR_FUNCTION_UNSUPPORTED),
        "XR_KHR_convert_timespec_time not enabled"
    );
    let i = instance(&[HEADLESS_EXT, crate::TIMESPEC_EXT]);
    let set = action_set(i);
    let s = headless_session(i);
    let info = xr::SessionActionSetsAttachInfo {
        ty: xr::SessionActionSetsAttachInfo::TYPE,
        next: std::ptr::null(),
        count_action_sets: 1,
        action_sets: &set,
    };
    assert_eq!(unsafe { actions::attach_action_sets(s, &info) }, R::SUCCESS);
    assert_eq!(
        sync(s, set),
        R::SESSION_NOT_FOCUSED,
        "not running: nothing is played"
    );
    assert_eq!(begin(s), R::SUCCESS);
    let file = session_file();
    assert_eq!(
        now(i),
        Ok(file.frames[0].display_time_ns),
        "before the first sync: the first sample"
    );
    for f in &file.frames {
        assert_eq!(sync(s, set), R::SUCCESS);
        assert_eq!(
            now(i),
            Ok(f.display_time_ns),
            "each sync is the next sample"
        );
        assert_eq!(
            now(i),
            Ok(f.display_time_ns),
            "the clock stands still between syncs"
        );
    }
    assert_eq!(
        sync(s, set),
        R::SESSION_NOT_FOCUSED,
        "after the last sample"
    );
    assert_eq!(
        states(i),
        [
            S::IDLE,
            S::READY,
            S::SYNCHRONIZED,
            S::VISIBLE,
            S::FOCUSED,
            S::VISIBLE,
            S::SYNCHRONIZED,
            S::STOPPING
        ]
    );
    assert_eq!(unsafe { end_session(s) }, R::SUCCESS);
    for inst in [i, without] {
        assert_eq!(unsafe { crate::destroy_instance(inst) }, R::SUCCESS);
    }
}
