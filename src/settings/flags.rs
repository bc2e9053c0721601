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
    /// An interactive view (`drape view`) that starts at the framed view and moves: read
    /// as an image of its first view, but nothing prefiltered to that view's pixels
    /// (zoomed in, the spots would show blurred).
    View,
    /// An export of the surface itself: full resolution.
    Export,
    /// An analysis on a grid of at most this many cells a side (`drape shape`).
    Analysis {
        /// Cells a side.
        side: usize,
    },
}

impl Purpose {
    /// True for images of a view, fixed or interactive.
    pub fn is_image(self) -> bool {
        matches!(self, Purpose::Image | Purpose::View)
    }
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
    /// `--colormap`: the data colour's map (a DEM without a colour is coloured by
    /// elevation in it).
    pub colormap: Option<String>,
    /// `--sun AZ,ALT` (repeatable): directional suns instead of the scene's lights,
    /// (azimuth degrees clockwise from north, altitude degrees above the horizon).
    pub suns: Vec<(f64, f64)>,
    /// `--view`: the camera's projection, azimuth and elevation.
    pub view: Option<ViewFlag>,
    /// `--layer NAME=SOURCE[:SIGMA]` (repeatable): layers added to the scene's (or to the
    /// default layers).
    pub layers: Vec<LayerFlag>,
    /// What the run makes of the surface (set by the command, not a flag).
    pub purpose: Purpose,
}

/// `--view plan | oblique | perspective`, each optionally `,AZ,EL` (or `AZ,EL` alone): the
/// view drape frames, over the scene's camera (its eye and target dropped).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ViewFlag {
    /// The projection, when named (plan and oblique: orthographic).
    pub projection: Option<crate::model::ProjectionKind>,
    /// Compass direction of the camera from the target, degrees clockwise from north.
    pub azimuth: Option<f64>,
    /// Camera elevation above the horizon, degrees.
    pub elevation: Option<f64>,
}

impl ViewFlag {
    /// Parses `--view`'s value: `plan` (straight down, north up), `oblique` (orthographic
    /// from 35 degrees up), `perspective`, each optionally followed by `,AZ,EL`, or `AZ,EL`
    /// alone.
    pub fn parse(s: &str) -> Result<ViewFlag, String> {
        use crate::model::ProjectionKind;
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let number = |t: &str, what: &str| -> Result<f64, String> {
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!("{what} {t:?} is not a finite number of degrees")),
            }
        };
        let (mut view, angles) = match parts[0].to_ascii_lowercase().as_str() {
            "plan" => (
                ViewFlag {
                    projection: Some(ProjectionKind::Orthographic),
                    azimuth: Some(180.0),
                    elevation: Some(90.0),
                },
                &parts[1..],
            ),
            "oblique" => (
                ViewFlag {
                    projection: Some(ProjectionKind::Orthographic),
                    azimuth: None,
                    elevation: Some(35.0),
                },
                &parts[1..],
            ),
            "perspective" => (
                ViewFlag {
                    projection: Some(ProjectionKind::Perspective),
                    ..ViewFlag::default()
                },
                &parts[1..],
            ),
            _ => (ViewFlag::default(), &parts[..]),
        };
        match angles {
            [] if view.projection.is_some() => {}
            [az, el] => {
                view.azimuth = Some(number(az, "azimuth")?);
                let el = number(el, "elevation")?;
                if !(-90.0..=90.0).contains(&el) {
                    return Err(format!("elevation {el} is outside -90..90 degrees"));
                }
                view.elevation = Some(el);
            }
            _ => {
                return Err(format!(
                    "{s:?}: give plan, oblique or perspective, optionally followed by ,AZ,EL (degrees), or AZ,EL"
                ))
            }
        }
        Ok(view)
    }
}

/// `--layer NAME=SOURCE[:SIGMA]`: a layer added on the command line.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerFlag {
    /// Its name (the legend's).
    pub name: String,
    /// A DEM-derived field (`elevation`, `slope`, `aspect`, `northness`, `eastness`), or
    /// a raster file (absolute: the command line's folder, not the scene's).
    pub source: LayerFlagSource,
    /// Spot sigma, metres (world units); `None`: one the other layers' sizes leave
    /// distinct, picked once the surface is loaded.
    pub sigma: Option<f64>,
    /// The raster's CRS where its file names none (a scene layer's `crs`); `None` from
    /// the command line, whose rasters name their own or share the DEM's.
    pub crs: Option<String>,
    /// The flag as given, for messages.
    pub text: String,
}

/// What a `--layer` reads.
#[derive(Clone, Debug, PartialEq)]
pub enum LayerFlagSource {
    /// A field of the DEM.
    Field(crate::model::SourceKind),
    /// A raster file.
    Raster(PathBuf),
}

impl LayerFlag {
    /// Parses `NAME=SOURCE[:SIGMA]`: SOURCE a DEM field's name or a raster file; SIGMA a
    /// positive number of metres after the last `:`.
    pub fn parse(s: &str) -> Result<LayerFlag, String> {
        use crate::model::{Named, SourceKind};
        let usage = "give NAME=SOURCE[:SIGMA]: SOURCE elevation, slope, aspect, northness, eastness or a raster file, SIGMA the spots' size in metres";
        let (name, rest) = s.split_once('=').ok_or_else(|| format!("{s:?}: {usage}"))?;
        let name = name.trim();
        if name.is_empty() || name.chars().count() > 64 || name.chars().any(char::is_control) {
            return Err(format!("{s:?}: the name must be 1..64 printable characters; {usage}"));
        }
        let (source, sigma) = match rest.rsplit_once(':') {
            Some((src, tail)) if tail.trim().parse::<f64>().is_ok() => {
                let v: f64 = tail.trim().parse().expect("checked");
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!("{s:?}: sigma {v} must be a positive number of metres"));
                }
                (src.trim(), Some(v))
            }
            _ => (rest.trim(), None),
        };
        if source.is_empty() {
            return Err(format!("{s:?}: {usage}"));
        }
        let source = match source.parse::<SourceKind>() {
            Ok(
                k @ (SourceKind::Elevation
                | SourceKind::Slope
                | SourceKind::Aspect
                | SourceKind::Northness
                | SourceKind::Eastness),
            ) => LayerFlagSource::Field(k),
            Ok(k) => {
                return Err(format!(
                    "{s:?}: a {} layer needs keys a flag cannot give: write it in a scene's [[layers]]",
                    k.name()
                ))
            }
            Err(_) => {
                let p = PathBuf::from(source);
                let p = if p.is_absolute() {
                    p
                } else {
                    std::env::current_dir().map(|d| d.join(&p)).unwrap_or(p)
                };
                LayerFlagSource::Raster(p)
            }
        };
        Ok(LayerFlag {
            name: name.to_string(),
            source,
            sigma,
            crs: None,
            text: s.to_string(),
        })
    }
}

/// Parses `--sun`'s `AZ,ALT`: azimuth degrees clockwise from north (any finite angle),
/// altitude degrees above the horizon (-90..90).
pub fn parse_sun(s: &str) -> Result<(f64, f64), String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [az, alt] = parts[..] else {
        return Err(format!("{s:?}: give AZ,ALT in degrees, e.g. 315,45"));
    };
    let num = |t: &str| t.parse::<f64>().ok().filter(|v| v.is_finite());
    match (num(az), num(alt)) {
        (Some(az), Some(alt)) if (-90.0..=90.0).contains(&alt) => Ok((az, alt)),
        (Some(_), Some(alt)) => Err(format!("altitude {alt} is outside -90..90 degrees")),
        _ => Err(format!(
            "{s:?}: AZ and ALT must be finite numbers of degrees, e.g. 315,45"
        )),
    }
}
