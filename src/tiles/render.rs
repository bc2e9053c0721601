//! One tile's (or block of tiles') samples, each shaded on its own from its global
//! position, so that tiles join without seams.
//!
//! A sample at global pixel position `(px, py)` of zoom `z` goes: Web Mercator (or the
//! DEM grid's) position -> WGS 84 -> the DEM's CRS (proj4rs, exact per sample) -> cell
//! coordinates of the zoom's DEM level, in f64 from the level's own origin. Its
//! bilinear gradient and elevation come from the four cells around it (the plan
//! kernel's rule for holes, [`crate::terrain::plan`]); each layer's perturbation is the
//! analytic gradient of the spots near its world position
//! ([`crate::spots::SpotArray::gradient`], the `analytic` derivative with no texel grid
//! between), modulated by the layer's data there through the mapping fixed for the
//! whole DEM (`modulation = "point"`) or by the values of the spots near it, measured
//! once over the whole DEM (`"spot"`, the default: [`crate::spot_values`]); the colour
//! likewise; then the frame and Phong of [`crate::shade`].
//!
//! Every one of those steps reads only the sample's own position and cells that every
//! tile containing it reads alike (each tile reads its cells plus a two-cell halo,
//! cut from the same level), so the result does not depend on the tile: the
//! bit-identical seam test in `tests/tiles.rs` holds it to that.

use glam::{DVec2, Vec2, Vec3};
use rayon::prelude::*;

use super::pyramid::{self, Scheme};
use super::TileSet;
use crate::error::{Error, Result};
use crate::grid::valid_corner_mean;
use crate::image::{Aov, SampleSum};
use crate::model::Modulation;
use crate::perturb::{modulated_normal, perturbation_from_gradient};
use crate::shade::world_shading_normal;
use crate::spots::SpotArray;
use crate::surface::{Frame, HeightField};

/// Cells read beyond the samples' own on each side: the bilinear footprint's second
/// cell and the central difference's neighbour, with one to spare.
const HALO: f64 = 3.0;

/// What one block's samples share: its cells and its spots.
struct Block<'a> {
    /// The zoom level's DEM cells under the block.
    hf: &'a HeightField,
    /// Every cell's gradient.
    gradients: &'a [[f32; 2]],
    /// The level cell index of `hf`'s first column and row.
    origin: (f64, f64),
    /// Each layer's spots over the block.
    spots: Vec<SpotArray>,
    /// For each spot-modulated layer, its block spots' modulations (from the whole
    /// DEM's [`crate::spot_values::SpotValues`]), in the order of `spots`; empty for a
    /// point-modulated one.
    spot_modulation: Vec<Vec<f32>>,
    /// True when a layer or the colour reads a raster or a made-up field (at the whole
    /// DEM's UV), not only the terrain.
    needs_uv: bool,
}

/// Widest lattice of exactly projected nodes ([`TileSet::lattice_step`]), pixels.
const MAX_LATTICE_STEP: u64 = 16;

/// Largest error of the lattice's bilinear positions against exact projection, in cells
/// of the zoom's DEM level (gdalwarp's approximate transformer allows 0.125 pixels).
pub const LATTICE_TOLERANCE_CELLS: f64 = 0.01;

/// DEM positions projected exactly at global pixels `(a step, b step)` of one zoom and
/// bilinear between: the same nodes, so the same positions, in every tile.
struct Lattice {
    step: u64,
    /// Node columns and rows held, from `first`.
    first: (u64, u64),
    cols: usize,
    nodes: Vec<Option<DVec2>>,
}

impl Lattice {
    /// The nodes around the `size` pixels from global pixel `origin` of zoom `z`.
    fn new(set: &TileSet, z: u8, step: u64, origin: (u64, u64), size: (usize, usize)) -> Lattice {
        let first = (origin.0 / step, origin.1 / step);
        let last = (
            (origin.0 + size.0 as u64).div_ceil(step),
            (origin.1 + size.1 as u64).div_ceil(step),
        );
        let cols = (last.0 - first.0 + 1) as usize;
        let rows = (last.1 - first.1 + 1) as usize;
        let nodes = (0..cols * rows)
            .into_par_iter()
            .map(|k| {
                let a = first.0 + (k % cols) as u64;
                let b = first.1 + (k / cols) as u64;
                set.dem_point(z, (a * step) as f64, (b * step) as f64)
            })
            .collect();
        Lattice {
            step,
            first,
            cols,
            nodes,
        }
    }

    /// The position of the sample at offset `o` (0..1) in global pixel `(px, py)`.
    #[inline]
    fn at(&self, px: u64, py: u64, o: (f64, f64)) -> Option<DVec2> {
        let s = self.step;
        let (a, b) = ((px / s - self.first.0) as usize, (py / s - self.first.1) as usize);
        let fx = ((px % s) as f64 + o.0) / s as f64;
        let fy = ((py % s) as f64 + o.1) / s as f64;
        let n = |i: usize, j: usize| self.nodes[j * self.cols + i];
        let (p00, p10, p01, p11) = (n(a, b)?, n(a + 1, b)?, n(a, b + 1)?, n(a + 1, b + 1)?);
        Some((p00 * (1.0 - fx) + p10 * fx) * (1.0 - fy) + (p01 * (1.0 - fx) + p11 * fx) * fy)
    }
}

impl TileSet {
    /// The lattice step (pixels) zoom `z` projects through: the widest power of two up to
    /// [`MAX_LATTICE_STEP`] whose bilinear positions stay within
    /// [`LATTICE_TOLERANCE_CELLS`] of exact projection at the centres of lattice cells
    /// over the whole DEM (a 9 x 9 grid of them); 1 (every sample exact) where none does,
    /// and for the DEM-grid scheme, which is affine. Decided from the pyramid alone, so
    /// every tile of a zoom gets the same.
    pub fn lattice_step(&self, z: u8) -> u64 {
        if let Some(s) = self.lattice_steps.lock().unwrap_or_else(|e| e.into_inner()).get(&z) {
            return *s;
        }
        let step = match (self.scheme, self.bounds_lonlat) {
            (Scheme::Mercator, Some(b)) => {
                let (lg, _) = self.dem.level(self.level_for_zoom(z));
                let res = pyramid::mercator_pixel_m(z, self.tile_size);
                let half = std::f64::consts::PI * pyramid::MERCATOR_RADIUS_M;
                let (x0, y0) = pyramid::lonlat_to_mercator(b[0], b[3]);
                let (x1, y1) = pyramid::lonlat_to_mercator(b[2], b[1]);
                let px = |x: f64| (x + half) / res;
                let py = |y: f64| (half - y) / res;
                let error = |step: u64| -> f64 {
                    let mut worst = 0.0f64;
                    for i in 0..9 {
                        for j in 0..9 {
                            let gx = px(x0 + (x1 - x0) * i as f64 / 8.0).max(0.0) as u64;
                            let gy = py(y0 + (y1 - y0) * j as f64 / 8.0).max(0.0) as u64;
                            let l = Lattice::new(self, z, step, (gx / step * step, gy / step * step), (1, 1));
                            let (cx, cy) = (gx / step * step + step / 2, gy / step * step + step / 2);
                            let approx = l.at(cx, cy, (0.0, 0.0));
                            let exact = self.dem_point(z, cx as f64, cy as f64);
                            if let (Some(a), Some(e)) = (approx, exact) {
                                let d = (a - e).abs();
                                worst = worst.max(d.x / lg.dx).max(d.y / lg.dy);
                            }
                        }
                    }
                    worst
                };
                let mut step = MAX_LATTICE_STEP;
                while step > 1 && error(step) > LATTICE_TOLERANCE_CELLS {
                    step /= 2;
                }
                step
            }
            _ => 1,
        };
        self.lattice_steps
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(z, step);
        step
    }

    /// The DEM georeference position of global pixel position `(px, py)` of zoom `z`
    /// (pixels from the pyramid's north-west corner), `None` where it has none.
    #[inline]
    pub fn dem_point(&self, z: u8, px: f64, py: f64) -> Option<DVec2> {
        match self.scheme {
            Scheme::Grid { native } => {
                let p = pyramid::grid_pixel_cells(z, native);
                let g = &self.dem.georef;
                Some(DVec2::new(g.west + px * p * g.dx, g.north - py * p * g.dy))
            }
            Scheme::Mercator => {
                let (mx, my) = pyramid::mercator_of_pixel(z, self.tile_size, px, py);
                let (lon, lat) = pyramid::mercator_to_lonlat(mx, my);
                let p = match &self.dem.from_wgs84 {
                    Some(t) => {
                        let (x, y) = t.apply(lon, lat)?;
                        DVec2::new(x, y) / self.dem.native_per_unit
                    }
                    // longitude in the DEM's own convention: the turn of 360 degrees
                    // nearest its centre (a DEM across the antimeridian, or past 180)
                    None => {
                        let g = &self.dem.georef;
                        let centre = g.west + 0.5 * self.dem.cells.0 as f64 * g.dx;
                        DVec2::new(lon + 360.0 * ((centre - lon) / 360.0).round(), lat)
                    }
                };
                p.is_finite().then_some(p)
            }
        }
    }

    /// Renders the `size` pixels of zoom `z` whose north-west pixel is global pixel
    /// `origin`, as 8-bit sRGB RGBA: one tile, or a block of tiles as one image (the
    /// same bytes as its tiles side by side).
    pub fn render_block(&self, z: u8, origin: (u64, u64), size: (u32, u32)) -> Result<Vec<u8>> {
        if z > pyramid::MAX_ZOOM {
            return Err(Error::Usage(format!(
                "zoom {z} is past the deepest, {}",
                pyramid::MAX_ZOOM
            )));
        }
        let ss = self.supersample.max(1) as usize;
        let per_px = ss * ss;
        let (w, h) = (size.0 as usize, size.1 as usize);
        let offsets: Vec<(f64, f64)> = (0..per_px)
            .map(|k| (((k % ss) as f64 + 0.5) / ss as f64, ((k / ss) as f64 + 0.5) / ss as f64))
            .collect();
        // 1. every sample's DEM position (row-major pixels, samples in order within each)
        let t = std::time::Instant::now();
        let step = self.lattice_step(z);
        let positions: Vec<Option<DVec2>> = if step == 1 {
            (0..w * h)
                .into_par_iter()
                .flat_map_iter(|i| {
                    let gx = (origin.0 + (i % w) as u64) as f64;
                    let gy = (origin.1 + (i / w) as u64) as f64;
                    offsets.iter().map(move |o| self.dem_point(z, gx + o.0, gy + o.1))
                })
                .collect()
        } else {
            let lattice = Lattice::new(self, z, step, origin, (w, h));
            (0..w * h)
                .into_par_iter()
                .flat_map_iter(|i| {
                    let (gx, gy) = (origin.0 + (i % w) as u64, origin.1 + (i / w) as u64);
                    let lattice = &lattice;
                    offsets.iter().map(move |o| lattice.at(gx, gy, *o))
                })
                .collect()
        };
        self.times.add(0, t.elapsed());
        let mut rgba = vec![0u8; w * h * 4];
        let level = self.level_for_zoom(z);
        let (lg, (lw, lh)) = self.dem.level(level);
        let cell = |p: DVec2| ((p.x - lg.west) / lg.dx - 0.5, (lg.north - p.y) / lg.dy - 0.5);
        // 2. the level cells under them, with the halo
        // ... and, for the spots, where the samples over the DEM lie in the world (a
        // coarse zoom's tile spans far more than the DEM: spots are laid only where
        // terrain can show them)
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        let (mut wlo, mut whi) = (lo, hi);
        let over_dem =
            |fx: f64, fy: f64| (-HALO..=lw as f64 + HALO).contains(&fx) && (-HALO..=lh as f64 + HALO).contains(&fy);
        for p in positions.iter().flatten() {
            let (fx, fy) = cell(*p);
            lo = lo.min(DVec2::new(fx, fy));
            hi = hi.max(DVec2::new(fx, fy));
            if over_dem(fx, fy) {
                let q = self.world(p.x, p.y);
                wlo = wlo.min(q);
                whi = whi.max(q);
            }
        }
        let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
        let cols = clamp((lo.x - HALO).floor(), lw)..clamp((hi.x + HALO + 1.0).floor(), lw);
        let rows = clamp((lo.y - HALO).floor(), lh)..clamp((hi.y + HALO + 1.0).floor(), lh);
        if cols.len() < 2 || rows.len() < 2 || lo.x > hi.x || wlo.x > whi.x {
            return Ok(rgba);
        }
        let t = std::time::Instant::now();
        let hf = self.read_cells(level, cols.clone(), rows.clone())?;
        if hf.valid_cells() == 0 {
            return Ok(rgba);
        }
        let gradients = hf.gradients();
        self.times.add(1, t.elapsed());
        let t = std::time::Instant::now();
        // 3. each layer's spots that reach the samples' world positions
        let spots = self
            .layers
            .iter()
            .map(|l| {
                SpotArray::in_world(l.key.spots, wlo, whi)
                    .map_err(|m| Error::Usage(format!("layer {:?}: {m}", l.key.name)))
            })
            .collect::<Result<Vec<_>>>()?;
        let spot_modulation = self
            .layers
            .iter()
            .zip(&spots)
            .map(|(l, s)| match l.key.modulation {
                Modulation::Spot => l.key.spot_values.for_array(s),
                Modulation::Point => Vec::new(),
            })
            .collect();
        self.times.add(2, t.elapsed());
        let t = std::time::Instant::now();
        let block = Block {
            hf: &hf,
            gradients,
            origin: (cols.start as f64, rows.start as f64),
            spots,
            spot_modulation,
            needs_uv: self.layers.iter().any(|l| !l.field.needs_heightfield())
                || self.color.as_ref().is_some_and(|c| !c.field.needs_heightfield()),
        };
        // 4. every sample shaded, each pixel resolved in sample order
        rgba.par_chunks_mut(4)
            .zip(positions.par_chunks(per_px))
            .for_each(|(out, samples)| {
                let mut sum = SampleSum::default();
                for p in samples.iter().flatten() {
                    let (fx, fy) = cell(*p);
                    if let Some(c) = self.shade_sample(&block, *p, fx - block.origin.0, fy - block.origin.1) {
                        sum.add(c);
                    }
                }
                let mut px = sum.resolve(ss as u32, Aov::Shading);
                if let Some(t) = &self.tone {
                    t.apply_rows(std::slice::from_mut(&mut px));
                }
                out.copy_from_slice(&crate::output::png_pixel(px, Aov::Shading));
            });
        self.times.add(3, t.elapsed());
        Ok(rgba)
    }

    /// The radiance of the sample at DEM position `p`, at cell `(fx, fy)` of `block`'s
    /// cells; `None` off the terrain.
    #[inline]
    fn shade_sample(&self, block: &Block, p: DVec2, fx: f64, fy: f64) -> Option<Vec3> {
        let hf = block.hf;
        let (w, h) = (hf.width, hf.height);
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (w - 1) as f64 && fy <= (h - 1) as f64) || w < 2 || h < 2 {
            return None;
        }
        let i = (fx as usize).min(w - 2);
        let j = (fy as usize).min(h - 2);
        let (lx, ly) = ((fx - i as f64) as f32, (fy - j as f64) as f32);
        let at = [j * w + i, j * w + i + 1, (j + 1) * w + i, (j + 1) * w + i + 1];
        let g = at.map(|k| block.gradients[k]);
        let ok = g.map(|c| !c[0].is_nan());
        if !crate::terrain::plan::quad_covers(ok, lx, ly) {
            return None;
        }
        let weight = [(1.0 - lx) * (1.0 - ly), lx * (1.0 - ly), (1.0 - lx) * ly, lx * ly];
        let grad = valid_corner_mean(g.map(Vec2::from), ok, weight)?;
        let z = valid_corner_mean(at.map(|k| hf.elevation[k]), ok, weight)?;
        let true_normal = Vec3::new(-grad.x, 1.0, -grad.y).normalize();
        let uv = if block.needs_uv { self.whole_uv(p) } else { Vec2::ZERO };
        let value = |field: &crate::data::Field| {
            if field.needs_heightfield() {
                field.terrain_value(z, true_normal)
            } else {
                field.sample(&self.surface, uv)
            }
        };
        let world = self.world(p.x, p.y);
        let tn = modulated_normal(self.layers.iter().zip(&block.spots).zip(&block.spot_modulation).map(
            |((l, spots), fs)| {
                let k = &l.key;
                let own = value(&l.field);
                let (f, gradient) = match k.modulation {
                    Modulation::Point => (k.mapping.apply(own, &k.stats, k.synthetic), spots.gradient(world)),
                    // the spots' values blended (one pass with the gradient), flat where
                    // the sample has no data
                    Modulation::Spot if own.is_finite() => {
                        let (g, f) = spots.gradient_and_blend(world, |m| fs[m]);
                        (f, g)
                    }
                    Modulation::Spot => (0.0, spots.gradient(world)),
                };
                (k.gain * f, Vec2::from(perturbation_from_gradient(gradient)))
            },
        ));
        let e = self.dem.exaggeration;
        let frame = Frame::for_heightfield_normal(Vec3::new(-e * grad.x, 1.0, -e * grad.y).normalize());
        let n = if tn == Vec3::Z {
            frame.n
        } else {
            world_shading_normal(&frame, tn)
        };
        let od = match &self.color {
            Some(c) => {
                let t = c.rule.t(value(&c.field));
                if t.is_finite() {
                    c.map.eval(t)
                } else {
                    self.material.od
                }
            }
            None => self.material.od,
        };
        Some(crate::shade::shade_brdf(
            n,
            self.eye,
            od,
            &self.material,
            &self.lighting,
        ))
    }

    /// UV of DEM position `p` on the whole DEM (what made-up fields and rasters read).
    #[inline]
    fn whole_uv(&self, p: DVec2) -> Vec2 {
        let g = &self.dem.georef;
        let (w, h) = (self.dem.cells.0 as f64, self.dem.cells.1 as f64);
        Vec2::new(
            ((p.x - g.west) / (g.dx * w)) as f32,
            ((g.north - p.y) / (g.dy * h)) as f32,
        )
    }
}
