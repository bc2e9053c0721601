//! Shape-analysis files: S and C as colour-mapped PNGs with a colour bar (the seed's maps,
//! docs/design.md §6), as raw single-channel float EXRs (NaN / -inf kept), and on a
//! georeferenced DEM as float Cloud-Optimized GeoTIFFs in its CRS.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use glam::Vec3;

use super::maps::ShapeMaps;
use crate::canvas::color_bar;
use crate::colormap::ColorMap;
use crate::raster::cog::CogWriter;
use crate::raster::tiff_writer::{GeoTags, SampleType};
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
    let c = &maps.curvedness;
    let n = c.par_iter().filter(|v| v.is_finite()).count();
    if n == 0 {
        return None;
    }
    let rank = |q: f64| ((n - 1) as f64 * q).round() as usize;
    let [lo, hi] = order_statistics(c, [rank(0.01), rank(0.99)]);
    Some(if hi > lo { (lo, hi) } else { (lo - 0.5, lo + 0.5) })
}

/// An f32's position in the total order of the values, as a u32 (order-preserving).
#[inline]
fn order_key(v: f32) -> u32 {
    let b = v.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 1 << 31
    }
}

/// The `ranks[q]`-th smallest (from 0) of the finite values of `values`, which has more
/// than each rank: one histogram of the values' top 16 key bits on every core finds the
/// bucket each lies in, then a selection among that bucket's values alone (exact: what a
/// selection over all of them gives, without copying or sorting them).
fn order_statistics<const Q: usize>(values: &[f32], ranks: [usize; Q]) -> [f32; Q] {
    const BUCKETS: usize = 1 << 16;
    // one histogram a piece, a few pieces a core, summed; four interleaved counters per
    // bucket, so runs of equal values do not wait on one counter
    let piece = values.len().div_ceil(2 * rayon::current_num_threads()).max(1);
    let histograms: Vec<Vec<u32>> = values
        .par_chunks(piece)
        .map(|chunk| {
            let mut h = vec![0u32; 4 * BUCKETS];
            for (q, v) in chunk.iter().enumerate().filter(|(_, v)| v.is_finite()) {
                h[((order_key(*v) >> 16) as usize) << 2 | (q & 3)] += 1;
            }
            h
        })
        .collect();
    let count = |b: usize| -> usize {
        histograms
            .iter()
            .map(|h| h[b << 2..(b + 1) << 2].iter().sum::<u32>() as usize)
            .sum()
    };
    let mut found = [(0usize, 0usize); Q];
    let (mut below, mut bucket) = (0usize, 0usize);
    for (q, &k) in ranks.iter().enumerate() {
        // ranks in any order: restart the walk when one is below the last
        if k < below {
            (below, bucket) = (0, 0);
        }
        let mut c = count(bucket);
        while below + c <= k {
            below += c;
            bucket += 1;
            c = count(bucket);
        }
        found[q] = (bucket, k - below);
    }
    let mut inside: Vec<Vec<f32>> = vec![Vec::new(); Q];
    let picked: Vec<(usize, f32)> = values
        .par_iter()
        .filter(|v| v.is_finite())
        .filter_map(|v| {
            let b = (order_key(*v) >> 16) as usize;
            found.iter().position(|f| f.0 == b).map(|q| (q, *v))
        })
        .collect();
    for (q, v) in picked {
        inside[q].push(v);
    }
    let mut out = [0.0f32; Q];
    for q in 0..Q {
        // two ranks in one bucket: the values went to the first of them
        let src = found.iter().position(|f| f.0 == found[q].0).unwrap_or(q);
        let mut vals = inside[src].clone();
        out[q] = *vals.select_nth_unstable_by(found[q].1, f32::total_cmp).1;
    }
    out
}

/// Where shape index `s` falls on its colour map, 0..1: `0.5 (s + 1)`; NaN for a flat
/// point (S NaN: no shape), drawn black.
pub fn shape_index_position(s: f32) -> f32 {
    0.5 * (s + 1.0)
}

/// Where curvedness `c` falls on its colour map over `range` (0 and 1 at its ends); NaN
/// for a flat point (C -inf), drawn black.
pub fn curvedness_position(c: f32, range: (f32, f32)) -> f32 {
    if c == f32::NEG_INFINITY {
        f32::NAN
    } else {
        (c - range.0) / (range.1 - range.0)
    }
}

/// The palette of a colour-mapped PNG: entry 0 transparent (off the surface), then
/// [`MapPalette::GREYS`] greys from black (flat points, the colour bar's frame and text)
/// to white, then the colour map at [`MapPalette::RAMP`] evenly spaced points of 0..1.
/// One byte a texel instead of four: a quarter of the bytes to deflate, and a quarter of
/// the file; the map's steps (1/238 of its range) are finer than its colours change.
struct MapPalette {
    colors: Vec<[u8; 3]>,
}

impl MapPalette {
    /// Greys, black to white.
    const GREYS: usize = 16;
    /// The first colour-map entry.
    const RAMP0: usize = 1 + Self::GREYS;
    /// Colour-map entries.
    const RAMP: usize = 256 - Self::RAMP0;
    /// The index of black.
    const BLACK: u8 = 1;
    /// The index of white, the last grey.
    const WHITE: u8 = Self::BLACK + Self::GREYS as u8 - 1;

    fn new(map: &ColorMap) -> MapPalette {
        let srgb = crate::colormap::Srgb8::get();
        let mut colors = vec![[0u8; 3]];
        colors.extend((0..Self::GREYS).map(|g| [(g * 255 / (Self::GREYS - 1)) as u8; 3]));
        colors.extend((0..Self::RAMP).map(|q| {
            let c = map.eval(q as f32 / (Self::RAMP - 1) as f32);
            [srgb.encode(c.x), srgb.encode(c.y), srgb.encode(c.z)]
        }));
        MapPalette { colors }
    }

    /// The entry of the map's colour at `t` (clamped to 0..1; the nearest entry).
    #[inline]
    fn at(&self, t: f32) -> u8 {
        (Self::RAMP0 + (t.clamp(0.0, 1.0) * (Self::RAMP - 1) as f32 + 0.5) as usize) as u8
    }

    /// The entry nearest an sRGB8 colour of the colour bar: the nearest grey for greys,
    /// else the nearest colour-map entry.
    fn nearest(&self, [r, g, b]: [u8; 3]) -> u8 {
        if r == g && g == b {
            let step = 255.0 / (Self::GREYS - 1) as f32;
            return Self::BLACK + (r as f32 / step).round() as u8;
        }
        let d = |c: &[u8; 3]| {
            let (dr, dg, db) = (c[0] as i32 - r as i32, c[1] as i32 - g as i32, c[2] as i32 - b as i32);
            dr * dr + dg * dg + db * db
        };
        let ramp = &self.colors[Self::RAMP0..];
        let best = (0..ramp.len()).min_by_key(|&q| d(&ramp[q])).unwrap_or(0);
        (Self::RAMP0 + best) as u8
    }
}

/// Stacks the colour-mapped field (`entry(texel index)`, a [`MapPalette`] index; 0, off
/// the surface, is transparent) over a colour bar and writes it as a palette PNG. Grids
/// narrower than the bar are enlarged by a whole factor (nearest texel), so a small DEM's
/// map is not a postage stamp; the EXRs keep the grid.
fn write_png_with_bar(
    path: &Path,
    maps: &ShapeMaps,
    palette: &MapPalette,
    entry: impl Fn(usize) -> u8 + Sync,
    bar: image::RgbImage,
) -> Result<()> {
    let zoom = bar.width().div_ceil(maps.width as u32).clamp(1, 16);
    let (w, h) = (maps.width as u32 * zoom, maps.height as u32 * zoom);
    let cw = w.max(bar.width());
    let total_h = h + bar.height();
    // the bar's colours to entries, once each
    let mut bar_entries = std::collections::HashMap::new();
    let bar_idx: Vec<u8> = bar
        .pixels()
        .map(|p| *bar_entries.entry(p.0).or_insert_with(|| palette.nearest(p.0)))
        .collect();
    // white, then the map's rows and the bar's, row by row on every core
    let mut canvas = vec![MapPalette::WHITE; cw as usize * total_h as usize];
    let x_off = (cw - w) / 2;
    let bx = (cw - bar.width()) / 2;
    canvas.par_chunks_mut(cw as usize).enumerate().for_each(|(y, row)| {
        let y = y as u32;
        if y < h {
            let base = (y / zoom) as usize * maps.width;
            for (i, px) in row[x_off as usize..(x_off + w) as usize].iter_mut().enumerate() {
                *px = entry(base + i / zoom as usize);
            }
        } else {
            let bw = bar.width() as usize;
            let src = &bar_idx[(y - h) as usize * bw..][..bw];
            row[bx as usize..bx as usize + bw].copy_from_slice(src);
        }
    });
    crate::output::write_indexed8(path, &canvas, (cw, total_h), &palette.colors, &[0])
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
    );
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
    );
    let files = vec![
        dir.join("shape_index.png"),
        dir.join("curvedness.png"),
        dir.join("shape_index.exr"),
        dir.join("curvedness.exr"),
    ];
    // off the surface (transparent) both are NaN; a flat point has S NaN but C -inf
    let on_surface = |k: usize| !maps.curvedness[k].is_nan();
    let (s_pal, c_pal) = (MapPalette::new(&s_map), MapPalette::new(&c_map));
    // transparent off the surface; black on flat points
    let entry = |pal: &MapPalette, k: usize, t: f32| match t {
        _ if !on_surface(k) => 0,
        t if t.is_nan() => MapPalette::BLACK,
        t => pal.at(t),
    };
    let s_entry = |k: usize| entry(&s_pal, k, shape_index_position(maps.shape_index[k]));
    let c_entry = |k: usize| entry(&c_pal, k, curvedness_position(maps.curvedness[k], c_range));
    // the PNGs (each deflated on every core) beside the EXRs
    let (pngs, exrs) = rayon::join(
        || -> Result<()> {
            write_png_with_bar(&files[0], maps, &s_pal, s_entry, s_bar)?;
            write_png_with_bar(&files[1], maps, &c_pal, c_entry, c_bar)
        },
        || -> Result<()> {
            let size = (maps.width, maps.height);
            crate::output::write_exr_y(&files[2], size, "shape_index", &maps.shape_index)?;
            crate::output::write_exr_y(&files[3], size, "curvedness", &maps.curvedness)
        },
    );
    pngs?;
    exrs?;
    Ok(ShapeImages { c_range, files })
}

/// Writes `shape_index.tif` and `curvedness.tif` into `dir`: float32 Cloud-Optimized
/// GeoTIFFs of S (-1..1) and C (dimensionless, (2/π) ln of the rms curvature in 1/m) on
/// the analysis grid, georeferenced by `tags` (the DEM's CRS), NaN (GDAL_NODATA `nan`)
/// on flat points and off the surface, as GIS tools expect of one variable a band; the
/// EXRs keep C's -inf on flats. Returns the files written.
pub fn write_geotiffs(maps: &ShapeMaps, tags: &GeoTags, dir: &Path) -> Result<Vec<PathBuf>> {
    let finite = |v: &[f32]| -> Vec<f32> {
        v.par_iter()
            .map(|&x| if x.is_finite() { x } else { f32::NAN })
            .collect()
    };
    let bands = [
        (dir.join("shape_index.tif"), finite(&maps.shape_index)),
        (dir.join("curvedness.tif"), finite(&maps.curvedness)),
    ];
    let size = (maps.width, maps.height);
    for (path, values) in &bands {
        crate::output::write_atomic(path, |tmp| {
            let tiff_err = |e: String| Error::input(path, format!("cannot write GeoTIFF: {e}"));
            let file = std::io::BufWriter::new(std::fs::File::create(tmp).map_err(|e| Error::io(path, e))?);
            let mut tif = CogWriter::new(size, (1, SampleType::F32), false, Some(tags))
                .with_nodata("nan")
                .spill_to(crate::output::folder_of(tmp))
                .map_err(|e| Error::io(path, e))?;
            // little-endian on every target drape builds for
            tif.write_rows(bytemuck::cast_slice(values)).map_err(tiff_err)?;
            tif.finish(file).map_err(tiff_err)?;
            Ok(())
        })?;
    }
    Ok(bands.into_iter().map(|(p, _)| p).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_statistics_are_those_of_a_sort() {
        let mut values: Vec<f32> = (0..200_003u32)
            .map(|i| ((i.wrapping_mul(2_654_435_761) >> 8) as f32 / 65536.0 - 128.0) * 1e-3)
            .collect();
        // flats, holes and repeats, which the statistics skip or count
        values[5] = f32::NEG_INFINITY;
        values[77] = f32::NAN;
        values[9..300].fill(0.25);
        let mut sorted: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
        sorted.sort_by(f32::total_cmp);
        let ranks = [2000, 0, 1, 100_000, 100_001, sorted.len() - 1];
        let got = order_statistics(&values, ranks);
        for (k, v) in ranks.iter().zip(got) {
            assert_eq!(v.to_bits(), sorted[*k].to_bits(), "rank {k}");
        }
    }
}
