//! The layers stage: each layer's Gaussian sampling array, data field and modulation,
//! and perturbation map (docs/design.md §4), composed into a [`LayerStack`].

use std::path::PathBuf;

use glam::Vec2;

use super::raster_source::{raster_field, Class, RasterRequest};
use crate::data::{modulation_grid, sample_grid, Field, MapMode, Mapping, Range};
use crate::error::{Error, Result};
use crate::key;
use crate::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use crate::scene::{KeyPart, LayerSpec, LoadedScene, SourceKind};
use crate::spots::{SpotArray, SpotParams};
use crate::surface::Surface;

/// The layers `drape render --dem FILE` uses without a scene: slope in large spots and
/// northness in small bumps/dimples, sigmas scaled to the surface's shorter side.
pub fn default_layers(extent: Vec2) -> Vec<LayerSpec> {
    let short = extent.min_element() as f64;
    let layer = |name: &str, source, sigma: f64, map| LayerSpec {
        name: Some(name.into()),
        source,
        path: None,
        crs: None,
        classes: None,
        resample: None,
        warp: None,
        angle: 0.0,
        center: None,
        at: 0.0,
        low: 0.0,
        high: None,
        value: None,
        sigma,
        spacing: None,
        jitter: None,
        relief: None,
        seed: None,
        gain: None,
        truncate: None,
        map,
    };
    vec![
        layer("slope", SourceKind::Slope, short / 70.0, Mapping::default()),
        layer(
            "northness",
            SourceKind::Northness,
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

/// What a raster source's spec says, from a layer or the colour.
pub(super) struct RasterSpec<'a> {
    /// The file (relative to the scene).
    pub path: Option<&'a PathBuf>,
    /// Its CRS as the scene gives it.
    pub crs: Option<&'a str>,
    /// Its class table.
    pub classes: Option<&'a std::collections::BTreeMap<String, crate::scene::ClassSpec>>,
    /// Its resampling.
    pub resample: Option<crate::data::Resample>,
    /// Its reprojection method.
    pub warp: Option<crate::data::WarpMethod>,
}

impl<'a> RasterSpec<'a> {
    /// A layer's raster spec.
    pub fn of_layer(s: &'a LayerSpec) -> Self {
        RasterSpec {
            path: s.path.as_ref(),
            crs: s.crs.as_deref(),
            classes: s.classes.as_ref(),
            resample: s.resample,
            warp: s.warp,
        }
    }
}

/// What building a field reports: `-v` notes, warnings, and a categorical raster's classes.
pub(super) struct FieldReport<'a> {
    /// Lines for `-v`.
    pub notes: &'a mut Vec<String>,
    /// Lines printed without `-v`.
    pub warnings: &'a mut Vec<String>,
    /// A categorical raster's classes (left empty otherwise).
    pub classes: Vec<Class>,
}

/// Builds the data field a layer (or the colour) reads on `surface`.
pub(super) fn build_field(
    scene: &LoadedScene,
    at: &[KeyPart],
    source: SourceKind,
    raster: &RasterSpec,
    spec: Option<&LayerSpec>,
    surface: &Surface,
    report: &mut FieldReport,
) -> Result<Field> {
    Ok(match source {
        SourceKind::Elevation => Field::Elevation,
        SourceKind::Slope => Field::Slope,
        SourceKind::Aspect => Field::Aspect,
        SourceKind::Northness => Field::Northness,
        SourceKind::Eastness => Field::Eastness,
        SourceKind::Raster => {
            let mut k = at.to_vec();
            k.push("path".into());
            let p = raster
                .path
                .ok_or_else(|| scene.error_at(&k, "source = \"raster\" needs a path"))?;
            let path = scene.resolve(p);
            let req = RasterRequest {
                at,
                path: &path,
                crs: raster.crs,
                classes: raster.classes,
                resample: raster.resample,
                warp: raster.warp,
            };
            raster_field(scene, &req, surface, report.notes, report.warnings, &mut report.classes)?
        }
        SourceKind::Gradient => Field::Gradient {
            angle: spec.map_or(0.0, |s| s.angle),
        },
        SourceKind::Radial => Field::Radial {
            center: spec.and_then(|s| s.center).map_or(Vec2::splat(0.5), Vec2::from),
        },
        SourceKind::Step => Field::Step {
            angle: spec.map_or(0.0, |s| s.angle),
            at: spec.map_or(0.0, |s| s.at),
            low: spec.map_or(0.0, |s| s.low),
            high: spec.and_then(|s| s.high).unwrap_or(1.0),
        },
        SourceKind::Constant => Field::Constant(spec.and_then(|s| s.value).unwrap_or(1.0)),
    })
}

/// The data field of the scene's layer `index` placed on `surface`, and the warnings
/// placing it gave: the values the renderer reads, for tools and tests that compare them
/// with another resampler's (`tests/reproject.rs` with gdalwarp's).
pub fn layer_field(scene: &LoadedScene, surface: &Surface, index: usize) -> Result<(Field, Vec<String>)> {
    let s = scene
        .spec
        .layers
        .get(index)
        .ok_or_else(|| scene.error_at(&key!["layers"], format!("there is no layer {index}")))?;
    let (mut notes, mut warnings) = (Vec::new(), Vec::new());
    let (field, _) = layer_data(scene, index, s, surface, &mut notes, &mut warnings)?;
    Ok((field, warnings))
}

/// The data field of layer `index` (spec `s`) on `surface`, and its classes when it is
/// categorical.
pub fn layer_data(
    scene: &LoadedScene,
    index: usize,
    s: &LayerSpec,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<(Field, Vec<Class>)> {
    let mut report = FieldReport {
        notes,
        warnings,
        classes: Vec::new(),
    };
    let field = build_field(
        scene,
        &key!["layers", index],
        s.source,
        &RasterSpec::of_layer(s),
        Some(s),
        surface,
        &mut report,
    )?;
    Ok((field, report.classes))
}

/// Most layers a scene may have.
pub const MAX_LAYERS: usize = 16;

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
    pub source: crate::scene::SourceKind,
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
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
    derivative: Derivative,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
    keys: &mut Vec<LayerKey>,
) -> Result<LayerStack> {
    let pert = &scene.spec.perturbation;
    if !(pert.texels().is_finite() && pert.texels() >= 1.0) {
        return Err(scene.error_at(&key!["perturbation", "texels_per_sigma"], "must be at least 1"));
    }
    if specs.len() > MAX_LAYERS {
        return Err(scene.error_at(
            &key!["layers"],
            format!(
                "{} layers is more than {MAX_LAYERS}: spots of that many sizes cannot be told apart (and each layer costs its maps' time)",
                specs.len()
            ),
        ));
    }
    check_distinct_sigmas(scene, specs)?;
    let mut layers = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let name = s.name.clone().unwrap_or_else(|| format!("layer{i}"));
        let spots = SpotArray::anchored(spot_params(s), surface.uv_extent, surface.spot_frame.anchor).map_err(|m| {
            let part = if m.starts_with("truncate") {
                "truncate"
            } else if m.starts_with("jitter") {
                "jitter"
            } else if m.starts_with("spacing") {
                "spacing"
            } else {
                "sigma"
            };
            scene.error_at(&key!["layers", i, part], m)
        })?;
        let (w, h) = layer_grid_size(surface.uv_extent, s.sigma, pert.texels(), pert.max_texels);
        let (field, classes) = layer_data(scene, i, s, surface, notes, warnings)?;
        let synthetic = field.is_synthetic() || !classes.is_empty();
        let raw = sample_grid(&field, surface, w, h);
        let (modulation, stats) =
            modulation_grid(&raw, &s.map, synthetic).map_err(|m| scene.error_at(&key!["layers", i, "map"], m))?;
        let perturbation = perturbation_map(&spots, w, h, derivative);
        notes.push(format!(
            "layer {name:?}: {:?}, sigma {} ({} spots), maps {w} x {h} texels ({:.1} per sigma), data {:.4} .. {:.4} -> modulation, {:.1}% of texels with data",
            s.source,
            s.sigma,
            spots.centres.len(),
            s.sigma * w as f64 / surface.uv_extent.x as f64,
            stats.lo,
            stats.hi,
            100.0 * stats.valid_fraction
        ));
        keys.push(LayerKey {
            name: name.clone(),
            source: s.source,
            spots: spot_params(s),
            gain: s.gain.unwrap_or(1.0),
            mapping: s.map,
            stats,
            synthetic,
            classes,
        });
        layers.push(LayerMaps {
            name,
            sigma: s.sigma,
            gain: s.gain.unwrap_or(1.0),
            perturbation,
            modulation,
        });
    }
    LayerStack::new(layers).map_err(|e| Error::Internal(format!("layer stack: {e}")))
}

/// A layer's spot parameters: the spec's, defaults where it is silent.
fn spot_params(s: &LayerSpec) -> SpotParams {
    let d = SpotParams::with_sigma(s.sigma);
    SpotParams {
        sigma: s.sigma,
        spacing: s.spacing.unwrap_or(d.spacing),
        jitter: s.jitter.unwrap_or(d.jitter),
        relief: s.relief.unwrap_or(d.relief),
        seed: s.seed.unwrap_or(d.seed),
        truncate: s.truncate.unwrap_or(d.truncate),
    }
}

/// Refuses two layers with one sigma: their spots could not be told apart.
fn check_distinct_sigmas(scene: &LoadedScene, specs: &[LayerSpec]) -> Result<()> {
    for (i, a) in specs.iter().enumerate() {
        for (j, b) in specs.iter().enumerate().take(i) {
            if a.sigma == b.sigma {
                return Err(scene.error_at(
                    &key!["layers", i, "sigma"],
                    format!(
                        "layers[{j}] already uses sigma {}: each layer needs its own sigma so its spots can be told apart",
                        a.sigma
                    ),
                ));
            }
        }
    }
    Ok(())
}
