//! Elevation and data rasters: loading from GeoTIFF, ESRI ASCII grid, SRTM `.hgt` and
//! grayscale PNG into one in-memory form.
//!
//! Every reader returns a [`Raster`]: `f32` cells, row 0 at the north (top) edge,
//! nodata and non-finite cells as NaN, plus the georeference when the file has one.

mod asc;
pub mod cog;
pub mod crs;
mod geotiff;
mod hgt;
pub mod level;
pub mod placement;
mod png;
mod tiff_chunks;
pub mod tiff_writer;

pub use geotiff::decode_with_chunk_reader;
pub use hgt::parse_tile_name;

use std::path::Path;

use rayon::prelude::*;

use crate::error::{Error, Result};

/// Largest raster the TIFF decoder is allowed to allocate for, in cells (the memory
/// budget, [`check_size`], is the limit that applies first).
pub const MAX_RASTER_CELLS: usize = 4_000_000_000;

/// Mean Earth radius (IUGG), metres: converts geographic cell sizes to metres.
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// Where a raster lies: cell-edge extent (PixelIsArea) in its CRS units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeoRef {
    /// X (easting or longitude) of the west edge of column 0.
    pub west: f64,
    /// Y (northing or latitude) of the north edge of row 0.
    pub north: f64,
    /// Cell width in CRS units (> 0).
    pub dx: f64,
    /// Cell height in CRS units (> 0; rows go south).
    pub dy: f64,
    /// True when the CRS units are degrees of longitude/latitude.
    pub geographic: bool,
    /// Ground metres per CRS unit for projected CRSs, at the raster's centre (1 for true
    /// metres; cos(latitude) for Web Mercator, whose "metres" grow toward the poles).
    pub ground_scale: f64,
}

impl GeoRef {
    /// Cell size in metres (dx east-west, dy north-south) for a raster of `height` rows;
    /// geographic cells are converted at the raster's centre latitude.
    pub fn cell_size_m(&self, height: usize) -> (f64, f64) {
        if self.geographic {
            let lat_c = self.north - self.dy * height as f64 / 2.0;
            let m_per_deg = EARTH_RADIUS_M * std::f64::consts::PI / 180.0;
            (self.dx * m_per_deg * lat_c.to_radians().cos(), self.dy * m_per_deg)
        } else {
            (self.dx * self.ground_scale, self.dy * self.ground_scale)
        }
    }

    /// CRS coordinates of the point at fractional UV `(u, v)` of a raster of this georef.
    pub fn uv_to_crs(&self, u: f64, v: f64, width: usize, height: usize) -> (f64, f64) {
        (
            self.west + u * self.dx * width as f64,
            self.north - v * self.dy * height as f64,
        )
    }

    /// The georeference of a level of `w x h` cells of a raster of `full_w x full_h`
    /// cells with this georeference: the same extent, larger cells.
    pub fn for_level(&self, full_w: usize, full_h: usize, w: usize, h: usize) -> GeoRef {
        GeoRef {
            dx: self.dx * full_w as f64 / w as f64,
            dy: self.dy * full_h as f64 / h as f64,
            ..*self
        }
    }

    /// Fractional UV of CRS point `(x, y)` on a raster of this georef.
    pub fn crs_to_uv(&self, x: f64, y: f64, width: usize, height: usize) -> (f64, f64) {
        (
            (x - self.west) / (self.dx * width as f64),
            (self.north - y) / (self.dy * height as f64),
        )
    }
}

/// A single-band raster in memory.
#[derive(Clone, Debug)]
pub struct Raster {
    /// Columns.
    pub width: usize,
    /// Rows (row 0 is north / top).
    pub height: usize,
    /// Cell values in file units (metres for DEMs), NaN for nodata.
    pub values: Vec<f32>,
    /// Georeference, when the file carries one.
    pub georef: Option<GeoRef>,
    /// The GeoTIFF's CRS keys, to write them back out (GeoTIFF sources only).
    pub geokeys: Option<GeoKeys>,
    /// Full-resolution cells per cell of this raster along each axis (1, or `2^level`
    /// when a reduced level was read: [`ReadOptions::level`]).
    pub factor: usize,
    /// Full-resolution cells (columns, rows) this raster covers: the file's, or a
    /// window's.
    pub full_size: (usize, usize),
    /// The whole file's full-resolution size (columns, rows), whatever window was read.
    pub file_size: (usize, usize),
    /// The whole file's georeference at full resolution, whatever window and level were
    /// read: metres per CRS unit, and the default layers' scale, come from it, so that a
    /// window of a file is measured like the whole file.
    pub file_georef: Option<GeoRef>,
    /// The WKT of a `.prj` file beside it, when there is one ([`read_raster`] only).
    pub prj: Option<String>,
    /// What one unit of `values` is in the file's units: 1, or the power of ten that
    /// 64-bit values past single precision were divided by ([`narrowing_unit`]).
    pub unit: f64,
}

/// The power of ten `10^k` that brings `max_abs` (the largest finite magnitude of a
/// raster's 64-bit values) into 1..10 where f32 cannot hold such values well (past 1e30,
/// or nonzero under 1e-30); 1 otherwise.
pub fn narrowing_unit(max_abs: f64) -> f64 {
    if max_abs.is_finite() && max_abs > 0.0 && !(1e-30..=1e30).contains(&max_abs) {
        // the f64 nearest 10^k (powi rounds on the way: 1.0000000000000006e299)
        format!("1e{}", max_abs.log10().floor() as i32).parse().unwrap_or(1.0)
    } else {
        1.0
    }
}

/// 64-bit values as f32 cells in the unit [`narrowing_unit`] picks for the values that
/// are not `holes` (compared in f64: [`Holes::is_hole_f64`]), and that unit; where the unit
/// is not 1 the holes are NaN already.
pub fn narrow_f64(values: &[f64], holes: &Holes) -> (Vec<f32>, f64) {
    let max = values
        .iter()
        .filter(|v| !holes.is_hole_f64(**v))
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let unit = narrowing_unit(max);
    let narrow = |v: f64| match unit {
        1.0 => v as f32,
        _ if holes.is_hole_f64(v) => f32::NAN,
        _ => (v / unit) as f32,
    };
    (values.iter().map(|&v| narrow(v)).collect(), unit)
}

/// A GeoTIFF's coordinate reference system as its keys: GeoKeyDirectory, GeoDoubleParams
/// and GeoAsciiParams, copied verbatim into plan views written as GeoTIFF.
#[derive(Clone, Debug, PartialEq)]
pub struct GeoKeys {
    /// GeoKeyDirectoryTag (34735).
    pub directory: Vec<u16>,
    /// GeoDoubleParamsTag (34736).
    pub doubles: Vec<f64>,
    /// GeoAsciiParamsTag (34737).
    pub ascii: Option<String>,
    /// Metres per CRS linear unit (1 for metres and degrees): [`GeoRef`] holds metres.
    pub unit_m: f64,
}

impl GeoKeys {
    /// The value of GeoKey `id` when it is stored in the directory itself (a SHORT).
    pub fn key(&self, id: u16) -> Option<u16> {
        self.directory
            .chunks_exact(4)
            .skip(1)
            .find(|k| k[0] == id && k[1] == 0)
            .map(|k| k[3])
    }

    /// The text of GeoKey `id` when it is stored in GeoAsciiParams, without its `|`
    /// terminator.
    pub fn ascii_key(&self, id: u16) -> Option<&str> {
        let k = self
            .directory
            .chunks_exact(4)
            .skip(1)
            .find(|k| k[0] == id && k[1] == 34737)?;
        let ascii = self.ascii.as_deref()?;
        let (count, offset) = (k[2] as usize, k[3] as usize);
        let text = ascii.get(offset..offset.checked_add(count)?.min(ascii.len()))?;
        Some(text.trim_end_matches(['|', '\0']))
    }
}

impl Raster {
    /// Value of cell (col i, row j).
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> f32 {
        self.values[j * self.width + i]
    }

    /// This full-resolution raster reduced by `factor` (a power of two, [`level`]), its
    /// georeference scaled so the extent stays the same.
    pub fn reduced(self, factor: usize) -> Raster {
        if factor <= 1 {
            return self;
        }
        let (w, h, values) = level::reduce(&self.values, self.width, self.height, factor);
        Raster {
            georef: self.georef.map(|g| g.for_level(self.width, self.height, w, h)),
            width: w,
            height: h,
            values,
            factor: self.factor * factor,
            ..self
        }
    }

    /// Minimum and maximum of the valid cells, if any.
    pub fn valid_range(&self) -> Option<(f32, f32)> {
        let mut it = self.values.iter().copied().filter(|v| v.is_finite());
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), v| (lo.min(v), hi.max(v))))
    }
}

/// Options for reading rasters that do not carry everything themselves.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Extra nodata value to treat as a hole (in file units), on top of the file's own.
    pub nodata: Option<f64>,
    /// Metres per grey level for PNG elevation (default 1).
    pub elevation_scale: Option<f64>,
    /// Metres added after scaling PNG grey levels (default 0).
    pub elevation_offset: Option<f64>,
    /// Memory budget for the raster while it is rendered, bytes
    /// ([`crate::budget::BYTES_PER_DEM_CELL`] a cell); `None`: [`crate::budget::budget`]'s default.
    pub max_bytes: Option<u64>,
    /// The level to read ([`level`]): full resolution (the default), a fixed level, or
    /// the coarsest level a view needs. GeoTIFFs are reduced while their chunks stream in
    /// (from the file's own overviews where it has them); other formats are read whole,
    /// then reduced.
    pub level: level::LevelChoice,
    /// Only the cells inside this rectangle, `[west, south, east, north]` in the
    /// raster's CRS units (like `gdal_translate -projwin`, whole cells that touch it);
    /// a tiled GeoTIFF reads only the tiles under it. `None`: the whole raster.
    pub window: Option<[f64; 4]>,
}

/// The full-resolution columns and rows of a `width x height` raster with `georef` that
/// `window` (`[west, south, east, north]`, CRS units) touches, or why there are none.
pub fn pixel_window(
    path: &Path,
    georef: Option<&GeoRef>,
    (width, height): (usize, usize),
    window: [f64; 4],
) -> Result<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let [west, south, east, north] = window;
    if !window.iter().all(|v| v.is_finite()) || west >= east || south >= north {
        return Err(Error::Usage(format!(
            "window {window:?}: needs finite [west, south, east, north] with west < east and south < north"
        )));
    }
    let g = georef.ok_or_else(|| {
        Error::input(
            path,
            "a window is given in CRS units, but the raster has no georeference",
        )
    })?;
    let range = |lo: f64, hi: f64, n: usize| {
        let (a, b) = (lo.floor().max(0.0), hi.ceil().min(n as f64));
        (a < b).then_some(a as usize..b as usize)
    };
    let cols = range((west - g.west) / g.dx, (east - g.west) / g.dx, width);
    let rows = range((g.north - north) / g.dy, (g.north - south) / g.dy, height);
    match (cols, rows) {
        (Some(c), Some(r)) => Ok((c, r)),
        _ => Err(Error::input(
            path,
            format!(
                "window {window:?} does not overlap the raster's extent [{}, {}, {}, {}]",
                g.west,
                g.north - g.dy * height as f64,
                g.west + g.dx * width as f64,
                g.north
            ),
        )),
    }
}

/// Cells `cols x rows` of a row-major `width`-wide grid, as a grid of their own.
pub fn crop(values: &[f32], width: usize, cols: std::ops::Range<usize>, rows: std::ops::Range<usize>) -> Vec<f32> {
    rows.flat_map(|j| values[j * width + cols.start..j * width + cols.end].iter().copied())
        .collect()
}

/// The raster formats drape reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// TIFF / GeoTIFF.
    GeoTiff,
    /// ESRI ASCII grid (`.asc`).
    EsriAscii,
    /// SRTM `.hgt` tile.
    Hgt,
    /// 8/16-bit grayscale PNG.
    Png,
}

/// Picks the format from the file's first bytes, falling back to the extension.
pub fn detect_format(path: &Path, head: &[u8]) -> Result<Format> {
    if head.starts_with(b"II*\0")
        || head.starts_with(b"MM\0*")
        || head.starts_with(b"II+\0")
        || head.starts_with(b"MM\0+")
    {
        return Ok(Format::GeoTiff);
    }
    if head.starts_with(b"\x89PNG\r\n\x1a\n") {
        return Ok(Format::Png);
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "hgt" => Ok(Format::Hgt),
        "asc" | "grd" => Ok(Format::EsriAscii),
        "tif" | "tiff" | "gtiff" => Err(Error::input(path, "not a TIFF file (bad magic bytes)")),
        "png" => Err(Error::input(path, "not a PNG file (bad magic bytes)")),
        _ => {
            let text = String::from_utf8_lossy(&head[..head.len().min(64)]).to_ascii_lowercase();
            if text.trim_start().starts_with("ncols") || text.trim_start().starts_with("nrows") {
                Ok(Format::EsriAscii)
            } else {
                Err(Error::input(
                    path,
                    "unknown raster format (expected GeoTIFF .tif, ESRI ASCII .asc, SRTM .hgt or grayscale .png)",
                ))
            }
        }
    }
}

/// Reads a raster from `path`, choosing the reader from its contents and extension.
/// Nodata and non-finite cells become NaN; a raster with no valid cell is refused. A
/// GeoTIFF is read chunk by chunk from the open file; other formats whole.
pub fn read_raster(path: &Path, opts: &ReadOptions) -> Result<Raster> {
    let raster = read_raster_maybe_empty(path, opts)?;
    with_a_valid_cell(path, raster)
}

/// [`read_raster`] for a part of a raster that may hold no valid cell (a map tile's
/// window over nodata): everything else is checked as there.
pub fn read_raster_maybe_empty(path: &Path, opts: &ReadOptions) -> Result<Raster> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len == 0 {
        return Err(Error::input(path, "file is empty"));
    }
    let mut head = [0u8; 64];
    let n = {
        use std::io::Read;
        let mut f = &file;
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]).map_err(|e| Error::io(path, e))? {
                0 => break,
                k => n += k,
            }
        }
        std::io::Seek::rewind(&mut f).map_err(|e| Error::io(path, e))?;
        n
    };
    let prj = sidecar_prj(path)?;
    let mut raster = if detect_format(path, &head[..n])? == Format::GeoTiff {
        with_a_sound_georef(path, geotiff::read_file(path, &file, len, opts)?)?
    } else {
        drop(file);
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        read_raster_bytes_maybe_empty(path, &bytes, opts)?
    };
    raster.prj = prj;
    Ok(raster)
}

/// Largest `.prj` sidecar read, bytes (a WKT is a few kilobytes).
const MAX_PRJ_BYTES: u64 = 1 << 20;

/// The WKT in the `.prj` beside `path`, if there is one.
fn sidecar_prj(path: &Path) -> Result<Option<String>> {
    let prj = path.with_extension("prj");
    if prj == path || !prj.is_file() {
        return Ok(None);
    }
    let len = std::fs::metadata(&prj).map_err(|e| Error::io(&prj, e))?.len();
    if len > MAX_PRJ_BYTES {
        return Err(Error::input(&prj, format!("{len} bytes is too long for a WKT CRS")));
    }
    let bytes = std::fs::read(&prj).map_err(|e| Error::io(&prj, e))?;
    let text = String::from_utf8(bytes).map_err(|_| Error::input(&prj, "is not UTF-8 text (a WKT CRS)"))?;
    Ok(Some(text))
}

/// Like [`read_raster`] for a file already in memory (`path` names it in errors and
/// supplies the extension and, for `.hgt`, the tile position).
pub fn read_raster_bytes(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    let raster = read_raster_bytes_maybe_empty(path, bytes, opts)?;
    with_a_valid_cell(path, raster)
}

/// [`read_raster_bytes`] for a part of a raster that may hold no valid cell.
pub fn read_raster_bytes_maybe_empty(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    if bytes.is_empty() {
        return Err(Error::input(path, "file is empty"));
    }
    let format = detect_format(path, &bytes[..bytes.len().min(64)])?;
    let raster = match format {
        // masked and reduced while its chunks are decoded
        Format::GeoTiff => geotiff::read(path, bytes, opts)?,
        Format::EsriAscii => masked_and_reduced(path, asc::read(path, bytes, opts)?, opts)?,
        Format::Hgt => masked_and_reduced(path, hgt::read(path, bytes, opts)?, opts)?,
        Format::Png => masked_and_reduced(path, png::read(path, bytes, opts)?, opts)?,
    };
    with_a_sound_georef(path, raster)
}

/// A raster read whole at full resolution with its holes (non-finite cells and
/// `opts.nodata`) set to NaN, cut to `opts.window`, then reduced to the level `opts`
/// asks for.
fn masked_and_reduced(path: &Path, mut raster: Raster, opts: &ReadOptions) -> Result<Raster> {
    let holes = Holes::new(opts.nodata);
    raster.values.par_chunks_mut(1 << 16).for_each(|c| holes.mask(c));
    if let Some(w) = opts.window {
        let (cols, rows) = pixel_window(path, raster.georef.as_ref(), (raster.width, raster.height), w)?;
        raster.values = crop(&raster.values, raster.width, cols.clone(), rows.clone());
        raster.georef = raster.georef.map(|g| GeoRef {
            west: g.west + cols.start as f64 * g.dx,
            north: g.north - rows.start as f64 * g.dy,
            ..g
        });
        (raster.width, raster.height) = (cols.len(), rows.len());
        raster.full_size = (cols.len(), rows.len());
    }
    let level = opts.level.choose(raster.width, raster.height);
    Ok(raster.reduced(1 << level))
}

/// `raster`, or an error when its georeference cannot be.
fn with_a_sound_georef(path: &Path, raster: Raster) -> Result<Raster> {
    if let Some(g) = raster.file_georef {
        check_georef(&g, raster.file_size).map_err(|m| Error::input(path, format!("georeference: {m}")))?;
    }
    Ok(raster)
}

/// `raster`, or an error when it has no valid cell.
fn with_a_valid_cell(path: &Path, raster: Raster) -> Result<Raster> {
    if !raster.values.par_iter().any(|v| v.is_finite()) {
        return Err(Error::input(path, "raster has no valid cell (all nodata or NaN)"));
    }
    Ok(raster)
}

/// Why a file's georeference (`size` cells) cannot be right, if it cannot: corners not
/// finite, cells not positive, or (geographic) rows past a pole, more than a cell beyond
/// latitude 90 (a pixel-is-point global grid reaches half a cell past it).
pub fn check_georef(g: &GeoRef, (w, h): (usize, usize)) -> std::result::Result<(), String> {
    let (east, south) = (g.west + g.dx * w as f64, g.north - g.dy * h as f64);
    if !([g.west, g.north, east, south].iter().all(|v| v.is_finite()) && g.dx > 0.0 && g.dy > 0.0) {
        return Err(format!(
            "corner ({}, {}) with cells of {} x {} CRS units is not a finite extent of positive cells",
            g.west, g.north, g.dx, g.dy
        ));
    }
    if g.geographic && (g.north > 90.0 + g.dy || south < -90.0 - g.dy) {
        return Err(format!(
            "its rows run from latitude {} to {}, past a pole (+-90 degrees): the geotransform or the CRS is wrong",
            g.north, south
        ));
    }
    Ok(())
}

/// Which cell values are holes: non-finite values and the nodata values given.
#[derive(Clone, Debug, Default)]
pub struct Holes {
    nodata: Vec<f64>,
}

impl Holes {
    /// Holes for the nodata value `nodata`, if any, besides non-finite values.
    pub fn new(nodata: Option<f64>) -> Holes {
        Holes {
            nodata: nodata.into_iter().collect(),
        }
    }

    /// These holes and the nodata value `nodata` too.
    pub fn and(mut self, nodata: Option<f64>) -> Holes {
        self.nodata.extend(nodata);
        self
    }

    /// True when `v` is a hole: not finite, equal to a nodata value compared in `f32` (as
    /// stored), or within 1e-6 relative of a huge finite sentinel (-3.4e38 may be written
    /// with a rounding difference). A non-finite nodata value (-inf, which GDAL writes)
    /// matches only itself.
    #[inline]
    pub fn is_hole(&self, v: f32) -> bool {
        !v.is_finite()
            || self
                .nodata
                .iter()
                .any(|&nd| v == nd as f32 || (Holes::is_sentinel(nd) && ((v as f64) - nd).abs() <= 1e-6 * nd.abs()))
    }

    /// [`Holes::is_hole`] for a 64-bit value before it is narrowed (values past single
    /// precision, [`narrowing_unit`]): the nodata values compared in f64.
    #[inline]
    pub fn is_hole_f64(&self, v: f64) -> bool {
        !v.is_finite()
            || self
                .nodata
                .iter()
                .any(|&nd| v == nd || (Holes::is_sentinel(nd) && (v - nd).abs() <= 1e-6 * nd.abs()))
    }

    /// A huge finite nodata value, matched within 1e-6 relative.
    fn is_sentinel(nd: f64) -> bool {
        nd.is_finite() && nd.abs() > 1e30
    }

    /// Sets every hole of `cells` ([`Holes::is_hole`]) to NaN: in loops the compiler
    /// vectorises for no nodata value or one compared exactly (the usual cases).
    pub fn mask(&self, cells: &mut [f32]) {
        let hole_to_nan = |v: &mut f32, hole: bool| *v = if hole { f32::NAN } else { *v };
        match self.nodata.as_slice() {
            [] => cells.iter_mut().for_each(|v| hole_to_nan(v, !v.is_finite())),
            &[nd] if !Holes::is_sentinel(nd) => {
                let nd = nd as f32;
                cells
                    .iter_mut()
                    .for_each(|v| hole_to_nan(v, !v.is_finite() || *v == nd));
            }
            _ => cells.iter_mut().for_each(|v| hole_to_nan(v, self.is_hole(*v))),
        }
    }
}

/// Refuses a header claiming more than [`MAX_RASTER_CELLS`] cells.
pub(crate) fn check_cell_cap(path: &Path, width: usize, height: usize) -> Result<()> {
    if (width as u128) * (height as u128) > MAX_RASTER_CELLS as u128 {
        return Err(Error::input(
            path,
            format!("raster is {width} x {height} cells, more than the limit of {MAX_RASTER_CELLS}"),
        ));
    }
    Ok(())
}

/// Checks a header's claimed size against the memory budget before anything is allocated.
pub(crate) fn check_size(path: &Path, width: usize, height: usize, opts: &ReadOptions) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::input(path, format!("raster has zero size ({width} x {height})")));
    }
    let cells = (width as u128) * (height as u128);
    let bytes = cells
        .saturating_mul(crate::budget::BYTES_PER_DEM_CELL as u128)
        .min(u64::MAX as u128) as u64;
    let budget = opts.max_bytes.unwrap_or_else(|| crate::budget::budget(None));
    check_cell_cap(path, width, height)?;
    crate::budget::check(&[("the raster", bytes)], budget, opts.max_bytes.is_some())
        .map_err(|m| Error::input(path, format!("raster is {width} x {height} cells: {m}")))
}
