//! [`SurfaceArgs`]: the surface choice and the flags every surface-taking command shares,
//! turned into [`Flags`] and, with the scene they name, into [`Settings`].

use std::path::PathBuf;

use clap::Args;

use super::{named, parse_gb, parse_window};
use crate::image::DemRenderer;
use crate::model::{Modulation, Quality};
use crate::perturb::Derivative;
use crate::raster::level::DemLevel;
use crate::scene::LoadedScene;
use crate::settings::{Flags, Settings};
use crate::surface::tangent::FrameMethod;

/// The surface choice and overrides every surface-taking command shares.
#[derive(Debug, Args, Clone, Default)]
pub struct SurfaceArgs {
    /// Scene file (TOML). Without it and without --dem/--mesh: the embedded default scene.
    #[arg(value_name = "SCENE.toml")]
    pub scene: Option<PathBuf>,
    /// The normal-error budget: draft (2 deg), balanced (0.5 deg, the default), exact (0.05 deg) or fixed.
    ///
    /// Pick the settings (texels per sigma, truncation, supersampling, DEM level) for a
    /// p99.9 normal-error budget: draft 2 deg, balanced 0.5 (the default), exact 0.05, or
    /// fixed: no picks, the scene's settings or the fixed defaults (6 texels per sigma,
    /// truncation 4, 1 sample a pixel). -v says what was picked and the error expected;
    /// settings given explicitly are kept.
    #[arg(long, value_name = "LEVEL", value_parser = named::<Quality>(), help_heading = "Quality")]
    pub quality: Option<Quality>,
    /// DEM to drape on (GeoTIFF, .asc, .hgt, grayscale .png); default layers unless a scene gives some.
    #[arg(long, value_name = "FILE", conflicts_with = "mesh", help_heading = "Input")]
    pub dem: Option<PathBuf>,
    /// Mesh to drape on (OBJ, glTF).
    #[arg(long, value_name = "FILE", help_heading = "Input")]
    pub mesh: Option<PathBuf>,
    /// No data layers: the bare surface, a plain two-light shaded relief.
    #[arg(long, help_heading = "Look")]
    pub no_layers: bool,
    /// Vertical exaggeration.
    #[arg(long, value_name = "X", help_heading = "Look")]
    pub exaggeration: Option<f64>,
    /// Cell size in metres (rasters without a georeference, e.g. PNG).
    #[arg(long, value_name = "M", help_heading = "Input", hide_short_help = true)]
    pub cell_size: Option<f64>,
    /// PNG heightmaps: metres per grey level.
    #[arg(long, value_name = "S", help_heading = "Input", hide_short_help = true)]
    pub elevation_scale: Option<f64>,
    /// Derivative of the Gaussian sampling arrays.
    #[arg(long, value_name = "METHOD", value_parser = named::<Derivative>(), help_heading = "Methods", hide_short_help = true)]
    pub derivative: Option<Derivative>,
    /// How every layer's data modulates its spots: spot (the default: each spot shows one
    /// value, the data averaged over it) or point (the seed's texel-by-texel product,
    /// sharp data boundaries inside spots).
    #[arg(long, value_name = "MODE", value_parser = named::<Modulation>(), help_heading = "Methods", hide_short_help = true)]
    pub modulation: Option<Modulation>,
    /// Tangent frames: mikktspace (meshes' default), mitsuba (Mitsuba 3's per-triangle
    /// frame), analytic (DEMs' and generated shapes' default).
    #[arg(long, value_name = "METHOD", value_parser = named::<FrameMethod>(), help_heading = "Methods", hide_short_help = true)]
    pub tangent_frames: Option<FrameMethod>,
    /// How the CPU renders a DEM: auto (the heightfield itself: the plan kernel for plan
    /// views, the heightfield tracer otherwise), tracer (the tracer for every view),
    /// triangles (the terrain mesh through the BVH ray caster); the last two to compare.
    #[arg(long, value_name = "METHOD", value_parser = named::<DemRenderer>(), help_heading = "Methods", hide_short_help = true)]
    pub dem_renderer: Option<DemRenderer>,
    /// DEM level to read: auto (default for images: the coarsest whose cells are no
    /// larger than a sample when the view frames the whole DEM; reduced GeoTIFFs stream
    /// their tiles once, or read the file's overviews) or a number (0 full resolution, the
    /// default for exports; L one cell per 2^L x 2^L block).
    #[arg(long, value_name = "auto|L", help_heading = "Input", hide_short_help = true)]
    pub dem_level: Option<DemLevel>,
    /// Only the DEM inside this rectangle of its CRS (west, south, east, north).
    ///
    /// Only the part of the DEM inside this rectangle, in its CRS units (west, south,
    /// east, north, like `gdal_translate -projwin` but in that order): the cells that
    /// touch it, a tiled GeoTIFF reading only the tiles under it.
    #[arg(long, value_name = "W,S,E,N", value_parser = parse_window, allow_hyphen_values = true, help_heading = "Input")]
    pub window: Option<[f64; 4]>,
    /// Memory budget in GB: a render estimated to need more is refused before allocating
    /// (default: 80 % of the memory available).
    #[arg(long, value_name = "GB", value_parser = parse_gb, help_heading = "Limits", hide_short_help = true)]
    pub max_memory: Option<f64>,
    /// Most samples (pixels x supersample²) a render may shade before it is refused as too
    /// long (default 4294967296, over a minute here).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..), help_heading = "Limits", hide_short_help = true)]
    pub max_samples: Option<u64>,
    /// With `--quality exact`: render at the bound a limit allows (maps capped by
    /// `perturbation.max_texels`) with a warning naming it, instead of refusing.
    #[arg(long, help_heading = "Limits", hide_short_help = true)]
    pub best_effort: bool,
    /// How 8-bit images show a terrain's relief: relief (the default: lightness through
    /// an S-curve measured so the bare relief reads as a 315°/45° hillshade of the same
    /// grid does; radiance and EXR outputs unchanged), none (the seed's radiance), or a
    /// gain 1..6.
    #[arg(long, value_name = "relief|none|GAIN", value_parser = crate::display::Contrast::parse, help_heading = "Look", hide_short_help = true)]
    pub contrast: Option<crate::display::Contrast>,
    /// Print what was built (grid sizes, spots, data ranges).
    #[arg(short, long)]
    pub verbose: bool,
}

impl SurfaceArgs {
    /// The scene these arguments name: the given file, a scene of flags alone for a bare
    /// `--dem/--mesh`, or the embedded default.
    pub fn load_scene(&self) -> crate::Result<LoadedScene> {
        LoadedScene::for_command(self.scene.as_deref(), self.dem.as_deref(), self.mesh.as_deref())
    }

    /// The flags these arguments give.
    pub fn flags(&self) -> Flags {
        Flags {
            dem: self.dem.clone(),
            mesh: self.mesh.clone(),
            no_layers: self.no_layers,
            exaggeration: self.exaggeration,
            cell_size: self.cell_size,
            elevation_scale: self.elevation_scale,
            derivative: self.derivative,
            modulation: self.modulation,
            frames: self.tangent_frames,
            max_memory: self.max_memory,
            max_samples: self.max_samples,
            best_effort: self.best_effort,
            quality: self.quality,
            dem_level: self.dem_level,
            window: self.window,
            dem_renderer: self.dem_renderer,
            contrast: self.contrast,
            ..Flags::default()
        }
    }

    /// The settings of the scene these arguments name, with `flags` (these arguments'
    /// and the command's own) over it.
    pub fn settings(&self, flags: &Flags) -> crate::Result<Settings> {
        Settings::resolve(&self.load_scene()?, flags)
    }
}
