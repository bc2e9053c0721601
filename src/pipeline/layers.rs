//! The layers stage: each layer's Gaussian sampling array, data field and modulation,
//! and perturbation map (docs/design.md §4), composed into a [`LayerStack`].

use std::sync::Arc;

use glam::{DVec2, Vec2};
use rayon::prelude::*;

use super::raster_source::raster_field;
use crate::data::{modulation_grid, sample_grid, Class, Field, MapMode, MapStats, Mapping, Range, Resample};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::key;
use crate::model::{Modulation, SourceKind};
use crate::perturb::{perturbation_map, spot_maps, Derivative, LayerMaps, LayerStack};
use crate::scene::KeyPart;
use crate::settings::{DataSource, LayerSettings, Settings};
use crate::spot_values::{Average, SpotValues};
use crate::spots::{SpotArray, SpotParams};
use crate::surface::Surface;

/// The layers `drape render --dem FILE` uses without a scene: slope in large spots and
/// northness in small bumps/dimples, sigmas scaled to the surface's shorter side.
pub fn default_layers(extent: Vec2, modulation: Modulation) -> Vec<LayerSettings> {
    let short = extent.min_element() as f64;
    let layer = |name: &str, source: DataSource, sigma: f64, map| LayerSettings {
        name: name.into(),
        units: source.kind().units().to_string(),
        source,
        spots: SpotParams::with_sigma(sigma),
        truncate_given: false,
        spacing_given: false,
        gain: 1.0,
        map,
        modulation,
    };
    vec![
        layer(
            "slope",
            DataSource::Field(Field::Slope),
            short / 70.0,
            Mapping::default(),
        ),
        layer(
            "northness",
            DataSource::Field(Field::Northness),
            short / 185.0,
            Mapping {
                mode: Some(MapMode::Fixed),
                lo: Some(-1.0),
                hi: Some(1.0),
                range: Range::Signed,
                clamp: true,
            },
        ),
    ]
}

/// What building a field reports: `-v` notes, warnings, and a categorical raster's classes.
pub(super) struct FieldReport<'a> {
    /// Lines for `-v`.
    pub notes: &'a mut Vec<String>,
    /// Lines printed without `-v`.
    pub warnings: &'a mut Vec<String>,
}

/// The data field `source` (given at scene key `at`) reads on `surface`.
pub(super) fn build_field(
    settings: &Settings,
    at: &[KeyPart],
    source: &DataSource,
    surface: &Surface,
    report: &mut FieldReport,
) -> Result<Field> {
    match source {
        DataSource::Field(f) => Ok(f.clone()),
        DataSource::Raster(r) => raster_field(settings, at, r, surface, report.notes, report.warnings),
    }
}

/// The data field of the settings' layer `index` placed on `surface`, and the warnings
/// placing it gave: the values the renderer reads, for tools and tests that compare them
/// with another resampler's (`tests/reproject.rs` with gdalwarp's).
pub fn layer_field(settings: &Settings, surface: &Surface, index: usize) -> Result<(Field, Vec<String>)> {
    let l = settings
        .layer_list()
        .get(index)
        .ok_or_else(|| settings.error_at(&key!["layers"], format!("there is no layer {index}")))?;
    let (mut notes, mut warnings) = (Vec::new(), Vec::new());
    let mut report = FieldReport {
        notes: &mut notes,
        warnings: &mut warnings,
    };
    let field = build_field(settings, &key!["layers", index], &l.source, surface, &mut report)?;
    Ok((field, warnings))
}

/// A categorical raster's classes (empty for any other source).
pub fn classes_of(source: &DataSource) -> Vec<Class> {
    match source {
        DataSource::Raster(r) => r.classes.clone(),
        _ => Vec::new(),
    }
}

/// Texel grid size for a layer of `sigma` on a surface of `extent`.
pub fn layer_grid_size(extent: Vec2, sigma: f64, texels_per_sigma: f64, max_texels: usize) -> (usize, usize) {
    let side = |len: f32| ((len as f64 * texels_per_sigma / sigma).ceil() as usize).clamp(4, max_texels.max(4));
    (side(extent.x), side(extent.y))
}

/// What to say when `perturbation.max_texels` caps layer `l`'s maps (`size`, texels)
/// below the texels per sigma asked for: the limit, the density reached and the map
/// error expected there (`quality::map_error_deg`); `None` when nothing is capped.
fn capped_maps(settings: &Settings, surface: &Surface, l: &LayerSettings, size: (usize, usize)) -> Option<String> {
    let maps = &settings.maps;
    let asked = maps.texels_per_sigma.value;
    let longer = surface.uv_extent.max_element() as f64;
    let wanted = (longer * asked / l.spots.sigma).ceil();
    if wanted <= maps.max_texels as f64 {
        return None;
    }
    let reached = size.0.max(size.1) as f64 * l.spots.sigma / longer;
    let bound = crate::pipeline::quality::map_error_deg(reached, l.spots.truncate);
    Some(format!(
        "layer {:?}: its maps need {wanted} texels a side for {asked} texels per sigma, past perturbation.max_texels = {}: they reach {reached:.1} texels per sigma, {} (against {:.3} deg at {asked}){}",
        l.name,
        maps.max_texels,
        // the error fit holds to a degree or so; past a texel per sigma the spots are
        // not drawn at all
        if bound < 10.0 {
            format!("an expected p99.9 map error of {bound:.3} deg")
        } else if reached >= 1.0 {
            "an expected p99.9 map error over 10 deg".to_string()
        } else {
            "too few to resolve its spots at all, past the range of the error fit".to_string()
        },
        crate::pipeline::quality::map_error_deg(asked, l.spots.truncate),
        if settings.quality == crate::model::Quality::Exact && !settings.limits.best_effort {
            "; raise [perturbation] max_texels (up to 65536) or a layer's sigma, or pass --best-effort to render at that bound"
        } else {
            ""
        }
    ))
}

/// What a legend says about one layer: how its data became bumps.
#[derive(Clone, Debug)]
pub struct LayerKey {
    /// The layer's name.
    pub name: String,
    /// Where its data came from (which decides its units).
    pub source: SourceKind,
    /// Its spots' parameters (sigma, relief, truncation; world units).
    pub spots: SpotParams,
    /// Gain g multiplying the modulation F.
    pub gain: f32,
    /// The data-to-modulation mapping and the bounds it used (data units).
    pub mapping: crate::data::Mapping,
    /// The bounds the mapping found.
    pub stats: crate::data::MapStats,
    /// True for fields made up in UV (gradient, radial, step, constant) and categorical
    /// rasters: their values are modulation already unless a mapping says otherwise.
    pub synthetic: bool,
    /// A categorical raster's classes (empty for continuous data).
    pub classes: Vec<Class>,
    /// How its data modulates its spots.
    pub modulation: Modulation,
    /// Its data's units (empty: unknown).
    pub units: String,
    /// Its spots (world frame) and the value each shows: what `--spots` lists and tiles
    /// read.
    pub spot_values: Arc<SpotValues>,
}

impl LayerKey {
    /// The modulation F a data value `v` (data units) becomes.
    pub fn modulation(&self, v: f64) -> f32 {
        self.mapping.apply(v as f32, &self.stats, self.synthetic)
    }
}

/// Builds every layer's perturbation and modulation maps; `keys` gets what a legend
/// says about each.
pub fn build_layers(
    settings: &Settings,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
    keys: &mut Vec<LayerKey>,
) -> Result<LayerStack> {
    let maps = &settings.maps;
    let mut layers = Vec::new();
    for (i, l) in settings.layer_list().iter().enumerate() {
        let at = key!["layers", i];
        let spots = SpotArray::anchored(l.spots, surface.uv_extent, surface.spot_frame.anchor)
            .map_err(|e| settings.error_at(&key!["layers", i, e.field.key()], e.message))?;
        let (w, h) = layer_grid_size(
            surface.uv_extent,
            l.spots.sigma,
            maps.texels_per_sigma.value,
            maps.max_texels,
        );
        if let Some(message) = capped_maps(settings, surface, l, (w, h)) {
            if settings.quality == crate::model::Quality::Exact && !settings.limits.best_effort {
                return Err(settings.error_at(&key!["perturbation", "max_texels"], message));
            }
            warnings.push(message);
        }
        let mut report = FieldReport {
            notes: &mut *notes,
            warnings: &mut *warnings,
        };
        let field = build_field(settings, &at, &l.source, surface, &mut report)?;
        let synthetic = l.source.is_synthetic();
        // a spot-modulated layer reads its texels' data only to find where it has none: a
        // field defined wherever a hole-free heightfield is needs none of it sampled
        let whole = l.modulation == Modulation::Spot && defined_everywhere(&field, surface);
        let sample_raw = || sample_grid(&field, surface, w, h);
        let raw = (!whole).then(sample_raw);
        let anchor = surface.spot_frame.anchor;
        let average = match &field {
            _ if l.modulation == Modulation::Point => Average::Centre,
            // a stencil inside a quarter of a cell reads the bilinear data's centre value
            // 289 times over (and 14 M spots of a tiny sigma took minutes)
            _ if data_cell(&field, surface)
                .is_some_and(|c| 2.0 * crate::spot_values::STENCIL_REACH * l.spots.sigma <= c / 4.0) =>
            {
                Average::Centre
            }
            Field::Raster {
                resample: Resample::Nearest,
                ..
            } => Average::Mode,
            _ => Average::Mean,
        };
        let mut values = SpotValues::measure(&spots, anchor, average, |s| field_at(&field, surface, s));
        let bounds_of = |data: &[f32]| l.map.bounds(data, synthetic);
        let stats = match l.modulation {
            Modulation::Point => bounds_of(&raw.as_ref().expect("sampled for point modulation").data),
            // the bounds of what the spots show: the values of those centred on the surface
            Modulation::Spot => spot_bounds(&values, surface, raw.as_ref(), sample_raw, bounds_of),
        }
        .map_err(|m| settings.error_at(&key!["layers", i, "map"], m))?;
        let adaptive = !synthetic && !matches!(l.map.mode, Some(MapMode::Fixed | MapMode::Identity));
        if adaptive && stats.valid_fraction > 0.0 && stats.hi <= stats.lo {
            warnings.push(format!(
                "layer {:?}: its data is the same everywhere it shows ({}), so its spots are flat; to show that value against a range give map = {{ mode = \"fixed\", lo = ..., hi = ... }}",
                l.name,
                super::readability::short(stats.lo)
            ));
        }
        values.map(&l.map, &stats, synthetic);
        // analytic maps: the perturbation and the spots' blended values in one pass
        // the spots as a sample shows them, averaged over its footprint (the same spots,
        // and the few more whose Gaussians reach into a footprint at the edge)
        let shown = if maps.footprint > 0.0 {
            Some(
                spots
                    .seen_through(maps.footprint)
                    .map_err(|e| settings.error_at(&key!["layers", i, e.field.key()], e.message))?,
            )
        } else {
            None
        };
        let (perturbation, blend, spread) = if maps.derivative == Derivative::Analytic {
            match &shown {
                // the widened array reaches a few more spots: each its own value, by its cell
                Some(wide) => {
                    let wide_values = values.for_array(wide);
                    spot_maps(
                        wide,
                        w,
                        h,
                        (l.modulation == Modulation::Spot).then_some(wide_values.as_slice()),
                        maps.spread
                            && crate::shade::spread_shows(
                                &settings.material,
                                settings.vary.params.iter().any(Option::is_some),
                                &l.spots,
                                l.gain,
                                maps.footprint,
                            ),
                    )
                }
                None => spot_maps(
                    &spots,
                    w,
                    h,
                    (l.modulation == Modulation::Spot).then_some(values.modulation.as_slice()),
                    false,
                ),
            }
        } else {
            (
                perturbation_map(shown.as_ref().unwrap_or(&spots), w, h, maps.derivative),
                None,
                None,
            )
        };
        let modulation = match (l.modulation, blend, &raw) {
            (Modulation::Point, _, Some(raw)) => modulation_grid(raw, &l.map, synthetic, &stats),
            (Modulation::Spot, Some(blend), None) => blend,
            (Modulation::Spot, Some(blend), Some(raw)) => masked_by(blend, raw),
            (_, _, Some(raw)) => blended_grid(&spots, &values, raw, surface.uv_extent),
            (_, _, None) => blended_grid(&spots, &values, &sample_raw(), surface.uv_extent),
        };
        let units = units_in(&l.units, &field);
        let rounded = |v: f64| crate::numbers::rounded(v, 4);
        let length_unit = match surface.source {
            crate::surface::Source::HeightField(_) => "m",
            crate::surface::Source::Mesh(_) => "world units",
        };
        notes.push(format!(
            "layer {:?}: {:?}, sigma {} {length_unit} ({} spots, each showing {}), maps {w} x {h} texels ({:.1} per sigma{}), data {} .. {}{} -> modulation, {:.1}% of texels with data",
            l.name,
            l.source.kind(),
            rounded(l.spots.sigma),
            spots.centres.len(),
            match l.modulation {
                Modulation::Spot => "its data averaged over the spot",
                Modulation::Point => "the data texel by texel",
            },
            l.spots.sigma * w as f64 / surface.uv_extent.x as f64,
            if spread.is_some() {
                ", with the normals' spread for the highlights"
            } else {
                ""
            },
            rounded(stats.lo),
            rounded(stats.hi),
            if units.is_empty() { String::new() } else { format!(" {units}") },
            100.0 * stats.valid_fraction
        ));
        keys.push(LayerKey {
            name: l.name.clone(),
            source: l.source.kind(),
            spots: l.spots,
            gain: l.gain,
            mapping: l.map,
            stats,
            synthetic,
            classes: classes_of(&l.source),
            modulation: l.modulation,
            units,
            spot_values: Arc::new(values),
        });
        layers.push(LayerMaps {
            name: l.name.clone(),
            sigma: l.spots.sigma,
            gain: l.gain,
            perturbation,
            modulation,
            spread,
        });
    }
    LayerStack::new(layers).map_err(|e| Error::Internal(format!("layer stack: {e}")))
}

/// The smaller side of the data cells a DEM-derived field reads on a heightfield,
/// surface units; `None` for other fields and surfaces.
fn data_cell(field: &Field, surface: &Surface) -> Option<f64> {
    let crate::surface::Source::HeightField(h) = &surface.source else {
        return None;
    };
    (field.needs_heightfield() && h.width > 1 && h.height > 1).then(|| {
        let e = surface.uv_extent.as_dvec2();
        (e.x / (h.width - 1) as f64).min(e.y / (h.height - 1) as f64)
    })
}

/// The data of `field` at surface point `s` (world units from the surface's corner),
/// NaN off the surface.
fn field_at(field: &Field, surface: &Surface, s: DVec2) -> f32 {
    let uv = s / surface.uv_extent.as_dvec2();
    if (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y) {
        field.sample(surface, uv.as_vec2())
    } else {
        f32::NAN
    }
}

/// A spot-modulated layer's bounds: those of the values its spots centred on the
/// surface show (of the texels' data where no spot centre lies on it).
fn spot_bounds(
    values: &SpotValues,
    surface: &Surface,
    raw: Option<&Grid<f32>>,
    sample_raw: impl Fn() -> Grid<f32>,
    bounds_of: impl Fn(&[f32]) -> std::result::Result<MapStats, String>,
) -> std::result::Result<MapStats, String> {
    let lo = surface.spot_frame.anchor;
    let shown: Vec<f32> = values
        .shown(lo, lo + surface.uv_extent.as_dvec2())
        .map(|m| values.values[m])
        .collect();
    let mut stats = if shown.is_empty() {
        match raw {
            Some(raw) => bounds_of(&raw.data)?,
            None => bounds_of(&sample_raw().data)?,
        }
    } else {
        bounds_of(&shown)?
    };
    // the share of the surface with data, as the point modulation reports it (all of it
    // where the field is defined everywhere and no texel was sampled)
    stats.valid_fraction = raw.map_or(1.0, |raw| {
        raw.data.iter().filter(|v| v.is_finite()).count() as f64 / raw.data.len().max(1) as f64
    });
    Ok(stats)
}

/// True when `field` has a value at every point of `surface`: a terrain variable other
/// than aspect (undefined on flat ground) on a heightfield without holes.
fn defined_everywhere(field: &Field, surface: &Surface) -> bool {
    match &surface.source {
        crate::surface::Source::HeightField(hf) => {
            matches!(
                field,
                Field::Elevation | Field::Slope | Field::Northness | Field::Eastness
            ) && hf.valid_cells() == hf.width * hf.height
        }
        crate::surface::Source::Mesh(_) => false,
    }
}

/// `blend` with 0 (flat) where the texel of `raw` has no data, so that holes in the data
/// stay flat ([`blended_grid`]'s rule).
fn masked_by(mut blend: Grid<f32>, raw: &Grid<f32>) -> Grid<f32> {
    for (b, r) in blend.data.iter_mut().zip(&raw.data) {
        if !r.is_finite() {
            *b = 0.0;
        }
    }
    blend
}

/// The modulation grid of a spot-modulated layer: at each texel centre the spots'
/// modulations blended by their Gaussians ([`SpotArray::blend`]); 0 (flat) where the
/// texel itself has no data, so that holes in the data stay flat.
fn blended_grid(spots: &SpotArray, values: &SpotValues, raw: &Grid<f32>, extent: Vec2) -> Grid<f32> {
    let (w, h) = (raw.width, raw.height);
    let f = &values.modulation;
    let mut data = vec![0.0f32; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        let y = (j as f64 + 0.5) / h as f64 * extent.y as f64;
        for (i, out) in row.iter_mut().enumerate() {
            if raw.data[j * w + i].is_finite() {
                let x = (i as f64 + 0.5) / w as f64 * extent.x as f64;
                *out = spots.blend(DVec2::new(x, y), |k| f[k]);
            }
        }
    });
    Grid {
        width: w,
        height: h,
        data,
    }
}

/// A layer's units as its legend shows them: `units`, scaled where its raster's values
/// were read in a power-of-ten unit (`x 1e300 m`).
fn units_in(units: &str, field: &Field) -> String {
    match field {
        Field::Raster { unit, .. } if *unit != 1.0 => format!("x {unit:e} {units}").trim_end().to_string(),
        _ => units.to_string(),
    }
}
