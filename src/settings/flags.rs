//! [`Flags`]: what a caller gives on top of a scene file, typed but not yet checked: the
//! command line's options (`crate::cli` fills them) or the Python package's keyword
//! arguments. [`super::Settings::resolve`] checks them with the scene.

use std::path::PathBuf;

use crate::image::{Aov, DemRenderer};
use crate::model::{LegendPlace, Modulation, Quality};
use crate::perturb::Derivative;
use crate::raster::level::DemLevel;
use crate::surface::tangent::FrameMethod;

/// What a run makes of its surface, which decides the DEM level it reads by default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Purpose {
    /// An image of the view: the level the view's samples need.
    #[default]
    Image,
    /// An export of the surface itself: full resolution.
    Export,
    /// An analysis on a grid of at most this many cells a side (`drape shape`).
    Analysis {
        /// Cells a side.
        side: usize,
    },
}

/// Choices given on top of the scene (each `None` or `false`: the scene's, else the
/// default). The flag each stands for is named in errors about it.
#[derive(Clone, Debug, Default)]
pub struct Flags {
    /// `--dem`: DEM to drape on instead of the scene's surface.
    pub dem: Option<PathBuf>,
    /// `--mesh`: mesh to drape on instead of the scene's surface.
    pub mesh: Option<PathBuf>,
    /// `--no-layers`: the bare surface.
    pub no_layers: bool,
    /// `-o`: output file.
    pub output: Option<PathBuf>,
    /// `--size`: image size, pixels (height 0: from the framed aspect).
    pub size: Option<(u32, u32)>,
    /// `--aov`: what to write per pixel.
    pub aov: Option<Aov>,
    /// `--supersample`: sub-pixel samples per axis.
    pub supersample: Option<u32>,
    /// `--quality`.
    pub quality: Option<Quality>,
    /// `--legend`.
    pub legend: Option<LegendPlace>,
    /// `--derivative`.
    pub derivative: Option<Derivative>,
    /// `--modulation`: how every layer's data modulates its spots.
    pub modulation: Option<Modulation>,
    /// `--spots`: GeoJSON of the spots shown.
    pub spots: Option<PathBuf>,
    /// `--contrast`: how 8-bit images show the relief.
    pub contrast: Option<crate::display::Contrast>,
    /// `--exaggeration`.
    pub exaggeration: Option<f64>,
    /// `--cell-size`, metres.
    pub cell_size: Option<f64>,
    /// `--elevation-scale`: PNG heightmaps' metres per grey level.
    pub elevation_scale: Option<f64>,
    /// `crs=` (Python): the DEM's CRS, over the scene's and the file's.
    pub crs: Option<String>,
    /// `--tangent-frames`.
    pub frames: Option<FrameMethod>,
    /// `--max-memory`: memory budget, GB.
    pub max_memory: Option<f64>,
    /// `--max-samples`: most samples a render may shade.
    pub max_samples: Option<u64>,
    /// `--best-effort`: `exact` renders at the bound a limit allows instead of refusing.
    pub best_effort: bool,
    /// `--dem-renderer`.
    pub dem_renderer: Option<DemRenderer>,
    /// `--dem-level`.
    pub dem_level: Option<DemLevel>,
    /// `--window`: only the DEM's cells inside `[west, south, east, north]`.
    pub window: Option<[f64; 4]>,
    /// What the run makes of the surface (set by the command, not a flag).
    pub purpose: Purpose,
}
