//! The CPU renderer: one ray per sample position ([`crate::image::sample_position`])
//! through an obvhs BVH of the surface's mesh, shaded with [`crate::shade::shade_point`],
//! resolved with [`crate::image::SampleSum`]. Parallel over rows with rayon. It is the
//! reference renderer and the fallback when there is no GPU.

mod tracer;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

pub use tracer::{Hit, Tracer};

use crate::camera::{Camera, CameraRay};
use crate::image::{sample_position, Aov, Image, RenderOptions, SampleSum};
use crate::perturb::LayerStack;
use crate::shade::{shade_point, Lighting, Shading};
use crate::surface::Surface;

/// A scene as the ray caster sees it: geometry, layers, shading and camera.
pub struct RenderScene<'a> {
    /// The surface (for frames and UVs).
    pub surface: &'a Surface,
    /// Its BVH.
    pub tracer: &'a Tracer,
    /// The data layers.
    pub stack: &'a LayerStack,
    /// Material, lights, colour.
    pub shading: &'a Shading,
    /// The camera and image size.
    pub camera: &'a Camera,
}

impl RenderScene<'_> {
    /// World shading normal and linear Phong colour where the ray from `origin` along
    /// unit `dir` first hits the surface; `lighting` is [`Shading::lighting_world`].
    #[inline]
    pub fn shade_ray(&self, origin: Vec3, dir: Vec3, lighting: &Lighting) -> Option<(Vec3, Vec3)> {
        let hit = self.tracer.intersect(origin, dir)?;
        let (frame, uv) = self.surface.frame_at(hit.triangle, hit.bary);
        let v = self.camera.to_eye(origin + dir * hit.t);
        Some(shade_point(&frame, uv, v, self.stack, self.shading, lighting))
    }
}

/// Renders the scene: every pixel's N x N sub-pixel samples, resolved.
pub fn render(scene: &RenderScene, opts: RenderOptions, progress: Option<&indicatif::ProgressBar>) -> Image {
    let lighting = scene.shading.lighting_world(scene.camera);
    render_samples(scene.camera, opts, progress, |ray| {
        scene.shade_ray(ray.origin, ray.dir, &lighting)
    })
}

/// The per-pixel loop every CPU renderer shares: for each pixel of `camera`'s image (rows
/// in parallel), the camera ray of each of its N x N sample positions goes to `shade`,
/// which returns the shading normal and radiance where it meets the surface; the samples
/// are resolved with [`SampleSum`]. `progress` counts rows.
pub fn render_samples(
    camera: &Camera,
    opts: RenderOptions,
    progress: Option<&indicatif::ProgressBar>,
    shade: impl Fn(CameraRay) -> Option<(Vec3, Vec3)> + Sync,
) -> Image {
    render_by_rows(camera, progress, |y, row| shade_row(camera, opts, y, row, &shade))
}

/// `camera`'s image made row by row, rows on every core: `row(y, pixels)` fills row `y`.
/// `progress` counts rows.
pub fn render_by_rows(
    camera: &Camera,
    progress: Option<&indicatif::ProgressBar>,
    row: impl Fn(u32, &mut [Vec4]) + Sync,
) -> Image {
    let w = camera.width as usize;
    let mut pixels = vec![Vec4::ZERO; w * camera.height as usize];
    pixels.par_chunks_mut(w.max(1)).enumerate().for_each(|(y, out)| {
        row(y as u32, out);
        if let Some(pb) = progress {
            pb.inc(1);
        }
    });
    Image {
        width: camera.width,
        height: camera.height,
        pixels,
    }
}

/// Image row `y` of `camera` into `out`: each pixel's N x N sample rays to `shade`,
/// resolved with [`SampleSum`].
#[inline]
pub fn shade_row(
    camera: &Camera,
    opts: RenderOptions,
    y: u32,
    out: &mut [Vec4],
    shade: &(impl Fn(CameraRay) -> Option<(Vec3, Vec3)> + ?Sized),
) {
    let ss = opts.supersample.max(1);
    for (x, px) in out.iter_mut().enumerate() {
        let mut samples = SampleSum::default();
        for sy in 0..ss {
            for sx in 0..ss {
                let ray = camera.ray(sample_position(x as u32, y, sx, sy, ss));
                if let Some((n, c)) = shade(ray) {
                    samples.add(if opts.aov == Aov::Normal { n } else { c });
                }
            }
        }
        *px = samples.resolve(ss, opts.aov);
    }
}
