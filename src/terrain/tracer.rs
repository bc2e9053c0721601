//! Ray casting a heightfield itself (docs/design.md §7): a min/max elevation pyramid over
//! the terrain's cell-centre quads (maximum mipmaps, Tevs, Ihrke and Seidel 2008) culls
//! empty space, and each quad the ray reaches is intersected as the same two triangles
//! the terrain mesh has ([`HeightField::to_mesh`] at stride 1), so the hit is the mesh
//! path's hit on the full-resolution terrain. No mesh and no BVH are built.
//!
//! Memory: the elevations the heightfield already holds, plus the pyramid's levels above
//! the quads, 2 x 4 bytes per node: 8/3 bytes per cell (levels 1.. of a quadtree).

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::{TerrainShader, View};
use crate::camera::CameraRay;
use crate::shade::shade_point;
use crate::surface::tangent::FrameMethod;
use crate::surface::{Frame, HeightField, Source, Surface};

/// One level of the pyramid: node (x, y) covers quads `[x 2^L, (x+1) 2^L)` along each
/// axis; min and max world elevation (exaggeration applied) of the valid vertices of its
/// triangles (+inf / -inf when it has none).
struct Level {
    width: usize,
    height: usize,
    min: Vec<f32>,
    max: Vec<f32>,
}

/// A heightfield ready to be ray cast.
pub struct HeightTracer<'a> {
    hf: &'a HeightField,
    /// Levels 1.. of the pyramid (level 0, the quads, is read from the elevations).
    levels: Vec<Level>,
    /// World x of cell column 0's centre and z of row 0's centre.
    origin: Vec2,
}

/// A ray's hit on the terrain: distance along the ray and the world point.
#[derive(Clone, Copy, Debug)]
pub struct TerrainHit {
    /// Distance along the unit ray.
    pub t: f32,
    /// The world point.
    pub point: Vec3,
}

impl<'a> HeightTracer<'a> {
    /// The tracer for `surface`, or `None` when it is not a heightfield or shades with
    /// Mitsuba's per-triangle frames (which need the mesh's triangles).
    pub fn of(surface: &'a Surface) -> Option<HeightTracer<'a>> {
        match &surface.source {
            Source::HeightField(hf) if surface.frames != FrameMethod::Mitsuba && hf.width >= 2 && hf.height >= 2 => {
                Some(HeightTracer::new(hf))
            }
            _ => None,
        }
    }

    /// Builds the pyramid over `hf` (in parallel by rows).
    pub fn new(hf: &'a HeightField) -> HeightTracer<'a> {
        let (qw, qh) = (hf.width - 1, hf.height - 1);
        let e = hf.exaggeration;
        // level 1 straight from the elevations: 2 x 2 quads = up to 3 x 3 cells
        let (w1, h1) = (qw.div_ceil(2), qh.div_ceil(2));
        let mut min = vec![f32::INFINITY; w1 * h1];
        let mut max = vec![f32::NEG_INFINITY; w1 * h1];
        min.par_chunks_mut(w1)
            .zip(max.par_chunks_mut(w1))
            .enumerate()
            .for_each(|(y, (lo, hi))| {
                for x in 0..w1 {
                    for j in 2 * y..(2 * y + 2).min(qh) {
                        for i in 2 * x..(2 * x + 2).min(qw) {
                            if let Some((a, b)) = quad_range(hf, i, j) {
                                lo[x] = lo[x].min(a * e);
                                hi[x] = hi[x].max(b * e);
                            }
                        }
                    }
                }
            });
        let mut levels = vec![Level {
            width: w1,
            height: h1,
            min,
            max,
        }];
        while levels.last().is_some_and(|l| l.width > 1 || l.height > 1) {
            let below = levels.last().unwrap();
            levels.push(coarser(below));
        }
        HeightTracer {
            hf,
            levels,
            origin: Vec2::new(0.5 * hf.dx - 0.5 * hf.extent().x, 0.5 * hf.dy - 0.5 * hf.extent().y),
        }
    }

    /// World x range of quads `[i0, i1)` and z range of quads `[j0, j1)`.
    #[inline]
    fn span(&self, i0: usize, i1: usize, j0: usize, j1: usize) -> (Vec2, Vec2) {
        let hf = self.hf;
        (
            Vec2::new(self.origin.x + i0 as f32 * hf.dx, self.origin.x + i1 as f32 * hf.dx),
            Vec2::new(self.origin.y + j0 as f32 * hf.dy, self.origin.y + j1 as f32 * hf.dy),
        )
    }

    /// The first hit of the ray from `o` along unit `d`, if any.
    pub fn intersect(&self, o: Vec3, d: Vec3) -> Option<TerrainHit> {
        let inv = Vec3::ONE / d;
        let (qw, qh) = (self.hf.width - 1, self.hf.height - 1);
        let mut best = f32::INFINITY;
        // (level, x, y, entry t); level 0 = a quad. Depth first, so at most 3 siblings
        // wait per level: a fixed array on the stack, no allocation per ray.
        let mut stack = [(0usize, 0usize, 0usize, 0.0f32); MAX_STACK];
        let top = self.levels.len();
        stack[0] = (top, 0, 0, 0.0);
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (level, x, y, t_in) = stack[len];
            if t_in >= best {
                continue;
            }
            if level == 0 {
                if let Some(t) = self.intersect_quad(x, y, o, d) {
                    best = best.min(t);
                }
                continue;
            }
            // children of (level, x, y) at level - 1, nearest pushed last
            let scale = 1usize << (level - 1);
            let (cw, ch) = if level == 1 {
                (qw, qh)
            } else {
                let l = &self.levels[level - 2];
                (l.width, l.height)
            };
            let mut kids: [(usize, usize, f32); 4] = [(0, 0, f32::INFINITY); 4];
            let mut n = 0;
            for cy in 2 * y..(2 * y + 2).min(ch) {
                for cx in 2 * x..(2 * x + 2).min(cw) {
                    let (lo, hi) = if level == 1 {
                        match quad_range(self.hf, cx, cy) {
                            Some((a, b)) => (a * self.hf.exaggeration, b * self.hf.exaggeration),
                            None => continue,
                        }
                    } else {
                        let l = &self.levels[level - 2];
                        (l.min[cy * l.width + cx], l.max[cy * l.width + cx])
                    };
                    if lo > hi {
                        continue;
                    }
                    let (xs, zs) = self.span(
                        cx * scale,
                        ((cx + 1) * scale).min(qw),
                        cy * scale,
                        ((cy + 1) * scale).min(qh),
                    );
                    if let Some(t) = slab(o, inv, Vec3::new(xs.x, lo, zs.x), Vec3::new(xs.y, hi, zs.y)) {
                        if t < best {
                            kids[n] = (cx, cy, t);
                            n += 1;
                        }
                    }
                }
            }
            kids[..n].sort_by(|a, b| b.2.total_cmp(&a.2));
            for &(cx, cy, t) in &kids[..n] {
                stack[len] = (level - 1, cx, cy, t);
                len += 1;
            }
        }
        best.is_finite().then(|| TerrainHit {
            t: best,
            point: o + d * best,
        })
    }

    /// The nearest hit on quad (i, j)'s triangles (the mesh's: [a, c, b] and [b, c, d],
    /// or the one three valid corners keep).
    #[inline]
    fn intersect_quad(&self, i: usize, j: usize, o: Vec3, d: Vec3) -> Option<f32> {
        let hf = self.hf;
        let p = |i: usize, j: usize| {
            let z = hf.z(i, j);
            z.is_finite().then(|| {
                Vec3::new(
                    self.origin.x + i as f32 * hf.dx,
                    z * hf.exaggeration,
                    self.origin.y + j as f32 * hf.dy,
                )
            })
        };
        let (a, b, c, dd) = (p(i, j), p(i + 1, j), p(i, j + 1), p(i + 1, j + 1));
        let tris: [Option<[Vec3; 3]>; 2] = match (a, b, c, dd) {
            (Some(a), Some(b), Some(c), Some(dd)) => [Some([a, c, b]), Some([b, c, dd])],
            (None, Some(b), Some(c), Some(dd)) => [Some([b, c, dd]), None],
            (Some(a), None, Some(c), Some(dd)) => [Some([a, c, dd]), None],
            (Some(a), Some(b), None, Some(dd)) => [Some([a, dd, b]), None],
            (Some(a), Some(b), Some(c), None) => [Some([a, c, b]), None],
            _ => [None, None],
        };
        tris.iter()
            .flatten()
            .filter_map(|t| triangle_hit(o, d, t))
            .min_by(f32::total_cmp)
    }
}

/// Entries the traversal stack can hold: 3 waiting siblings per level of a pyramid of up
/// to 40 levels (a 2^40-cell side), plus the node being expanded.
const MAX_STACK: usize = 3 * 40 + 4;

/// Min and max true elevation of the valid corners of quad (i, j) when they make at least
/// one triangle (three or four valid corners).
#[inline]
fn quad_range(hf: &HeightField, i: usize, j: usize) -> Option<(f32, f32)> {
    let zs = [hf.z(i, j), hf.z(i + 1, j), hf.z(i, j + 1), hf.z(i + 1, j + 1)];
    let valid = zs.iter().filter(|z| z.is_finite()).count();
    (valid >= 3).then(|| {
        zs.iter()
            .filter(|z| z.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &z| {
                (lo.min(z), hi.max(z))
            })
    })
}

/// The level above `l`: each node the min and max of its (up to) 2 x 2 children.
fn coarser(l: &Level) -> Level {
    let (w, h) = (l.width.div_ceil(2), l.height.div_ceil(2));
    let mut min = vec![f32::INFINITY; w * h];
    let mut max = vec![f32::NEG_INFINITY; w * h];
    for y in 0..h {
        for x in 0..w {
            for cy in 2 * y..(2 * y + 2).min(l.height) {
                for cx in 2 * x..(2 * x + 2).min(l.width) {
                    min[y * w + x] = min[y * w + x].min(l.min[cy * l.width + cx]);
                    max[y * w + x] = max[y * w + x].max(l.max[cy * l.width + cx]);
                }
            }
        }
    }
    Level {
        width: w,
        height: h,
        min,
        max,
    }
}

/// Entry distance (clamped to 0) of the ray `o + t d` (`inv = 1 / d`) into the box, if it
/// enters it.
#[inline]
fn slab(o: Vec3, inv: Vec3, lo: Vec3, hi: Vec3) -> Option<f32> {
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    let near = t0.min(t1);
    let far = t0.max(t1);
    // NaN (a zero direction component on a box face) counts as "no constraint":
    // f32::max and f32::min return the other operand when one is NaN
    let tn = 0.0f32.max(near.x).max(near.y).max(near.z);
    let tf = f32::INFINITY.min(far.x).min(far.y).min(far.z);
    // a small tolerance so rays grazing a flat node's top still enter it
    (tn <= tf * (1.0 + 1e-6) + 1e-6).then_some(tn)
}

/// Möller–Trumbore: distance to triangle `t` along the ray, double-sided, edges included.
#[inline]
fn triangle_hit(o: Vec3, d: Vec3, t: &[Vec3; 3]) -> Option<f32> {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = o - t[0];
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = d.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let dist = e2.dot(q) * inv;
    (dist > 0.0).then_some(dist)
}

impl TerrainShader for HeightTracer<'_> {
    /// The shading normal and radiance where `ray` meets the terrain.
    #[inline]
    fn shade(&self, ray: &CameraRay, view: &View) -> Option<(Vec3, Vec3)> {
        let hit = self.intersect(ray.origin, ray.dir)?;
        let hf = self.hf;
        let extent = hf.extent();
        let uv = (Vec2::new(hit.point.x, hit.point.z) + 0.5 * extent) / extent;
        let frame = Frame::for_heightfield_normal(hf.normal_at_uv(uv)?);
        let v = view.camera.to_eye(hit.point);
        Some(shade_point(&frame, uv, v, view.stack, view.shading, &view.lighting))
    }
}
