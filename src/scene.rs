//! The TOML scene file: surface, layers, perturbation, material, lights, camera, output.
//! Every key, its unit and its default is listed in the README. Unknown keys are errors;
//! errors name the file, the line and the key.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::data::Mapping;
use crate::error::{Error, Result};
use crate::perturb::Derivative;

/// The scene compiled into the binary: the Jacksboro fault DEM with two derived layers.
pub const DEFAULT_SCENE_TOML: &str = include_str!("../scenes/default.toml");
/// The DEM the default scene uses, embedded so `drape render` works from any folder.
pub const DEFAULT_SCENE_DEM: &[u8] = include_bytes!("../scenes/data/jacksboro.tif");
/// The path the default scene gives for its DEM.
pub const DEFAULT_SCENE_DEM_PATH: &str = "data/jacksboro.tif";

/// `[surface]`: what to drape on.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSpec {
    /// DEM raster (GeoTIFF, .asc, .hgt, grayscale .png), relative to the scene file.
    pub dem: Option<PathBuf>,
    /// Mesh file (OBJ, glTF), relative to the scene file.
    pub mesh: Option<PathBuf>,
    /// Vertical exaggeration (default 1).
    pub exaggeration: Option<f64>,
    /// Cell size in metres, one number or [dx, dy]; required meaning for rasters without a
    /// georeference (PNG; default 1), overrides the file's otherwise.
    pub cell_size: Option<CellSize>,
    /// PNG heightmaps: metres per grey level (default 1).
    pub elevation_scale: Option<f64>,
    /// PNG heightmaps: metres added after scaling (default 0).
    pub elevation_offset: Option<f64>,
    /// Extra nodata value (file units) on top of the file's own.
    pub nodata: Option<f64>,
    /// The DEM's CRS (`"EPSG:n"`, a proj string or WKT) when its file names none or names
    /// it wrongly: raster layers in another CRS are reprojected onto it.
    pub crs: Option<String>,
    /// A generated shape instead of a file: `sphere` or `torus`.
    pub shape: Option<ShapeKind>,
    /// Sphere radius or torus major radius, metres (default 1).
    pub radius: Option<f32>,
    /// Torus tube radius, metres (default 0.35).
    pub minor_radius: Option<f32>,
    /// Generated shapes: quads around and along (default [192, 96]).
    pub segments: Option<[usize; 2]>,
    /// Meshes without UVs: `box` (default), `planar_x`, `planar_y`, `planar_z`,
    /// `spherical`, `cylindrical`.
    pub projection: Option<crate::surface::uv::Projection>,
    /// Meshes without normals: faces meeting at more than this angle stay sharp, degrees
    /// (default 60).
    pub crease_angle: Option<f32>,
    /// Tangent frames: `mikktspace` (default for mesh files), `mitsuba`, `analytic`
    /// (default for DEMs and generated shapes).
    pub frames: Option<crate::surface::tangent::FrameMethod>,
    /// Most vertices along the mesh's longer side (default: the image's longer side times
    /// the supersampling, within 256..2048). Shading normals keep the DEM's full resolution.
    pub mesh_resolution: Option<usize>,
    /// DEMs: the level to read, `"auto"` (default: the coarsest whose cells are no larger
    /// than a sample of the view) or a number (0 full resolution, L one cell per 2^L x
    /// 2^L block).
    pub level: Option<crate::raster::level::DemLevel>,
    /// DEMs: only the cells inside `[west, south, east, north]`, in the DEM's CRS units
    /// (a tiled GeoTIFF reads only the tiles under it).
    pub window: Option<[f64; 4]>,
}

/// Generated shapes.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// A UV sphere.
    Sphere,
    /// A torus about the Y axis.
    Torus,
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

/// Where a layer's (or the colour's) data comes from.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// DEM elevation, metres.
    Elevation,
    /// DEM slope, degrees.
    Slope,
    /// DEM aspect, degrees clockwise from north.
    Aspect,
    /// cos(aspect).
    Northness,
    /// sin(aspect).
    Eastness,
    /// A raster file (`path`).
    Raster,
    /// Linear -1..1 gradient along `angle`.
    Gradient,
    /// Distance from `center`, 0..1.
    Radial,
    /// `low` / `high` either side of `at` along `angle`.
    Step,
    /// `value` everywhere.
    Constant,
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

/// `[[layers]]`: one data layer.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerSpec {
    /// Name used in reports and by `material.color.layer` (default `layer<N>`).
    pub name: Option<String>,
    /// Data source.
    pub source: SourceKind,
    /// Raster file for `source = "raster"`, relative to the scene file.
    pub path: Option<PathBuf>,
    /// The raster's CRS (`"EPSG:n"`, a proj string or WKT) when its file names none or
    /// names it wrongly.
    pub crs: Option<String>,
    /// Categorical rasters: class code -> value (and legend label); cells are then
    /// resampled by nearest neighbour and every class present must be listed.
    pub classes: Option<std::collections::BTreeMap<String, ClassSpec>>,
    /// Raster resampling: `bilinear` (default) or `nearest` (the default with `classes`).
    pub resample: Option<crate::data::Resample>,
    /// How surface points are carried into another CRS: `lattice` (default: exact at a
    /// lattice refined until it is within 0.01 cells) or `exact` (every texel).
    pub warp: Option<crate::data::WarpMethod>,
    /// Gradient/step direction, degrees (0 = +u/east, 90 = up the image/north).
    #[serde(default)]
    pub angle: f64,
    /// Radial centre in UV (default [0.5, 0.5]).
    pub center: Option<[f32; 2]>,
    /// Step position on the -1..1 gradient (default 0).
    #[serde(default)]
    pub at: f64,
    /// Step value before `at` (default 0).
    #[serde(default)]
    pub low: f64,
    /// Step value after `at` (default 1).
    pub high: Option<f64>,
    /// Constant value (default 1).
    pub value: Option<f64>,
    /// Spot standard deviation, world units (metres on terrain). Required; unique per layer.
    pub sigma: f64,
    /// Spot grid spacing, world units (default 4 sigma).
    pub spacing: Option<f64>,
    /// Jitter, fraction of the spacing (default 0.5).
    pub jitter: Option<f64>,
    /// Spot height in sigmas (default 2).
    pub relief: Option<f64>,
    /// Placement seed (default 1).
    pub seed: Option<u64>,
    /// Gain on the modulation, may be negative (default 1).
    pub gain: Option<f32>,
    /// Truncation radius in sigmas (default 4).
    pub truncate: Option<f64>,
    /// Data-to-modulation mapping.
    #[serde(default)]
    pub map: Mapping,
}

/// How exact a render should be (`quality`, `--quality`; what each level picks:
/// `crate::pipeline::quality`). The default is [`Quality::Balanced`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Quality {
    /// p99.9 normal error at most 2 degrees.
    Draft,
    /// At most 0.5 degrees (the default).
    #[default]
    Balanced,
    /// At most 0.05 degrees.
    Exact,
    /// No budget and no picks: the scene's settings or the fixed defaults (6 texels per
    /// sigma, truncation 4, 1 sample a pixel at its centre, the DEM level the view
    /// needs), what peers that shade pixel centres (gdaldem, Mitsuba) are compared at.
    Fixed,
}

impl Quality {
    /// The p99.9 normal-error budget, degrees (none for [`Quality::Fixed`]: infinite).
    pub fn budget_deg(self) -> f64 {
        match self {
            Quality::Draft => 2.0,
            Quality::Balanced => 0.5,
            Quality::Exact => 0.05,
            Quality::Fixed => f64::INFINITY,
        }
    }

    /// The level in force: `flag` (`--quality`), else the scene's `quality`, else
    /// [`Quality::Balanced`].
    pub fn chosen(flag: Option<Quality>, scene: &SceneSpec) -> Quality {
        flag.or(scene.quality).unwrap_or_default()
    }

    /// True when the level reads the DEM at full resolution: exact, unless a level is
    /// given (`level_given`).
    pub fn full_resolution(self, level_given: bool) -> bool {
        self == Quality::Exact && !level_given
    }
}

/// `[perturbation]`: how the maps are made.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbationSpec {
    /// `analytic` (default), `central` or `sobel`.
    pub derivative: Derivative,
    /// Texels per sigma of each layer's maps (default 6, or what `quality` picks).
    pub texels_per_sigma: Option<f64>,
    /// Largest map side, texels (default 4096).
    pub max_texels: usize,
}

impl PerturbationSpec {
    /// Texels per sigma: the scene's, else 6.
    pub fn texels(&self) -> f64 {
        self.texels_per_sigma.unwrap_or(6.0)
    }
}

impl Default for PerturbationSpec {
    fn default() -> Self {
        PerturbationSpec {
            derivative: Derivative::Analytic,
            texels_per_sigma: None,
            max_texels: 4096,
        }
    }
}

/// `[material.color]`: diffuse colour Od from data through a colour map.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorSpec {
    /// Use this layer's data (and its mapping bounds).
    pub layer: Option<String>,
    /// Or a source of its own (same kinds as layers).
    pub source: Option<SourceKind>,
    /// Raster file for `source = "raster"`.
    pub path: Option<PathBuf>,
    /// The raster's CRS, as for layers.
    pub crs: Option<String>,
    /// Categorical rasters: class code -> value, as for layers.
    pub classes: Option<std::collections::BTreeMap<String, ClassSpec>>,
    /// Raster resampling, as for layers.
    pub resample: Option<crate::data::Resample>,
    /// Mapping to 0..1 for the colour map (default percentile 2..98).
    #[serde(default)]
    pub map: Mapping,
    /// Colour map name (default `viridis`); `material.vary.os` too.
    pub colormap: Option<String>,
    /// `material.vary.ka|kd|ks|n`: the parameter's values at the mapping's two ends
    /// (t = 0 and t = 1).
    pub range: Option<[f32; 2]>,
}

/// `[material]`: Phong parameters (seed Table 2.2).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Ambient coefficient ka (default 0.15).
    pub ka: Option<f32>,
    /// Diffuse coefficient kd (default 0.7).
    pub kd: Option<f32>,
    /// Specular coefficient ks (default 0.3).
    pub ks: Option<f32>,
    /// Specular exponent n (default 50).
    pub n: Option<f32>,
    /// Diffuse colour Od, linear RGB (default [0.7, 0.7, 0.7]).
    pub od: Option<[f32; 3]>,
    /// Specular colour Os, linear RGB (default [1, 1, 1]).
    pub os: Option<[f32; 3]>,
    /// The reflection model: `phong` (default) or `cook_torrance` (the seed's Figure
    /// 2.25: Beckmann microfacets, V-cavity shadowing, Schlick's Fresnel with F0 = `os`).
    pub brdf: Option<Brdf>,
    /// Cook–Torrance: the Beckmann RMS slope m, 0 < m <= 1 (default 0.3).
    pub roughness: Option<f32>,
    /// Data-driven Od.
    pub color: Option<ColorSpec>,
    /// The other Phong parameters from data: ka, kd, ks, n (each a value range across
    /// its data) and Os (a colour map).
    pub vary: Option<VarySpec>,
}

/// The reflection model (`material.brdf`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Brdf {
    /// Phong: `ks Os max(R.V, 0)^n` (the seed's eq. 2.5; the default).
    #[default]
    Phong,
    /// Cook–Torrance (1982), the seed's Figure 2.25: `ks pi F D G / (4 N.V)` with
    /// Beckmann D of roughness m, the V-cavity G, Schlick's F with F0 = Os.
    CookTorrance,
}

/// `[material.vary]`: Phong parameters driven by data, each read like
/// `[material.color]` (a layer's data or a source of its own, mapped to 0..1) and then
/// spread over `range` (ka, kd, ks, n) or a colour map (Os).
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

/// One `[[lights.directional]]` light at infinity: a `direction` in view space, or a sun
/// fixed to the ground at `azimuth` and `altitude` (as gdaldem's `-az` and `-alt`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// Direction toward the light in view space (x right, y up, z toward the viewer).
    pub direction: Option<[f32; 3]>,
    /// The sun's compass azimuth, degrees clockwise from north (world space: north is -Z,
    /// east +X; with `altitude`, instead of `direction`).
    pub azimuth: Option<f32>,
    /// The sun's altitude above the horizon, degrees (-90..90; with `azimuth`).
    pub altitude: Option<f32>,
    /// Intensity Ip, linear RGB (default [0.55, 0.55, 0.55]).
    pub intensity: Option<[f32; 3]>,
}

/// `[lights]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightsSpec {
    /// Ambient intensity Ia, linear RGB (default [1, 1, 1]).
    pub ambient: Option<[f32; 3]>,
    /// Directional lights (default: above the viewer and to its right).
    pub directional: Option<Vec<LightSpec>>,
}

/// Camera projection kinds.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum ProjectionKind {
    /// Parallel projection (default).
    #[default]
    Orthographic,
    /// Pinhole perspective.
    Perspective,
}

/// `[camera]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// `orthographic` (default for DEMs) or `perspective` (default for meshes).
    pub projection: Option<ProjectionKind>,
    /// Compass direction of the camera from the target, degrees clockwise from north
    /// (default 180: from the south).
    pub azimuth: Option<f32>,
    /// Camera elevation above the horizon, degrees (default 90 orthographic: plan view;
    /// 35 perspective).
    pub elevation: Option<f32>,
    /// Vertical field of view, degrees (perspective; default 35).
    pub fov: Option<f32>,
    /// Fraction of the view left around the framed surface (default 0.02).
    pub margin: Option<f32>,
    /// Explicit eye position, metres (with `target`; overrides azimuth/elevation).
    pub eye: Option<[f32; 3]>,
    /// Explicit look-at point, metres.
    pub target: Option<[f32; 3]>,
    /// Up hint (default +Y, or north when looking straight down).
    pub up: Option<[f32; 3]>,
    /// World height of an orthographic view, metres (default: framed).
    pub view_height: Option<f32>,
}

/// What the renderer writes per pixel.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum AovKind {
    /// Phong radiance (default).
    #[default]
    Shading,
    /// World-space shading normal.
    Normal,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Output image, relative to the current folder (default `out/<scene name>.png`).
    pub path: Option<PathBuf>,
    /// `[width, height]` pixels; 0 for height derives it from the framed aspect
    /// (default width 1024).
    pub size: Option<[u32; 2]>,
    /// Sub-pixel samples per axis (default 1).
    pub supersample: Option<u32>,
    /// `shading` (default) or `normal`.
    #[serde(default)]
    pub aov: AovKind,
}

/// A whole scene file.
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// The surface.
    #[serde(default)]
    pub surface: SurfaceSpec,
    /// Data layers (none: a bare two-light shaded surface).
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
    /// `draft`, `balanced` or `exact`: settings picked for an error budget
    /// (`crate::pipeline::quality`); `fixed`: the scene's settings or the fixed defaults,
    /// no picks; none: `--quality`'s choice, else balanced.
    #[serde(default)]
    pub quality: Option<Quality>,
    /// `[legend]`: the key drawn into the output image.
    #[serde(default)]
    pub legend: LegendSpec,
}

/// Where the legend goes (`[legend] place`, `--legend`): beside the image, under it, or
/// not at all. The default is `right` for terrain and `none` for meshes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LegendPlace {
    /// A panel right of the image.
    Right,
    /// A panel under the image.
    Bottom,
    /// No legend.
    None,
}

/// `[legend]`: the key drawn into a PNG output (docs/design.md §16).
#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegendSpec {
    /// Where it goes (default: right for terrain, none for meshes).
    pub place: Option<LegendPlace>,
}

/// Where a scene came from, which decides how its relative paths resolve and whether
/// the command line's default layers apply.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneOrigin {
    /// A scene file; relative paths resolve against its folder.
    File {
        /// The scene file's folder.
        dir: PathBuf,
    },
    /// The embedded default scene: its DEM is compiled in.
    EmbeddedDefault,
    /// No scene file: a surface given by flags alone (`--dem FILE`, `--mesh FILE`), which
    /// gets the default layers; relative paths resolve against the current folder.
    CommandLine,
}

/// A key path element, for locating keys in the source text.
#[derive(Clone, Debug)]
pub enum KeyPart {
    /// A table key.
    Name(String),
    /// An array index.
    Index(usize),
}

/// A parsed scene with its source, for error messages that point at lines.
#[derive(Clone, Debug)]
pub struct LoadedScene {
    /// The scene.
    pub spec: SceneSpec,
    /// Scene file path as given (`<embedded default scene>` for the built-in one).
    pub path: PathBuf,
    /// Short name, used for the default output file name.
    pub name: String,
    /// Where the scene came from.
    pub origin: SceneOrigin,
    text: String,
}

/// Formats a key path like `layers[1].sigma`.
pub fn key_string(parts: &[KeyPart]) -> String {
    let mut s = String::new();
    for p in parts {
        match p {
            KeyPart::Name(n) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(n);
            }
            KeyPart::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

impl LoadedScene {
    /// The scene file's text as read (TOML; empty for a scene built from flags alone).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Parses scene TOML `text` read from `path`.
    pub fn parse(text: String, path: PathBuf, origin: SceneOrigin) -> Result<LoadedScene> {
        let de = toml::Deserializer::parse(&text).map_err(|e| Error::Scene {
            path: path.clone(),
            line: e.span().map(|s| line_of_offset(&text, s.start)),
            key: None,
            message: e.message().to_string(),
        })?;
        let spec: SceneSpec = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            Error::Scene {
                path: path.clone(),
                line: inner.span().map(|s| line_of_offset(&text, s.start)),
                key: (key != ".").then_some(key),
                message: inner.message().to_string(),
            }
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        Ok(LoadedScene {
            spec,
            path,
            name,
            origin,
            text,
        })
    }

    /// Reads and parses a scene file.
    pub fn load(path: &Path) -> Result<LoadedScene> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = String::from_utf8(bytes).map_err(|_| Error::input(path, "scene file is not UTF-8 text"))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        LoadedScene::parse(text, path.to_path_buf(), SceneOrigin::File { dir })
    }

    /// The embedded default scene.
    pub fn embedded_default() -> LoadedScene {
        let mut s = LoadedScene::parse(
            DEFAULT_SCENE_TOML.to_string(),
            PathBuf::from("<embedded default scene>"),
            SceneOrigin::EmbeddedDefault,
        )
        .expect("the embedded default scene parses");
        s.name = "default".into();
        s
    }

    /// A scene with no file (for `--dem FILE` or `--mesh FILE` without a scene).
    pub fn empty(name: &str) -> LoadedScene {
        LoadedScene {
            spec: SceneSpec::default(),
            path: PathBuf::from("<command line>"),
            name: name.to_string(),
            origin: SceneOrigin::CommandLine,
            text: String::new(),
        }
    }

    /// Resolves a path written in the scene (relative to the scene's folder).
    pub fn resolve(&self, p: &Path) -> PathBuf {
        match &self.origin {
            SceneOrigin::File { dir } if p.is_relative() => dir.join(p),
            SceneOrigin::CommandLine if p.is_relative() => Path::new(".").join(p),
            _ => p.to_path_buf(),
        }
    }

    /// Line (1-based) of a key in the scene text, when it can be found.
    pub fn line_of(&self, parts: &[KeyPart]) -> Option<usize> {
        let doc = toml_edit::Document::parse(self.text.as_str()).ok()?;
        locate_in(doc.as_table(), parts).map(|s| line_of_offset(&self.text, s.start))
    }

    /// A scene error at the key `parts`.
    pub fn error_at(&self, parts: &[KeyPart], message: impl Into<String>) -> Error {
        Error::Scene {
            path: self.path.clone(),
            line: self.line_of(parts),
            key: Some(key_string(parts)),
            message: message.into(),
        }
    }
}

/// Byte span of the deepest part of `parts` found under `table`.
fn locate_in(table: &dyn toml_edit::TableLike, parts: &[KeyPart]) -> Option<std::ops::Range<usize>> {
    use toml_edit::{Item, Value};
    let (first, rest) = parts.split_first()?;
    let KeyPart::Name(n) = first else { return None };
    let (key, item) = table.get_key_value(n)?;
    let deeper = match rest.first() {
        None => None,
        Some(KeyPart::Index(i)) => match item {
            Item::ArrayOfTables(a) => a.get(*i).and_then(|t| locate_in(t, &rest[1..]).or(t.span())),
            Item::Value(Value::Array(a)) => a.get(*i).and_then(|v| match v {
                Value::InlineTable(t) => locate_in(t, &rest[1..]).or(v.span()),
                _ => v.span(),
            }),
            _ => None,
        },
        Some(KeyPart::Name(_)) => item.as_table_like().and_then(|t| locate_in(t, rest)),
    };
    deeper.or(key.span())
}

/// Shorthand for a key path from names and indices.
#[macro_export]
macro_rules! key {
    ($($p:expr),* $(,)?) => { [$($crate::scene::KeyPart::from($p)),*] };
}

impl From<&str> for KeyPart {
    fn from(s: &str) -> Self {
        KeyPart::Name(s.to_string())
    }
}

impl From<usize> for KeyPart {
    fn from(i: usize) -> Self {
        KeyPart::Index(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<LoadedScene> {
        LoadedScene::parse(
            t.to_string(),
            PathBuf::from("s.toml"),
            SceneOrigin::File {
                dir: PathBuf::from("."),
            },
        )
    }

    #[test]
    fn default_scene_parses() {
        let s = LoadedScene::embedded_default();
        assert!(s.spec.layers.len() >= 2);
    }

    #[test]
    fn unknown_key_names_line_and_key() {
        let e =
            parse("[surface]\ndem = \"a.tif\"\n\n[[layers]]\nsource = \"slope\"\nsigma = 3\nsigmaa = 4\n").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("s.toml:7:"), "{msg}");
        assert!(msg.contains("sigmaa"), "{msg}");
    }

    #[test]
    fn wrong_type_names_the_key() {
        let e = parse("[camera]\nfov = \"wide\"\n").unwrap_err().to_string();
        assert!(e.contains("s.toml:2"), "{e}");
        assert!(e.contains("camera.fov"), "{e}");
    }

    #[test]
    fn keys_are_located() {
        let s = parse("[surface]\ndem = \"a.tif\"\n\n[[layers]]\nsource = \"slope\"\nsigma = 3\n\n[[layers]]\nsource = \"aspect\"\nsigma = 3\n").unwrap();
        assert_eq!(s.line_of(&key!["layers", 1usize, "sigma"]), Some(10));
        assert_eq!(s.line_of(&key!["surface", "dem"]), Some(2));
        assert_eq!(s.line_of(&key!["layers", 0usize]), Some(4));
    }
}
