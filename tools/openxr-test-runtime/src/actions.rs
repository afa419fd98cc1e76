//! The action system: action sets and actions, suggested bindings (checked against every
//! interaction profile the specification defines, [`crate::profiles`]), attaching, syncing,
//! action states, haptics, and the sources bound to an action. The profile the session file
//! names is the one "connected": only its bindings are played from the file.

use std::collections::BTreeMap;
use std::ffi::c_char;

use openxr_sys as xr;
use openxr_sys::Handle as _;

use crate::session_file::HandSample;
use crate::{
    fixed_str, focused, path_str, subaction_hand, two_call, with_rt, ASet, Act, Event, Runtime,
    Src, Val,
};

fn hand_of(path: &str) -> Option<(usize, &str)> {
    if let Some(r) = path.strip_prefix("/user/hand/left") {
        Some((0, r))
    } else {
        path.strip_prefix("/user/hand/right").map(|r| (1, r))
    }
}

/// What the file plays on a binding of the played profile `profile`, or `None` if the profile
/// has no such path. The inputs the file records map by name (trigger, squeeze, A/X, B/Y,
/// thumbstick, its click, menu; select on the simple controller); the Index controller has no
/// menu button, so its system button plays the file's menu; every other input of the profile
/// is bound and at rest.
pub(crate) fn source_for(profile: &str, binding: &str) -> Option<(usize, Src)> {
    let p = crate::profiles::profile(profile)?;
    if !p.has(binding) {
        return None;
    }
    let (hand, rest) = hand_of(binding)?;
    if rest.starts_with("/output/") {
        return Some((hand, Src::Haptic));
    }
    let input = rest.strip_prefix("/input/")?;
    let (id, component) = input.split_once('/').unwrap_or((input, ""));
    let index = profile == crate::profiles::INDEX_PROFILE;
    let src = match (id, component) {
        ("trigger", "" | "value" | "click") => Src::Trigger,
        ("squeeze", "" | "value" | "click" | "force") => Src::Squeeze,
        ("select", _) => Src::Select,
        ("a" | "x", "" | "click") => Src::Primary,
        ("b" | "y", "" | "click") => Src::Secondary,
        ("thumbstick", "") => Src::Stick,
        ("thumbstick", "x") => Src::StickAxis(0),
        ("thumbstick", "y") => Src::StickAxis(1),
        ("thumbstick", "click") => Src::StickClick,
        ("menu", "" | "click") => Src::Menu,
        ("system", "" | "click") if index => Src::Menu,
        ("aim", _) => Src::Aim,
        ("grip", _) => Src::Grip,
        _ => Src::Rest,
    };
    Some((hand, src))
}

/// Whether an action of type `ty` can read `src`. A mismatch is no error (the specification
/// lets the runtime ignore such a suggestion); the binding is just never made.
pub(crate) fn fits(ty: xr::ActionType, src: Src, binding: &str) -> bool {
    // the two-axis parents (thumbstick, trackpad) are the only vector sources
    let parent = !binding.ends_with("/x")
        && !binding.ends_with("/y")
        && (binding.ends_with("/thumbstick") || binding.ends_with("/trackpad"));
    match ty {
        xr::ActionType::BOOLEAN_INPUT | xr::ActionType::FLOAT_INPUT => {
            !parent && !matches!(src, Src::Stick | Src::Aim | Src::Grip | Src::Haptic)
        }
        xr::ActionType::VECTOR2F_INPUT => parent,
        xr::ActionType::POSE_INPUT => matches!(src, Src::Aim | Src::Grip),
        xr::ActionType::VIBRATION_OUTPUT => src == Src::Haptic,
        _ => false,
    }
}

/// A source's value as the action type reads it. Floats read as booleans at 0.5.
pub(crate) fn value(ty: xr::ActionType, src: Src, h: &HandSample) -> Val {
    let f = match src {
        Src::Trigger => h.trigger,
        Src::Squeeze => h.squeeze,
        Src::Select => f32::from(u8::from(h.trigger >= 0.5)),
        Src::Primary => f32::from(u8::from(h.primary)),
        Src::Secondary => f32::from(u8::from(h.secondary)),
        Src::StickClick => f32::from(u8::from(h.thumbstick_click)),
        Src::Menu => f32::from(u8::from(h.menu)),
        Src::StickAxis(k) => h.thumbstick[k.min(1)],
        Src::Rest => 0.0,
        Src::Stick if ty == xr::ActionType::VECTOR2F_INPUT => return Val::V(h.thumbstick),
        Src::Stick | Src::Haptic => return Val::V([0.0; 2]),
        Src::Aim | Src::Grip => return Val::Pose,
    };
    if ty == xr::ActionType::VECTOR2F_INPUT {
        Val::V([0.0; 2])
    } else if ty == xr::ActionType::BOOLEAN_INPUT {
        Val::B(f >= 0.5)
    } else {
        Val::F(f)
    }
}

pub(crate) fn combine(a: Val, b: Val) -> Val {
    match (a, b) {
        (Val::B(x), Val::B(y)) => Val::B(x || y),
        (Val::F(x), Val::F(y)) => Val::F(if y.abs() > x.abs() { y } else { x }),
        (Val::V(x), Val::V(y)) => Val::V(if y[0].hypot(y[1]) > x[0].hypot(x[1]) {
            y
        } else {
            x
        }),
        (a, _) => a,
    }
}

pub(crate) fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"-_.".contains(&b))
}

pub(crate) unsafe extern "system" fn create_action_set(
    instance: xr::Instance,
    info: *const xr::ActionSetCreateInfo,
    out: *mut xr::ActionSet,
) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let Some(name) = (unsafe { fixed_str(&(*info).action_set_name) }) else {
        return xr::Result::ERROR_NAME_INVALID;
    };
    check!(valid_name(&name), ERROR_PATH_FORMAT_INVALID);
    with_rt(|rt| {
        let i = instance.into_raw();
        check!(rt.instances.contains_key(&i), ERROR_HANDLE_INVALID);
        let h = rt.handle();
        rt.sets.insert(
            h,
            ASet {
                instance: i,
                attached: false,
            },
        );
        unsafe { *out = xr::ActionSet::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn destroy_action_set(set: xr::ActionSet) -> xr::Result {
    with_rt(|rt| {
        let s = set.into_raw();
        check!(rt.sets.remove(&s).is_some(), ERROR_HANDLE_INVALID);
        rt.actions.retain(|_, a| a.set != s);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn create_action(
    set: xr::ActionSet,
    info: *const xr::ActionCreateInfo,
    out: *mut xr::Action,
) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let Some(name) = (unsafe { fixed_str(&info.action_name) }) else {
        return xr::Result::ERROR_NAME_INVALID;
    };
    check!(valid_name(&name), ERROR_PATH_FORMAT_INVALID);
    let subs: Vec<xr::Path> = (0..info.count_subaction_paths as usize)
        .map(|k| unsafe { *info.subaction_paths.add(k) })
        .collect();
    with_rt(|rt| {
        let s = set.into_raw();
        let aset = get!(rt.sets, s);
        check!(!aset.attached, ERROR_ACTIONSETS_ALREADY_ATTACHED);
        let inst = get!(rt.instances, aset.instance);
        let mut hands = Vec::new();
        for p in &subs {
            match subaction_hand(inst, *p) {
                Ok(Some(h)) => hands.push(h),
                Ok(None) => return xr::Result::ERROR_PATH_INVALID,
                Err(e) => return e,
            }
        }
        if hands.is_empty() {
            hands = vec![0, 1];
        }
        let h = rt.handle();
        rt.actions.insert(
            h,
            Act {
                set: s,
                ty: info.action_type,
                hands,
            },
        );
        unsafe { *out = xr::Action::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn destroy_action(action: xr::Action) -> xr::Result {
    with_rt(|rt| {
        check!(
            rt.actions.remove(&action.into_raw()).is_some(),
            ERROR_HANDLE_INVALID
        );
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn suggest_bindings(
    instance: xr::Instance,
    info: *const xr::InteractionProfileSuggestedBinding,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let pairs: Vec<xr::ActionSuggestedBinding> = (0..info.count_suggested_bindings as usize)
        .map(|k| unsafe { *info.suggested_bindings.add(k) })
        .collect();
    with_rt(|rt| {
        let i = instance.into_raw();
        let inst = get!(rt.instances, i);
        let Some(profile) = path_str(inst, info.interaction_profile) else {
            return xr::Result::ERROR_PATH_INVALID;
        };
        // every profile of the specification; an extension's only when the app enabled it
        let Some(known) = crate::profiles::profile(profile) else {
            return xr::Result::ERROR_PATH_UNSUPPORTED;
        };
        check!(
            known
                .extension
                .is_none_or(|e| inst.extensions.iter().any(|x| x == e)),
            ERROR_PATH_UNSUPPORTED
        );
        let mut list = Vec::new();
        for b in &pairs {
            let action = get!(rt.actions, b.action.into_raw());
            let set = get!(rt.sets, action.set);
            check!(set.instance == i, ERROR_HANDLE_INVALID);
            check!(!set.attached, ERROR_ACTIONSETS_ALREADY_ATTACHED);
            let Some(path) = path_str(inst, b.binding) else {
                return xr::Result::ERROR_PATH_INVALID;
            };
            check!(known.has(path), ERROR_PATH_UNSUPPORTED);
            list.push((b.action.into_raw(), b.binding.into_raw()));
        }
        let key = info.interaction_profile.into_raw();
        let inst = get_mut!(rt.instances, i);
        inst.suggested.insert(key, list);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn attach_action_sets(
    session: xr::Session,
    info: *const xr::SessionActionSetsAttachInfo,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let sets: Vec<u64> = (0..info.count_action_sets as usize)
        .map(|k| unsafe { (*info.action_sets.add(k)).into_raw() })
        .collect();
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        check!(sess.attached.is_empty(), ERROR_ACTIONSETS_ALREADY_ATTACHED);
        let inst = get!(rt.instances, sess.instance);
        // bind the suggestions for this runtime's profile
        let mut bound: BTreeMap<u64, Vec<(usize, Src, u64)>> = BTreeMap::new();
        let profile = inst.file.interaction_profile.clone();
        let key = inst
            .paths
            .iter()
            .position(|p| *p == profile)
            .map(|k| k as u64 + 1);
        if let Some(list) = key.and_then(|k| inst.suggested.get(&k)) {
            for (action, binding) in list {
                let Some(act) = rt.actions.get(action) else {
                    continue;
                };
                if !sets.contains(&act.set) {
                    continue;
                }
                let Some(path) = path_str(inst, xr::Path::from_raw(*binding)) else {
                    continue;
                };
                if let Some((hand, src)) = source_for(&profile, path) {
                    if act.hands.contains(&hand) && fits(act.ty, src, path) {
                        bound
                            .entry(*action)
                            .or_default()
                            .push((hand, src, *binding));
                    }
                }
            }
        }
        for set in &sets {
            check!(
                rt.sets
                    .get(set)
                    .is_some_and(|a| a.instance == sess.instance),
                ERROR_HANDLE_INVALID
            );
        }
        for set in &sets {
            if let Some(a) = rt.sets.get_mut(set) {
                a.attached = true;
            }
        }
        let any_bound = !bound.is_empty();
        let inst = get_mut!(rt.instances, sess.instance);
        if any_bound {
            inst.events.push_back(Event::ProfileChanged { session: s });
        }
        let sess = get_mut!(rt.sessions, s);
        sess.attached = sets;
        sess.bound = bound;
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn get_current_interaction_profile(
    session: xr::Session,
    top: xr::Path,
    out: *mut xr::InteractionProfileState,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        check!(!sess.attached.is_empty(), ERROR_ACTIONSET_NOT_ATTACHED);
        let inst = get!(rt.instances, sess.instance);
        match subaction_hand(inst, top) {
            Ok(Some(_)) => {}
            Ok(None) => return xr::Result::ERROR_PATH_INVALID,
            Err(e) => return e,
        }
        let profile = &inst.file.interaction_profile;
        let id = inst
            .paths
            .iter()
            .position(|p| p == profile)
            .map_or(0, |k| k as u64 + 1);
        let path = if sess.bound.is_empty() {
            xr::Path::NULL
        } else {
            xr::Path::from_raw(id)
        };
        unsafe { (*out).interaction_profile = path };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn sync_actions(
    session: xr::Session,
    info: *const xr::ActionsSyncInfo,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let active: Vec<u64> = (0..info.count_active_action_sets as usize)
        .map(|k| unsafe { (*info.active_action_sets.add(k)).action_set.into_raw() })
        .collect();
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        check!(!sess.attached.is_empty(), ERROR_ACTIONSET_NOT_ATTACHED);
        for a in &active {
            check!(sess.attached.contains(a), ERROR_ACTIONSET_NOT_ATTACHED);
        }
        // a session without a frame loop: each sync is the next sample of the file
        crate::lifecycle::step_on_sync(rt, s);
        let sess = get!(rt.sessions, s);
        let inst = get!(rt.instances, sess.instance);
        let frame = sess.current.and_then(|k| inst.file.frames.get(k)).copied();
        let focused = focused(sess);
        let mut synced = sess.synced.clone();
        for (action, binds) in &sess.bound {
            let Some(act) = rt.actions.get(action) else {
                continue;
            };
            let slot = synced.entry(*action).or_default();
            for (h, st) in slot.iter_mut().enumerate() {
                let v = match (&frame, focused && active.contains(&act.set)) {
                    (Some(f), true) => binds
                        .iter()
                        .filter(|(bh, _, _)| *bh == h)
                        .map(|(_, src, _)| value(act.ty, *src, &f.hands[h]))
                        .reduce(combine),
                    _ => None,
                };
                let prev = st.value;
                st.changed = prev.is_some() && v.is_some() && prev != v;
                if st.changed {
                    st.last_change_ns = frame.map_or(0, |f| f.display_time_ns);
                }
                st.value = v;
            }
        }
        let sess = get_mut!(rt.sessions, s);
        sess.synced = synced;
        if !focused {
            return xr::Result::SESSION_NOT_FOCUSED;
        }
        xr::Result::SUCCESS
    })
}

/// The synced state of an action for a subaction path: (value, changed, last change, active).
pub(crate) fn action_state(
    rt: &Runtime,
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    ty: xr::ActionType,
) -> Result<Option<(Val, bool, i64)>, xr::Result> {
    if info.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    let info = unsafe { &*info };
    let sess = rt
        .sessions
        .get(&session.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let act = rt
        .actions
        .get(&info.action.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if act.ty != ty {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    if !sess.attached.contains(&act.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let inst = rt
        .instances
        .get(&sess.instance)
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let hands: Vec<usize> = match subaction_hand(inst, info.subaction_path)? {
        Some(h) if act.hands.contains(&h) => vec![h],
        Some(_) => return Err(xr::Result::ERROR_PATH_UNSUPPORTED),
        None => act.hands.clone(),
    };
    let Some(slots) = sess.synced.get(&info.action.into_raw()) else {
        return Ok(None);
    };
    let mut out: Option<(Val, bool, i64)> = None;
    for h in hands {
        let s = slots[h];
        if let Some(v) = s.value {
            out = Some(match out {
                None => (v, s.changed, s.last_change_ns),
                Some((w, c, t)) => (combine(w, v), c || s.changed, t.max(s.last_change_ns)),
            });
        }
    }
    Ok(out)
}

pub(crate) unsafe extern "system" fn get_action_state_boolean(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateBoolean,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(
        |rt| match action_state(rt, session, info, xr::ActionType::BOOLEAN_INPUT) {
            Err(e) => e,
            Ok(st) => {
                let o = unsafe { &mut *out };
                let (v, c, t, a) = match st {
                    Some((Val::B(v), c, t)) => (v, c, t, true),
                    _ => (false, false, 0, false),
                };
                o.current_state = v.into();
                o.changed_since_last_sync = c.into();
                o.last_change_time = xr::Time::from_nanos(t);
                o.is_active = a.into();
                xr::Result::SUCCESS
            }
        },
    )
}

pub(crate) unsafe extern "system" fn get_action_state_float(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateFloat,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(
        |rt| match action_state(rt, session, info, xr::ActionType::FLOAT_INPUT) {
            Err(e) => e,
            Ok(st) => {
                let o = unsafe { &mut *out };
                let (v, c, t, a) = match st {
                    Some((Val::F(v), c, t)) => (v, c, t, true),
                    _ => (0.0, false, 0, false),
                };
                o.current_state = v;
                o.changed_since_last_sync = c.into();
                o.last_change_time = xr::Time::from_nanos(t);
                o.is_active = a.into();
                xr::Result::SUCCESS
            }
        },
    )
}

pub(crate) unsafe extern "system" fn get_action_state_vector2f(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStateVector2f,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(
        |rt| match action_state(rt, session, info, xr::ActionType::VECTOR2F_INPUT) {
            Err(e) => e,
            Ok(st) => {
                let o = unsafe { &mut *out };
                let (v, c, t, a) = match st {
                    Some((Val::V(v), c, t)) => (v, c, t, true),
                    _ => ([0.0; 2], false, 0, false),
                };
                o.current_state = xr::Vector2f { x: v[0], y: v[1] };
                o.changed_since_last_sync = c.into();
                o.last_change_time = xr::Time::from_nanos(t);
                o.is_active = a.into();
                xr::Result::SUCCESS
            }
        },
    )
}

pub(crate) unsafe extern "system" fn get_action_state_pose(
    session: xr::Session,
    info: *const xr::ActionStateGetInfo,
    out: *mut xr::ActionStatePose,
) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(
        |rt| match action_state(rt, session, info, xr::ActionType::POSE_INPUT) {
            Err(e) => e,
            Ok(st) => {
                unsafe { (*out).is_active = st.is_some().into() };
                xr::Result::SUCCESS
            }
        },
    )
}

/// The session's output action (checked as `xrApplyHapticFeedback` checks it).
fn haptic_action(
    rt: &Runtime,
    session: xr::Session,
    info: *const xr::HapticActionInfo,
) -> Result<bool, xr::Result> {
    if info.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    let info = unsafe { &*info };
    let sess = rt
        .sessions
        .get(&session.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let act = rt
        .actions
        .get(&info.action.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if act.ty != xr::ActionType::VIBRATION_OUTPUT {
        return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
    }
    if !sess.attached.contains(&act.set) {
        return Err(xr::Result::ERROR_ACTIONSET_NOT_ATTACHED);
    }
    let inst = rt
        .instances
        .get(&sess.instance)
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if let Some(h) = subaction_hand(inst, info.subaction_path)? {
        if !act.hands.contains(&h) {
            return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
        }
    }
    Ok(focused(sess))
}

/// Haptics: checked, and felt by no one (the file's controllers have no motors).
pub(crate) unsafe extern "system" fn apply_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
    feedback: *const xr::HapticBaseHeader,
) -> xr::Result {
    check!(!feedback.is_null(), ERROR_VALIDATION_FAILURE);
    check!(
        unsafe { (*feedback).ty } == xr::StructureType::HAPTIC_VIBRATION,
        ERROR_VALIDATION_FAILURE
    );
    with_rt(|rt| match haptic_action(rt, session, info) {
        Err(e) => e,
        Ok(true) => xr::Result::SUCCESS,
        Ok(false) => xr::Result::SESSION_NOT_FOCUSED,
    })
}

pub(crate) unsafe extern "system" fn stop_haptic_feedback(
    session: xr::Session,
    info: *const xr::HapticActionInfo,
) -> xr::Result {
    with_rt(|rt| match haptic_action(rt, session, info) {
        Err(e) => e,
        Ok(true) => xr::Result::SUCCESS,
        Ok(false) => xr::Result::SESSION_NOT_FOCUSED,
    })
}

/// The binding paths of the played profile an action is bound to (the sources it reads).
pub(crate) unsafe extern "system" fn enumerate_bound_sources(
    session: xr::Session,
    info: *const xr::BoundSourcesForActionEnumerateInfo,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::Path,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let action = unsafe { (*info).action.into_raw() };
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        let act = get!(rt.actions, action);
        check!(
            sess.attached.contains(&act.set),
            ERROR_ACTIONSET_NOT_ATTACHED
        );
        let paths: Vec<xr::Path> = sess
            .bound
            .get(&action)
            .map(|b| b.iter().map(|(_, _, p)| xr::Path::from_raw(*p)).collect())
            .unwrap_or_default();
        unsafe { two_call(&paths, capacity, count, out) }
    })
}

/// A source's name for people: the components asked for, from its path
/// (`/user/hand/left/input/trigger/value` → "Left Hand Touch Controller Trigger").
pub(crate) unsafe extern "system" fn get_input_source_localized_name(
    session: xr::Session,
    info: *const xr::InputSourceLocalizedNameGetInfo,
    capacity: u32,
    count: *mut u32,
    buffer: *mut c_char,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let which = info.which_components;
    check!(!which.is_empty(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        check!(!sess.attached.is_empty(), ERROR_ACTIONSET_NOT_ATTACHED);
        let inst = get!(rt.instances, sess.instance);
        let Some(path) = path_str(inst, info.source_path) else {
            return xr::Result::ERROR_PATH_INVALID;
        };
        let mut words = Vec::new();
        if which.contains(xr::InputSourceLocalizedNameFlags::USER_PATH) {
            words.push(
                if path.starts_with("/user/hand/left") {
                    "Left Hand"
                } else {
                    "Right Hand"
                }
                .to_string(),
            );
        }
        if which.contains(xr::InputSourceLocalizedNameFlags::INTERACTION_PROFILE) {
            let p = inst
                .file
                .interaction_profile
                .rsplit('/')
                .next()
                .unwrap_or_default();
            words.push(p.replace('_', " "));
        }
        if which.contains(xr::InputSourceLocalizedNameFlags::COMPONENT) {
            let component = path
                .split_once("/input/")
                .or_else(|| path.split_once("/output/"))
                .map_or(path, |(_, c)| c);
            words.push(component.replace('/', " "));
        }
        let mut bytes: Vec<c_char> = words.join(" ").bytes().map(|b| b as c_char).collect();
        bytes.push(0);
        unsafe { two_call(&bytes, capacity, count, buffer) }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profiles::INDEX_PROFILE;
    use crate::session_file::{SIMPLE_PROFILE, TOUCH_PROFILE};

    #[test]
    fn bindings_follow_the_profiles() {
        let t = TOUCH_PROFILE;
        assert_eq!(
            source_for(t, "/user/hand/right/input/a/click"),
            Some((1, Src::Primary))
        );
        assert_eq!(source_for(t, "/user/hand/left/input/a/click"), None);
        assert_eq!(
            source_for(t, "/user/hand/left/input/menu/click"),
            Some((0, Src::Menu))
        );
        assert_eq!(source_for(t, "/user/hand/right/input/menu/click"), None);
        assert_eq!(
            source_for(t, "/user/hand/right/input/thumbstick/x"),
            Some((1, Src::StickAxis(0)))
        );
        assert_eq!(
            source_for(t, "/user/hand/right/input/thumbrest/touch"),
            Some((1, Src::Rest))
        );
        assert_eq!(
            source_for(t, "/user/hand/right/output/haptic"),
            Some((1, Src::Haptic))
        );
        assert_eq!(
            source_for(SIMPLE_PROFILE, "/user/hand/right/input/select/click"),
            Some((1, Src::Select))
        );
        assert_eq!(
            source_for(SIMPLE_PROFILE, "/user/hand/right/input/trigger/value"),
            None
        );
        // the Index controller: A and B on both hands, its system button plays the menu
        assert_eq!(
            source_for(INDEX_PROFILE, "/user/hand/left/input/a/click"),
            Some((0, Src::Primary))
        );
        assert_eq!(
            source_for(INDEX_PROFILE, "/user/hand/left/input/system/click"),
            Some((0, Src::Menu))
        );
        assert_eq!(
            source_for(INDEX_PROFILE, "/user/hand/left/input/squeeze/force"),
            Some((0, Src::Squeeze))
        );
        assert!(crate::valid_path("/user/hand/left/input/aim/pose"));
        assert!(
            !crate::valid_path("/user/hand/left/")
                && !crate::valid_path("user")
                && !crate::valid_path("/User")
        );
    }

    #[test]
    fn action_types_fit_their_sources() {
        let v = xr::ActionType::VECTOR2F_INPUT;
        assert!(fits(v, Src::Stick, "/user/hand/left/input/thumbstick"));
        assert!(fits(v, Src::Rest, "/user/hand/left/input/trackpad"));
        assert!(!fits(
            v,
            Src::StickAxis(0),
            "/user/hand/left/input/thumbstick/x"
        ));
        assert!(fits(
            xr::ActionType::FLOAT_INPUT,
            Src::StickAxis(0),
            "/user/hand/left/input/thumbstick/x"
        ));
        assert!(!fits(
            xr::ActionType::FLOAT_INPUT,
            Src::Stick,
            "/user/hand/left/input/thumbstick"
        ));
        assert!(fits(
            xr::ActionType::VIBRATION_OUTPUT,
            Src::Haptic,
            "/user/hand/left/output/haptic"
        ));
        assert!(!fits(
            xr::ActionType::POSE_INPUT,
            Src::Trigger,
            "/user/hand/left/input/trigger/value"
        ));
    }
}
