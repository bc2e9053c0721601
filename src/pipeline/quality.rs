//! `--quality draft|balanced|exact`: the cheapest settings whose p99.9 shading-normal
//! error stays within the level's budget (2, 0.5, 0.05 degrees), picked per scene from
//! rules fitted to `drape bench --suite` (docs/design.md §15). The budget is split
//! between the two errors drape makes: the perturbation maps' (texels per sigma and
//! truncation, against the closed-form normal: the perturbation family) and the
//! sampling's (samples a pixel against the pixel's 16 x 16 average: the rendering
//! family), 40 % and 60 %. Settings the scene or the flags give are kept, and counted in
//! the expected error.

use crate::camera::{Camera, Projection};
use crate::scene::LayerSpec;
pub use crate::scene::Quality;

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
    /// The sampling's expected p99.9 error, degrees.
    pub sampling_deg: f64,
    /// The smallest spot's sigma in pixels the rule used.
    pub sigma_px: f64,
}

impl QualityPlan {
    /// The expected p99.9 normal error, degrees (the two errors added).
    pub fn expected_deg(&self) -> f64 {
        self.map_deg + self.sampling_deg
    }

    /// One line for `-v`.
    pub fn describe(&self) -> String {
        format!(
            "quality {:?} (p99.9 normal error budget {} deg): maps {} texels/sigma, truncation {} (expected {:.3} deg), {}x{} samples a pixel (smallest spots {:.1} px: expected {:.3} deg), DEM {}; expected p99.9 {:.3} deg{}",
            self.quality,
            self.quality.budget_deg(),
            self.texels_per_sigma,
            self.truncate,
            self.map_deg,
            self.supersample,
            self.supersample,
            self.sigma_px,
            self.sampling_deg,
            if self.full_resolution { "at full resolution" } else { "at the level the view needs" },
            self.expected_deg(),
            if self.expected_deg() > self.quality.budget_deg() {
                " (over budget: the maps' or the samples' limit is reached)"
            } else {
                ""
            }
        )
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

/// The world size of one pixel where it is smallest on the surface (`bounds`): an
/// orthographic view's pixel, a perspective view's at the farthest corner.
pub fn pixel_world(camera: &Camera, bounds: (glam::Vec3, glam::Vec3)) -> f64 {
    match camera.projection {
        Projection::Orthographic { height } => height as f64 / camera.height as f64,
        Projection::Perspective { fov_y } => {
            let far = camera.depth_extent(bounds).1.max(0.0);
            2.0 * far as f64 * (0.5 * fov_y as f64).to_radians().tan() / camera.height as f64
        }
    }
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
}

/// The plan for `quality` over `layers` seen by `camera` (`bounds`: the surface's box;
/// `shrink`: how much foreshortening shrinks the spots, 1 for none: a view not straight
/// down is taken as halving them, steep ground seen from above by
/// [`steep_foreshortening`]).
pub fn plan(
    quality: Quality,
    layers: &[LayerSpec],
    camera: &Camera,
    bounds: (glam::Vec3, glam::Vec3),
    shrink: f64,
    fixed: Fixed,
) -> QualityPlan {
    let budget = quality.budget_deg();
    let truncate = if quality == Quality::Exact { 6.0 } else { 4.0 };
    // the cheapest texels per sigma (whole, at least 4) whose maps stay within 40 %
    let texels_per_sigma = fixed.texels_per_sigma.unwrap_or_else(|| {
        (4..=64)
            .map(|t| t as f64)
            .find(|&t| map_error_deg(t, truncate) <= 0.4 * budget)
            .unwrap_or(64.0)
    });
    let map_deg = if layers.is_empty() {
        0.0
    } else {
        layers
            .iter()
            .map(|l| map_error_deg(texels_per_sigma, l.truncate.unwrap_or(truncate)))
            .fold(0.0, f64::max)
    };
    let px = pixel_world(camera, bounds) / shrink.clamp(1e-3, 1.0);
    let sigma_px = layers.iter().map(|l| l.sigma / px).fold(f64::INFINITY, f64::min);
    let relief = layers
        .iter()
        .map(|l| l.relief.unwrap_or(2.0) * l.gain.unwrap_or(1.0).abs() as f64)
        .fold(0.0, f64::max);
    let sampling = |n: u32| {
        if layers.is_empty() {
            0.0
        } else {
            sampling_error_deg(n, sigma_px, relief)
        }
    };
    let supersample = fixed.supersample.unwrap_or_else(|| {
        (1..=16)
            .find(|&n| sampling(n) <= budget - map_deg.min(0.4 * budget))
            .unwrap_or(16)
    });
    QualityPlan {
        quality,
        texels_per_sigma,
        truncate,
        supersample,
        full_resolution: quality.full_resolution(fixed.dem_level),
        map_deg,
        sampling_deg: sampling(supersample),
        sigma_px: if layers.is_empty() { f64::NAN } else { sigma_px },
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
            Projection::Orthographic { height: 512.0 },
            512,
            512,
        );
        let layer: LayerSpec = toml::from_str("source = \"slope\"\nsigma = 3.0").expect("a layer");
        let bounds = (glam::Vec3::splat(-256.0), glam::Vec3::splat(256.0));
        let plans: Vec<QualityPlan> = [Quality::Draft, Quality::Balanced, Quality::Exact]
            .iter()
            .map(|&q| plan(q, std::slice::from_ref(&layer), &cam, bounds, 1.0, Fixed::default()))
            .collect();
        for p in &plans[..2] {
            assert!(p.expected_deg() <= p.quality.budget_deg(), "{}", p.describe());
        }
        assert!(plans
            .windows(2)
            .all(|w| w[0].supersample <= w[1].supersample && w[0].texels_per_sigma <= w[1].texels_per_sigma));
        assert!(plans[2].full_resolution && !plans[1].full_resolution);
        // spots 3 px across need samples; without layers nothing aliases
        assert!(plans[1].supersample > 1);
        assert_eq!(
            plan(Quality::Exact, &[], &cam, bounds, 1.0, Fixed::default()).supersample,
            1
        );
        // what the flags fix is kept
        let fixed = Fixed {
            supersample: Some(2),
            texels_per_sigma: Some(6.0),
            dem_level: true,
        };
        let p = plan(Quality::Exact, std::slice::from_ref(&layer), &cam, bounds, 1.0, fixed);
        assert_eq!((p.supersample, p.texels_per_sigma, p.full_resolution), (2, 6.0, false));
        assert!(p.describe().contains("over budget"));
    }
}
