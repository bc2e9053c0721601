//! Drawing an uploaded scene: one pass into colour and depth targets, a headless render
//! at `supersample` times the resolution resolved like the CPU's, and frame timing.

use glam::Vec4;

use super::context::GpuContext;
use super::readback::{offscreen_targets, read_texture, wait};
use super::upload::GpuScene;
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::image::{Aov, Image, RenderOptions, SampleSum};
use crate::perturb::LayerStack;
use crate::shade::Shading;
use crate::surface::Surface;

impl GpuScene {
    /// Records a draw of the surface into `color`/`depth` views (cleared first).
    pub fn draw(&self, encoder: &mut wgpu::CommandEncoder, color: &wgpu::TextureView, depth: &wgpu::TextureView) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("drape"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: color,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, self.vertices.slice(..));
        match &self.indices {
            Some((ix, n)) => {
                pass.set_index_buffer(ix.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..*n, 0, 0..1);
            }
            None => pass.draw(0..self.vertex_count, 0..1),
        }
    }
}

/// Renders one image headless: draws at `supersample` times the resolution (the same
/// stratified sample positions as the CPU renderer) and resolves each N x N block.
pub fn render(
    ctx: &GpuContext,
    surface: &Surface,
    stack: &LayerStack,
    shading: &Shading,
    camera: &Camera,
    opts: RenderOptions,
) -> Result<Image> {
    ctx.checked(|| {
        let mut scene = GpuScene::new(ctx, surface, stack, shading)?;
        render_scene(ctx, &mut scene, shading, camera, opts)
    })
}

/// Renders an uploaded scene (see [`render`]).
pub fn render_scene(
    ctx: &GpuContext,
    scene: &mut GpuScene,
    shading: &Shading,
    camera: &Camera,
    opts: RenderOptions,
) -> Result<Image> {
    let ss = opts.supersample.max(1);
    let (w, h) = (camera.width * ss, camera.height * ss);
    let max = ctx.device.limits().max_texture_dimension_2d;
    if w > max || h > max {
        return Err(Error::Device(format!(
            "{w} x {h} sample target exceeds the GPU's {max} px texture limit; lower --size or --supersample, or use --backend cpu"
        )));
    }
    // A camera of the full sample resolution puts samples exactly where the CPU's are.
    let sample_cam = Camera {
        width: w,
        height: h,
        ..*camera
    };
    let samples = ctx.checked(|| {
        scene.set_view(ctx, &sample_cam, shading, opts.aov);
        let (target, depth) = offscreen_targets(ctx, w, h);
        let mut encoder = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("drape") });
        scene.draw(
            &mut encoder,
            &target.create_view(&Default::default()),
            &depth.create_view(&Default::default()),
        );
        ctx.queue.submit([encoder.finish()]);
        Ok(read_texture(ctx, &target)?.pixels)
    })?;
    Ok(resolve(&samples, camera.width, camera.height, ss, opts.aov))
}

/// Times `n` frames of an uploaded scene drawn to an offscreen target (draw, submit,
/// wait; no readback): what an interactive view costs per frame.
pub fn time_frames(
    ctx: &GpuContext,
    scene: &mut GpuScene,
    shading: &Shading,
    camera: &Camera,
    n: usize,
) -> Vec<std::time::Duration> {
    scene.set_view(ctx, camera, shading, Aov::Shading);
    let (color, depth) = offscreen_targets(ctx, camera.width, camera.height);
    let (cv, dv) = (
        color.create_view(&Default::default()),
        depth.create_view(&Default::default()),
    );
    (0..n)
        .map(|_| {
            let t = std::time::Instant::now();
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            scene.draw(&mut encoder, &cv, &dv);
            ctx.queue.submit([encoder.finish()]);
            let _ = wait(ctx);
            t.elapsed()
        })
        .collect()
}

/// Resolves N x N sample blocks (covered samples have alpha > 0) with
/// [`SampleSum::resolve`], as the CPU renderer does.
fn resolve(samples: &[Vec4], width: u32, height: u32, ss: u32, aov: Aov) -> Image {
    let (w, h, n) = (width as usize, height as usize, ss as usize);
    let mut pixels = vec![Vec4::ZERO; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut sum = SampleSum::default();
            for sy in 0..n {
                for sx in 0..n {
                    let s = samples[(y * n + sy) * w * n + x * n + sx];
                    if s.w > 0.0 {
                        sum.add(s.truncate());
                    }
                }
            }
            pixels[y * w + x] = sum.resolve(ss, aov);
        }
    }
    Image { width, height, pixels }
}
