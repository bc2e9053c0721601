//! Normal-perturbation maps and their data modulation (seed eq. 2.4, docs/design.md §4).
//!
//! A layer's perturbation map holds, per texel, the x and y of the unit normal of its
//! spot height field in tangent axes (x along +u, y up the image): `(dx, dy)`. A layer's
//! data map holds its modulation F. The shading normal in tangent space is
//! `N_ts = normalize(sum_k g_k F_k dx_k, sum_k g_k F_k dy_k, 1)`, with gain g_k.

use glam::{DVec2, Vec2, Vec3};
use rayon::prelude::*;

use crate::grid::{axis_taps, Grid};
use crate::spots::SpotArray;

#[cfg(target_arch = "x86_64")]
mod avx;
mod splat;

pub use splat::spot_maps;

crate::named_enum! {
    /// How the height field's derivatives are obtained (`perturbation.derivative`,
    /// `--derivative`).
    pub enum Derivative ("derivative", default Analytic) {
        /// Closed-form derivative of the Gaussians at each texel centre (the reference).
        Analytic = "analytic",
        /// Central differences of the sampled array (the seed's way).
        Central = "central",
        /// 3x3 Sobel operator on the sampled array.
        Sobel = "sobel",
    }
}

/// The perturbation `(dx, dy)` for a height gradient given in surface coordinates
/// (y down the image): the x, y of `normalize(-dh/dx_t, -dh/dy_t, 1)` in tangent axes.
#[inline]
pub fn perturbation_from_gradient(grad_surface: DVec2) -> [f32; 2] {
    // tangent y points up the image: dh/dy_t = -dh/dy_surface
    let gx = grad_surface.x;
    let gy_t = -grad_surface.y;
    let inv = 1.0 / (gx * gx + gy_t * gy_t + 1.0).sqrt();
    [(-gx * inv) as f32, (-gy_t * inv) as f32]
}

/// The perturbation map of `spots` on a `width x height` texel grid over UV [0,1]².
pub fn perturbation_map(spots: &SpotArray, width: usize, height: usize, method: Derivative) -> Grid<[f32; 2]> {
    let ext = spots.extent;
    let step = DVec2::new(ext.x / width as f64, ext.y / height as f64);
    let centre = |i: isize, j: isize| DVec2::new((i as f64 + 0.5) * step.x, (j as f64 + 0.5) * step.y);
    let mut data = vec![[0.0f32; 2]; width * height];
    match method {
        Derivative::Analytic => {
            data.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
                for (i, out) in row.iter_mut().enumerate() {
                    *out = perturbation_from_gradient(spots.gradient(centre(i as isize, j as isize)));
                }
            });
        }
        Derivative::Central | Derivative::Sobel => {
            // Heights on the grid plus a one-texel apron, so every texel has neighbours.
            let aw = width + 2;
            let mut h = vec![0.0f64; aw * (height + 2)];
            h.par_chunks_mut(aw).enumerate().for_each(|(jj, row)| {
                for (ii, out) in row.iter_mut().enumerate() {
                    *out = spots.height(centre(ii as isize - 1, jj as isize - 1));
                }
            });
            let hv = |i: usize, j: usize| h[j * aw + i]; // apron coordinates
            data.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
                for (i, out) in row.iter_mut().enumerate() {
                    let (x, y) = (i + 1, j + 1);
                    let g = if method == Derivative::Central {
                        DVec2::new(
                            (hv(x + 1, y) - hv(x - 1, y)) / (2.0 * step.x),
                            (hv(x, y + 1) - hv(x, y - 1)) / (2.0 * step.y),
                        )
                    } else {
                        let gx = (hv(x + 1, y - 1) + 2.0 * hv(x + 1, y) + hv(x + 1, y + 1))
                            - (hv(x - 1, y - 1) + 2.0 * hv(x - 1, y) + hv(x - 1, y + 1));
                        let gy = (hv(x - 1, y + 1) + 2.0 * hv(x, y + 1) + hv(x + 1, y + 1))
                            - (hv(x - 1, y - 1) + 2.0 * hv(x, y - 1) + hv(x + 1, y - 1));
                        DVec2::new(gx / (8.0 * step.x), gy / (8.0 * step.y))
                    };
                    *out = perturbation_from_gradient(g);
                }
            });
        }
    }
    Grid { width, height, data }
}

/// Seed eq. 2.4 for one sample: the tangent-space normal from each layer's modulation
/// `g_k * F_k` and perturbation `(dx_k, dy_k)`.
#[inline]
pub fn modulated_normal(terms: impl IntoIterator<Item = (f32, Vec2)>) -> Vec3 {
    let mut s = Vec2::ZERO;
    for (f, d) in terms {
        s += f * d;
    }
    Vec3::new(s.x, s.y, 1.0).normalize()
}

/// One data layer ready to compose: its perturbation map, its modulation map F and gain.
#[derive(Clone, Debug)]
pub struct LayerMaps {
    /// Layer name (for reports and errors).
    pub name: String,
    /// Spot sigma, world units.
    pub sigma: f64,
    /// Gain g_k multiplying F (sign flips bumps and dimples).
    pub gain: f32,
    /// Perturbation map (dx, dy).
    pub perturbation: Grid<[f32; 2]>,
    /// Modulation F, same grid as `perturbation`; 0 where the data has no value.
    pub modulation: Grid<f32>,
    /// Where the maps are filtered to a sample's footprint: the perturbation's spread
    /// over each texel's footprint (slope variance of `(dx, dy)`, both axes, per unit
    /// modulation; [`crate::spots::SpotArray::gradient_blend_spread`]), same grid, for
    /// lighting the filtered normal (Toksvig); `None`: unfiltered maps, no spread.
    pub spread: Option<Grid<f32>>,
}

/// [`crate::grid::axis_taps`] for `L` lanes at once, as arrays the compiler vectorises:
/// `(i0, i1, fx)`, the same operations.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn column_taps_lanes<const L: usize>(u: &[f32; L], w: usize) -> ([usize; L], [usize; L], [f32; L]) {
    let x: [f32; L] = std::array::from_fn(|i| (u[i] * w as f32 - 0.5).clamp(0.0, (w - 1) as f32));
    let i0: [usize; L] = x.map(|x| x as i32 as usize);
    let i1: [usize; L] = i0.map(|i| (i + 1).min(w - 1));
    let fx: [f32; L] = std::array::from_fn(|i| x[i] - i0[i] as f32);
    (i0, i1, fx)
}

/// The bilinear filter in its separable order, the one every sampler of the layers uses
/// so they give the same bits: down each column first (`top (1 - fy) + bottom fy`), then
/// across (`left (1 - fx) + right fx`). `T` is a texel: f32, or `[dx, dy, F, 0]` as a Vec4.
#[inline(always)]
pub(crate) fn lerp_down<T>(top: T, bottom: T, fy: f32) -> T
where
    T: std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
{
    top * (1.0 - fy) + bottom * fy
}

impl LayerMaps {
    /// `(g * F(uv), d(uv))`, each bilinearly filtered from its own map (separable order,
    /// [`lerp_down`]).
    #[inline]
    pub fn sample(&self, uv: Vec2) -> (f32, Vec2) {
        let (w, h) = (self.perturbation.width, self.perturbation.height);
        let (i0, i1, fx) = axis_taps(uv.x, w);
        let (j0, j1, fy) = axis_taps(uv.y, h);
        let texel = |i: usize, j: usize| {
            let p = self.perturbation.data[j * w + i];
            glam::Vec3::new(p[0], p[1], self.modulation.data[j * w + i])
        };
        let left = lerp_down(texel(i0, j0), texel(i0, j1), fy);
        let right = lerp_down(texel(i1, j0), texel(i1, j1), fy);
        let s = lerp_down(left, right, fx);
        (self.gain * s.z, Vec2::new(s.x, s.y))
    }

    /// The spread at `uv` (bilinear, the separable order of [`LayerMaps::sample`]); 0
    /// without a spread map.
    #[inline]
    pub fn spread_at(&self, uv: Vec2) -> f32 {
        let Some(g) = &self.spread else {
            return 0.0;
        };
        let (w, h) = (g.width, g.height);
        let (i0, i1, fx) = axis_taps(uv.x, w);
        let (j0, j1, fy) = axis_taps(uv.y, h);
        let t = |i: usize, j: usize| g.data[j * w + i];
        lerp_down(
            lerp_down(t(i0, j0), t(i0, j1), fy),
            lerp_down(t(i1, j0), t(i1, j1), fy),
            fx,
        )
    }
}

/// Per layer, its texels filtered down to one `v` (rows `j0, j1` lerped by `fy`) over the
/// columns samples have asked for so far: samples along a line of constant `v` (a
/// north-up plan view's image row) then read two texels each instead of four, with the
/// same operations in the same order as [`LayerStack::tangent_normal`] (the same bits).
#[derive(Clone, Debug, Default)]
pub struct RowFilter {
    layers: Vec<FilteredRow>,
}

/// Adds layer terms `g F (dx, dy)` to the sums, lane by lane (`s[i]` is `[dx, dy, F,
/// spread]`), and `(g F)² spread` to `sv` where it is asked for.
#[inline(always)]
fn compose<const L: usize>(
    gain: f32,
    s: &[glam::Vec4; L],
    sx: &mut [f32; L],
    sy: &mut [f32; L],
    sv: Option<&mut [f32; L]>,
) {
    for i in 0..L {
        let g = gain * s[i].z;
        sx[i] += g * s[i].x;
        sy[i] += g * s[i].y;
    }
    if let Some(sv) = sv {
        for i in 0..L {
            let g = gain * s[i].z;
            sv[i] += (g * g) * s[i].w;
        }
    }
}

/// Tangent-space normals of `L` samples and the spread of their normals within each
/// (slope variance, both axes; 0 where the maps are not filtered to a footprint).
pub type LaneNormals<const L: usize> = ([[f32; L]; 3], [f32; L]);

/// [`modulated_normal`] lane by lane: `(sx, sy, 1)` times `1 / |.|` (glam's normalize, its
/// dot's order).
#[inline(always)]
fn normalized<const L: usize>(sx: &[f32; L], sy: &[f32; L]) -> [[f32; L]; 3] {
    let rcp: [f32; L] = std::array::from_fn(|i| 1.0 / ((sx[i] * sx[i] + sy[i] * sy[i]) + 1.0 * 1.0).sqrt());
    [
        std::array::from_fn(|i| sx[i] * rcp[i]),
        std::array::from_fn(|i| sy[i] * rcp[i]),
        std::array::from_fn(|i| 1.0 * rcp[i]),
    ]
}

impl FilteredRow {
    /// Makes columns `cols` of the layer's `w x h` `texels` hold their filtering to `v`,
    /// keeping what is already filtered to it (rows are read left to right, so each call
    /// adds a few columns).
    #[inline(always)]
    fn filter(&mut self, texels: &[[f32; 4]], w: usize, h: usize, v: f32, cols: std::ops::Range<usize>) {
        // most calls ask for columns already filtered to this v
        if self.v == Some(v) && self.filled.0 <= cols.start && cols.end <= self.filled.1 && self.texels.len() == w {
            return;
        }
        if self.v != Some(v) || self.texels.len() != w {
            self.v = Some(v);
            self.filled = (0, 0);
            self.texels.resize(w, glam::Vec4::ZERO);
            for p in &mut self.planes {
                p.resize(w + 8, 0.0);
            }
        }
        let (j0, j1, fy) = axis_taps(v, h);
        let (top, bottom) = (&texels[j0 * w..(j0 + 1) * w], &texels[j1 * w..(j1 + 1) * w]);
        let mut fill = |range: std::ops::Range<usize>| {
            for i in range {
                let t = lerp_down(glam::Vec4::from_array(top[i]), glam::Vec4::from_array(bottom[i]), fy);
                self.texels[i] = t;
                (
                    self.planes[0][i],
                    self.planes[1][i],
                    self.planes[2][i],
                    self.planes[3][i],
                ) = (t.x, t.y, t.z, t.w);
            }
        };
        let (a, b) = self.filled;
        if a == b {
            fill(cols.clone());
            self.filled = (cols.start, cols.end);
        } else {
            // both sides joined to what is filled (empty ranges when inside it)
            fill(cols.start..a);
            fill(b..cols.end);
            self.filled = (a.min(cols.start), b.max(cols.end));
        }
    }
}

/// One layer's row of [`RowFilter`].
#[derive(Clone, Debug, Default)]
struct FilteredRow {
    /// The `v` it is filtered to (`None`: nothing yet).
    v: Option<f32>,
    /// Columns `filled.0..filled.1` hold `[dx, dy, F, spread]` filtered to `v`.
    filled: (usize, usize),
    texels: Vec<glam::Vec4>,
    /// The same per channel (`planes[c][i]` is `texels[i][c]`), each padded by eight
    /// past the last column so eight lanes can be loaded from any column.
    planes: [Vec<f32>; 4],
}

/// Most layers drape composes, on the CPU and the GPU alike (the shader holds this many
/// layer textures): past it spots of that many sizes cannot be told apart anyway.
pub const MAX_LAYERS: usize = 8;

/// All layers of a scene, kept in a canonical order (descending sigma) so the sum, and
/// therefore the image, does not depend on the order the layers were listed in.
#[derive(Clone, Debug, Default)]
pub struct LayerStack {
    layers: Vec<LayerMaps>,
    baked: Option<Grid<Vec3>>,
    /// Per layer, its texels packed `[dx, dy, F, 0]` (one 16-byte read per corner for
    /// [`LayerStack::tangent_normal_lanes`]).
    packed: Vec<Vec<[f32; 4]>>,
}

/// A layer's perturbation, modulation and spread texels side by side, `[dx, dy, F,
/// spread]` (spread 0 without a spread map).
fn packed_texels(l: &LayerMaps) -> Vec<[f32; 4]> {
    let spread = |k: usize| l.spread.as_ref().map_or(0.0, |s| s.data[k]);
    l.perturbation
        .data
        .par_iter()
        .zip(&l.modulation.data)
        .enumerate()
        .map(|(k, (d, &f))| [d[0], d[1], f, spread(k)])
        .collect()
}

impl LayerStack {
    /// A stack from layers in any order. Fails if two layers share a sigma.
    pub fn new(mut layers: Vec<LayerMaps>) -> Result<LayerStack, String> {
        layers.sort_by(|a, b| b.sigma.total_cmp(&a.sigma).then_with(|| a.name.cmp(&b.name)));
        for w in layers.windows(2) {
            if w[0].sigma == w[1].sigma {
                return Err(format!(
                    "layers {:?} and {:?} share sigma {}: each layer needs its own sigma so its spots can be told apart",
                    w[0].name, w[1].name, w[0].sigma
                ));
            }
        }
        for l in &layers {
            let (p, m) = (&l.perturbation, &l.modulation);
            let spread_fits = l
                .spread
                .as_ref()
                .is_none_or(|s| (s.width, s.height) == (p.width, p.height) && s.data.len() == p.data.len());
            if (p.width, p.height) != (m.width, m.height)
                || p.data.len() != p.width * p.height
                || m.data.len() != p.data.len()
                || !spread_fits
            {
                return Err(format!(
                    "layer {:?}: its perturbation map ({} x {}) and modulation or spread map ({} x {}) differ",
                    l.name, p.width, p.height, m.width, m.height
                ));
            }
        }
        let packed = layers.iter().map(packed_texels).collect();
        Ok(LayerStack {
            layers,
            baked: None,
            packed,
        })
    }

    /// Sets the gains of the layers named (a layer's gain scales its modulation; its
    /// maps stay).
    pub fn set_gains<'a>(&mut self, gains: impl IntoIterator<Item = (&'a str, f32)>) {
        for (name, gain) in gains {
            if let Some(l) = self.layers.iter_mut().find(|l| l.name == name) {
                l.gain = gain;
            }
        }
    }

    /// A stack that samples one baked tangent-space normal map instead of composing
    /// layers: `normalize(bilinear(map))`, texel centres at (i+0.5)/W, clamped at the
    /// edges — Mitsuba 3's `bitmap` filter under its `normalmap`, so drape can render
    /// exactly what it exported (docs/design.md §10).
    pub fn baked(map: Grid<Vec3>) -> LayerStack {
        LayerStack {
            layers: Vec::new(),
            packed: Vec::new(),
            baked: Some(map),
        }
    }

    /// The baked map this stack samples, if it is one ([`LayerStack::baked`]).
    pub fn baked_map(&self) -> Option<&Grid<Vec3>> {
        self.baked.as_ref()
    }

    /// Layer `k`'s texels packed `[dx, dy, F, 0]` (its perturbation and modulation side by
    /// side, row-major): what the CPU's lane sampler and the GPU's layer texture read.
    pub fn packed_texels(&self, k: usize) -> &[[f32; 4]] {
        &self.packed[k]
    }

    /// The layers, largest sigma first.
    pub fn layers(&self) -> &[LayerMaps] {
        &self.layers
    }

    /// True when there is nothing to compose (a bare surface).
    pub fn is_empty(&self) -> bool {
        self.layers.is_empty() && self.baked.is_none()
    }

    /// True when some layer's maps carry a spread ([`LayerMaps::spread`]).
    pub fn has_spread(&self) -> bool {
        self.layers.iter().any(|l| l.spread.is_some())
    }

    /// [`LayerStack::tangent_normal`] and the spread of the normals within the sample,
    /// `sum (g F)² spread` over the layers (0 without spread maps).
    #[inline]
    pub fn tangent_normal_spread(&self, uv: Vec2) -> (Vec3, f32) {
        if !self.has_spread() || self.baked.is_some() {
            return (self.tangent_normal(uv), 0.0);
        }
        // tangent_normal's terms, each layer sampled once for both
        let mut sv = 0.0f32;
        let n = modulated_normal(self.layers.iter().map(|l| {
            let (g, d) = l.sample(uv);
            sv += (g * g) * l.spread_at(uv);
            (g, d)
        }));
        (n, sv)
    }

    /// The composed tangent-space normal at `uv` (unit; +z when there are no layers).
    #[inline]
    pub fn tangent_normal(&self, uv: Vec2) -> Vec3 {
        if self.layers.is_empty() && self.baked.is_none() {
            return Vec3::Z;
        }
        if let Some(map) = &self.baked {
            let fp = map.footprint(uv);
            let n: Vec3 = (0..4).map(|k| map.data[fp.index[k]] * fp.weight[k]).sum();
            return n.normalize_or(Vec3::Z);
        }
        modulated_normal(self.layers.iter().map(|l| l.sample(uv)))
    }

    /// [`LayerStack::tangent_normal`] at `L` points at once (`u[i], v[i]`), lane by lane
    /// the same operations in the same order (the same bits), the footprints and sums in
    /// straight-line loops over lanes that the compiler vectorises. `None` for a baked
    /// stack or one without layers (sample those per point).
    /// With the normals, their spread (`tangent_normal_spread`'s, lane by lane).
    #[inline(always)]
    pub fn tangent_normal_lanes<const L: usize>(&self, u: &[f32; L], v: &[f32; L]) -> Option<LaneNormals<L>> {
        if self.layers.is_empty() || self.baked.is_some() {
            return None;
        }
        let spread = self.has_spread();
        let (mut sx, mut sy, mut sv) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
        for (layer, texels) in self.layers.iter().zip(&self.packed) {
            let (w, h) = (layer.perturbation.width, layer.perturbation.height);
            let (i0, i1, fx) = column_taps_lanes(u, w);
            let (j0, j1, fy) = column_taps_lanes(v, h);
            // LayerMaps::sample, lane by lane, the three channels at once (glam's Vec4
            // is one SIMD register; each component is the scalar expression)
            let mut s = [glam::Vec4::ZERO; L];
            for i in 0..L {
                let texel = |c: usize, r: usize| glam::Vec4::from_array(texels[r * w + c]);
                let left = lerp_down(texel(i0[i], j0[i]), texel(i0[i], j1[i]), fy[i]);
                let right = lerp_down(texel(i1[i], j0[i]), texel(i1[i], j1[i]), fy[i]);
                s[i] = lerp_down(left, right, fx[i]);
            }
            compose(layer.gain, &s, &mut sx, &mut sy, spread.then_some(&mut sv));
        }
        Some((normalized(&sx, &sy), sv))
    }

    /// [`LayerStack::tangent_normal_lanes`] for points that share one `v` (all `v[i]`
    /// equal, as along a north-up plan view's image row), reading each layer's texels
    /// filtered down to that `v` once ([`RowFilter`]): two texels a point instead of
    /// four, the same bits. Points that do not share a `v` take the general path.
    #[inline(always)]
    pub fn tangent_normal_lanes_along_row<const L: usize>(
        &self,
        u: &[f32; L],
        v: &[f32; L],
        rows: &mut RowFilter,
    ) -> Option<LaneNormals<L>> {
        if self.layers.is_empty() || self.baked.is_some() {
            return None;
        }
        if !v.iter().all(|&x| x == v[0]) {
            return self.tangent_normal_lanes(u, v);
        }
        rows.layers.resize_with(self.layers.len(), FilteredRow::default);
        let spread = self.has_spread();
        let (mut sx, mut sy, mut sv) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
        for ((layer, texels), row) in self.layers.iter().zip(&self.packed).zip(&mut rows.layers) {
            let (w, h) = (layer.perturbation.width, layer.perturbation.height);
            let (i0, i1, fx) = column_taps_lanes(u, w);
            let lo = i0.iter().copied().min().unwrap_or(0);
            let hi = i1.iter().copied().max().unwrap_or(0) + 1;
            row.filter(texels, w, h, v[0], lo..hi);
            let mut s = [glam::Vec4::ZERO; L];
            for i in 0..L {
                s[i] = lerp_down(row.texels[i0[i]], row.texels[i1[i]], fx[i]);
            }
            compose(layer.gain, &s, &mut sx, &mut sy, spread.then_some(&mut sv));
        }
        Some((normalized(&sx, &sy), sv))
    }

    /// [`LayerStack::tangent_normal_lanes_along_row`] for eight points, in AVX registers
    /// when `simd` says the CPU has them (`perturb::avx`: the same bits), else the lane
    /// loops.
    #[inline(always)]
    pub fn tangent_normal_along_row8(
        &self,
        simd: Option<crate::simd::Avx>,
        u: &[f32; 8],
        v: &[f32; 8],
        rows: &mut RowFilter,
    ) -> Option<LaneNormals<8>> {
        #[cfg(target_arch = "x86_64")]
        if let Some(a) = simd {
            if self.layers.is_empty() || self.baked.is_some() {
                return None;
            }
            if !v.iter().all(|&x| x == v[0]) {
                return self.tangent_normal_lanes(u, v);
            }
            rows.layers.resize_with(self.layers.len(), FilteredRow::default);
            let spread = self.has_spread();
            let (mut sx, mut sy, mut sv) = (a.splat(0.0), a.splat(0.0), a.splat(0.0));
            for ((layer, texels), row) in self.layers.iter().zip(&self.packed).zip(&mut rows.layers) {
                let (w, h) = (layer.perturbation.width, layer.perturbation.height);
                let taps = avx::column_taps(a, u, w);
                // taps lie in 0..w (clamped)
                let lo = taps.0.iter().copied().min().unwrap_or(0) as usize;
                let hi = taps.1.iter().copied().max().unwrap_or(0) as usize + 1;
                row.filter(texels, w, h, v[0], lo..hi);
                let sums = (&mut sx, &mut sy, spread.then_some(&mut sv));
                if let Err(sums) = avx::add_layer_window(a, &row.planes, &taps, layer.gain, sums) {
                    let filtered: &[f32] = bytemuck::cast_slice(&row.texels);
                    avx::add_layer(a, filtered, &taps, layer.gain, sums);
                }
            }
            return Some((avx::normalized(a, sx, sy), sv.to_array()));
        }
        let _ = simd;
        self.tangent_normal_lanes_along_row(u, v, rows)
    }

    /// The composed map baked on a `width x height` grid (unit tangent-space normals).
    pub fn bake(&self, width: usize, height: usize) -> Grid<Vec3> {
        let mut g = Grid::filled(width, height, Vec3::Z);
        g.data.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
            for (i, out) in row.iter_mut().enumerate() {
                let uv = Vec2::new((i as f32 + 0.5) / width as f32, (j as f32 + 0.5) / height as f32);
                *out = self.tangent_normal(uv);
            }
        });
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_gradient_gives_no_perturbation() {
        assert_eq!(perturbation_from_gradient(DVec2::ZERO), [0.0, 0.0]);
        // rising to +x (east): the normal tips to -x
        let p = perturbation_from_gradient(DVec2::new(1.0, 0.0));
        assert!(p[0] < 0.0 && p[1] == 0.0);
        // rising toward +v (down the image) means falling toward tangent +y: normal tips to +y
        let p = perturbation_from_gradient(DVec2::new(0.0, 1.0));
        assert!(p[1] > 0.0);
    }

    #[test]
    fn lanes_give_each_point_the_scalar_tangent_normal() {
        let mut rng = crate::test_rng::unit(0x2545_f491_4f6c_dd1du64);
        let mut layer = |name: &str, sigma: f64, w: usize, h: usize| LayerMaps {
            name: name.into(),
            sigma,
            gain: 0.5 + rng(),
            perturbation: Grid {
                width: w,
                height: h,
                data: (0..w * h).map(|_| [rng() - 0.5, rng() - 0.5]).collect(),
            },
            modulation: Grid {
                width: w,
                height: h,
                data: (0..w * h).map(|_| 2.0 * rng() - 1.0).collect(),
            },
            spread: Some(Grid {
                width: w,
                height: h,
                data: (0..w * h).map(|_| 0.01 * rng()).collect(),
            }),
        };
        let stack = LayerStack::new(vec![
            layer("a", 2.0, 7, 5),
            layer("b", 1.0, 13, 17),
            layer("c", 3.0, 1, 1),
        ])
        .unwrap();
        for round in 0..500 {
            // inside, on and past the edges, and NaN
            let mut u: [f32; 8] = std::array::from_fn(|_| 1.4 * rng() - 0.2);
            let v: [f32; 8] = std::array::from_fn(|_| 1.4 * rng() - 0.2);
            if round % 7 == 0 {
                (u[0], u[3]) = (f32::NAN, 1.0);
            }
            let (lanes, spread) = stack.tangent_normal_lanes(&u, &v).unwrap();
            for i in 0..8 {
                let (want, want_spread) = stack.tangent_normal_spread(Vec2::new(u[i], v[i]));
                let got = Vec3::new(lanes[0][i], lanes[1][i], lanes[2][i]);
                let same = |a: f32, b: f32| a == b || (a.is_nan() && b.is_nan());
                let all = (0..3).all(|k| same(got[k], want[k])) && same(spread[i], want_spread);
                assert!(
                    all,
                    "lane {i} at ({}, {}): {got} vs {want}, spread {} vs {want_spread}",
                    u[i], v[i], spread[i]
                );
            }
        }
        assert!(LayerStack::default().tangent_normal_lanes(&[0.5], &[0.5]).is_none());
        // along rows of one v: columns in any order, rows revisited, NaN
        let mut rows = RowFilter::default();
        for round in 0..500 {
            let v = if round % 11 == 0 { f32::NAN } else { 1.4 * rng() - 0.2 };
            for k in 0..3 {
                // scattered, or neighbours (a magnified row: the AVX window path)
                let base = 1.4 * rng() - 0.2;
                let mut u: [f32; 8] = if k == 1 {
                    std::array::from_fn(|i| base + 0.02 * i as f32)
                } else {
                    std::array::from_fn(|_| 1.4 * rng() - 0.2)
                };
                if (round + k) % 13 == 0 {
                    (u[2], u[5]) = (f32::NAN, 1.0);
                }
                let (lanes, spread) = stack.tangent_normal_lanes_along_row(&u, &[v; 8], &mut rows).unwrap();
                // and in AVX registers, where the CPU has them
                let simd = crate::simd::Avx::detect();
                let (fast, fast_spread) = stack.tangent_normal_along_row8(simd, &u, &[v; 8], &mut rows).unwrap();
                let bits = |l: &[[f32; 8]; 3]| l.map(|c| c.map(f32::to_bits));
                assert_eq!(
                    (bits(&fast), fast_spread.map(f32::to_bits)),
                    (bits(&lanes), spread.map(f32::to_bits)),
                    "row lanes at v = {v}, AVX: {}",
                    simd.is_some()
                );
                for i in 0..8 {
                    let (want, want_spread) = stack.tangent_normal_spread(Vec2::new(u[i], v));
                    let got = Vec3::new(lanes[0][i], lanes[1][i], lanes[2][i]);
                    let same = |a: f32, b: f32| a == b || (a.is_nan() && b.is_nan());
                    assert!(
                        (0..3).all(|k| same(got[k], want[k])) && same(spread[i], want_spread),
                        "row lane {i} at ({}, {v}): {got} vs {want}",
                        u[i]
                    );
                }
            }
        }
    }

    #[test]
    fn modulated_normal_is_unit_and_flat_for_zero_data() {
        let n = modulated_normal([(0.0, Vec2::new(0.3, -0.2))]);
        assert_eq!(n, Vec3::Z);
        let n = modulated_normal([(2.0, Vec2::new(0.3, -0.2)), (-1.0, Vec2::new(0.1, 0.1))]);
        assert!((n.length() - 1.0).abs() < 1e-6);
    }
}
