//! Gaussian sampling arrays G_k: jittered grids of Gaussian spots over a surface's UV
//! domain, measured in world units so that spots are round on the surface (docs/design.md §4).
//!
//! Coordinates here are *surface coordinates* `s = (u * L_u, v * L_v)` in world units
//! (metres on terrain), x along +u and y along +v (down the image).
//!
//! Spots are placed in world units by a global hash: the grid of spacing `s` is anchored
//! at the world origin, cell `(gx, gy)` covers `[gx s, (gx + 1) s) x [gy s, (gy + 1) s)`
//! and its jitter is a hash of the seed and `(gx, gy)` alone. A surface says where it lies
//! in that frame ([`SpotFrame::anchor`]), so any window of a DEM gets exactly the spots the
//! whole DEM has there, including those just outside it whose Gaussians reach in.

use glam::{DVec2, Vec2};

/// Largest number of spots one layer may have (a guard against a sigma far too small
/// for the surface).
pub const MAX_SPOTS: usize = 16_000_000;

/// Largest truncation radius, sigmas.
pub const MAX_TRUNCATE: f64 = 16.0;

/// Parameters of one layer's sampling array.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotParams {
    /// Standard deviation of each spot, world units.
    pub sigma: f64,
    /// Spacing of the jittered grid, world units (default 4 sigma).
    pub spacing: f64,
    /// Jitter as a fraction of the spacing: each centre moves within ±jitter*spacing/2.
    pub jitter: f64,
    /// Height of a spot in sigmas: amplitude A = relief * sigma (default 2).
    pub relief: f64,
    /// Seed of the placement: the same seed gives the same spots.
    pub seed: u64,
    /// Spots are evaluated out to `truncate * sigma` (default 4).
    pub truncate: f64,
}

/// The spot parameter a [`SpotError`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SpotField {
    /// The standard deviation (also: too many spots for the surface).
    Sigma,
    /// The grid spacing.
    Spacing,
    /// The jitter.
    Jitter,
    /// The truncation radius.
    Truncate,
}

/// Why spots cannot be placed, and which parameter is at fault.
#[derive(Clone, Debug, PartialEq)]
pub struct SpotError {
    /// The parameter.
    pub field: SpotField,
    /// What is wrong.
    pub message: String,
}

impl SpotError {
    fn sigma(message: String) -> Self {
        SpotError {
            field: SpotField::Sigma,
            message,
        }
    }
}

impl From<SpotError> for String {
    fn from(e: SpotError) -> String {
        e.message
    }
}

impl std::fmt::Display for SpotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl SpotParams {
    /// Why these parameters cannot make spots, if they cannot, naming the parameter at
    /// fault: sigma and spacing positive, jitter within 0..1, truncation within
    /// 1..[`MAX_TRUNCATE`].
    pub fn check(&self) -> Result<(), SpotError> {
        let p = self;
        let fail = |field, message| Err(SpotError { field, message });
        if !(p.sigma.is_finite() && p.sigma > 0.0) {
            return fail(SpotField::Sigma, format!("sigma must be positive, got {}", p.sigma));
        }
        if !(p.spacing.is_finite() && p.spacing > 0.0) {
            return fail(
                SpotField::Spacing,
                format!("spacing must be positive, got {}", p.spacing),
            );
        }
        if !(0.0..=1.0).contains(&p.jitter) {
            return fail(
                SpotField::Jitter,
                format!("jitter must be within 0..1, got {}", p.jitter),
            );
        }
        if !(p.truncate.is_finite() && (1.0..=MAX_TRUNCATE).contains(&p.truncate)) {
            return fail(
                SpotField::Truncate,
                format!(
                    "truncate must be within 1..{MAX_TRUNCATE} sigma (past it exp(-r^2/2) is below 1e-55: nothing changes but the time), got {}",
                    p.truncate
                ),
            );
        }
        Ok(())
    }

    /// Defaults for a given sigma: spacing 4 sigma, jitter 0.5, relief 2, truncation 4
    /// sigma. (docs/design.md §4 suggested 3 sigma and 0.8, which lets centres come within
    /// 0.6 sigma so spots merge into blobs, and relief 1, whose bumps barely show under
    /// two 45-degree lights; see the README.)
    pub fn with_sigma(sigma: f64) -> Self {
        SpotParams {
            sigma,
            spacing: 4.0 * sigma,
            jitter: 0.5,
            relief: 2.0,
            seed: 1,
            truncate: 4.0,
        }
    }

    /// Spot amplitude A = relief * sigma, world units.
    pub fn amplitude(&self) -> f64 {
        self.relief * self.sigma
    }

    /// An upper estimate of one spot's perturbation spread through a footprint of side
    /// `w` (world units), per unit modulation: its gradient's variance over the square,
    /// `relief² min((w/σ)²/6, 1/e)` (the Taylor bound `w²/12 |H|²` at the centre, where
    /// the curvature is greatest, capped by the steepest slope's square).
    pub fn spread_bound(&self, w: f64) -> f64 {
        let r = w / self.sigma;
        self.relief * self.relief * (r * r / 6.0).min((-1.0f64).exp())
    }

    /// The height gradient (dh/dx, dh/dy, surface coordinates, dimensionless) of one spot
    /// at offset `d` (world units) from its centre; zero past the truncation radius. The
    /// same operations as [`SpotArray::gradient`] over an array whose only near spot it is.
    pub fn one_spot_gradient(&self, d: DVec2) -> DVec2 {
        let r = self.truncate * self.sigma;
        if d.length_squared() > r * r {
            return DVec2::ZERO;
        }
        let s2 = self.sigma * self.sigma;
        let inv = 1.0 / (2.0 * s2);
        let mut grad = DVec2::ZERO;
        grad -= d / s2 * (-d.length_squared() * inv).exp();
        grad * self.amplitude()
    }
}

/// splitmix64: a tiny, fixed, well-known mixer. Placement must never change with a
/// crate upgrade (the same scene gives the same image), so it is kept here.
fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Uniform in [0, 1) from 53 bits of a hash.
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A standard-normal deviate fixed by `key` (splitmix64 twice, then Box-Muller): the
/// reproducible noise the shape-analysis tests and accuracy charts put on data.
pub fn normal_deviate(key: u64) -> f64 {
    let a = splitmix64(key);
    let b = splitmix64(a);
    let u1 = ((a >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * unit(b)).cos()
}

/// `v.floor()` without a libm call (baseline x86-64 has no rounding instruction): exact
/// for |x| < 2^53; beyond, and for NaN, whatever `as` gives (the callers clamp).
#[inline]
fn floor2(v: DVec2) -> DVec2 {
    let f = |x: f64| {
        if x.abs() < 9.0e15 {
            let t = x as i64 as f64;
            if t > x {
                t - 1.0
            } else {
                t
            }
        } else {
            x.floor()
        }
    };
    DVec2::new(f(v.x), f(v.y))
}

/// Where a surface lies in the world frame spots are placed in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotFrame {
    /// World position (world units: metres on terrain; x east or +u, y south or +v) of
    /// surface point (0, 0). A georeferenced DEM's is its north-west corner in CRS units
    /// times metres per unit; a mesh's UV domain and an unreferenced DEM's is (0, 0).
    pub anchor: DVec2,
    /// Extent of the whole surface this one is cut from, world units (a window's DEM's;
    /// else the surface's own): the default layers' sigmas scale with it, so a window
    /// gets the whole DEM's layers.
    pub whole_extent: Vec2,
}

impl SpotFrame {
    /// The frame of a surface of `extent` that is cut from nothing, anchored at (0, 0).
    pub fn at_origin(extent: Vec2) -> SpotFrame {
        SpotFrame {
            anchor: DVec2::ZERO,
            whole_extent: extent,
        }
    }
}

/// One layer's spots over a domain of `extent` world units.
#[derive(Clone, Debug)]
pub struct SpotArray {
    /// The parameters the array was made with.
    pub params: SpotParams,
    /// Domain size (L_u, L_v), world units.
    pub extent: DVec2,
    /// Grid cells across and down: every cell whose spot can reach the domain.
    pub cells: (usize, usize),
    /// Global index `(gx, gy)` of the first cell (the placement hash's key).
    pub first_cell: (i64, i64),
    /// Surface coordinates of the first cell's corner.
    pub origin: DVec2,
    /// Spot centres, one per cell, row-major, surface coordinates.
    pub centres: Vec<DVec2>,
    /// The side of the square every evaluation averages over, world units
    /// ([`SpotArray::seen_through`]); 0: the spots at a point.
    pub footprint: f64,
    /// The world corner of the domain and the anchor coordinates are relative to
    /// (what [`SpotArray::seen_through`] covers again).
    domain_lo: DVec2,
    anchor: DVec2,
}

/// One spot along one axis, as a footprint of side `w` sees it at offset `d` from its
/// centre: `(E, D)`, the Gaussian `exp(-t²/2σ²)` averaged over `[d - w/2, d + w/2]` and
/// its derivative's average, `(exp(-(d+w/2)²/2σ²) - exp(-(d-w/2)²/2σ²)) / w`; at `w` = 0
/// the Gaussian and its derivative at `d` (the same operations as ever, so an array seen
/// at a point gives the bits it gave before footprints). A spot is `E(dx) E(dy)` and its
/// gradient `A (D(dx) E(dy), E(dx) D(dy))`: separable, so the box average of the
/// gradient over a square is exact.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AxisFilter {
    /// `1 / 2σ²`.
    inv: f64,
    /// `σ²`.
    s2: f64,
    /// The footprint's side, world units.
    w: f64,
    /// `1 / (σ √2)`, for the error function.
    erf_scale: f64,
    /// `σ √(π / 2) / w`: the Gaussian's integral over the footprint's width, normalised.
    mean_scale: f64,
}

impl AxisFilter {
    pub(crate) fn new(sigma: f64, w: f64) -> AxisFilter {
        let w = if w.is_finite() && w > 0.0 { w } else { 0.0 };
        AxisFilter {
            inv: 1.0 / (2.0 * sigma * sigma),
            s2: sigma * sigma,
            w,
            erf_scale: 1.0 / (sigma * std::f64::consts::SQRT_2),
            mean_scale: if w > 0.0 {
                sigma * (0.5 * std::f64::consts::PI).sqrt() / w
            } else {
                0.0
            },
        }
    }

    /// `(E, D)` at offset `d`.
    #[inline(always)]
    pub(crate) fn at(&self, d: f64) -> (f64, f64) {
        let (e, dd, _, _) = self.at_edges(d);
        (e, dd)
    }

    /// [`AxisFilter::at`] with the Gaussian at the footprint's two edges,
    /// `exp(-(d ± w/2)²/2σ²)` (what [`AxisFilter::moments`] reuses; 0 at a point).
    #[inline(always)]
    fn at_edges(&self, d: f64) -> (f64, f64, f64, f64) {
        if self.w == 0.0 {
            let e = (-d * d * self.inv).exp();
            return (e, -d / self.s2 * e, 0.0, 0.0);
        }
        let (a, b) = (d + 0.5 * self.w, d - 0.5 * self.w);
        let (ea, eb) = ((-a * a * self.inv).exp(), (-b * b * self.inv).exp());
        // erf(x) - erf(y) = erfc(y) - erfc(x): on the far side of the centre the
        // complements keep the tail's digits
        let diff = if b >= 0.0 {
            libm::erfc(b * self.erf_scale) - libm::erfc(a * self.erf_scale)
        } else if a <= 0.0 {
            libm::erfc(-a * self.erf_scale) - libm::erfc(-b * self.erf_scale)
        } else {
            libm::erf(a * self.erf_scale) - libm::erf(b * self.erf_scale)
        };
        (self.mean_scale * diff, (ea - eb) / self.w, ea, eb)
    }

    /// [`AxisFilter::moments`] when `spread` asks for the second moments, else
    /// [`AxisFilter::at`]'s two with zeros (no error functions spent on them).
    #[inline(always)]
    pub(crate) fn factors(&self, d: f64, spread: bool) -> (f64, f64, f64, f64) {
        if spread {
            self.moments(d)
        } else {
            let (e, dd) = self.at(d);
            (e, dd, 0.0, 0.0)
        }
    }

    /// The factors of a spot's gradient *variance* over the footprint at offset `d`:
    /// `(E, D, P, Q)`, [`AxisFilter::at`]'s two and the box averages of the squared
    /// Gaussian, `P = mean exp(-t²/σ²)`, and of its squared derivative,
    /// `Q = mean (t/σ²)² exp(-t²/σ²)`, in closed form (`exp(-t²/σ²)` is a Gaussian of
    /// σ/√2: `P = σ√π/2/w (erf(a/σ) - erf(b/σ))`, `Q = (P - (a e_a² - b e_b²)/w) / 2σ²`
    /// with `a, b = d ± w/2`). A spot's gradient over the square then has mean
    /// `A (D(dx) E(dy), E(dx) D(dy))` and second moment `A² (Q(dx) P(dy) + P(dx) Q(dy))`.
    /// At a point (w = 0): `P = E²`, `Q = D²`.
    #[inline(always)]
    pub(crate) fn moments(&self, d: f64) -> (f64, f64, f64, f64) {
        let (e, dd, ea, eb) = self.at_edges(d);
        if self.w == 0.0 {
            return (e, dd, e * e, dd * dd);
        }
        let (a, b) = (d + 0.5 * self.w, d - 0.5 * self.w);
        let (ea2, eb2) = (ea * ea, eb * eb);
        let scale = std::f64::consts::SQRT_2 * self.erf_scale;
        // erf differences at 1/σ, the far side by their complements (as `at`)
        let diff = if b >= 0.0 {
            libm::erfc(b * scale) - libm::erfc(a * scale)
        } else if a <= 0.0 {
            libm::erfc(-a * scale) - libm::erfc(-b * scale)
        } else {
            libm::erf(a * scale) - libm::erf(b * scale)
        };
        let p = self.mean_scale / std::f64::consts::SQRT_2 * diff;
        let q = (p - (a * ea2 - b * eb2) / self.w) * self.inv;
        (e, dd, p, q.max(0.0))
    }

    /// How far past the truncation radius an offset may lie and its footprint still
    /// reach inside it, along one axis.
    #[inline(always)]
    fn half(&self) -> f64 {
        0.5 * self.w
    }
}

/// The indices `i0..i1` of the ascending `v` within `lo..=hi`.
#[inline]
fn span(v: &[f64], lo: f64, hi: f64) -> (usize, usize) {
    (v.partition_point(|&x| x < lo), v.partition_point(|&x| x <= hi))
}

/// A sum `(gradient / A, sum f G, sum G, variance / A²)` as `(gradient, blended value,
/// perturbation spread)`: the gradient times the amplitude `amplitude`, the value 0
/// where no spot reaches, the spread [`perturbation_spread`]'s.
#[inline(always)]
fn resolved((g, num, den, var): (DVec2, f64, f64, f64), amplitude: f64) -> (DVec2, f32, f32) {
    let g = g * amplitude;
    let value = if den > 0.0 { (num / den) as f32 } else { 0.0 };
    let spread = if var > 0.0 {
        perturbation_spread(var, amplitude, g)
    } else {
        0.0
    };
    (g, value, spread)
}

/// One spot's gradient variance over a square footprint (trace of the covariance, both
/// axes, per unit amplitude²) from its column and row factors `(E, D, P, Q)`
/// ([`AxisFilter::moments`]): the second moment `Q(dx) P(dy) + P(dx) Q(dy)` less the
/// squared mean `(D(dx) E(dy))² + (E(dx) D(dy))²`, never negative.
#[inline(always)]
pub(crate) fn spot_variance((ex, dx, px, qx): (f64, f64, f64, f64), (ey, dy, py, qy): (f64, f64, f64, f64)) -> f64 {
    let (mx, my) = (dx * ey, ex * dy);
    ((qx * py + px * qy) - (mx * mx + my * my)).max(0.0)
}

/// The slope variance of a layer's perturbation `(dx, dy)` within a footprint (the
/// trace: both axes, per unit modulation) from its height gradient's: `A² var` with the
/// perturbation's contraction `1 / (1 + |g|²)²` at the mean gradient `g`
/// ([`crate::perturb::perturbation_from_gradient`] linearised).
#[inline(always)]
pub fn perturbation_spread(gradient_variance: f64, amplitude: f64, mean_gradient: DVec2) -> f32 {
    let c = 1.0 + mean_gradient.length_squared();
    (amplitude * amplitude * gradient_variance / (c * c)) as f32
}

/// The squared distance from a spot's centre to the nearest point of a square footprint
/// at offset `d` of half side `half` (the offset's own length at a point).
#[inline(always)]
pub(crate) fn reach2(d: DVec2, half: f64) -> f64 {
    if half == 0.0 {
        return d.length_squared();
    }
    let x = (d.x.abs() - half).max(0.0);
    let y = (d.y.abs() - half).max(0.0);
    x * x + y * y
}

impl SpotArray {
    /// Places one jittered spot per grid cell over `[0, L_u] x [0, L_v]`, the grid
    /// anchored at surface point (0, 0) ([`SpotArray::anchored`] with anchor zero).
    pub fn new(params: SpotParams, extent: Vec2) -> Result<SpotArray, SpotError> {
        Self::anchored(params, extent, DVec2::ZERO)
    }

    /// Places the world's spots over `[0, L_u] x [0, L_v]` for a surface whose point
    /// (0, 0) lies at `anchor` in the world frame (world units): every spot whose
    /// truncated Gaussian reaches the domain, each where the global hash puts it.
    pub fn anchored(params: SpotParams, extent: Vec2, anchor: DVec2) -> Result<SpotArray, SpotError> {
        params.check()?;
        if !anchor.is_finite() {
            return Err(SpotError::sigma(format!(
                "the surface's anchor must be finite, got {anchor}"
            )));
        }
        let extent = extent.as_dvec2();
        let mut a = Self::covering(params, anchor, anchor + extent, anchor, 0.0)?;
        a.extent = extent;
        Ok(a)
    }

    /// The world's spots whose truncated Gaussians reach the world rectangle `lo..hi`
    /// (world units), with centres and origin in world coordinates (anchor zero), so
    /// that [`SpotArray::gradient`] takes world points: two arrays over overlapping
    /// rectangles give the same bits at the same point (map tiles, `crate::tiles`).
    pub fn in_world(params: SpotParams, lo: DVec2, hi: DVec2) -> Result<SpotArray, SpotError> {
        if !(lo.is_finite() && hi.is_finite() && lo.cmple(hi).all()) {
            return Err(SpotError::sigma(format!(
                "the spots' rectangle {lo} .. {hi} must be finite and ordered"
            )));
        }
        params.check()?;
        let mut a = Self::covering(params, lo, hi, DVec2::ZERO, 0.0)?;
        a.extent = hi - lo;
        Ok(a)
    }

    /// The same spots as this array, over the same domain, seen through a square
    /// footprint of side `footprint` (world units: a pixel's, or a sample's, side on the
    /// spot plane): every evaluation ([`SpotArray::gradient`], [`SpotArray::blend`], the
    /// maps) gives the average over the square centred on the point, in closed form
    /// (separable Gaussians: error functions and exponentials), and the array also holds
    /// the spots whose truncated Gaussians reach into the square. One sample a pixel
    /// then shows the pixel's mean gradient, as a pixel's many samples would: spots far
    /// under a pixel fade to flat instead of aliasing into speckle. 0 gives the spots at
    /// a point.
    pub fn seen_through(&self, footprint: f64) -> Result<SpotArray, SpotError> {
        if !(footprint.is_finite() && footprint >= 0.0) {
            return Err(SpotError::sigma(format!(
                "the footprint spots are seen through must be finite and not negative, got {footprint}"
            )));
        }
        let mut a = Self::covering(
            self.params,
            self.domain_lo,
            self.domain_lo + self.extent,
            self.anchor,
            footprint,
        )?;
        a.extent = self.extent;
        Ok(a)
    }

    /// The spots reaching world rectangle `lo..hi`, in coordinates relative to `anchor`.
    fn covering(
        params: SpotParams,
        lo_world: DVec2,
        hi_world: DVec2,
        anchor: DVec2,
        footprint: f64,
    ) -> Result<SpotArray, SpotError> {
        let p = params;
        let extent = hi_world - lo_world;
        // cells whose spot (within its cell +- jitter/2) comes within the truncation
        // radius of the domain, or of a footprint centred in it: [lo - r, hi + r] in
        // world units
        let r = p.truncate * p.sigma + 0.5 * footprint;
        let lo = ((lo_world - DVec2::splat(r)) / p.spacing).floor();
        let hi = ((hi_world + DVec2::splat(r)) / p.spacing).floor();
        let (nx, ny) = (hi.x - lo.x + 1.0, hi.y - lo.y + 1.0);
        if !(lo.abs().max_element() < 4.0e18 && hi.abs().max_element() < 4.0e18) {
            return Err(SpotError {
                field: SpotField::Spacing,
                message: format!(
                    "spacing {} is too small for a surface anchored at {anchor} (the grid index would overflow)",
                    p.spacing
                ),
            });
        }
        if nx * ny > MAX_SPOTS as f64 {
            return Err(SpotError::sigma(format!(
                "sigma {} with spacing {} gives {:.0} spots over a {:.6} x {:.6} surface (limit {MAX_SPOTS}); use a larger sigma",
                p.sigma, p.spacing, nx * ny, extent.x, extent.y
            )));
        }
        let (nx, ny) = (nx as usize, ny as usize);
        let first_cell = (lo.x as i64, lo.y as i64);
        let mut centres = Vec::with_capacity(nx * ny);
        let base = splitmix64(p.seed ^ 0xD1B5_4A32_D192_ED03);
        for cy in 0..ny {
            let gy = first_cell.1 + cy as i64;
            for cx in 0..nx {
                let gx = first_cell.0 + cx as i64;
                let h = splitmix64(base ^ splitmix64(splitmix64(gx as u64) ^ gy as u64));
                let jx = (unit(h) - 0.5) * p.jitter;
                let jy = (unit(splitmix64(h)) - 0.5) * p.jitter;
                // world position, then surface coordinates (f64: exact to ~1e-9 m at 1e7 m)
                let world = DVec2::new(gx as f64 + 0.5 + jx, gy as f64 + 0.5 + jy) * p.spacing;
                centres.push(world - anchor);
            }
        }
        Ok(SpotArray {
            params,
            extent,
            cells: (nx, ny),
            first_cell,
            origin: lo * p.spacing - anchor,
            centres,
            footprint,
            domain_lo: lo_world,
            anchor,
        })
    }

    /// Calls `f(offset, k)` with `p - c` and the index `k` (into [`SpotArray::centres`])
    /// of every spot centre c within the truncation radius.
    #[inline]
    pub fn for_each_near(&self, p: DVec2, mut f: impl FnMut(DVec2, usize)) {
        let prm = &self.params;
        let r = prm.truncate * prm.sigma;
        // cell c's centre lies within (c + 0.5 ± jitter/2) spacings of the origin: the
        // cells whose centre can come within r of p (of p's footprint), with a
        // millionth of a cell to spare for rounding (the same spots as a wider scan, in
        // the same order)
        let half = 0.5 * prm.jitter;
        let rel = (p - self.origin) / prm.spacing;
        let foot = 0.5 * self.footprint;
        let reach = (r + foot) / prm.spacing;
        let lo = floor2(rel - DVec2::splat(reach + 0.5 + half + 1e-6));
        let hi = floor2(rel + DVec2::splat(reach - 0.5 + half + 1e-6));
        let (nx, ny) = (self.cells.0 as i64, self.cells.1 as i64);
        let x0 = (lo.x as i64).clamp(0, nx - 1);
        let x1 = (hi.x as i64).clamp(0, nx - 1);
        let y0 = (lo.y as i64).clamp(0, ny - 1);
        let y1 = (hi.y as i64).clamp(0, ny - 1);
        if lo.x as i64 > nx - 1 || hi.x < 0.0 || lo.y as i64 > ny - 1 || hi.y < 0.0 {
            return;
        }
        let r2 = r * r;
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let k = (cy * nx + cx) as usize;
                let d = p - self.centres[k];
                if reach2(d, foot) <= r2 {
                    f(d, k);
                }
            }
        }
    }

    /// Height h = A * G(p) at surface point `p`, world units.
    pub fn height(&self, p: DVec2) -> f64 {
        if self.footprint > 0.0 {
            let a = self.axis_filter();
            let mut g = 0.0;
            self.for_each_near(p, |d, _| g += a.at(d.x).0 * a.at(d.y).0);
            return self.params.amplitude() * g;
        }
        let inv = 1.0 / (2.0 * self.params.sigma * self.params.sigma);
        let mut g = 0.0;
        self.for_each_near(p, |d, _| g += (-d.length_squared() * inv).exp());
        self.params.amplitude() * g
    }

    /// Analytic gradient of the height, (dh/dx, dh/dy) in surface coordinates
    /// (y down the image), dimensionless.
    pub fn gradient(&self, p: DVec2) -> DVec2 {
        if self.footprint > 0.0 {
            return self.gradient_and_blend(p, |_| 0.0).0;
        }
        let s2 = self.params.sigma * self.params.sigma;
        let inv = 1.0 / (2.0 * s2);
        let mut grad = DVec2::ZERO;
        self.for_each_near(p, |d, _| grad -= d / s2 * (-d.length_squared() * inv).exp());
        grad * self.params.amplitude()
    }

    /// [`SpotArray::gradient`] and [`SpotArray::blend`] at `p` in one pass over the spots
    /// near it (each spot's Gaussian evaluated once; the same bits as the two apart).
    #[inline]
    pub fn gradient_and_blend(&self, p: DVec2, value: impl Fn(usize) -> f32) -> (DVec2, f32) {
        if self.footprint > 0.0 {
            let (g, v, _) = self.filtered_sums(p, value, false);
            return (g, v);
        }
        let s2 = self.params.sigma * self.params.sigma;
        let inv = 1.0 / (2.0 * s2);
        let mut grad = DVec2::ZERO;
        let (mut num, mut den) = (0.0f64, 0.0f64);
        self.for_each_near(p, |d, k| {
            let g = (-d.length_squared() * inv).exp();
            grad -= d / s2 * g;
            num += g * f64::from(value(k));
            den += g;
        });
        (
            grad * self.params.amplitude(),
            if den > 0.0 { (num / den) as f32 } else { 0.0 },
        )
    }

    /// [`SpotArray::gradient_and_blend`] with the perturbation's spread over the
    /// footprint ([`perturbation_spread`] of the spots' summed variances,
    /// [`spot_variance`]): what a sample needs to light its filtered normal (Toksvig).
    /// At a point the spread is 0.
    #[inline]
    pub fn gradient_blend_spread(&self, p: DVec2, value: impl Fn(usize) -> f32) -> (DVec2, f32, f32) {
        if self.footprint == 0.0 {
            let (g, v) = self.gradient_and_blend(p, value);
            return (g, v, 0.0);
        }
        self.filtered_sums(p, value, true)
    }

    /// The footprint's sums at `p`, spot by spot: `(gradient, value, spread)`, the
    /// spread only when `spread` asks (else 0, and no second moments computed).
    #[inline(always)]
    fn filtered_sums(&self, p: DVec2, value: impl Fn(usize) -> f32, spread: bool) -> (DVec2, f32, f32) {
        let a = self.axis_filter();
        let mut grad = DVec2::ZERO;
        let (mut num, mut den, mut var) = (0.0f64, 0.0f64, 0.0f64);
        self.for_each_near(p, |d, k| {
            let (mx, my) = (a.factors(d.x, spread), a.factors(d.y, spread));
            grad += DVec2::new(mx.1 * my.0, mx.0 * my.1);
            let g = mx.0 * my.0;
            num += g * f64::from(value(k));
            den += g;
            if spread {
                var += spot_variance(mx, my);
            }
        });
        resolved((grad, num, den, var), self.params.amplitude())
    }

    /// [`SpotArray::gradient_and_blend`]'s sums at every node of the separable grid
    /// `xs x ys` (world coordinates, each ascending; node `(i, j)` at `j * xs.len() + i`),
    /// splatted spot by spot: a spot's Gaussian is `exp(-dx²/2σ²) exp(-dy²/2σ²)`, one
    /// exponential per node column and row it reaches instead of one per node and spot.
    /// The spots reaching a node (within the truncation radius) and the order they are
    /// summed in (the array's row-major order, which every array holding them keeps) are
    /// the node's own, so two arrays give the same bits at the same node; not the same
    /// bits as [`SpotArray::gradient_and_blend`] (the exponential is factored).
    /// Through a footprint (`seen_through`), each spot's factors are its filtered
    /// `(E, D)` (`AxisFilter`), and, with `spread`, each node gets the perturbation's
    /// spread over it ([`SpotArray::gradient_blend_spread`]; 0 at a point, or not asked):
    /// `(gradient, value, spread)`.
    pub fn gradient_and_blend_on_grid(
        &self,
        xs: &[f64],
        ys: &[f64],
        value: impl Fn(usize) -> f32,
        spread: bool,
    ) -> Vec<(DVec2, f32, f32)> {
        let prm = &self.params;
        let a = self.axis_filter();
        let spread = spread && self.footprint > 0.0;
        let r = prm.truncate * prm.sigma;
        let r2 = r * r;
        let foot = a.half();
        let mut sums = vec![(DVec2::ZERO, 0.0f64, 0.0f64, 0.0f64); xs.len() * ys.len()];
        let mut ex: Vec<(f64, (f64, f64, f64, f64))> = Vec::new();
        let factors = |t: f64| a.factors(t, spread);
        for (k, c) in self.centres.iter().enumerate() {
            let (i0, i1) = span(xs, c.x - r - foot, c.x + r + foot);
            let (j0, j1) = span(ys, c.y - r - foot, c.y + r + foot);
            if i0 >= i1 || j0 >= j1 {
                continue;
            }
            let v = f64::from(value(k));
            ex.clear();
            ex.extend(xs[i0..i1].iter().map(|&x| (x - c.x, factors(x - c.x))));
            for (j, &y) in ys.iter().enumerate().take(j1).skip(j0) {
                let dy = y - c.y;
                let fy = factors(dy);
                let (ey, gy) = (fy.0, fy.1);
                let row = &mut sums[j * xs.len() + i0..j * xs.len() + i1];
                for (acc, &(dx, fx)) in row.iter_mut().zip(&ex) {
                    if reach2(DVec2::new(dx, dy), foot) <= r2 {
                        let (e, gx) = (fx.0, fx.1);
                        acc.0 += DVec2::new(gx * ey, e * gy);
                        let g = e * ey;
                        acc.1 += g * v;
                        acc.2 += g;
                        if spread {
                            acc.3 += spot_variance(fx, fy);
                        }
                    }
                }
            }
        }
        let amplitude = prm.amplitude();
        sums.into_iter().map(|sum| resolved(sum, amplitude)).collect()
    }

    /// The per-axis filter of the array's spots through its footprint.
    #[inline(always)]
    fn axis_filter(&self) -> AxisFilter {
        AxisFilter::new(self.params.sigma, self.footprint)
    }

    /// The global grid cell `(gx, gy)` of spot `k`: the placement hash's key, the same
    /// for that spot in every array that holds it (a window's, a tile's, the whole DEM's).
    pub fn global_cell(&self, k: usize) -> (i64, i64) {
        let nx = self.cells.0;
        (self.first_cell.0 + (k % nx) as i64, self.first_cell.1 + (k / nx) as i64)
    }

    /// The spots' values blended at surface point `p`: sum_m f_m G_m(p) / sum_m G_m(p)
    /// over the spots within the truncation radius, `value(k)` giving spot k's f_m; 0
    /// where no spot reaches. Near one spot it is that spot's value, so that the
    /// perturbation F(p) grad G(p) there is f_m grad G_m(p): the spot shows one value.
    #[inline]
    pub fn blend(&self, p: DVec2, value: impl Fn(usize) -> f32) -> f32 {
        if self.footprint > 0.0 {
            return self.gradient_and_blend(p, value).1;
        }
        let inv = 1.0 / (2.0 * self.params.sigma * self.params.sigma);
        let (mut num, mut den) = (0.0f64, 0.0f64);
        self.for_each_near(p, |d, k| {
            let g = (-d.length_squared() * inv).exp();
            num += g * f64::from(value(k));
            den += g;
        });
        if den > 0.0 {
            (num / den) as f32
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_footprint_gives_the_box_average_of_the_gradient_at_points() {
        // truncation 8: the point gradients' cut edges (exp(-32)) are far below the
        // tolerance, which is what the footprint's closed form leaves out
        let params = SpotParams {
            truncate: 8.0,
            ..SpotParams::with_sigma(1.0)
        };
        let points = SpotArray::new(params, Vec2::new(30.0, 20.0)).unwrap();
        let value = |k: usize| (k as f32 * 0.37).sin();
        for footprint in [0.05, 0.3, 1.0, 2.5, 7.0] {
            let through = points.seen_through(footprint).unwrap();
            assert_eq!(through.footprint, footprint);
            assert!(through.centres.len() >= points.centres.len());
            let amplitude = params.amplitude();
            for i in 0..60 {
                let p = DVec2::new(5.0 + i as f64 * 0.331, 4.0 + (i * 7 % 12) as f64 * 0.97);
                // the midpoint rule over 96 x 96 points of the square
                let n = 96;
                let (mut mean, mut height) = (DVec2::ZERO, 0.0);
                for v in 0..n {
                    for u in 0..n {
                        let q = p + footprint * (DVec2::new(u as f64 + 0.5, v as f64 + 0.5) / n as f64 - 0.5);
                        mean += points.gradient(q);
                        height += points.height(q);
                    }
                }
                mean /= (n * n) as f64;
                height /= (n * n) as f64;
                let (g, _) = through.gradient_and_blend(p, value);
                // the midpoint rule errs by about (w/n)^2/24 of the second derivative
                let tol = 1e-6 + 2.0 * amplitude * (footprint / n as f64).powi(2);
                assert!(
                    (g - mean).length() < tol && (through.gradient(p) - g).length() == 0.0,
                    "footprint {footprint} at {p}: {g} against the points' mean {mean}"
                );
                assert!((through.height(p) - height).abs() < tol, "height through {footprint}");
            }
        }
        // spots far under the footprint average out: a pixel of 8 sigma sees almost flat
        let wide = points.seen_through(8.0).unwrap();
        let steepest = (0..200)
            .map(|i| wide.gradient(DVec2::new(5.0 + i as f64 * 0.1, 10.0)).length())
            .fold(0.0, f64::max);
        assert!(steepest < 0.1 * params.relief, "{steepest}");
        // at a point: the same array, the same bits
        let same = points.seen_through(0.0).unwrap();
        assert_eq!(same.centres, points.centres);
        for i in 0..50 {
            let p = DVec2::new(i as f64 * 0.57, 3.3);
            assert_eq!(same.gradient_and_blend(p, value), points.gradient_and_blend(p, value));
        }
        assert!(points.seen_through(f64::NAN).is_err() && points.seen_through(-1.0).is_err());
    }

    /// The second moments behind a footprint's spread: P and Q are the box means of the
    /// squared Gaussian and its squared derivative (midpoint rule), and one spot's
    /// variance over a square is the variance of its point gradients there.
    #[test]
    fn a_footprint_gives_the_variance_of_the_gradient_at_points() {
        let sigma = 1.3;
        for w in [0.05, 0.4, 1.3, 4.0, 11.0] {
            let a = AxisFilter::new(sigma, w);
            for d in [-6.0, -2.1, -0.5, 0.0, 0.3, 1.7, 4.4] {
                let (e, dd, p, q) = a.moments(d);
                let n = 4000;
                let (mut mp, mut mq) = (0.0, 0.0);
                for k in 0..n {
                    let t = d + w * ((k as f64 + 0.5) / n as f64 - 0.5);
                    let g = (-t * t / (2.0 * sigma * sigma)).exp();
                    mp += g * g;
                    mq += (t / (sigma * sigma) * g).powi(2);
                }
                let (mp, mq) = (mp / n as f64, mq / n as f64);
                assert!((p - mp).abs() < 1e-7 + 1e-6 * mp, "w {w}, d {d}: P {p} vs {mp}");
                assert!((q - mq).abs() < 1e-7 + 1e-6 * mq, "w {w}, d {d}: Q {q} vs {mq}");
                assert_eq!((e, dd), a.at(d), "E and D are at()'s");
            }
        }
        // one spot over a square: the variance of its point gradients
        let params = SpotParams {
            truncate: 9.0,
            ..SpotParams::with_sigma(sigma)
        };
        let amp = params.amplitude();
        for w in [0.1, 0.8, 2.6, 6.0] {
            let a = AxisFilter::new(sigma, w);
            for off in [
                DVec2::new(0.0, 0.0),
                DVec2::new(0.9, -0.2),
                DVec2::new(-2.5, 1.4),
                DVec2::new(3.5, 3.0),
            ] {
                let n = 160;
                let (mut m1, mut m2) = (DVec2::ZERO, 0.0);
                for v in 0..n {
                    for u in 0..n {
                        let q = off + w * (DVec2::new(u as f64 + 0.5, v as f64 + 0.5) / n as f64 - 0.5);
                        let g = params.one_spot_gradient(q);
                        m1 += g;
                        m2 += g.length_squared();
                    }
                }
                let m1 = m1 / (n * n) as f64;
                let want = m2 / (n * n) as f64 - m1.length_squared();
                let got = amp * amp * spot_variance(a.moments(off.x), a.moments(off.y));
                assert!(
                    (got - want).abs() < 1e-4 * amp * amp / (sigma * sigma) + 2e-3 * want,
                    "w {w}, offset {off}: {got} vs {want}"
                );
            }
        }
        // at a point there is none (to rounding)
        let a = AxisFilter::new(sigma, 0.0);
        assert!(spot_variance(a.moments(0.7), a.moments(-0.2)) < 1e-15);
    }

    #[test]
    fn a_footprint_splats_on_a_grid_as_it_gathers() {
        let a = SpotArray::in_world(
            SpotParams::with_sigma(2.0),
            DVec2::new(100.0, 50.0),
            DVec2::new(160.0, 90.0),
        )
        .unwrap()
        .seen_through(1.7)
        .unwrap();
        let value = |k: usize| (k as f32 * 0.37).sin();
        let xs: Vec<f64> = (0..80).map(|i| 100.0 + i as f64 * 0.77).collect();
        let ys: Vec<f64> = (0..50).map(|j| 50.0 + j as f64 * 0.81).collect();
        let grid = a.gradient_and_blend_on_grid(&xs, &ys, value, true);
        for (j, &y) in ys.iter().enumerate() {
            for (i, &x) in xs.iter().enumerate() {
                let (g, b, s) = a.gradient_blend_spread(DVec2::new(x, y), value);
                let (gg, gb, gs) = grid[j * xs.len() + i];
                assert!((g - gg).length() < 1e-12 && (b - gb).abs() < 1e-6, "({i}, {j})");
                assert!(
                    (s - gs).abs() <= 1e-6 * s + 1e-15 && s >= 0.0,
                    "spread at ({i}, {j}): {s} vs {gs}"
                );
                assert_eq!(a.gradient_and_blend(DVec2::new(x, y), value), (g, b));
            }
        }
    }

    #[test]
    fn one_pass_gives_the_gradient_and_blend_bits() {
        let a = SpotArray::new(SpotParams::with_sigma(2.0), Vec2::new(60.0, 40.0)).unwrap();
        let value = |k: usize| (k as f32 * 0.37).sin();
        for i in 0..400 {
            let p = DVec2::new(i as f64 * 0.151, (i * 7 % 40) as f64 + 0.3);
            let (g, b) = a.gradient_and_blend(p, value);
            assert_eq!((g, b.to_bits()), (a.gradient(p), a.blend(p, value).to_bits()));
        }
    }

    #[test]
    fn the_grid_splat_is_the_pointwise_sum_at_every_node() {
        let a = SpotArray::new(SpotParams::with_sigma(2.0), Vec2::new(60.0, 40.0)).unwrap();
        let value = |k: usize| (k as f32 * 0.37).sin();
        // uneven columns and rows, some off the array, one repeated
        let xs: Vec<f64> = (0..70)
            .map(|i| -3.0 + i as f64 * 0.93 + (i as f64 * 0.1).sin())
            .collect();
        let mut ys: Vec<f64> = (0..45).map(|j| -2.0 + j as f64 * 0.97).collect();
        ys.insert(10, ys[10]);
        let grid = a.gradient_and_blend_on_grid(&xs, &ys, value, true);
        assert_eq!(grid.len(), xs.len() * ys.len());
        let mut reached = 0;
        for (j, &y) in ys.iter().enumerate() {
            for (i, &x) in xs.iter().enumerate() {
                let (g, b) = a.gradient_and_blend(DVec2::new(x, y), value);
                let (gg, gb, gs) = grid[j * xs.len() + i];
                assert_eq!(gs, 0.0, "no spread at a point");
                assert!(
                    (g - gg).length() <= 1e-12 * (1.0 + g.length()),
                    "gradient at ({x}, {y})"
                );
                assert!((b - gb).abs() <= 1e-6, "blend at ({x}, {y}): {b} vs {gb}");
                reached += usize::from(g.length() > 1e-3);
            }
        }
        assert!(reached > xs.len() * ys.len() / 2, "the spots reach most nodes");
    }

    #[test]
    fn same_seed_same_spots_and_jitter_bounded() {
        let p = SpotParams::with_sigma(2.0);
        let a = SpotArray::new(p, Vec2::new(100.0, 60.0)).unwrap();
        let b = SpotArray::new(p, Vec2::new(100.0, 60.0)).unwrap();
        assert_eq!(a.centres, b.centres);
        let c = SpotArray::new(SpotParams { seed: 2, ..p }, Vec2::new(100.0, 60.0)).unwrap();
        assert_ne!(a.centres, c.centres);
        for (k, c) in a.centres.iter().enumerate() {
            let cell = DVec2::new((k % a.cells.0) as f64 + 0.5, (k / a.cells.0) as f64 + 0.5);
            let nominal = a.origin + cell * p.spacing;
            let off = (*c - nominal).abs();
            assert!(off.max_element() <= p.jitter * p.spacing / 2.0 + 1e-9);
        }
    }

    #[test]
    fn a_window_has_the_spots_the_whole_surface_has_there() {
        let p = SpotParams::with_sigma(3.0);
        let anchor = DVec2::new(5.123e5, -4.4e6); // a UTM corner, metres
        let whole = SpotArray::anchored(p, Vec2::new(900.0, 700.0), anchor).unwrap();
        let reach = p.truncate * p.sigma;
        for off in [DVec2::new(0.0, 0.0), DVec2::new(131.5, 47.25), DVec2::new(600.0, 512.0)] {
            let ext = Vec2::new(250.0, 180.0);
            let win = SpotArray::anchored(p, ext, anchor + off).unwrap();
            let near = |c: DVec2| {
                let q = c.clamp(DVec2::ZERO, ext.as_dvec2());
                (c - q).length() <= reach
            };
            // every spot that reaches the window, in both, at the same world position
            let mut a: Vec<DVec2> = whole.centres.iter().map(|c| *c - off).filter(|c| near(*c)).collect();
            let mut b: Vec<DVec2> = win.centres.iter().copied().filter(|c| near(*c)).collect();
            let key = |v: &DVec2| ((v.y * 1e3).round() as i64, (v.x * 1e3).round() as i64);
            a.sort_by_key(key);
            b.sort_by_key(key);
            assert_eq!(a.len(), b.len(), "window at {off}");
            assert!(a.len() > 100);
            for (x, y) in a.iter().zip(&b) {
                assert!((*x - *y).length() < 1e-6, "{x} vs {y}");
            }
            // and the field itself, at points across the window
            for q in [DVec2::new(1.0, 1.0), DVec2::new(125.0, 90.0), DVec2::new(249.0, 179.0)] {
                let (gw, gh) = (win.gradient(q), whole.gradient(q + off));
                assert!((gw - gh).length() < 1e-9, "{gw} vs {gh}");
            }
        }
    }

    #[test]
    fn gradient_matches_finite_difference_of_height() {
        let p = SpotParams::with_sigma(1.5);
        let a = SpotArray::new(p, Vec2::new(20.0, 20.0)).unwrap();
        for &q in &[DVec2::new(3.3, 4.1), DVec2::new(10.0, 10.0), DVec2::new(17.2, 1.9)] {
            let h = 1e-5;
            let fd = DVec2::new(
                (a.height(q + DVec2::X * h) - a.height(q - DVec2::X * h)) / (2.0 * h),
                (a.height(q + DVec2::Y * h) - a.height(q - DVec2::Y * h)) / (2.0 * h),
            );
            assert!((fd - a.gradient(q)).length() < 1e-6, "{fd} vs {}", a.gradient(q));
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let e = Vec2::new(10.0, 10.0);
        assert!(SpotArray::new(SpotParams::with_sigma(0.0), e).is_err());
        assert!(SpotArray::new(
            SpotParams {
                jitter: 1.5,
                ..SpotParams::with_sigma(1.0)
            },
            e
        )
        .is_err());
        assert!(SpotArray::new(SpotParams::with_sigma(1e-6), Vec2::splat(1e3)).is_err());
    }
}
