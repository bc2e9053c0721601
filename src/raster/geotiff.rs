//! GeoTIFF elevation rasters through the `tiff` crate, with a chunk-level fallback for
//! files it fails on (docs/design.md §11: small LZW tiles).

use std::io::Cursor;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::tiff_chunks::{self, ChunkLayout, ChunkSource, SampleKind};
use super::{
    check_cell_cap, check_size, level, pixel_window, GeoKeys, GeoRef, Holes, Raster, ReadOptions, MAX_RASTER_CELLS,
};
use crate::error::{Error, Result};

const GT_MODEL_TYPE: u16 = 1024;
const GT_RASTER_TYPE: u16 = 1025;
const PROJ_LINEAR_UNITS: u16 = 3076;
const PROJECTED_CS_TYPE: u16 = 3072;

/// EPSG codes of Web (pseudo-)Mercator.
const WEB_MERCATOR: [u64; 3] = [3857, 3785, 900913];

/// Reads a single-band GeoTIFF held in `bytes` (read from `path`).
pub(super) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid TIFF: {e}"));
    let dec = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?;
    read_from(path, dec, &ChunkSource::Memory(bytes), opts)
}

/// Reads a single-band GeoTIFF from the open `file` of `len` bytes, its chunks read at
/// their offsets as they are decoded.
pub(super) fn read_file(path: &Path, file: &std::fs::File, len: u64, opts: &ReadOptions) -> Result<Raster> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid TIFF: {e}"));
    let reader = std::io::BufReader::with_capacity(64 * 1024, file);
    let dec = Decoder::new(reader).map_err(tiff_err)?;
    read_from(path, dec, &ChunkSource::File(file, len), opts)
}

/// The smallest decoding buffer the TIFF decoder is given, bytes, whatever the memory
/// budget: tag tables and single chunks fit; a budget below it is reported by the cell
/// check, naming the budget, not blamed on the file.
const MIN_DECODER_BUFFER: usize = 64 << 20;

fn read_from<R: std::io::Read + std::io::Seek>(
    path: &Path,
    dec: Decoder<R>,
    src: &ChunkSource,
    opts: &ReadOptions,
) -> Result<Raster> {
    let tiff_err = |e: tiff::TiffError| {
        match e {
        // the decoder's own buffer cap: a chunk or tag the file declares past it
        tiff::TiffError::LimitsExceeded => Error::input(
            path,
            "invalid TIFF: a strip, tile or tag declares more bytes than a decoder buffer may hold (the file claims sizes past what such a raster needs)",
        ),
        e => Error::input(path, format!("invalid TIFF: {e}")),
    }
    };
    let mut limits = Limits::default();
    // the memory budget is checked against the cells before they are read
    // (`check_size`, naming the budget); the decoder's buffers are capped at it too, but
    // never below what a tag table or one chunk of any valid raster needs
    limits.decoding_buffer_size = (opts.max_bytes.unwrap_or_else(|| crate::budget::budget(None)) as usize)
        .clamp(MIN_DECODER_BUFFER, MAX_RASTER_CELLS * 8);
    limits.intermediate_buffer_size = 512 * 1024 * 1024;
    limits.ifd_value_size = 64 * 1024 * 1024;
    let mut dec = dec.with_limits(limits);
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    let (width, height) = (w as usize, h as usize);
    // the file's size before the level's: the decoder's chunk tables follow it
    check_cell_cap(path, width, height)?;
    let mut layout = chunk_layout(&mut dec, width, height).map_err(tiff_err)?;
    let spp = layout.samples_per_pixel.max(1);
    let geokeys = read_geokeys(&mut dec, path)?;
    let georef = read_georef(&mut dec, path, geokeys.as_ref())?;
    // the full-resolution cells the window touches (all without one), the level its
    // size asks for, and that level's cells over it
    let (cols, rows) = match opts.window {
        Some(w) => pixel_window(path, georef.as_ref(), (width, height), w)?,
        None => (0..width, 0..height),
    };
    let factor = 1usize << opts.level.choose(cols.len(), rows.len());
    let lcols = cols.start / factor..cols.end.div_ceil(factor);
    let lrows = rows.start / factor..rows.end.div_ceil(factor);
    check_size(path, lcols.len(), lrows.len(), opts)?;
    let nodata = match dec.find_tag(Tag::GdalNodata).map_err(tiff_err)? {
        Some(v) => {
            let s = v.into_string().map_err(tiff_err)?;
            let s = s.trim_matches(|c: char| c == '\0' || c.is_whitespace());
            if s.eq_ignore_ascii_case("nan") || s.is_empty() {
                None
            } else {
                Some(
                    s.parse::<f64>()
                        .map_err(|_| Error::input(path, format!("GDAL_NODATA tag is not a number: {s:?}")))?,
                )
            }
        }
        None => None,
    };
    let holes = Holes::new(nodata).and(opts.nodata);
    let mask = |cells: &mut [f32]| holes.mask(cells);
    layout.holes_f64 = holes.clone();
    let layout = layout;
    // The file's own reduced-resolution images (overviews), coarsest first that is no
    // coarser than the level asked for.
    let overview = if factor > 1 {
        find_overview(&mut dec, width, height, factor)
    } else {
        None
    };

    // drape's chunk decoder reads the first band (the elevation or data band), decoding
    // the chunks on every core and reducing them to the level as they come; a file it
    // cannot read (a compression it lacks) goes to the tiff crate, one core, whole.
    // Separate planes stop after the first plane.
    // With a window, only the chunks under it (of the image or of the overview, `scale`
    // full-resolution cells a pixel), reduced by `f`; the decoded cells' full-resolution
    // origin with them.
    let windowed = opts.window.is_some();
    let decode_in = |l: &ChunkLayout, f: usize, scale: usize, mask: &(dyn Fn(&mut [f32]) + Sync)| {
        if !windowed {
            return tiff_chunks::decode(src, l, &mask, f).map(|d| (d, (0, 0)));
        }
        let c = cols.start / scale..cols.end.div_ceil(scale);
        let r = rows.start / scale..rows.end.div_ceil(scale);
        let (sub, (x0, y0)) = l.window(c, r, f).ok_or("the window misses the image")?;
        tiff_chunks::decode(src, &sub, &mask, f).map(|d| (d, (x0 * scale, y0 * scale)))
    };
    // 64-bit floats past single precision (1e300, 1e-300) are decoded again in the
    // power-of-ten unit their largest magnitude picks, the nodata values with them
    let unit = std::cell::Cell::new(1.0f64);
    let decode = |l: &ChunkLayout, f: usize, scale: usize| -> std::result::Result<_, String> {
        let first = decode_in(l, f, scale, &mask)?;
        let max = f64::from_bits(l.f64_max_abs.load(std::sync::atomic::Ordering::Relaxed));
        let u = super::narrowing_unit(max);
        if l.kind != tiff_chunks::SampleKind::Float || l.bits != 64 || u == 1.0 {
            return Ok(first);
        }
        drop(first);
        unit.set(u);
        // the holes NaN as they are narrowed: only NaN is left to mask
        let l = ChunkLayout {
            value_scale: 1.0 / u,
            ..l.clone()
        };
        decode_in(&l, f, scale, &|cells: &mut [f32]| Holes::default().mask(cells))
    };
    let (decoded, origin) = match overview {
        Some((ov_layout, ov_factor)) => decode(&ov_layout, factor / ov_factor, ov_factor)
            .map_err(|m| Error::input(path, format!("overview 1/{ov_factor}: {m}")))?,
        None if spp > 1 && layout.planar == 2 => decode(&layout, factor, 1).map_err(|m| Error::input(path, m))?,
        None => match decode(&layout, factor, 1) {
            Ok(d) => d,
            Err(chunk_msg) => {
                check_size(path, width, height, opts)?;
                let values = match dec.read_image() {
                    Ok(result) => {
                        let (all, u) = decoding_to_f32(result, &holes).ok_or_else(|| {
                            Error::input(path, "unsupported TIFF sample type (need 8-64 bit integer or float)")
                        })?;
                        unit.set(u);
                        if spp > 1 {
                            all.into_iter().step_by(spp).collect()
                        } else {
                            all
                        }
                    }
                    Err(first) => {
                        return Err(Error::input(
                            path,
                            format!("cannot decode TIFF image data: {first} ({chunk_msg})"),
                        ))
                    }
                };
                if values.len() != width * height {
                    return Err(Error::input(
                        path,
                        format!(
                            "TIFF holds {} samples, expected {} for {width} x {height}",
                            values.len(),
                            width * height
                        ),
                    ));
                }
                // narrowed 64-bit values have their holes NaN already
                let none = Holes::default();
                let in_unit = if unit.get() == 1.0 { &holes } else { &none };
                let values = values
                    .into_iter()
                    .map(|v| if in_unit.is_hole(v) { f32::NAN } else { v })
                    .collect::<Vec<_>>();
                let (w, h, values) = level::reduce(&values, width, height, factor);
                let d = tiff_chunks::Decoded {
                    width: w,
                    height: h,
                    values,
                };
                (d, (0, 0))
            }
        },
    };
    // the window's level cells out of the decoded ones (which start at `origin`)
    let (ox, oy) = (origin.0 / factor, origin.1 / factor);
    let lc = lcols.start - ox..(lcols.end - ox).min(decoded.width);
    let lr = lrows.start - oy..(lrows.end - oy).min(decoded.height);
    let values = if windowed {
        super::crop(&decoded.values, decoded.width, lc.clone(), lr.clone())
    } else {
        decoded.values
    };
    let (level_w, level_h) = level::size(width, height, factor);
    Ok(Raster {
        file_size: (width, height),
        file_georef: georef,
        prj: None,
        unit: unit.get(),
        georef: georef.map(|g| {
            let l = g.for_level(width, height, level_w, level_h);
            GeoRef {
                west: l.west + lcols.start as f64 * l.dx,
                north: l.north - lrows.start as f64 * l.dy,
                ..l
            }
        }),
        width: lc.len(),
        height: lr.len(),
        values,
        geokeys,
        factor,
        full_size: (
            (lcols.end * factor).min(width) - lcols.start * factor,
            (lrows.end * factor).min(height) - lrows.start * factor,
        ),
    })
}

/// The overview (reduced-resolution image after the first directory, NewSubfileType bit
/// 0) whose factor (full width / its width, a power of two) is the largest that divides
/// `factor`, with that factor; `None` when the file has none that fits or its
/// directories cannot be read.
fn find_overview<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    width: usize,
    height: usize,
    factor: usize,
) -> Option<(ChunkLayout, usize)> {
    let mut best: Option<(ChunkLayout, usize)> = None;
    // at most 32 directories: hostile chains end here
    for _ in 0..32 {
        if !dec.more_images() || dec.next_image().is_err() {
            break;
        }
        let subfile = dec
            .find_tag_unsigned::<u32>(Tag::NewSubfileType)
            .ok()
            .flatten()
            .unwrap_or(0);
        let Ok((w, h)) = dec.dimensions() else { break };
        let (w, h) = (w as usize, h as usize);
        if subfile & 1 == 0 || w == 0 || h == 0 || w >= width {
            continue;
        }
        let f = (width as f64 / w as f64).round() as usize;
        if !f.is_power_of_two() || f > factor || level::size(width, height, f) != (w, h) {
            continue;
        }
        if best.as_ref().is_some_and(|b| b.1 >= f) {
            continue;
        }
        if let Ok(l) = chunk_layout(dec, w, h) {
            best = Some((l, f));
        }
    }
    best
}

/// The CRS keys, kept as they are for writing; `None` without a GeoKeyDirectory.
fn read_geokeys<R: std::io::Read + std::io::Seek>(dec: &mut Decoder<R>, path: &Path) -> Result<Option<GeoKeys>> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid GeoTIFF tag: {e}"));
    let Some(dir) = dec.find_tag(Tag::GeoKeyDirectoryTag).map_err(tiff_err)? else {
        return Ok(None);
    };
    let directory: Vec<u16> = dir
        .into_u64_vec()
        .map_err(tiff_err)?
        .into_iter()
        .map(|v| v as u16)
        .collect();
    let doubles = match dec.find_tag(Tag::GeoDoubleParamsTag).map_err(tiff_err)? {
        Some(v) => v.into_f64_vec().map_err(tiff_err)?,
        None => Vec::new(),
    };
    let ascii = match dec.find_tag(Tag::GeoAsciiParamsTag).map_err(tiff_err)? {
        Some(v) => Some(v.into_string().map_err(tiff_err)?),
        None => None,
    };
    let mut keys = GeoKeys {
        directory,
        doubles,
        ascii,
        unit_m: 1.0,
    };
    let geographic = keys.key(GT_MODEL_TYPE) == Some(2);
    keys.unit_m = match keys.key(PROJ_LINEAR_UNITS) {
        Some(9002) if !geographic => 0.3048,
        Some(9003) if !geographic => 1200.0 / 3937.0,
        _ => 1.0,
    };
    Ok(Some(keys))
}

/// Reads the tags that describe how the image data is chunked and encoded.
pub(super) fn chunk_layout<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    width: usize,
    height: usize,
) -> tiff::TiffResult<ChunkLayout> {
    let u = |dec: &mut Decoder<R>, tag: Tag, default: u64| -> tiff::TiffResult<u64> {
        Ok(dec.find_tag_unsigned::<u64>(tag)?.unwrap_or(default))
    };
    let samples_per_pixel = u(dec, Tag::SamplesPerPixel, 1)? as usize;
    let bits = match dec.find_tag(Tag::BitsPerSample)? {
        Some(v) => v.into_u64_vec()?.first().copied().unwrap_or(1),
        None => 1,
    } as usize;
    let sample_format = match dec.find_tag(Tag::SampleFormat)? {
        Some(v) => v.into_u64_vec()?.first().copied().unwrap_or(1),
        None => 1,
    };
    let kind = match sample_format {
        2 => SampleKind::Int,
        3 => SampleKind::Float,
        _ => SampleKind::Uint,
    };
    let compression = u(dec, Tag::Compression, 1)? as u16;
    let predictor = u(dec, Tag::Predictor, 1)? as u16;
    let planar = u(dec, Tag::PlanarConfiguration, 1)? as u16;
    let tile_w = dec.find_tag_unsigned::<u64>(Tag::TileWidth)?;
    let tile_h = dec.find_tag_unsigned::<u64>(Tag::TileLength)?;
    let tiled = tile_w.is_some() && tile_h.is_some();
    let (chunk_w, chunk_h, offsets, counts) = match (tile_w, tile_h) {
        (Some(tw), Some(th)) => (
            tw as usize,
            th as usize,
            dec.get_tag(Tag::TileOffsets)?.into_u64_vec()?,
            dec.get_tag(Tag::TileByteCounts)?.into_u64_vec()?,
        ),
        _ => {
            let rps = u(dec, Tag::RowsPerStrip, height as u64)?.min(height as u64) as usize;
            (
                width,
                rps.max(1),
                dec.get_tag(Tag::StripOffsets)?.into_u64_vec()?,
                dec.get_tag(Tag::StripByteCounts)?.into_u64_vec()?,
            )
        }
    };
    Ok(ChunkLayout {
        width,
        height,
        chunk_width: chunk_w,
        chunk_height: chunk_h,
        bits,
        kind,
        samples_per_pixel,
        planar,
        tiled,
        compression,
        predictor,
        big_endian: dec.byte_order() == tiff::tags::ByteOrder::BigEndian,
        value_scale: 1.0,
        f64_max_abs: Default::default(),
        holes_f64: Default::default(),
        offsets,
        byte_counts: counts,
    })
}

/// The georeference from the model tags, read with the CRS keys `keys` ([`read_geokeys`]).
fn read_georef<R: std::io::Read + std::io::Seek>(
    dec: &mut Decoder<R>,
    path: &Path,
    keys: Option<&GeoKeys>,
) -> Result<Option<GeoRef>> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid GeoTIFF tag: {e}"));
    let geokey = |id: u16| keys.and_then(|k| k.key(id));
    let geographic = geokey(GT_MODEL_TYPE) == Some(2);
    let pixel_is_point = geokey(GT_RASTER_TYPE) == Some(2);
    // feet only for projected CRSs (GeoKeys::unit_m); a geographic CRS's cells stay degrees
    let unit_m = keys.map_or(1.0, |k| k.unit_m);

    let scale = dec.find_tag(Tag::ModelPixelScaleTag).map_err(tiff_err)?;
    let tie = dec.find_tag(Tag::ModelTiepointTag).map_err(tiff_err)?;
    let transform = dec.find_tag(Tag::ModelTransformationTag).map_err(tiff_err)?;
    let (mut west, mut north, dx, dy) = match (scale, tie, transform) {
        (Some(s), Some(t), _) => {
            let s = s.into_f64_vec().map_err(tiff_err)?;
            let t = t.into_f64_vec().map_err(tiff_err)?;
            if s.len() < 2 || t.len() < 6 {
                return Err(Error::input(path, "ModelPixelScale/ModelTiepoint tags are too short"));
            }
            (t[3] - t[0] * s[0], t[4] + t[1] * s[1], s[0], s[1])
        }
        (_, _, Some(m)) => {
            let m = m.into_f64_vec().map_err(tiff_err)?;
            if m.len() < 16 {
                return Err(Error::input(path, "ModelTransformation tag is too short"));
            }
            if m[1].abs() > 1e-12 || m[4].abs() > 1e-12 {
                return Err(Error::input(
                    path,
                    "rotated GeoTIFF (ModelTransformation with shear) is not supported; warp it north-up first",
                ));
            }
            (m[3], m[7], m[0], -m[5])
        }
        _ => return Ok(None),
    };
    if !(dx.is_finite() && dy.is_finite() && dx > 0.0 && dy > 0.0 && west.is_finite() && north.is_finite()) {
        return Err(Error::input(
            path,
            format!("GeoTIFF cell size must be positive and finite (got {dx} x {dy})"),
        ));
    }
    if pixel_is_point {
        west -= dx / 2.0;
        north += dy / 2.0;
    }
    let (dx, dy, west, north) = if geographic {
        (dx, dy, west, north)
    } else {
        (dx * unit_m, dy * unit_m, west * unit_m, north * unit_m)
    };
    // Web Mercator "metres" are ground metres / cos(latitude): scale at the centre.
    let ground_scale = if !geographic && geokey(PROJECTED_CS_TYPE).is_some_and(|c| WEB_MERCATOR.contains(&(c as u64))) {
        let h = dec.dimensions().map(|d| d.1 as f64).unwrap_or(0.0);
        let y = north - dy * h / 2.0;
        let lat = (y / 6_378_137.0).sinh().atan();
        lat.cos()
    } else {
        1.0
    };
    Ok(Some(GeoRef {
        west,
        north,
        dx,
        dy,
        geographic,
        ground_scale,
    }))
}

/// Converts any numeric decoding result to `f32` cells, and the unit they are in (1 but
/// for 64-bit floats past single precision: [`super::narrow_f64`]).
fn decoding_to_f32(result: DecodingResult, holes: &Holes) -> Option<(Vec<f32>, f64)> {
    let cells = match result {
        DecodingResult::U8(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U16(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U32(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I8(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I16(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I32(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::F32(v) => v,
        DecodingResult::F64(v) => return Some(super::narrow_f64(&v, holes)),
        DecodingResult::F16(v) => v.into_iter().map(f32::from).collect(),
    };
    Some((cells, 1.0))
}

/// Decodes the image data of a TIFF in memory with drape's own chunk decoder, bypassing
/// the `tiff` crate's image reader (used as a fallback and to cross-check it in tests).
pub fn decode_with_chunk_reader(path: &Path, bytes: &[u8]) -> Result<Vec<f32>> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid TIFF: {e}"));
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?;
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    check_size(path, w as usize, h as usize, &ReadOptions::default())?;
    let layout = chunk_layout(&mut dec, w as usize, h as usize).map_err(tiff_err)?;
    tiff_chunks::decode(&ChunkSource::Memory(bytes), &layout, &|_: &mut [f32]| {}, 1)
        .map(|d| d.values)
        .map_err(|m| Error::input(path, m))
}
