//! The value each spot shows: a layer's data brought to the spot scale before equation
//! 2.4 (docs/design.md §4.3, `modulation = "spot"`, the default).
//!
//! A spot of standard deviation sigma is one sample of its layer's data: detail finer
//! than the spots' spacing can only alias into it (on stair-stepped SRTM heights a
//! texel-by-texel slope turns each spot into speckle). So each spot m gets one value
//! v_m, the Gaussian-weighted mean (std sigma) of the data on a [`STENCIL`]² stencil of
//! step sigma/4 about its centre, valid points only; a categorical raster's spot takes
//! the class of largest weight instead. Its modulation is f_m = map(v_m), and a point
//! between spots takes the spots' values blended by their Gaussians
//! ([`crate::spots::SpotArray::blend`]), so that near spot m the perturbation is
//! f_m grad G_m: one value per spot, which a reader (and `tests/decode.rs`) can decode.

use std::collections::HashMap;

use glam::DVec2;
use rayon::prelude::*;

use crate::data::{MapStats, Mapping};
use crate::spots::SpotArray;

/// Stencil points along each axis (odd: the centre is one), step sigma/4: out to
/// 2 sigma either side, 95 % of a Gaussian's weight along each axis. A step of sigma/2
/// aliased texel-scale stair steps into the mean; at sigma/4 a spot averages 289
/// samples, about 18 per sigma², half the layer grid's density at 6 texels per sigma.
pub const STENCIL: usize = 17;

/// Stencil step, sigmas.
pub const STENCIL_STEP: f64 = 0.25;

/// Distance of the stencil's outermost points from its centre, sigmas: how far past
/// its spots a layer's value reads data.
pub const STENCIL_REACH: f64 = STENCIL_STEP * (STENCIL / 2) as f64;

/// How a spot's stencil values make its one value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Average {
    /// The Gaussian-weighted mean (continuous data).
    Mean,
    /// The value of largest total weight (a categorical raster's classes).
    Mode,
    /// The value at the centre alone: what a `point`-modulated spot's peak shows.
    Centre,
}

/// The stencil's Gaussian weights, row-major (the same for every spot: computed once).
fn stencil_weights() -> &'static [f64; STENCIL * STENCIL] {
    static WEIGHTS: std::sync::OnceLock<[f64; STENCIL * STENCIL]> = std::sync::OnceLock::new();
    WEIGHTS.get_or_init(|| {
        let half = (STENCIL / 2) as i32;
        std::array::from_fn(|k| {
            let (i, j) = ((k % STENCIL) as i32 - half, (k / STENCIL) as i32 - half);
            let d = DVec2::new(i as f64, j as f64) * STENCIL_STEP;
            (-0.5 * d.length_squared()).exp()
        })
    })
}

/// The one value (data units; NaN where the stencil found no data) of a spot of
/// standard deviation `sigma` centred at `centre`, from `value_at` (data at a point in
/// the same coordinates as `centre`; NaN for none).
pub fn spot_value(centre: DVec2, sigma: f64, average: Average, value_at: impl Fn(DVec2) -> f32) -> f32 {
    if average == Average::Centre {
        return value_at(centre);
    }
    let half = (STENCIL / 2) as i32;
    let step = STENCIL_STEP * sigma;
    let (mut num, mut den) = (0.0f64, 0.0f64);
    let mut classes: Vec<(f32, f64)> = Vec::new();
    let weights = stencil_weights();
    for j in -half..=half {
        for i in -half..=half {
            let w = weights[(j + half) as usize * STENCIL + (i + half) as usize];
            let v = value_at(centre + DVec2::new(i as f64, j as f64) * step);
            if !v.is_finite() {
                continue;
            }
            match average {
                Average::Mean => {
                    num += w * f64::from(v);
                    den += w;
                }
                Average::Centre => {}
                Average::Mode => match classes.iter_mut().find(|(c, _)| *c == v) {
                    Some((_, t)) => *t += w,
                    None => classes.push((v, w)),
                },
            }
        }
    }
    match average {
        Average::Mean if den > 0.0 => (num / den) as f32,
        Average::Mean | Average::Centre => f32::NAN,
        // the heaviest class; ties go to the smaller value, so the result is one
        Average::Mode => classes
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.total_cmp(&a.0)))
            .map_or(f32::NAN, |(v, _)| v),
    }
}

/// One layer's spots and the value each shows, keyed by global grid cell, so that any
/// array over the same world (a window's, a tile's) finds its spots' values.
#[derive(Clone, Debug, Default)]
pub struct SpotValues {
    /// Spot index by global cell `(gx, gy)`.
    index: HashMap<(i64, i64), usize>,
    /// Spot centres, world units in the world frame (a DEM's: CRS metres, y south).
    pub centres: Vec<DVec2>,
    /// The value each spot shows, data units (NaN: no data under it).
    pub values: Vec<f32>,
    /// Its modulation f_m = map(v_m), before the layer's gain (0 where NaN).
    pub modulation: Vec<f32>,
}

impl SpotValues {
    /// Measures every spot of `spots` (surface coordinates, the surface anchored at
    /// `anchor` in the world frame) from `value_at` (data at a surface point, NaN for
    /// none). Values only: [`SpotValues::map`] gives the modulation.
    pub fn measure(
        spots: &SpotArray,
        anchor: DVec2,
        average: Average,
        value_at: impl Fn(DVec2) -> f32 + Sync,
    ) -> SpotValues {
        let sigma = spots.params.sigma;
        let values: Vec<f32> = spots
            .centres
            .par_iter()
            .map(|&c| spot_value(c, sigma, average, &value_at))
            .collect();
        let index = (0..spots.centres.len()).map(|k| (spots.global_cell(k), k)).collect();
        SpotValues {
            index,
            centres: spots.centres.iter().map(|c| *c + anchor).collect(),
            modulation: vec![0.0; values.len()],
            values,
        }
    }

    /// Indices of the spots centred inside the world rectangle `lo..hi` with a value:
    /// those an image of that rectangle shows (`--spots` lists them; a spot-modulated
    /// layer's mapping takes its bounds from their values).
    pub fn shown(&self, lo: DVec2, hi: DVec2) -> impl Iterator<Item = usize> + '_ {
        (0..self.centres.len()).filter(move |&m| {
            self.values[m].is_finite() && self.centres[m].cmpge(lo).all() && self.centres[m].cmple(hi).all()
        })
    }

    /// Sets each spot's modulation from its value through `mapping` with bounds `stats`.
    pub fn map(&mut self, mapping: &Mapping, stats: &MapStats, synthetic: bool) {
        self.modulation = self
            .values
            .iter()
            .map(|&v| mapping.apply(v, stats, synthetic))
            .collect();
    }

    /// The modulation of the spot in global cell `cell` (0 for a spot not measured).
    #[inline]
    pub fn modulation_at(&self, cell: (i64, i64)) -> f32 {
        self.index.get(&cell).map_or(0.0, |&k| self.modulation[k])
    }

    /// Index of the spot in global cell `cell`, if measured.
    pub fn spot(&self, cell: (i64, i64)) -> Option<usize> {
        self.index.get(&cell).copied()
    }

    /// For `array` (any array over the same world), each of its spots' modulation, in
    /// its order: what [`SpotArray::blend`] reads.
    pub fn for_array(&self, array: &SpotArray) -> Vec<f32> {
        (0..array.centres.len())
            .map(|k| self.modulation_at(array.global_cell(k)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spots::SpotParams;
    use glam::Vec2;

    #[test]
    fn a_constant_field_gives_its_value_and_a_ramp_its_centre_value() {
        let c = DVec2::new(10.0, 5.0);
        assert_eq!(spot_value(c, 2.0, Average::Mean, |_| 7.5), 7.5);
        let v = spot_value(c, 2.0, Average::Mean, |p| (3.0 * p.x - p.y) as f32);
        assert!((v - 25.0).abs() < 1e-4, "{v}");
        assert!(spot_value(c, 2.0, Average::Mean, |_| f32::NAN).is_nan());
    }

    #[test]
    fn noise_finer_than_the_spot_averages_out() {
        // +-1 in cells of sigma/7 at random (stair steps, as integer heights make): the
        // texel-by-texel product would speckle; the spot's mean is near 0 (its expected
        // spread over 289 weighted samples is about 0.1)
        let noise = |p: DVec2| {
            let (i, j) = ((p.x * 7.0).floor() as i64, (p.y * 7.0).floor() as i64);
            let h = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15u64 as i64) ^ j.wrapping_mul(0x632B_E59B_D9B4_E019))
                .wrapping_mul(0x2545_F491_4F6C_DD1D);
            if (h >> 40) & 1 == 0 {
                1.0
            } else {
                -1.0
            }
        };
        let spread: Vec<f32> = (0..40)
            .map(|k| spot_value(DVec2::new(k as f64 * 3.3, 0.7 * k as f64), 1.0, Average::Mean, noise))
            .collect();
        let rms = (spread.iter().map(|v| v * v).sum::<f32>() / spread.len() as f32).sqrt();
        assert!(rms < 0.25, "rms of spot means {rms}: {spread:?}");
    }

    #[test]
    fn holes_are_skipped_and_classes_take_the_heaviest() {
        let v = spot_value(
            DVec2::ZERO,
            1.0,
            Average::Mean,
            |p| if p.x < 0.0 { f32::NAN } else { 4.0 },
        );
        assert_eq!(v, 4.0);
        // class 3 covers the centre and most of the weight, class 9 a corner
        let c = spot_value(DVec2::ZERO, 1.0, Average::Mode, |p| if p.x > 1.2 { 9.0 } else { 3.0 });
        assert_eq!(c, 3.0);
    }

    #[test]
    fn a_window_finds_the_whole_surfaces_spot_values() {
        let p = SpotParams::with_sigma(3.0);
        let anchor = DVec2::new(1000.0, 2000.0);
        let whole = SpotArray::anchored(p, Vec2::new(300.0, 200.0), anchor).unwrap();
        let field = |w: DVec2| (w.x * 0.01 + (w.y * 0.1).sin()) as f32;
        let mut values = SpotValues::measure(&whole, anchor, Average::Mean, |s| field(s + anchor));
        let stats = MapStats {
            lo: 0.0,
            hi: 20.0,
            valid_fraction: 1.0,
        };
        values.map(&Mapping::default(), &stats, false);
        let win = SpotArray::in_world(p, anchor + DVec2::new(50.0, 60.0), anchor + DVec2::new(120.0, 90.0)).unwrap();
        let f = values.for_array(&win);
        for (k, c) in win.centres.iter().enumerate() {
            let m = values.spot(win.global_cell(k)).unwrap();
            assert!((values.centres[m] - *c).length() < 1e-9);
            assert_eq!(f[k], values.modulation[m]);
        }
    }
}
