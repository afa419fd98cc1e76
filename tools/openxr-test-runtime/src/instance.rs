//! The instance calls: extensions offered, `xrCreateInstance`/`xrDestroyInstance`, the system,
//! instance properties, result and structure names, and paths.

use super::*;

/// The extensions offered, with their versions.
pub(crate) const OFFERED: [(&str, u32); 5] = [
    (HEADLESS_EXT, HEADLESS_EXT_VERSION),
    (vulkan::VULKAN_EXT, vulkan::VULKAN_EXT_VERSION),
    (TIMESPEC_EXT, 1),
    (profiles::TOUCH_PRO_EXT, 1),
    (profiles::TOUCH_PLUS_EXT, 1),
];

pub(crate) unsafe extern "system" fn enumerate_instance_extension_properties(
    layer: *const c_char,
    capacity: u32,
    count: *mut u32,
    props: *mut xr::ExtensionProperties,
) -> xr::Result {
    check!(layer.is_null(), ERROR_API_LAYER_NOT_PRESENT);
    check!(!count.is_null(), ERROR_VALIDATION_FAILURE);
    let offered = OFFERED;
    unsafe { *count = offered.len() as u32 };
    if capacity == 0 {
        return xr::Result::SUCCESS;
    }
    check!(capacity as usize >= offered.len(), ERROR_SIZE_INSUFFICIENT);
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    for (k, (name, version)) in offered.iter().enumerate() {
        let p = unsafe { &mut *props.add(k) };
        put_str(&mut p.extension_name, name);
        p.extension_version = *version;
    }
    xr::Result::SUCCESS
}

pub(crate) unsafe extern "system" fn create_instance(info: *const xr::InstanceCreateInfo, out: *mut xr::Instance) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    let v = info.application_info.api_version;
    check!(v.major() == 1 && v.minor() == 0, ERROR_API_VERSION_UNSUPPORTED);
    let mut extensions = Vec::new();
    for k in 0..info.enabled_extension_count as usize {
        let name = unsafe { CStr::from_ptr(*info.enabled_extension_names.add(k)) };
        match name.to_str() {
            Ok(n) if OFFERED.iter().any(|(o, _)| *o == n) => extensions.push(n.to_string()),
            _ => return xr::Result::ERROR_EXTENSION_NOT_PRESENT,
        }
    }
    let headless = extensions.iter().any(|e| e == HEADLESS_EXT);
    let vulkan = extensions.iter().any(|e| e == vulkan::VULKAN_EXT);
    let file = match std::env::var_os(SESSION_ENV) {
        Some(path) => match SessionFile::read(std::path::Path::new(&path)) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{RUNTIME_NAME}: {e}");
                return xr::Result::ERROR_INITIALIZATION_FAILED;
            }
        },
        None => {
            eprintln!("{RUNTIME_NAME}: set {SESSION_ENV} to a session file (write one from a script with `tandem xr-session SCRIPT OUT.json`)");
            return xr::Result::ERROR_INITIALIZATION_FAILED;
        }
    };
    with_rt(|rt| {
        let h = rt.handle();
        rt.instances.insert(h, Inst {
                extensions,
                clock_ns: None,
                paths: Vec::new(),
                headless,
                file,
                suggested: BTreeMap::new(),
                events: VecDeque::new(),
                vulkan,
                requirements_queried: false,
                vk: None,
                vk_physical: None,
            });
        unsafe { *out = xr::Instance::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn destroy_instance(instance: xr::Instance) -> xr::Result {
    with_rt(|rt| {
        let i = instance.into_raw();
        check!(rt.instances.remove(&i).is_some(), ERROR_HANDLE_INVALID);
        let sessions: Vec<u64> = rt.sessions.iter().filter(|(_, s)| s.instance == i).map(|(k, _)| *k).collect();
        for s in sessions {
            vulkan::destroy_swapchains_of(rt, s);
            rt.sessions.remove(&s);
            rt.spaces.retain(|_, sp| sp.session != s);
        }
        let sets: Vec<u64> = rt.sets.iter().filter(|(_, s)| s.instance == i).map(|(k, _)| *k).collect();
        for s in sets {
            rt.sets.remove(&s);
            rt.actions.retain(|_, a| a.set != s);
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn result_to_string(_i: xr::Instance, value: xr::Result, buffer: *mut c_char) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    let raw = value.into_raw();
    let dbg = format!("{value:?}");
    let text = if dbg.parse::<i32>().is_ok() {
        if raw >= 0 {
            format!("XR_UNKNOWN_SUCCESS_{raw}")
        } else {
            format!("XR_UNKNOWN_FAILURE_{}", -raw)
        }
    } else {
        format!("XR_{dbg}")
    };
    let dst = unsafe { std::slice::from_raw_parts_mut(buffer, xr::MAX_RESULT_STRING_SIZE) };
    put_str(dst, &text);
    xr::Result::SUCCESS
}

pub(crate) unsafe extern "system" fn structure_type_to_string(_i: xr::Instance, value: xr::StructureType, buffer: *mut c_char) -> xr::Result {
    check!(!buffer.is_null(), ERROR_VALIDATION_FAILURE);
    let dbg = format!("{value:?}");
    let text = if dbg.parse::<i32>().is_ok() { format!("XR_UNKNOWN_STRUCTURE_TYPE_{dbg}") } else { format!("XR_TYPE_{dbg}") };
    let dst = unsafe { std::slice::from_raw_parts_mut(buffer, xr::MAX_STRUCTURE_NAME_SIZE) };
    put_str(dst, &text);
    xr::Result::SUCCESS
}

pub(crate) unsafe extern "system" fn get_instance_properties(instance: xr::Instance, props: *mut xr::InstanceProperties) -> xr::Result {
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        let p = unsafe { &mut *props };
        p.runtime_version = xr::Version::new(0, 1, 0);
        put_str(&mut p.runtime_name, RUNTIME_NAME);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn get_system(instance: xr::Instance, info: *const xr::SystemGetInfo, out: *mut xr::SystemId) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        check!(unsafe { (*info).form_factor } == xr::FormFactor::HEAD_MOUNTED_DISPLAY, ERROR_FORM_FACTOR_UNSUPPORTED);
        unsafe { *out = xr::SystemId::from_raw(SYSTEM_ID) };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn get_system_properties(instance: xr::Instance, system: xr::SystemId, props: *mut xr::SystemProperties) -> xr::Result {
    check!(!props.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        check!(rt.instances.contains_key(&instance.into_raw()), ERROR_HANDLE_INVALID);
        check!(system.into_raw() == SYSTEM_ID, ERROR_SYSTEM_INVALID);
        let p = unsafe { &mut *props };
        p.system_id = system;
        p.vendor_id = 0;
        put_str(&mut p.system_name, "Tandem scripted headset");
        p.graphics_properties = xr::SystemGraphicsProperties { max_swapchain_image_height: 0, max_swapchain_image_width: 0, max_layer_count: 0 };
        p.tracking_properties = xr::SystemTrackingProperties { orientation_tracking: xr::TRUE, position_tracking: xr::TRUE };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn string_to_path(instance: xr::Instance, s: *const c_char, out: *mut xr::Path) -> xr::Result {
    check!(!s.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let Ok(text) = unsafe { CStr::from_ptr(s) }.to_str() else { return xr::Result::ERROR_PATH_FORMAT_INVALID };
    check!(valid_path(text), ERROR_PATH_FORMAT_INVALID);
    with_rt(|rt| {
        let inst = get_mut!(rt.instances, instance.into_raw());
        let id = match inst.paths.iter().position(|p| p == text) {
            Some(k) => k + 1,
            None => {
                inst.paths.push(text.to_string());
                inst.paths.len()
            }
        };
        unsafe { *out = xr::Path::from_raw(id as u64) };
        xr::Result::SUCCESS
    })
}

pub(crate) fn path_str(inst: &Inst, p: xr::Path) -> Option<&str> {
    let k = p.into_raw() as usize;
    inst.paths.get(k.checked_sub(1)?).map(String::as_str)
}

pub(crate) unsafe extern "system" fn path_to_string(instance: xr::Instance, path: xr::Path, capacity: u32, count: *mut u32, buffer: *mut c_char) -> xr::Result {
    with_rt(|rt| {
        let inst = get!(rt.instances, instance.into_raw());
        let Some(s) = path_str(inst, path) else { return xr::Result::ERROR_PATH_INVALID };
        let mut bytes: Vec<c_char> = s.bytes().map(|b| b as c_char).collect();
        bytes.push(0);
        unsafe { two_call(&bytes, capacity, count, buffer) }
    })
}
