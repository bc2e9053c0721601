//! Plan views of a heightfield as an image-space kernel: an orthographic camera looking
//! straight down sees, at each sample, the terrain point straight below it, so no ray is
//! traced and no triangle or BVH is built. The sample's UV is the linear map of its
//! (x, z), which is what barycentric interpolation on the terrain mesh gives; coverage is
//! the full-resolution terrain mesh's (a cell-centre quad with four valid corners, or the
//! triangle that three valid corners keep); the frame, the composed perturbation and
//! Phong are [`crate::shade::shade_point`]'s, as in the ray caster.

use glam::{Vec2, Vec3};

use super::{TerrainShader, View};
use crate::camera::{Camera, CameraRay, Projection};
use crate::shade::shade_point;
use crate::surface::tangent::FrameMethod;
use crate::surface::{Frame, HeightField, Source, Surface};

/// Largest horizontal drift, in cells, between where a sample's ray meets the terrain and
/// the point straight below the sample, over the terrain's elevation range, for a view to
/// count as a plan view.
pub const MAX_DRIFT_CELLS: f32 = 1e-3;

/// A heightfield seen in plan view: what the kernel needs to map samples to UV.
pub struct PlanView<'a> {
    hf: &'a HeightField,
    /// World (x, z) of UV (0, 0): the raster's north-west cell edge.
    origin: Vec2,
    /// World size of the raster's cell-edge extent, metres.
    extent: Vec2,
    /// Elevation (world y) halfway through the terrain's range.
    y_mid: f32,
}

impl<'a> PlanView<'a> {
    /// The plan view of `surface` through `camera`, or `None` when the kernel does not
    /// apply: not a heightfield, Mitsuba's per-triangle frames, a perspective camera, or a
    /// view direction whose drift over the elevation range exceeds [`MAX_DRIFT_CELLS`].
    pub fn of(surface: &'a Surface, camera: &Camera) -> Option<PlanView<'a>> {
        let Source::HeightField(hf) = &surface.source else {
            return None;
        };
        if surface.frames == FrameMethod::Mitsuba || !matches!(camera.projection, Projection::Orthographic { .. }) {
            return None;
        }
        let (lo, hi) = hf.bounds();
        let d = camera.forward;
        let slant = Vec2::new(d.x, d.z).length() / (-d.y).max(1e-30);
        let drift = slant * (hi.y - lo.y).max(0.0);
        let within = drift
            .partial_cmp(&(MAX_DRIFT_CELLS * hf.dx.min(hf.dy)))
            .is_some_and(|o| o.is_le());
        if d.y >= 0.0 || !within {
            return None;
        }
        let extent = hf.extent();
        Some(PlanView {
            hf,
            origin: -0.5 * extent,
            extent,
            y_mid: 0.5 * (lo.y + hi.y),
        })
    }

    /// UV of the terrain point below `ray`'s sample (where it crosses the mid elevation).
    #[inline]
    pub fn uv(&self, ray: &CameraRay) -> Vec2 {
        let t = (ray.origin.y - self.y_mid) / -ray.dir.y;
        let p = ray.origin + ray.dir * t;
        (Vec2::new(p.x, p.z) - self.origin) / self.extent
    }

    /// True when `uv` lies on the full-resolution terrain mesh: inside the cell-centre
    /// grid, on a quad with four valid corners or on the triangle three valid corners keep
    /// ([`HeightField::to_mesh`]'s rule).
    #[inline]
    pub fn covered(&self, uv: Vec2) -> bool {
        let hf = self.hf;
        let (w, h) = (hf.width, hf.height);
        let fx = uv.x * w as f32 - 0.5;
        let fy = uv.y * h as f32 - 0.5;
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (w - 1) as f32 && fy <= (h - 1) as f32) || w < 2 || h < 2 {
            return false;
        }
        let i = (fx.floor() as usize).min(w - 2);
        let j = (fy.floor() as usize).min(h - 2);
        let (lx, ly) = (fx - i as f32, fy - j as f32);
        let ok = |i: usize, j: usize| hf.z(i, j).is_finite();
        match (ok(i, j), ok(i + 1, j), ok(i, j + 1), ok(i + 1, j + 1)) {
            (true, true, true, true) => true,
            (false, true, true, true) => lx + ly >= 1.0,
            (true, false, true, true) => ly >= lx,
            (true, true, false, true) => lx >= ly,
            (true, true, true, false) => lx + ly <= 1.0,
            _ => false,
        }
    }
}

impl TerrainShader for PlanView<'_> {
    /// The shading normal and radiance below `ray`'s sample, `None` off the terrain.
    #[inline]
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)> {
        let uv = self.uv(ray);
        if !self.covered(uv) {
            return None;
        }
        let frame = Frame::for_heightfield_normal(self.hf.normal_at_uv(uv)?);
        let v = view.camera.to_eye(ray.origin);
        Some(shade_point(&frame, uv, v, view.stack, view.shading, &view.lighting))
    }
}
