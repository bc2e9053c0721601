//! Data fields F_k: values to show, sampled on a layer's texel grid, then mapped to the
//! modulation range (docs/design.md §4). Sources are rasters, fields derived from the DEM,
//! and synthetic test fields.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::grid::Grid;
use crate::raster::placement::{Placement, Side};
pub use crate::raster::placement::{Resample, WarpMethod};
use crate::raster::GeoRef;
use crate::surface::{Source, Surface};

/// A scalar field over a surface's UV domain.
#[derive(Clone, Debug)]
pub enum Field {
    /// Terrain elevation, metres (before exaggeration).
    Elevation,
    /// Terrain slope, degrees from horizontal.
    Slope,
    /// Terrain aspect: compass direction the slope faces, degrees clockwise from north.
    Aspect,
    /// cos(aspect): +1 facing north, -1 facing south, 0 on flats.
    Northness,
    /// sin(aspect): +1 facing east, -1 facing west, 0 on flats.
    Eastness,
    /// A raster, placed on the surface by georeference (reprojected when its CRS is not
    /// the DEM's) or, without one, stretched over the UV square.
    Raster {
        /// The cells (row 0 north), NaN for nodata; class values for categorical rasters.
        grid: Grid<f32>,
        /// Surface UV to raster UV.
        placement: Placement,
        /// Bilinear (continuous data) or nearest (classes).
        resample: Resample,
        /// What one unit of `grid` is in the file's units (1, or the power of ten that
        /// 64-bit values past single precision were read in: [`crate::raster::Raster::unit`]).
        unit: f64,
    },
    /// Linear gradient from -1 to +1 across the domain along `angle` (degrees, 0 = +u /
    /// east, 90 = up the image / north): the seed's Figure 2.23.
    Gradient {
        /// Direction of increase, degrees.
        angle: f64,
    },
    /// Distance from `center` (UV), in world units, divided by the distance to the
    /// farthest corner: 0 at the centre, 1 at that corner.
    Radial {
        /// Centre in UV.
        center: Vec2,
    },
    /// `low` where the gradient along `angle` is below `at` (-1..1), `high` elsewhere:
    /// a sharp boundary.
    Step {
        /// Direction across the step, degrees.
        angle: f64,
        /// Position of the step on the -1..1 gradient.
        at: f64,
        /// Value before the step.
        low: f64,
        /// Value after the step.
        high: f64,
    },
    /// The same value everywhere.
    Constant(f64),
}

impl Field {
    /// A raster in the DEM's CRS (or with no CRS): placed by georeference when both it
    /// and `surface` have one, else stretched over the UV square; bilinear.
    pub fn raster_by_georef(grid: Grid<f32>, georef: Option<GeoRef>, surface: &Surface) -> Field {
        let placement = match (&surface.source, georef) {
            (Source::HeightField(hf), Some(r)) if hf.georef.is_some() => Placement::affine(
                &Side {
                    georef: hf.georef.unwrap(),
                    size: (hf.width, hf.height),
                    to_native: 1.0,
                },
                &Side {
                    georef: r,
                    size: (grid.width, grid.height),
                    to_native: 1.0,
                },
            ),
            _ => Placement::Uv,
        };
        Field::Raster {
            grid,
            placement,
            resample: Resample::Bilinear,
            unit: 1.0,
        }
    }

    /// True for synthetic fields, whose values are already in modulation units.
    pub fn is_synthetic(&self) -> bool {
        matches!(
            self,
            Field::Gradient { .. } | Field::Radial { .. } | Field::Step { .. } | Field::Constant(_)
        )
    }

    /// True for fields derived from a DEM (they need a heightfield surface).
    pub fn needs_heightfield(&self) -> bool {
        matches!(
            self,
            Field::Elevation | Field::Slope | Field::Aspect | Field::Northness | Field::Eastness
        )
    }

    /// The field's value at `uv` on `surface` (NaN where it has none). On meshes the
    /// terrain variables are read from the geometry: elevation is world Y, slope the angle
    /// of the normal from +Y, aspect the compass direction its horizontal part points to.
    pub fn sample(&self, surface: &Surface, uv: Vec2) -> f32 {
        // Elevation and the unexaggerated unit normal at uv.
        let geometry = || -> Option<(f32, Vec3)> {
            match &surface.source {
                Source::HeightField(h) => {
                    let g = h.gradient_at_uv(uv)?;
                    Some((h.elevation_at_uv(uv), Vec3::new(-g.x, 1.0, -g.y).normalize()))
                }
                Source::Mesh(bake) => bake.at(uv).map(|(p, n)| (p.y, n)),
            }
        };
        match self {
            // a heightfield's elevation needs no gradient
            Field::Elevation => match &surface.source {
                Source::HeightField(h) => h.elevation_at_uv(uv),
                Source::Mesh(_) => geometry().map_or(f32::NAN, |g| g.0),
            },
            Field::Slope | Field::Aspect | Field::Northness | Field::Eastness => {
                geometry().map_or(f32::NAN, |(z, n)| self.terrain_value(z, n))
            }
            Field::Raster {
                grid,
                placement,
                resample,
                ..
            } => {
                let target = placement.raster_uv(uv);
                if !(0.0..=1.0).contains(&target.x) || !(0.0..=1.0).contains(&target.y) {
                    f32::NAN
                } else {
                    match resample {
                        Resample::Bilinear => grid.sample_valid(target),
                        Resample::Nearest => grid.sample_nearest(target),
                    }
                }
            }
            Field::Gradient { angle } => along(*angle, uv, surface.uv_extent) as f32,
            Field::Radial { center } => {
                let e = surface.uv_extent;
                let d = |p: Vec2| ((p - *center) * e).length();
                let far = [Vec2::ZERO, Vec2::X, Vec2::Y, Vec2::ONE]
                    .into_iter()
                    .map(d)
                    .fold(0.0f32, f32::max);
                if far > 0.0 {
                    d(uv) / far
                } else {
                    0.0
                }
            }
            Field::Step { angle, at, low, high } => {
                if along(*angle, uv, surface.uv_extent) < *at {
                    *low as f32
                } else {
                    *high as f32
                }
            }
            Field::Constant(v) => *v as f32,
        }
    }
}

impl Field {
    /// A terrain field's value (elevation, slope, aspect, northness, eastness) at a point
    /// of true elevation `z` (metres) and unexaggerated unit normal `n` (world axes: +y up,
    /// -z north); NaN for the other fields. Slope and aspect are degrees.
    #[inline]
    pub fn terrain_value(&self, z: f32, n: Vec3) -> f32 {
        // Compass direction the surface faces: east = n.x, north = -n.z.
        let aspect = || -> Option<f32> { (n.x != 0.0 || n.z != 0.0).then(|| n.x.atan2(-n.z)) };
        match self {
            Field::Elevation => z,
            Field::Slope => n.y.clamp(-1.0, 1.0).acos().to_degrees(),
            Field::Aspect => aspect().map_or(f32::NAN, |a| a.to_degrees().rem_euclid(360.0)),
            // cos and sin of the aspect, as the horizontal normal's components over
            // its length (no trigonometry: a call apiece per sample in tiles)
            Field::Northness | Field::Eastness => {
                let h = (n.x * n.x + n.z * n.z).sqrt();
                match self {
                    // flat ground faces nowhere; a NaN normal stays NaN
                    _ if h == 0.0 => 0.0,
                    Field::Northness => -n.z / h,
                    _ => n.x / h,
                }
            }
            _ => f32::NAN,
        }
    }
}

/// Position along direction `angle` (degrees; 0 = +u, 90 = up the image), scaled so the
/// domain spans exactly -1..1, measured in world units so the gradient is straight on
/// the surface.
fn along(angle: f64, uv: Vec2, extent: Vec2) -> f64 {
    let (s, c) = angle.to_radians().sin_cos();
    let e = extent.as_dvec2();
    let p = (uv.as_dvec2() - 0.5) * e;
    let half = 0.5 * (c.abs() * e.x + s.abs() * e.y);
    if half == 0.0 {
        0.0
    } else {
        (p.x * c - p.y * s) / half
    }
}

crate::named_enum! {
    /// How raw data values choose their `lo` and `hi` (`map.mode`).
    pub enum MapMode ("map mode") {
        /// F = the raw value (synthetic fields' default).
        Identity = "identity",
        /// lo, hi = the data's minimum and maximum.
        MinMax = "minmax",
        /// lo, hi = the data's `lo`-th and `hi`-th percentiles (default 2 and 98).
        Percentile = "percentile",
        /// lo, hi given in data units.
        Fixed = "fixed",
    }
}

crate::named_enum! {
    /// The modulation range the data is mapped onto (`map.range`).
    pub enum Range ("map range", default Unsigned) {
        /// lo -> 0 (flat), hi -> 1 (full bumps).
        Unsigned = "unsigned",
        /// lo -> -1 (full dimples), hi -> +1 (full bumps).
        Signed = "signed",
        /// value / max(|lo|, |hi|): zero stays flat, negatives dimple (e.g. bathymetry).
        Zero = "zero",
    }
}

/// A layer's data-to-modulation mapping.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mapping {
    /// How lo and hi are found (default: identity for synthetic fields, percentile else).
    pub mode: Option<MapMode>,
    /// Lower bound: data units (fixed) or percent (percentile).
    pub lo: Option<f64>,
    /// Upper bound: data units (fixed) or percent (percentile).
    pub hi: Option<f64>,
    /// Target range.
    pub range: Range,
    /// Clamp the result to the target range (default true).
    pub clamp: bool,
}

impl Default for Mapping {
    fn default() -> Self {
        Mapping {
            mode: None,
            lo: None,
            hi: None,
            range: Range::Unsigned,
            clamp: true,
        }
    }
}

/// What a mapping found in the data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapStats {
    /// Data value mapped to the bottom of the range.
    pub lo: f64,
    /// Data value mapped to the top of the range.
    pub hi: f64,
    /// Fraction of texels with a value.
    pub valid_fraction: f64,
}

/// The `q`-th percentile (0..100) of `values` (finite, non-empty), nearest rank.
pub fn percentile(values: &mut [f32], q: f64) -> f32 {
    let k = ((q / 100.0) * (values.len() - 1) as f64).round() as usize;
    let k = k.min(values.len() - 1);
    *values.select_nth_unstable_by(k, f32::total_cmp).1
}

/// One class of a categorical raster: the code its cells hold, the value it becomes and
/// what the legend calls it.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    /// The code cells hold.
    pub code: i64,
    /// The value it becomes (data units).
    pub value: f64,
    /// What the legend calls it.
    pub label: String,
}

impl Mapping {
    /// Why this mapping cannot map any data, if it cannot: `fixed` needs finite `lo` and
    /// `hi` (data units), `percentile` (the default for measured data) needs
    /// `0 <= lo < hi <= 100`; `synthetic` data (made-up fields, classes) defaults to
    /// `identity`, which reads neither.
    pub fn check(&self, synthetic: bool) -> Result<(), String> {
        for v in [self.lo, self.hi].into_iter().flatten() {
            if !v.is_finite() {
                return Err(format!("lo and hi must be finite numbers (got {v})"));
            }
        }
        match self.mode_for(synthetic) {
            MapMode::Fixed if self.lo.is_none() || self.hi.is_none() => {
                Err("map mode \"fixed\" needs both lo and hi (data units)".into())
            }
            MapMode::Percentile => {
                let (plo, phi) = (self.lo.unwrap_or(2.0), self.hi.unwrap_or(98.0));
                if !(0.0..=100.0).contains(&plo) || !(0.0..=100.0).contains(&phi) || plo >= phi {
                    return Err(format!(
                        "percentiles must satisfy 0 <= lo < hi <= 100 (got {plo}, {phi})"
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The mode in force: the given one, else identity for synthetic data and
    /// percentile for measured data.
    pub fn mode_for(&self, synthetic: bool) -> MapMode {
        self.mode.unwrap_or(if synthetic {
            MapMode::Identity
        } else {
            MapMode::Percentile
        })
    }

    /// The lo and hi this mapping uses for `raw` (NaN = no value).
    pub fn bounds(&self, raw: &[f32], synthetic: bool) -> Result<MapStats, String> {
        let mut valid: Vec<f32> = raw.iter().copied().filter(|v| v.is_finite()).collect();
        let valid_fraction = valid.len() as f64 / raw.len().max(1) as f64;
        let mode = self.mode.unwrap_or(if synthetic {
            MapMode::Identity
        } else {
            MapMode::Percentile
        });
        let (lo, hi) = match mode {
            MapMode::Identity => (-1.0, 1.0),
            MapMode::Fixed => match (self.lo, self.hi) {
                (Some(lo), Some(hi)) => (lo, hi),
                _ => return Err("map mode \"fixed\" needs both lo and hi (data units)".into()),
            },
            MapMode::MinMax | MapMode::Percentile if valid.is_empty() => (0.0, 0.0),
            MapMode::MinMax => {
                let lo = valid.iter().copied().fold(f32::INFINITY, f32::min) as f64;
                let hi = valid.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
                (lo, hi)
            }
            MapMode::Percentile => {
                let plo = self.lo.unwrap_or(2.0);
                let phi = self.hi.unwrap_or(98.0);
                if !(0.0..=100.0).contains(&plo) || !(0.0..=100.0).contains(&phi) || plo >= phi {
                    return Err(format!(
                        "percentiles must satisfy 0 <= lo < hi <= 100 (got {plo}, {phi})"
                    ));
                }
                (percentile(&mut valid, plo) as f64, percentile(&mut valid, phi) as f64)
            }
        };
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(format!("map bounds must be finite (got {lo}, {hi})"));
        }
        Ok(MapStats { lo, hi, valid_fraction })
    }

    /// Maps one raw value with bounds `s`; NaN (no data) maps to 0 (flat).
    #[inline]
    pub fn apply(&self, v: f32, s: &MapStats, synthetic: bool) -> f32 {
        if !v.is_finite() {
            return 0.0;
        }
        let mode = self.mode.unwrap_or(if synthetic {
            MapMode::Identity
        } else {
            MapMode::Percentile
        });
        if mode == MapMode::Identity {
            return v;
        }
        let v = v as f64;
        let out = match self.range {
            Range::Zero => {
                let m = s.lo.abs().max(s.hi.abs());
                if m > 0.0 {
                    v / m
                } else {
                    0.0
                }
            }
            r => {
                // data with no spread (a constant layer) has nothing to show: flat, for
                // either range (pipeline::layers warns about it)
                let t = if s.hi > s.lo {
                    (v - s.lo) / (s.hi - s.lo)
                } else if r == Range::Signed {
                    0.5
                } else {
                    0.0
                };
                let t = if self.clamp { t.clamp(0.0, 1.0) } else { t };
                if r == Range::Signed {
                    2.0 * t - 1.0
                } else {
                    t
                }
            }
        };
        let out = if self.clamp {
            match self.range {
                Range::Unsigned => out.clamp(0.0, 1.0),
                _ => out.clamp(-1.0, 1.0),
            }
        } else {
            out
        };
        out as f32
    }
}

/// Samples `field` at every texel centre of a `width x height` grid.
pub fn sample_grid(field: &Field, surface: &Surface, width: usize, height: usize) -> Grid<f32> {
    // a DEM-derived field other than elevation reads gradients at every texel
    let reads_gradients = field.needs_heightfield() && !matches!(field, Field::Elevation);
    if let (true, Source::HeightField(hf)) = (reads_gradients, &surface.source) {
        hf.prepare_gradients_for(width * height);
    }
    let uv_at = |i: usize, j: usize| Vec2::new((i as f32 + 0.5) / width as f32, (j as f32 + 0.5) / height as f32);
    let mut data = vec![0.0f32; width * height];
    data.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
        for (i, out) in row.iter_mut().enumerate() {
            *out = field.sample(surface, uv_at(i, j));
        }
    });
    let mut grid = Grid { width, height, data };
    if let Source::Mesh(bake) = &surface.source {
        // texels in no UV chart take their neighbours' data, so that a sample at a chart's
        // edge (a box projection's seam, a cube's edge) does not blend toward flat
        let mut known = vec![false; width * height];
        known.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
            for (i, k) in row.iter_mut().enumerate() {
                *k = bake.at(uv_at(i, j)).is_some();
            }
        });
        grid.fill_gutter(&mut known, GUTTER_TEXELS, |around| {
            let valid = around.iter().filter(|v| !v.is_nan());
            let (sum, count) = valid.fold((0.0f64, 0usize), |(s, c), &v| (s + f64::from(v), c + 1));
            (count > 0).then(|| (sum / count as f64) as f32)
        });
    }
    grid
}

/// Rings of texels past a mesh's UV charts that take their data from the chart: the
/// bilinear footprint needs one; two more keep a chart's edge from the flat default at
/// any sampling of the maps.
pub const GUTTER_TEXELS: usize = 3;

/// Maps a raw grid to modulation F texel by texel with `mapping` and bounds `stats`
/// (`modulation = "point"`, the seed's equation 2.4 as written).
pub fn modulation_grid(raw: &Grid<f32>, mapping: &Mapping, synthetic: bool, stats: &MapStats) -> Grid<f32> {
    let data = raw
        .data
        .par_iter()
        .map(|&v| mapping.apply(v, stats, synthetic))
        .collect();
    Grid {
        width: raw.width,
        height: raw.height,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_map_as_documented() {
        let s = MapStats {
            lo: -10.0,
            hi: 30.0,
            valid_fraction: 1.0,
        };
        let m = |range| Mapping {
            mode: Some(MapMode::Fixed),
            lo: Some(-10.0),
            hi: Some(30.0),
            range,
            clamp: true,
        };
        assert_eq!(m(Range::Unsigned).apply(-10.0, &s, false), 0.0);
        assert_eq!(m(Range::Unsigned).apply(30.0, &s, false), 1.0);
        assert_eq!(m(Range::Signed).apply(-10.0, &s, false), -1.0);
        assert_eq!(m(Range::Signed).apply(10.0, &s, false), 0.0);
        assert!((m(Range::Zero).apply(-10.0, &s, false) + 1.0 / 3.0).abs() < 1e-6);
        assert_eq!(m(Range::Zero).apply(0.0, &s, false), 0.0);
        assert_eq!(m(Range::Unsigned).apply(f32::NAN, &s, false), 0.0);
        assert_eq!(m(Range::Unsigned).apply(99.0, &s, false), 1.0);
    }

    #[test]
    fn percentiles_ignore_nan() {
        let mut raw: Vec<f32> = (0..=100).map(|v| v as f32).collect();
        raw.push(f32::NAN);
        let m = Mapping::default();
        let s = m.bounds(&raw, false).unwrap();
        assert_eq!((s.lo, s.hi), (2.0, 98.0));
        assert!(s.valid_fraction < 1.0);
    }

    #[test]
    fn gradient_spans_minus_one_to_one() {
        let e = Vec2::new(4.0, 2.0);
        assert!((along(0.0, Vec2::new(0.0, 0.5), e) + 1.0).abs() < 1e-9);
        assert!((along(0.0, Vec2::new(1.0, 0.5), e) - 1.0).abs() < 1e-9);
        assert!(
            (along(90.0, Vec2::new(0.5, 0.0), e) - 1.0).abs() < 1e-9,
            "90 degrees rises up the image"
        );
    }
}
