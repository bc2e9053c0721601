//! Shape-analysis files: S and C as colour-mapped PNGs with a colour bar (the seed's maps,
//! docs/design.md §6) and as raw single-channel float EXRs (NaN / -inf kept).

use std::path::{Path, PathBuf};

use glam::Vec3;

use super::maps::ShapeMaps;
use crate::chart::color_bar;
use crate::colormap::ColorMap;
use crate::{Error, Result};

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
    c.sort_by(f32::total_cmp);
    let at = |q: f64| c[((c.len() - 1) as f64 * q).round() as usize];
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
    color: impl Fn(usize) -> Option<Vec3>,
    bar: image::RgbImage,
) -> Result<()> {
    let zoom = bar.width().div_ceil(maps.width as u32).clamp(1, 16);
    let (w, h) = (maps.width as u32 * zoom, maps.height as u32 * zoom);
    let cw = w.max(bar.width());
    let mut canvas = image::RgbaImage::from_pixel(cw, h + bar.height(), image::Rgba([255, 255, 255, 255]));
    let x_off = (cw - w) / 2;
    let q = crate::colormap::srgb8;
    for j in 0..h {
        for i in 0..w {
            let k = (j / zoom) as usize * maps.width + (i / zoom) as usize;
            let px = match color(k) {
                Some(c) => image::Rgba([q(c.x), q(c.y), q(c.z), 255]),
                None => image::Rgba([0, 0, 0, 0]),
            };
            canvas.put_pixel(i + x_off, j, px);
        }
    }
    let bx = (cw - bar.width()) / 2;
    for (x, y, p) in bar.enumerate_pixels() {
        canvas.put_pixel(x + bx, y + h, image::Rgba([p[0], p[1], p[2], 255]));
    }
    crate::output::write_atomic(path, |tmp| {
        canvas
            .save_with_format(tmp, image::ImageFormat::Png)
            .map_err(|e| Error::input(path, format!("cannot write PNG: {e}")))
    })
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
    )?;
    write_exr(&files[2], maps.width, maps.height, &maps.shape_index, "shape_index")?;
    write_exr(&files[3], maps.width, maps.height, &maps.curvedness, "curvedness")?;
    Ok(ShapeImages { c_range, files })
}
