//! The layers stage: each layer's Gaussian sampling array, data field and modulation,
//! and perturbation map (docs/design.md §4), composed into a [`LayerStack`].

use glam::Vec2;

use super::raster_source::raster_field;
use crate::data::{modulation_grid, sample_grid, Class, Field, MapMode, Mapping, Range};
use crate::error::{Error, Result};
use crate::key;
use crate::model::SourceKind;
use crate::perturb::{perturbation_map, LayerMaps, LayerStack};
use crate::scene::KeyPart;
use crate::settings::{DataSource, LayerSettings, Settings};
use crate::spots::{SpotArray, SpotParams};
use crate::surface::Surface;

/// The layers `drape render --dem FILE` uses without a scene: slope in large spots and
/// northness in small bumps/dimples, sigmas scaled to the surface's shorter side.
pub fn default_layers(extent: Vec2) -> Vec<LayerSettings> {
    let short = extent.min_element() as f64;
    let layer = |name: &str, source, sigma: f64, map| LayerSettings {
        name: name.into(),
        source,
        spots: SpotParams::with_sigma(sigma),
        truncate_given: false,
        spacing_given: false,
        gain: 1.0,
        map,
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
        let mut report = FieldReport {
            notes: &mut *notes,
            warnings: &mut *warnings,
        };
        let field = build_field(settings, &at, &l.source, surface, &mut report)?;
        let synthetic = l.source.is_synthetic();
        let raw = sample_grid(&field, surface, w, h);
        let (modulation, stats) =
            modulation_grid(&raw, &l.map, synthetic).map_err(|m| settings.error_at(&key!["layers", i, "map"], m))?;
        let perturbation = perturbation_map(&spots, w, h, maps.derivative);
        notes.push(format!(
            "layer {:?}: {:?}, sigma {} ({} spots), maps {w} x {h} texels ({:.1} per sigma), data {:.4} .. {:.4} -> modulation, {:.1}% of texels with data",
            l.name,
            l.source.kind(),
            l.spots.sigma,
            spots.centres.len(),
            l.spots.sigma * w as f64 / surface.uv_extent.x as f64,
            stats.lo,
            stats.hi,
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
        });
        layers.push(LayerMaps {
            name: l.name.clone(),
            sigma: l.spots.sigma,
            gain: l.gain,
            perturbation,
            modulation,
        });
    }
    LayerStack::new(layers).map_err(|e| Error::Internal(format!("layer stack: {e}")))
}
