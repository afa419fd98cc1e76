//! The swapchain of a headset session: one image holding both eyes side by side
//! (`2·width × height`, sRGB RGBA8), its `VkImage`s wrapped as wgpu textures (the swapchain
//! keeps ownership).

// FFI: see the parent module
#![allow(unsafe_code)]

use ash::vk;
use ash::vk::Handle as _;
use openxr as xr;
use wgpu::hal;

use super::super::gpu::COLOR_FORMAT;
use super::{Ctx as _, HeadsetError};

/// Creates the swapchain for eyes of `eye_size` (with `mirrored`, also a copy source for the
/// mirror) and wraps its images as wgpu textures.
pub(super) fn create(
    session: &xr::Session<xr::Vulkan>,
    device: &wgpu::Device,
    eye_size: [u32; 2],
    mirrored: bool,
) -> Result<(xr::Swapchain<xr::Vulkan>, Vec<wgpu::Texture>), HeadsetError> {
    let format = vk::Format::R8G8B8A8_SRGB.as_raw() as u32;
    let formats = session
        .enumerate_swapchain_formats()
        .ctx("xrEnumerateSwapchainFormats")?;
    if !formats.contains(&format) {
        return Err(HeadsetError::Missing(format!(
            "offers no R8G8B8A8_SRGB swapchain (formats {formats:?})"
        )));
    }
    let (width, height) = (eye_size[0] * 2, eye_size[1]);
    // the mirror copies the left eye out of the swapchain image
    let mut usage_flags = xr::SwapchainUsageFlags::COLOR_ATTACHMENT;
    let mut usage = wgpu::TextureUsages::RENDER_ATTACHMENT;
    let mut hal_usage = wgpu::TextureUses::COLOR_TARGET;
    if mirrored {
        usage_flags |= xr::SwapchainUsageFlags::TRANSFER_SRC;
        usage |= wgpu::TextureUsages::COPY_SRC;
        hal_usage |= wgpu::TextureUses::COPY_SRC;
    }
    let swapchain = session
        .create_swapchain(&xr::SwapchainCreateInfo {
            create_flags: xr::SwapchainCreateFlags::EMPTY,
            usage_flags,
            format,
            sample_count: 1,
            width,
            height,
            face_count: 1,
            array_size: 1,
            mip_count: 1,
        })
        .ctx("xrCreateSwapchain")?;
    let images = swapchain
        .enumerate_images()
        .ctx("xrEnumerateSwapchainImages")?;
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let desc = wgpu::TextureDescriptor {
        label: Some("xr swapchain"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: COLOR_FORMAT,
        usage,
        view_formats: &[],
    };
    let hal_desc = hal::TextureDescriptor {
        label: Some("xr swapchain"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: COLOR_FORMAT,
        usage: hal_usage,
        memory_flags: hal::MemoryFlags::empty(),
        view_formats: Vec::new(),
    };
    let mut textures = Vec::with_capacity(images.len());
    for raw in images {
        // SAFETY: the swapchain's image was created by the runtime on this device as
        // `desc` says (2D, one layer, one mip, RGBA8 sRGB, colour attachment); the runtime
        // owns it and its memory (drop callback, external memory) until the swapchain is
        // destroyed, which happens after these textures are dropped and the GPU is idle.
        let hal_texture = {
            let hal_device = unsafe { device.as_hal::<hal::api::Vulkan>() }
                .ok_or_else(|| HeadsetError::Wgpu("not a Vulkan device".into()))?;
            unsafe {
                hal_device.texture_from_raw(
                    vk::Image::from_raw(raw),
                    &hal_desc,
                    Some(Box::new(|| {})),
                    hal::vulkan::TextureMemory::External,
                )
            }
        };
        // UNINITIALIZED: wgpu's first use transitions from UNDEFINED, which is valid
        // whatever layout the runtime left the image in
        let texture = unsafe {
            device.create_texture_from_hal::<hal::api::Vulkan>(
                hal_texture,
                &desc,
                wgpu::TextureUses::UNINITIALIZED,
            )
        };
        textures.push(texture);
    }
    Ok((swapchain, textures))
}
