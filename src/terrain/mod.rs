//! Renderers that read a heightfield as the function z(x, y) it is, instead of as
//! triangles (docs/design.md §7): [`plan`], the image-space kernel for plan views, and
//! [`tracer`], ray casting over a min/max elevation pyramid for every other view.
//! They shade with the same definitions as the ray caster ([`crate::shade`]) at the
//! same positions, so they agree with it.

pub mod plan;
pub mod tracer;

use glam::Vec3;

use crate::camera::{Camera, CameraRay};
use crate::cpu::{render_rows, render_samples};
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

/// A heightfield renderer's per-sample step: the shading normal and radiance where a
/// camera ray meets the terrain, `None` off it.
pub trait TerrainShader: Sync {
    /// Shades `ray` of `view.camera`.
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)>;
}

/// Renders `camera`'s view of the terrain with `shader` at every sample.
pub fn render(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    progress: Option<&indicatif::ProgressBar>,
) -> Image {
    let view = View {
        camera,
        stack,
        shading,
        lighting: shading.lighting_world(camera),
    };
    render_samples(camera, opts, progress, |ray| shader.shade(&ray, &view))
}

/// [`render`] band by band, each band of `band_rows` rows handed to `sink` (first row,
/// pixels) as soon as it is shaded, so the whole float image never exists at once.
#[allow(clippy::too_many_arguments)]
pub fn render_bands(
    shader: &impl TerrainShader,
    camera: &Camera,
    stack: &LayerStack,
    shading: &Shading,
    opts: RenderOptions,
    band_rows: u32,
    progress: Option<&indicatif::ProgressBar>,
    mut sink: impl FnMut(u32, &[glam::Vec4]),
) {
    let view = View {
        camera,
        stack,
        shading,
        lighting: shading.lighting_world(camera),
    };
    let shade = |ray: CameraRay| shader.shade(&ray, &view);
    let mut y = 0;
    while y < camera.height {
        let end = (y + band_rows.max(1)).min(camera.height);
        sink(y, &render_rows(camera, opts, y..end, progress, &shade));
        y = end;
    }
}

impl<T: TerrainShader + ?Sized> TerrainShader for &T {
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)> {
        (**self).shade(ray, view)
    }
}
