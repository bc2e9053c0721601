//! The CPU renderer: one ray per pixel centre (or N x N stratified sub-pixel positions)
//! through an obvhs BVH, the perturbation composed per sample, shaded with
//! [`crate::shade::phong`]. Parallel over rows with rayon. It is the reference renderer
//! and the fallback when there is no GPU.

mod tracer;

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

pub use tracer::{Hit, Tracer};

use crate::camera::Camera;
use crate::colormap::ColorMap;
use crate::grid::Grid;
use crate::perturb::LayerStack;
use crate::shade::{phong, Light, Lighting, Material};
use crate::surface::Surface;

/// What the renderer writes per pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Aov {
    /// Linear Phong radiance.
    #[default]
    Shading,
    /// World-space unit shading normal (x, y, z in r, g, b).
    Normal,
}

/// Diffuse colour Od driven by data: `t` in 0..1 per texel (NaN where there is no data,
/// which falls back to the material's Od), looked up in a colour map.
#[derive(Clone, Debug)]
pub struct ColorField {
    /// Normalised data per texel over UV [0,1]².
    pub t: Grid<f32>,
    /// The colour map.
    pub map: ColorMap,
}

/// Everything shading needs besides the geometry.
#[derive(Clone, Debug)]
pub struct Shading {
    /// Phong parameters.
    pub material: Material,
    /// Ambient intensity Ia and lights, directions in *view space*.
    pub lighting_view: Lighting,
    /// Optional data-driven diffuse colour.
    pub color: Option<ColorField>,
}

impl Shading {
    /// The lights turned into world space for `camera`.
    pub fn lighting_world(&self, camera: &Camera) -> Lighting {
        Lighting {
            ambient: self.lighting_view.ambient,
            lights: self
                .lighting_view
                .lights
                .iter()
                .map(|l| Light {
                    dir: camera.view_to_world(l.dir).normalize(),
                    intensity: l.intensity,
                })
                .collect(),
        }
    }

    /// Diffuse colour at `uv`.
    #[inline]
    pub fn od_at(&self, uv: Vec2) -> Vec3 {
        match &self.color {
            Some(c) => {
                let t = c.t.sample_valid(uv);
                if t.is_finite() {
                    c.map.eval(t)
                } else {
                    self.material.od
                }
            }
            None => self.material.od,
        }
    }
}

/// A rendered image: linear RGBA, premultiplied by coverage (alpha 0 = background).
#[derive(Clone, Debug)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major pixels, row 0 at the top.
    pub pixels: Vec<Vec4>,
}

/// Options of one render.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Sub-pixel samples per axis (1 = pixel centres only).
    pub supersample: u32,
    /// What to write.
    pub aov: Aov,
}

/// A scene as the renderer sees it: geometry, layers, shading and camera.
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
        let p = origin + dir * hit.t;
        let v = self.camera.to_eye(p);
        let mut n = frame.to_world(self.stack.tangent_normal(uv)).normalize();
        if frame.n.dot(v) < 0.0 {
            // Seen from behind: mirror the normal through the tangent plane (two-sided).
            n -= 2.0 * n.dot(frame.n) * frame.n;
        }
        let od = self.shading.od_at(uv);
        Some((n, phong(n, v, od, &self.shading.material, lighting)))
    }
}

/// Renders the scene: every pixel's N x N sub-pixel samples, averaged.
pub fn render(scene: &RenderScene, opts: RenderOptions, progress: Option<&indicatif::ProgressBar>) -> Image {
    let camera = scene.camera;
    let (w, h) = (camera.width as usize, camera.height as usize);
    let ss = opts.supersample.max(1);
    let lighting = scene.shading.lighting_world(camera);
    let mut pixels = vec![Vec4::ZERO; w * h];
    pixels.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let mut sum = Vec3::ZERO;
            let mut hits = 0u32;
            for sy in 0..ss {
                for sx in 0..ss {
                    let p = Vec2::new(
                        x as f32 + (sx as f32 + 0.5) / ss as f32,
                        y as f32 + (sy as f32 + 0.5) / ss as f32,
                    );
                    let ray = camera.ray(p);
                    if let Some((n, c)) = scene.shade_ray(ray.origin, ray.dir, &lighting) {
                        sum += if opts.aov == Aov::Normal { n } else { c };
                        hits += 1;
                    }
                }
            }
            let n = (ss * ss) as f32;
            *out = match opts.aov {
                Aov::Shading => (sum / n).extend(hits as f32 / n),
                Aov::Normal if hits > 0 => sum.normalize_or_zero().extend(hits as f32 / n),
                Aov::Normal => Vec4::ZERO,
            };
        }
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
