//! The layers stage: each layer's Gaussian sampling array, data field and modulation,
//! and perturbation map (docs/design.md §4), composed into a [`LayerStack`].

use std::path::PathBuf;

use glam::Vec2;

use crate::data::{modulation_grid, sample_grid, Field, MapMode, Mapping, Range};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::key;
use crate::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use crate::raster::{read_raster, ReadOptions};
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

/// Builds the data field a layer (or the colour) reads.
pub(super) fn build_field(
    scene: &LoadedScene,
    at: &[KeyPart],
    source: SourceKind,
    path: Option<&PathBuf>,
    spec: Option<&LayerSpec>,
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
            let p = path.ok_or_else(|| scene.error_at(&k, "source = \"raster\" needs a path"))?;
            let r = read_raster(&scene.resolve(p), &ReadOptions::default())?;
            Field::Raster {
                grid: Grid {
                    width: r.width,
                    height: r.height,
                    data: r.values,
                },
                georef: r.georef,
            }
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
    /// True for fields made up in UV (gradient, radial, step, constant).
    pub synthetic: bool,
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
        let field = build_field(scene, &key!["layers", i], s.source, s.path.as_ref(), Some(s))?;
        let raw = sample_grid(&field, surface, w, h);
        let (modulation, stats) = modulation_grid(&raw, &s.map, field.is_synthetic())
            .map_err(|m| scene.error_at(&key!["layers", i, "map"], m))?;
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
            synthetic: field.is_synthetic(),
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
