//! Plan views of a heightfield as an image-space kernel: an orthographic camera looking
//! straight down sees, at each sample, the terrain point straight below it, so no ray is
//! traced and no triangle or BVH is built. The sample's UV is the linear map of its
//! (x, z), which is what barycentric interpolation on the terrain mesh gives; coverage is
//! the full-resolution terrain mesh's (a cell-centre quad with four valid corners, or the
//! triangle that three valid corners keep); the frame, the composed perturbation and
//! Phong are [`crate::shade::shade_point`]'s, as in the ray caster.

use std::ops::Range;

use glam::{Vec2, Vec3, Vec4};

use super::{TerrainShader, View};
use crate::camera::{Camera, CameraRay, Projection};
use crate::image::{sample_position, Aov, Refine, RenderOptions, SampleSum};
use crate::perturb::RowFilter;
use crate::shade::lanes::Lanes3;
use crate::shade::shade_point;
use crate::shade::{heightfield_point8, Lighting, Material};
use crate::simd::Avx;
use crate::surface::tangent::FrameMethod;
use crate::surface::{Frame, HeightField, Source, Surface};

/// Largest horizontal drift, in cells, between where a sample's ray meets the terrain and
/// the point straight below the sample, over the terrain's elevation range, for a view to
/// count as a plan view.
pub const MAX_DRIFT_CELLS: f32 = 1e-3;

/// Largest turn (radians) of a plan view's image axes off the raster's that counts as
/// rounding, not rotation: f32 camera bases are off by ~1e-7.
const AXIS_SNAP: f64 = 1e-6;

/// A heightfield seen in plan view: what the kernel needs to map samples to UV.
pub struct PlanView<'a> {
    hf: &'a HeightField,
    /// World (x, z) of UV (0, 0): the raster's north-west cell edge.
    origin: Vec2,
    /// World size of the raster's cell-edge extent, metres.
    extent: Vec2,
    /// Elevation (world y) halfway through the terrain's range.
    y_mid: f32,
    /// Image position (pixels) to raster cell coordinates (`uv * size - 0.5`, the
    /// coordinates of [`crate::grid::footprint`]): `[x0, x_px, x_py, y0, y_px, y_py]`,
    /// from the camera's own rays ([`PlanView::uv`]), in f64 so no error accumulates.
    to_cell: [f64; 6],
    /// What per-pixel refinement did, over every block rendered through this view.
    pub report: std::sync::Mutex<RefineReport>,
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
        let mut view = PlanView {
            hf,
            origin: -0.5 * extent,
            extent,
            y_mid: 0.5 * (lo.y + hi.y),
            to_cell: [0.0; 6],
            report: Default::default(),
        };
        // The map from image position to UV is affine (parallel rays, one plane): read
        // it off three rays a whole image apart.
        let (w, h) = (camera.width as f32, camera.height as f32);
        let at = |p: Vec2| view.uv(&camera.ray(p)).as_dvec2() * glam::DVec2::new(hf.width as f64, hf.height as f64);
        let (c0, cx, cy) = (at(Vec2::ZERO), at(Vec2::new(w, 0.0)), at(Vec2::new(0.0, h)));
        let (px, py) = ((cx - c0) / w as f64, (cy - c0) / h as f64);
        // a camera meant north up (or turned by a right angle) has its image axes off
        // the grid's by f32 rounding of its basis (~1e-7 rad): snap those to the grid, so
        // each image row is a line of constant v (one filtered row of the layers,
        // LayerStack::tangent_normal_lanes_along_row); a real rotation keeps its map
        let snap = |cross: f64, along: f64| {
            if cross.abs() <= AXIS_SNAP * along.abs() {
                0.0
            } else {
                cross
            }
        };
        let (xpy, ypx) = (snap(py.x, py.y), snap(px.y, px.x));
        let (ypy, xpx) = (snap(py.y, py.x), snap(px.x, px.y));
        view.to_cell = [c0.x - 0.5, xpx, xpy, c0.y - 0.5, ypx, ypy];
        Some(view)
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
        // 0 <= f < 2^31 (checked above): truncation is floor
        let i = (fx as i32 as usize).min(w - 2);
        let j = (fy as i32 as usize).min(h - 2);
        let (lx, ly) = (fx - i as f32, fy - j as f32);
        let ok = |i: usize, j: usize| hf.z(i, j).is_finite();
        quad_covers([ok(i, j), ok(i + 1, j), ok(i, j + 1), ok(i + 1, j + 1)], lx, ly)
    }
}

/// True when the point at `(lx, ly)` (0..1 within a cell-centre quad) lies on the terrain
/// mesh, given which of the quad's corners (top-left, top-right, bottom-left,
/// bottom-right) are valid: every point of a quad with four, the triangle three keep
/// ([`HeightField::to_mesh`]'s rule), none otherwise.
#[inline(always)]
pub(crate) fn quad_covers(ok: [bool; 4], lx: f32, ly: f32) -> bool {
    match ok {
        [true, true, true, true] => true,
        [false, true, true, true] => lx + ly >= 1.0,
        [true, false, true, true] => ly >= lx,
        [true, true, false, true] => lx >= ly,
        [true, true, true, false] => lx + ly <= 1.0,
        _ => false,
    }
}

/// The bilinear gradient at `(lx, ly)` (0..1) in a cell-centre quad of corner gradients
/// `corners` (top-left, top-right, bottom-left, bottom-right), `ok` saying which are
/// valid: `None` off the terrain mesh ([`quad_covers`]), else the valid corners' weighted
/// mean. The one rule plan views and map tiles read the terrain by. (At the last row or
/// column the grid's footprint clamps its second corner onto the first with weight 0;
/// here the first corner gets weight 0 instead, which gives the same gradient.)
#[inline(always)]
pub(crate) fn footprint_gradient(corners: [Vec2; 4], ok: [bool; 4], lx: f32, ly: f32) -> Option<Vec2> {
    if !quad_covers(ok, lx, ly) {
        return None;
    }
    let weight = [(1.0 - lx) * (1.0 - ly), lx * (1.0 - ly), (1.0 - lx) * ly, lx * ly];
    crate::grid::valid_corner_mean(corners, ok, weight)
}

/// What the lane loop ([`shade_lanes`]) lights every sample with.
pub(crate) struct LaneLight<'a> {
    /// The terrain's vertical exaggeration.
    pub exaggeration: f32,
    /// Unit direction to the eye (world space).
    pub eye: Vec3,
    /// The material (Od where a sample's looks give none).
    pub material: &'a Material,
    /// The lights in world space.
    pub lighting: &'a Lighting,
}

/// The plan kernel's shading, [`LANES`] samples at a time, shared by plan views and map
/// tiles: samples `0..total` with true-elevation gradients `gx, gy` and `hit` true on the
/// terrain (each slice padded to whole chunks, the padding a miss). For each chunk with a
/// hit, `looks(start, hit, tn, od, spread)` fills the lanes' tangent-space normals,
/// diffuse colours and normals' spread (left flat, the material's Od and 0 where it sets
/// nothing); then [`heightfield_point8`] shades them. Where `varies`, `relight(sample,
/// normal, eye, od, spread)` gives each hit lane's radiance in its own material.
/// `sink(sample, world normal, radiance)` receives every hit.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn shade_lanes(
    simd: Option<Avx>,
    light: &LaneLight,
    total: usize,
    (gx, gy, hit): (&[f32], &[f32], &[bool]),
    mut looks: impl FnMut(usize, &[bool; LANES], &mut Lanes3<LANES>, &mut Lanes3<LANES>, &mut [f32; LANES]),
    varies: bool,
    relight: impl Fn(usize, Vec3, Vec3, Vec3, f32) -> Vec3,
    mut sink: impl FnMut(usize, Vec3, Vec3),
) {
    let e = light.eye;
    let v = [[e.x; LANES], [e.y; LANES], [e.z; LANES]];
    let od0 = light.material.od;
    for start in (0..total).step_by(LANES) {
        let lanes = start..start + LANES;
        let hit: [bool; LANES] = hit[lanes.clone()].try_into().expect("a chunk");
        if !hit.contains(&true) {
            continue;
        }
        let gx: [f32; LANES] = gx[lanes.clone()].try_into().expect("a chunk");
        let gy: [f32; LANES] = gy[lanes].try_into().expect("a chunk");
        let mut tn = [[0.0f32; LANES], [0.0; LANES], [1.0; LANES]];
        let mut od = [[od0.x; LANES], [od0.y; LANES], [od0.z; LANES]];
        let mut spread = [0.0f32; LANES];
        looks(start, &hit, &mut tn, &mut od, &mut spread);
        let (n, mut c) = heightfield_point8(
            simd,
            &gx,
            &gy,
            light.exaggeration,
            &tn,
            &spread,
            &v,
            &od,
            light.material,
            light.lighting,
        );
        let at = |a: &Lanes3<LANES>, lane: usize| Vec3::new(a[0][lane], a[1][lane], a[2][lane]);
        if varies {
            for lane in (0..LANES).filter(|&l| hit[l] && start + l < total) {
                let p = relight(start + lane, at(&n, lane), at(&v, lane), at(&od, lane), spread[lane]);
                (c[0][lane], c[1][lane], c[2][lane]) = (p.x, p.y, p.z);
            }
        }
        for lane in (0..LANES).filter(|&l| hit[l] && start + l < total) {
            sink(start + lane, at(&n, lane), at(&c, lane));
        }
    }
}

/// The cell gradients (dz/dX, dz/dZ; NaN in holes) an image row reads: every cell's,
/// when something has computed them ([`HeightField::gradients`]), or the few
/// consecutive rows the image row needs, computed for it (a north-up view touches two
/// cell rows per sample row), so a plan view never holds the whole gradient grid.
struct GradientRows<'a> {
    /// Rows `first..first + rows`, row-major, `width` cells a row.
    cells: std::borrow::Cow<'a, [[f32; 2]]>,
    /// The first row's index.
    first: usize,
    /// Rows held.
    rows: usize,
    /// Cells a row.
    width: usize,
    /// True when no cell the image row's samples can read is in a hole, so every
    /// footprint has four valid corners.
    hole_free: bool,
}

impl<'a> GradientRows<'a> {
    /// Every cell's gradients, `hf`'s grid.
    fn all(hf: &HeightField, cells: &'a [[f32; 2]]) -> GradientRows<'a> {
        GradientRows {
            cells: std::borrow::Cow::Borrowed(cells),
            first: 0,
            rows: hf.height,
            width: hf.width,
            hole_free: false,
        }
    }
}

/// One image row's per-sample working rows, allocated once per block of rows and grown
/// as a call needs.
#[derive(Default)]
struct RowScratch {
    /// Raster cell coordinates of each sample (f64, as the affine map gives them).
    fx: Vec<f64>,
    fy: Vec<f64>,
    /// Each sample's true-elevation gradient (0 where it misses).
    gx: Vec<f32>,
    gy: Vec<f32>,
    /// True where the sample lies on the terrain.
    hit: Vec<bool>,
    /// The layers' texels filtered to the row's v (a north-up row has one).
    layer_rows: RowFilter,
}

impl RowScratch {
    /// Makes room for `samples` samples, padded to whole chunks of [`LANES`], the
    /// padding a miss.
    fn fit(&mut self, samples: usize) {
        let padded = samples.div_ceil(LANES) * LANES;
        if self.fx.len() < padded {
            self.fx.resize(padded, f64::NAN);
            self.fy.resize(padded, f64::NAN);
            self.gx.resize(padded, 0.0);
            self.gy.resize(padded, 0.0);
        }
        self.hit.clear();
        self.hit.resize(padded, false);
    }
}

/// One shaded sample of the refining kernel: its world shading normal and what the AOV
/// asks for (radiance or the same normal), `hit` false off the terrain.
#[derive(Clone, Copy, Debug, Default)]
struct Shaded {
    normal: Vec3,
    value: Vec3,
    hit: bool,
}

/// What per-pixel refinement did over an image ([`Refine`]), for `-v`.
#[derive(Clone, Debug, Default)]
pub struct RefineReport {
    /// Pixels covered in full and resolved from their centre and corners.
    pub kept: u64,
    /// Pixels shaded again, by samples per axis (index n).
    pub refined: Vec<u64>,
    /// Pixels the surface covers in part (shaded at the plan's supersampling).
    pub edges: u64,
    /// Samples shaded, lattice and refinement.
    pub samples: u64,
    /// Histogram of the pixels' estimated remaining error, in steps of
    /// [`RefineReport::STEP_DEG`] (the last bin holds everything past it).
    pub estimate_histogram: Vec<u64>,
}

impl RefineReport {
    /// Width of a bin of [`RefineReport::estimate_histogram`], degrees.
    pub const STEP_DEG: f32 = 0.005;
    const BINS: usize = 2000;

    fn count_estimate(&mut self, deg: f32) {
        if self.estimate_histogram.is_empty() {
            self.estimate_histogram = vec![0; Self::BINS];
        }
        let b = ((deg / Self::STEP_DEG) as usize).min(Self::BINS - 1);
        self.estimate_histogram[b] += 1;
    }

    /// Adds another block's report.
    pub fn merge(&mut self, o: &RefineReport) {
        self.kept += o.kept;
        self.edges += o.edges;
        self.samples += o.samples;
        if self.refined.len() < o.refined.len() {
            self.refined.resize(o.refined.len(), 0);
        }
        for (a, b) in self.refined.iter_mut().zip(&o.refined) {
            *a += b;
        }
        if self.estimate_histogram.is_empty() {
            self.estimate_histogram = vec![0; Self::BINS];
        }
        for (a, b) in self.estimate_histogram.iter_mut().zip(&o.estimate_histogram) {
            *a += b;
        }
    }

    /// The `q` quantile (0..1) of the pixels' estimated error, degrees (an upper edge of
    /// its bin).
    pub fn estimate_quantile(&self, q: f64) -> f32 {
        let total: u64 = self.estimate_histogram.iter().sum();
        let mut run = 0;
        for (b, c) in self.estimate_histogram.iter().enumerate() {
            run += c;
            if total > 0 && run as f64 >= q * total as f64 {
                return (b + 1) as f32 * Self::STEP_DEG;
            }
        }
        0.0
    }

    /// One line for `-v`.
    pub fn describe(&self) -> String {
        let pixels = self.kept + self.edges + self.refined.iter().sum::<u64>();
        let share = |n: u64| 100.0 * n as f64 / pixels.max(1) as f64;
        let refined: u64 = self.refined.iter().sum();
        let most = self.refined.iter().rposition(|&c| c > 0).unwrap_or(0);
        format!(
            "refinement (measured): {:.1} % of pixels kept at centre and corners, {:.1} % shaded again (up to {most}x{most}), {:.2} % at the surface's edge; {:.2} samples a pixel; each pixel's estimated error p99.9 {:.3} deg, largest {:.3} deg",
            share(self.kept),
            share(refined),
            share(self.edges),
            self.samples as f64 / pixels.max(1) as f64,
            self.estimate_quantile(0.999),
            self.estimate_quantile(1.0),
        )
    }
}

/// Most cell rows one image row may need for its rows to be computed per image row; a
/// view that needs more (turned away from north up) uses the whole grid.
const MAX_ROWS_PER_IMAGE_ROW: usize = 16;

/// Samples shaded together by the row kernel ([`crate::shade::lanes`]).
pub(crate) const LANES: usize = 8;

impl PlanView<'_> {
    /// The bilinear true-elevation gradient at raster cell coordinates `(fx, fy)`, `None`
    /// off the terrain mesh: [`PlanView::covered`] and [`HeightField::gradient_at_uv`]
    /// from one footprint (the same corners and weights, in the same order, and the same
    /// rule: four valid corners are not divided by their weights' sum), read from
    /// `rows` (`None` also outside the rows held: not on the terrain).
    #[inline(always)]
    fn gradient_cell(&self, fx: f32, fy: f32, rows: &GradientRows) -> Option<Vec2> {
        let hf = self.hf;
        let (w, h) = (hf.width, hf.height);
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (w - 1) as f32 && fy <= (h - 1) as f32) || w < 2 || h < 2 {
            return None;
        }
        // 0 <= f <= side - 1 < 2^31 (the cell budget): truncation to i32 is floor
        let i = (fx as i32 as usize).min(w - 2);
        let j = (fy as i32 as usize).min(h - 2);
        let (lx, ly) = (fx - i as f32, fy - j as f32);
        // rows j and j + 1 must both be held
        if j < rows.first || j + 1 >= rows.first + rows.rows {
            return None;
        }
        let k = j - rows.first;
        let at = k * rows.width + i;
        let g = &rows.cells[at..at + rows.width + 2];
        let corners = [g[0], g[1], g[rows.width], g[rows.width + 1]].map(Vec2::from);
        let ok = if rows.hole_free {
            [true; 4]
        } else {
            corners.map(|c| !c.x.is_nan())
        };
        footprint_gradient(corners, ok, lx, ly)
    }

    /// The gradient rows image rows `image_rows` (`ss` sample rows each, `width` pixels)
    /// read: the cell rows their samples fall between, from the grid of every cell's
    /// when that exists, else computed now; the whole grid when the view is not north
    /// up. Hole-free when none of those rows has a hole.
    fn gradient_rows(&self, image_rows: Range<u32>, ss: u32, width: usize) -> GradientRows<'_> {
        let block = image_rows.len();
        let pys = image_rows.flat_map(|y| (0..ss).map(move |sy| sample_position(0, y, 0, sy, ss).y as f64));
        self.gradient_rows_at(pys, block, width)
    }

    /// [`PlanView::gradient_rows`] for samples on the image lines `pys` (image y, pixels;
    /// the extremes bound every sample between them, the map being affine) of a block of
    /// `block` image rows.
    fn gradient_rows_at(&self, pys: impl Iterator<Item = f64>, block: usize, width: usize) -> GradientRows<'_> {
        let hf = self.hf;
        let [_, _, _, y0, ypx, ypy] = self.to_cell;
        let last = hf.height.saturating_sub(2);
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for py in pys {
            // cell rows at both ends of the sample row, computed as the kernel computes
            // them and rounded to f32 as it does: the map is affine and each step rounds
            // monotonically, so every sample's row between the lines lies between these
            let (a, b) = (
                (y0 + ypx * 0.0 + ypy * py) as f32,
                (y0 + ypx * width as f64 + ypy * py) as f32,
            );
            if a.is_finite() && b.is_finite() {
                (lo, hi) = (lo.min(a.min(b)), hi.max(a.max(b)));
            }
        }
        let (j0, j1) = if hi < 0.0 || lo > (hf.height - 1) as f32 || lo > hi {
            (usize::MAX, 0)
        } else {
            ((lo.max(0.0) as usize).min(last), (hi.max(0.0) as usize).min(last))
        };
        if j0 > j1 {
            // no sample row crosses the grid
            return GradientRows {
                cells: std::borrow::Cow::Owned(Vec::new()),
                first: 0,
                rows: 0,
                width: hf.width,
                hole_free: true,
            };
        }
        // rows j0..=j1 and the row below each
        let rows = j1 - j0 + 2;
        if rows > MAX_ROWS_PER_IMAGE_ROW * block {
            return GradientRows::all(hf, hf.gradients());
        }
        // a gradient is NaN only in a hole: rows without one give four valid corners
        let hole_free = hf.elevation[j0 * hf.width..(j0 + rows) * hf.width]
            .iter()
            .all(|z| z.is_finite());
        if let Some(g) = hf.gradients_if_computed() {
            return GradientRows {
                hole_free,
                ..GradientRows::all(hf, g)
            };
        }
        let mut cells = vec![[0.0f32; 2]; rows * hf.width];
        for (k, row) in cells.chunks_mut(hf.width).enumerate() {
            hf.gradient_row(j0 + k, row);
        }
        GradientRows {
            cells: std::borrow::Cow::Owned(cells),
            first: j0,
            rows,
            width: hf.width,
            hole_free,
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

    /// The row through the affine map from image position to cell coordinates (no
    /// rays), its samples shaded [`LANES`] at a time by
    /// [`crate::shade::lanes::heightfield_point`], the lane form of what
    /// [`TerrainShader::shade`] computes per sample.
    fn shade_rows(&self, view: &View, opts: RenderOptions, rows: Range<u32>, out: &mut [Vec4]) {
        #[cfg(target_arch = "x86_64")]
        if let Some(simd) = Avx::detect() {
            // SAFETY: the CPU has AVX2, checked just now
            return unsafe { self.shade_rows_avx2(simd, view, opts, rows, out) };
        }
        self.shade_rows_lanes(None, view, opts, rows, out)
    }
}

impl PlanView<'_> {
    /// [`PlanView::shade_rows_lanes`] compiled for AVX2, shading in AVX registers
    /// ([`crate::shade::avx`]; eight f32 lanes an instruction, no FMA, so each lane rounds
    /// as the scalar code does: the same bits).
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn shade_rows_avx2(&self, simd: Avx, view: &View, opts: RenderOptions, rows: Range<u32>, out: &mut [Vec4]) {
        self.shade_rows_lanes(Some(simd), view, opts, rows, out)
    }

    /// The body of [`TerrainShader::shade_rows`] for plan views: the block's gradient
    /// rows once, then each image row (shaded in AVX registers when `simd` is given), or
    /// the block refined pixel by pixel when `opts.refine` asks for it.
    #[inline(always)]
    fn shade_rows_lanes(
        &self,
        simd: Option<Avx>,
        view: &View,
        opts: RenderOptions,
        rows: Range<u32>,
        out: &mut [Vec4],
    ) {
        let w = view.camera.width as usize;
        if let (Some(refine), false) = (opts.refine, view.stack.is_empty()) {
            return self.shade_rows_refined(simd, view, opts, refine, rows, out);
        }
        let ss = opts.supersample.max(1);
        let per_px = (ss * ss) as usize;
        let gradients = self.gradient_rows(rows.clone(), ss, w);
        let mut scratch = RowScratch::default();
        let offsets: Vec<Vec2> = (0..ss * ss)
            .map(|k| sample_position(0, 0, k % ss, k / ss, ss))
            .collect();
        let mut positions = vec![Vec2::ZERO; w * per_px];
        let mut sums = vec![SampleSum::default(); if per_px == 1 { 0 } else { w }];
        for (y, row) in rows.zip(out.chunks_mut(w.max(1))) {
            // sample s of pixel s / per_px
            let yf = y as f32;
            for (k, o) in offsets.iter().enumerate() {
                for px in 0..row.len() {
                    positions[px * per_px + k] = Vec2::new(px as f32 + o.x, yf + o.y);
                }
            }
            let positions = &positions[..row.len() * per_px];
            if per_px == 1 {
                // one sample a pixel: each pixel resolved as it is shaded, no sums kept
                row.fill(SampleSum::default().resolve(1, opts.aov));
                self.shade_points(simd, view, opts.aov, positions, &gradients, &mut scratch, |s, _, v| {
                    let mut one = SampleSum::default();
                    one.add(v);
                    row[s] = one.resolve(1, opts.aov);
                });
            } else {
                sums.fill(SampleSum::default());
                self.shade_points(simd, view, opts.aov, positions, &gradients, &mut scratch, |s, _, v| {
                    sums[s / per_px].add(v)
                });
                for (px, s) in row.iter_mut().zip(&sums) {
                    *px = s.resolve(ss, opts.aov);
                }
            }
        }
    }

    /// [`Refine`] over image rows `rows`: the centre and corner lattice of the block, each
    /// pixel's estimate from it, then the pixels that need it shaded again.
    #[inline(always)]
    fn shade_rows_refined(
        &self,
        simd: Option<Avx>,
        view: &View,
        opts: RenderOptions,
        refine: Refine,
        rows: Range<u32>,
        out: &mut [Vec4],
    ) {
        let w = view.camera.width as usize;
        let (y0, count) = (rows.start, rows.len());
        let gradients = self.gradient_rows_at([y0 as f64, (y0 as usize + count) as f64].into_iter(), count, w);
        let mut scratch = RowScratch::default();
        // corners: count + 1 lines of w + 1; centres: count lines of w
        let stride = w + 1;
        let mut positions = Vec::with_capacity((count + 1) * stride + count * w);
        for r in 0..=count {
            let y = (y0 as usize + r) as f32;
            positions.extend((0..=w).map(|x| Vec2::new(x as f32, y)));
        }
        let centres = positions.len();
        for r in 0..count {
            let y = (y0 as usize + r) as f32;
            positions.extend((0..w).map(|x| Vec2::new(x as f32 + 0.5, y + 0.5)));
        }
        let mut lattice = vec![Shaded::default(); positions.len()];
        self.shade_points(simd, view, opts.aov, &positions, &gradients, &mut scratch, |s, n, v| {
            lattice[s] = Shaded {
                normal: n,
                value: v,
                hit: true,
            }
        });
        let mut report = RefineReport {
            samples: positions.len() as u64,
            ..RefineReport::default()
        };
        // (pixel, samples per axis) of the pixels shaded again
        let mut again: Vec<(usize, u32)> = Vec::new();
        for r in 0..count {
            for x in 0..w {
                let c = lattice[centres + r * w + x];
                let k = [
                    r * stride + x,
                    r * stride + x + 1,
                    (r + 1) * stride + x,
                    (r + 1) * stride + x + 1,
                ]
                .map(|i| lattice[i]);
                let px = r * w + x;
                let hits = k.iter().filter(|s| s.hit).count() + usize::from(c.hit);
                if hits == 0 {
                    out[px] = SampleSum::default().resolve(1, opts.aov);
                    continue;
                }
                if hits < 5 {
                    report.edges += 1;
                    again.push((px, opts.supersample.max(2)));
                    continue;
                }
                let corners_n: Vec3 = k.iter().map(|s| s.normal).sum();
                let estimate = (crate::angle::angle_deg(c.normal, corners_n) / 3.0) as f32;
                if estimate <= refine.tolerance_deg {
                    report.kept += 1;
                    report.count_estimate(estimate);
                    let corners_v: Vec3 = k.iter().map(|s| s.value).sum();
                    let v = (2.0 * c.value + 0.25 * corners_v) / 3.0;
                    out[px] = match opts.aov {
                        Aov::Normal => v.normalize_or_zero().extend(1.0),
                        Aov::Shading => v.extend(1.0),
                    };
                } else {
                    let n = refine.samples_for(estimate);
                    if report.refined.len() <= n as usize {
                        report.refined.resize(n as usize + 1, 0);
                    }
                    report.refined[n as usize] += 1;
                    report.count_estimate(estimate / (n * n) as f32);
                    again.push((px, n));
                }
            }
        }
        // the pixels shaded again, their samples one after another
        positions.clear();
        let mut owner = Vec::new();
        for (slot, &(px, n)) in again.iter().enumerate() {
            let (x, y) = ((px % w) as u32, y0 + (px / w) as u32);
            for k in 0..n * n {
                positions.push(sample_position(x, y, k % n, k / n, n));
                owner.push(slot as u32);
            }
        }
        report.samples += positions.len() as u64;
        let mut sums = vec![SampleSum::default(); again.len()];
        self.shade_points(simd, view, opts.aov, &positions, &gradients, &mut scratch, |s, _, v| {
            sums[owner[s] as usize].add(v)
        });
        for (&(px, n), s) in again.iter().zip(sums) {
            out[px] = s.resolve(n, opts.aov);
        }
        if let Ok(mut total) = self.report.lock() {
            total.merge(&report);
        }
    }

    /// Shades the samples at image positions `positions` (pixels from the top-left
    /// corner), reading `rows` (which hold every cell row they need), handing each one
    /// on the terrain to `sink` as (its index, its world shading normal, what `aov`
    /// asks for). Runs of positions on one image line read the layers' filtered row
    /// ([`RowFilter`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn shade_points(
        &self,
        simd: Option<Avx>,
        view: &View,
        aov: Aov,
        positions: &[Vec2],
        rows: &GradientRows,
        scratch: &mut RowScratch,
        mut sink: impl FnMut(usize, Vec3, Vec3),
    ) {
        let total = positions.len();
        let [x0, xpx, xpy, y0, ypx, ypy] = self.to_cell;
        let (rw, rh) = (1.0 / self.hf.width as f64, 1.0 / self.hf.height as f64);
        let eye = view.camera.to_eye(Vec3::ZERO);
        let material = &view.shading.material;
        let perturbed = !view.stack.is_empty();
        let coloured = view.shading.color.is_some();
        // ka, kd, ks, n or Os from data, or Cook–Torrance: each lane shaded with its own
        // material in scalar code (the lanes' Phong takes one material for all eight)
        let varies = view.shading.material_varies();
        let needs_uv = perturbed || coloured || varies;
        // 1. every sample's raster cell coordinates, then its gradient, into the
        // scratch rows (padded to whole chunks of LANES; the padding stays a miss)
        scratch.fit(total);
        let RowScratch {
            fx,
            fy,
            gx,
            gy,
            hit,
            layer_rows,
        } = scratch;
        for (s, p) in positions.iter().enumerate() {
            let (p, py) = (p.x as f64, p.y as f64);
            (fx[s], fy[s]) = (x0 + xpx * p + xpy * py, y0 + ypx * p + ypy * py);
        }
        for s in 0..total {
            (gx[s], gy[s], hit[s]) = match self.gradient_cell(fx[s] as f32, fy[s] as f32, rows) {
                Some(g) => (g.x, g.y, true),
                None => (0.0, 0.0, false),
            };
        }
        let (fx, fy, gx, gy, hit) = (&*fx, &*fy, &*gx, &*gy, &*hit);
        let uv = |s: usize| Vec2::new(((fx[s] + 0.5) * rw) as f32, ((fy[s] + 0.5) * rh) as f32);
        // 2. shaded LANES samples at a time
        let light = LaneLight {
            exaggeration: self.hf.exaggeration,
            eye,
            material,
            lighting: &view.lighting,
        };
        let looks = |start: usize,
                     hit: &[bool; LANES],
                     tn: &mut Lanes3<LANES>,
                     od: &mut Lanes3<LANES>,
                     spread: &mut [f32; LANES]| {
            if !needs_uv {
                return;
            }
            // a miss lane's uv (NaN) and normal are not used
            let uvs: [Vec2; LANES] = std::array::from_fn(|l| if hit[l] { uv(start + l) } else { Vec2::ZERO });
            let lane_normals = if perturbed {
                let u = uvs.map(|t| t.x);
                let v = uvs.map(|t| t.y);
                view.stack.tangent_normal_along_row8(simd, &u, &v, layer_rows)
            } else {
                None
            };
            if let Some((t, s)) = lane_normals {
                (*tn, *spread) = (t, s);
            }
            for lane in (0..LANES).filter(|&l| hit[l]) {
                if perturbed && lane_normals.is_none() {
                    let (t, s) = view.stack.tangent_normal_spread(uvs[lane]);
                    (tn[0][lane], tn[1][lane], tn[2][lane], spread[lane]) = (t.x, t.y, t.z, s);
                }
                if coloured {
                    let c = view.shading.od_at(uvs[lane]);
                    (od[0][lane], od[1][lane], od[2][lane]) = (c.x, c.y, c.z);
                }
            }
        };
        let relight = |s: usize, n: Vec3, v: Vec3, od: Vec3, spread: f32| {
            let m = view.shading.material_at(uv(s));
            crate::shade::shade_brdf_filtered(n, v, od, &m, &view.lighting, spread)
        };
        shade_lanes(
            simd,
            &light,
            total,
            (gx, gy, hit),
            looks,
            varies && aov != Aov::Normal,
            relight,
            |s, normal, radiance| sink(s, normal, if aov == Aov::Normal { normal } else { radiance }),
        );
    }
}
