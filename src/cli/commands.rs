//! Each subcommand's own arguments, beside the surface flags they share.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use super::{named, parse_range, parse_size, SurfaceArgs};
use crate::image::Aov;
use crate::model::{LegendPlace, Quality};
use crate::render::Backend;
use crate::settings::Flags;
use crate::shape::{Estimator, OverlayKind, Walk};
use crate::tiles::SchemeKind;

pub(super) const RENDER_EXAMPLES: &str = "\
Examples:
  drape render
  drape render scenes/bathymetry.toml -o out/bathy.exr
  drape render --dem dem.tif --size 2048x0 --supersample 2
  drape render --dem dem.tif -o shaded.tif        a COG on the DEM's own grid
  drape render --dem dem.tif --colormap magma --sun 315,45 --view oblique,200,30";

pub(super) const SHAPE_EXAMPLES: &str = "\
Examples:
  drape shape -o out/shape                       the default scene's bumps on the terrain
  drape shape scenes/fig2_22_two_layers.toml -o out/fig2_22
  drape shape --dem dem.tif --no-layers -o out/terrain   the terrain's own shape
  drape shape --dem dem.tif --estimator shape-operator --c-range=-3,1 -o out/so
  drape render --overlay shape-index -o out/s_on_terrain.png";

pub(super) const TILES_EXAMPLES: &str = "\
Examples:
  drape tiles -o out/tiles                      the default scene, its own zooms
  drape tiles --dem N36W085.hgt -o tiles --zoom 8..12
  drape tiles scene.toml -o tiles --zoom 10..15 --tile-size 512
  drape tiles --dem photo_dem.png -o tiles      no georeference: tiles of its own grid
  python3 -m http.server -d tiles               then open http://localhost:8000/";

/// The everyday changes to a scene's look, over the scene file.
#[derive(Debug, Args, Clone, Default)]
pub struct LookArgs {
    /// Colour map of the data colour (e.g. terrain_hue, viridis, cividis, magma); a DEM
    /// with no colour is coloured by elevation in it.
    #[arg(long, value_name = "NAME", help_heading = "Look")]
    pub colormap: Option<String>,
    /// A sun at AZ,ALT degrees (azimuth clockwise from north, altitude above the horizon,
    /// e.g. 315,45 as gdaldem's default) instead of the scene's lights; repeat for more.
    #[arg(long, value_name = "AZ,ALT", value_parser = crate::settings::flags::parse_sun, allow_hyphen_values = true, help_heading = "Look")]
    pub sun: Vec<(f64, f64)>,
    /// Add a layer: NAME=SOURCE[:SIGMA], SOURCE a DEM field (elevation, slope, aspect,
    /// northness, eastness) or a raster file, SIGMA its spots' size in metres (default:
    /// one that reads apart from the other layers'); repeat for more.
    #[arg(long, value_name = "NAME=SOURCE[:SIGMA]", value_parser = crate::settings::flags::LayerFlag::parse, help_heading = "Look")]
    pub layer: Vec<crate::settings::flags::LayerFlag>,
}

impl LookArgs {
    /// These flags over `flags`.
    pub fn over(&self, flags: Flags) -> Flags {
        Flags {
            colormap: self.colormap.clone(),
            suns: self.sun.clone(),
            layers: self.layer.clone(),
            ..flags
        }
    }
}

/// `drape render` arguments.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Colour map and sun.
    #[command(flatten)]
    pub look: LookArgs,
    /// The view: plan, oblique or perspective, optionally ,AZ,EL degrees; or AZ,EL.
    ///
    /// The view drape frames: plan (straight down, north up), oblique (orthographic from
    /// 35 degrees up) or perspective, each optionally ,AZ,EL (camera azimuth from the
    /// target clockwise from north, elevation above the horizon, degrees), or AZ,EL
    /// alone; over the scene's camera.
    #[arg(long, value_name = "plan|oblique|perspective[,AZ,EL]", value_parser = crate::settings::ViewFlag::parse, allow_hyphen_values = true, help_heading = "Look")]
    pub view: Option<crate::settings::ViewFlag>,
    /// Output image: .png, .exr, or .tif (a Cloud-Optimized GeoTIFF on the DEM's grid).
    ///
    /// Output image (.png sRGB 8-bit, .exr linear float, .tif a Cloud-Optimized GeoTIFF of
    /// a plan view of a georeferenced DEM, on the DEM's own grid).
    #[arg(short, long, value_name = "OUT.png|OUT.exr|OUT.tif", help_heading = "Output")]
    pub output: Option<PathBuf>,
    /// Renderer.
    #[arg(long, value_parser = named::<Backend>(), default_value_t = Backend::Auto, help_heading = "Output")]
    pub backend: Backend,
    /// Image size, e.g. 1024x768 (height 0: the framed aspect).
    ///
    /// Image size, e.g. 1024x768; a height of 0 follows the framed aspect. A GeoTIFF plan
    /// view is the DEM's grid without it, and with it the smallest integer decimation of
    /// that grid that fits.
    #[arg(long, value_name = "WxH", value_parser = parse_size, help_heading = "Output")]
    pub size: Option<(u32, u32)>,
    /// What each pixel holds.
    #[arg(long, value_parser = named::<Aov>(), help_heading = "Output", hide_short_help = true)]
    pub aov: Option<Aov>,
    /// The legend in PNGs: right (terrain's default), bottom or none.
    ///
    /// The legend drawn into a PNG: per layer its name, units, spot size and sample spots
    /// at low, middle and high values; a scale bar and north arrow on map views (default:
    /// right for terrain, none for meshes).
    #[arg(long, value_name = "PLACE", value_parser = named::<LegendPlace>(), help_heading = "Output")]
    pub legend: Option<LegendPlace>,
    /// N x N samples per pixel.
    #[arg(long, value_name = "N", help_heading = "Quality", hide_short_help = true)]
    pub supersample: Option<u32>,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
    /// Also write the spots the image shows as GeoJSON: per spot its layer, the value it
    /// shows, units, sigma (m), height, lon and lat, at its centre in the DEM's CRS.
    #[arg(long, value_name = "FILE.geojson", help_heading = "Output", hide_short_help = true)]
    pub spots: Option<PathBuf>,
    /// Drape the shape analysis on the surface instead of the Phong image (unlit colours).
    #[arg(long, value_parser = named::<OverlayKind>(), help_heading = "Shape overlay", hide_short_help = true)]
    pub overlay: Option<OverlayKind>,
    /// Shape-analysis settings (with --overlay).
    #[command(flatten)]
    pub shape: ShapeArgs,
}

impl RenderArgs {
    /// Every flag of a render.
    pub fn flags(&self) -> Flags {
        Flags {
            output: self.output.clone(),
            size: self.size,
            aov: self.aov,
            supersample: self.supersample,
            legend: self.legend,
            spots: self.spots.clone(),
            view: self.view,
            ..self.look.over(self.surface.flags())
        }
    }
}

/// `drape tiles` arguments.
#[derive(Debug, Args)]
pub struct TilesArgs {
    /// Surface and overrides.
    #[command(flatten)]
    pub surface: SurfaceArgs,
    /// Colour map and sun.
    #[command(flatten)]
    pub look: LookArgs,
    /// Output folder: z/x/y.png, tiles.json, index.html, legend.png.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Zoom levels MIN..MAX (or MIN-MAX, as gdal2tiles writes it, or one zoom); default: from the zoom at which the DEM fits
    /// one tile to the zoom whose pixels are its cells.
    #[arg(long, value_name = "MIN..MAX", value_parser = crate::tiles::pyramid::parse_zoom_range)]
    pub zoom: Option<(u8, u8)>,
    /// Tile side, pixels.
    #[arg(long, value_name = "256|512", default_value_t = 256, value_parser = clap::value_parser!(u32).range(256..=512))]
    pub tile_size: u32,
    /// Tile scheme; default: mercator for a georeferenced DEM, else grid.
    #[arg(long, value_parser = named::<SchemeKind>())]
    pub scheme: Option<SchemeKind>,
    /// Samples per pixel along each axis (1..8); by default each zoom's quality plan
    /// picks them (one a pixel for bare terrain).
    #[arg(long, value_name = "N")]
    pub supersample: Option<u32>,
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
    /// Also write the spots the tiles show as GeoJSON (the folder always gets
    /// spots.geojson, which the page's hover reads).
    #[arg(long, value_name = "FILE.geojson")]
    pub spots: Option<PathBuf>,
}

impl TilesArgs {
    /// Every flag of a tile run.
    pub fn flags(&self) -> Flags {
        Flags {
            spots: self.spots.clone(),
            ..self.look.over(self.surface.flags())
        }
    }

    /// The pyramid options these arguments ask for.
    pub fn options(&self) -> crate::tiles::TileOptions {
        crate::tiles::TileOptions {
            tile_size: self.tile_size,
            zoom: self.zoom,
            scheme: self.scheme,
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
    #[arg(long, value_name = "N", default_value_t = 1 << 20, value_parser = clap::value_parser!(u64).range(4..))]
    pub max_vertices: u64,
    /// Longest side of the normal map, texels.
    #[arg(long, value_name = "N", default_value_t = 4096, value_parser = clap::value_parser!(u32).range(16..=16384))]
    pub max_texture_side: u32,
    /// Samples per pixel scene.xml asks for (a non-jittered grid, noise-free per light).
    /// Default: the render's, N x N for drape's N x N supersampling, so that Mitsuba
    /// samples each pixel where drape does (1 with --quality fixed: each pixel centre).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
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
    #[arg(long, value_name = "N", default_value_t = 1 << 20, value_parser = clap::value_parser!(u64).range(4..))]
    pub max_vertices: u64,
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
    /// Output folder for shape_index.png/.exr and curvedness.png/.exr (and .tif, float
    /// Cloud-Optimized GeoTIFFs in the DEM's CRS, for a georeferenced DEM).
    #[arg(short, long, value_name = "DIR", default_value = "out/shape")]
    pub output: PathBuf,
    /// Analysis settings.
    #[command(flatten)]
    pub shape: ShapeArgs,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
}

/// Settings of the shape analysis, shared by `drape shape` and `drape render --overlay`.
#[derive(Debug, Args, Clone)]
pub struct ShapeArgs {
    /// Principal-curvature estimator.
    #[arg(long, value_parser = named::<Estimator>(), default_value_t = Estimator::Walking)]
    pub estimator: Estimator,
    /// How the walking estimator walks.
    #[arg(long, value_parser = named::<Walk>(), default_value_t = Walk::Forward)]
    pub walk: Walk,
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
    #[arg(long, value_name = "N", default_value_t = 4096, value_parser = clap::value_parser!(u64).range(8..=16384))]
    pub max_side: u64,
}

impl ShapeArgs {
    /// The analysis parameters, checked (a step in (0, 64] texels, 4..=360 directions, a
    /// largest side of 8..=16384 texels, a flat epsilon >= 0; bad usage otherwise, for
    /// callers that do not parse flags, like the Python package); walking directions as given or as `quality` picks them
    /// ([`crate::pipeline::quality::walking_directions`]).
    pub fn checked_params(&self, quality: Quality) -> crate::Result<crate::shape::ShapeParams> {
        use crate::Error;
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 64.0) {
            return Err(Error::Usage(format!("--step {}: must be in (0, 64] texels", self.step)));
        }
        if let Some(d) = self.directions.filter(|d| !(4..=360).contains(d)) {
            return Err(Error::Usage(format!("--directions {d}: must be 4..=360")));
        }
        if !(8..=16384).contains(&self.max_side) {
            return Err(Error::Usage(format!(
                "--max-side {}: must be 8..=16384 texels",
                self.max_side
            )));
        }
        if !(self.flat_epsilon.is_finite() && self.flat_epsilon >= 0.0) {
            return Err(Error::Usage(format!(
                "--flat-epsilon {}: must be >= 0",
                self.flat_epsilon
            )));
        }
        Ok(crate::shape::ShapeParams {
            estimator: self.estimator,
            walk: self.walk,
            directions: self
                .directions
                .map(|d| d as usize)
                .unwrap_or_else(|| crate::pipeline::quality::walking_directions(quality, self.walk)),
            step: self.step,
            flat_epsilon: self.flat_epsilon,
        })
    }

    /// The largest analysis grid side, texels.
    pub fn max_side(&self) -> usize {
        self.max_side as usize
    }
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
