//! What the command line can override in a scene.

use std::path::PathBuf;

use crate::image::Aov;
use crate::perturb::Derivative;
use crate::surface::tangent::FrameMethod;

/// Command-line choices that override the scene.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// DEM to drape on instead of the scene's surface.
    pub dem: Option<PathBuf>,
    /// Mesh to drape on instead of the scene's surface.
    pub mesh: Option<PathBuf>,
    /// Render the bare surface (no layers).
    pub no_layers: bool,
    /// Output file.
    pub output: Option<PathBuf>,
    /// Image size, pixels (height 0: from the framed aspect).
    pub size: Option<(u32, u32)>,
    /// What to write per pixel.
    pub aov: Option<Aov>,
    /// Sub-pixel samples per axis.
    pub supersample: Option<u32>,
    /// `--quality`: settings picked for an error budget (over the scene's `quality`).
    pub quality: Option<super::quality::Quality>,
    /// `--legend`.
    pub legend: Option<crate::scene::LegendPlace>,
    /// Derivative method of the perturbation maps.
    pub derivative: Option<Derivative>,
    /// Vertical exaggeration.
    pub exaggeration: Option<f64>,
    /// Cell size, metres.
    pub cell_size: Option<f64>,
    /// PNG heightmaps: metres per grey level.
    pub elevation_scale: Option<f64>,
    /// Tangent frames.
    pub frames: Option<FrameMethod>,
    /// Memory budget, GB (default: 80 % of the memory available).
    pub max_memory: Option<f64>,
    /// Most samples (pixels x supersample²) a render may shade (default
    /// [`super::MAX_SAMPLES`]).
    pub max_samples: Option<u64>,
    /// How the CPU renders a DEM.
    pub dem_renderer: Option<crate::image::DemRenderer>,
    /// The DEM level to read (default `auto`; exports default to full resolution).
    pub dem_level: Option<crate::raster::level::DemLevel>,
    /// Only the DEM's cells inside `[west, south, east, north]`, its CRS units.
    pub window: Option<[f64; 4]>,
    /// Cells a side an analysis of the DEM needs (`drape shape`'s grid): `auto` then
    /// picks the coarsest level with at least this many cells a side, not the image's.
    pub analysis_side: Option<usize>,
}
