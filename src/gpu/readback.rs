//! Offscreen targets and reading a rendered texture back into an [`Image`].

use glam::Vec4;

use super::context::GpuContext;
use crate::error::{Error, Result};
use crate::image::Image;

/// An offscreen colour (the format `ctx.caps` chose, copyable) and depth target pair.
pub fn offscreen_targets(ctx: &GpuContext, width: u32, height: u32) -> (wgpu::Texture, wgpu::Texture) {
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: 1,
    };
    let make = |format, usage| {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("offscreen"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    (
        make(
            ctx.caps.color_format,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        ),
        make(
            wgpu::TextureFormat::Depth32Float,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        ),
    )
}

/// Reads a colour target back into an [`Image`] (one sample per pixel): an
/// `Rgba32Float` one, or an `Rgba32Uint` one holding the same f32 bits.
pub fn read_texture(ctx: &GpuContext, texture: &wgpu::Texture) -> Result<Image> {
    let (w, h) = (texture.width(), texture.height());
    let row = (w as u64 * 16).div_ceil(256) * 256;
    let readback = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: row * h as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &readback,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row as u32),
                rows_per_image: Some(h),
            },
        },
        wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
    );
    ctx.queue.submit([encoder.finish()]);
    readback.map_async(wgpu::MapMode::Read, .., |_| {});
    wait(ctx).map_err(|e| Error::Device(format!("GPU readback failed: {e}")))?;
    let mut pixels = Vec::with_capacity((w * h) as usize);
    {
        let view = readback
            .get_mapped_range(..)
            .map_err(|e| Error::Device(format!("GPU readback failed: {e}")))?;
        for y in 0..h as usize {
            let floats: Vec<f32> =
                bytemuck::pod_collect_to_vec(&view[y * row as usize..y * row as usize + w as usize * 16]);
            pixels.extend(floats.chunks_exact(4).map(|c| Vec4::new(c[0], c[1], c[2], c[3])));
        }
    }
    readback.unmap();
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// Longest a render may keep the device busy before [`wait`] gives up, seconds.
pub const MAX_WAIT_S: u64 = 1800;

/// Blocks until the device has finished all submitted work, or [`MAX_WAIT_S`] have
/// passed. wgpu's GL backend caps one wait at about 4.3 s (`glClientWaitSync`'s u32
/// nanoseconds) whatever the timeout asked for, and a large render on llvmpipe takes
/// longer: a wait that times out is waited again until the work is done or the limit
/// is reached.
pub fn wait(ctx: &GpuContext) -> std::result::Result<(), wgpu::PollError> {
    let started = std::time::Instant::now();
    loop {
        match ctx.device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        }) {
            Err(wgpu::PollError::Timeout) if started.elapsed().as_secs() < MAX_WAIT_S => continue,
            r => return r.map(|_| ()),
        }
    }
}
