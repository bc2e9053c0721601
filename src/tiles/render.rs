//! One tile's (or block of tiles') pixels, shaded by the plan kernel's lane loop
//! ([`crate::terrain::plan::shade_lanes`]: the same terrain footprint, frames and Phong
//! as `drape render`'s plan views), each sample from its own global position, so that
//! tiles join without seams.
//!
//! A sample at global pixel position `(px, py)` of zoom `z` goes: Web Mercator (or the
//! DEM grid's) position -> WGS 84 -> the DEM's CRS -> cell coordinates of the zoom's DEM
//! level, in f64 from the level's own origin. Where that map is separable (the DEM grid,
//! or Web Mercator over a longitude/latitude DEM: longitude depends on x alone, latitude
//! on y alone) it is computed once per sample column and once per sample row; otherwise
//! through an exactly projected lattice ([`TileSet::lattice_step`]). Its bilinear
//! gradient and elevation come from the four cells around it (the plan kernel's rule,
//! [`crate::terrain::plan::footprint_gradient`]). Each layer's perturbation `(dx, dy)`
//! and modulation F are the analytic gradient and values of the spots
//! ([`crate::spots::SpotArray::gradient_and_blend`]), evaluated either at every sample
//! or, where the zoom's quality plan allows ([`ZoomPlan`]), at the nodes of a lattice
//! in global pixels (a power of two apart) and filtered bilinearly between them, as the
//! plan kernel filters its maps' texels; then the colour, the frame and Phong.
//!
//! Every one of those steps reads only the sample's own global position, lattice nodes
//! at global positions, and cells that every tile containing it reads alike (each tile
//! reads its cells plus a halo, cut from the same level), so the result does not depend
//! on the tile: the bit-identical seam test in `tests/tiles.rs` holds it to that.

use glam::{DVec2, Vec2, Vec3, Vec4};
use rayon::prelude::*;

use super::pyramid::{self, Scheme};
use super::zoom_plan::ZoomPlan;
use super::TileSet;
use crate::error::{Error, Result};
use crate::grid::valid_corner_mean;
use crate::image::{Aov, SampleSum};
use crate::model::{Modulation, Quality};
use crate::perturb::{modulated_normal, perturbation_from_gradient};
use crate::pipeline::quality;
use crate::spots::SpotArray;
use crate::surface::HeightField;
use crate::terrain::plan::{footprint_gradient, shade_lanes, LaneLight, LANES};

/// Cells read beyond the samples' (and lattice nodes') own on each side: the bilinear
/// footprint's second cell and the central difference's neighbour, with one to spare.
const HALO: f64 = 3.0;

/// What a layer node costs against a shaded sample, for the quality plan's least work:
/// the analytic spots at each node (about 0.2 CPU µs a layer) against the lane kernel's
/// sample (about 0.05); splatted over a separable grid of nodes
/// ([`SpotArray::gradient_and_blend_on_grid`]), about a sample's.
const NODE_COST: f64 = 4.0;
const SPLAT_NODE_COST: f64 = 1.0;

/// Most samples a pixel axis the tiles' plan picks.
const MAX_SAMPLES: u32 = 8;

/// Where each sample of a block lies on the DEM (georeference units).
enum Positions {
    /// A separable map: the DEM x of each sample column, the DEM y of each sample row.
    Separable { xs: Vec<Option<f64>>, ys: Vec<Option<f64>> },
    /// Every sample's, sample row after sample row.
    Each { cols: usize, at: Vec<Option<DVec2>> },
}

impl Positions {
    /// The DEM position of sample column `c`, sample row `r`.
    #[inline(always)]
    fn at(&self, c: usize, r: usize) -> Option<DVec2> {
        match self {
            Positions::Separable { xs, ys } => Some(DVec2::new(xs[c]?, ys[r]?)),
            Positions::Each { cols, at } => at[r * cols + c],
        }
    }
}

/// How global pixel positions of one zoom reach the DEM, for a block: separably, through
/// the projection lattice, or exactly.
enum Mapper {
    Separable,
    Lattice(Lattice),
    Exact,
}

/// A block's lattice nodes along one axis: the first node's index (global pixels over
/// the step) and how many.
type NodeSpan = (f64, usize);

/// One layer's lattice nodes over a block: `[dx, dy, F, spread]` at global pixels
/// `((a0 + i) step, (b0 + j) step)`.
struct Nodes {
    step: f64,
    a0: f64,
    b0: f64,
    cols: usize,
    rows: usize,
    /// `[dx, dy, F, spread]` (F 0 where the node has no data or is off the terrain;
    /// spread 0 at a point).
    texels: Vec<Vec4>,
}

/// A layer's term at a sample: `(F, (dx, dy), spread)` (F without its gain; the spread
/// of its normals over the sample's footprint, 0 at a point).
type LayerTerm = (f32, Vec2, f32);

impl Nodes {
    /// `(F, (dx, dy), spread)` at global pixel position `(x, y)`, bilinear between the
    /// four nodes around it in the layers' separable order ([`crate::perturb::lerp_down`]).
    #[inline(always)]
    fn sample(&self, x: f64, y: f64) -> LayerTerm {
        // the step is a power of two: its reciprocal is exact
        let r = 1.0 / self.step;
        let (gx, gy) = (x * r - self.a0, y * r - self.b0);
        // every sample lies at or past the first node: truncation is floor (no libm
        // call), and the last cell takes what lies on its far edge
        let (i, j) = (
            (gx.max(0.0) as usize).min(self.cols - 2),
            (gy.max(0.0) as usize).min(self.rows - 2),
        );
        let (fx, fy) = ((gx - i as f64) as f32, (gy - j as f64) as f32);
        let t = |i: usize, j: usize| self.texels[j * self.cols + i];
        let lerp = crate::perturb::lerp_down::<Vec4>;
        let left = lerp(t(i, j), t(i, j + 1), fy);
        let right = lerp(t(i + 1, j), t(i + 1, j + 1), fy);
        let s = lerp(left, right, fx);
        (s.z, Vec2::new(s.x, s.y), s.w)
    }
}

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
    /// Per layer, whether its spots seen through the block's footprint carry the spread
    /// of their normals ([`crate::shade::spread_shows`], decided once a block).
    spreads: Vec<bool>,
    /// Each layer's lattice nodes, where its plan filters it.
    nodes: Vec<Option<Nodes>>,
    /// Each layer evaluated at every sample, where it is not filtered from nodes and the
    /// samples form a separable grid: its spots' gradient, blended value and spread at sample
    /// `(c, r)`, index `r * columns + c`, splatted over the grid
    /// ([`SpotArray::gradient_and_blend_on_grid`]: each spot's factors once per sample
    /// column and row it reaches, instead of its Gaussian once per sample).
    at_samples: Vec<Option<Vec<(Vec2, f32, f32)>>>,
    /// Sample columns of the block (the stride of `at_samples`).
    columns: usize,
    /// True when a layer or the colour reads a raster or a made-up field (at the whole
    /// DEM's UV), not only the terrain.
    needs_uv: bool,
}

/// The terrain at one DEM position: its true-elevation gradient and elevation.
#[derive(Clone, Copy)]
struct Ground {
    grad: Vec2,
    z: f32,
}

/// Widest lattice of exactly projected nodes ([`TileSet::lattice_step`]), pixels.
const MAX_LATTICE_STEP: u64 = 16;

/// Largest error of the lattice's bilinear positions against exact projection, in cells
/// of the zoom's DEM level (gdalwarp's approximate transformer allows 0.125 pixels).
pub const LATTICE_TOLERANCE_CELLS: f64 = 0.01;

/// Largest error of the lattice's bilinear positions against exact projection, in the
/// zoom's output pixels (the error mapped back through the local Jacobian of the
/// projection): binds where a zoom is finer than the DEM (overzoomed), where 0.01 cells
/// would be more than 0.01 pixels.
pub const LATTICE_TOLERANCE_PX: f64 = 0.01;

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

    /// The position at global pixel position `(x, y)` (non-negative, within the
    /// lattice's nodes): [`Lattice::at`] of its pixel and offset.
    #[inline]
    fn at_f64(&self, x: f64, y: f64) -> Option<DVec2> {
        let (px, py) = (x.floor(), y.floor());
        self.at(px as u64, py as u64, (x - px, y - py))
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
    /// The shading plan of zoom `z` ([`ZoomPlan`]), decided once.
    pub fn zoom_plan(&self, z: u8) -> ZoomPlan {
        if let Some(p) = self.zoom_plans.lock().unwrap_or_else(|e| e.into_inner()).get(&z) {
            return p.clone();
        }
        let plan = self.plan_zoom(z);
        self.zoom_plans
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(z, plan.clone());
        plan
    }

    fn plan_zoom(&self, z: u8) -> ZoomPlan {
        let layers = &self.layer_settings;
        if self.quality == Quality::Fixed {
            return ZoomPlan {
                samples: self.supersample.unwrap_or(2),
                node_step: vec![None; layers.len()],
                quality: None,
            };
        }
        // the pixel where it is largest on the ground: the spots fewest pixels wide
        let mpp = self.largest_pixel_m(z);
        let area = self.dem.cells.0 as f64 * self.dem.cell_m.0 * self.dem.cells.1 as f64 * self.dem.cell_m.1;
        let view = quality::ViewMeasure {
            pixels_per_metre: 1.0 / mpp,
            edges: None,
            pixels: area / (mpp * mpp),
            spot_area: area,
            texel_cost: if self.separable() { SPLAT_NODE_COST } else { NODE_COST },
            plan_kernel: false,
            footprint: Some(mpp),
            ray_tests: None,
            tracer: None,
        };
        let fixed = quality::Fixed {
            texels_per_sigma: self.texels_per_sigma_given,
            supersample: self.supersample,
            dem_level: false,
            max_supersample: MAX_SAMPLES,
        };
        let plan = quality::plan(self.quality, layers, &view, fixed);
        let samples = plan.supersample.clamp(1, MAX_SAMPLES);
        // nodes at least the plan's texels per sigma, a power of two pixels apart, and
        // used only where they are fewer than the samples (a node's own terrain and
        // data make even a splatted one cost about what the spots at a sample do)
        let node_step = layers
            .iter()
            .map(|l| {
                let spacing = l.spots.sigma / mpp / plan.texels_per_sigma;
                let step = 2f64.powf(spacing.log2().floor()).min(64.0);
                (spacing.is_finite() && step * samples as f64 > 1.0).then_some(step)
            })
            .collect();
        ZoomPlan {
            samples,
            node_step,
            quality: Some(plan),
        }
    }

    /// Ground metres a pixel of zoom `z` spans where it spans most on the DEM (Web
    /// Mercator: at the latitude nearest the equator).
    fn largest_pixel_m(&self, z: u8) -> f64 {
        match (self.scheme, self.bounds_lonlat) {
            (Scheme::Mercator, Some(b)) => {
                let lat = if b[1] <= 0.0 && b[3] >= 0.0 {
                    0.0
                } else {
                    b[1].abs().min(b[3].abs())
                };
                pyramid::mercator_pixel_m(z, self.tile_size) * lat.to_radians().cos()
            }
            _ => super::tileset::metres_per_pixel(self.scheme, &self.dem, self.bounds_lonlat, z, self.tile_size),
        }
    }

    /// The DEM x of global pixel x `px` of zoom `z`, for a separable scheme.
    #[inline]
    fn dem_x(&self, z: u8, px: f64) -> Option<f64> {
        let g = &self.dem.georef;
        match self.scheme {
            Scheme::Grid { native } => Some(g.west + px * pyramid::grid_pixel_cells(z, native) * g.dx),
            Scheme::Mercator => {
                let (mx, _) = pyramid::mercator_of_pixel(z, self.tile_size, px, 0.0);
                let (lon, _) = pyramid::mercator_to_lonlat(mx, 0.0);
                // longitude in the DEM's own convention: the turn of 360 degrees nearest
                // its centre (a DEM across the antimeridian, or past 180)
                let centre = g.west + 0.5 * self.dem.cells.0 as f64 * g.dx;
                let x = lon + 360.0 * ((centre - lon) / 360.0).round();
                x.is_finite().then_some(x)
            }
        }
    }

    /// The DEM y of global pixel y `py` of zoom `z`, for a separable scheme.
    #[inline]
    fn dem_y(&self, z: u8, py: f64) -> Option<f64> {
        let g = &self.dem.georef;
        match self.scheme {
            Scheme::Grid { native } => Some(g.north - py * pyramid::grid_pixel_cells(z, native) * g.dy),
            Scheme::Mercator => {
                let (_, my) = pyramid::mercator_of_pixel(z, self.tile_size, 0.0, py);
                let (_, lat) = pyramid::mercator_to_lonlat(0.0, my);
                lat.is_finite().then_some(lat)
            }
        }
    }

    /// True when zoom positions reach the DEM separably: the DEM grid, or Web Mercator
    /// over a longitude/latitude DEM.
    fn separable(&self) -> bool {
        matches!(self.scheme, Scheme::Grid { .. }) || self.dem.from_wgs84.is_none()
    }

    /// The mapper for the pixels `(x0..x1, y0..y1)` (global pixel positions) of zoom `z`.
    fn mapper(&self, z: u8, x: (f64, f64), y: (f64, f64)) -> Mapper {
        if self.separable() {
            return Mapper::Separable;
        }
        let step = self.lattice_step(z);
        if step == 1 {
            return Mapper::Exact;
        }
        let (ox, oy) = (x.0.max(0.0).floor() as u64, y.0.max(0.0).floor() as u64);
        let size = (
            (x.1.ceil() as u64 - ox + 1) as usize,
            (y.1.ceil() as u64 - oy + 1) as usize,
        );
        Mapper::Lattice(Lattice::new(self, z, step, (ox, oy), size))
    }

    /// The DEM position of global pixel position `(x, y)` of zoom `z` through `mapper`.
    #[inline]
    fn map_point(&self, mapper: &Mapper, z: u8, x: f64, y: f64) -> Option<DVec2> {
        match mapper {
            Mapper::Separable => Some(DVec2::new(self.dem_x(z, x)?, self.dem_y(z, y)?)),
            Mapper::Lattice(l) => l.at_f64(x, y),
            Mapper::Exact => self.dem_point(z, x, y),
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
        let plan = self.zoom_plan(z);
        let n = plan.samples.max(1) as usize;
        let (w, h) = (size.0 as usize, size.1 as usize);
        let offsets: Vec<f64> = (0..n).map(|k| (k as f64 + 0.5) / n as f64).collect();
        // global pixel positions of the sample columns and rows
        let sx: Vec<f64> = (0..w * n)
            .map(|c| (origin.0 + (c / n) as u64) as f64 + offsets[c % n])
            .collect();
        let sy: Vec<f64> = (0..h * n)
            .map(|r| (origin.1 + (r / n) as u64) as f64 + offsets[r % n])
            .collect();
        // each filtered layer's node columns and rows: those around every sample
        let node_span = |step: f64, from: u64, len: usize| {
            let a0 = (from as f64 / step).floor();
            let a1 = ((from + len as u64) as f64 / step).ceil();
            (a0, (a1 - a0) as usize + 1)
        };
        let spans: Vec<Option<(NodeSpan, NodeSpan)>> = plan
            .node_step
            .iter()
            .map(|s| s.map(|t| (node_span(t, origin.0, w), node_span(t, origin.1, h))))
            .collect();
        // the global pixel extent every position read lies in
        let (mut ex, mut ey) = (
            (origin.0 as f64, (origin.0 + w as u64) as f64),
            (origin.1 as f64, (origin.1 + h as u64) as f64),
        );
        for (s, span) in plan.node_step.iter().zip(&spans) {
            if let (Some(t), Some(((a0, ca), (b0, cb)))) = (s, span) {
                ex = (ex.0.min(a0 * t), ex.1.max((a0 + *ca as f64 - 1.0) * t));
                ey = (ey.0.min(b0 * t), ey.1.max((b0 + *cb as f64 - 1.0) * t));
            }
        }
        // 1. every sample's DEM position
        let t = crate::budget::ThreadCpu::start();
        let mapper = self.mapper(z, ex, ey);
        let positions = match mapper {
            Mapper::Separable => Positions::Separable {
                xs: sx.iter().map(|&x| self.dem_x(z, x)).collect(),
                ys: sy.iter().map(|&y| self.dem_y(z, y)).collect(),
            },
            _ => Positions::Each {
                cols: sx.len(),
                at: (0..sx.len() * sy.len())
                    .into_par_iter()
                    .map(|k| self.map_point(&mapper, z, sx[k % sx.len()], sy[k / sx.len()]))
                    .collect(),
            },
        };
        self.times.add(0, t.elapsed());
        let mut rgba = vec![0u8; w * h * 4];
        let level = self.level_for_zoom(z);
        let (lg, (lw, lh)) = self.dem.level(level);
        let cell = |p: DVec2| ((p.x - lg.west) / lg.dx - 0.5, (lg.north - p.y) / lg.dy - 0.5);
        // 2. the level cells under the samples and nodes, with the halo ... and, for the
        // spots, where those over the DEM lie in the world (a coarse zoom's tile spans
        // far more than the DEM: spots are laid only where terrain can show them)
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        let (mut wlo, mut whi) = (lo, hi);
        let over_dem =
            |fx: f64, fy: f64| (-HALO..=lw as f64 + HALO).contains(&fx) && (-HALO..=lh as f64 + HALO).contains(&fy);
        let mut include = |p: DVec2| {
            let (fx, fy) = cell(p);
            lo = lo.min(DVec2::new(fx, fy));
            hi = hi.max(DVec2::new(fx, fy));
            if over_dem(fx, fy) {
                let q = self.world(p.x, p.y);
                wlo = wlo.min(q);
                whi = whi.max(q);
            }
        };
        match &positions {
            Positions::Separable { xs, ys } => {
                for x in xs.iter().flatten() {
                    for y in ys.iter().flatten() {
                        include(DVec2::new(*x, *y));
                    }
                }
            }
            Positions::Each { at, .. } => at.iter().flatten().for_each(|p| include(*p)),
        }
        for (s, span) in plan.node_step.iter().zip(&spans) {
            if let (Some(t), Some(((a0, ca), (b0, cb)))) = (s, span) {
                for j in 0..*cb {
                    for i in 0..*ca {
                        if let Some(p) = self.map_point(&mapper, z, (a0 + i as f64) * t, (b0 + j as f64) * t) {
                            include(p);
                        }
                    }
                }
            }
        }
        let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
        let cols = clamp((lo.x - HALO).floor(), lw)..clamp((hi.x + HALO + 1.0).floor(), lw);
        let rows = clamp((lo.y - HALO).floor(), lh)..clamp((hi.y + HALO + 1.0).floor(), lh);
        if cols.len() < 2 || rows.len() < 2 || lo.x > hi.x || wlo.x > whi.x {
            return Ok(rgba);
        }
        let t = crate::budget::ThreadCpu::start();
        let hf = self.read_cells(level, cols.clone(), rows.clone())?;
        if hf.valid_cells() == 0 {
            return Ok(rgba);
        }
        let gradients = hf.gradients();
        self.times.add(1, t.elapsed());
        let t = crate::budget::ThreadCpu::start();
        // 3. each layer's spots that reach the samples' world positions (seen through a
        // sample's footprint), and its nodes
        let footprint = plan.footprint();
        let spots = self
            .layers
            .iter()
            .map(|l| {
                SpotArray::in_world(l.key.spots, wlo, whi)
                    .and_then(|a| a.seen_through(footprint))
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
        let spreads = self
            .layers
            .iter()
            .zip(&spots)
            .map(|(l, s)| crate::shade::spread_shows(&self.material, false, &l.key.spots, l.key.gain, s.footprint))
            .collect();
        let mut block = Block {
            hf: &hf,
            gradients,
            origin: (cols.start as f64, rows.start as f64),
            spots,
            spot_modulation,
            spreads,
            nodes: Vec::new(),
            at_samples: Vec::new(),
            columns: sx.len(),
            needs_uv: self.layers.iter().any(|l| !l.field.needs_heightfield())
                || self.color.as_ref().is_some_and(|c| !c.field.needs_heightfield()),
        };
        block.nodes = plan
            .node_step
            .iter()
            .zip(&spans)
            .enumerate()
            .map(|(k, (s, span))| {
                let (t, ((a0, ca), (b0, cb))) = (s.as_ref()?, span.as_ref()?);
                // a separable map's node columns and rows, each once
                let (nx, ny): (Vec<Option<f64>>, Vec<Option<f64>>) = match mapper {
                    Mapper::Separable => (
                        (0..*ca).map(|i| self.dem_x(z, (a0 + i as f64) * t)).collect(),
                        (0..*cb).map(|j| self.dem_y(z, (b0 + j as f64) * t)).collect(),
                    ),
                    _ => (Vec::new(), Vec::new()),
                };
                // a separable grid's spots splatted node column by node row; else each
                // node's own
                let splat = match mapper {
                    Mapper::Separable if nx.iter().chain(&ny).all(|v| v.is_some()) => {
                        let wx: Vec<f64> = nx.iter().flatten().map(|&x| self.world(x, 0.0).x).collect();
                        let wy: Vec<f64> = ny.iter().flatten().map(|&y| self.world(0.0, y).y).collect();
                        let fs = &block.spot_modulation[k];
                        let sorted = |v: &[f64]| v.windows(2).all(|p| p[0] <= p[1]);
                        (sorted(&wx) && sorted(&wy)).then(|| {
                            block.spots[k].gradient_and_blend_on_grid(
                                &wx,
                                &wy,
                                |m| fs.get(m).copied().unwrap_or(0.0),
                                block.spreads[k],
                            )
                        })
                    }
                    _ => None,
                };
                let texels = (0..ca * cb)
                    .into_par_iter()
                    .map(|m| {
                        let (i, j) = (m % ca, m / ca);
                        let p = match mapper {
                            Mapper::Separable => nx[i].zip(ny[j]).map(|(x, y)| DVec2::new(x, y)),
                            _ => self.map_point(&mapper, z, (a0 + i as f64) * t, (b0 + j as f64) * t),
                        };
                        p.map(|p| {
                            // a node off the terrain still has its spots (samples on the
                            // terrain within a node of its edge read it)
                            let (fx, fy) = cell(p);
                            let ground = self.ground(&block, fx - block.origin.0, fy - block.origin.1);
                            let (f, d, spread) = match &splat {
                                Some(sums) => {
                                    let (g, b, spread) = sums[m];
                                    let (f, d) = self.modulation(&block, k, p, ground, (g, b));
                                    (f, d, spread)
                                }
                                None => self.layer_term(&block, k, p, ground),
                            };
                            Vec4::new(d.x, d.y, f, spread)
                        })
                        .unwrap_or(Vec4::ZERO)
                    })
                    .collect();
                Some(Nodes {
                    step: *t,
                    a0: *a0,
                    b0: *b0,
                    cols: *ca,
                    rows: *cb,
                    texels,
                })
            })
            .collect();
        // the layers read at every sample, splatted over a separable grid of them
        block.at_samples = (0..self.layers.len())
            .map(|k| {
                let Positions::Separable { xs, ys } = &positions else {
                    return None;
                };
                if block.nodes[k].is_some() {
                    return None;
                }
                let wx: Vec<f64> = xs
                    .iter()
                    .map(|x| x.map(|x| self.world(x, 0.0).x))
                    .collect::<Option<_>>()?;
                let wy: Vec<f64> = ys
                    .iter()
                    .map(|y| y.map(|y| self.world(0.0, y).y))
                    .collect::<Option<_>>()?;
                let sorted = |v: &[f64]| v.windows(2).all(|p| p[0] <= p[1]);
                if !(sorted(&wx) && sorted(&wy)) {
                    return None;
                }
                let fs = &block.spot_modulation[k];
                let sums = block.spots[k].gradient_and_blend_on_grid(
                    &wx,
                    &wy,
                    |m| fs.get(m).copied().unwrap_or(0.0),
                    block.spreads[k],
                );
                Some(
                    sums.into_iter()
                        .map(|(g, b, spread)| (g.as_vec2(), b, spread))
                        .collect(),
                )
            })
            .collect();
        self.times.add(2, t.elapsed());
        // 4. every sample shaded by the plan kernel's lanes, image row by image row,
        // each pixel resolved in sample order
        let t = crate::budget::ThreadCpu::start();
        let simd = crate::simd::Avx::detect();
        rgba.par_chunks_mut(w * 4).enumerate().for_each(|(y, out)| {
            #[cfg(target_arch = "x86_64")]
            if let Some(a) = simd {
                // SAFETY: the CPU has AVX2, checked by Avx::detect
                return unsafe { self.shade_row_avx2(a, &block, &positions, (&sx, &sy), n, y, cell, out) };
            }
            self.shade_row(simd, &block, &positions, (&sx, &sy), n, y, cell, out)
        });
        self.times.add(3, t.elapsed());
        Ok(rgba)
    }

    /// [`TileSet::shade_row`] compiled for AVX2 (the plan kernel's AVX lanes).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn shade_row_avx2(
        &self,
        simd: crate::simd::Avx,
        block: &Block,
        positions: &Positions,
        at: (&[f64], &[f64]),
        n: usize,
        y: usize,
        cell: impl Fn(DVec2) -> (f64, f64),
        out: &mut [u8],
    ) {
        self.shade_row(Some(simd), block, positions, at, n, y, cell, out)
    }

    /// Image row `y` of a block into `out` (RGBA8): its `n` sample rows, each sample's
    /// terrain and layer terms, shaded [`LANES`] at a time by the plan kernel's loop.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn shade_row(
        &self,
        simd: Option<crate::simd::Avx>,
        block: &Block,
        positions: &Positions,
        (sx, sy): (&[f64], &[f64]),
        n: usize,
        y: usize,
        cell: impl Fn(DVec2) -> (f64, f64),
        out: &mut [u8],
    ) {
        let w = out.len() / 4;
        let samples = w * n;
        let padded = samples.div_ceil(LANES) * LANES;
        let (mut gx, mut gy, mut hit) = (vec![0.0f32; padded], vec![0.0f32; padded], vec![false; padded]);
        let mut ground = vec![None; padded];
        let mut pos = vec![DVec2::ZERO; padded];
        let mut sums = vec![SampleSum::default(); w];
        let light = LaneLight {
            exaggeration: self.dem.exaggeration,
            eye: self.eye,
            material: &self.material,
            lighting: &self.lighting,
        };
        for (r, &row_y) in sy.iter().enumerate().skip(y * n).take(n) {
            for c in 0..samples {
                let g = positions.at(c, r).and_then(|p| {
                    pos[c] = p;
                    let (fx, fy) = cell(p);
                    self.ground(block, fx - block.origin.0, fy - block.origin.1)
                });
                ground[c] = g;
                (gx[c], gy[c], hit[c]) = match g {
                    Some(g) => (g.grad.x, g.grad.y, true),
                    None => (0.0, 0.0, false),
                };
            }
            let looks = |start: usize,
                         hit: &[bool; LANES],
                         tn: &mut [[f32; LANES]; 3],
                         od: &mut [[f32; LANES]; 3],
                         spread: &mut [f32; LANES]| {
                for lane in (0..LANES).filter(|&l| hit[l]) {
                    let s = start + lane;
                    let Some(g) = ground[s] else { continue };
                    let (t, v) = self.tangent_normal(block, pos[s], g, (sx[s], row_y), r * block.columns + s);
                    (tn[0][lane], tn[1][lane], tn[2][lane], spread[lane]) = (t.x, t.y, t.z, v);
                    if let Some(c) = self.colour(block, pos[s], g) {
                        (od[0][lane], od[1][lane], od[2][lane]) = (c.x, c.y, c.z);
                    }
                }
            };
            shade_lanes(
                simd,
                &light,
                samples,
                (&gx, &gy, &hit),
                looks,
                false,
                |_, _, _, _, _| Vec3::ZERO,
                |s, _, radiance| sums[s / n].add(radiance),
            );
        }
        let mut px: Vec<glam::Vec4> = sums.iter().map(|s| s.resolve(n as u32, Aov::Shading)).collect();
        if let Some(t) = &self.tone {
            t.apply_rows(&mut px);
        }
        for (o, p) in out.chunks_exact_mut(4).zip(px) {
            o.copy_from_slice(&crate::output::png_pixel(p, Aov::Shading));
        }
    }

    /// The terrain at cell `(fx, fy)` of `block`'s cells: the plan kernel's footprint;
    /// `None` off the terrain.
    #[inline(always)]
    fn ground(&self, block: &Block, fx: f64, fy: f64) -> Option<Ground> {
        let hf = block.hf;
        let (w, h) = (hf.width, hf.height);
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (w - 1) as f64 && fy <= (h - 1) as f64) || w < 2 || h < 2 {
            return None;
        }
        let i = (fx as usize).min(w - 2);
        let j = (fy as usize).min(h - 2);
        let (lx, ly) = ((fx - i as f64) as f32, (fy - j as f64) as f32);
        let at = [j * w + i, j * w + i + 1, (j + 1) * w + i, (j + 1) * w + i + 1];
        let g = at.map(|k| Vec2::from(block.gradients[k]));
        let ok = g.map(|c| !c.x.is_nan());
        let grad = footprint_gradient(g, ok, lx, ly)?;
        let weight = [(1.0 - lx) * (1.0 - ly), lx * (1.0 - ly), (1.0 - lx) * ly, lx * ly];
        let z = valid_corner_mean(at.map(|k| hf.elevation[k]), ok, weight)?;
        Some(Ground { grad, z })
    }

    /// The value of `field` at DEM position `p` over `ground`.
    #[inline(always)]
    fn field_value(&self, block: &Block, field: &crate::data::Field, p: DVec2, ground: Ground) -> f32 {
        if field.needs_heightfield() {
            let true_normal = Vec3::new(-ground.grad.x, 1.0, -ground.grad.y).normalize();
            field.terrain_value(ground.z, true_normal)
        } else {
            let uv = if block.needs_uv { self.whole_uv(p) } else { Vec2::ZERO };
            field.sample(&self.surface, uv)
        }
    }

    /// Layer `k`'s modulation F (without its gain), perturbation `(dx, dy)` and spread
    /// at DEM position `p`, from its spots.
    #[inline(always)]
    fn layer_term(&self, block: &Block, k: usize, p: DVec2, ground: Option<Ground>) -> LayerTerm {
        let fs = &block.spot_modulation[k];
        let world = self.world(p.x, p.y);
        let spots = &block.spots[k];
        // the spots' values blended in one pass with the gradient (and, through a
        // footprint, the spread)
        let (g, b, spread) = match (self.layers[k].key.modulation, block.spreads[k]) {
            (Modulation::Point, false) => (spots.gradient(world), 0.0, 0.0),
            (Modulation::Point, true) => spots.gradient_blend_spread(world, |_| 0.0),
            (Modulation::Spot, false) => {
                let (g, b) = spots.gradient_and_blend(world, |m| fs[m]);
                (g, b, 0.0)
            }
            (Modulation::Spot, true) => spots.gradient_blend_spread(world, |m| fs[m]),
        };
        let (f, d) = self.modulation(block, k, p, ground, (g, b));
        (f, d, spread)
    }

    /// Layer `k`'s `(F, (dx, dy))` at DEM position `p` from its spots' gradient and
    /// blended value there: F the mapped data (`"point"`) or the blend (`"spot"`), flat
    /// where a point on the terrain has no data (off it, a node keeps the spots' own).
    #[inline(always)]
    fn modulation(
        &self,
        block: &Block,
        k: usize,
        p: DVec2,
        ground: Option<Ground>,
        (gradient, blend): (DVec2, f32),
    ) -> (f32, Vec2) {
        let l = &self.layers[k];
        let key = &l.key;
        let own = ground.map_or(f32::NAN, |g| self.field_value(block, &l.field, p, g));
        let f = match key.modulation {
            Modulation::Point => key.mapping.apply(own, &key.stats, key.synthetic),
            Modulation::Spot if own.is_finite() || ground.is_none() => blend,
            Modulation::Spot => 0.0,
        };
        (f, Vec2::from(perturbation_from_gradient(gradient)))
    }

    /// The composed tangent-space normal at DEM position `p` (global pixel position
    /// `(x, y)`, the block's sample `sample`): each layer's term from its nodes, its
    /// splatted samples or its spots.
    #[inline(always)]
    /// With it, the spread of the normals over the sample, `sum (g F)² spread`.
    fn tangent_normal(
        &self,
        block: &Block,
        p: DVec2,
        ground: Ground,
        (x, y): (f64, f64),
        sample: usize,
    ) -> (Vec3, f32) {
        if self.layers.is_empty() {
            return (Vec3::Z, 0.0);
        }
        let mut spread = 0.0f32;
        let n = modulated_normal((0..self.layers.len()).map(|k| {
            let (f, d, s) = match (&block.nodes[k], &block.at_samples[k]) {
                (Some(nodes), _) => nodes.sample(x, y),
                (None, Some(sums)) => {
                    let (g, b, s) = sums[sample];
                    let (f, d) = self.modulation(block, k, p, Some(ground), (g.as_dvec2(), b));
                    (f, d, s)
                }
                (None, None) => self.layer_term(block, k, p, Some(ground)),
            };
            let g = self.layers[k].key.gain * f;
            spread += (g * g) * s;
            (g, d)
        }));
        (n, spread)
    }

    /// The data-driven diffuse colour at DEM position `p`, `None` where the scene has
    /// none or the data none there.
    #[inline(always)]
    fn colour(&self, block: &Block, p: DVec2, ground: Ground) -> Option<Vec3> {
        let c = self.color.as_ref()?;
        let t = c.rule.t(self.field_value(block, &c.field, p, ground));
        t.is_finite().then(|| c.map.eval(t))
    }

    /// The lattice step (pixels) zoom `z` projects through: the widest power of two up to
    /// [`MAX_LATTICE_STEP`] whose bilinear positions stay within
    /// [`LATTICE_TOLERANCE_CELLS`] and [`LATTICE_TOLERANCE_PX`] of exact projection at
    /// the centres and edge midpoints of lattice cells over the whole DEM (a 17 x 17 grid
    /// of cells), where bilinear interpolation of a smooth map errs most; 1 (every sample
    /// exact) where none does, and for the separable schemes, which need no lattice.
    /// Decided from the pyramid alone, so every tile of a zoom gets the same.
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
                // the worst error in cells and in pixels over the probes
                let error = |step: u64| -> (f64, f64) {
                    let (mut cells, mut pixels) = (0.0f64, 0.0f64);
                    const N: u32 = 16;
                    for i in 0..=N {
                        for j in 0..=N {
                            let gx = px(x0 + (x1 - x0) * f64::from(i) / f64::from(N)).max(0.0) as u64;
                            let gy = py(y0 + (y1 - y0) * f64::from(j) / f64::from(N)).max(0.0) as u64;
                            let (ax, ay) = (gx / step * step, gy / step * step);
                            let l = Lattice::new(self, z, step, (ax, ay), (1, 1));
                            let h = step / 2;
                            for (cx, cy) in [(ax + h, ay + h), (ax + h, ay), (ax, ay + h)] {
                                let approx = l.at(cx, cy, (0.0, 0.0));
                                let (cx, cy) = (cx as f64, cy as f64);
                                let Some((a, e)) = approx.zip(self.dem_point(z, cx, cy)) else {
                                    continue;
                                };
                                let d = (a - e).abs();
                                cells = cells.max(d.x / lg.dx).max(d.y / lg.dy);
                                pixels = pixels.max(self.pixel_error(z, (cx, cy), e, a).unwrap_or(f64::INFINITY));
                            }
                        }
                    }
                    (cells, pixels)
                };
                let fits =
                    |(cells, pixels): (f64, f64)| cells <= LATTICE_TOLERANCE_CELLS && pixels <= LATTICE_TOLERANCE_PX;
                let mut step = MAX_LATTICE_STEP;
                while step > 1 && !fits(error(step)) {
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

    /// The error of DEM position `approx` against `exact`, the exact position of global
    /// pixel position `at` of zoom `z`, in that zoom's pixels: the difference mapped
    /// through the inverse of the projection's Jacobian there (one-pixel differences);
    /// the larger of its two components. `None` where the Jacobian is singular or a
    /// neighbour has no position.
    pub fn pixel_error(&self, z: u8, at: (f64, f64), exact: DVec2, approx: DVec2) -> Option<f64> {
        let ex = self.dem_point(z, at.0 + 1.0, at.1)? - exact;
        let ey = self.dem_point(z, at.0, at.1 + 1.0)? - exact;
        let j = glam::DMat2::from_cols(ex, ey);
        let det = j.determinant();
        if !det.is_finite() || det.abs() <= f64::MIN_POSITIVE {
            return None;
        }
        let e = j.inverse() * (approx - exact);
        e.is_finite().then(|| e.abs().max_element())
    }

    /// The DEM position a tile render takes for global pixel position `(px, py)` of zoom
    /// `z`: through the zoom's projection lattice where it has one
    /// ([`TileSet::lattice_step`]), else exact. For tests of the lattice's error.
    #[doc(hidden)]
    pub fn lattice_point(&self, z: u8, px: f64, py: f64) -> Option<DVec2> {
        let mapper = self.mapper(z, (px, px), (py, py));
        self.map_point(&mapper, z, px, py)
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
