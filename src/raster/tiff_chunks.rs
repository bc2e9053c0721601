//! A small TIFF chunk decoder: raw strips or tiles, decompressed (none, LZW, Deflate,
//! PackBits, ZSTD through the pure-Rust `ruzstd`), predictor undone, converted to `f32`.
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
    /// What 64-bit float samples are multiplied by before they are narrowed to f32 (1;
    /// the reciprocal of [`super::Raster::unit`] for values past single precision).
    pub value_scale: f64,
    /// The largest finite magnitude among the 64-bit float samples decoded (the bits of a
    /// non-negative f64, which order as the values do), to find values past f32's range.
    pub f64_max_abs: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// The nodata values, compared with 64-bit float samples before they are narrowed:
    /// left out of `f64_max_abs`, and NaN where `value_scale` is not 1.
    pub holes_f64: super::Holes,
    /// File offsets of the chunks.
    pub offsets: Vec<u64>,
    /// Compressed byte counts of the chunks.
    pub byte_counts: Vec<u64>,
}

impl ChunkLayout {
    /// The layout of the chunks that cover full-resolution columns `cols` and rows
    /// `rows` of this image, as an image of its own, and the column and row of this image
    /// where it starts. Its edges are whole chunks, and multiples of `align` (a level's
    /// reduction factor) except at the image's own edges, so reducing it gives exactly
    /// the cells of the whole image's level there. Strips span the width: only rows are
    /// cut. `None` when the ranges miss the image.
    pub fn window(
        &self,
        cols: std::ops::Range<usize>,
        rows: std::ops::Range<usize>,
        align: usize,
    ) -> Option<(ChunkLayout, (usize, usize))> {
        let (cw, ch) = (self.chunk_width.max(1), self.chunk_height.max(1));
        let (across, down) = (self.width.div_ceil(cw), self.height.div_ceil(ch));
        if cols.start >= cols.end.min(self.width) || rows.start >= rows.end.min(self.height) {
            return None;
        }
        // chunk ranges whose pixel edges are multiples of lcm(chunk, align)
        let span = |lo: usize, hi: usize, chunk: usize, count: usize| {
            let step = align.max(1) / gcd(align.max(1), chunk);
            let first = lo / chunk / step * step;
            let last = hi.div_ceil(chunk).div_ceil(step) * step;
            (first, last.min(count))
        };
        let (cx0, cx1) = if self.tiled {
            span(cols.start, cols.end.min(self.width), cw, across)
        } else {
            (0, 1)
        };
        let (cy0, cy1) = span(rows.start, rows.end.min(self.height), ch, down);
        let (x0, y0) = (cx0 * cw, cy0 * ch);
        let width = if self.tiled {
            (cx1 * cw).min(self.width) - x0
        } else {
            self.width
        };
        let height = (cy1 * ch).min(self.height) - y0;
        let index = |cy: usize, cx: usize| cy * across + cx;
        let pick = |v: &[u64]| -> Option<Vec<u64>> {
            (cy0..cy1)
                .flat_map(|cy| (cx0..cx1).map(move |cx| v.get(index(cy, cx)).copied()))
                .collect()
        };
        let layout = ChunkLayout {
            width,
            height,
            offsets: pick(&self.offsets)?,
            byte_counts: pick(&self.byte_counts)?,
            ..self.clone()
        };
        Some((layout, (x0, y0)))
    }
}

/// Where a TIFF's chunk bytes are read from: the whole file in memory (embedded data,
/// small files) or an open file read chunk by chunk at its offsets, so a big DEM's
/// compressed bytes are never all in memory at once.
pub enum ChunkSource<'a> {
    /// The whole file's bytes.
    Memory(&'a [u8]),
    /// An open file and its length, bytes.
    File(&'a std::fs::File, u64),
}

impl ChunkSource<'_> {
    /// `len` bytes at `offset`, or why not.
    fn read(&self, offset: u64, len: u64) -> Result<std::borrow::Cow<'_, [u8]>, String> {
        let total = match self {
            ChunkSource::Memory(b) => b.len() as u64,
            ChunkSource::File(_, n) => *n,
        };
        let end = offset
            .checked_add(len)
            .filter(|&e| e <= total)
            .ok_or_else(|| "lies past the end of the file (truncated?)".to_string())?;
        match self {
            ChunkSource::Memory(b) => Ok(std::borrow::Cow::Borrowed(&b[offset as usize..end as usize])),
            ChunkSource::File(f, _) => {
                let mut buf = vec![0u8; len as usize];
                read_exact_at(f, &mut buf, offset).map_err(|e| format!("cannot be read: {e}"))?;
                Ok(std::borrow::Cow::Owned(buf))
            }
        }
    }
}

#[cfg(unix)]
fn read_exact_at(f: &std::fs::File, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(f, buf, offset)
}

#[cfg(windows)]
fn read_exact_at(f: &std::fs::File, mut buf: &mut [u8], mut offset: u64) -> std::io::Result<()> {
    while !buf.is_empty() {
        match std::os::windows::fs::FileExt::seek_read(f, buf, offset)? {
            0 => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            n => {
                buf = &mut buf[n..];
                offset += n as u64;
            }
        }
    }
    Ok(())
}

/// A decoded image: `width x height` cells, row-major, holes as NaN.
pub struct Decoded {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cells.
    pub values: Vec<f32>,
}

/// Decodes the first sample of every pixel of `layout` into `f32` cells, holes set to NaN
/// by `mask` (given each decoded band of cells), reduced by `factor` (a power of two; 1 keeps full
/// resolution): each output cell is the mean of the valid cells of its `factor x factor`
/// block ([`super::level`]). Chunks are decoded band by band on every core, each band
/// reduced as soon as it is decoded, so only the output and one band per core are ever
/// held.
pub fn decode(
    src: &ChunkSource,
    layout: &ChunkLayout,
    mask: &(impl Fn(&mut [f32]) + Sync),
    factor: usize,
) -> Result<Decoded, String> {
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
    let f = factor.max(1);
    if !f.is_power_of_two() {
        return Err(format!("level factor {f} is not a power of two"));
    }
    // A band is a whole number of chunk rows and of output rows.
    let chunk_rows_per_band = f / gcd(f, l.chunk_height);
    let band_rows = l.chunk_height * chunk_rows_per_band;
    let (out_w, out_h) = super::level::size(l.width, l.height, f);
    let out_rows_per_band = band_rows / f;
    // zeroed (calloc: no serial fill); every cell is written by its band
    let mut out = vec![0.0f32; out_w * out_h];
    out.par_chunks_mut(out_w * out_rows_per_band)
        .enumerate()
        .try_for_each(|(b, out_band)| {
            let row0 = b * band_rows;
            let rows = band_rows.min(l.height - row0);
            let decode_band = |cells: &mut [f32]| -> Result<(), String> {
                for k in 0..chunk_rows_per_band {
                    let cy = b * chunk_rows_per_band + k;
                    if cy >= down {
                        break;
                    }
                    let first = k * l.chunk_height;
                    let here = l.chunk_height.min(rows - first);
                    for cx in 0..across {
                        let band = &mut cells[first * l.width..(first + here) * l.width];
                        decode_chunk(src, l, cy * across + cx, cx, cy, spp, bps, band)?;
                    }
                }
                mask(cells);
                Ok(())
            };
            if f == 1 {
                decode_band(out_band)?;
            } else {
                let mut cells = vec![f32::NAN; l.width * rows];
                decode_band(&mut cells)?;
                super::level::reduce_rows(&cells, l.width, rows, f, out_band);
            }
            Ok::<(), String>(())
        })?;
    Ok(Decoded {
        width: out_w,
        height: out_h,
        values: out,
    })
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Decodes chunk `idx` (column `cx`, row `cy` of chunks) into `band`, the output rows of
/// chunk row `cy` (as many as the image has there).
#[allow(clippy::too_many_arguments)]
fn decode_chunk(
    src: &ChunkSource,
    l: &ChunkLayout,
    idx: usize,
    cx: usize,
    cy: usize,
    spp: usize,
    bps: usize,
    band: &mut [f32],
) -> Result<(), String> {
    let data = src
        .read(l.offsets[idx], l.byte_counts[idx])
        .map_err(|e| format!("chunk {idx} {e}"))?;
    let rows_here = if l.tiled {
        l.chunk_height
    } else {
        l.chunk_height.min(l.height - cy * l.chunk_height)
    };
    let row_samples = l.chunk_width * spp;
    let expect = rows_here * row_samples * bps;
    let mut raw = decompress(&data, l.compression, expect).map_err(|e| format!("chunk {idx}: {e}"))?;
    drop(data);
    if raw.len() < expect {
        // Encoders may end the last strip early; pad with zeros like libtiff.
        raw.resize(expect, 0);
    }
    let band_rows = band.len() / l.width;
    let x0 = cx * l.chunk_width;
    let cols = l.chunk_width.min(l.width - x0);
    let row_bytes = row_samples * bps;
    // rows of a last tile past the image's bottom are padding: not undone, not kept
    for r in 0..rows_here.min(band_rows) {
        let row = &mut raw[r * row_bytes..(r + 1) * row_bytes];
        undo_predictor_row(row, l, spp, bps)?;
        let dst = &mut band[r * l.width + x0..r * l.width + x0 + cols];
        if l.predictor == 3 {
            float_planes_into(row, row_samples, spp, bps, l, dst);
        } else {
            samples_into(row, l, spp, bps, dst);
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
        50000 => {
            let mut out = Vec::with_capacity(expect);
            ruzstd::decoding::StreamingDecoder::new(data)
                .map_err(|e| format!("ZSTD: {e}"))?
                .take(expect as u64 + 1)
                .read_to_end(&mut out)
                .map_err(|e| format!("ZSTD: {e}"))?;
            Ok(out)
        }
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

/// Undoes the predictor on one row of a chunk, in place. The floating-point predictor
/// (3) is left with its byte planes (most significant first), which
/// [`float_planes_into`] reads.
fn undo_predictor_row(row: &mut [u8], l: &ChunkLayout, spp: usize, bps: usize) -> Result<(), String> {
    match l.predictor {
        1 => Ok(()),
        2 => {
            if bps == 1 {
                for i in spp..row.len() {
                    row[i] = row[i].wrapping_add(row[i - spp]);
                }
                return Ok(());
            }
            let mask = if bps >= 8 { u64::MAX } else { (1u64 << (bps * 8)) - 1 };
            let row_samples = row.len() / bps;
            for s in spp..row_samples {
                let prev = read_uint(&row[(s - spp) * bps..(s - spp + 1) * bps], l.big_endian);
                let cur = read_uint(&row[s * bps..(s + 1) * bps], l.big_endian);
                let sum = cur.wrapping_add(prev) & mask;
                write_uint(&mut row[s * bps..(s + 1) * bps], sum, l.big_endian);
            }
            Ok(())
        }
        3 => {
            // Bytes were split into planes (most significant first, per row) and
            // differenced byte-wise.
            if spp == 1 {
                let mut acc = 0u8;
                for b in row.iter_mut() {
                    acc = acc.wrapping_add(*b);
                    *b = acc;
                }
            } else {
                for i in spp..row.len() {
                    row[i] = row[i].wrapping_add(row[i - spp]);
                }
            }
            Ok(())
        }
        p => Err(format!("unsupported TIFF predictor {p}")),
    }
}

/// The first sample of each pixel of a floating-point-predicted row (byte planes, most
/// significant first, whatever the file's byte order) into `dst`.
fn float_planes_into(row: &[u8], row_samples: usize, spp: usize, bps: usize, l: &ChunkLayout, dst: &mut [f32]) {
    let plane = |b: usize| &row[b * row_samples..(b + 1) * row_samples];
    if bps == 4 && spp == 1 {
        let (p0, p1, p2, p3) = (plane(0), plane(1), plane(2), plane(3));
        for ((((out, &a), &b), &c), &d) in dst.iter_mut().zip(p0).zip(p1).zip(p2).zip(p3) {
            *out = f32::from_bits(u32::from_be_bytes([a, b, c, d]));
        }
    } else if bps == 4 {
        let (p0, p1, p2, p3) = (plane(0), plane(1), plane(2), plane(3));
        for (c, out) in dst.iter_mut().enumerate() {
            let s = c * spp;
            *out = f32::from_bits(u32::from_be_bytes([p0[s], p1[s], p2[s], p3[s]]));
        }
    } else {
        let mut max = 0.0f64;
        for (c, out) in dst.iter_mut().enumerate() {
            let s = c * spp;
            let mut u = 0u64;
            for b in 0..bps {
                u = (u << 8) | plane(b)[s] as u64;
            }
            *out = if bps == 8 {
                narrow_sample(l, f64::from_bits(u), &mut max)
            } else {
                u as f32
            };
        }
        note_f64_max(l, max);
    }
}

/// One 64-bit float sample as f32 in the layout's unit (NaN for a hole when scaled),
/// `max` raised to its magnitude unless it is a hole.
#[inline(always)]
fn narrow_sample(l: &ChunkLayout, v: f64, max: &mut f64) -> f32 {
    let hole = l.holes_f64.is_hole_f64(v);
    if !hole {
        *max = max.max(v.abs());
    }
    if hole && l.value_scale != 1.0 {
        f32::NAN
    } else {
        (v * l.value_scale) as f32
    }
}

/// Raises the layout's running largest 64-bit magnitude to `max` (non-negative, finite).
#[inline]
fn note_f64_max(l: &ChunkLayout, max: f64) {
    l.f64_max_abs
        .fetch_max(max.to_bits(), std::sync::atomic::Ordering::Relaxed);
}

/// The first sample of each pixel of a row of `bps`-byte samples into `dst`, converted
/// to `f32` by the sample kind (the type and byte order are chosen once per row).
fn samples_into(row: &[u8], l: &ChunkLayout, spp: usize, bps: usize, dst: &mut [f32]) {
    macro_rules! convert {
        ($t:ty, $n:expr) => {{
            let big = l.big_endian;
            for (out, px) in dst.iter_mut().zip(row.chunks_exact($n * spp)) {
                let b: [u8; $n] = px[..$n].try_into().unwrap();
                *out = (if big {
                    <$t>::from_be_bytes(b)
                } else {
                    <$t>::from_le_bytes(b)
                }) as f32;
            }
        }};
    }
    match (l.kind, bps) {
        (SampleKind::Float, 4) => convert!(f32, 4),
        (SampleKind::Float, 8) => {
            let (big, mut max) = (l.big_endian, 0.0f64);
            for (out, px) in dst.iter_mut().zip(row.chunks_exact(8 * spp)) {
                let b: [u8; 8] = px[..8].try_into().unwrap();
                let v = if big {
                    f64::from_be_bytes(b)
                } else {
                    f64::from_le_bytes(b)
                };
                *out = narrow_sample(l, v, &mut max);
            }
            note_f64_max(l, max);
        }
        (SampleKind::Int, 1) => convert!(i8, 1),
        (SampleKind::Int, 2) => convert!(i16, 2),
        (SampleKind::Int, 4) => convert!(i32, 4),
        (SampleKind::Int, 8) => convert!(i64, 8),
        (_, 1) => convert!(u8, 1),
        (_, 2) => convert!(u16, 2),
        (_, 4) => convert!(u32, 4),
        _ => convert!(u64, 8),
    }
}
