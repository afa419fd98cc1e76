//! The Vulkan set-up of a headset session: a Vulkan instance and device created by the OpenXR
//! runtime (`XR_KHR_vulkan_enable2`) with what wgpu-hal asks for, and wgpu's instance, adapter
//! and device wrapped around those raw handles.

// FFI: see the parent module
#![allow(unsafe_code)]

use std::ffi::CStr;

use ash::vk;
use ash::vk::Handle as _;
use openxr as xr;
use wgpu::hal;

use super::{wgpu_err, Ctx as _, HeadsetError};

/// The runtime's Vulkan instance, physical device and device (raw, for the session), and wgpu
/// over them (which owns the instance and device).
pub(super) struct VulkanSetup {
    pub(super) raw_instance: xr::sys::platform::VkInstance,
    pub(super) raw_phd: xr::sys::platform::VkPhysicalDevice,
    pub(super) raw_device: xr::sys::platform::VkDevice,
    /// The graphics queue family (queue 0 of it is used).
    pub(super) family: u32,
    pub(super) wgpu_instance: wgpu::Instance,
    pub(super) adapter: wgpu::Adapter,
    pub(super) adapter_info: wgpu::AdapterInfo,
    pub(super) device: wgpu::Device,
    pub(super) queue: wgpu::Queue,
}

/// The instance extensions wgpu-hal wants, as owned names for the create info.
fn instance_extensions(
    entry: &ash::Entry,
    api_version: u32,
    flags: wgpu::InstanceFlags,
) -> Result<Vec<&'static CStr>, HeadsetError> {
    hal::vulkan::Instance::desired_extensions(entry, api_version, flags).map_err(wgpu_err)
}

/// The Vulkan instance the runtime created: raw, loaded, and as wgpu-hal's (which owns it), and
/// the loader's `vkGetInstanceProcAddr` it was created with.
struct RuntimeInstance {
    raw: xr::sys::platform::VkInstance,
    vk: ash::Instance,
    hal: hal::vulkan::Instance,
    gipa: vk::PFN_vkGetInstanceProcAddr,
}

/// Creates the Vulkan instance through the runtime, at the API version both it and the loader
/// accept (1.1 to 1.3), with the instance extensions wgpu-hal asks for.
fn create_instance(instance: &xr::Instance, system: xr::SystemId, reqs: &xr::vulkan::Requirements) -> Result<RuntimeInstance, HeadsetError> {
    // Vulkan through the runtime
    // SAFETY: loads the system Vulkan loader (libvulkan.so.1).
    let vk_entry = unsafe { ash::Entry::load() }
        .map_err(|e| HeadsetError::Missing(format!("no Vulkan loader: {e}")))?;
    // the instance's API version: what the loader offers, at least 1.1, at most 1.3 and at
    // most what the runtime accepts (wgpu-hal uses Vulkan 1.2 core functions when the
    // instance and device are 1.2 or later)
    // SAFETY: a global query of the loaded entry.
    let loader_version = unsafe { vk_entry.try_enumerate_instance_version() }
        .ok()
        .flatten()
        .unwrap_or(vk::API_VERSION_1_0);
    let runtime_max = reqs.max_api_version_supported;
    let runtime_max = vk::make_api_version(
        0,
        u32::from(runtime_max.major()),
        u32::from(runtime_max.minor()),
        0,
    );
    let api_version = loader_version.min(vk::API_VERSION_1_3).min(runtime_max);
    let runtime_min = reqs.min_api_version_supported;
    if api_version < vk::API_VERSION_1_1
        || api_version
            < vk::make_api_version(
                0,
                u32::from(runtime_min.major()),
                u32::from(runtime_min.minor()),
                0,
            )
    {
        return Err(HeadsetError::Missing(format!(
            "accepts Vulkan {runtime_min}..{runtime_max_v}, the loader offers {}.{}; this renderer needs Vulkan 1.1 or later",
            vk::api_version_major(loader_version),
            vk::api_version_minor(loader_version),
            runtime_max_v = reqs.max_api_version_supported,
        )));
    }
    let flags = wgpu::InstanceFlags::empty();
    let extensions = instance_extensions(&vk_entry, api_version, flags)?;
    let ext_ptrs: Vec<*const std::ffi::c_char> =
        extensions.iter().map(|e| e.as_ptr()).collect();
    let app_info = vk::ApplicationInfo::default()
        .application_name(c"tandem")
        .engine_name(c"tandem")
        .api_version(api_version);
    let create_info = vk::InstanceCreateInfo::default()
        .application_info(&app_info)
        .enabled_extension_names(&ext_ptrs);
    let gipa = vk_entry.static_fn().get_instance_proc_addr;
    // SAFETY: the two function-pointer types are the same C signature
    // (PFN_vkGetInstanceProcAddr); `create_info` outlives the call.
    let raw_instance = unsafe {
        instance.create_vulkan_instance(
            system,
            std::mem::transmute::<
                vk::PFN_vkGetInstanceProcAddr,
                xr::sys::platform::VkGetInstanceProcAddr,
            >(gipa),
            std::ptr::from_ref(&create_info).cast(),
        )
    }
    .ctx("xrCreateVulkanInstanceKHR")?
    .map_err(|r| HeadsetError::Vulkan {
        call: "vkCreateInstance",
        result: vk::Result::from_raw(r),
    })?;
    let vk_instance_handle = vk::Instance::from_raw(raw_instance as u64);
    // SAFETY: the instance was created from `vk_entry` just now.
    let vk_instance = unsafe { ash::Instance::load(vk_entry.static_fn(), vk_instance_handle) };
    // SAFETY: `vk_instance` was created from `vk_entry` with `extensions`, `api_version` and
    // `flags`; wgpu-hal takes ownership and destroys it when the wgpu instance goes.
    let hal_instance = unsafe {
        hal::vulkan::Instance::from_raw(
            vk_entry.clone(),
            vk_instance.clone(),
            api_version,
            0,
            None,
            extensions,
            flags,
            wgpu::MemoryBudgetThresholds::default(),
            false,
            None,
        )
    }
    .map_err(wgpu_err)?;
    Ok(RuntimeInstance { raw: raw_instance, vk: vk_instance, hal: hal_instance, gipa })
}

/// Creates the Vulkan instance and device through the runtime (at the API version both it and
/// the loader accept, 1.1 to 1.3) and wgpu over them.
pub(super) fn create(instance: &xr::Instance, system: xr::SystemId, reqs: &xr::vulkan::Requirements) -> Result<VulkanSetup, HeadsetError> {
    let RuntimeInstance { raw: raw_instance, vk: vk_instance, hal: hal_instance, gipa } = create_instance(instance, system, reqs)?;
    // SAFETY: the runtime's instance handle, live.
    let raw_phd = unsafe { instance.vulkan_graphics_device(system, raw_instance) }
        .ctx("xrGetVulkanGraphicsDevice2KHR")?;
    let phd = vk::PhysicalDevice::from_raw(raw_phd as u64);
    let exposed = hal_instance.expose_adapter(phd).ok_or_else(|| {
        HeadsetError::Wgpu("wgpu cannot use the runtime's Vulkan device".into())
    })?;
    let features = wgpu::Features::empty();
    let device_extensions = exposed.adapter.required_device_extensions(features);
    let mut phd_features = exposed
        .adapter
        .physical_device_features(&device_extensions, features);
    // SAFETY: a live physical device of this instance.
    let families = unsafe { vk_instance.get_physical_device_queue_family_properties(phd) };
    let family = families
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        .ok_or_else(|| HeadsetError::Missing("'s Vulkan device has no graphics queue".into()))?
        as u32;
    let priorities = [1.0f32];
    let queue_infos = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(family)
        .queue_priorities(&priorities)];
    let dev_ext_ptrs: Vec<*const std::ffi::c_char> =
        device_extensions.iter().map(|e| e.as_ptr()).collect();
    let pre_info = vk::DeviceCreateInfo::default()
        .queue_create_infos(&queue_infos)
        .enabled_extension_names(&dev_ext_ptrs);
    let device_info = phd_features.add_to_device_create(pre_info);
    // SAFETY: as for the instance; `device_info` and what it points to outlive the call.
    let raw_device = unsafe {
        instance.create_vulkan_device(
            system,
            std::mem::transmute::<
                vk::PFN_vkGetInstanceProcAddr,
                xr::sys::platform::VkGetInstanceProcAddr,
            >(gipa),
            raw_phd,
            std::ptr::from_ref(&device_info).cast(),
        )
    }
    .ctx("xrCreateVulkanDeviceKHR")?
    .map_err(|r| HeadsetError::Vulkan {
        call: "vkCreateDevice",
        result: vk::Result::from_raw(r),
    })?;
    // SAFETY: the device was created on `phd` of `vk_instance`.
    let vk_device = unsafe {
        ash::Device::load(
            vk_instance.fp_v1_0(),
            vk::Device::from_raw(raw_device as u64),
        )
    };
    let limits = wgpu::Limits::downlevel_defaults()
        .using_resolution(exposed.capabilities.limits.clone());
    // SAFETY: created from this adapter with `family`, `device_extensions` and the features
    // wgpu-hal chose; wgpu-hal takes ownership of the device.
    let open = unsafe {
        exposed.adapter.device_from_raw(
            vk_device,
            None,
            &device_extensions,
            features,
            &limits,
            &wgpu::MemoryHints::Performance,
            family,
            0,
        )
    }
    .map_err(wgpu_err)?;
    // SAFETY: the hal instance is valid and wgpu takes it over.
    let wgpu_instance = unsafe { wgpu::Instance::from_hal::<hal::api::Vulkan>(hal_instance) };
    // SAFETY: `exposed` comes from this instance.
    let adapter = unsafe { wgpu_instance.create_adapter_from_hal(exposed) };
    let adapter_info = adapter.get_info();
    // SAFETY: `open` was created from this adapter; no feature beyond the hal device's.
    let (device, queue) = unsafe {
        adapter.create_device_from_hal(
            open,
            &wgpu::DeviceDescriptor {
                label: Some("tandem-xr headset"),
                required_features: features,
                required_limits: limits,
                ..Default::default()
            },
        )
    }
    .map_err(wgpu_err)?;
    Ok(VulkanSetup { raw_instance, raw_phd, raw_device, family, wgpu_instance, adapter, adapter_info, device, queue })
}
