//! Plan views of a heightfield as an image-space kernel: an orthographic camera looking
//! straight down sees, at each sample, the terrain point straight below it, so no ray is
//! traced and no triangle or BVH is built. The sample's UV is the linear map of its
//! (x, z), which is what barycentric interpolation on the terrain mesh gives; coverage is
//! the full-resolution terrain mesh's (a cell-centre quad with four valid corners, or the
//! triangle that three valid corners keep); the frame, the composed perturbation and
//! Phong are [`crate::shade::shade_point`]'s, as in the ray caster.

use glam::{Vec2, Vec3, Vec4};

use super::{TerrainShader, View};
use crate::camera::{Camera, CameraRay, Projection};
use crate::image::{sample_position, Aov, RenderOptions, SampleSum};
use crate::shade::lanes::heightfield_point;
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
    /// Image position (pixels) to raster cell coordinates (`uv * size - 0.5`, the
    /// coordinates of [`crate::grid::footprint`]): `[x0, x_px, x_py, y0, y_px, y_py]`,
    /// from the camera's own rays ([`PlanView::uv`]), in f64 so no error accumulates.
    to_cell: [f64; 6],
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
        };
        // The map from image position to UV is affine (parallel rays, one plane): read
        // it off three rays a whole image apart.
        let (w, h) = (camera.width as f32, camera.height as f32);
        let at = |p: Vec2| view.uv(&camera.ray(p)).as_dvec2() * glam::DVec2::new(hf.width as f64, hf.height as f64);
        let (c0, cx, cy) = (at(Vec2::ZERO), at(Vec2::new(w, 0.0)), at(Vec2::new(0.0, h)));
        let (px, py) = ((cx - c0) / w as f64, (cy - c0) / h as f64);
        view.to_cell = [c0.x - 0.5, px.x, py.x, c0.y - 0.5, px.y, py.y];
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

/// One row of cell gradients (dz/dX, dz/dZ), NaN in holes.
type GradientRow = [[f32; 2]];

/// Where the plan kernel reads gradients: every cell's, when something has computed them
/// ([`HeightField::gradients`]), or the few consecutive rows an image row needs, computed
/// for it (a north-up view touches two cell rows per sample row), so a plan view without
/// layers never holds the whole gradient grid.
enum GradientRows<'a> {
    /// The whole grid, `width` cells a row.
    All(&'a [[f32; 2]], usize),
    /// Rows `first..first + cells.len() / width`, computed for this image row.
    Some {
        /// The first row's index.
        first: usize,
        /// Cells a row.
        width: usize,
        /// The rows' gradients, row-major.
        cells: Vec<[f32; 2]>,
    },
}

impl GradientRows<'_> {
    /// Gradient rows `j` and `j + 1`, `None` when they were not computed (the sample lies
    /// outside the rows this image row was found to need: not on the terrain).
    #[inline]
    fn pair(&self, j: usize) -> Option<(&GradientRow, &GradientRow)> {
        let (g, w, k) = match self {
            GradientRows::All(g, w) => (*g, *w, j),
            GradientRows::Some { first, width, cells } => (&cells[..], *width, j.checked_sub(*first)?),
        };
        let rows = g.get(k * w..(k + 2) * w)?;
        Some(rows.split_at(w))
    }
}

/// Most cell rows one image row may need for its rows to be computed per image row; a
/// view that needs more (turned away from north up) uses the whole grid.
const MAX_ROWS_PER_IMAGE_ROW: usize = 16;

/// Samples shaded together by the row kernel ([`crate::shade::lanes`]).
const LANES: usize = 8;

impl PlanView<'_> {
    /// The bilinear true-elevation gradient at raster cell coordinates `(fx, fy)`, `None`
    /// off the terrain mesh: [`PlanView::covered`] and [`HeightField::gradient_at_uv`]
    /// from one footprint (the same corners and weights, in the same order, and the same
    /// rule: four valid corners are not divided by their weights' sum).
    /// `rows` gives gradient rows j and j + 1 ([`GradientRows`]).
    #[inline]
    fn gradient_cell(&self, fx: f32, fy: f32, rows: &GradientRows) -> Option<Vec2> {
        let hf = self.hf;
        let (w, h) = (hf.width, hf.height);
        if !(fx >= 0.0 && fy >= 0.0 && fx <= (w - 1) as f32 && fy <= (h - 1) as f32) || w < 2 || h < 2 {
            return None;
        }
        // non-negative: truncation is floor
        let i = (fx as usize).min(w - 2);
        let j = (fy as usize).min(h - 2);
        let (lx, ly) = (fx - i as f32, fy - j as f32);
        let (top, bottom) = rows.pair(j)?;
        let corners = [top[i], top[i + 1], bottom[i], bottom[i + 1]];
        let ok = corners.map(|c| !c[0].is_nan());
        let covered = match ok {
            [true, true, true, true] => true,
            [false, true, true, true] => lx + ly >= 1.0,
            [true, false, true, true] => ly >= lx,
            [true, true, false, true] => lx >= ly,
            [true, true, true, false] => lx + ly <= 1.0,
            _ => false,
        };
        if !covered {
            return None;
        }
        // the footprint's weights: at the last row or column the footprint clamps its
        // second corner onto the first with weight 0; here the first corner gets weight 0
        // instead, which gives the same gradient
        let weight = [(1.0 - lx) * (1.0 - ly), lx * (1.0 - ly), (1.0 - lx) * ly, lx * ly];
        let mut sum = Vec2::ZERO;
        if ok == [true; 4] {
            for c in 0..4 {
                sum += Vec2::from(corners[c]) * weight[c];
            }
            return Some(sum);
        }
        let mut wsum = 0.0;
        for c in 0..4 {
            if ok[c] {
                sum += Vec2::from(corners[c]) * weight[c];
                wsum += weight[c];
            }
        }
        (wsum > 0.0).then(|| sum / wsum)
    }

    /// The gradient rows image row `y` (`ss` sample rows, `width` pixels) reads: every
    /// cell's if they exist already or the view is not north up, else the cell rows its
    /// samples fall between, computed now.
    fn gradient_rows(&self, y: u32, ss: u32, width: usize) -> GradientRows<'_> {
        let hf = self.hf;
        if let Some(g) = hf.gradients_if_computed() {
            return GradientRows::All(g, hf.width);
        }
        let [_, _, _, y0, ypx, ypy] = self.to_cell;
        let last = hf.height.saturating_sub(2);
        let (mut j0, mut j1) = (usize::MAX, 0);
        for sy in 0..ss {
            let py = sample_position(0, y, 0, sy, ss).y as f64;
            // cell rows at both ends of the sample row, computed as the kernel computes
            // them and rounded to f32 as it does: the map is affine and each step rounds
            // monotonically, so every sample's row lies between these
            let (a, b) = (
                (y0 + ypx * 0.0 + ypy * py) as f32,
                (y0 + ypx * width as f64 + ypy * py) as f32,
            );
            let (lo, hi) = (a.min(b), a.max(b));
            if hi < 0.0 || lo > (hf.height - 1) as f32 || !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            j0 = j0.min((lo.max(0.0) as usize).min(last));
            j1 = j1.max((hi.max(0.0) as usize).min(last));
        }
        if j0 > j1 {
            // no sample row crosses the grid
            return GradientRows::Some {
                first: 0,
                width: hf.width,
                cells: Vec::new(),
            };
        }
        // rows j0..=j1 and the row below each
        let rows = j1 - j0 + 2;
        if rows > MAX_ROWS_PER_IMAGE_ROW {
            return GradientRows::All(hf.gradients(), hf.width);
        }
        let mut cells = vec![[0.0f32; 2]; rows * hf.width];
        for (k, row) in cells.chunks_mut(hf.width).enumerate() {
            hf.gradient_row(j0 + k, row);
        }
        GradientRows::Some {
            first: j0,
            width: hf.width,
            cells,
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
    fn shade_row(&self, view: &View, opts: RenderOptions, y: u32, out: &mut [Vec4]) {
        let ss = opts.supersample.max(1);
        let per_px = (ss * ss) as usize;
        let total = out.len() * per_px;
        let [x0, xpx, xpy, y0, ypx, ypy] = self.to_cell;
        let (rw, rh) = (1.0 / self.hf.width as f64, 1.0 / self.hf.height as f64);
        let eye = view.camera.to_eye(Vec3::ZERO);
        let v = [[eye.x; LANES], [eye.y; LANES], [eye.z; LANES]];
        let material = &view.shading.material;
        let od0 = material.od;
        let perturbed = !view.stack.is_empty();
        let coloured = view.shading.color.is_some();
        let mut sums = vec![SampleSum::default(); out.len()];
        let rows = self.gradient_rows(y, ss, out.len());
        // the sub-pixel offsets of sample_position, and the (pixel, sample) of each lane
        let offsets: Vec<Vec2> = (0..ss * ss)
            .map(|k| sample_position(0, 0, k % ss, k / ss, ss))
            .collect();
        let (mut px, mut k) = (0usize, 0usize);
        let mut owner = [0usize; LANES];
        let yf = y as f32;
        for start in (0..total).step_by(LANES) {
            let (mut gx, mut gy) = ([0.0f32; LANES], [0.0f32; LANES]);
            let mut hit = [false; LANES];
            let mut uvs = [Vec2::ZERO; LANES];
            for lane in 0..LANES.min(total - start) {
                owner[lane] = px;
                let o = offsets[k];
                let p = Vec2::new(px as f32 + o.x, yf + o.y).as_dvec2();
                k += 1;
                if k == per_px {
                    (k, px) = (0, px + 1);
                }
                let (fx, fy) = (x0 + xpx * p.x + xpy * p.y, y0 + ypx * p.x + ypy * p.y);
                if let Some(g) = self.gradient_cell(fx as f32, fy as f32, &rows) {
                    (gx[lane], gy[lane], hit[lane]) = (g.x, g.y, true);
                    uvs[lane] = Vec2::new(((fx + 0.5) * rw) as f32, ((fy + 0.5) * rh) as f32);
                }
            }
            if !hit.contains(&true) {
                continue;
            }
            let mut tn = [[0.0f32; LANES], [0.0; LANES], [1.0; LANES]];
            let mut od = [[od0.x; LANES], [od0.y; LANES], [od0.z; LANES]];
            for lane in (0..LANES).filter(|&l| hit[l]) {
                if perturbed {
                    let t = view.stack.tangent_normal(uvs[lane]);
                    (tn[0][lane], tn[1][lane], tn[2][lane]) = (t.x, t.y, t.z);
                }
                if coloured {
                    let c = view.shading.od_at(uvs[lane]);
                    (od[0][lane], od[1][lane], od[2][lane]) = (c.x, c.y, c.z);
                }
            }
            let (n, c) = heightfield_point(&gx, &gy, self.hf.exaggeration, &tn, &v, &od, material, &view.lighting);
            let value = if opts.aov == Aov::Normal { n } else { c };
            for lane in 0..LANES.min(total - start) {
                if hit[lane] {
                    sums[owner[lane]].add(Vec3::new(value[0][lane], value[1][lane], value[2][lane]));
                }
            }
        }
        for (px, s) in out.iter_mut().zip(sums) {
            *px = s.resolve(ss, opts.aov);
        }
    }
}
