//! A small TIFF chunk decoder: raw strips or tiles, decompressed (none, LZW, Deflate,
//! PackBits), predictor undone, converted to `f32`.
//!
//! It exists because `tiff` 0.11.3 fails on some valid LZW files with small tiles
//! ("no lzw end code found"): decoding each chunk in one call with weezl avoids that.

use std::io::Read;

use rayon::prelude::*;

/// Largest decoded chunk accepted, bytes (a full-width strip of a big DEM fits).
pub const MAX_CHUNK_BYTES: usize = 1 << 30;

/// How the sample bits are to be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleKind {
    /// Unsigned integer (SampleFormat 1).
    Uint,
    /// Two's complement integer (SampleFormat 2).
    Int,
    /// IEEE float (SampleFormat 3).
    Float,
}

/// Everything needed to decode the image data of one TIFF directory.
#[derive(Clone, Debug)]
pub struct ChunkLayout {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Chunk (tile or strip) width, pixels.
    pub chunk_width: usize,
    /// Chunk height, rows.
    pub chunk_height: usize,
    /// Bits per sample.
    pub bits: usize,
    /// Sample interpretation.
    pub kind: SampleKind,
    /// Samples per pixel (only the first is kept).
    pub samples_per_pixel: usize,
    /// PlanarConfiguration (1 chunky, 2 planar).
    pub planar: u16,
    /// True for tiles (every chunk is `chunk_width x chunk_height`, padded at the edges);
    /// false for strips (the last strip may be shorter).
    pub tiled: bool,
    /// Compression tag value.
    pub compression: u16,
    /// Predictor tag value (1 none, 2 horizontal, 3 floating point).
    pub predictor: u16,
    /// Byte order of the file.
    pub big_endian: bool,
    /// File offsets of the chunks.
    pub offsets: Vec<u64>,
    /// Compressed byte counts of the chunks.
    pub byte_counts: Vec<u64>,
}

/// Decodes all chunks of `layout` from the whole file `bytes` into row-major `f32` cells
/// (first sample of each pixel).
pub fn decode(bytes: &[u8], layout: &ChunkLayout) -> Result<Vec<f32>, String> {
    let l = layout;
    if !matches!(l.bits, 8 | 16 | 32 | 64) || (l.kind == SampleKind::Float && l.bits < 32) {
        return Err(format!("unsupported sample size {} bits", l.bits));
    }
    if l.chunk_width == 0 || l.chunk_height == 0 {
        return Err("zero chunk size".into());
    }
    let spp = if l.planar == 2 { 1 } else { l.samples_per_pixel.max(1) };
    let bps = l.bits / 8;
    // A hostile header must not make us allocate more than a chunk can sensibly hold.
    let chunk_bytes = (l.chunk_width as u128) * (l.chunk_height as u128) * (spp as u128) * (bps as u128);
    if l.chunk_width > 1 << 20 || l.chunk_height > 1 << 20 || chunk_bytes > MAX_CHUNK_BYTES as u128 {
        return Err(format!(
            "chunk of {} x {} samples is larger than the {MAX_CHUNK_BYTES}-byte limit",
            l.chunk_width, l.chunk_height
        ));
    }
    let across = l.width.div_ceil(l.chunk_width);
    let down = l.height.div_ceil(l.chunk_height);
    let needed = across * down;
    if l.offsets.len() < needed || l.byte_counts.len() < needed {
        return Err(format!(
            "{} chunk offsets for {needed} chunks",
            l.offsets.len().min(l.byte_counts.len())
        ));
    }
    let mut out = vec![f32::NAN; l.width * l.height];
    // one band of chunk rows per task: chunks are independent, their cells disjoint
    out.par_chunks_mut(l.width * l.chunk_height)
        .enumerate()
        .try_for_each(|(cy, band)| {
            for cx in 0..across {
                decode_chunk(bytes, l, cy * across + cx, cx, cy, spp, bps, band)?;
            }
            Ok::<(), String>(())
        })?;
    Ok(out)
}

/// Decodes chunk `idx` (column `cx`, row `cy` of chunks) into `band`, the output rows of
/// chunk row `cy`.
#[allow(clippy::too_many_arguments)]
fn decode_chunk(
    bytes: &[u8],
    l: &ChunkLayout,
    idx: usize,
    cx: usize,
    cy: usize,
    spp: usize,
    bps: usize,
    band: &mut [f32],
) -> Result<(), String> {
    let start = l.offsets[idx] as usize;
    let len = l.byte_counts[idx] as usize;
    let end = start
        .checked_add(len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| format!("chunk {idx} lies past the end of the file (truncated?)"))?;
    let rows_here = if l.tiled {
        l.chunk_height
    } else {
        l.chunk_height.min(l.height - cy * l.chunk_height)
    };
    let row_samples = l.chunk_width * spp;
    let expect = rows_here * row_samples * bps;
    let mut raw = decompress(&bytes[start..end], l.compression, expect).map_err(|e| format!("chunk {idx}: {e}"))?;
    if raw.len() < expect {
        // Encoders may end the last strip early; pad with zeros like libtiff.
        raw.resize(expect, 0);
    }
    undo_predictor(&mut raw[..expect], l, rows_here, row_samples, bps).map_err(|e| format!("chunk {idx}: {e}"))?;
    let band_rows = band.len() / l.width;
    for r in 0..rows_here.min(band_rows) {
        for c in 0..l.chunk_width {
            let x = cx * l.chunk_width + c;
            if x >= l.width {
                break;
            }
            let off = (r * row_samples + c * spp) * bps;
            band[r * l.width + x] = sample(&raw[off..off + bps], l);
        }
    }
    Ok(())
}

fn decompress(data: &[u8], compression: u16, expect: usize) -> Result<Vec<u8>, String> {
    match compression {
        1 => Ok(data.to_vec()),
        5 => {
            let mut dec = weezl::decode::Decoder::with_tiff_size_switch(weezl::BitOrder::Msb, 8);
            let mut out = Vec::with_capacity(expect);
            let res = dec.into_vec(&mut out).decode(data);
            match res.status {
                Ok(_) => Ok(out),
                // Some writers omit the end code: keep what was decoded if it is complete.
                Err(_) if out.len() >= expect => Ok(out),
                Err(e) => Err(format!("LZW: {e}")),
            }
        }
        8 | 32946 => {
            let mut out = Vec::with_capacity(expect);
            flate2::read::ZlibDecoder::new(data)
                .take(expect as u64 + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("Deflate: {e}"))?;
            Ok(out)
        }
        32773 => packbits(data, expect),
        other => Err(format!("unsupported TIFF compression {other}")),
    }
}

fn packbits(data: &[u8], expect: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(expect);
    let mut i = 0;
    while i < data.len() && out.len() < expect {
        let n = data[i] as i8;
        i += 1;
        if n >= 0 {
            let count = n as usize + 1;
            let end = (i + count).min(data.len());
            out.extend_from_slice(&data[i..end]);
            i = end;
        } else if n != -128 {
            let count = (-(n as isize)) as usize + 1;
            let b = *data.get(i).ok_or("PackBits: truncated run")?;
            i += 1;
            out.extend(std::iter::repeat_n(b, count));
        }
    }
    Ok(out)
}

fn read_uint(b: &[u8], big: bool) -> u64 {
    let mut v = 0u64;
    if big {
        for &x in b {
            v = (v << 8) | x as u64;
        }
    } else {
        for &x in b.iter().rev() {
            v = (v << 8) | x as u64;
        }
    }
    v
}

fn write_uint(b: &mut [u8], v: u64, big: bool) {
    let n = b.len();
    for k in 0..n {
        let byte = (v >> (8 * k)) as u8;
        if big {
            b[n - 1 - k] = byte;
        } else {
            b[k] = byte;
        }
    }
}

fn undo_predictor(raw: &mut [u8], l: &ChunkLayout, rows: usize, row_samples: usize, bps: usize) -> Result<(), String> {
    let spp = row_samples / l.chunk_width.max(1);
    match l.predictor {
        1 => Ok(()),
        2 => {
            let mask = if bps >= 8 { u64::MAX } else { (1u64 << (bps * 8)) - 1 };
            for r in 0..rows {
                let row = &mut raw[r * row_samples * bps..(r + 1) * row_samples * bps];
                for s in spp..row_samples {
                    let prev = read_uint(&row[(s - spp) * bps..(s - spp + 1) * bps], l.big_endian);
                    let cur = read_uint(&row[s * bps..(s + 1) * bps], l.big_endian);
                    let sum = cur.wrapping_add(prev) & mask;
                    write_uint(&mut row[s * bps..(s + 1) * bps], sum, l.big_endian);
                }
            }
            Ok(())
        }
        3 => {
            // Floating-point predictor: bytes were split into planes (most significant
            // first, per row) and differenced byte-wise.
            let row_bytes = row_samples * bps;
            let mut tmp = vec![0u8; row_bytes];
            for r in 0..rows {
                let row = &mut raw[r * row_bytes..(r + 1) * row_bytes];
                for i in spp..row_bytes {
                    row[i] = row[i].wrapping_add(row[i - spp]);
                }
                for s in 0..row_samples {
                    for b in 0..bps {
                        // plane b holds byte b of each sample, most significant first
                        let v = row[b * row_samples + s];
                        let dst = if l.big_endian { b } else { bps - 1 - b };
                        tmp[s * bps + dst] = v;
                    }
                }
                row.copy_from_slice(&tmp);
            }
            Ok(())
        }
        p => Err(format!("unsupported TIFF predictor {p}")),
    }
}

fn sample(b: &[u8], l: &ChunkLayout) -> f32 {
    let u = read_uint(b, l.big_endian);
    match (l.kind, l.bits) {
        (SampleKind::Float, 32) => f32::from_bits(u as u32),
        (SampleKind::Float, 64) => f64::from_bits(u) as f32,
        (SampleKind::Int, 8) => u as u8 as i8 as f32,
        (SampleKind::Int, 16) => u as u16 as i16 as f32,
        (SampleKind::Int, 32) => u as u32 as i32 as f32,
        (SampleKind::Int, _) => u as i64 as f32,
        _ => u as f32,
    }
}
