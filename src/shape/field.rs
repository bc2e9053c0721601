//! The field the shape analysis walks on: per texel a world position and a unit world
//! shading normal (surface normal with the composed perturbation), NaN off the surface.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::perturb::LayerStack;
use crate::shade::world_shading_normal;
use crate::surface::{Frame, Source, Surface};

/// World positions and unit shading normals on a `width x height` texel grid over UV
/// [0,1]² (texel (i, j) at uv = ((i+0.5)/W, (j+0.5)/H)); NaN where there is no surface.
#[derive(Clone, Debug)]
pub struct NormalField {
    /// Grid width, texels.
    pub width: usize,
    /// Grid height, texels.
    pub height: usize,
    /// World position per texel (world units: metres on terrain).
    pub positions: Vec<Vec3>,
    /// Unit world shading normal per texel.
    pub normals: Vec<Vec3>,
}

impl NormalField {
    /// A field from `f(i, j) -> Some((position, normal))`, `None` where there is no surface.
    /// The normal is normalised here.
    pub fn from_fn(
        width: usize,
        height: usize,
        f: impl Fn(usize, usize) -> Option<(Vec3, Vec3)> + Sync,
    ) -> NormalField {
        Self::collect(width, height, |i, j| match f(i, j) {
            Some((p, n)) if n.is_finite() && n.length_squared() > 0.0 => Some((p, n.normalize())),
            _ => None,
        })
    }

    /// A field from `f(i, j) -> Some((position, unit normal))`; cells whose position or
    /// normal is not finite are off the surface.
    fn collect(width: usize, height: usize, f: impl Fn(usize, usize) -> Option<(Vec3, Vec3)> + Sync) -> NormalField {
        // zeroed pages (calloc: no serial fill of the 24 bytes a texel), each texel then
        // written once on the core that computes it, NaN off the surface
        let mut positions: Vec<Vec3> = bytemuck::zeroed_vec(width * height);
        let mut normals: Vec<Vec3> = bytemuck::zeroed_vec(width * height);
        positions
            .par_chunks_mut(width.max(1))
            .zip(normals.par_chunks_mut(width.max(1)))
            .enumerate()
            .for_each(|(j, (ps, ns))| {
                for (i, (p_out, n_out)) in ps.iter_mut().zip(ns.iter_mut()).enumerate() {
                    (*p_out, *n_out) = match f(i, j) {
                        Some((p, n)) if p.is_finite() && n.is_finite() => (p, n),
                        _ => (Vec3::NAN, Vec3::NAN),
                    };
                }
            });
        NormalField {
            width,
            height,
            positions,
            normals,
        }
    }

    /// A normal field over the plane z = 0 (x east, y north, +z up), `cell` world units per
    /// texel, centred on the origin: `normal(x, y)` gives the normal at world (x, y). For
    /// analytic test surfaces given as normal fields (a sphere cap's normals on a flat grid).
    pub fn planar(width: usize, height: usize, cell: f32, normal: impl Fn(Vec2) -> Vec3 + Sync) -> NormalField {
        Self::from_fn(width, height, |i, j| {
            let xy = Vec2::new(
                (i as f32 + 0.5 - 0.5 * width as f32) * cell,
                (0.5 * height as f32 - j as f32 - 0.5) * cell,
            );
            Some((xy.extend(0.0), normal(xy)))
        })
    }

    /// An analytic check field on `n x n` texels of `cell` world units: principal
    /// curvatures `(ka, kb)` (1/world unit) along axes rotated `phi_deg` from x, as the
    /// normals `N = (ka a, kb b, sqrt(1 - ...))` in the rotated (a, b) axes, so the shape
    /// operator on the plane is exactly diag(ka, kb) everywhere: (1, 1) is a sphere's cap,
    /// (-1, -1) a cup, (1, 0) a cylinder, (1, -1) a symmetric saddle. Keep
    /// `max(|ka|, |kb|) * n * cell` below 1.4 so the normals exist.
    pub fn quadric(ka: f32, kb: f32, phi_deg: f32, n: usize, cell: f32) -> NormalField {
        let (s, c) = phi_deg.to_radians().sin_cos();
        Self::planar(n, n, cell, move |p| {
            let (a, b) = (c * p.x + s * p.y, -s * p.x + c * p.y);
            let (na, nb) = (ka * a, kb * b);
            let (nx, ny) = (c * na - s * nb, s * na + c * nb);
            Vec3::new(nx, ny, (1.0 - nx * nx - ny * ny).max(0.0).sqrt())
        })
    }

    /// The bump map alone: the composed tangent-space normal of `stack` over a flat
    /// `extent` (world units, x east, y north = up the image, +z up) on a `width x height`
    /// grid — what the seed analyses in Figures 2.27 and 2.28.
    pub fn of_layers(stack: &LayerStack, width: usize, height: usize, extent: Vec2) -> NormalField {
        Self::from_fn(width, height, |i, j| {
            let uv = Vec2::new((i as f32 + 0.5) / width as f32, (j as f32 + 0.5) / height as f32);
            let p = Vec3::new((uv.x - 0.5) * extent.x, (0.5 - uv.y) * extent.y, 0.0);
            Some((p, stack.tangent_normal(uv)))
        })
    }

    /// The shading-normal field of `surface` with the layers of `stack` composed, sampled
    /// on a `width x height` UV grid: on a heightfield from the DEM (bilinear elevation and
    /// gradients, analytic frames); on a mesh from the triangles covering each UV texel
    /// (the renderer's frames), NaN where no triangle covers it.
    pub fn from_surface(surface: &Surface, stack: &LayerStack, width: usize, height: usize) -> NormalField {
        let uv_of = |i: usize, j: usize| Vec2::new((i as f32 + 0.5) / width as f32, (j as f32 + 0.5) / height as f32);
        match &surface.source {
            Source::HeightField(hf) => {
                let ext = hf.extent();
                hf.prepare_gradients_for(width * height);
                let bare = stack.layers().is_empty();
                if (width, height) == (hf.width, hf.height) {
                    // the DEM's own grid: texel centres are cell centres, so each texel is
                    // its cell (a hole is off the surface), with no bilinear lookups
                    return Self::collect(width, height, |i, j| {
                        let uv = uv_of(i, j);
                        let n = hf.normal(i, j)?;
                        let p = Vec3::new((uv.x - 0.5) * ext.x, hf.z(i, j) * hf.exaggeration, (uv.y - 0.5) * ext.y);
                        if bare {
                            return Some((p, n));
                        }
                        let frame = Frame::for_heightfield_normal(n);
                        Some((p, world_shading_normal(&frame, stack.tangent_normal(uv))))
                    });
                }
                Self::collect(width, height, |i, j| {
                    let uv = uv_of(i, j);
                    let z = hf.elevation_at_uv(uv);
                    let n = hf.normal_at_uv(uv)?;
                    let p = Vec3::new((uv.x - 0.5) * ext.x, z * hf.exaggeration, (uv.y - 0.5) * ext.y);
                    let frame = Frame::for_heightfield_normal(n);
                    Some((p, world_shading_normal(&frame, stack.tangent_normal(uv))))
                })
            }
            Source::Mesh(_) => {
                let located = crate::surface::locate_uv_texels(surface.mesh(), width, height);
                let m = surface.mesh();
                Self::collect(width, height, |i, j| {
                    let (tri, bary) = located[j * width + i]?;
                    let [a, b, c] = m.triangles[tri as usize].map(|v| v as usize);
                    let p = m.positions[a] * bary.x + m.positions[b] * bary.y + m.positions[c] * bary.z;
                    let (frame, uv) = surface.frame_at(tri as usize, bary);
                    Some((p, world_shading_normal(&frame, stack.tangent_normal(uv))))
                })
            }
        }
    }

    /// The analysis grid for a surface: the DEM's own grid on terrain, the UV bake's on a
    /// mesh, refined to the finest layer map so every spot is resolved, at most `max_side`
    /// texels a side (aspect kept).
    pub fn grid_size_for(surface: &Surface, stack: &LayerStack, max_side: usize) -> (usize, usize) {
        let (mut w, mut h) = match &surface.source {
            Source::HeightField(hf) => (hf.width, hf.height),
            Source::Mesh(bake) => (bake.texels.width, bake.texels.height),
        };
        for l in stack.layers() {
            w = w.max(l.perturbation.width);
            h = h.max(l.perturbation.height);
        }
        let long = w.max(h);
        if long > max_side {
            let s = max_side as f64 / long as f64;
            w = ((w as f64 * s).round() as usize).max(1);
            h = ((h as f64 * s).round() as usize).max(1);
        }
        (w.max(3), h.max(3))
    }

    /// True when texel `k` is on the surface.
    #[inline]
    pub fn valid(&self, k: usize) -> bool {
        !self.normals[k].x.is_nan()
    }

    /// Position and normal of texel (i, j); `None` outside the grid or off the surface.
    #[inline]
    pub fn texel(&self, i: isize, j: isize) -> Option<(Vec3, Vec3)> {
        if i < 0 || j < 0 || i >= self.width as isize || j >= self.height as isize {
            return None;
        }
        let k = j as usize * self.width + i as usize;
        self.valid(k).then(|| (self.positions[k], self.normals[k]))
    }

    /// Bilinear position and renormalised normal at fractional texel coordinates `(x, y)`
    /// (texel centres at integers); `None` outside the grid or when any of the four texels
    /// is off the surface.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> Option<(Vec3, Vec3)> {
        if !(x >= 0.0 && y >= 0.0 && x <= (self.width - 1) as f32 && y <= (self.height - 1) as f32) {
            return None;
        }
        // 0 <= x, y (checked above), grids under 2^31 a side: truncation is floor,
        // without a libm call
        let i0 = (x as i32 as usize).min(self.width - 2);
        let j0 = (y as i32 as usize).min(self.height - 2);
        let (fx, fy) = (x - i0 as f32, y - j0 as f32);
        let k00 = j0 * self.width + i0;
        let k = [k00, k00 + 1, k00 + self.width, k00 + self.width + 1];
        let (gx, gy) = (1.0 - fx, 1.0 - fy);
        let wgt = [gx * gy, fx * gy, gx * fy, fx * fy];
        let (ps, ns) = (&self.positions, &self.normals);
        // the common case, four corners on the surface: no per-corner tests
        if k.iter().all(|&q| self.valid(q)) {
            let p = ps[k[0]] * wgt[0] + ps[k[1]] * wgt[1] + ps[k[2]] * wgt[2] + ps[k[3]] * wgt[3];
            let n = ns[k[0]] * wgt[0] + ns[k[1]] * wgt[1] + ns[k[2]] * wgt[2] + ns[k[3]] * wgt[3];
            return Some((p, n.normalize_or_zero()));
        }
        let (mut p, mut n) = (Vec3::ZERO, Vec3::ZERO);
        for q in 0..4 {
            if wgt[q] == 0.0 {
                continue;
            }
            if !self.valid(k[q]) {
                return None;
            }
            p += ps[k[q]] * wgt[q];
            n += ns[k[q]] * wgt[q];
        }
        Some((p, n.normalize_or_zero()))
    }
}
