//! The scene file's tables as TOML writes them: every key optional, each named choice
//! parsed by its name ([`crate::model::Named`]), nothing resolved or checked beyond its
//! type. [`crate::settings`] turns them, with the command line's flags and the defaults,
//! into checked [`crate::settings::Settings`]. Every key, its unit, default and range:
//! `docs/scene.md`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Deserializer};

use crate::data::{MapMode, Mapping, Range, Resample, WarpMethod};
use crate::image::Aov;
use crate::model::{Brdf, LegendPlace, Modulation, Named, ProjectionKind, Quality, ShapeKind, SourceKind};
use crate::perturb::Derivative;
use crate::raster::level::{DemLevel, MAX_LEVEL};
use crate::surface::tangent::FrameMethod;
use crate::surface::uv::Projection;

/// A named choice written as its name (`brdf = "cook_torrance"`).
fn named<'de, D: Deserializer<'de>, T: Named>(d: D) -> Result<Option<T>, D::Error> {
    let text = String::deserialize(d)?;
    T::parse_name(&text).map(Some).map_err(serde::de::Error::custom)
}

/// A required named choice.
fn named_required<'de, D: Deserializer<'de>, T: Named>(d: D) -> Result<T, D::Error> {
    let text = String::deserialize(d)?;
    T::parse_name(&text).map_err(serde::de::Error::custom)
}

/// `level = "auto"` or `level = 2`.
fn dem_level<'de, D: Deserializer<'de>>(d: D) -> Result<Option<DemLevel>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Raw {
        Number(i64),
        Text(String),
    }
    match Raw::deserialize(d)? {
        Raw::Number(n) if (0..=MAX_LEVEL as i64).contains(&n) => Ok(Some(DemLevel::Level(n as u32))),
        Raw::Number(n) => Err(serde::de::Error::custom(format!(
            "expected auto or a level 0..={MAX_LEVEL}, got {n}"
        ))),
        Raw::Text(t) => t.parse().map(Some).map_err(serde::de::Error::custom),
    }
}

/// `[surface]`: what to drape on.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// DEM raster (GeoTIFF, .asc, .hgt, grayscale .png), relative to the scene file.
    pub dem: Option<PathBuf>,
    /// Mesh file (OBJ, glTF), relative to the scene file.
    pub mesh: Option<PathBuf>,
    /// Vertical exaggeration.
    pub exaggeration: Option<f64>,
    /// Cell size in metres, one number or [dx, dy].
    pub cell_size: Option<CellSize>,
    /// PNG heightmaps: metres per grey level.
    pub elevation_scale: Option<f64>,
    /// PNG heightmaps: metres added after scaling.
    pub elevation_offset: Option<f64>,
    /// Extra nodata value (file units) on top of the file's own.
    pub nodata: Option<f64>,
    /// The DEM's CRS (`"EPSG:n"`, a proj string or WKT).
    pub crs: Option<String>,
    /// A generated shape instead of a file.
    #[serde(default, deserialize_with = "named")]
    pub shape: Option<ShapeKind>,
    /// Sphere radius or torus major radius, metres.
    pub radius: Option<f32>,
    /// Torus tube radius, metres.
    pub minor_radius: Option<f32>,
    /// Generated shapes: quads around and along.
    pub segments: Option<[usize; 2]>,
    /// Meshes without UVs: how to project them.
    #[serde(default, deserialize_with = "named")]
    pub projection: Option<Projection>,
    /// Meshes without normals: the crease angle, degrees.
    pub crease_angle: Option<f32>,
    /// Tangent frames.
    #[serde(default, deserialize_with = "named")]
    pub frames: Option<FrameMethod>,
    /// Most vertices along the mesh's longer side.
    pub mesh_resolution: Option<usize>,
    /// DEMs: the level to read.
    #[serde(default, deserialize_with = "dem_level")]
    pub level: Option<DemLevel>,
    /// DEMs: only the cells inside `[west, south, east, north]`.
    pub window: Option<[f64; 4]>,
}

/// A cell size: one number (square) or `[dx, dy]`, metres.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum CellSize {
    /// Square cells.
    Square(f64),
    /// `[dx, dy]`.
    Rect([f64; 2]),
}

impl CellSize {
    /// (dx, dy), metres.
    pub fn pair(self) -> (f64, f64) {
        match self {
            CellSize::Square(s) => (s, s),
            CellSize::Rect([x, y]) => (x, y),
        }
    }
}

/// One class of a categorical raster: its value, or its value and legend label.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ClassSpec {
    /// The value the class's cells take (data units).
    Value(f64),
    /// The value and a label for the legend.
    Labelled {
        /// The value the class's cells take (data units).
        value: f64,
        /// What the legend calls the class (default: its code).
        label: Option<String>,
    },
}

impl ClassSpec {
    /// The class's value.
    pub fn value(&self) -> f64 {
        match self {
            ClassSpec::Value(v) | ClassSpec::Labelled { value: v, .. } => *v,
        }
    }

    /// The class's label, if it has one.
    pub fn label(&self) -> Option<&str> {
        match self {
            ClassSpec::Value(_) => None,
            ClassSpec::Labelled { label, .. } => label.as_deref(),
        }
    }
}

/// `map = { ... }`: a layer's or colour's data-to-modulation mapping.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// How lo and hi are found.
    #[serde(default, deserialize_with = "named")]
    pub mode: Option<MapMode>,
    /// Lower bound: data units (fixed) or percent (percentile).
    pub lo: Option<f64>,
    /// Upper bound: data units (fixed) or percent (percentile).
    pub hi: Option<f64>,
    /// Target range.
    #[serde(default, deserialize_with = "named")]
    pub range: Option<Range>,
    /// Clamp the result to the target range.
    pub clamp: Option<bool>,
}

impl MapSpec {
    /// The mapping this table describes, defaults where it is silent.
    pub fn mapping(&self) -> Mapping {
        Mapping {
            mode: self.mode,
            lo: self.lo,
            hi: self.hi,
            range: self.range.unwrap_or_default(),
            clamp: self.clamp.unwrap_or(true),
        }
    }
}

/// `[[layers]]`: one data layer.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Name used in reports and by `material.color.layer`.
    pub name: Option<String>,
    /// Data source.
    #[serde(deserialize_with = "named_required")]
    pub source: SourceKind,
    /// Raster file for `source = "raster"`, relative to the scene file.
    pub path: Option<PathBuf>,
    /// The raster's CRS when its file names none or names it wrongly.
    pub crs: Option<String>,
    /// Categorical rasters: class code -> value (and legend label).
    pub classes: Option<BTreeMap<String, ClassSpec>>,
    /// Raster resampling.
    #[serde(default, deserialize_with = "named")]
    pub resample: Option<Resample>,
    /// How surface points are carried into another CRS.
    #[serde(default, deserialize_with = "named")]
    pub warp: Option<WarpMethod>,
    /// Gradient/step direction, degrees.
    pub angle: Option<f64>,
    /// Radial centre in UV.
    pub center: Option<[f32; 2]>,
    /// Step position on the -1..1 gradient.
    pub at: Option<f64>,
    /// Step value before `at`.
    pub low: Option<f64>,
    /// Step value after `at`.
    pub high: Option<f64>,
    /// Constant value.
    pub value: Option<f64>,
    /// Spot standard deviation, world units. Required.
    pub sigma: f64,
    /// Spot grid spacing, world units.
    pub spacing: Option<f64>,
    /// Jitter, fraction of the spacing.
    pub jitter: Option<f64>,
    /// Spot height in sigmas.
    pub relief: Option<f64>,
    /// Placement seed.
    pub seed: Option<u64>,
    /// Gain on the modulation, may be negative.
    pub gain: Option<f32>,
    /// Truncation radius in sigmas.
    pub truncate: Option<f64>,
    /// Data-to-modulation mapping.
    #[serde(default)]
    pub map: MapSpec,
    /// How the data modulates the spots: `spot` (each spot one value) or `point`.
    #[serde(default, deserialize_with = "named")]
    pub modulation: Option<Modulation>,
    /// The data's units, as the legend and `--spots` name them (DEM-derived layers know
    /// theirs).
    pub units: Option<String>,
}

/// `[perturbation]`: how the maps are made.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerturbationSpec {
    /// `analytic`, `central` or `sobel`.
    #[serde(default, deserialize_with = "named")]
    pub derivative: Option<Derivative>,
    /// Texels per sigma of each layer's maps.
    pub texels_per_sigma: Option<f64>,
    /// Largest map side, texels.
    pub max_texels: Option<usize>,
}

/// `[material.color]` and each `[material.vary.*]`: a parameter from data.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorSpec {
    /// Use this layer's data (and its mapping bounds).
    pub layer: Option<String>,
    /// Or a source of its own (same kinds as layers).
    #[serde(default, deserialize_with = "named")]
    pub source: Option<SourceKind>,
    /// Raster file for `source = "raster"`.
    pub path: Option<PathBuf>,
    /// The raster's CRS, as for layers.
    pub crs: Option<String>,
    /// Categorical rasters: class code -> value, as for layers.
    pub classes: Option<BTreeMap<String, ClassSpec>>,
    /// Raster resampling, as for layers.
    #[serde(default, deserialize_with = "named")]
    pub resample: Option<Resample>,
    /// Mapping to 0..1 for the colour map.
    #[serde(default)]
    pub map: MapSpec,
    /// Colour map name; `material.vary.os` too.
    pub colormap: Option<String>,
    /// `material.vary.ka|kd|ks|n|roughness`: the parameter's values at the mapping's two
    /// ends (t = 0 and t = 1).
    pub range: Option<[f32; 2]>,
}

/// `[material]`: Phong parameters (seed Table 2.2).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Ambient coefficient ka.
    pub ka: Option<f32>,
    /// Diffuse coefficient kd.
    pub kd: Option<f32>,
    /// Specular coefficient ks.
    pub ks: Option<f32>,
    /// Specular exponent n.
    pub n: Option<f32>,
    /// Diffuse colour Od, linear RGB.
    pub od: Option<[f32; 3]>,
    /// Specular colour Os, linear RGB.
    pub os: Option<[f32; 3]>,
    /// The reflection model.
    #[serde(default, deserialize_with = "named")]
    pub brdf: Option<Brdf>,
    /// Cook–Torrance: the Beckmann RMS slope m.
    pub roughness: Option<f32>,
    /// Data-driven Od.
    pub color: Option<ColorSpec>,
    /// The other Phong parameters from data.
    pub vary: Option<VarySpec>,
}

/// `[material.vary]`: Phong parameters driven by data.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VarySpec {
    /// Ambient coefficient ka.
    pub ka: Option<ColorSpec>,
    /// Diffuse coefficient kd.
    pub kd: Option<ColorSpec>,
    /// Specular coefficient ks.
    pub ks: Option<ColorSpec>,
    /// Specular exponent n (Phong).
    pub n: Option<ColorSpec>,
    /// Beckmann roughness m (Cook–Torrance).
    pub roughness: Option<ColorSpec>,
    /// Specular colour Os (Cook–Torrance: F0).
    pub os: Option<ColorSpec>,
}

/// One `[[lights.directional]]` light at infinity.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// Direction toward the light in view space.
    pub direction: Option<[f32; 3]>,
    /// The sun's compass azimuth, degrees clockwise from north.
    pub azimuth: Option<f32>,
    /// The sun's altitude above the horizon, degrees.
    pub altitude: Option<f32>,
    /// Intensity Ip, linear RGB.
    pub intensity: Option<[f32; 3]>,
}

/// `[lights]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightsSpec {
    /// Ambient intensity Ia, linear RGB.
    pub ambient: Option<[f32; 3]>,
    /// Directional lights.
    pub directional: Option<Vec<LightSpec>>,
}

/// `[camera]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// `orthographic` or `perspective`.
    #[serde(default, deserialize_with = "named")]
    pub projection: Option<ProjectionKind>,
    /// Compass direction of the camera from the target, degrees clockwise from north.
    pub azimuth: Option<f32>,
    /// Camera elevation above the horizon, degrees.
    pub elevation: Option<f32>,
    /// Vertical field of view, degrees (perspective).
    pub fov: Option<f32>,
    /// Fraction of the view left around the framed surface.
    pub margin: Option<f32>,
    /// Explicit eye position, metres (with `target`).
    pub eye: Option<[f32; 3]>,
    /// Explicit look-at point, metres.
    pub target: Option<[f32; 3]>,
    /// Up hint.
    pub up: Option<[f32; 3]>,
    /// World height of an orthographic view, metres.
    pub view_height: Option<f32>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output image, relative to the current folder.
    pub path: Option<PathBuf>,
    /// `[width, height]` pixels; 0 for height derives it from the framed aspect.
    pub size: Option<[u32; 2]>,
    /// Sub-pixel samples per axis.
    pub supersample: Option<u32>,
    /// `shading` or `normal`.
    #[serde(default, deserialize_with = "named")]
    pub aov: Option<Aov>,
    /// GeoJSON of the spots the image (or the tiles) show, relative to the current folder.
    pub spots: Option<PathBuf>,
    /// How 8-bit images show the relief: `"relief"` (measured, the default), `"none"`, or
    /// a gain 1..6.
    pub contrast: Option<ContrastSpec>,
}

/// `output.contrast` as written: a name or a gain.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum ContrastSpec {
    /// `"relief"` or `"none"`.
    Name(String),
    /// A gain.
    Gain(f64),
}

/// `[legend]`: the key drawn into a PNG output.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegendSpec {
    /// Where it goes.
    #[serde(default, deserialize_with = "named")]
    pub place: Option<LegendPlace>,
}

/// A whole scene file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// The surface.
    #[serde(default)]
    pub surface: SurfaceSpec,
    /// Data layers.
    #[serde(default)]
    pub layers: Vec<LayerSpec>,
    /// Perturbation-map options.
    #[serde(default)]
    pub perturbation: PerturbationSpec,
    /// Phong material.
    #[serde(default)]
    pub material: MaterialSpec,
    /// Lights.
    #[serde(default)]
    pub lights: LightsSpec,
    /// Camera.
    #[serde(default)]
    pub camera: CameraSpec,
    /// Output.
    #[serde(default)]
    pub output: OutputSpec,
    /// `draft`, `balanced`, `exact` or `fixed`.
    #[serde(default, deserialize_with = "named")]
    pub quality: Option<Quality>,
    /// `[legend]`.
    #[serde(default)]
    pub legend: LegendSpec,
}
