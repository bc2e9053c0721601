//! Renderers that read a heightfield as the function z(x, y) it is, instead of as
//! triangles (docs/design.md §7): [`plan`], the image-space kernel for plan views, and
//! [`tracer`], ray casting over a min/max elevation pyramid for every other view.
//! They shade with the same definitions as the ray caster ([`crate::shade`]) at the
//! same positions, so they agree with it.

pub mod plan;
pub mod tracer;

use std::ops::Range;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::camera::{Camera, CameraRay};
use crate::cpu::shade_row;
use crate::image::{Image, RenderOptions};
use crate::perturb::LayerStack;
use crate::shade::{Lighting, Shading};

/// What every sample of a view is shaded with.
pub struct View<'a> {
    /// The camera (for the direction to the eye).
    pub camera: &'a Camera,
    /// The layers.
    pub stack: &'a LayerStack,
    /// Material, lights and colour.
    pub shading: &'a Shading,
    /// The lights in world space ([`Shading::lighting_world`]).
    pub lighting: Lighting,
}

impl<'a> View<'a> {
    /// The view through `camera` of `stack` shaded with `shading`, its lights turned into
    /// world space.
    pub fn new(camera: &'a Camera, stack: &'a LayerStack, shading: &'a Shading) -> View<'a> {
        View {
            camera,
            stack,
            shading,
            lighting: shading.lighting_world(camera),
        }
    }
}

/// A heightfield renderer's per-sample step: the shading normal and radiance where a
/// camera ray meets the terrain, `None` off it.
pub trait TerrainShader: Sync {
    /// Shades `ray` of `view.camera`.
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)>;

    /// Shades image rows `rows` into `out` (one resolved pixel each, row after row,
    /// `opts.supersample`² samples at [`crate::image::sample_position`]). By default one
    /// camera ray per sample through [`TerrainShader::shade`]; a renderer that knows a
    /// faster way to the same samples overrides it.
    fn shade_rows(&self, view: &View, opts: RenderOptions, rows: Range<u32>, out: &mut [Vec4]) {
        let w = view.camera.width as usize;
        for (y, row) in rows.zip(out.chunks_mut(w.max(1))) {
            shade_row(view.camera, opts, y, row, &|ray| self.shade(&ray, view));
        }
    }
}

/// Image rows shaded together by one task ([`TerrainShader::shade_rows`]), so a
/// renderer can share work between neighbouring rows (the plan kernel computes each
/// gradient row once per block instead of once per image row that reads it).
pub const BLOCK_ROWS: usize = 16;

/// Renders `camera`'s view of the terrain with `shader` at every sample, blocks of
/// [`BLOCK_ROWS`] rows on every core.
pub fn render(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Image {
    let view = View::new(camera, stack, shading);
    let w = camera.width as usize;
    let mut pixels = vec![Vec4::ZERO; w * camera.height as usize];
    pixels
        .par_chunks_mut((w * BLOCK_ROWS).max(1))
        .enumerate()
        .for_each(|(b, out)| {
            let y0 = (b * BLOCK_ROWS) as u32;
            let rows = y0..y0 + (out.len() / w.max(1)) as u32;
            shader.shade_rows(&view, opts, rows.clone(), out);
            if let Some(pb) = progress {
                pb.inc(rows.len() as u64);
            }
        });
    Image {
        width: camera.width,
        height: camera.height,
        pixels,
    }
}

/// Image rows `rows` of [`render`] straight to 8-bit RGBA
/// ([`crate::output::png_pixel`]'s encoding) in `rgba` (4 bytes a pixel): each block of
/// rows is shaded into a buffer, put through the relief contrast curve `tone` when there is
/// one, and converted on the core that shaded it, so the float image (16 bytes a pixel)
/// never exists.
#[allow(clippy::too_many_arguments)]
pub fn render_rgba8(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    tone: Option<&crate::display::Tone>,
    rows: std::ops::Range<u32>,
    progress: Option<&indicatif::ProgressBar>,
    rgba: &mut [u8],
) {
    let view = View::new(camera, stack, shading);
    let w = camera.width as usize;
    debug_assert_eq!(rgba.len(), w * 4 * rows.len());
    rgba.par_chunks_mut((w * 4 * BLOCK_ROWS).max(1))
        .enumerate()
        .for_each_init(
            || vec![Vec4::ZERO; w * BLOCK_ROWS],
            |block, (b, out)| {
                let y0 = rows.start + (b * BLOCK_ROWS) as u32;
                let n = out.len() / (w * 4).max(1);
                let block = &mut block[..n * w];
                shader.shade_rows(&view, opts, y0..y0 + n as u32, block);
                if let (Some(t), crate::image::Aov::Shading) = (tone, opts.aov) {
                    t.apply_rows(block);
                }
                crate::output::rgba8_row(block, opts.aov, out);
                if let Some(pb) = progress {
                    pb.inc(n as u64);
                }
            },
        );
}

impl<T: TerrainShader + ?Sized> TerrainShader for &T {
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)> {
        (**self).shade(ray, view)
    }

    fn shade_rows(&self, view: &View, opts: RenderOptions, rows: Range<u32>, out: &mut [Vec4]) {
        (**self).shade_rows(view, opts, rows, out)
    }
}
