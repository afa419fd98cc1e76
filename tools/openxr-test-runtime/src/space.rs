//! Reference and action spaces: which reference spaces are offered, creating spaces, and
//! `xrLocateSpace` (poses from the session file, composed in stage space).

use super::*;

pub(crate) fn ref_space_name(t: xr::ReferenceSpaceType) -> &'static str {
    match t {
        xr::ReferenceSpaceType::VIEW => "VIEW",
        xr::ReferenceSpaceType::LOCAL => "LOCAL",
        xr::ReferenceSpaceType::STAGE => "STAGE",
        _ => "",
    }
}

pub(crate) fn offered_spaces(file: &SessionFile) -> Vec<xr::ReferenceSpaceType> {
    [xr::ReferenceSpaceType::VIEW, xr::ReferenceSpaceType::LOCAL, xr::ReferenceSpaceType::STAGE]
        .into_iter()
        .filter(|t| file.reference_spaces.iter().any(|s| s == ref_space_name(*t)))
        .collect()
}

pub(crate) unsafe extern "system" fn enumerate_reference_spaces(session: xr::Session, capacity: u32, count: *mut u32, out: *mut xr::ReferenceSpaceType) -> xr::Result {
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        let inst = get!(rt.instances, sess.instance);
        unsafe { two_call(&offered_spaces(&inst.file), capacity, count, out) }
    })
}

pub(crate) unsafe extern "system" fn create_reference_space(session: xr::Session, info: *const xr::ReferenceSpaceCreateInfo, out: *mut xr::Space) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        let inst = get!(rt.instances, sess.instance);
        check!(offered_spaces(&inst.file).contains(&info.reference_space_type), ERROR_REFERENCE_SPACE_UNSUPPORTED);
        let h = rt.handle();
        rt.spaces.insert(h, Spc { session: s, kind: SpaceKind::Ref(info.reference_space_type), pose: from_posef(&info.pose_in_reference_space) });
        unsafe { *out = xr::Space::from_raw(h) };
        xr::Result::SUCCESS
    })
}

/// The play area's bounds: unknown (`XR_SPACE_BOUNDS_UNAVAILABLE`, extent zero), as a runtime
/// without a configured boundary answers.
pub(crate) unsafe extern "system" fn get_reference_space_bounds_rect(session: xr::Session, ty: xr::ReferenceSpaceType, bounds: *mut xr::Extent2Df) -> xr::Result {
    check!(!bounds.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        let inst = get!(rt.instances, sess.instance);
        check!(offered_spaces(&inst.file).contains(&ty), ERROR_REFERENCE_SPACE_UNSUPPORTED);
        unsafe { *bounds = xr::Extent2Df { width: 0.0, height: 0.0 } };
        xr::Result::SPACE_BOUNDS_UNAVAILABLE
    })
}

pub(crate) fn subaction_hand(inst: &Inst, p: xr::Path) -> Result<Option<usize>, xr::Result> {
    if p == xr::Path::NULL {
        return Ok(None);
    }
    match path_str(inst, p) {
        Some("/user/hand/left") => Ok(Some(0)),
        Some("/user/hand/right") => Ok(Some(1)),
        Some(_) => Err(xr::Result::ERROR_PATH_UNSUPPORTED),
        None => Err(xr::Result::ERROR_PATH_INVALID),
    }
}

pub(crate) unsafe extern "system" fn create_action_space(session: xr::Session, info: *const xr::ActionSpaceCreateInfo, out: *mut xr::Space) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        let inst = get!(rt.instances, sess.instance);
        let action = get!(rt.actions, info.action.into_raw());
        check!(action.ty == xr::ActionType::POSE_INPUT, ERROR_ACTION_TYPE_MISMATCH);
        let hand = match subaction_hand(inst, info.subaction_path) {
            Ok(h) => h,
            Err(e) => return e,
        };
        if let Some(h) = hand {
            check!(action.hands.contains(&h), ERROR_PATH_UNSUPPORTED);
        }
        let h = rt.handle();
        rt.spaces.insert(h, Spc { session: s, kind: SpaceKind::Action { action: info.action.into_raw(), hand }, pose: from_posef(&info.pose_in_action_space) });
        unsafe { *out = xr::Space::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn destroy_space(space: xr::Space) -> xr::Result {
    with_rt(|rt| {
        check!(rt.spaces.remove(&space.into_raw()).is_some(), ERROR_HANDLE_INVALID);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn locate_space(space: xr::Space, base: xr::Space, time: xr::Time, out: *mut xr::SpaceLocation) -> xr::Result {
    check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let sp = get!(rt.spaces, space.into_raw());
        let bs = get!(rt.spaces, base.into_raw());
        check!(time.as_nanos() > 0, ERROR_TIME_INVALID);
        let loc = unsafe { &mut *out };
        match (rt.stage_pose(sp, time.as_nanos()), rt.stage_pose(bs, time.as_nanos())) {
            (Some(p), Some(b)) => {
                let rel = if is_identity(&b) { p } else { compose(&inverse(&b), &p) };
                loc.pose = to_posef(&rel);
                loc.location_flags = xr::SpaceLocationFlags::ORIENTATION_VALID
                    | xr::SpaceLocationFlags::POSITION_VALID
                    | xr::SpaceLocationFlags::ORIENTATION_TRACKED
                    | xr::SpaceLocationFlags::POSITION_TRACKED;
            }
            _ => {
                loc.pose = to_posef(&PoseF32::IDENTITY);
                loc.location_flags = xr::SpaceLocationFlags::EMPTY;
            }
        }
        xr::Result::SUCCESS
    })
}

