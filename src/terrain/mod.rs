//! Renderers that read a heightfield as the function z(x, y) it is, instead of as
//! triangles (docs/design.md §7): [`plan`], the image-space kernel for plan views, and
//! [`tracer`], ray casting over a min/max elevation pyramid for every other view.
//! They shade with the same definitions as the ray caster ([`crate::shade`]) at the
//! same positions, so they agree with it.

pub mod plan;
pub mod tracer;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use crate::camera::{Camera, CameraRay};
use crate::cpu::{render_by_rows, shade_row};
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

    /// Shades image row `y` into `out` (one resolved pixel each, `opts.supersample`²
    /// samples at [`crate::image::sample_position`]). By default one camera ray per
    /// sample through [`TerrainShader::shade`]; a renderer that knows a faster way to
    /// the same samples overrides it.
    fn shade_row(&self, view: &View, opts: RenderOptions, y: u32, out: &mut [Vec4]) {
        shade_row(view.camera, opts, y, out, &|ray| self.shade(&ray, view));
    }
}

/// Renders `camera`'s view of the terrain with `shader` at every sample, rows on every
/// core.
pub fn render(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Image {
    let view = View::new(camera, stack, shading);
    render_by_rows(camera, progress, |y, row| shader.shade_row(&view, opts, y, row))
}

/// Image rows `rows` of [`render`] straight to 8-bit RGBA
/// ([`crate::output::png_pixel`]'s encoding) in `rgba` (4 bytes a pixel): each row is
/// shaded into a row buffer and converted on the core that shaded it, so the float image
/// (16 bytes a pixel) never exists.
#[allow(clippy::too_many_arguments)]
pub fn render_rgba8(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    rows: std::ops::Range<u32>,
    progress: Option<&indicatif::ProgressBar>,
    rgba: &mut [u8],
) {
    let view = View::new(camera, stack, shading);
    let w = camera.width as usize;
    debug_assert_eq!(rgba.len(), w * 4 * rows.len());
    rgba.par_chunks_mut(w * 4).enumerate().for_each_init(
        || vec![Vec4::ZERO; w],
        |row, (k, out)| {
            shader.shade_row(&view, opts, rows.start + k as u32, row);
            crate::output::rgba8_row(row, opts.aov, out);
            if let Some(pb) = progress {
                pb.inc(1);
            }
        },
    );
}

impl<T: TerrainShader + ?Sized> TerrainShader for &T {
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)> {
        (**self).shade(ray, view)
    }

    fn shade_row(&self, view: &View, opts: RenderOptions, y: u32, out: &mut [Vec4]) {
        (**self).shade_row(view, opts, y, out)
    }
}
