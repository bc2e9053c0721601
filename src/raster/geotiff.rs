//! GeoTIFF elevation rasters through the `tiff` crate, with a chunk-level fallback for
//! files it fails on (docs/design.md §11: small LZW tiles).

use std::io::Cursor;
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::tags::Tag;

use super::tiff_chunks::{self, ChunkLayout, SampleKind};
use super::{check_size, mask_nodata, GeoKeys, GeoRef, Raster, ReadOptions, MAX_RASTER_CELLS};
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
    let mut limits = Limits::default();
    limits.decoding_buffer_size =
        (opts.max_bytes.unwrap_or_else(|| crate::budget::budget(None)) as usize).min(MAX_RASTER_CELLS * 8);
    limits.intermediate_buffer_size = 512 * 1024 * 1024;
    limits.ifd_value_size = 64 * 1024 * 1024;
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?.with_limits(limits);
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    let (width, height) = (w as usize, h as usize);
    check_size(path, width, height, opts)?;

    let layout = chunk_layout(&mut dec, width, height).map_err(tiff_err)?;
    let spp = layout.samples_per_pixel.max(1);
    let georef = read_georef(&mut dec, path)?;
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

    // drape's chunk decoder reads the first band (the elevation or data band), decoding
    // the chunks on every core; a file it cannot read (a compression it lacks, ZSTD)
    // goes to the tiff crate, one core. Separate planes stop after the first plane.
    let mut values = if spp > 1 && layout.planar == 2 {
        tiff_chunks::decode(bytes, &layout).map_err(|m| Error::input(path, m))?
    } else if let Ok(v) = tiff_chunks::decode(bytes, &layout) {
        v
    } else {
        match dec.read_image() {
            Ok(result) => {
                let all = decoding_to_f32(result).ok_or_else(|| {
                    Error::input(path, "unsupported TIFF sample type (need 8-64 bit integer or float)")
                })?;
                if spp > 1 {
                    all.into_iter().step_by(spp).collect()
                } else {
                    all
                }
            }
            // The tiff crate rejects some valid files (small LZW tiles); decode the chunks
            // ourselves before giving up.
            Err(first) => tiff_chunks::decode(bytes, &layout)
                .map_err(|msg| Error::input(path, format!("cannot decode TIFF image data: {first} ({msg})")))?,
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
    if let Some(nd) = nodata {
        mask_nodata(&mut values, nd);
    }
    let geokeys = read_geokeys(&mut dec, path)?;
    Ok(Raster {
        width,
        height,
        values,
        georef,
        geokeys,
    })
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
    let geokey = |id: u16| {
        directory
            .chunks_exact(4)
            .skip(1)
            .find(|k| k[0] == id && k[1] == 0)
            .map(|k| k[3])
    };
    let geographic = geokey(GT_MODEL_TYPE) == Some(2);
    let unit_m = match geokey(PROJ_LINEAR_UNITS) {
        Some(9002) if !geographic => 0.3048,
        Some(9003) if !geographic => 1200.0 / 3937.0,
        _ => 1.0,
    };
    Ok(Some(GeoKeys {
        directory,
        doubles,
        ascii,
        unit_m,
    }))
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
        offsets,
        byte_counts: counts,
    })
}

fn read_georef<R: std::io::Read + std::io::Seek>(dec: &mut Decoder<R>, path: &Path) -> Result<Option<GeoRef>> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid GeoTIFF tag: {e}"));
    let keys = match dec.find_tag(Tag::GeoKeyDirectoryTag).map_err(tiff_err)? {
        Some(v) => v.into_u64_vec().map_err(tiff_err)?,
        None => Vec::new(),
    };
    let geokey = |id: u16| -> Option<u64> {
        keys.chunks_exact(4)
            .skip(1)
            .find(|k| k[0] == id as u64 && k[1] == 0)
            .map(|k| k[3])
    };
    let geographic = geokey(GT_MODEL_TYPE) == Some(2);
    let pixel_is_point = geokey(GT_RASTER_TYPE) == Some(2);
    let unit_m = match geokey(PROJ_LINEAR_UNITS) {
        Some(9002) => 0.3048,
        Some(9003) => 1200.0 / 3937.0,
        _ => 1.0,
    };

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
    let ground_scale = if !geographic && geokey(PROJECTED_CS_TYPE).is_some_and(|c| WEB_MERCATOR.contains(&c)) {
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

/// Converts any numeric decoding result to `f32` cells.
fn decoding_to_f32(result: DecodingResult) -> Option<Vec<f32>> {
    Some(match result {
        DecodingResult::U8(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U16(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U32(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::U64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I8(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I16(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I32(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::I64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::F32(v) => v,
        DecodingResult::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        DecodingResult::F16(v) => v.into_iter().map(f32::from).collect(),
    })
}

/// Decodes the image data of a TIFF in memory with drape's own chunk decoder, bypassing
/// the `tiff` crate's image reader (used as a fallback and to cross-check it in tests).
pub fn decode_with_chunk_reader(path: &Path, bytes: &[u8]) -> Result<Vec<f32>> {
    let tiff_err = |e: tiff::TiffError| Error::input(path, format!("invalid TIFF: {e}"));
    let mut dec = Decoder::new(Cursor::new(bytes)).map_err(tiff_err)?;
    let (w, h) = dec.dimensions().map_err(tiff_err)?;
    check_size(path, w as usize, h as usize, &ReadOptions::default())?;
    let layout = chunk_layout(&mut dec, w as usize, h as usize).map_err(tiff_err)?;
    tiff_chunks::decode(bytes, &layout).map_err(|m| Error::input(path, m))
}
