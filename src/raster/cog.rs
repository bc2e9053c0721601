//! Cloud-Optimized GeoTIFF (COG) writer for drape's georeferenced images: pixel-interleaved
//! 8-bit or float samples in 512 x 512 tiles, Deflate,
//! internal overviews halving the image until it fits one tile, and GDAL's COG layout:
//! the structural metadata block, every IFD before the data, the smallest overview's
//! tiles first and the full resolution's last, each tile with its size before it and its
//! last 4 bytes repeated after it (what `validate_cloud_optimized_geotiff.py` checks and
//! GDAL reports as `LAYOUT=COG`).
//!
//! Rows arrive band by band ([`CogWriter::write_rows`]); each level's tile row is
//! compressed (on every core) as soon as it is complete, and each band's rows are
//! averaged into the next level (on every core), so only one tile row a level and the
//! overviews' compressed tiles are held: the full resolution's compressed tiles go to a
//! temporary file beside the output as they are made. The file is written whole by
//! [`CogWriter::finish`], since the IFDs lead and the full resolution comes last.
//! Classic TIFF: a file past 4 GiB is refused.

use std::io::{Read, Seek, Write};

use rayon::prelude::*;

use super::tiff_writer::{ascii, ifd_bytes, longs, pixel_entries, GeoTags, SampleType};

/// Tile side, pixels (GDAL's COG default).
pub const TILE: usize = 512;

/// GDAL's structural metadata: the layout its COG driver writes and its GeoTIFF driver
/// recognises.
const GHOST: &str = "LAYOUT=IFDS_BEFORE_DATA\nBLOCK_ORDER=ROW_MAJOR\nBLOCK_LEADER=SIZE_AS_UINT4\nBLOCK_TRAILER=LAST_4_BYTES_REPEATED\nKNOWN_INCOMPATIBLE_EDITION=NO\n ";

/// One resolution of the pyramid being written.
struct Level {
    width: usize,
    height: usize,
    /// The rows of the tile row being filled.
    strip: Vec<u8>,
    /// Rows of this level received so far.
    rows: usize,
    /// Compressed tiles, row-major (the full resolution's only until they are spilled).
    tiles: Vec<Vec<u8>>,
    /// Every compressed tile's length, row-major.
    lengths: Vec<usize>,
    /// An even row waiting for the odd one below it, to be averaged into the next level.
    pending: Option<Vec<u8>>,
}

/// A COG built as its rows arrive, written by [`CogWriter::finish`].
pub struct CogWriter {
    samples: usize,
    sample_type: SampleType,
    alpha: bool,
    geo: Option<GeoTags>,
    levels: Vec<Level>,
    /// Where the full resolution's compressed tiles wait, one after another, for
    /// [`CogWriter::finish`] (`None`: held in memory).
    spill: Option<std::io::BufWriter<std::fs::File>>,
    /// GDAL's nodata value (`GDAL_NODATA`, e.g. `"nan"`), written in every IFD.
    nodata: Option<String>,
}

impl CogWriter {
    /// Starts a `width x height` image of `samples` samples of `sample_type` a pixel, the
    /// last unassociated alpha when `alpha` (a float image's last sample is its coverage
    /// all the same: overviews weight the others by it), with `geo`'s georeference.
    pub fn new(
        (width, height): (usize, usize),
        (samples, sample_type): (usize, SampleType),
        alpha: bool,
        geo: Option<&GeoTags>,
    ) -> CogWriter {
        let mut levels = Vec::new();
        let (mut w, mut h) = (width.max(1), height.max(1));
        loop {
            levels.push(Level {
                width: w,
                height: h,
                strip: Vec::new(),
                rows: 0,
                tiles: Vec::new(),
                lengths: Vec::new(),
                pending: None,
            });
            if w <= TILE && h <= TILE {
                break;
            }
            (w, h) = (w.div_ceil(2), h.div_ceil(2));
        }
        CogWriter {
            samples,
            sample_type,
            alpha,
            geo: geo.cloned(),
            levels,
            spill: None,
            nodata: None,
        }
    }

    /// Declares GDAL's nodata value (`GDAL_NODATA`: `"nan"` for float maps whose NaN
    /// means no value), which GDAL, QGIS and rasterio then mask.
    pub fn with_nodata(mut self, value: &str) -> CogWriter {
        self.nodata = Some(value.to_string());
        self
    }

    /// Keeps the full resolution's compressed tiles in an anonymous temporary file in
    /// `dir` (beside the output: the same file system) instead of in memory.
    pub fn spill_to(mut self, dir: &std::path::Path) -> std::io::Result<CogWriter> {
        self.spill = Some(std::io::BufWriter::with_capacity(1 << 20, tempfile::tempfile_in(dir)?));
        Ok(self)
    }

    /// Overview levels below the full resolution.
    pub fn overviews(&self) -> usize {
        self.levels.len() - 1
    }

    fn pixel_bytes(&self) -> usize {
        self.samples * self.sample_type.bytes()
    }

    /// Takes the next rows (`width * samples` samples each, as little-endian bytes): any
    /// number of whole rows, in order.
    pub fn write_rows(&mut self, bytes: &[u8]) -> Result<(), String> {
        let (w, h) = (self.levels[0].width, self.levels[0].height);
        let row_bytes = w * self.pixel_bytes();
        let rows = bytes.len() / row_bytes.max(1);
        if bytes.len() != rows * row_bytes || self.levels[0].rows + rows > h {
            return Err(format!("{} bytes do not continue a {w} x {h} image", bytes.len()));
        }
        let mut band = std::borrow::Cow::Borrowed(bytes);
        for k in 0..self.levels.len() {
            if band.is_empty() {
                break;
            }
            self.add_rows(k, &band)
                .map_err(|e| format!("the temporary tile file: {e}"))?;
            if k + 1 == self.levels.len() {
                break;
            }
            band = std::borrow::Cow::Owned(self.halve_band(k, &band));
        }
        Ok(())
    }

    /// Appends whole rows to level `k`, compressing each tile row it completes.
    fn add_rows(&mut self, k: usize, band: &[u8]) -> std::io::Result<()> {
        let px = self.pixel_bytes();
        let row_bytes = self.levels[k].width * px;
        let mut rest = band;
        while !rest.is_empty() {
            let level = &mut self.levels[k];
            let room = TILE - level.rows % TILE;
            let take = room.min(rest.len() / row_bytes);
            level.strip.extend_from_slice(&rest[..take * row_bytes]);
            rest = &rest[take * row_bytes..];
            level.rows += take;
            if level.rows.is_multiple_of(TILE) || level.rows == level.height {
                let strip = std::mem::take(&mut level.strip);
                let tiles = compress_strip(&strip, level.width, px);
                level.lengths.extend(tiles.iter().map(Vec::len));
                match (&mut self.spill, k) {
                    (Some(f), 0) => {
                        for t in &tiles {
                            f.write_all(t)?;
                        }
                    }
                    _ => level.tiles.extend(tiles),
                }
            }
        }
        Ok(())
    }

    /// Level `k + 1`'s rows from `band`, level `k`'s latest rows: each pair of rows (the
    /// row held back from the band before first) averaged in parallel, an odd last row
    /// held back for the next band, or averaged alone at the level's end.
    fn halve_band(&mut self, k: usize, band: &[u8]) -> Vec<u8> {
        let row_bytes = self.levels[k].width * self.pixel_bytes();
        let (samples, t, weighted) = (self.samples, self.sample_type, self.weighted());
        let level = &mut self.levels[k];
        let mut rows: Vec<&[u8]> = Vec::with_capacity(band.len() / row_bytes + 1);
        let held = level.pending.take();
        rows.extend(held.as_deref());
        rows.extend(band.chunks(row_bytes));
        let ended = level.rows == level.height;
        let pairs: Vec<(&[u8], Option<&[u8]>)> = rows
            .chunks(2)
            .filter_map(|p| match p {
                [a, b] => Some((*a, Some(*b))),
                [a] if ended => Some((*a, None)),
                _ => None,
            })
            .collect();
        if rows.len() % 2 == 1 && !ended {
            level.pending = rows.last().map(|r| r.to_vec());
        }
        pairs
            .par_iter()
            .flat_map_iter(|&(a, b)| halve(a, b, samples, t, weighted))
            .collect()
    }

    /// True when overviews weight the colour samples by the last (alpha or coverage).
    fn weighted(&self) -> bool {
        self.samples >= 2 && (self.alpha || self.sample_type == SampleType::F32)
    }

    /// Writes the file to `out`: header, GDAL's structural metadata, the IFDs (full
    /// resolution first), then the tiles from the smallest overview to the full
    /// resolution. Every row must have been written.
    pub fn finish<W: Write>(mut self, mut out: W) -> Result<W, String> {
        let (w, h) = (self.levels[0].width, self.levels[0].height);
        if self.levels[0].rows != h {
            return Err(format!("{} of {h} rows written", self.levels[0].rows));
        }
        let entries = |k: usize| {
            let l = &self.levels[k];
            let mut e = pixel_entries(
                l.width,
                l.height,
                self.samples,
                self.sample_type.tags(),
                None,
                self.alpha,
                if k == 0 { self.geo.as_ref() } else { None },
            );
            e.push(longs(322, &[TILE as u32]));
            e.push(longs(323, &[TILE as u32]));
            if let Some(nd) = &self.nodata {
                e.push(ascii(42113, nd));
            }
            if k > 0 {
                // NewSubfileType: a reduced-resolution image
                e.push(longs(254, &[1]));
            }
            e
        };
        let ghost = format!("GDAL_STRUCTURAL_METADATA_SIZE={:06} bytes\n{GHOST}", GHOST.len());
        let mut at = 8 + ghost.len();
        at += at % 2;
        // each IFD's place: its length does not depend on the offsets it lists
        let mut ifd_at = Vec::new();
        for (k, l) in self.levels.iter().enumerate() {
            ifd_at.push(at);
            let zeros = vec![0u32; l.lengths.len()];
            at += ifd_bytes(entries(k), ((324, 325), &zeros, &zeros), at).len();
            at += at % 2;
        }
        // the tiles, smallest overview first, each between its leader and trailer
        let mut offsets: Vec<Vec<u32>> = vec![Vec::new(); self.levels.len()];
        for k in (0..self.levels.len()).rev() {
            for &n in &self.levels[k].lengths {
                at += 4;
                if at + n + 4 > u32::MAX as usize {
                    return Err(format!(
                        "{w} x {h}: over classic TIFF's 4 GiB once compressed; write a smaller --size"
                    ));
                }
                offsets[k].push(at as u32);
                at += n + 4;
            }
        }
        let io = |e: std::io::Error| e.to_string();
        let mut head = b"II*\0".to_vec();
        head.extend_from_slice(&(ifd_at[0] as u32).to_le_bytes());
        head.extend_from_slice(ghost.as_bytes());
        head.resize(ifd_at[0], 0);
        for (k, l) in self.levels.iter().enumerate() {
            let counts: Vec<u32> = l.lengths.iter().map(|&n| n as u32).collect();
            let mut ifd = ifd_bytes(entries(k), ((324, 325), &offsets[k], &counts), ifd_at[k]);
            // the next IFD: the next overview's, 0 after the last
            let n = u16::from_le_bytes([ifd[0], ifd[1]]) as usize;
            let next = ifd_at.get(k + 1).map_or(0, |&o| o as u32);
            ifd[2 + 12 * n..6 + 12 * n].copy_from_slice(&next.to_le_bytes());
            head.extend_from_slice(&ifd);
            if head.len() % 2 == 1 {
                head.push(0);
            }
        }
        out.write_all(&head).map_err(io)?;
        let tile = |out: &mut W, t: &[u8]| -> std::io::Result<()> {
            out.write_all(&(t.len() as u32).to_le_bytes())?;
            out.write_all(t)?;
            out.write_all(&t[t.len().saturating_sub(4)..])
        };
        for l in self.levels[1..].iter().rev() {
            for t in &l.tiles {
                tile(&mut out, t).map_err(io)?;
            }
        }
        match self.spill.take() {
            None => {
                for t in &self.levels[0].tiles {
                    tile(&mut out, t).map_err(io)?;
                }
            }
            Some(spill) => {
                let spill_err = |e: std::io::Error| format!("the temporary tile file: {e}");
                let mut f = spill.into_inner().map_err(|e| spill_err(e.into_error()))?;
                f.rewind().map_err(spill_err)?;
                let mut f = std::io::BufReader::with_capacity(1 << 20, f);
                let mut buf = Vec::new();
                for &n in &self.levels[0].lengths {
                    buf.resize(n, 0);
                    f.read_exact(&mut buf).map_err(spill_err)?;
                    tile(&mut out, &buf).map_err(io)?;
                }
            }
        }
        out.flush().map_err(io)?;
        Ok(out)
    }
}

/// The tiles of one tile row (`strip`: up to [`TILE`] rows of `width` pixels of `px`
/// bytes), padded with zeros to whole tiles, each deflated, in parallel. (No predictor:
/// horizontal differencing cost a sixth of a plan view's CPU time and made shaded relief
/// larger, not smaller.)
fn compress_strip(strip: &[u8], width: usize, px: usize) -> Vec<Vec<u8>> {
    let rows = strip.len() / (width * px).max(1);
    (0..width.div_ceil(TILE))
        .into_par_iter()
        .map(|tx| {
            let mut tile = vec![0u8; TILE * TILE * px];
            let x0 = tx * TILE;
            let cols = TILE.min(width - x0);
            for r in 0..rows {
                let src = &strip[(r * width + x0) * px..(r * width + x0 + cols) * px];
                tile[r * TILE * px..(r * TILE + cols) * px].copy_from_slice(src);
            }
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
            e.write_all(&tile).expect("in-memory write");
            e.finish().expect("in-memory write")
        })
        .collect()
}

/// One row of the next level: the 2 x 2 blocks of rows `above` and `below` (`None`: the
/// last row of an odd height), each pixel the mean of the block's pixels, its colour
/// samples weighted by the last (alpha, coverage) when `weighted`; a block with no weight
/// keeps the plain mean.
fn halve(above: &[u8], below: Option<&[u8]>, samples: usize, t: SampleType, weighted: bool) -> Vec<u8> {
    if t == SampleType::U8 && samples <= 16 {
        return halve_u8(above, below, samples, weighted);
    }
    let bytes = t.bytes();
    let px = samples * bytes;
    let width = above.len() / px;
    let out_w = width.div_ceil(2);
    let get = |row: &[u8], i: usize, s: usize| -> f64 {
        let at = i * px + s * bytes;
        match t {
            SampleType::U8 => row[at] as f64,
            SampleType::F32 => f32::from_le_bytes(row[at..at + 4].try_into().expect("4 bytes")) as f64,
        }
    };
    let mut out = vec![0u8; out_w * px];
    let mut block: Vec<(&[u8], usize)> = Vec::with_capacity(4);
    for o in 0..out_w {
        block.clear();
        for row in std::iter::once(above).chain(below) {
            for i in [2 * o, 2 * o + 1] {
                if i < width {
                    block.push((row, i));
                }
            }
        }
        let last = samples - 1;
        for s in 0..samples {
            // a float sample that is not finite (NaN: no value) is left out of its mean;
            // a block with none finite stays NaN
            let finite = |&&(r, i): &&(&[u8], usize)| get(r, i, s).is_finite();
            let n = block.iter().filter(finite).count() as f64;
            let weight: f64 = if weighted && s < last {
                block.iter().filter(finite).map(|&(r, i)| get(r, i, last)).sum()
            } else {
                0.0
            };
            let v = if weight > 0.0 {
                block
                    .iter()
                    .filter(finite)
                    .map(|&(r, i)| get(r, i, s) * get(r, i, last))
                    .sum::<f64>()
                    / weight
            } else if n > 0.0 {
                block.iter().filter(finite).map(|&(r, i)| get(r, i, s)).sum::<f64>() / n
            } else {
                f64::NAN
            };
            let at = o * px + s * bytes;
            match t {
                SampleType::U8 => out[at] = v.round().clamp(0.0, 255.0) as u8,
                SampleType::F32 => out[at..at + 4].copy_from_slice(&(v as f32).to_le_bytes()),
            }
        }
    }
    out
}

/// [`halve`] for 8-bit samples in integers (the same means, rounded half up). A full
/// 2 x 2 block of RGBA pixels whose alphas are equal (the covered interior) is a plain
/// mean by shifts; the rest go through [`halve_u8_pixel`].
fn halve_u8(above: &[u8], below: Option<&[u8]>, samples: usize, weighted: bool) -> Vec<u8> {
    let width = above.len() / samples;
    let mut out = vec![0u8; width.div_ceil(2) * samples];
    for (o, dst) in out.chunks_mut(samples).enumerate() {
        if let (Some(below), 4, true) = (below, samples, 2 * o + 1 < width) {
            let (p, q) = (&above[8 * o..8 * o + 8], &below[8 * o..8 * o + 8]);
            if p[3] == p[7] && p[3] == q[3] && p[3] == q[7] {
                for c in 0..4 {
                    dst[c] = ((p[c] as u32 + p[4 + c] as u32 + q[c] as u32 + q[4 + c] as u32 + 2) >> 2) as u8;
                }
                continue;
            }
        }
        halve_u8_pixel(above, below, samples, weighted, width, o, dst);
    }
    out
}

/// Output pixel `o` of [`halve_u8`], any block: the mean of the block's pixels, colour
/// weighted by alpha when `weighted` (a block with no alpha keeps the plain mean).
fn halve_u8_pixel(
    above: &[u8],
    below: Option<&[u8]>,
    samples: usize,
    weighted: bool,
    width: usize,
    o: usize,
    dst: &mut [u8],
) {
    let last = samples - 1;
    let (mut n, mut weight) = (0u32, 0u32);
    let (mut sum, mut weighted_sum) = ([0u32; 16], [0u32; 16]);
    for row in std::iter::once(above).chain(below) {
        for i in [2 * o, 2 * o + 1].into_iter().filter(|&i| i < width) {
            let p = &row[i * samples..(i + 1) * samples];
            let a = p[last] as u32;
            n += 1;
            weight += a;
            for (s, &v) in p.iter().enumerate() {
                sum[s] += v as u32;
                weighted_sum[s] += v as u32 * a;
            }
        }
    }
    for (s, d) in dst.iter_mut().enumerate() {
        *d = if weighted && s < last && weight > 0 {
            (weighted_sum[s] + weight / 2) / weight
        } else {
            (sum[s] + n / 2) / n
        } as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integer halving of 8-bit samples is the float one's.
    #[test]
    fn integer_halving_matches_the_float_means() {
        // random alphas, then blocks of equal alphas (opaque, transparent, half) between
        let mut above: Vec<u8> = (0..9 * 4).map(|i| ((i * 37) % 256) as u8).collect();
        let mut below: Vec<u8> = (0..9 * 4).map(|i| ((i * 91 + 7) % 256) as u8).collect();
        for (px, a) in [(4, 255u8), (5, 255), (6, 0), (7, 0), (2, 128), (3, 128)] {
            above[px * 4 + 3] = a;
            below[px * 4 + 3] = a;
        }
        for below in [Some(&below[..]), None] {
            for weighted in [true, false] {
                let generic = {
                    // the float path, forced
                    let px = 4;
                    let width = above.len() / px;
                    let mut out = Vec::new();
                    for o in 0..width.div_ceil(2) {
                        let mut block = Vec::new();
                        for row in std::iter::once(&above[..]).chain(below) {
                            for i in [2 * o, 2 * o + 1].into_iter().filter(|&i| i < width) {
                                block.push(&row[i * px..(i + 1) * px]);
                            }
                        }
                        let w: f64 = block.iter().map(|p| p[3] as f64).sum();
                        for s in 0..px {
                            let v = if weighted && s < 3 && w > 0.0 {
                                block.iter().map(|p| p[s] as f64 * p[3] as f64).sum::<f64>() / w
                            } else {
                                block.iter().map(|p| p[s] as f64).sum::<f64>() / block.len() as f64
                            };
                            out.push(v.round() as u8);
                        }
                    }
                    out
                };
                assert_eq!(halve_u8(&above, below, 4, weighted), generic);
            }
        }
    }

    /// A COG of 1100 x 700 RGBA rows written in uneven bands reads back (the tiff crate)
    /// as the same pixels, then its two overviews, halved with alpha weighting.
    #[test]
    fn tiles_and_overviews_read_back() {
        let (w, h) = (1100usize, 700usize);
        let rgba: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                [
                    (x % 251) as u8,
                    (y % 241) as u8,
                    ((x * y) % 239) as u8,
                    if x < 3 { 0 } else { 255 },
                ]
            })
            .collect();
        let mut cog = CogWriter::new((w, h), (4, SampleType::U8), true, None);
        assert_eq!(cog.overviews(), 2, "1100 -> 550 -> 275");
        assert!(cog.write_rows(&rgba[..3]).is_err(), "not whole rows");
        let mut at = 0;
        for rows in [1usize, 300, 399] {
            cog.write_rows(&rgba[at..at + rows * w * 4]).unwrap();
            at += rows * w * 4;
        }
        let bytes = cog.finish(Vec::new()).unwrap();
        assert_eq!(&bytes[8..38], b"GDAL_STRUCTURAL_METADATA_SIZE=");
        let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(&bytes)).unwrap();
        assert_eq!(dec.dimensions().unwrap(), (w as u32, h as u32));
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U8(v) => assert!(v == rgba, "full resolution differs"),
            other => panic!("{other:?}"),
        }
        dec.next_image().unwrap();
        assert_eq!(dec.dimensions().unwrap(), (550, 350));
        let ov = match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U8(v) => v,
            other => panic!("{other:?}"),
        };
        // pixel (1, 0) averages columns 2..4 of rows 0..2: column 2 is transparent, so its
        // colour comes from column 3 alone and alpha is half
        let p = &ov[4..8];
        assert_eq!(p[3], 128);
        assert_eq!(p[0], 3, "colour weighted by alpha");
        dec.next_image().unwrap();
        assert_eq!(dec.dimensions().unwrap(), (275, 175));
        assert!(!dec.more_images(), "two overviews");
        let short = CogWriter::new((w, h), (4, SampleType::U8), true, None);
        assert!(short.finish(Vec::new()).is_err(), "missing rows are an error");
    }

    /// Float images keep their values at full resolution; overviews weight by coverage
    /// (read back by drape's own GeoTIFF reader, which reads a level from the overview).
    #[test]
    fn float_samples_round_trip() {
        use crate::raster::level::LevelChoice;
        use crate::raster::{read_raster_bytes, ReadOptions};
        let (w, h) = (600usize, 4usize);
        let px: Vec<f32> = (0..w * h)
            .flat_map(|i| [i as f32 * 0.5, -1.0, 1e-3, (i % 2) as f32])
            .collect();
        let mut cog = CogWriter::new((w, h), (4, SampleType::F32), false, None);
        cog.write_rows(bytemuck::cast_slice(&px)).unwrap();
        let bytes = cog.finish(Vec::new()).unwrap();
        let path = std::path::Path::new("float.tif");
        let full = read_raster_bytes(path, &bytes, &ReadOptions::default()).unwrap();
        assert_eq!((full.width, full.height), (w, h));
        let first: Vec<f32> = px.chunks(4).map(|p| p[0]).collect();
        assert!(full.values == first, "the first sample at full resolution");
        let opts = ReadOptions {
            level: LevelChoice::Fixed(1),
            ..ReadOptions::default()
        };
        let half = read_raster_bytes(path, &bytes, &opts).unwrap();
        assert_eq!((half.width, half.height), (300, 2));
        // pixel 0 of the overview: pixels 0, 1, 600, 601, coverage 0, 1, 0, 1
        assert_eq!(half.values[0], (0.5 + 300.5) / 2.0);
    }

    /// A one-sample float map with NaN for no value: overviews average the finite values
    /// only (a block with none stays NaN), and GDAL_NODATA says so in every IFD.
    #[test]
    fn float_maps_leave_nan_out_of_their_overviews() {
        let (w, h) = (1030usize, 2usize);
        let mut px: Vec<f32> = (0..w * h).map(|i| (i % w) as f32).collect();
        // block 0: one NaN of four; block 1: all NaN
        px[0] = f32::NAN;
        for k in [2, 3, w + 2, w + 3] {
            px[k] = f32::NAN;
        }
        let mut cog = CogWriter::new((w, h), (1, SampleType::F32), false, None).with_nodata("nan");
        cog.write_rows(bytemuck::cast_slice(&px)).unwrap();
        let bytes = cog.finish(Vec::new()).unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(&bytes)).unwrap();
        let nodata = dec.get_tag_ascii_string(tiff::tags::Tag::Unknown(42113)).unwrap();
        assert_eq!(nodata, "nan");
        dec.next_image().unwrap();
        assert_eq!(dec.dimensions().unwrap(), (515, 1));
        let ov = match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::F32(v) => v,
            other => panic!("{other:?}"),
        };
        assert_eq!(ov[0], (1.0 + 0.0 + 1.0) / 3.0, "the three finite values of block 0");
        assert!(ov[1].is_nan(), "no finite value in block 1");
        assert_eq!(ov[2], 4.5);
        assert_eq!(
            dec.get_tag_ascii_string(tiff::tags::Tag::Unknown(42113)).unwrap(),
            "nan"
        );
    }
}
