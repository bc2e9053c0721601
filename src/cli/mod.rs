//! The command line (clap): the subcommands and their arguments. Every named choice
//! (`--quality`, `--aov`, `--backend`, ...) is parsed by [`named`] from the domain enum
//! itself, so there is one enum per concept and none mirrored here. The flags every
//! surface-taking command shares ([`SurfaceArgs`]) become [`crate::settings::Flags`],
//! which [`crate::settings::Settings::resolve`] checks with the scene.

mod commands;
mod surface;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};

pub use commands::{
    BenchArgs, ExportCommand, GltfArgs, MitsubaArgs, RenderArgs, ShapeArgs, ShapeCmdArgs, TilesArgs, ViewArgs,
};
pub use surface::SurfaceArgs;

use crate::model::Named;

const MAIN_EXAMPLES: &str = "\
Examples:
  drape render                              render the embedded default scene to out/default.png
  drape render scenes/fig2_23_gradient.toml render a scene file
  drape render --dem N36W085.hgt -o n36.png  drape slope and northness on any DEM
  drape render --dem dem.tif --no-layers    plain two-light shaded relief
  drape render --mesh bunny.obj -v          drape slope and northness on a mesh";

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
    /// Render a scene (or a DEM with default layers) to PNG, EXR or GeoTIFF.
    #[command(
        after_help = commands::RENDER_EXAMPLES,
        // the shape overlay's settings: in --help only (they are `drape shape`'s everyday ones)
        mut_arg("estimator", shape_overlay_arg),
        mut_arg("walk", shape_overlay_arg),
        mut_arg("directions", shape_overlay_arg),
        mut_arg("step", shape_overlay_arg),
        mut_arg("flat_epsilon", shape_overlay_arg),
        mut_arg("c_range", shape_overlay_arg),
        mut_arg("max_side", shape_overlay_arg)
    )]
    Render(RenderArgs),
    /// Open the interactive viewer (orbit/pan/zoom, live layer, light and Phong controls).
    #[command(
        after_help = "Examples:\n  drape view\n  drape view scenes/suzanne.toml\n  drape view --dem dem.tif --frames 5 --screenshot shot.png"
    )]
    View(ViewArgs),
    /// Shape analysis: shape index S and curvedness C of the shading normals (PNG + EXR, and GeoTIFF for a georeferenced DEM).
    #[command(after_help = commands::SHAPE_EXAMPLES)]
    Shape(ShapeCmdArgs),
    /// Export the bumped surface for other tools (glTF 2.0).
    #[command(subcommand)]
    Export(ExportCommand),
    /// Write a pyramid of map tiles (z/x/y.png, Web Mercator or the DEM's own grid) with
    /// tiles.json (TileJSON) and index.html (a Leaflet map with the legend).
    #[command(
        after_help = commands::TILES_EXAMPLES,
        // tiles are of DEMs only: --mesh is refused, so not offered (nor named)
        mut_arg("mesh", |a| a.hide(true)),
        mut_arg("tangent_frames", |a| a.hide(true)),
        mut_arg("dem_renderer", |a| a.hide(true)),
        mut_arg("scene", |a| a.help("Scene file (TOML) of a DEM. Without it and without --dem: the embedded default scene"))
    )]
    Tiles(TilesArgs),
    /// Time the GPU and CPU renderers on one scene in the same run (medians, ratio).
    #[command(
        after_help = "Examples:\n  drape bench --size 1920x1080\n  drape bench --dem big.tif --size 1920x1080 --frames 60"
    )]
    Bench(BenchArgs),
}

/// A shape-analysis flag as `drape render` lists it: under the overlay's heading, in
/// `--help` only.
fn shape_overlay_arg(a: clap::Arg) -> clap::Arg {
    a.help_heading("Shape overlay").hide_short_help(true)
}

/// The parser of a named choice: its names (with their help) as clap's possible values,
/// the value the domain enum's own [`std::str::FromStr`].
pub fn named<T: Named + Send + Sync + 'static>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(
        T::NAMES
            .iter()
            .map(|(name, _, help)| PossibleValue::new(*name).help(help.trim())),
    )
    .map(|s| T::parse_name(&s).expect("clap checked the name"))
}

/// The smallest `--max-memory` accepted, GB.
pub const MIN_MEMORY_GB: f64 = 1e-6;

/// Parses a finite number of gigabytes, at least [`MIN_MEMORY_GB`].
pub fn parse_gb(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= MIN_MEMORY_GB => Ok(v),
        Ok(v) if v.is_finite() && v > 0.0 => Err(format!(
            "{s} GB is below {MIN_MEMORY_GB} GB (1 kB), less than any render needs"
        )),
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

/// `--window`'s `W,S,E,N`: four finite numbers, west < east, south < north.
pub fn parse_window(s: &str) -> Result<[f64; 4], String> {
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
