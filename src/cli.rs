//! Command-line interface definitions (clap), shared by every subcommand that takes a
//! surface: `[SCENE.toml | --dem FILE | --mesh FILE]` and the same overrides.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::image::Aov;
use crate::perturb::Derivative;
use crate::pipeline::Overrides;
use crate::surface::tangent::FrameMethod;

const MAIN_EXAMPLES: &str = "\
Examples:
  drape render                              render the embedded default scene to out/default.png
  drape render scenes/fig2_23_gradient.toml render a scene file
  drape render --dem N36W085.hgt -o n36.png  drape slope and northness on any DEM
  drape render --dem dem.tif --no-layers    plain two-light shaded relief
  drape render --mesh bunny.obj -v          drape slope and northness on a mesh";

const RENDER_EXAMPLES: &str = "\
Examples:
  drape render
  drape render scenes/bathymetry.toml -o out/bathy.exr
  drape render --dem dem.tif --size 2048x0 --supersample 2
  drape render --dem dem.tif --aov normal -o normals.exr
  drape render scenes/default.toml --derivative sobel --verbose --timings";

const SHAPE_EXAMPLES: &str = "\
Examples:
  drape shape -o out/shape                       the default scene's bumps on the terrain
  drape shape scenes/fig2_22_two_layers.toml -o out/fig2_22
  drape shape --dem dem.tif --no-layers -o out/terrain   the terrain's own shape
  drape shape --dem dem.tif --estimator shape-operator --c-range=-3,1 -o out/so
  drape render --overlay shape-index -o out/s_on_terrain.png";

const TILES_EXAMPLES: &str = "\
Examples:
  drape tiles -o out/tiles                      the default scene, its own zooms
  drape tiles --dem N36W085.hgt -o tiles --zoom 8..12
  drape tiles scene.toml -o tiles --zoom 10..15 --tile-size 512
  drape tiles --dem photo_dem.png -o tiles      no georeference: tiles of its own grid
  python3 -m http.server -d tiles               then open http://localhost:8000/";

/// drape: several spatial variables on one terrain at once, as data-driven bumps.
#[derive(Debug, Parser)]
#[command(name = "drape", version, about, after_help = MAIN_EXAMPLES, arg_required_else_help = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a scene (or a DEM with default layers) to PNG or EXR.
    #[command(after_help = RENDER_EXAMPLES)]
    Render(RenderArgs),
    /// Open the interactive viewer (orbit/pan/zoom, live layer, light and Phong controls).
    #[command(
        after_help = "Examples:\n  drape view\n  drape view scenes/suzanne.toml\n  drape view --dem dem.tif --frames 5 --screenshot shot.png"
    )]
    View(ViewArgs),
    /// Shape analysis: shape index S and curvedness C of the shading normals (PNG + EXR).
    #[command(after_help = SHAPE_EXAMPLES)]
    Shape(ShapeCmdArgs),
    /// Export the bumped surface for other tools (glTF 2.0).
    #[command(subcommand)]
    Export(ExportCommand),
    /// Write a pyramid of map tiles (z/x/y.png, Web Mercator or the DEM's own grid) with
    /// tiles.json (TileJSON) and index.html (a Leaflet map with the legend).
    #[command(after_help = TILES_EXAMPLES)]
    Tiles(TilesArgs),
    /// Time the GPU and CPU renderers on one scene in the same run (medians, ratio).
    #[command(
        after_help = "Examples:\n  drape bench --size 1920x1080\n  drape bench --dem big.tif --size 1920x1080 --frames 60"
    )]
    Bench(BenchArgs),
}

/// Which tile scheme `drape tiles` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TileSchemeArg {
    /// Web Mercator XYZ tiles (EPSG:3857), what web maps show: needs a georeference.
    Mercator,
    /// The DEM's own grid (a pixel is one cell at the deepest zoom), for any DEM.
    Grid,
}

/// `drape tiles` arguments.
#[derive(Debug, Args)]
pub struct TilesArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Output folder: z/x/y.png, tiles.json, index.html, legend.png.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Zoom levels MIN..MAX (or one zoom); default: from the zoom at which the DEM fits
    /// one tile to the zoom whose pixels are its cells.
    #[arg(long, value_name = "MIN..MAX", value_parser = crate::tiles::pyramid::parse_zoom_range)]
    pub zoom: Option<(u8, u8)>,
    /// Tile side, pixels.
    #[arg(long, value_name = "256|512", default_value_t = 256, value_parser = clap::value_parser!(u32).range(256..=512))]
    pub tile_size: u32,
    /// Tile scheme; default: mercator for a georeferenced DEM, else grid.
    #[arg(long, value_enum)]
    pub scheme: Option<TileSchemeArg>,
    /// Samples per pixel along each axis (1..8).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub supersample: u32,
    /// Most tiles to write; a zoom range that makes more is refused.
    #[arg(long, value_name = "N", default_value_t = crate::tiles::pyramid::DEFAULT_MAX_TILES)]
    pub max_tiles: u64,
    /// Render every tile, also those a previous run wrote (by default a rerun keeps
    /// them, so an interrupted run resumes).
    #[arg(long)]
    pub overwrite: bool,
    /// Print where the time went (CPU seconds per stage, summed over threads) and the
    /// peak memory.
    #[arg(long)]
    pub timings: bool,
}

impl TilesArgs {
    /// The pyramid options these arguments ask for.
    pub fn options(&self) -> crate::tiles::TileOptions {
        crate::tiles::TileOptions {
            tile_size: self.tile_size,
            zoom: self.zoom,
            scheme: self.scheme.map(|s| match s {
                TileSchemeArg::Mercator => crate::tiles::SchemeKind::Mercator,
                TileSchemeArg::Grid => crate::tiles::SchemeKind::Grid,
            }),
            supersample: self.supersample,
            max_tiles: self.max_tiles,
        }
    }
}

/// `drape view` arguments.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Size of the rendered view (the window adds a control panel).
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Render this many frames, then exit (for tests and scripts).
    #[arg(long, value_name = "N")]
    pub frames: Option<u32>,
    /// Where a screenshot goes (key S; or at exit with --frames).
    #[arg(long, value_name = "OUT.png")]
    pub screenshot: Option<PathBuf>,
}

/// `drape export` formats.
#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// glTF 2.0 (.glb, or .gltf with side files): mesh, tangents, the composed normal map,
    /// colour, camera and lights; georeference and scene parameters in extras.
    #[command(
        after_help = "Examples:\n  drape export gltf -o out/default.glb\n  drape export gltf scenes/suzanne.toml -o out/suzanne.gltf\n  drape export gltf --dem big.tif --max-vertices 250000 -o big.glb"
    )]
    Gltf(GltfArgs),
    /// Mitsuba 3 scene directory (scene.xml, mesh.ply, normalmap.exr, check.json), and with
    /// --reference drape's own renders of it for tests/mitsuba.
    #[command(
        after_help = "Examples:\n  drape export mitsuba -o out/mitsuba && mitsuba -m scalar_rgb out/mitsuba/scene.xml\n  drape export mitsuba scenes/suzanne.toml --size 512x0 --reference -o out/suzanne_mi\n  tests/mitsuba/run.sh scenes/fig2_23_gradient.toml"
    )]
    Mitsuba(MitsubaArgs),
}

/// `drape export mitsuba` arguments.
#[derive(Debug, Args)]
pub struct MitsubaArgs {
    /// Surface and overrides (frames default to Mitsuba's, so drape and Mitsuba agree).
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Output folder; default out/<scene>_mitsuba.
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Image size, e.g. 1024x1024; a height of 0 follows the framed aspect.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Most vertices for a DEM's mesh.
    #[arg(long, value_name = "N", default_value_t = 1 << 20)]
    pub max_vertices: usize,
    /// Longest side of the normal map, texels.
    #[arg(long, value_name = "N", default_value_t = 4096, value_parser = clap::value_parser!(u32).range(16..=16384))]
    pub max_texture_side: u32,
    /// Samples per pixel scene.xml asks for (a non-jittered grid, noise-free per light).
    /// Default: the render's, N x N for drape's N x N supersampling, so that Mitsuba
    /// samples each pixel where drape does (1 with --quality fixed: each pixel centre).
    #[arg(long, value_name = "N")]
    pub spp: Option<u32>,
    /// Bake the normal map N times finer than the DEM or finest layer grid (per axis).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub oversample: u32,
    /// Also write drape's renders of the exported scene into DIR/drape/ (CPU and, when an
    /// adapter exists, GPU; the per-sample composition; the default frames).
    #[arg(long)]
    pub reference: bool,
}

/// `drape export gltf` arguments.
#[derive(Debug, Args)]
pub struct GltfArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Output file (.glb or .gltf); default out/<scene>.glb.
    #[arg(short, long, value_name = "OUT.glb|OUT.gltf")]
    pub output: Option<PathBuf>,
    /// Most vertices for a DEM's mesh (decimated to fit; the normal map keeps full resolution).
    #[arg(long, value_name = "N", default_value_t = 1 << 20)]
    pub max_vertices: usize,
    /// Longest side of the normal and colour textures, texels.
    #[arg(long, value_name = "N", default_value_t = 4096, value_parser = clap::value_parser!(u32).range(16..=16384))]
    pub max_texture_side: u32,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
}

/// `drape shape` arguments.
#[derive(Debug, Args)]
pub struct ShapeCmdArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Output folder for shape_index.png/.exr and curvedness.png/.exr.
    #[arg(short, long, value_name = "DIR", default_value = "out/shape")]
    pub output: PathBuf,
    /// Analysis settings.
    #[command(flatten)]
    pub shape: ShapeArgs,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
}

/// `--estimator` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EstimatorArg {
    /// The seed's walking directions: k1, k2 = max, min of the normal's tip per length.
    Walking,
    /// Eigenvalues of the shape operator from central differences (smooth fields).
    ShapeOperator,
}

/// `--walk` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WalkArg {
    /// p to p + h w over 360 degrees (the seed's, docs/design.md §6).
    Forward,
    /// p - h w to p + h w over 180 degrees (second order).
    Central,
}

/// `--overlay` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OverlayArg {
    /// Shape index S.
    ShapeIndex,
    /// Curvedness C.
    Curvedness,
}

/// Settings of the shape analysis, shared by `drape shape` and `drape render --overlay`.
#[derive(Debug, Args, Clone)]
pub struct ShapeArgs {
    /// Principal-curvature estimator.
    #[arg(long, value_enum, default_value_t = EstimatorArg::Walking)]
    pub estimator: EstimatorArg,
    /// How the walking estimator walks.
    #[arg(long, value_enum, default_value_t = WalkArg::Forward)]
    pub walk: WalkArg,
    /// Number of walking directions (default: what --quality picks for the walk: draft
    /// 8 forward / 4 central, balanced 16 / 8, exact 49 / 25; fixed 16).
    #[arg(long, value_name = "M", value_parser = clap::value_parser!(u32).range(4..=360))]
    pub directions: Option<u32>,
    /// Step in texels (walking distance; half-baseline of the shape operator's differences).
    #[arg(long, value_name = "TEXELS", default_value_t = 1.0)]
    pub step: f32,
    /// Flat when the normal turns less than this many radians over one step (S NaN, C -inf).
    #[arg(long, value_name = "RAD", default_value_t = 1e-4)]
    pub flat_epsilon: f32,
    /// Curvedness range mapped black..white, e.g. --c-range=-3,1 (default: 1st..99th percentile).
    #[arg(long, value_name = "MIN,MAX", value_parser = parse_range, allow_hyphen_values = true)]
    pub c_range: Option<(f32, f32)>,
    /// Largest analysis grid side, texels.
    #[arg(long, value_name = "N", default_value_t = 4096)]
    pub max_side: usize,
}

impl ShapeArgs {
    /// The analysis parameters these arguments ask for.
    /// The analysis parameters, checked: a step in (0, 64] texels, a flat epsilon >= 0,
    /// a maximum side in 8..=16384 (bad usage otherwise); walking directions as given or
    /// as `quality` picks them.
    pub fn checked_params(
        &self,
        quality: crate::pipeline::quality::Quality,
    ) -> crate::Result<crate::shape::ShapeParams> {
        use crate::Error;
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 64.0) {
            return Err(Error::Usage(format!("--step {}: must be in (0, 64] texels", self.step)));
        }
        if !(self.flat_epsilon.is_finite() && self.flat_epsilon >= 0.0) {
            return Err(Error::Usage(format!(
                "--flat-epsilon {}: must be >= 0",
                self.flat_epsilon
            )));
        }
        if self.max_side < 8 || self.max_side > 16384 {
            return Err(Error::Usage(format!(
                "--max-side {}: must be in 8..=16384",
                self.max_side
            )));
        }
        Ok(self.params(quality))
    }

    /// The analysis parameters as given (unchecked), walking directions as given or as
    /// `quality` picks them ([`crate::pipeline::quality::walking_directions`]).
    pub fn params(&self, quality: crate::pipeline::quality::Quality) -> crate::shape::ShapeParams {
        let walk = match self.walk {
            WalkArg::Forward => crate::shape::Walk::Forward,
            WalkArg::Central => crate::shape::Walk::Central,
        };
        crate::shape::ShapeParams {
            estimator: match self.estimator {
                EstimatorArg::Walking => crate::shape::Estimator::Walking,
                EstimatorArg::ShapeOperator => crate::shape::Estimator::ShapeOperator,
            },
            walk,
            directions: self
                .directions
                .map(|d| d as usize)
                .unwrap_or_else(|| crate::pipeline::quality::walking_directions(quality, walk)),
            step: self.step,
            flat_epsilon: self.flat_epsilon,
        }
    }
}

/// Parses a positive, finite number of gigabytes.
pub fn parse_gb(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number of GB")),
    }
}

/// Parses `MIN,MAX` with MIN < MAX.
pub fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let (a, b) = s
        .split_once(',')
        .ok_or_else(|| format!("expected MIN,MAX like -3,1, got {s:?}"))?;
    let a: f32 = a.trim().parse().map_err(|_| format!("bad minimum in {s:?}"))?;
    let b: f32 = b.trim().parse().map_err(|_| format!("bad maximum in {s:?}"))?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(format!("{s:?}: need finite MIN < MAX"));
    }
    Ok((a, b))
}

/// `drape bench` arguments.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Image size.
    #[arg(long, value_name = "WxH", value_parser = parse_size, default_value = "1920x1080")]
    pub size: (u32, u32),
    /// GPU frames to time (the first is dropped as warm-up).
    #[arg(long, default_value_t = 30)]
    pub frames: usize,
    /// CPU frames to time.
    #[arg(long, default_value_t = 3)]
    pub cpu_frames: usize,
    /// Run the speed/accuracy suite instead (every method family against its reference
    /// and peer: results.csv, a chart per family, a table); ignores the scene.
    #[arg(long)]
    pub suite: bool,
    /// With --suite: smaller problems and fewer settings (a few minutes).
    #[arg(long, requires = "suite")]
    pub quick: bool,
    /// With --suite: only these families (comma-separated: perturbation, rendering,
    /// frames, shape, scaling).
    #[arg(long, value_delimiter = ',', value_name = "NAME,...", requires = "suite")]
    pub family: Vec<String>,
    /// With --suite: the directory for results.csv and the charts.
    #[arg(
        short = 'o',
        long = "output",
        value_name = "DIR",
        default_value = "out/suite",
        requires = "suite"
    )]
    pub suite_dir: PathBuf,
}

/// Which renderer to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The GPU when one is available, else the CPU.
    Auto,
    /// The CPU ray caster (the reference).
    Cpu,
    /// The GPU renderer.
    Gpu,
}

impl From<Backend> for crate::render::Backend {
    fn from(b: Backend) -> Self {
        match b {
            Backend::Auto => crate::render::Backend::Auto,
            Backend::Cpu => crate::render::Backend::Cpu,
            Backend::Gpu => crate::render::Backend::Gpu,
        }
    }
}

/// `--aov` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AovArg {
    /// Phong radiance.
    Shading,
    /// World-space shading normal (EXR: raw xyz; PNG: 0.5 * n + 0.5).
    Normal,
}

/// `--derivative` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DerivativeArg {
    /// Closed form (the reference).
    Analytic,
    /// Central differences of the sampled array.
    Central,
    /// Sobel operator on the sampled array.
    Sobel,
}

/// `--dem-renderer` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DemRendererArg {
    /// The plan kernel for plan views, the heightfield tracer otherwise.
    Auto,
    /// The heightfield tracer for every view.
    Tracer,
    /// The terrain mesh through the BVH ray caster.
    Triangles,
}

/// `--tangent-frames` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FramesArg {
    /// MikkTSpace per vertex.
    Mikktspace,
    /// Mitsuba 3's per-triangle frame.
    Mitsuba,
    /// Closed form (DEMs, generated shapes).
    Analytic,
}

/// The surface choice and overrides every surface-taking command shares.
#[derive(Debug, Args, Clone, Default)]
pub struct SurfaceArgs {
    /// Scene file (TOML). Without it and without --dem/--mesh: the embedded default scene.
    #[arg(value_name = "SCENE.toml")]
    pub scene: Option<PathBuf>,
    /// Pick the settings (texels per sigma, truncation, supersampling, DEM level) for a
    /// p99.9 normal-error budget: draft 2 deg, balanced 0.5 (the default), exact 0.05, or
    /// fixed: no picks, the scene's settings or the fixed defaults (6 texels per sigma,
    /// truncation 4, 1 sample a pixel). -v says what was picked and the error expected;
    /// settings given explicitly are kept.
    #[arg(long, value_enum, value_name = "LEVEL")]
    pub quality: Option<crate::pipeline::quality::Quality>,
    /// DEM to drape on (GeoTIFF, .asc, .hgt, grayscale .png); default layers unless a scene gives some.
    #[arg(long, value_name = "FILE", conflicts_with = "mesh")]
    pub dem: Option<PathBuf>,
    /// Mesh to drape on (OBJ, glTF).
    #[arg(long, value_name = "FILE")]
    pub mesh: Option<PathBuf>,
    /// No data layers: the bare surface, a plain two-light shaded relief.
    #[arg(long)]
    pub no_layers: bool,
    /// Vertical exaggeration.
    #[arg(long, value_name = "X")]
    pub exaggeration: Option<f64>,
    /// Cell size in metres (rasters without a georeference, e.g. PNG).
    #[arg(long, value_name = "M")]
    pub cell_size: Option<f64>,
    /// PNG heightmaps: metres per grey level.
    #[arg(long, value_name = "S")]
    pub elevation_scale: Option<f64>,
    /// Derivative of the Gaussian sampling arrays.
    #[arg(long, value_enum)]
    pub derivative: Option<DerivativeArg>,
    /// Tangent frames: mikktspace (meshes' default), mitsuba (Mitsuba 3's per-triangle
    /// frame), analytic (DEMs' and generated shapes' default).
    #[arg(long, value_name = "METHOD", value_enum)]
    pub tangent_frames: Option<FramesArg>,
    /// How the CPU renders a DEM: auto (the heightfield itself: the plan kernel for plan
    /// views, the heightfield tracer otherwise), tracer (the tracer for every view),
    /// triangles (the terrain mesh through the BVH ray caster); the last two to compare.
    #[arg(long, value_name = "METHOD", value_enum)]
    pub dem_renderer: Option<DemRendererArg>,
    /// DEM level to read: auto (default for images: the coarsest whose cells are no
    /// larger than a sample when the view frames the whole DEM; reduced GeoTIFFs stream
    /// their tiles once, or read the file's overviews) or a number (0 full resolution, the
    /// default for exports; L one cell per 2^L x 2^L block).
    #[arg(long, value_name = "auto|L")]
    pub dem_level: Option<crate::raster::level::DemLevel>,
    /// Only the part of the DEM inside this rectangle, in its CRS units (west, south,
    /// east, north, like `gdal_translate -projwin` but in that order): the cells that
    /// touch it, a tiled GeoTIFF reading only the tiles under it.
    #[arg(long, value_name = "W,S,E,N", value_parser = parse_window, allow_hyphen_values = true)]
    pub window: Option<[f64; 4]>,
    /// Memory budget in GB: a render estimated to need more is refused before allocating
    /// (default: 80 % of the memory available).
    #[arg(long, value_name = "GB", value_parser = parse_gb)]
    pub max_memory: Option<f64>,
    /// Most samples (pixels x supersample²) a render may shade before it is refused as too
    /// long (default 4294967296, over a minute here).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_samples: Option<u64>,
    /// Print what was built (grid sizes, spots, data ranges).
    #[arg(short, long)]
    pub verbose: bool,
}

/// `drape render` arguments.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Output image (.png sRGB 8-bit, .exr linear float, .tif georeferenced GeoTIFF of a
    /// plan view of a georeferenced DEM).
    #[arg(short, long, value_name = "OUT.png|OUT.exr|OUT.tif")]
    pub output: Option<PathBuf>,
    /// Renderer.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Image size, e.g. 1024x768; a height of 0 follows the framed aspect.
    #[arg(long, value_name = "WxH", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// What each pixel holds.
    #[arg(long, value_enum)]
    pub aov: Option<AovArg>,
    /// The legend drawn into a PNG: per layer its name, units, spot size and sample spots
    /// at low, middle and high values; a scale bar and north arrow on map views (default:
    /// right for terrain, none for meshes).
    #[arg(long, value_enum, value_name = "PLACE")]
    pub legend: Option<crate::scene::LegendPlace>,
    /// N x N samples per pixel.
    #[arg(long, value_name = "N")]
    pub supersample: Option<u32>,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
    /// Drape the shape analysis on the surface instead of the Phong image (unlit colours).
    #[arg(long, value_enum)]
    pub overlay: Option<OverlayArg>,
    /// Shape-analysis settings (with --overlay).
    #[command(flatten)]
    pub shape: ShapeArgs,
}

/// Parses `WxH` (e.g. `1024x768`, `2048x0`).
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH like 1024x768, got {s:?}"))?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width in {s:?}"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height in {s:?}"))?;
    if w == 0 {
        return Err("width must be at least 1".into());
    }
    Ok((w, h))
}

impl SurfaceArgs {
    /// The scene these arguments name: the given file, a scene of flags alone for a bare
    /// `--dem/--mesh` ([`crate::scene::SceneOrigin::CommandLine`]), or the embedded default.
    pub fn load_scene(&self) -> crate::Result<crate::scene::LoadedScene> {
        use crate::scene::LoadedScene;
        match (&self.scene, &self.dem, &self.mesh) {
            (Some(p), _, _) => LoadedScene::load(p),
            (None, Some(p), _) | (None, None, Some(p)) => Ok(LoadedScene::empty(
                &p.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "surface".into()),
            )),
            (None, None, None) => Ok(LoadedScene::embedded_default()),
        }
    }

    /// The overrides these arguments ask for.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            dem: self.dem.clone(),
            mesh: self.mesh.clone(),
            no_layers: self.no_layers,
            exaggeration: self.exaggeration,
            cell_size: self.cell_size,
            elevation_scale: self.elevation_scale,
            derivative: self.derivative.map(|d| match d {
                DerivativeArg::Analytic => Derivative::Analytic,
                DerivativeArg::Central => Derivative::Central,
                DerivativeArg::Sobel => Derivative::Sobel,
            }),
            frames: self.tangent_frames.map(|f| match f {
                FramesArg::Mikktspace => FrameMethod::Mikktspace,
                FramesArg::Mitsuba => FrameMethod::Mitsuba,
                FramesArg::Analytic => FrameMethod::Analytic,
            }),
            max_memory: self.max_memory,
            max_samples: self.max_samples,
            quality: self.quality,
            dem_level: self.dem_level,
            window: self.window,
            dem_renderer: self.dem_renderer.map(|d| match d {
                DemRendererArg::Auto => crate::image::DemRenderer::Auto,
                DemRendererArg::Tracer => crate::image::DemRenderer::Tracer,
                DemRendererArg::Triangles => crate::image::DemRenderer::Triangles,
            }),
            ..Overrides::default()
        }
    }
}

impl RenderArgs {
    /// All overrides of a render.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            output: self.output.clone(),
            size: self.size,
            aov: self.aov.map(|a| match a {
                AovArg::Shading => Aov::Shading,
                AovArg::Normal => Aov::Normal,
            }),
            supersample: self.supersample,
            legend: self.legend,
            ..self.surface.overrides()
        }
    }
}

/// `--window`'s `W,S,E,N`: four finite numbers, west < east, south < north.
fn parse_window(s: &str) -> Result<[f64; 4], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>().map_err(|_| format!("{t:?} is not a number")))
        .collect::<Result<_, _>>()?;
    let w: [f64; 4] = v
        .try_into()
        .map_err(|v: Vec<f64>| format!("needs 4 numbers W,S,E,N, got {}", v.len()))?;
    if !w.iter().all(|x| x.is_finite()) || w[0] >= w[2] || w[1] >= w[3] {
        return Err(format!(
            "{w:?}: needs finite numbers with west < east and south < north"
        ));
    }
    Ok(w)
}
