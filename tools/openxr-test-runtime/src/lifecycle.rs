//! Sessions and frames: creating and destroying sessions, the session state machine, the frame
//! loop's call order, events, and the runtime's clock (`XR_KHR_convert_timespec_time`).
//!
//! The state machine is the specification's: IDLE → READY at creation; SYNCHRONIZED → VISIBLE →
//! FOCUSED at `xrBeginSession`; on the file's end or `xrRequestExitSession`, back down through
//! VISIBLE and SYNCHRONIZED to STOPPING; IDLE → EXITING at `xrEndSession`. Every call-order rule
//! of the frame loop and of the session is enforced with the code the specification gives:
//! frame calls of a session that is not running (`XR_ERROR_SESSION_NOT_RUNNING`),
//! `xrBeginFrame` without a waited frame and `xrEndFrame` without a begun frame
//! (`XR_ERROR_CALL_ORDER_INVALID`, headless sessions included), a begun frame begun again
//! (`XR_FRAME_DISCARDED`), `xrBeginSession` of a running session or one not READY
//! (`XR_ERROR_SESSION_RUNNING`, `XR_ERROR_SESSION_NOT_READY`), `xrEndSession` of a session not
//! running or not STOPPING (`XR_ERROR_SESSION_NOT_RUNNING`, `XR_ERROR_SESSION_NOT_STOPPING`).
//! One rule differs by necessity: the specification makes a second `xrWaitFrame` before the
//! waited frame is begun *block* until another thread begins it; this runtime serves one thread
//! and would never wake, so it answers `XR_ERROR_CALL_ORDER_INVALID` instead.
//!
//! The clock. The runtime's time is the session file's: a session stands on one sample at a
//! time, and its time is that sample's display time. What moves it on is the session's first
//! use: `xrWaitFrame` (one sample per waited frame, the frame loop of a session that renders),
//! or, in a headless session that never waits, `xrSyncActions` (one sample per sync, while
//! FOCUSED: a session without a frame loop, as Monado's headless sessions must be run).
//! `xrConvertTimespecTimeToTimeKHR` returns the time the session stands on, whatever the instant
//! given: the clock stands still between samples. After the last sample the session goes to
//! STOPPING.

use std::collections::BTreeMap;

use openxr_sys as xr;
use openxr_sys::Handle as _;

use crate::{vulkan, with_rt, Event, Inst, Runtime, Sess, SYSTEM_ID, TIMESPEC_EXT};

/// What moves a session from one sample of its file to the next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Clock {
    /// Nothing yet.
    Unset,
    /// `xrWaitFrame`.
    Frames,
    /// `xrSyncActions` (headless sessions without a frame loop).
    Syncs,
}

pub(crate) fn queue_state(
    inst: &mut Inst,
    sess: &mut Sess,
    session: u64,
    state: xr::SessionState,
    time_ns: i64,
) {
    sess.state = state;
    inst.events.push_back(Event::State {
        session,
        state,
        time_ns,
    });
}

/// Takes a running session down to STOPPING through the states between (once).
fn stop(inst: &mut Inst, sess: &mut Sess, session: u64, time_ns: i64) {
    if sess.stop_queued {
        return;
    }
    sess.stop_queued = true;
    if sess.state == xr::SessionState::FOCUSED {
        queue_state(inst, sess, session, xr::SessionState::VISIBLE, time_ns);
    }
    if sess.state == xr::SessionState::VISIBLE {
        queue_state(inst, sess, session, xr::SessionState::SYNCHRONIZED, time_ns);
    }
    queue_state(inst, sess, session, xr::SessionState::STOPPING, time_ns);
}

fn last_time(inst: &Inst) -> i64 {
    inst.file.frames.last().map_or(0, |f| f.display_time_ns)
}

pub(crate) unsafe extern "system" fn create_session(
    instance: xr::Instance,
    info: *const xr::SessionCreateInfo,
    out: *mut xr::Session,
) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let i = instance.into_raw();
        let h = rt.handle();
        let inst = get_mut!(rt.instances, i);
        check!(info.system_id.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        // a Vulkan binding (XR_KHR_vulkan_enable2), or none with XR_MND_headless
        let gfx = match unsafe { vulkan::find_binding(info.next) } {
            Some(b) => {
                check!(inst.vulkan, ERROR_GRAPHICS_DEVICE_INVALID);
                check!(
                    inst.requirements_queried,
                    ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING
                );
                match vulkan::bind(inst, &b) {
                    Ok(g) => Some(g),
                    Err(e) => return e,
                }
            }
            None => {
                check!(
                    info.next.is_null() && inst.headless,
                    ERROR_GRAPHICS_DEVICE_INVALID
                );
                None
            }
        };
        let mut sess = Sess {
            instance: i,
            state: xr::SessionState::UNKNOWN,
            running: false,
            next_frame: 0,
            current: None,
            clock: Clock::Unset,
            waited: false,
            attached: Vec::new(),
            bound: BTreeMap::new(),
            synced: BTreeMap::new(),
            stop_queued: false,
            gfx,
            begun: false,
            frames_ended: 0,
        };
        queue_state(inst, &mut sess, h, xr::SessionState::IDLE, 0);
        queue_state(inst, &mut sess, h, xr::SessionState::READY, 0);
        rt.sessions.insert(h, sess);
        unsafe { *out = xr::Session::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn destroy_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        check!(rt.sessions.contains_key(&s), ERROR_HANDLE_INVALID);
        vulkan::destroy_swapchains_of(rt, s);
        rt.sessions.remove(&s);
        rt.spaces.retain(|_, sp| sp.session != s);
        for inst in rt.instances.values_mut() {
            inst.events.retain(|e| !matches!(e, Event::State { session, .. } | Event::ProfileChanged { session } if *session == s));
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn begin_session(
    session: xr::Session,
    info: *const xr::SessionBeginInfo,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let view = unsafe { (*info).primary_view_configuration_type };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(!sess.running, ERROR_SESSION_RUNNING);
        check!(
            sess.state == xr::SessionState::READY,
            ERROR_SESSION_NOT_READY
        );
        // a headless session ignores the view configuration (XR_MND_headless)
        if sess.gfx.is_some() {
            check!(
                view == xr::ViewConfigurationType::PRIMARY_STEREO,
                ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED
            );
        }
        sess.running = true;
        let inst = get_mut!(rt.instances, sess.instance);
        let t0 = inst.file.frames.first().map_or(0, |f| f.display_time_ns);
        for st in [
            xr::SessionState::SYNCHRONIZED,
            xr::SessionState::VISIBLE,
            xr::SessionState::FOCUSED,
        ] {
            queue_state(inst, sess, s, st, t0);
        }
        if inst.file.frames.is_empty() {
            stop(inst, sess, s, t0);
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn end_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(
            sess.state == xr::SessionState::STOPPING,
            ERROR_SESSION_NOT_STOPPING
        );
        sess.running = false;
        sess.waited = false;
        sess.begun = false;
        let inst = get_mut!(rt.instances, sess.instance);
        let t = last_time(inst);
        queue_state(inst, sess, s, xr::SessionState::IDLE, t);
        queue_state(inst, sess, s, xr::SessionState::EXITING, t);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn request_exit_session(session: xr::Session) -> xr::Result {
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        let inst = get_mut!(rt.instances, sess.instance);
        let t = inst.clock_ns.unwrap_or(0);
        stop(inst, sess, s, t);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn poll_event(
    instance: xr::Instance,
    buffer: *mut xr::EventDataBuffer,
) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        let Some(ev) = inst.events.pop_front() else {
            return xr::Result::EVENT_UNAVAILABLE;
        };
        match ev {
            Event::State {
                session,
                state,
                time_ns,
            } => {
                let e = xr::EventDataSessionStateChanged {
                    ty: xr::StructureType::EVENT_DATA_SESSION_STATE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                    state,
                    time: xr::Time::from_nanos(time_ns),
                };
                unsafe { std::ptr::write(buffer.cast::<xr::EventDataSessionStateChanged>(), e) };
            }
            Event::ProfileChanged { session } => {
                let e = xr::EventDataInteractionProfileChanged {
                    ty: xr::StructureType::EVENT_DATA_INTERACTION_PROFILE_CHANGED,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                };
                unsafe {
                    std::ptr::write(buffer.cast::<xr::EventDataInteractionProfileChanged>(), e)
                };
            }
        }
        xr::Result::SUCCESS
    })
}

/// Moves the session to the file's next sample; past the end it keeps the clock going one
/// display period per step and returns `None`.
fn step(inst: &mut Inst, sess: &mut Sess) -> (i64, Option<usize>) {
    let file = &inst.file;
    let k = sess.next_frame;
    sess.next_frame += 1;
    let (t, current) = match file.frames.get(k) {
        Some(f) => (f.display_time_ns, Some(k)),
        None => (
            last_time(inst) + file.display_period_ns * (k + 1 - file.frames.len()) as i64,
            None,
        ),
    };
    sess.current = current;
    inst.clock_ns = Some(t);
    (t, current)
}

/// `xrSyncActions` of a FOCUSED headless session that has never waited for a frame: the next
/// sample; after the last one, the session goes to STOPPING.
pub(crate) fn step_on_sync(rt: &mut Runtime, s: u64) {
    let Some(sess) = rt.sessions.get_mut(&s) else {
        return;
    };
    if sess.state != xr::SessionState::FOCUSED || sess.gfx.is_some() || sess.clock == Clock::Frames
    {
        return;
    }
    sess.clock = Clock::Syncs;
    let Some(inst) = rt.instances.get_mut(&sess.instance) else {
        return;
    };
    if let (t, None) = step(inst, sess) {
        stop(inst, sess, s, t);
    }
}

pub(crate) unsafe extern "system" fn wait_frame(
    session: xr::Session,
    _info: *const xr::FrameWaitInfo,
    state: *mut xr::FrameState,
) -> xr::Result {
    check!(!state.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get_mut!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        // the specification blocks here until another thread begins the waited frame
        check!(!sess.waited, ERROR_CALL_ORDER_INVALID);
        let inst = get_mut!(rt.instances, sess.instance);
        let time_ns = if sess.clock == Clock::Syncs {
            inst.clock_ns.unwrap_or(1)
        } else {
            sess.clock = Clock::Frames;
            step(inst, sess).0
        };
        sess.waited = true;
        let st = unsafe { &mut *state };
        st.predicted_display_time = xr::Time::from_nanos(time_ns);
        st.predicted_display_period = xr::Duration::from_nanos(inst.file.display_period_ns);
        // a Vulkan session renders while VISIBLE or FOCUSED; a headless one never
        let visible = matches!(
            sess.state,
            xr::SessionState::VISIBLE | xr::SessionState::FOCUSED
        );
        st.should_render = (sess.gfx.is_some() && visible).into();
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn begin_frame(
    session: xr::Session,
    _info: *const xr::FrameBeginInfo,
) -> xr::Result {
    with_rt(|rt| {
        let sess = get_mut!(rt.sessions, session.into_raw());
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(sess.waited, ERROR_CALL_ORDER_INVALID);
        sess.waited = false;
        let discarded = sess.begun;
        sess.begun = true;
        if discarded {
            xr::Result::FRAME_DISCARDED
        } else {
            xr::Result::SUCCESS
        }
    })
}

pub(crate) unsafe extern "system" fn end_frame(
    session: xr::Session,
    info: *const xr::FrameEndInfo,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        check!(sess.running, ERROR_SESSION_NOT_RUNNING);
        check!(info.ty == xr::FrameEndInfo::TYPE, ERROR_VALIDATION_FAILURE);
        check!(sess.begun, ERROR_CALL_ORDER_INVALID);
        check!(info.display_time.as_nanos() > 0, ERROR_TIME_INVALID);
        check!(
            info.environment_blend_mode == xr::EnvironmentBlendMode::OPAQUE,
            ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED
        );
        let frame = sess.frames_ended;
        if sess.gfx.is_some() {
            let layers = match unsafe { vulkan::check_layers(rt, s, info) } {
                Ok(l) => l,
                Err(e) => return e,
            };
            let record = vulkan::CapturedFrame {
                frame,
                display_time_ns: info.display_time.as_nanos(),
                layers,
            };
            if let Err(e) = vulkan::record_frame(&record) {
                return e;
            }
        } else {
            // a headless session has no swapchain a layer could show
            check!(info.layer_count == 0, ERROR_LAYER_INVALID);
        }
        let sess = get_mut!(rt.sessions, s);
        sess.begun = false;
        sess.frames_ended += 1;
        let inst = get_mut!(rt.instances, sess.instance);
        if sess.next_frame >= inst.file.frames.len() {
            let t = last_time(inst);
            stop(inst, sess, s, t);
        }
        xr::Result::SUCCESS
    })
}

/// `xrConvertTimespecTimeToTimeKHR`: the time the instance's session stands on (the clock
/// stands still between samples; see the module docs), or the first sample's before any.
pub(crate) unsafe extern "system" fn convert_timespec_to_time(
    instance: xr::Instance,
    ts: *const libc::timespec,
    out: *mut xr::Time,
) -> xr::Result {
    check!(!ts.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let ts = unsafe { *ts };
    check!(
        ts.tv_sec >= 0 && (0..1_000_000_000).contains(&ts.tv_nsec),
        ERROR_TIME_INVALID
    );
    with_rt(|rt| {
        let inst = get!(rt.instances, instance.into_raw());
        check!(
            inst.extensions.iter().any(|e| e == TIMESPEC_EXT),
            ERROR_FUNCTION_UNSUPPORTED
        );
        let t = inst
            .clock_ns
            .or_else(|| inst.file.frames.first().map(|f| f.display_time_ns))
            .unwrap_or(1);
        unsafe { *out = xr::Time::from_nanos(t) };
        xr::Result::SUCCESS
    })
}

/// `xrConvertTimeToTimespecTimeKHR`: the recorded clock read as a monotonic instant.
pub(crate) unsafe extern "system" fn convert_time_to_timespec(
    instance: xr::Instance,
    time: xr::Time,
    out: *mut libc::timespec,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    check!(time.as_nanos() > 0, ERROR_TIME_INVALID);
    with_rt(|rt| {
        let inst = get!(rt.instances, instance.into_raw());
        check!(
            inst.extensions.iter().any(|e| e == TIMESPEC_EXT),
            ERROR_FUNCTION_UNSUPPORTED
        );
        let ns = time.as_nanos();
        unsafe {
            (*out).tv_sec = (ns / 1_000_000_000) as libc::time_t;
            (*out).tv_nsec = (ns % 1_000_000_000) as libc::c_long;
        }
        xr::Result::SUCCESS
    })
}

#[cfg(test)]
mod tests;
