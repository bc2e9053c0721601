//! A minimal GeoTIFF writer (classic little-endian TIFF). [`encode`]: one band, strips or
//! tiles, uncompressed, LZW or Deflate, optional horizontal predictor, georeference and
//! GDAL nodata tags, for tests and tools that need rasters with known values.
//! [`StripWriter`]: an interleaved 8-bit or float image (plan views) with an affine
//! georeference and the source's CRS keys, written band by band in Deflate strips
//! compressed on every core.

use std::io::Write;

/// Sample type of the written raster.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TiffSample {
    /// Signed 16-bit integer.
    I16,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 32-bit integer.
    I32,
    /// 32-bit IEEE float.
    F32,
    /// 64-bit IEEE float.
    F64,
}

/// Compression of the written chunks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TiffCompression {
    /// Stored as is (tag 1).
    None,
    /// LZW (tag 5), MSB-first with the TIFF early code-size switch.
    Lzw,
    /// Deflate / zlib (tag 8).
    Deflate,
}

/// What to write.
#[derive(Clone, Debug)]
pub struct TiffSpec {
    /// Sample type.
    pub sample: TiffSample,
    /// Compression.
    pub compression: TiffCompression,
    /// `Some(n)`: n x n tiles; `None`: strips.
    pub tile: Option<usize>,
    /// Rows per strip when writing strips.
    pub rows_per_strip: usize,
    /// Horizontal differencing predictor (2) for integer samples.
    pub predictor: bool,
    /// `(west, north, dx, dy, geographic)`: cell-edge georeference.
    pub georef: Option<(f64, f64, f64, f64, bool)>,
    /// GDAL_NODATA tag text.
    pub nodata: Option<String>,
}

impl Default for TiffSpec {
    fn default() -> Self {
        TiffSpec {
            sample: TiffSample::F32,
            compression: TiffCompression::None,
            tile: None,
            rows_per_strip: 16,
            predictor: false,
            georef: None,
            nodata: None,
        }
    }
}

struct Entry {
    tag: u16,
    kind: u16,
    count: u32,
    data: Vec<u8>,
}

fn shorts(tag: u16, v: &[u16]) -> Entry {
    Entry {
        tag,
        kind: 3,
        count: v.len() as u32,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
fn longs(tag: u16, v: &[u32]) -> Entry {
    Entry {
        tag,
        kind: 4,
        count: v.len() as u32,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
fn doubles(tag: u16, v: &[f64]) -> Entry {
    Entry {
        tag,
        kind: 12,
        count: v.len() as u32,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
fn ascii(tag: u16, s: &str) -> Entry {
    let mut data = s.as_bytes().to_vec();
    data.push(0);
    Entry {
        tag,
        kind: 2,
        count: data.len() as u32,
        data,
    }
}

/// Encodes `values` (`width * height`, row 0 north) as a TIFF file in memory.
pub fn encode(width: usize, height: usize, values: &[f64], spec: &TiffSpec) -> Vec<u8> {
    assert_eq!(values.len(), width * height);
    let bps = match spec.sample {
        TiffSample::I16 | TiffSample::U16 => 2,
        TiffSample::I32 | TiffSample::F32 => 4,
        TiffSample::F64 => 8,
    };
    let (cw, ch) = match spec.tile {
        Some(t) => (t, t),
        None => (width, spec.rows_per_strip.min(height).max(1)),
    };
    let across = width.div_ceil(cw);
    let down = height.div_ceil(ch);
    let mut chunks = Vec::new();
    for cy in 0..down {
        for cx in 0..across {
            let rows = if spec.tile.is_some() {
                ch
            } else {
                ch.min(height - cy * ch)
            };
            let mut raw = Vec::with_capacity(rows * cw * bps);
            for r in 0..rows {
                let mut prev: i64 = 0;
                for c in 0..cw {
                    let (x, y) = (cx * cw + c, cy * ch + r);
                    let v = if x < width && y < height {
                        values[y * width + x]
                    } else {
                        0.0
                    };
                    let predict = spec.predictor && !matches!(spec.sample, TiffSample::F32 | TiffSample::F64);
                    match spec.sample {
                        TiffSample::I16 | TiffSample::U16 => {
                            let q = if spec.sample == TiffSample::I16 {
                                v as i16 as u16
                            } else {
                                v as u16
                            };
                            let out = if predict { q.wrapping_sub(prev as u16) } else { q };
                            prev = q as i64;
                            raw.extend_from_slice(&out.to_le_bytes());
                        }
                        TiffSample::I32 => {
                            let q = v as i32 as u32;
                            let out = if predict { q.wrapping_sub(prev as u32) } else { q };
                            prev = q as i64;
                            raw.extend_from_slice(&out.to_le_bytes());
                        }
                        TiffSample::F32 => raw.extend_from_slice(&(v as f32).to_le_bytes()),
                        TiffSample::F64 => raw.extend_from_slice(&v.to_le_bytes()),
                    }
                }
            }
            let data = match spec.compression {
                TiffCompression::None => raw,
                TiffCompression::Lzw => weezl::encode::Encoder::with_tiff_size_switch(weezl::BitOrder::Msb, 8)
                    .encode(&raw)
                    .expect("LZW encoding of an in-memory buffer"),
                TiffCompression::Deflate => {
                    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
                    e.write_all(&raw).expect("in-memory write");
                    e.finish().expect("in-memory write")
                }
            };
            chunks.push(data);
        }
    }

    let (fmt, bits) = match spec.sample {
        TiffSample::I16 => (2, 16),
        TiffSample::U16 => (1, 16),
        TiffSample::I32 => (2, 32),
        TiffSample::F32 => (3, 32),
        TiffSample::F64 => (3, 64),
    };
    let compression = match spec.compression {
        TiffCompression::None => 1,
        TiffCompression::Lzw => 5,
        TiffCompression::Deflate => 8,
    };
    let mut e = vec![
        longs(256, &[width as u32]),
        longs(257, &[height as u32]),
        shorts(258, &[bits]),
        shorts(259, &[compression]),
        shorts(262, &[1]),
        shorts(277, &[1]),
        shorts(284, &[1]),
        shorts(339, &[fmt]),
    ];
    if spec.predictor && !matches!(spec.sample, TiffSample::F32 | TiffSample::F64) {
        e.push(shorts(317, &[2]));
    }
    let chunk_tags = match spec.tile {
        Some(t) => {
            e.push(longs(322, &[t as u32]));
            e.push(longs(323, &[t as u32]));
            (324, 325)
        }
        None => {
            e.push(longs(278, &[ch as u32]));
            (273, 279)
        }
    };
    if let Some((west, north, dx, dy, geographic)) = spec.georef {
        e.push(doubles(33550, &[dx, dy, 0.0]));
        e.push(doubles(33922, &[0.0, 0.0, 0.0, west, north, 0.0]));
        let model = if geographic { 2 } else { 1 };
        e.push(shorts(34735, &[1, 1, 0, 2, 1024, 0, 1, model, 1025, 0, 1, 1]));
    }
    if let Some(nd) = &spec.nodata {
        e.push(ascii(42113, nd));
    }
    assemble(&chunks, e, chunk_tags)
}

/// A classic little-endian TIFF: header, `chunks`, then the IFD of `e` plus the chunks'
/// offsets and byte counts under the tags `chunk_tags` (offsets, counts).
fn assemble(chunks: &[Vec<u8>], e: Vec<Entry>, chunk_tags: (u16, u16)) -> Vec<u8> {
    let mut file = b"II*\0\0\0\0\0".to_vec();
    let mut offsets = Vec::new();
    for c in chunks {
        offsets.push(file.len() as u32);
        file.extend_from_slice(c);
        if file.len() % 2 == 1 {
            file.push(0);
        }
    }
    let counts: Vec<u32> = chunks.iter().map(|c| c.len() as u32).collect();
    let ifd_offset = file.len() as u32;
    file[4..8].copy_from_slice(&ifd_offset.to_le_bytes());
    file.extend_from_slice(&ifd_bytes(e, (chunk_tags, &offsets, &counts), ifd_offset as usize));
    file
}

/// The IFD of entries `e` plus the chunk offsets and byte counts (their tags, values),
/// placed at `ifd_offset`, with the values that do not fit an entry after it.
fn ifd_bytes(mut e: Vec<Entry>, chunks: ((u16, u16), &[u32], &[u32]), ifd_offset: usize) -> Vec<u8> {
    let ((offset_tag, count_tag), offsets, counts) = chunks;
    e.push(longs(offset_tag, offsets));
    e.push(longs(count_tag, counts));
    e.sort_by_key(|x| x.tag);
    let ifd_len = 2 + e.len() * 12 + 4;
    let mut extra_offset = ifd_offset + ifd_len;
    let mut ifd = (e.len() as u16).to_le_bytes().to_vec();
    let mut extra = Vec::new();
    for entry in &e {
        ifd.extend_from_slice(&entry.tag.to_le_bytes());
        ifd.extend_from_slice(&entry.kind.to_le_bytes());
        ifd.extend_from_slice(&entry.count.to_le_bytes());
        if entry.data.len() <= 4 {
            let mut v = entry.data.clone();
            v.resize(4, 0);
            ifd.extend_from_slice(&v);
        } else {
            ifd.extend_from_slice(&(extra_offset as u32).to_le_bytes());
            extra.extend_from_slice(&entry.data);
            extra_offset += entry.data.len();
            if extra.len() % 2 == 1 {
                extra.push(0);
                extra_offset += 1;
            }
        }
    }
    ifd.extend_from_slice(&0u32.to_le_bytes());
    ifd.extend_from_slice(&extra);
    ifd
}

/// Where a written image lies: pixel (column, row) corner to CRS coordinates,
/// `x = t[0] + t[1] col + t[2] row`, `y = t[3] + t[4] col + t[5] row` (GDAL's geotransform),
/// and the CRS keys.
#[derive(Clone, Debug)]
pub struct GeoTags {
    /// The geotransform.
    pub transform: [f64; 6],
    /// The CRS keys (GTRasterType is written as PixelIsArea, what the transform means);
    /// `None`: a minimal directory with only the model type.
    pub keys: Option<crate::raster::GeoKeys>,
    /// Model type for the minimal directory: true geographic, false projected.
    pub geographic: bool,
}

/// The GeoKeyDirectory of `keys` with GTRasterTypeGeoKey (1025) set to PixelIsArea.
fn area_directory(dir: &[u16]) -> Vec<u16> {
    let mut out = dir.to_vec();
    if out.len() < 4 {
        return vec![1, 1, 0, 1, 1025, 0, 1, 1];
    }
    let n = (out[3] as usize).min((out.len() - 4) / 4);
    for k in 0..n {
        let at = 4 + 4 * k;
        if out[at] == 1025 {
            out[at + 1] = 0;
            out[at + 2] = 1;
            out[at + 3] = 1;
            return out;
        }
    }
    // keys are sorted by id: insert 1025 in order
    let at = (0..n).find(|&k| out[4 + 4 * k] > 1025).map_or(4 + 4 * n, |k| 4 + 4 * k);
    out.splice(at..at, [1025, 0, 1, 1]);
    out[3] = n as u16 + 1;
    out
}

/// Rows per strip for rows of `row_bytes`: strips of about 1 MiB.
fn rows_per_strip_for(row_bytes: usize, height: usize) -> usize {
    ((1 << 20) / row_bytes.max(1)).clamp(1, height.max(1))
}

/// One strip, Deflate (zlib) at the fast level.
fn deflate_strip(strip: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(strip).expect("in-memory write");
    e.finish().expect("in-memory write")
}

/// The IFD entries of a `width x height` image of `samples` samples of `(bits, format)`
/// in Deflate strips of `rows_per_strip` rows, the last sample alpha when `alpha`, with
/// `geo`'s georeference (all but the strip offsets and counts).
fn pixel_entries(
    width: usize,
    height: usize,
    samples: usize,
    (bits, fmt): (u16, u16),
    rows_per_strip: usize,
    alpha: bool,
    geo: Option<&GeoTags>,
) -> Vec<Entry> {
    let photometric = if samples >= 3 { 2 } else { 1 };
    let mut e = vec![
        longs(256, &[width as u32]),
        longs(257, &[height as u32]),
        shorts(258, &vec![bits; samples]),
        shorts(259, &[8]),
        shorts(262, &[photometric]),
        shorts(277, &[samples as u16]),
        longs(278, &[rows_per_strip as u32]),
        shorts(284, &[1]),
        shorts(339, &vec![fmt; samples]),
    ];
    let colour = if photometric == 2 { 3 } else { 1 };
    if samples > colour {
        // the extra samples: unassociated alpha last, the others unspecified
        let mut extra = vec![0u16; samples - colour];
        if alpha {
            *extra.last_mut().expect("an extra sample") = 2;
        }
        e.push(shorts(338, &extra));
    }
    if let Some(g) = geo {
        let t = g.transform;
        if t[2] == 0.0 && t[4] == 0.0 {
            e.push(doubles(33550, &[t[1], -t[5], 0.0]));
            e.push(doubles(33922, &[0.0, 0.0, 0.0, t[0], t[3], 0.0]));
        } else {
            let m = [
                t[1], t[2], 0.0, t[0], t[4], t[5], 0.0, t[3], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
            ];
            e.push(doubles(34264, &m));
        }
        match &g.keys {
            Some(k) => {
                e.push(shorts(34735, &area_directory(&k.directory)));
                if !k.doubles.is_empty() {
                    e.push(doubles(34736, &k.doubles));
                }
                if let Some(a) = &k.ascii {
                    e.push(ascii(34737, a.trim_end_matches('\0')));
                }
            }
            None => {
                let model = if g.geographic { 2 } else { 1 };
                e.push(shorts(34735, &[1, 1, 0, 2, 1024, 0, 1, model, 1025, 0, 1, 1]));
            }
        }
    }
    e
}

/// The type of a written TIFF's samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleType {
    /// 8-bit unsigned.
    U8,
    /// 32-bit float, little-endian.
    F32,
}

impl SampleType {
    /// (BitsPerSample, SampleFormat).
    fn tags(self) -> (u16, u16) {
        match self {
            SampleType::U8 => (8, 1),
            SampleType::F32 => (32, 3),
        }
    }

    /// Bytes a sample.
    fn bytes(self) -> usize {
        self.tags().0 as usize / 8
    }
}

/// A TIFF written strip by strip as its rows arrive, so the whole image never has to be
/// in memory: the header first, each band of rows compressed (strips on every core) and
/// written, the IFD last. Classic TIFF: it fails past 4 GiB.
pub struct StripWriter<W: Write + std::io::Seek> {
    out: W,
    width: usize,
    height: usize,
    samples: usize,
    sample_type: SampleType,
    alpha: bool,
    geo: Option<GeoTags>,
    rows_per_strip: usize,
    offsets: Vec<u32>,
    counts: Vec<u32>,
    pos: u64,
    rows: usize,
}

impl<W: Write + std::io::Seek> StripWriter<W> {
    /// Starts a `width x height` image of `samples` samples of `sample_type` a pixel
    /// (the last alpha when `alpha`) with `geo`'s georeference, writing its header to
    /// `out`.
    pub fn new(
        mut out: W,
        (width, height): (usize, usize),
        (samples, sample_type): (usize, SampleType),
        alpha: bool,
        geo: Option<&GeoTags>,
    ) -> std::io::Result<StripWriter<W>> {
        out.write_all(b"II*\0\0\0\0\0")?;
        Ok(StripWriter {
            out,
            width,
            height,
            samples,
            sample_type,
            alpha,
            geo: geo.cloned(),
            rows_per_strip: rows_per_strip_for(width * samples * sample_type.bytes(), height),
            offsets: Vec::new(),
            counts: Vec::new(),
            pos: 8,
            rows: 0,
        })
    }

    /// Rows per strip: bands given to [`StripWriter::write_rows`] hold a whole number of
    /// strips (but the last).
    pub fn rows_per_strip(&self) -> usize {
        self.rows_per_strip
    }

    /// Compresses and writes the next rows (`width * samples` samples each, as bytes):
    /// whole strips, except for the image's last rows.
    pub fn write_rows(&mut self, bytes: &[u8]) -> Result<(), String> {
        use rayon::prelude::*;
        let row_bytes = self.width * self.samples * self.sample_type.bytes();
        let rows = bytes.len() / row_bytes.max(1);
        if bytes.len() != rows * row_bytes || self.rows + rows > self.height {
            return Err(format!(
                "{} bytes do not continue a {} x {} image",
                bytes.len(),
                self.width,
                self.height
            ));
        }
        if !rows.is_multiple_of(self.rows_per_strip) && self.rows + rows != self.height {
            return Err(format!("{rows} rows are not whole strips of {}", self.rows_per_strip));
        }
        let strips: Vec<Vec<u8>> = bytes
            .par_chunks(row_bytes * self.rows_per_strip)
            .map(deflate_strip)
            .collect();
        for s in strips {
            let padded = s.len() as u64 + (s.len() % 2) as u64;
            if self.pos + padded > (u32::MAX as u64) - (1 << 20) {
                return Err(format!("{} bytes is over classic TIFF's 4 GiB", self.pos + padded));
            }
            self.out.write_all(&s).map_err(|e| e.to_string())?;
            if s.len() % 2 == 1 {
                self.out.write_all(&[0]).map_err(|e| e.to_string())?;
            }
            self.offsets.push(self.pos as u32);
            self.counts.push(s.len() as u32);
            self.pos += padded;
        }
        self.rows += rows;
        Ok(())
    }

    /// Writes the IFD after the last strip and points the header at it; every row must
    /// have been written.
    pub fn finish(mut self) -> Result<W, String> {
        if self.rows != self.height {
            return Err(format!("{} of {} rows written", self.rows, self.height));
        }
        let e = pixel_entries(
            self.width,
            self.height,
            self.samples,
            self.sample_type.tags(),
            self.rows_per_strip,
            self.alpha,
            self.geo.as_ref(),
        );
        let io = |e: std::io::Error| e.to_string();
        self.out
            .write_all(&ifd_bytes(
                e,
                ((273, 279), &self.offsets, &self.counts),
                self.pos as usize,
            ))
            .map_err(io)?;
        self.out.seek(std::io::SeekFrom::Start(4)).map_err(io)?;
        self.out.write_all(&(self.pos as u32).to_le_bytes()).map_err(io)?;
        self.out.flush().map_err(io)?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_written_band_by_band_read_back_as_the_image() {
        // rows of 300 000 bytes: 3 rows a strip, 10 rows in all (the last strip short)
        let (w, h) = (75_000usize, 10usize);
        let rgba: Vec<u8> = (0..w * h * 4).map(|i| ((i * 7919) % 251) as u8).collect();
        let rgba_writer = || {
            StripWriter::new(
                std::io::Cursor::new(Vec::new()),
                (w, h),
                (4, SampleType::U8),
                true,
                None,
            )
            .unwrap()
        };
        let mut tif = rgba_writer();
        assert_eq!(tif.rows_per_strip(), 3);
        assert!(tif.write_rows(&rgba[..2 * w * 4]).is_err(), "not whole strips");
        for band in rgba.chunks(6 * w * 4) {
            tif.write_rows(band).unwrap();
        }
        let bytes = tif.finish().unwrap().into_inner();
        let mut dec = tiff::decoder::Decoder::new(std::io::Cursor::new(bytes)).unwrap();
        assert_eq!(dec.dimensions().unwrap(), (w as u32, h as u32));
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::U8(v) => assert!(v == rgba, "pixels differ"),
            other => panic!("{other:?}"),
        }
        let short = rgba_writer();
        assert!(short.finish().is_err(), "missing rows are an error");
    }
}
