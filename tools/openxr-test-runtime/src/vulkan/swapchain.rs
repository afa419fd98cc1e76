//! Swapchains: the formats offered, each swapchain's `VkImage`s created on the application's
//! device (linear, host-visible), acquire, wait and release (where a released image is
//! captured).

use super::*;

pub(crate) unsafe extern "system" fn enumerate_swapchain_formats(
    session: xr::Session,
    capacity: u32,
    count: *mut u32,
    out: *mut i64,
) -> xr::Result {
    with_rt(|rt| {
        let sess = get!(rt.sessions, session.into_raw());
        // XR_MND_headless: a headless session enumerates no formats, successfully
        let formats: Vec<i64> = if sess.gfx.is_some() { FORMATS.iter().map(|f| i64::from(f.as_raw())).collect() } else { Vec::new() };
        unsafe { two_call(&formats, capacity, count, out) }
    })
}

fn image_usage(flags: xr::SwapchainUsageFlags) -> vk::ImageUsageFlags {
    let mut u = vk::ImageUsageFlags::TRANSFER_SRC;
    for (x, v) in [
        (
            xr::SwapchainUsageFlags::COLOR_ATTACHMENT,
            vk::ImageUsageFlags::COLOR_ATTACHMENT,
        ),
        (
            xr::SwapchainUsageFlags::SAMPLED,
            vk::ImageUsageFlags::SAMPLED,
        ),
        (
            xr::SwapchainUsageFlags::TRANSFER_SRC,
            vk::ImageUsageFlags::TRANSFER_SRC,
        ),
        (
            xr::SwapchainUsageFlags::TRANSFER_DST,
            vk::ImageUsageFlags::TRANSFER_DST,
        ),
        (
            xr::SwapchainUsageFlags::UNORDERED_ACCESS,
            vk::ImageUsageFlags::STORAGE,
        ),
    ] {
        if flags.contains(x) {
            u |= v;
        }
    }
    u
}

fn destroy_image(g: &Gfx, img: &SwapImage) {
    // SAFETY: the image and memory were created on this device by this runtime and the app has
    // finished with them (the swapchain is being destroyed).
    unsafe {
        g.device.destroy_image(img.image, None);
        g.device.unmap_memory(img.memory);
        g.device.free_memory(img.memory, None);
    }
}

fn create_image(
    g: &Gfx,
    format: vk::Format,
    w: u32,
    h: u32,
    layers: u32,
    usage: vk::ImageUsageFlags,
) -> Result<SwapImage, xr::Result> {
    let info = vk::ImageCreateInfo::default()
        .image_type(vk::ImageType::TYPE_2D)
        .format(format)
        .extent(vk::Extent3D {
            width: w,
            height: h,
            depth: 1,
        })
        .mip_levels(1)
        .array_layers(layers)
        .samples(vk::SampleCountFlags::TYPE_1)
        .tiling(vk::ImageTiling::LINEAR)
        .usage(usage)
        .sharing_mode(vk::SharingMode::EXCLUSIVE)
        .initial_layout(vk::ImageLayout::UNDEFINED);
    let fail = |_| xr::Result::ERROR_RUNTIME_FAILURE;
    // SAFETY: a valid create info on the app's live device.
    let image = unsafe { g.device.create_image(&info, None) }.map_err(fail)?;
    // SAFETY: `image` is live; the memory type is chosen from the device's own list.
    let req = unsafe { g.device.get_image_memory_requirements(image) };
    let props = unsafe { g.instance.get_physical_device_memory_properties(g.physical) };
    let want = vk::MemoryPropertyFlags::HOST_VISIBLE | vk::MemoryPropertyFlags::HOST_COHERENT;
    let Some(type_index) = (0..props.memory_type_count).find(|&k| {
        req.memory_type_bits & (1 << k) != 0
            && props.memory_types[k as usize].property_flags.contains(want)
    }) else {
        unsafe { g.device.destroy_image(image, None) };
        return Err(xr::Result::ERROR_RUNTIME_FAILURE);
    };
    let alloc = vk::MemoryAllocateInfo::default()
        .allocation_size(req.size)
        .memory_type_index(type_index);
    let memory = match unsafe { g.device.allocate_memory(&alloc, None) } {
        Ok(m) => m,
        Err(_) => {
            unsafe { g.device.destroy_image(image, None) };
            return Err(xr::Result::ERROR_RUNTIME_FAILURE);
        }
    };
    // SAFETY: fresh memory of a host-visible type, bound once and mapped whole.
    let mapped = unsafe {
        g.device.bind_image_memory(image, memory, 0).and_then(|()| {
            g.device
                .map_memory(memory, 0, vk::WHOLE_SIZE, vk::MemoryMapFlags::empty())
        })
    };
    let mapped = match mapped {
        Ok(p) => p as usize,
        Err(_) => {
            unsafe {
                g.device.destroy_image(image, None);
                g.device.free_memory(memory, None);
            }
            return Err(xr::Result::ERROR_RUNTIME_FAILURE);
        }
    };
    let layers = (0..layers)
        .map(|layer| {
            let sub = vk::ImageSubresource {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                array_layer: layer,
            };
            // SAFETY: a linear image, its colour aspect, mip 0 and an existing layer.
            let l = unsafe { g.device.get_image_subresource_layout(image, sub) };
            (l.offset, l.row_pitch)
        })
        .collect();
    Ok(SwapImage {
        image,
        memory,
        mapped,
        layers,
        released: Vec::new(),
    })
}

pub(crate) unsafe extern "system" fn create_swapchain(
    session: xr::Session,
    info: *const xr::SwapchainCreateInfo,
    out: *mut xr::Swapchain,
) -> xr::Result {
    check!(!info.is_null() && !out.is_null(), ERROR_VALIDATION_FAILURE);
    let info = unsafe { &*info };
    check!(
        info.ty == xr::SwapchainCreateInfo::TYPE,
        ERROR_VALIDATION_FAILURE
    );
    with_rt(|rt| {
        let s = session.into_raw();
        let sess = get!(rt.sessions, s);
        let Some(g) = &sess.gfx else {
            return xr::Result::ERROR_VALIDATION_FAILURE;
        };
        let Some(format) = FORMATS
            .iter()
            .copied()
            .find(|f| i64::from(f.as_raw()) == info.format)
        else {
            return xr::Result::ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED;
        };
        check!(info.create_flags.is_empty(), ERROR_FEATURE_UNSUPPORTED);
        check!(
            info.sample_count == 1 && info.face_count == 1 && info.mip_count == 1,
            ERROR_FEATURE_UNSUPPORTED
        );
        check!(
            info.array_size >= 1 && info.array_size <= 2,
            ERROR_FEATURE_UNSUPPORTED
        );
        check!(
            info.width >= 1
                && info.height >= 1
                && info.width <= MAX_IMAGE_SIDE
                && info.height <= MAX_IMAGE_SIDE,
            ERROR_SIZE_INSUFFICIENT
        );
        let usage = image_usage(info.usage_flags);
        // SAFETY: a live physical device.
        let fp = unsafe {
            g.instance
                .get_physical_device_format_properties(g.physical, format)
        };
        let need = if usage.contains(vk::ImageUsageFlags::COLOR_ATTACHMENT) {
            vk::FormatFeatureFlags::COLOR_ATTACHMENT
        } else {
            vk::FormatFeatureFlags::empty()
        };
        check!(
            fp.linear_tiling_features.contains(need),
            ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED
        );
        let mut images = Vec::new();
        for _ in 0..SWAPCHAIN_IMAGES {
            match create_image(g, format, info.width, info.height, info.array_size, usage) {
                Ok(i) => images.push(i),
                Err(e) => {
                    for i in &images {
                        destroy_image(g, i);
                    }
                    return e;
                }
            }
        }
        let h = rt.handle();
        rt.swapchains.insert(
            h,
            Swch {
                session: s,
                format,
                width: info.width,
                height: info.height,
                array_size: info.array_size,
                images,
                next: 0,
                acquired: VecDeque::new(),
                waited: None,
                last_released: None,
            },
        );
        unsafe { *out = xr::Swapchain::from_raw(h) };
        xr::Result::SUCCESS
    })
}

pub(crate) fn destroy_swapchains_of(rt: &mut Runtime, session: u64) {
    let ids: Vec<u64> = rt
        .swapchains
        .iter()
        .filter(|(_, c)| c.session == session)
        .map(|(k, _)| *k)
        .collect();
    for id in ids {
        if let Some(c) = rt.swapchains.remove(&id) {
            if let Some(g) = rt.sessions.get(&session).and_then(|s| s.gfx.as_ref()) {
                for i in &c.images {
                    destroy_image(g, i);
                }
            }
        }
    }
}

pub(crate) unsafe extern "system" fn destroy_swapchain(swapchain: xr::Swapchain) -> xr::Result {
    with_rt(|rt| {
        let Some(c) = rt.swapchains.remove(&swapchain.into_raw()) else {
            return xr::Result::ERROR_HANDLE_INVALID;
        };
        if let Some(g) = rt.sessions.get(&c.session).and_then(|s| s.gfx.as_ref()) {
            // SAFETY: the device is live; waiting makes sure no submitted work uses the images.
            let _ = unsafe { g.device.device_wait_idle() };
            for i in &c.images {
                destroy_image(g, i);
            }
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn enumerate_swapchain_images(
    swapchain: xr::Swapchain,
    capacity: u32,
    count: *mut u32,
    out: *mut xr::SwapchainImageBaseHeader,
) -> xr::Result {
    with_rt(|rt| {
        let c = get!(rt.swapchains, swapchain.into_raw());
        check!(!count.is_null(), ERROR_VALIDATION_FAILURE);
        unsafe { *count = c.images.len() as u32 };
        if capacity == 0 {
            return xr::Result::SUCCESS;
        }
        check!(capacity as usize >= c.images.len(), ERROR_SIZE_INSUFFICIENT);
        check!(!out.is_null(), ERROR_VALIDATION_FAILURE);
        let out = out.cast::<xr::SwapchainImageVulkanKHR>();
        for (k, img) in c.images.iter().enumerate() {
            let o = unsafe { &mut *out.add(k) };
            check!(
                o.ty == xr::SwapchainImageVulkanKHR::TYPE,
                ERROR_VALIDATION_FAILURE
            );
            o.image = img.image.as_raw();
        }
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn acquire_swapchain_image(
    swapchain: xr::Swapchain,
    _info: *const xr::SwapchainImageAcquireInfo,
    index: *mut u32,
) -> xr::Result {
    check!(!index.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let c = get_mut!(rt.swapchains, swapchain.into_raw());
        check!(c.acquired.len() < c.images.len(), ERROR_CALL_ORDER_INVALID);
        let k = c.next;
        c.next = (c.next + 1) % c.images.len();
        c.acquired.push_back(k);
        unsafe { *index = k as u32 };
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn wait_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageWaitInfo,
) -> xr::Result {
    check!(!info.is_null(), ERROR_VALIDATION_FAILURE);
    with_rt(|rt| {
        let c = get_mut!(rt.swapchains, swapchain.into_raw());
        check!(c.waited.is_none(), ERROR_CALL_ORDER_INVALID);
        let Some(k) = c.acquired.front().copied() else {
            return xr::Result::ERROR_CALL_ORDER_INVALID;
        };
        c.waited = Some(k);
        xr::Result::SUCCESS
    })
}

pub(crate) unsafe extern "system" fn release_swapchain_image(
    swapchain: xr::Swapchain,
    _info: *const xr::SwapchainImageReleaseInfo,
) -> xr::Result {
    let capture = capture_dir().is_some();
    with_rt(|rt| {
        let id = swapchain.into_raw();
        let c = get!(rt.swapchains, id);
        let Some(k) = c.waited else {
            return xr::Result::ERROR_CALL_ORDER_INVALID;
        };
        let Some(g) = rt.sessions.get(&c.session).and_then(|s| s.gfx.as_ref()) else {
            return xr::Result::ERROR_HANDLE_INVALID;
        };
        // the app's rendering was submitted before the release: wait for it, as a compositor
        // waits before reading the image
        // SAFETY: the app's queue; the app is inside this call, so it does not submit meanwhile.
        if unsafe { g.device.queue_wait_idle(g.queue) }.is_err() {
            return xr::Result::ERROR_RUNTIME_FAILURE;
        }
        let copies: Vec<Vec<u8>> = if capture {
            let img = &c.images[k];
            let row = c.width as usize * 4;
            img.layers
                .iter()
                .map(|&(offset, pitch)| {
                    let mut v = Vec::with_capacity(row * c.height as usize);
                    for y in 0..c.height as usize {
                        let start = img.mapped + offset as usize + y * pitch as usize;
                        // SAFETY: the whole allocation is mapped; a row of a linear image lies
                        // at offset + y·rowPitch and holds width·4 bytes for these 4-byte formats.
                        v.extend_from_slice(unsafe {
                            std::slice::from_raw_parts(start as *const u8, row)
                        });
                    }
                    v
                })
                .collect()
        } else {
            Vec::new()
        };
        let c = get_mut!(rt.swapchains, id);
        c.images[k].released = copies;
        c.waited = None;
        c.acquired.pop_front();
        c.last_released = Some(k);
        xr::Result::SUCCESS
    })
}

// ---------------------------------------------------------------------------------------------
// xrEndFrame's layers
