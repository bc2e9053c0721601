//! [`Settings`]: everything one run is asked for, resolved once from the command line's
//! [`Flags`], the scene file and drape's defaults, every number checked as it enters
//! ([`Settings::resolve`]), and then completed by the planner's picks
//! (`crate::pipeline::quality`). Everything below reads only this value: the pipeline's
//! stages, the renderers through what they build, the tiles, the viewer, the exports,
//! the Python package and the Dask workers. Nothing reads the scene file's tables or the
//! flags again, so each decision is made in one place.
//!
//! An error about a setting names its key and where its value came from ([`Origin`]): a
//! flag (`--exaggeration: ...`, bad usage), a key of the scene file
//! (`scene.toml:12: layers[2].sigma: ...`), drape's default, or the planner.

pub mod flags;
pub mod origin;
mod resolve;
mod resolve_data;
mod resolve_shading;

use std::path::PathBuf;

use glam::Vec3;

pub use flags::{Flags, Purpose, ViewFlag};
pub use origin::{Chosen, Origin};

use crate::colormap::ColorMap;
use crate::data::{Class, Field, Mapping, Resample, WarpMethod};
use crate::error::Error;
use crate::image::{Aov, DemRenderer};
use crate::model::{LegendPlace, Modulation, ProjectionKind, Quality, ShapeKind, SourceKind};
use crate::perturb::Derivative;
use crate::raster::crs::Crs;
use crate::raster::level::DemLevel;
use crate::scene::{KeyPart, SceneOrigin, SceneSource};
use crate::shade::Material;
use crate::spots::SpotParams;
use crate::surface::tangent::FrameMethod;
use crate::surface::uv::Projection;

/// Most samples (pixels x supersample²) a render shades unless `--max-samples` allows
/// more: 2^32, over a minute of the CPU kernels on a 2-core machine (16384² at one sample
/// a pixel is 0.27 G; at 16 x 16, 69 G, most of an hour).
pub const MAX_SAMPLES: u64 = 1 << 32;

/// Largest vertical exaggeration accepted: past 1e4 the exaggerated relief of any real
/// DEM dwarfs its extent by orders of magnitude, and f32 geometry degenerates.
pub const MAX_EXAGGERATION: f64 = 1e4;

/// The cell sizes a DEM may have, metres: outside 1 micrometre .. 10000 km a cell is a
/// wrong geotransform or cell size, not a terrain.
pub const CELL_RANGE_M: (f64, f64) = (1e-6, 1e7);

/// Largest specular exponent (a mirror at the image's scale).
pub const MAX_EXPONENT: f32 = 10_000.0;

/// Most sub-pixel samples per axis.
pub const MAX_SUPERSAMPLE: u32 = 16;

/// One run's settings, resolved and checked (see the module docs).
#[derive(Clone, Debug)]
pub struct Settings {
    /// The scene the settings came from: its path, name, text and origin, for messages,
    /// relative paths and the exports' records.
    pub scene: SceneSource,
    /// Which keys a flag or the planner set (the rest: the scene's where it has them,
    /// else the default).
    pub origins: origin::Origins,
    /// What the run makes of the surface: an image, an export, an analysis.
    pub purpose: Purpose,
    /// How exact the render should be, decided once here.
    pub quality: Quality,
    /// What to drape on and how to read it.
    pub surface: SurfaceSettings,
    /// The data layers.
    pub layers: Layers,
    /// Layers `--layer` adds, joined to `layers` when the surface is loaded
    /// (`crate::pipeline::build`: their sigmas picked there where not given).
    pub added_layers: Vec<AddedLayer>,
    /// How the perturbation maps are made.
    pub maps: MapSettings,
    /// The Phong (or Cook–Torrance) parameters where no data drives them.
    pub material: Material,
    /// Diffuse colour Od from data.
    pub color: Option<DataColor>,
    /// The other material parameters from data.
    pub vary: Vary,
    /// Ambient and directional lights.
    pub lights: LightSettings,
    /// The camera.
    pub camera: CameraSettings,
    /// The image: where, how large, how many samples, what per pixel, the legend.
    pub output: OutputSettings,
    /// The memory and work limits.
    pub limits: Limits,
    /// How the CPU renders a DEM.
    pub dem_renderer: DemRenderer,
}

/// What a scene drapes on.
#[derive(Clone, Debug)]
pub enum SurfaceKind {
    /// A DEM raster.
    Dem(DemFile),
    /// A mesh file (OBJ, glTF), resolved against the scene's folder.
    MeshFile(PathBuf),
    /// A generated shape.
    Shape(ShapeSettings),
}

/// A DEM to read: its path, and its bytes when it is the embedded default scene's.
#[derive(Clone, Debug)]
pub struct DemFile {
    /// The file, resolved against the scene's folder.
    pub path: PathBuf,
    /// The bytes, when the DEM is compiled into the binary.
    pub embedded: Option<&'static [u8]>,
}

/// A generated sphere or torus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeSettings {
    /// Which shape.
    pub kind: ShapeKind,
    /// Sphere radius or torus major radius, metres.
    pub radius: f32,
    /// Torus tube radius, metres.
    pub minor_radius: f32,
    /// Quads around and along.
    pub segments: [usize; 2],
}

/// `[surface]` resolved.
#[derive(Clone, Debug)]
pub struct SurfaceSettings {
    /// What to drape on.
    pub kind: SurfaceKind,
    /// Vertical exaggeration (0..[`MAX_EXAGGERATION`]).
    pub exaggeration: f64,
    /// Cell size given (dx, dy), metres, within [`CELL_RANGE_M`]; `None`: the file's.
    pub cell_size: Option<(f64, f64)>,
    /// PNG heightmaps: metres per grey level.
    pub elevation_scale: Option<f64>,
    /// PNG heightmaps: metres added after scaling.
    pub elevation_offset: Option<f64>,
    /// Extra nodata value, file units.
    pub nodata: Option<f64>,
    /// The DEM's CRS when the scene names it (over the file's).
    pub crs: Option<Crs>,
    /// Meshes without UVs: the projection.
    pub projection: Projection,
    /// Meshes without normals: the crease angle, degrees (0..180).
    pub crease_angle: f32,
    /// Tangent frames (the default follows the surface: analytic for DEMs and shapes,
    /// MikkTSpace for mesh files).
    pub frames: Chosen<FrameMethod>,
    /// Most vertices along the mesh's longer side, when given.
    pub mesh_resolution: Option<usize>,
    /// The DEM level to read (exact quality: full resolution).
    pub level: Chosen<DemLevel>,
    /// Only the DEM cells inside `[west, south, east, north]`, CRS units.
    pub window: Option<[f64; 4]>,
}

impl SurfaceSettings {
    /// True for a mesh file or a generated shape, false for a DEM.
    pub fn is_mesh(&self) -> bool {
        !matches!(self.kind, SurfaceKind::Dem(_))
    }
}

/// The layers a run draws.
#[derive(Clone, Debug)]
pub enum Layers {
    /// drape's default layers (slope, northness) for a surface given by flags alone,
    /// sized to the surface once it is loaded (`crate::pipeline::default_layers`), with
    /// the modulation `--modulation` asked for.
    Defaults {
        /// How the default layers' data modulates their spots.
        modulation: Modulation,
    },
    /// These layers (none: a bare two-light shaded surface).
    Given(Vec<LayerSettings>),
}

impl Layers {
    /// The layers, once known: none for [`Layers::Defaults`] before the surface is loaded.
    pub fn list(&self) -> &[LayerSettings] {
        match self {
            Layers::Defaults { .. } => &[],
            Layers::Given(l) => l,
        }
    }
}

/// One data layer, resolved.
#[derive(Clone, Debug)]
pub struct LayerSettings {
    /// Its name (default `layer<N>`), unique among the layers.
    pub name: String,
    /// Where its data comes from.
    pub source: DataSource,
    /// Its spots: sigma, spacing, jitter, relief, seed and truncation (world units).
    pub spots: SpotParams,
    /// True when the scene gives the truncation (the planner keeps it).
    pub truncate_given: bool,
    /// True when the scene gives the spacing (else it follows sigma: 4 sigma).
    pub spacing_given: bool,
    /// Gain on the modulation, may be negative.
    pub gain: f32,
    /// The data-to-modulation mapping.
    pub map: Mapping,
    /// How the data modulates the spots.
    pub modulation: Modulation,
    /// The data's units (given, or the DEM-derived source's own; empty: unknown).
    pub units: String,
}

/// A layer `--layer` adds.
#[derive(Clone, Debug)]
pub struct AddedLayer {
    /// The layer, checked (a placeholder sigma when `auto_sigma`).
    pub layer: LayerSettings,
    /// True when the flag gave no sigma: one is picked once the surface is loaded.
    pub auto_sigma: bool,
    /// The flag as given, for messages.
    pub text: String,
}

impl LayerSettings {
    /// Sets the spots' sigma; a spacing the scene did not give follows it (4 sigma).
    pub fn set_sigma(&mut self, sigma: f64) {
        self.spots.sigma = sigma;
        if !self.spacing_given {
            self.spots.spacing = SpotParams::with_sigma(sigma).spacing;
        }
    }
}

/// Where a layer's or a material parameter's data comes from.
#[derive(Clone, Debug)]
pub enum DataSource {
    /// A field that needs no file: the DEM's elevation, slope, aspect, northness or
    /// eastness, or one made up in UV (never [`Field::Raster`]).
    Field(Field),
    /// A raster file, read and placed when the layer is built.
    Raster(Box<RasterSource>),
}

impl DataSource {
    /// True for data made up in UV (gradient, radial, step, constant) and categorical
    /// rasters: their values are modulation already unless a mapping says otherwise.
    pub fn is_synthetic(&self) -> bool {
        match self {
            DataSource::Field(f) => f.is_synthetic(),
            DataSource::Raster(r) => !r.classes.is_empty(),
        }
    }

    /// Which kind of source this is (which decides the data's units).
    pub fn kind(&self) -> SourceKind {
        match self {
            DataSource::Field(Field::Elevation) => SourceKind::Elevation,
            DataSource::Field(Field::Slope) => SourceKind::Slope,
            DataSource::Field(Field::Aspect) => SourceKind::Aspect,
            DataSource::Field(Field::Northness) => SourceKind::Northness,
            DataSource::Field(Field::Eastness) => SourceKind::Eastness,
            DataSource::Field(Field::Gradient { .. }) => SourceKind::Gradient,
            DataSource::Field(Field::Radial { .. }) => SourceKind::Radial,
            DataSource::Field(Field::Step { .. }) => SourceKind::Step,
            DataSource::Field(Field::Constant(_)) => SourceKind::Constant,
            DataSource::Field(Field::Raster { .. }) | DataSource::Raster(_) => SourceKind::Raster,
        }
    }
}

/// A raster file as a data source.
#[derive(Clone, Debug)]
pub struct RasterSource {
    /// The file, resolved against the scene's folder.
    pub path: PathBuf,
    /// Its CRS when the scene names it (over the file's).
    pub crs: Option<Crs>,
    /// A categorical raster's classes, sorted by code (empty: continuous data).
    pub classes: Vec<Class>,
    /// How its cells are interpolated (nearest for classes).
    pub resample: Resample,
    /// How surface points are carried into its CRS.
    pub warp: WarpMethod,
}

/// A data field and its mapping, named: what a colour or a material parameter reads.
#[derive(Clone, Debug)]
pub struct DataRef {
    /// The scene key it was given at (`material.color`, `material.vary.ks`), for errors.
    pub at: Vec<KeyPart>,
    /// The layer's name when it reads a layer's data, else its source kind's name.
    pub name: String,
    /// The data.
    pub source: DataSource,
    /// The mapping to 0..1 (a layer's own when it reads a layer).
    pub map: Mapping,
}

/// Diffuse (or specular) colour from data through a colour map.
#[derive(Clone, Debug)]
pub struct DataColor {
    /// The data.
    pub data: DataRef,
    /// The colour map.
    pub colormap: ColorMap,
}

/// A number-valued material parameter from data: its values at the mapping's ends.
#[derive(Clone, Debug)]
pub struct VaryParam {
    /// The data.
    pub data: DataRef,
    /// The parameter at t = 0 and t = 1.
    pub range: [f32; 2],
}

/// `[material.vary]` resolved: ka, kd, ks and n (Phong) or the roughness
/// (Cook–Torrance) from data, and Os through a colour map.
#[derive(Clone, Debug, Default)]
pub struct Vary {
    /// ka, kd, ks, then n or the roughness.
    pub params: [Option<VaryParam>; 4],
    /// Specular colour Os.
    pub os: Option<DataColor>,
}

/// `[lights]` resolved.
#[derive(Clone, Debug)]
pub struct LightSettings {
    /// Ambient intensity Ia, linear RGB.
    pub ambient: Vec3,
    /// Directional lights (default: above the viewer and to its right).
    pub directional: Vec<DirectionalLight>,
}

/// One light at infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// Where it shines from.
    pub toward: LightDirection,
    /// Intensity Ip, linear RGB.
    pub intensity: Vec3,
}

/// Where a directional light is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightDirection {
    /// Fixed to the viewer: unit direction toward the light in view space (x right, y
    /// up, z toward the viewer).
    View(Vec3),
    /// Fixed to the ground: a sun at compass `azimuth` and `altitude`, degrees.
    Sun {
        /// Degrees clockwise from north.
        azimuth: f32,
        /// Degrees above the horizon.
        altitude: f32,
    },
}

/// `[camera]` resolved: defaults follow the surface (a plan view of a DEM, a
/// three-quarter perspective of a mesh).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSettings {
    /// Orthographic or perspective.
    pub projection: ProjectionKind,
    /// Compass direction of the camera from the target, degrees.
    pub azimuth: f32,
    /// Elevation above the horizon, degrees.
    pub elevation: f32,
    /// Vertical field of view, degrees (perspective).
    pub fov: f32,
    /// Fraction of the view left around the framed surface.
    pub margin: f32,
    /// Explicit eye and target, metres.
    pub eye_target: Option<(Vec3, Vec3)>,
    /// Up hint.
    pub up: Option<Vec3>,
    /// World height of an orthographic view, metres.
    pub view_height: Option<f32>,
}

impl CameraSettings {
    /// True for a view straight down (a plan view) in orthographic projection.
    pub fn straight_down(&self) -> bool {
        self.projection == ProjectionKind::Orthographic && self.elevation >= 89.0
    }

    /// True when the view looks straight down (not merely within a degree) with north
    /// up: the plan view whose image can be the DEM's own grid.
    pub fn north_up(&self) -> bool {
        let turn = (self.azimuth - 180.0).rem_euclid(360.0);
        self.elevation >= 90.0 - 1e-4 && !(1e-4..=360.0 - 1e-4).contains(&turn)
    }

    /// True when the scene places the camera (eye, target or view height), which may zoom
    /// in anywhere: a DEM is then read at full resolution.
    pub fn placed(&self) -> bool {
        self.eye_target.is_some() || self.view_height.is_some()
    }
}

/// `[output]` and `[legend]` resolved.
#[derive(Clone, Debug)]
pub struct OutputSettings {
    /// Where the image goes (its extension checked).
    pub path: PathBuf,
    /// Width and height, pixels (height 0: from the framed aspect).
    pub size: (u32, u32),
    /// Sub-pixel samples per axis (1..[`MAX_SUPERSAMPLE`]).
    pub supersample: Chosen<u32>,
    /// Samples decided per pixel by a measured error, where the quality planner asked for
    /// it (no `supersample` given): [`crate::image::Refine`].
    pub refine: Option<crate::image::Refine>,
    /// What each pixel holds.
    pub aov: Aov,
    /// Where the legend goes.
    pub legend: LegendPlace,
    /// Where the list of spots goes (GeoJSON), when asked for.
    pub spots: Option<PathBuf>,
    /// How 8-bit images show a terrain's relief.
    pub contrast: crate::display::Contrast,
    /// A GeoTIFF plan view of a DEM, north up and framed by drape: the image is the DEM's
    /// own grid (or an integer decimation of it), not `size` ([`crate::dem_grid::DemGrid`]).
    pub dem_grid: Option<DemGridRequest>,
}

/// What a GeoTIFF on the DEM's grid was asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DemGridRequest {
    /// The size given (`--size` or `output.size`; a height of 0: width only): the
    /// smallest integer decimation of the grid that fits it; `None`: the grid itself
    /// (decimated only past the largest image side).
    pub within: Option<(u32, u32)>,
}

/// `[perturbation]` resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSettings {
    /// How the maps' derivatives are taken.
    pub derivative: Derivative,
    /// Texels per sigma of every layer's maps (at least 1).
    pub texels_per_sigma: Chosen<f64>,
    /// Largest map side, texels.
    pub max_texels: usize,
    /// The side of the footprint one sample covers on the spot plane, world units, that
    /// the maps are prefiltered to ([`crate::spots::SpotParams::prefiltered`]): a plan
    /// view's pixel over its samples a pixel axis, set by the quality plan; 0 (every
    /// `fixed` render, and views whose footprint varies over the image): none.
    pub footprint: f64,
    /// Maps filtered to a footprint carry the spread of the normals within it, and the
    /// shading widens and dims each highlight by it (Toksvig's filtered normals,
    /// [`crate::shade::toksvig`]); off only to measure what it does (the suite).
    pub spread: bool,
}

/// Limits on what a run may use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Memory budget, GB, when given (default: 80 % of the memory available).
    pub max_memory: Option<f64>,
    /// Most samples a render may shade.
    pub max_samples: u64,
    /// `exact` renders at the bound a limit allows, warning, instead of refusing.
    pub best_effort: bool,
}

impl Limits {
    /// The memory budget, bytes.
    pub fn memory_bytes(&self) -> u64 {
        crate::budget::budget(self.max_memory)
    }
}

impl Settings {
    /// An error about the setting at `key`, naming where its value came from: the flag
    /// (bad usage), the scene file's line, drape's default or the planner.
    pub fn error_at(&self, key: &[KeyPart], message: impl Into<String>) -> Error {
        self.origins.error_at(&self.scene, key, message.into())
    }

    /// The layers, once known (none for [`Layers::Defaults`] before the surface loads).
    pub fn layer_list(&self) -> &[LayerSettings] {
        self.layers.list()
    }

    /// The DEM file, when the surface is one.
    pub fn dem(&self) -> Option<&DemFile> {
        match &self.surface.kind {
            SurfaceKind::Dem(d) => Some(d),
            _ => None,
        }
    }

    /// The file named first in errors about the whole run (its DEM or mesh, else the
    /// scene).
    pub fn input_name(&self) -> PathBuf {
        match &self.surface.kind {
            SurfaceKind::Dem(d) => d.path.clone(),
            SurfaceKind::MeshFile(p) => p.clone(),
            SurfaceKind::Shape(_) => self.scene.path.clone(),
        }
    }

    /// Refuses an output path that names one of the run's input files (the scene, its DEM
    /// or mesh, a layer's, a colour's or a parameter's raster): writing it would destroy
    /// what was read.
    pub fn refuse_overwriting_an_input(&self, output: &std::path::Path) -> crate::Result<()> {
        let Ok(out) = output.canonicalize() else {
            // nothing there yet: it cannot be an input
            return Ok(());
        };
        let mut inputs: Vec<PathBuf> = Vec::new();
        if matches!(self.scene.origin, SceneOrigin::File { .. }) {
            inputs.push(self.scene.path.clone());
        }
        match &self.surface.kind {
            SurfaceKind::Dem(d) => inputs.push(d.path.clone()),
            SurfaceKind::MeshFile(p) => inputs.push(p.clone()),
            SurfaceKind::Shape(_) => {}
        }
        let rasters = self
            .layer_list()
            .iter()
            .map(|l| &l.source)
            .chain(self.color.iter().map(|c| &c.data.source))
            .chain(self.vary.params.iter().flatten().map(|p| &p.data.source))
            .chain(self.vary.os.iter().map(|c| &c.data.source));
        for s in rasters {
            if let DataSource::Raster(r) = s {
                inputs.push(r.path.clone());
            }
        }
        match inputs.iter().find(|p| p.canonicalize().is_ok_and(|p| p == out)) {
            Some(p) => Err(Error::Usage(format!(
                "{}: the output would overwrite the input {}; write somewhere else",
                output.display(),
                p.display()
            ))),
            None => Ok(()),
        }
    }
}
