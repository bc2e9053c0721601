//! The layers and the data sources of layers, colours and material parameters, resolved
//! and checked: each spot parameter through [`SpotParams::check`] (which names the
//! parameter at fault), each mapping through [`Mapping::check`], class tables, CRSs, and
//! one sigma and one name per layer.

use std::collections::BTreeMap;
use std::path::PathBuf;

use glam::Vec2;

use super::resolve::Resolver;
use super::{DataRef, DataSource, LayerSettings, Layers, RasterSource};
use crate::data::{Class, Field, Mapping, Resample};
use crate::error::Result;
use crate::key;
use crate::model::SourceKind;
use crate::perturb::MAX_LAYERS;
use crate::raster::crs::Crs;
use crate::scene::{ClassSpec, ColorSpec, KeyPart, LayerSpec, SceneOrigin};
use crate::spots::{SpotField, SpotParams};

/// `at` and one more key.
pub(super) fn sub(at: &[KeyPart], part: &str) -> Vec<KeyPart> {
    let mut k = at.to_vec();
    k.push(part.into());
    k
}

impl Resolver<'_> {
    /// The layers: none with `--no-layers`; the default layers for a surface given by
    /// flags alone; else the scene's, each checked.
    pub(super) fn layers(&mut self) -> Result<Layers> {
        let (scene, flags) = (self.scene, self.flags);
        if flags.no_layers {
            return Ok(Layers::Given(Vec::new()));
        }
        let specs = &scene.spec.layers;
        if self.surface_by_flags_alone() {
            return Ok(Layers::Defaults {
                modulation: flags.modulation.unwrap_or_default(),
            });
        }
        if specs.len() > MAX_LAYERS {
            return Err(self.error(
                &key!["layers"],
                format!(
                    "{} layers is more than {MAX_LAYERS}, the most drape draws (CPU and GPU): spots of that many sizes cannot be told apart",
                    specs.len()
                ),
            ));
        }
        let mut layers: Vec<LayerSettings> = Vec::new();
        for (i, s) in specs.iter().enumerate() {
            let at = key!["layers", i];
            let layer = self.layer(&at, i, s)?;
            if let Some((j, other)) = layers
                .iter()
                .enumerate()
                .find(|(_, l)| l.spots.sigma == layer.spots.sigma)
            {
                return Err(self.error(
                    &sub(&at, "sigma"),
                    format!(
                        "layers[{j}] ({:?}) already uses sigma {}: each layer needs its own sigma so its spots can be told apart",
                        other.name, layer.spots.sigma
                    ),
                ));
            }
            if let Some(j) = layers.iter().position(|l| l.name == layer.name) {
                return Err(self.error(
                    &sub(&at, "name"),
                    format!(
                        "layers[{j}] is already named {:?}: give each layer its own name",
                        layer.name
                    ),
                ));
            }
            layers.push(layer);
        }
        Ok(Layers::Given(layers))
    }

    /// The layers `--layer` adds (their keys `layers[first + j]`, named by the flag in
    /// errors), checked as a scene's are; a sigma not given is a placeholder until the
    /// surface is loaded.
    pub(super) fn added_layers(&mut self, first: usize) -> Result<Vec<super::AddedLayer>> {
        use super::flags::LayerFlagSource;
        let flags = self.flags;
        let mut out = Vec::new();
        for (j, f) in flags.layers.iter().enumerate() {
            let at = key!["layers", first + j];
            for k in [
                "",
                "name",
                "source",
                "path",
                "sigma",
                "spacing",
                "relief",
                "truncate",
                "map",
                "modulation",
                "units",
            ] {
                let key = if k.is_empty() { at.to_vec() } else { sub(&at, k) };
                self.origins.set(&key, super::origin::Origin::Flag("--layer"));
            }
            let (source, path) = match &f.source {
                LayerFlagSource::Field(k) => (*k, None),
                LayerFlagSource::Raster(p) => (SourceKind::Raster, Some(p.clone())),
            };
            let spec = LayerSpec {
                name: Some(f.name.clone()),
                source,
                path,
                crs: f.crs.clone(),
                classes: None,
                resample: None,
                warp: None,
                angle: None,
                center: None,
                at: None,
                low: None,
                high: None,
                value: None,
                // a placeholder until the surface's size picks one (build)
                sigma: f.sigma.unwrap_or(1.0),
                spacing: None,
                jitter: None,
                relief: None,
                seed: None,
                gain: None,
                truncate: None,
                map: Default::default(),
                modulation: None,
                units: None,
            };
            let layer = self.layer(&at, first + j, &spec)?;
            out.push(super::AddedLayer {
                layer,
                auto_sigma: f.sigma.is_none(),
                text: f.text.clone(),
            });
        }
        Ok(out)
    }

    /// One layer's source, spots, gain, mapping and modulation.
    fn layer(&mut self, at: &[KeyPart], i: usize, s: &LayerSpec) -> Result<LayerSettings> {
        let source = self.source(at, s.source, &SourceFields::of_layer(s))?;
        let d = SpotParams::with_sigma(s.sigma);
        let spots = SpotParams {
            sigma: s.sigma,
            spacing: s.spacing.unwrap_or(d.spacing),
            jitter: s.jitter.unwrap_or(d.jitter),
            relief: s.relief.unwrap_or(d.relief),
            seed: s.seed.unwrap_or(d.seed),
            truncate: s.truncate.unwrap_or(d.truncate),
        };
        self.spots(at, &spots)?;
        let gain = s.gain.unwrap_or(1.0);
        self.number(&sub(at, "gain"), gain, -1e6..=1e6, "a finite gain")?;
        let map = self.mapping(at, s.map.mapping(), &source)?;
        let modulation = self
            .pick(
                &sub(at, "modulation"),
                self.flags.modulation,
                "--modulation",
                s.modulation,
            )
            .unwrap_or_default();
        let units = match &s.units {
            Some(u) if u.chars().count() > 32 || u.chars().any(char::is_control) => {
                return Err(self.error(
                    &sub(at, "units"),
                    format!("units must be at most 32 printable characters, got {u:?}"),
                ))
            }
            Some(u) => u.trim().to_string(),
            None => source.kind().units().to_string(),
        };
        Ok(LayerSettings {
            units,
            name: s.name.clone().unwrap_or_else(|| format!("layer{i}")),
            source,
            spots,
            truncate_given: s.truncate.is_some(),
            spacing_given: s.spacing.is_some(),
            gain,
            map,
            modulation,
        })
    }

    /// True for a surface given by `--dem` or `--mesh` alone, with no scene to say how
    /// it looks: it gets drape's default look (layers, and on a DEM the colour).
    pub(super) fn surface_by_flags_alone(&self) -> bool {
        (self.flags.dem.is_some() || self.flags.mesh.is_some())
            && self.scene.spec.layers.is_empty()
            && self.scene.source.origin == SceneOrigin::CommandLine
    }

    /// Refuses spot parameters that cannot make spots, naming the one at fault.
    pub(super) fn spots(&self, at: &[KeyPart], p: &SpotParams) -> Result<()> {
        p.check().map_err(|e| self.error(&sub(at, e.field.key()), e.message))?;
        self.number(&sub(at, "relief"), p.relief, -1e6..=1e6, "a finite number of sigmas")?;
        Ok(())
    }

    /// Refuses a mapping that cannot map (`at`: the layer or colour; the error names its
    /// `map`).
    pub(super) fn mapping(&self, at: &[KeyPart], m: Mapping, source: &DataSource) -> Result<Mapping> {
        m.check(source.is_synthetic())
            .map_err(|e| self.error(&sub(at, "map"), e))?;
        Ok(m)
    }

    /// A data source of kind `kind` with the fields a layer or colour gives it.
    pub(super) fn source(&self, at: &[KeyPart], kind: SourceKind, f: &SourceFields) -> Result<DataSource> {
        let num = |name: &str, v: Option<f64>, default: f64| -> Result<f64> {
            self.number(&sub(at, name), v.unwrap_or(default), -1e12..=1e12, "a finite number")
        };
        let field = match kind {
            SourceKind::Raster => return Ok(DataSource::Raster(Box::new(self.raster(at, f)?))),
            SourceKind::Elevation => Field::Elevation,
            SourceKind::Slope => Field::Slope,
            SourceKind::Aspect => Field::Aspect,
            SourceKind::Northness => Field::Northness,
            SourceKind::Eastness => Field::Eastness,
            SourceKind::Gradient => Field::Gradient {
                angle: num("angle", f.angle, 0.0)?,
            },
            SourceKind::Radial => {
                let c = f.center.unwrap_or([0.5, 0.5]);
                if !c.iter().all(|x| x.is_finite() && x.abs() <= 1e6) {
                    return Err(self.error(
                        &sub(at, "center"),
                        format!("must be two finite numbers (UV), got {c:?}"),
                    ));
                }
                Field::Radial { center: Vec2::from(c) }
            }
            SourceKind::Step => Field::Step {
                angle: num("angle", f.angle, 0.0)?,
                at: num("at", f.at, 0.0)?,
                low: num("low", f.low, 0.0)?,
                high: num("high", f.high, 1.0)?,
            },
            SourceKind::Constant => Field::Constant(num("value", f.value, 1.0)?),
        };
        Ok(DataSource::Field(field))
    }

    /// A raster source: its file, CRS, classes and resampling.
    fn raster(&self, at: &[KeyPart], f: &SourceFields) -> Result<RasterSource> {
        let p = f
            .path
            .ok_or_else(|| self.error(&sub(at, "path"), "source = \"raster\" needs a path"))?;
        let crs = match f.crs {
            Some(c) => Some(Crs::from_user(c).map_err(|m| self.error(&sub(at, "crs"), m))?),
            None => None,
        };
        let classes = match f.classes {
            Some(table) => self.classes(&sub(at, "classes"), table)?,
            None => Vec::new(),
        };
        let resample = match (f.classes.is_some(), f.resample) {
            (true, Some(Resample::Bilinear)) => {
                return Err(self.error(
                    &sub(at, "resample"),
                    "a categorical raster (classes) is resampled by nearest neighbour: classes cannot be blended",
                ))
            }
            (true, _) => Resample::Nearest,
            (false, r) => r.unwrap_or_default(),
        };
        Ok(RasterSource {
            path: self.scene.source.resolve(p),
            crs,
            classes,
            resample,
            warp: f.warp.unwrap_or_default(),
        })
    }

    /// A class table, codes checked to be whole numbers and values finite.
    fn classes(&self, at: &[KeyPart], table: &BTreeMap<String, ClassSpec>) -> Result<Vec<Class>> {
        if table.is_empty() {
            return Err(self.error(at, "the class table is empty: list each class code = value"));
        }
        let mut out = Vec::new();
        for (code, spec) in table {
            let k = sub(at, code);
            let c: i64 = code
                .trim()
                .parse()
                .map_err(|_| self.error(&k, format!("class code {code:?} is not a whole number")))?;
            if c.unsigned_abs() > 1 << 24 {
                return Err(self.error(
                    &k,
                    format!("class code {c} is beyond 2^24, where cells cannot tell codes apart"),
                ));
            }
            let value = spec.value();
            if !value.is_finite() {
                return Err(self.error(&k, format!("class value must be finite (got {value})")));
            }
            out.push(Class {
                code: c,
                value,
                label: spec.label().map_or_else(|| c.to_string(), str::to_string),
            });
        }
        out.sort_by_key(|c| c.code);
        Ok(out)
    }

    /// What a colour or material parameter reads: a layer's data and mapping
    /// (`layer = "name"`, among the scene's layers even when `--no-layers` draws none)
    /// or a source of its own with its own mapping.
    pub(super) fn data_ref(&self, at: &[KeyPart], c: &ColorSpec) -> Result<DataRef> {
        match (&c.layer, c.source) {
            (Some(layer), None) => {
                let (i, s) = self
                    .scene
                    .spec
                    .layers
                    .iter()
                    .enumerate()
                    .find(|(i, s)| s.name.clone().unwrap_or_else(|| format!("layer{i}")) == *layer)
                    .ok_or_else(|| self.error(&sub(at, "layer"), format!("no layer is named {layer:?}")))?;
                let layer_at = key!["layers", i];
                let source = self.source(&layer_at, s.source, &SourceFields::of_layer(s))?;
                Ok(DataRef {
                    at: at.to_vec(),
                    name: layer.clone(),
                    map: self.mapping(&layer_at, s.map.mapping(), &source)?,
                    source,
                })
            }
            (None, Some(kind)) => {
                let source = self.source(at, kind, &SourceFields::of_color(c))?;
                Ok(DataRef {
                    at: at.to_vec(),
                    name: kind.to_string(),
                    map: self.mapping(at, c.map.mapping(), &source)?,
                    source,
                })
            }
            _ => Err(self.error(at, "give exactly one of layer = \"name\" or source = \"...\"")),
        }
    }
}

/// The fields a data source may read, from a layer or a colour.
#[derive(Default)]
pub(super) struct SourceFields<'a> {
    path: Option<&'a PathBuf>,
    crs: Option<&'a str>,
    classes: Option<&'a BTreeMap<String, ClassSpec>>,
    resample: Option<Resample>,
    warp: Option<crate::data::WarpMethod>,
    angle: Option<f64>,
    center: Option<[f32; 2]>,
    at: Option<f64>,
    low: Option<f64>,
    high: Option<f64>,
    value: Option<f64>,
}

impl<'a> SourceFields<'a> {
    fn of_layer(s: &'a LayerSpec) -> Self {
        SourceFields {
            path: s.path.as_ref(),
            crs: s.crs.as_deref(),
            classes: s.classes.as_ref(),
            resample: s.resample,
            warp: s.warp,
            angle: s.angle,
            center: s.center,
            at: s.at,
            low: s.low,
            high: s.high,
            value: s.value,
        }
    }

    fn of_color(c: &'a ColorSpec) -> Self {
        SourceFields {
            path: c.path.as_ref(),
            crs: c.crs.as_deref(),
            classes: c.classes.as_ref(),
            resample: c.resample,
            ..SourceFields::default()
        }
    }
}

impl SpotField {
    /// The layer key this parameter is set by.
    pub fn key(self) -> &'static str {
        match self {
            SpotField::Sigma => "sigma",
            SpotField::Spacing => "spacing",
            SpotField::Jitter => "jitter",
            SpotField::Truncate => "truncate",
        }
    }
}
