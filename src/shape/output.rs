//! Shape-analysis files: S and C as colour-mapped PNGs with a colour bar (the seed's maps,
//! docs/design.md §6) and as raw single-channel float EXRs (NaN / -inf kept).

use std::path::{Path, PathBuf};

use glam::Vec3;

use super::maps::ShapeMaps;
use crate::chart::color_bar;
use crate::colormap::ColorMap;
use crate::Result;

/// What [`write_outputs`] wrote.
#[derive(Clone, Debug)]
pub struct ShapeImages {
    /// The curvedness range the PNG maps black..white.
    pub c_range: (f32, f32),
    /// The files written.
    pub files: Vec<PathBuf>,
}

/// The 1st and 99th percentiles of the finite curvedness values (a range that ignores
/// the few needle points), or `None` when every point is flat or off the surface.
pub fn curvedness_range(maps: &ShapeMaps) -> Option<(f32, f32)> {
    let mut c: Vec<f32> = maps.curvedness.iter().copied().filter(|v| v.is_finite()).collect();
    if c.is_empty() {
        return None;
    }
    // the two order statistics by selection (linear time), not a full sort
    let mut at = |q: f64| {
        let k = ((c.len() - 1) as f64 * q).round() as usize;
        *c.select_nth_unstable_by(k, f32::total_cmp).1
    };
    let (lo, hi) = (at(0.01), at(0.99));
    Some(if hi > lo { (lo, hi) } else { (lo - 0.5, lo + 0.5) })
}

/// Linear colour of shape index `s` (black for NaN: flat points have no shape).
pub fn shape_index_color(map: &ColorMap, s: f32) -> Vec3 {
    if s.is_nan() {
        Vec3::ZERO
    } else {
        map.eval(0.5 * (s + 1.0))
    }
}

/// Linear colour of curvedness `c` over `range` (black for -inf: flat).
pub fn curvedness_color(map: &ColorMap, c: f32, range: (f32, f32)) -> Vec3 {
    if c == f32::NEG_INFINITY {
        Vec3::ZERO
    } else {
        map.eval((c - range.0) / (range.1 - range.0))
    }
}

fn write_exr(path: &Path, width: usize, height: usize, values: &[f32], name: &str) -> Result<()> {
    use exr::prelude::*;
    crate::output::write_atomic(path, |tmp| {
        let channel = AnyChannel::new("Y", FlatSamples::F32(values.to_vec()));
        let layer = Layer::new(
            (width, height),
            LayerAttributes::named(name),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(vec![channel])),
        );
        Image::from_layer(layer)
            .write()
            .to_file(tmp)
            .map_err(|e| crate::Error::input(path, format!("cannot write EXR: {e}")))
    })
}

/// Stacks the colour-mapped field (`color(texel index)`; `None`, off the surface, is
/// transparent) over a colour bar and writes it as PNG. Grids narrower than the bar are enlarged by a whole factor (nearest
/// texel), so a small DEM's map is not a postage stamp; the EXRs keep the grid.
fn write_png_with_bar(
    path: &Path,
    maps: &ShapeMaps,
    color: impl Fn(usize) -> Option<Vec3> + Sync,
    bar: image::RgbImage,
) -> Result<()> {
    use rayon::prelude::*;
    let zoom = bar.width().div_ceil(maps.width as u32).clamp(1, 16);
    let (w, h) = (maps.width as u32 * zoom, maps.height as u32 * zoom);
    let cw = w.max(bar.width());
    let total_h = h + bar.height();
    // white, then the map's rows and the bar's, row by row on every core
    let mut canvas = vec![255u8; cw as usize * total_h as usize * 4];
    let x_off = (cw - w) / 2;
    let bx = (cw - bar.width()) / 2;
    let srgb = crate::colormap::Srgb8::get();
    canvas.par_chunks_mut(cw as usize * 4).enumerate().for_each(|(y, row)| {
        let y = y as u32;
        if y < h {
            for i in 0..w {
                let k = (y / zoom) as usize * maps.width + (i / zoom) as usize;
                let px = match color(k) {
                    Some(c) => [srgb.encode(c.x), srgb.encode(c.y), srgb.encode(c.z), 255],
                    None => [0, 0, 0, 0],
                };
                let at = (i + x_off) as usize * 4;
                row[at..at + 4].copy_from_slice(&px);
            }
        } else {
            for x in 0..bar.width() {
                let p = bar.get_pixel(x, y - h);
                let at = (x + bx) as usize * 4;
                row[at..at + 4].copy_from_slice(&[p[0], p[1], p[2], 255]);
            }
        }
    });
    crate::output::write_rgba8(path, &canvas, cw, total_h, None)
}

/// Writes `shape_index.png`, `curvedness.png` (colour maps with colour bars; C mapped
/// over `c_range`, default [`curvedness_range`]) and `shape_index.exr`, `curvedness.exr`
/// (raw values: S NaN on flats, C -inf on flats, both NaN off the surface) into `dir`.
pub fn write_outputs(maps: &ShapeMaps, dir: &Path, c_range: Option<(f32, f32)>) -> Result<ShapeImages> {
    let c_range = c_range.or_else(|| curvedness_range(maps)).unwrap_or((-1.0, 1.0));
    let s_map = ColorMap::named("shape_index").expect("built-in map");
    let c_map = ColorMap::named("curvedness").expect("built-in map");
    let bar_w = (maps.width as u32).clamp(480, 1600);
    let s_ticks: Vec<(f32, String)> = [
        (-1.0, "-1 cup"),
        (-0.5, "-0.5 rut"),
        (0.0, "0 saddle"),
        (0.5, "0.5 ridge"),
        (1.0, "+1 cap"),
    ]
    .iter()
    .map(|(v, l)| (*v, l.to_string()))
    .collect();
    let s_bar = color_bar(
        bar_w,
        "shape index S",
        &s_map,
        (-1.0, 1.0),
        &s_ticks,
        &[("flat", Vec3::ZERO)],
    )?;
    let c_ticks: Vec<(f32, String)> = (0..=4)
        .map(|k| {
            let v = c_range.0 + (c_range.1 - c_range.0) * k as f32 / 4.0;
            (v, format!("{v:.2}"))
        })
        .collect();
    let c_bar = color_bar(
        bar_w,
        "curvedness C = (2/pi) ln(rms curvature)",
        &c_map,
        c_range,
        &c_ticks,
        &[("flat", Vec3::ZERO)],
    )?;
    let files = vec![
        dir.join("shape_index.png"),
        dir.join("curvedness.png"),
        dir.join("shape_index.exr"),
        dir.join("curvedness.exr"),
    ];
    // off the surface (transparent) both are NaN; a flat point has S NaN but C -inf
    let on_surface = |k: usize| !maps.curvedness[k].is_nan();
    // the PNGs (each deflated on every core) beside the EXRs
    let (pngs, exrs) = rayon::join(
        || {
            write_png_with_bar(
                &files[0],
                maps,
                |k| on_surface(k).then(|| shape_index_color(&s_map, maps.shape_index[k])),
                s_bar,
            )?;
            write_png_with_bar(
                &files[1],
                maps,
                |k| on_surface(k).then(|| curvedness_color(&c_map, maps.curvedness[k], c_range)),
                c_bar,
            )
        },
        || {
            write_exr(&files[2], maps.width, maps.height, &maps.shape_index, "shape_index")?;
            write_exr(&files[3], maps.width, maps.height, &maps.curvedness, "curvedness")
        },
    );
    pngs?;
    exrs?;
    Ok(ShapeImages { c_range, files })
}
