//! A minimal GeoTIFF writer (classic little-endian TIFF). [`encode`]: one band, strips or
//! tiles, uncompressed, LZW or Deflate, optional horizontal predictor, georeference and
//! GDAL nodata tags, for tests and tools that need rasters with known values.
//! The IFD pieces [`crate::raster::cog`] writes georeferenced images with (an affine
//! georeference and the source's CRS keys).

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

pub(super) struct Entry {
    tag: u16,
    kind: u16,
    count: u32,
    data: Vec<u8>,
}

pub(super) fn shorts(tag: u16, v: &[u16]) -> Entry {
    Entry {
        tag,
        kind: 3,
        count: v.len() as u32,
        data: v.iter().flat_map(|x| x.to_le_bytes()).collect(),
    }
}
pub(super) fn longs(tag: u16, v: &[u32]) -> Entry {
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
pub(super) fn ascii(tag: u16, s: &str) -> Entry {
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
pub(super) fn ifd_bytes(mut e: Vec<Entry>, chunks: ((u16, u16), &[u32], &[u32]), ifd_offset: usize) -> Vec<u8> {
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

/// The IFD entries of a `width x height` image of `samples` samples of `(bits, format)`,
/// Deflate, in strips of `rows_per_strip` rows (`None`: tiles, whose tags the caller
/// adds), the last sample alpha when `alpha`, with `geo`'s georeference (all but the
/// chunks' offsets and counts).
pub(super) fn pixel_entries(
    width: usize,
    height: usize,
    samples: usize,
    (bits, fmt): (u16, u16),
    rows_per_strip: Option<usize>,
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
        shorts(284, &[1]),
        shorts(339, &vec![fmt; samples]),
    ];
    if let Some(rows) = rows_per_strip {
        e.push(longs(278, &[rows as u32]));
    }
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
    pub(super) fn tags(self) -> (u16, u16) {
        match self {
            SampleType::U8 => (8, 1),
            SampleType::F32 => (32, 3),
        }
    }

    /// Bytes a sample.
    pub(super) fn bytes(self) -> usize {
        self.tags().0 as usize / 8
    }
}
