//! `--quality draft|balanced|exact`: the cheapest settings whose p99.9 shading-normal
//! error stays within the level's budget (2, 0.5, 0.05 degrees), picked per scene from
//! rules fitted to `drape bench --suite` (docs/design.md §15). The budget is split
//! between the two errors drape makes: the perturbation maps' (texels per sigma and
//! truncation, against the closed-form normal: the perturbation family) and the
//! sampling's (samples a pixel against the pixel's 16 x 16 average: the rendering
//! family), 40 % and 60 %. Settings the scene or the flags give are kept, and counted in
//! the expected error.

use crate::camera::{Camera, Projection};
pub use crate::model::Quality;
use crate::settings::{LayerSettings, Origin, Settings};

/// The perturbation family's analytic maps (a 48-sigma square, p99.9 normal error
/// against the closed form, degrees): (truncation in sigmas, texels per sigma, error).
/// docs/suite/results.csv, one full run on the 2-core machine.
const MAP_ERRORS: [(f64, f64, f64); 10] = [
    (4.0, 4.0, 1.772),
    (4.0, 6.0, 0.826),
    (4.0, 8.0, 0.472),
    (4.0, 12.0, 0.232),
    (4.0, 16.0, 0.175),
    (6.0, 4.0, 1.765),
    (6.0, 6.0, 0.815),
    (6.0, 8.0, 0.461),
    (6.0, 12.0, 0.207),
    (6.0, 16.0, 0.116),
];

/// The rendering family's fit: a pixel's p99.9 normal error at N x N samples is
/// `SAMPLING_DEG_1 (SIGMA_PX_1 / (N sigma_px))^SAMPLING_EXPONENT` for spots of relief
/// 2 sigma, `sigma_px` the smallest spot's sigma in pixels (the default terrain at 512
/// px: 13.4, 2.82, 1.09, 0.62 degrees at N = 1..4; its smallest spots 2.8 px).
const SAMPLING_DEG_1: f64 = 13.4;
const SIGMA_PX_1: f64 = 2.8;
const SAMPLING_EXPONENT: f64 = 2.2;

/// The prefiltered rule's fit, `PREFILTERED_DEG_1PX (relief / 2) / (N^PREFILTERED_N_EXPONENT
/// sigma_px^2)` degrees: a flat DEM seen straight down under one layer of spots of relief
/// 2 with its maps prefiltered to a sample's footprint, p99.9 against 16 x 16 samples
/// (`tests/quality.rs`, `prefiltered_sampling_fit`, ignored): 1.92, 0.98, 0.54, 0.11 deg at
/// one sample for spots of 2, 2.8, 4 and 8 px (sigma^-2.0), 0.98, 0.21, 0.090, 0.049 at N
/// = 1..4 for 2.8 px (N^-2.15); spots under a pixel stay under the fit (5.4 deg at 0.5
/// px, one sample, where it says 31: they fade to flat instead of aliasing; without the
/// prefilter 18 deg).
const PREFILTERED_DEG_1PX: f64 = 7.7;
const PREFILTERED_N_EXPONENT: f64 = 2.15;

/// The prefiltered rule's bound under a pixel: `PREFILTERED_SUB_PIXEL_DEG u /
/// N^(PREFILTERED_SUB_PIXEL_N_EXPONENT u)` degrees with `u = min(1, sigma_px /
/// PREFILTERED_SUB_PIXEL_PX)`, above every point measured at N = 1..6 (the most 5.6 deg
/// at 0.7 px and one sample, 3.5 at 0.35 px and 2 x 2; 2.6 / 1.5 at 0.15 px and N = 1 /
/// 4, 1.7 / 1.2 at 0.1, 0.6 at 0.06 and 0.03, where the 16 x 16 reference's own aliasing
/// is what is left): the spots fade to flat as they shrink, and more samples help less.
const PREFILTERED_SUB_PIXEL_DEG: f64 = 6.5;
const PREFILTERED_SUB_PIXEL_PX: f64 = 0.3;
const PREFILTERED_SUB_PIXEL_N_EXPONENT: f64 = 0.6;

/// The shape family's walking estimator: the worst |S - S_true| on the rotated cylinder
/// and saddle at 16 directions, forward and central walks (docs/suite/results.csv),
/// falling as directions^-2 (8: 0.098 / 0.023, 32: 0.0056 / 0.0014 measured).
const WALK_S_ERROR_16: [f64; 2] = [0.0230, 0.00565];

/// The worst shape-index error a level allows the walking estimator: draft 0.1, balanced
/// 0.025, exact 0.0025 (`fixed`: none, the 16 directions of old).
pub fn shape_budget(quality: Quality) -> f64 {
    match quality {
        Quality::Draft => 0.1,
        Quality::Balanced => 0.025,
        Quality::Exact => 0.0025,
        Quality::Fixed => f64::INFINITY,
    }
}

/// The expected worst |S| error of `directions` walking directions.
pub fn walking_error(directions: usize, walk: crate::shape::Walk) -> f64 {
    let e16 = WALK_S_ERROR_16[usize::from(walk == crate::shape::Walk::Central)];
    e16 * (16.0 / directions.max(1) as f64).powi(2)
}

/// The fewest walking directions (at least 4) whose expected worst |S| error is within
/// `quality`'s [`shape_budget`]: forward 8 / 16 / 49, central 4 / 8 / 25 (draft / balanced
/// / exact); `fixed`: 16.
pub fn walking_directions(quality: Quality, walk: crate::shape::Walk) -> usize {
    if quality == Quality::Fixed {
        return 16;
    }
    (4..=360)
        .find(|&d| walking_error(d, walk) <= shape_budget(quality))
        .unwrap_or(360)
}

/// What a quality level picked, and the error it expects.
#[derive(Clone, Debug, PartialEq)]
pub struct QualityPlan {
    /// The level.
    pub quality: Quality,
    /// Texels per sigma of every layer's maps.
    pub texels_per_sigma: f64,
    /// Truncation radius of layers that give none, sigmas.
    pub truncate: f64,
    /// Samples per pixel axis.
    pub supersample: u32,
    /// True: read the DEM at full resolution.
    pub full_resolution: bool,
    /// The maps' expected p99.9 error, degrees.
    pub map_deg: f64,
    /// The sampling's expected p99.9 error on the bumps, degrees.
    pub sampling_deg: f64,
    /// The sampling's expected p99.9 error at the mesh's own creases and contours,
    /// degrees ([`crate::pipeline::edge_aliasing`]; 0 for a DEM seen straight down).
    pub edge_deg: f64,
    /// The share of the surface's pixels crossed by creases and contours, when measured.
    pub edge_share: Option<f64>,
    /// The smallest spot's sigma in pixels the rule used.
    pub sigma_px: f64,
    /// Samples decided per pixel by a measured error where the renderer can (the plan
    /// kernel): the sampling's share of the budget and the most samples; `None` where
    /// the samples were given or nothing aliases.
    pub refine: Option<crate::image::Refine>,
    /// The footprint of one sample on the spot plane that the maps are prefiltered to,
    /// world units (the pixel over the samples a pixel axis); 0: not prefiltered (a view
    /// whose footprint varies over the image, or no layers).
    pub footprint: f64,
    /// A mesh of slivers' measured triangle tests a ray and the samples a pixel axis they
    /// allow within [`RAY_TEST_BUDGET`].
    pub ray_cap: Option<(f64, u32)>,
}

impl QualityPlan {
    /// The expected p99.9 normal error, degrees (the two errors added).
    pub fn expected_deg(&self) -> f64 {
        self.map_deg + self.sampling_deg + self.edge_deg
    }

    /// One line for `-v`.
    pub fn describe(&self) -> String {
        format!(
            "quality {:?} (p99.9 normal error budget {} deg): maps {} texels/sigma, truncation {} (expected {:.3} deg), {}x{} samples a pixel (smallest spots {:.1} px{}: expected {:.3} deg; {}{}){}, DEM {}; expected p99.9 {:.3} deg{}",
            self.quality,
            self.quality.budget_deg(),
            self.texels_per_sigma,
            self.truncate,
            self.map_deg,
            self.supersample,
            self.supersample,
            self.sigma_px,
            if self.footprint > 0.0 {
                format!(", prefiltered to a sample's {} footprint", crate::numbers::rounded(self.footprint, 4))
            } else {
                String::new()
            },
            self.sampling_deg,
            match self.edge_share {
                Some(share) => format!(
                    "creases and contours cross {:.2} % of the pixels: expected {:.3} deg",
                    100.0 * share,
                    self.edge_deg
                ),
                None => "no creases or contours measured".to_string(),
            },
            match self.ray_cap {
                Some((tests, cap)) => format!(
                    "; its slivers cost {tests:.0} triangle tests a ray (measured): at most {cap}x{cap} samples"
                ),
                None => String::new(),
            },
            match self.refine {
                Some(r) => format!(
                    "; the CPU's plan kernel measures each pixel's error instead and shades again those over {:.3} deg, up to {}x{} (the GPU takes the samples above)",
                    r.tolerance_deg, r.max_samples, r.max_samples
                ),
                None => String::new(),
            },
            if self.full_resolution { "at full resolution" } else { "at the level the view needs" },
            self.expected_deg(),
            if self.sigma_px < 1.0 && self.footprint == 0.0 {
                " (spots under a pixel: the most samples, as the rule's fit stops at a pixel)"
            } else if self.over_budget() {
                " (over budget: the maps', the samples' or the work limit is reached)"
            } else {
                ""
            }
        )
    }

    /// True when the expected error is over the level's budget (spots under a pixel,
    /// where the rule's fit stops, aside).
    pub fn over_budget(&self) -> bool {
        (self.sigma_px >= 1.0 || self.sigma_px.is_nan() || self.footprint > 0.0)
            && self.expected_deg() > self.quality.budget_deg()
    }

    /// What to tell a user when the picks cannot meet the budget: which error is over,
    /// and what would lower it.
    pub fn warning(&self) -> Option<String> {
        // the measured ray cost, not the error, bounded the samples: said whatever the
        // spots' size
        if let Some((tests, cap)) = self.ray_cap.filter(|&(_, cap)| self.supersample == cap && cap < 16) {
            return Some(format!(
                "the mesh's slivers cost {tests:.0} triangle tests a ray (measured on its BVH), so quality {} takes at most {cap}x{cap} samples a pixel to finish within {RAY_TEST_BUDGET:.0e} tests, and may not meet its {} deg budget (spots of {:.1} px alias); --supersample N takes more, at N x N times the render time",
                format!("{:?}", self.quality).to_lowercase(),
                self.quality.budget_deg(),
                self.sigma_px
            ));
        }
        if !self.over_budget() {
            return None;
        }
        let cause = if self.edge_deg >= self.sampling_deg.max(self.map_deg) {
            format!(
                "the mesh's creases and contours cross {:.1} % of the pixels and alias {:.2} deg there at {}x{} samples, the most allowed (the error is at those pixels alone; a larger image lowers their share)",
                100.0 * self.edge_share.unwrap_or(0.0),
                self.edge_deg,
                self.supersample,
                self.supersample
            )
        } else if self.sampling_deg >= self.map_deg {
            format!(
                "spots of {:.1} px alias {:.2} deg at {}x{} samples; --max-samples, larger spots or a larger image lower it",
                self.sigma_px, self.sampling_deg, self.supersample, self.supersample
            )
        } else {
            format!(
                "the maps at {} texels per sigma err {:.2} deg; a larger texels_per_sigma lowers it",
                self.texels_per_sigma, self.map_deg
            )
        };
        Some(format!(
            "quality {} expects a p99.9 normal error of {:.2} deg here, over its {} deg budget: {cause}",
            format!("{:?}", self.quality).to_lowercase(),
            self.expected_deg(),
            self.quality.budget_deg()
        ))
    }
}

impl QualityPlan {
    /// Writes the picks into `settings` where nothing was given: the texels per sigma,
    /// the samples a pixel, and each layer's truncation (the keys then name the planner
    /// as their origin).
    pub fn apply_to(&self, settings: &mut Settings) {
        let by = Origin::Planner(self.quality);
        if !settings.maps.texels_per_sigma.given {
            settings.maps.texels_per_sigma.value = self.texels_per_sigma;
            settings
                .origins
                .set(&crate::key!["perturbation", "texels_per_sigma"], by.clone());
        }
        if !settings.output.supersample.given {
            settings.output.supersample.value = self.supersample;
            settings.output.refine = self.refine;
            settings.origins.set(&crate::key!["output", "supersample"], by.clone());
        }
        settings.maps.footprint = self.footprint;
        if let crate::settings::Layers::Given(layers) = &mut settings.layers {
            for (i, l) in layers.iter_mut().enumerate().filter(|(_, l)| !l.truncate_given) {
                l.spots.truncate = self.truncate;
                settings.origins.set(&crate::key!["layers", i, "truncate"], by.clone());
            }
        }
    }
}

/// The expected map error at `texels` per sigma and truncation `truncate`: the table's
/// value where it has one, else the nearest row below scaled as texels^-2 (the table's
/// trend past 6 texels), the truncation's floor not assumed to vanish.
pub fn map_error_deg(texels: f64, truncate: f64) -> f64 {
    let trunc = if truncate >= 6.0 { 6.0 } else { 4.0 };
    let rows: Vec<&(f64, f64, f64)> = MAP_ERRORS.iter().filter(|r| r.0 == trunc).collect();
    let below = rows.iter().rev().find(|r| r.1 <= texels).unwrap_or(&rows[0]);
    let e = below.2 * (below.1 / texels).powi(2);
    // truncation 4 stops improving past 16 texels (0.15 deg is its floor); under 4 sigma
    // the spots' cut edges dominate (3.7 deg at truncation 3)
    let floor = if truncate >= 6.0 {
        0.0
    } else if truncate >= 4.0 {
        0.15
    } else {
        3.7
    };
    e.max(floor)
}

/// Expected sampling error at `n` x `n` samples for spots of `sigma_px` pixels and
/// relief `relief` sigmas.
pub fn sampling_error_deg(n: u32, sigma_px: f64, relief: f64) -> f64 {
    SAMPLING_DEG_1 * (relief / 2.0) * (SIGMA_PX_1 / (n as f64 * sigma_px)).powf(SAMPLING_EXPONENT)
}

/// Expected sampling error at `n` x `n` samples for spots of `sigma_px` pixels and
/// relief `relief` sigmas whose maps are prefiltered to a sample's footprint
/// ([`crate::spots::SpotParams::prefiltered`]): what is left is the normal's
/// nonlinearity in the gradient the samples average.
pub fn prefiltered_sampling_error_deg(n: u32, sigma_px: f64, relief: f64) -> f64 {
    let fit = PREFILTERED_DEG_1PX / ((n as f64).powf(PREFILTERED_N_EXPONENT) * sigma_px * sigma_px);
    // far under a pixel the spots fade: the error is bounded, and samples help less
    let under = (sigma_px / PREFILTERED_SUB_PIXEL_PX).min(1.0);
    let faded = PREFILTERED_SUB_PIXEL_DEG * under / (n as f64).powf(PREFILTERED_SUB_PIXEL_N_EXPONENT * under);
    (relief / 2.0) * fit.min(faded)
}

/// The larger side of an orthographic view's pixel, world units (`None` for a
/// perspective view): the square a plan view's maps are prefiltered to.
pub fn orthographic_pixel_side(camera: &Camera) -> Option<f64> {
    match camera.projection {
        Projection::Orthographic { height, pixel_aspect } => {
            Some(height as f64 / camera.height as f64 * (pixel_aspect as f64).max(1.0))
        }
        Projection::Perspective { .. } => None,
    }
}

/// The world size of one pixel where it is smallest on the surface (`bounds`): an
/// orthographic view's pixel, a perspective view's at the farthest corner.
pub fn pixel_world(camera: &Camera, bounds: (glam::Vec3, glam::Vec3)) -> f64 {
    match camera.projection {
        Projection::Orthographic { height, pixel_aspect } => {
            height as f64 / camera.height as f64 * (pixel_aspect as f64).min(1.0)
        }
        Projection::Perspective { fov_y } => {
            let far = camera.depth_extent(bounds).1.max(0.0);
            2.0 * far as f64 * (0.5 * fov_y as f64).to_radians().tan() / camera.height as f64
        }
    }
}

/// The share of a view's surface pixels, taken from the most squeezed up, at whose
/// squeeze the sampling rule sizes the spots ([`squeezed_pixels_per_metre`]): the median.
/// Fitted on the bunny, the sphere, Suzanne and the volcano seen at 35 degrees, each at
/// 1..6 samples against 16 x 16 (`tests/quality.rs`, ignored fit): the spot size their
/// errors behave as is 1.14 (Suzanne) to 1.9 (the volcano) times the median's, and 5 to
/// 13 times the 1 % quantile's: the p99.9 error comes from steep spots everywhere, not
/// from the few pixels at silhouettes (docs/design.md §15).
pub const SQUEEZED_SHARE: f64 = 0.5;

/// Pixels per metre of spot space along the direction a view squeezes spots most, at the
/// [`SQUEEZED_SHARE`] quantile of the visible surface's pixels: for each front-facing
/// triangle (`positions`, world; `spot`, its corners in the spot plane, metres) the
/// smaller singular value of the map from spot plane to image, weighted by the pixels
/// the triangle covers. It folds in foreshortening, perspective and UV stretch; `None`
/// when no triangle is in view.
pub fn squeezed_pixels_per_metre(
    triangles: impl Iterator<Item = ([glam::Vec3; 3], [glam::Vec2; 3])>,
    camera: &Camera,
) -> Option<f64> {
    let (w, h) = (camera.width as f32, camera.height as f32);
    let mut scales: Vec<(f64, f64)> = Vec::new();
    for (p, s) in triangles {
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        let centre = (p[0] + p[1] + p[2]) / 3.0;
        if n.dot(camera.to_eye(centre)) <= 0.0 {
            continue;
        }
        let (Some(a), Some(b), Some(c)) = (camera.to_pixel(p[0]), camera.to_pixel(p[1]), camera.to_pixel(p[2])) else {
            continue;
        };
        let mid = (a + b + c) / 3.0;
        if !(0.0..w).contains(&mid.x) || !(0.0..h).contains(&mid.y) {
            continue;
        }
        let screen = glam::DMat2::from_cols((b - a).as_dvec2(), (c - a).as_dvec2());
        let plane = glam::DMat2::from_cols((s[1] - s[0]).as_dvec2(), (s[2] - s[0]).as_dvec2());
        let pixels = 0.5 * screen.determinant().abs();
        if plane.determinant().abs() < 1e-300 || pixels.is_nan() || pixels <= 0.0 {
            continue;
        }
        // J = screen * plane^-1; its smaller singular value from J^T J's eigenvalues
        let j = screen * plane.inverse();
        let m = j.transpose() * j;
        let (tr, det) = (m.x_axis.x + m.y_axis.y, m.determinant());
        let small = (0.5 * tr - (0.25 * tr * tr - det).max(0.0).sqrt()).max(0.0).sqrt();
        if small.is_finite() {
            scales.push((small, pixels));
        }
    }
    if scales.is_empty() {
        return None;
    }
    scales.sort_by(|x, y| x.0.total_cmp(&y.0));
    let total: f64 = scales.iter().map(|s| s.1).sum();
    let mut run = 0.0;
    scales
        .iter()
        .find(|s| {
            run += s.1;
            run >= SQUEEZED_SHARE * total
        })
        .map(|s| s.0)
}

/// [`squeezed_pixels_per_metre`] over `mesh`'s triangles, their spot-plane corners its UVs
/// times `uv_extent` (metres per unit of u and v); with no triangle in view, one over the
/// pixel's world size.
pub fn mesh_pixels_per_metre(mesh: &crate::surface::Mesh, uv_extent: glam::Vec2, camera: &Camera) -> f64 {
    let triangles = mesh.triangles.iter().map(|t| {
        (
            t.map(|i| mesh.positions[i as usize]),
            t.map(|i| mesh.uvs[i as usize] * uv_extent),
        )
    });
    squeezed_pixels_per_metre(triangles, camera).unwrap_or_else(|| 1.0 / pixel_world(camera, mesh.bounds()))
}

/// How much a heightfield's steep ground shrinks spots in a view from above: the cosine
/// of the p99 slope (exaggerated) over up to a million evenly spread cells, 1 on flat
/// ground. A spot on a slope of angle a is cos(a) as wide, seen straight down.
pub fn steep_foreshortening(hf: &crate::surface::HeightField) -> f64 {
    let stride = ((hf.width * hf.height) as f64 / 1e6).sqrt().ceil().max(1.0) as usize;
    let e = hf.exaggeration as f64;
    let mut g2: Vec<f64> = (0..hf.height)
        .step_by(stride)
        .flat_map(|j| (0..hf.width).step_by(stride).map(move |i| (i, j)))
        .filter_map(|(i, j)| hf.gradient(i, j))
        .map(|g| e * e * (g.x as f64 * g.x as f64 + g.y as f64 * g.y as f64))
        .collect();
    if g2.is_empty() {
        return 1.0;
    }
    g2.sort_by(f64::total_cmp);
    let steep = g2[((g2.len() - 1) as f64 * 0.99).round() as usize];
    1.0 / (1.0 + steep).sqrt()
}

/// What the scene or the flags fix, which the plan keeps.
#[derive(Clone, Copy, Debug, Default)]
pub struct Fixed {
    /// Texels per sigma given.
    pub texels_per_sigma: Option<f64>,
    /// Supersampling given.
    pub supersample: Option<u32>,
    /// A DEM level given.
    pub dem_level: bool,
    /// The most samples a pixel axis the work limit allows (`--max-samples` over the
    /// image's pixels; 0: no limit): the plan picks no more.
    pub max_supersample: u32,
}

/// What a view makes of a scene's spots and work, measured before any map is built.
#[derive(Clone, Debug)]
pub struct ViewMeasure {
    /// Pixels per metre of spot space where the view squeezes spots most (a plan view:
    /// [`pixel_world`] and [`steep_foreshortening`]; any other view:
    /// [`squeezed_pixels_per_metre`]).
    pub pixels_per_metre: f64,
    /// The mesh's creases and contours in view, where measured.
    pub edges: Option<crate::pipeline::edge_aliasing::EdgeCensus>,
    /// The image's pixels.
    pub pixels: f64,
    /// The spot plane's area the layer maps cover, square metres.
    pub spot_area: f64,
    /// What one map texel costs in samples shaded: about 4 for the plan kernel (the
    /// default terrain at 1024 px: 6.4 M texels in 0.55 s, 17.8 M samples in 0.38 s),
    /// about 1 for the ray tracer (the bunny at 768 px, 4 x 4: 7.7 M texels in 0.43 s,
    /// 9.4 M samples in 0.68 s).
    pub texel_cost: f64,
    /// True where the CPU's plan kernel renders the view (a heightfield seen straight
    /// down), the one renderer that refines per pixel ([`crate::image::Refine`]).
    pub plan_kernel: bool,
    /// The side of a pixel on the spot plane, world units, where it is the same over the
    /// whole image (a heightfield seen straight down, a zoom of map tiles): the maps are
    /// then prefiltered to a sample's share of it ([`crate::spots::SpotParams::prefiltered`]);
    /// `None` elsewhere.
    pub footprint: Option<f64>,
    /// A mesh of slivers' measured cost of one sample: triangles tested a ray
    /// ([`crate::cpu::Tracer::tests_per_ray`]); `None` where not measured (an ordinary
    /// mesh, a heightfield).
    pub ray_tests: Option<f64>,
    /// The BVH the cost was measured on, kept for the render.
    pub tracer: Option<std::sync::Arc<crate::cpu::Tracer>>,
}

/// Triangle tests a render of a mesh of slivers may spend on its samples: about 10 s of
/// two cores at 5 ns a test. Where a ray costs thousands of tests (a fan of 300 000
/// slivers around one vertex: 1 035), the samples a pixel are capped to stay within it.
pub const RAY_TEST_BUDGET: f64 = 2e9;

impl ViewMeasure {
    /// The most samples a pixel axis the measured ray cost allows within
    /// [`RAY_TEST_BUDGET`] (16, the most any plan takes, where not measured).
    pub fn ray_sample_cap(&self) -> u32 {
        match self.ray_tests {
            Some(t) if t > 0.0 => ((RAY_TEST_BUDGET / (self.pixels * t)).sqrt().floor() as u32).clamp(1, 16),
            _ => 16,
        }
    }
}

/// The plan for `quality` over `layers` in `view`: the (texels per sigma, samples a
/// pixel) of least work, `texel_cost x texels + pixels x samples`, whose maps' and
/// sampling's expected errors add up within the budget; what `fixed` gives is kept. Where
/// no pair is within the budget, the most samples and maps within 40 % of it.
pub fn plan(quality: Quality, layers: &[LayerSettings], view: &ViewMeasure, fixed: Fixed) -> QualityPlan {
    let budget = quality.budget_deg();
    let truncate = if quality == Quality::Exact { 6.0 } else { 4.0 };
    let map_error = |t: f64| {
        layers
            .iter()
            .map(|l| map_error_deg(t, if l.truncate_given { l.spots.truncate } else { truncate }))
            .fold(0.0, f64::max)
    };
    let sigma_px = layers
        .iter()
        .map(|l| l.spots.sigma * view.pixels_per_metre)
        .fold(f64::INFINITY, f64::min);
    let relief = layers
        .iter()
        .map(|l| l.spots.relief * l.gain.abs() as f64)
        .fold(0.0, f64::max);
    let prefiltered = view.footprint.is_some_and(|f| f.is_finite() && f > 0.0) && !layers.is_empty();
    let sampling = |n: u32| {
        if layers.is_empty() {
            0.0
        } else if prefiltered {
            prefiltered_sampling_error_deg(n, sigma_px, relief)
        } else {
            sampling_error_deg(n, sigma_px, relief)
        }
    };
    let edge = |n: u32| view.edges.as_ref().map_or(0.0, |e| e.error_deg(n));
    let most = match fixed.max_supersample {
        0 => 16,
        n => n.min(16),
    }
    .min(view.ray_sample_cap());
    // the fit holds for spots of a pixel and more; smaller ones alias erratically (a
    // torus at 0.8 px: 4.1 deg at 6 x 6, 6.4 at 8 x 8, 2.1 at 10 x 10), so take the most
    // (prefiltered spots under a pixel fade to flat instead: the fit covers them)
    let sub_pixel = !layers.is_empty() && sigma_px < 1.0 && !prefiltered;
    let sample_choices: Vec<u32> = match fixed.supersample {
        Some(n) => vec![n],
        None if sub_pixel => vec![most],
        None => (1..=most).collect(),
    };
    let texel_choices: Vec<f64> = match fixed.texels_per_sigma {
        Some(t) => vec![t],
        None if layers.is_empty() => vec![4.0],
        None => (4..=64).map(f64::from).collect(),
    };
    // texels at one texel per sigma, summed over the layers' maps
    let texels_at_one: f64 = layers
        .iter()
        .map(|l| view.spot_area / (l.spots.sigma * l.spots.sigma))
        .sum();
    let work = |t: f64, n: u32| view.texel_cost * texels_at_one * t * t + view.pixels * f64::from(n * n);
    // (samples, the bumps' error, the edges' error) for each choice, each computed once
    let sampled: Vec<(u32, f64, f64)> = sample_choices.iter().map(|&n| (n, sampling(n), edge(n))).collect();
    let cheapest = texel_choices
        .iter()
        .flat_map(|&t| {
            let m = map_error(t);
            sampled
                .iter()
                .filter(move |(_, bumps, edges)| m + bumps + edges <= budget)
                .map(move |&(n, _, _)| (t, n))
        })
        .min_by(|a, b| work(a.0, a.1).total_cmp(&work(b.0, b.1)));
    let (texels_per_sigma, supersample) = cheapest.unwrap_or_else(|| {
        let t = texel_choices
            .iter()
            .copied()
            .find(|&t| map_error(t) <= 0.4 * budget)
            .unwrap_or_else(|| texel_choices.last().copied().unwrap_or(64.0));
        // the fewest samples within 10 % of the least error the samples can reach (the
        // most, where more help as the bare rule says; one, where prefiltered spots far
        // under a pixel have faded and more samples change little)
        let least = sampled.iter().map(|s| s.1 + s.2).fold(f64::INFINITY, f64::min);
        let n = sampled.iter().find(|s| s.1 + s.2 <= 1.1 * least).map_or(most, |s| s.0);
        (t, n)
    });
    let (_, sampling_deg, edge_deg) = sampled.iter().copied().find(|s| s.0 == supersample).unwrap_or((
        supersample,
        sampling(supersample),
        edge(supersample),
    ));
    QualityPlan {
        quality,
        texels_per_sigma,
        truncate,
        supersample,
        full_resolution: quality.full_resolution(fixed.dem_level),
        // no layers: no maps, and map_error's fold is 0
        map_deg: map_error(texels_per_sigma),
        sampling_deg,
        edge_deg,
        edge_share: view.edges.as_ref().map(|e| e.share()),
        sigma_px: if layers.is_empty() { f64::NAN } else { sigma_px },
        // the sampling's share: what the maps and the edges leave of the budget (a fifth
        // of it at least); where one sample a pixel is the plan, none (a DEM at its own
        // resolution would otherwise be refined for its relief between cells, which a
        // view of one sample a cell does not claim to average)
        refine: (view.plan_kernel && fixed.supersample.is_none() && !layers.is_empty() && supersample > 1).then(|| {
            crate::image::Refine {
                tolerance_deg: (budget - map_error(texels_per_sigma) - edge_deg).max(0.2 * budget) as f32,
                max_samples: most,
            }
        }),
        footprint: match view.footprint {
            Some(f) if prefiltered => f / f64::from(supersample.max(1)),
            _ => 0.0,
        },
        ray_cap: view.ray_tests.map(|t| (t, view.ray_sample_cap())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules_reproduce_the_suite_and_order_the_levels() {
        assert!((map_error_deg(6.0, 4.0) - 0.826).abs() < 1e-9);
        assert!((map_error_deg(16.0, 6.0) - 0.116).abs() < 1e-9);
        assert!(map_error_deg(32.0, 6.0) < 0.03 && map_error_deg(32.0, 4.0) >= 0.15);
        assert!((sampling_error_deg(1, 2.8, 2.0) - 13.4).abs() < 1e-9);
        assert!((sampling_error_deg(4, 2.8, 2.0) - 0.64).abs() < 0.05, "the fit at 4x4");
        let cam = crate::camera::Camera::look_at(
            glam::Vec3::new(0.0, 100.0, 0.0),
            glam::Vec3::ZERO,
            glam::Vec3::NEG_Z,
            Projection::Orthographic {
                height: 512.0,
                pixel_aspect: 1.0,
            },
            512,
            512,
        );
        let layer = LayerSettings {
            name: "slope".into(),
            source: crate::settings::DataSource::Field(crate::data::Field::Slope),
            spots: crate::spots::SpotParams::with_sigma(3.0),
            truncate_given: false,
            spacing_given: false,
            gain: 1.0,
            map: crate::data::Mapping::default(),
            modulation: crate::model::Modulation::Spot,
            units: "°".into(),
        };
        let bounds = (glam::Vec3::splat(-256.0), glam::Vec3::splat(256.0));
        let per_metre = 1.0 / pixel_world(&cam, bounds);
        // a flat square seen straight down: its spots are squeezed by nothing
        let square = [
            [
                glam::Vec3::new(-200.0, 0.0, -200.0),
                glam::Vec3::new(-200.0, 0.0, 200.0),
                glam::Vec3::new(200.0, 0.0, 200.0),
            ],
            [
                glam::Vec3::new(-200.0, 0.0, -200.0),
                glam::Vec3::new(200.0, 0.0, 200.0),
                glam::Vec3::new(200.0, 0.0, -200.0),
            ],
        ];
        let on_plane = |p: [glam::Vec3; 3]| (p, p.map(|q| glam::Vec2::new(q.x, q.z)));
        let squeezed = squeezed_pixels_per_metre(square.into_iter().map(on_plane), &cam).expect("in view");
        assert!(
            (squeezed - per_metre).abs() < 1e-6 * per_metre,
            "{squeezed} vs {per_metre}"
        );
        // tilted 60 degrees about x: squeezed to half along z
        let tilt = glam::Quat::from_rotation_x(60f32.to_radians());
        let tilted = square.map(|t| t.map(|q| tilt * q));
        let halved = squeezed_pixels_per_metre(
            tilted
                .into_iter()
                .zip(square)
                .map(|(t, f)| (t, f.map(|q| glam::Vec2::new(q.x, q.z)))),
            &cam,
        )
        .expect("in view");
        assert!((halved - 0.5 * per_metre).abs() < 1e-3 * per_metre, "{halved}");
        let view = ViewMeasure {
            pixels_per_metre: per_metre,
            edges: None,
            pixels: 512.0 * 512.0,
            spot_area: 512.0 * 512.0,
            texel_cost: 4.0,
            plan_kernel: true,
            footprint: None,
            ray_tests: None,
            tracer: None,
        };
        let plans: Vec<QualityPlan> = [Quality::Draft, Quality::Balanced, Quality::Exact]
            .iter()
            .map(|&q| plan(q, std::slice::from_ref(&layer), &view, Fixed::default()))
            .collect();
        for p in &plans[..2] {
            assert!(p.expected_deg() <= p.quality.budget_deg(), "{}", p.describe());
        }
        let work = |p: &QualityPlan| {
            let t = p.texels_per_sigma / layer.spots.sigma;
            view.texel_cost * view.spot_area * t * t + view.pixels * f64::from(p.supersample.pow(2))
        };
        assert!(plans.windows(2).all(|w| work(&w[0]) < work(&w[1])), "{plans:?}");
        // the joint search: no cheaper pair within the budget
        let balanced = &plans[1];
        for t in 4..=64 {
            for n in 1..=16u32 {
                let (m, e) = (
                    map_error_deg(f64::from(t), 4.0),
                    sampling_error_deg(n, balanced.sigma_px, 2.0),
                );
                let cost = view.texel_cost * view.spot_area * (f64::from(t) / layer.spots.sigma).powi(2)
                    + view.pixels * f64::from(n * n);
                assert!(
                    m + e > 0.5 || cost >= work(balanced),
                    "{t} texels, {n} samples beat {balanced:?}"
                );
            }
        }
        assert!(plans[2].full_resolution && !plans[1].full_resolution);
        // spots 3 px across need samples; without layers nothing aliases
        assert!(plans[1].supersample > 1);
        assert_eq!(plan(Quality::Exact, &[], &view, Fixed::default()).supersample, 1);
        // what the flags fix is kept
        let fixed = Fixed {
            supersample: Some(2),
            texels_per_sigma: Some(6.0),
            dem_level: true,
            max_supersample: 0,
        };
        let p = plan(Quality::Exact, std::slice::from_ref(&layer), &view, fixed);
        assert_eq!((p.supersample, p.texels_per_sigma, p.full_resolution), (2, 6.0, false));
        assert!(p.describe().contains("over budget"));
        // walking directions: today's 16 is balanced's pick for the forward walk
        use crate::shape::Walk;
        let picks: Vec<usize> = [Quality::Draft, Quality::Balanced, Quality::Exact, Quality::Fixed]
            .iter()
            .flat_map(|&q| {
                [
                    walking_directions(q, Walk::Forward),
                    walking_directions(q, Walk::Central),
                ]
            })
            .collect();
        assert_eq!(picks, [8, 4, 16, 8, 49, 25, 16, 16]);
        assert!(
            (walking_error(8, Walk::Forward) - 0.092).abs() < 0.01,
            "the suite measured 0.098"
        );
        // the prefiltered rule lies above what was measured under a pixel (flat DEM,
        // tests/quality.rs prefiltered_sampling_fit): (sigma px, N, deg)
        for (sigma, n, measured) in [
            (0.7, 1, 5.59),
            (0.5, 1, 5.40),
            (0.35, 2, 3.48),
            (0.2, 2, 2.89),
            (0.15, 2, 2.35),
            (0.15, 4, 1.49),
            (0.1, 2, 1.59),
            (0.1, 6, 1.02),
            (0.06, 3, 0.66),
            (2.8, 1, 0.98),
            (8.0, 1, 0.11),
        ] {
            let rule = prefiltered_sampling_error_deg(n, sigma, 2.0);
            assert!(
                rule >= measured,
                "{sigma} px at {n}x{n}: the rule's {rule:.3} under {measured}"
            );
        }
        // the work limit caps the samples picked
        let capped = Fixed {
            max_supersample: 1,
            ..Fixed::default()
        };
        let p = plan(Quality::Balanced, std::slice::from_ref(&layer), &view, capped);
        assert_eq!(p.supersample, 1);
        assert!(p.describe().contains("over budget"));
    }
}
