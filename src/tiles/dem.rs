//! The DEM a tile pyramid is cut from: where its cells lie (georeference, cell size,
//! levels), how Web Mercator positions reach its CRS, its extent in longitude and
//! latitude, and the zooms a pyramid of it gets by default.

use std::path::{Path, PathBuf};

use super::pyramid::{self, Scheme};
use crate::error::{Error, Result};
use crate::raster::crs::{Crs, CrsTransform};
use crate::raster::level;
use crate::raster::{GeoRef, ReadOptions};
use crate::settings::Settings;
use crate::surface::HeightField;

/// The DEM a pyramid is cut from: where it is, how its cells lie, and how positions
/// reach it.
pub(super) struct DemGeometry {
    /// The file (named in messages).
    pub path: PathBuf,
    /// Its bytes, when the DEM is the embedded default's.
    pub(super) embedded: Option<&'static [u8]>,
    /// How it is read (nodata, elevation scale; level and window set per tile).
    pub(super) read: ReadOptions,
    /// Full-resolution cells (columns, rows).
    pub cells: (usize, usize),
    /// Full-resolution georeference: the file's, or for a DEM without one a grid of
    /// unit cells with its north-west corner at (0, 0).
    pub georef: GeoRef,
    /// True when the file is georeferenced.
    pub referenced: bool,
    /// True when a window can be read without the rest (a georeferenced GeoTIFF);
    /// other DEMs are read whole, once per level.
    pub(super) windowed: bool,
    /// World metres (the frame spots are placed in) per georeference unit, (x, y).
    pub per_unit: (f64, f64),
    /// A full-resolution cell, metres.
    pub cell_m: (f64, f64),
    /// Vertical exaggeration of the shading normals.
    pub exaggeration: f32,
    /// Longitude/latitude (WGS 84, degrees) to the DEM's CRS (its native units); `None`
    /// when the DEM is in WGS 84 longitude/latitude already.
    pub from_wgs84: Option<CrsTransform>,
    /// The DEM CRS's native units per georeference unit (a foot CRS is held in metres).
    pub native_per_unit: f64,
}

impl DemGeometry {
    /// The georeference of level `l` (cells of `2^l` full cells, the whole extent) and
    /// its size in cells.
    pub fn level(&self, l: u32) -> (GeoRef, (usize, usize)) {
        let (w, h) = self.cells;
        let (lw, lh) = level::size(w, h, 1 << l);
        (self.georef.for_level(w, h, lw, lh), (lw, lh))
    }
}

/// The level a heightfield read for the whole DEM holds (for notes).
pub(super) fn hf_level(hf: &HeightField, dem: &DemGeometry) -> u32 {
    (dem.cells.0 as f64 / hf.width.max(1) as f64).log2().round().max(0.0) as u32
}

/// How the pyramid reaches the DEM `hf` (the pipeline's whole-DEM read) came from.
pub(super) fn dem_geometry(
    settings: &Settings,
    hf: &HeightField,
    path: &Path,
    embedded: Option<&'static [u8]>,
) -> Result<DemGeometry> {
    let file = hf
        .file
        .as_deref()
        .ok_or_else(|| Error::Internal("a DEM without its file".into()))?;
    let cells = file.cells;
    let cell_m = file.cell_m;
    if !(cell_m.0 > 0.0 && cell_m.1 > 0.0) {
        return Err(Error::Internal("the DEM's cell size was not measured".into()));
    }
    let (georef, referenced) = match file.georef {
        Some(g) => (g, true),
        None => (
            GeoRef {
                west: 0.0,
                north: 0.0,
                dx: 1.0,
                dy: 1.0,
                geographic: false,
                ground_scale: 1.0,
            },
            false,
        ),
    };
    let head = match embedded {
        Some(b) => b[..b.len().min(64)].to_vec(),
        None => {
            use std::io::Read;
            let mut h = Vec::new();
            std::fs::File::open(path)
                .and_then(|f| f.take(64).read_to_end(&mut h))
                .map_err(|e| Error::io(path, e))?;
            h
        }
    };
    let windowed = referenced && crate::raster::detect_format(path, &head)? == crate::raster::Format::GeoTiff;
    Ok(DemGeometry {
        path: path.to_path_buf(),
        embedded,
        read: crate::pipeline::dem_read_options(settings),
        cells,
        georef,
        referenced,
        windowed,
        per_unit: (cell_m.0 / georef.dx, cell_m.1 / georef.dy),
        cell_m,
        exaggeration: hf.exaggeration,
        from_wgs84: None,
        native_per_unit: crate::pipeline::to_native(hf.geokeys.as_ref()),
    })
}

/// WGS 84 longitude/latitude.
fn wgs84() -> Crs {
    Crs::from_epsg(4326).expect("EPSG:4326 is built in")
}

/// The DEM's CRS for Web Mercator tiles: the scene's, its file's, or WGS 84 for a
/// geographic DEM that names none; an error for a projected one that names none.
fn dem_crs_for_tiles(settings: &Settings, hf: &HeightField) -> Result<Crs> {
    if let Some(c) = crate::pipeline::dem_crs(settings, hf)? {
        return Ok(c);
    }
    let path = hf.file.as_ref().map_or_else(PathBuf::new, |f| f.path.clone());
    match hf.georef {
        Some(g) if g.geographic => Ok(wgs84()),
        _ => Err(Error::input(
            &path,
            "names no CRS (no GeoTIFF keys, no .prj), so its place in Web Mercator is unknown: set surface.crs (e.g. \"EPSG:32616\") or use --scheme grid",
        )),
    }
}

/// The transform from WGS 84 longitude/latitude to the DEM's CRS, `None` when that is
/// WGS 84 itself.
pub(super) fn from_wgs84(settings: &Settings, hf: &HeightField) -> Result<Option<CrsTransform>> {
    let crs = dem_crs_for_tiles(settings, hf)?;
    let geo = wgs84();
    Ok((!crs.same_as(&geo)).then(|| CrsTransform::new(&geo, &crs)))
}

/// The DEM's extent as WGS 84 longitude/latitude: its edges, 64 points a side, carried
/// out of its CRS.
pub(super) fn lonlat_bounds(
    settings: &Settings,
    hf: &HeightField,
    dem: &DemGeometry,
    notes: &mut Vec<String>,
) -> Result<[f64; 4]> {
    let crs = dem_crs_for_tiles(settings, hf)?;
    let geo = wgs84();
    let to = (!crs.same_as(&geo)).then(|| CrsTransform::new(&crs, &geo));
    notes.push(format!(
        "tiles: Web Mercator (EPSG:3857) from the DEM's {}",
        if to.is_some() {
            "CRS"
        } else {
            "WGS 84 longitude/latitude"
        }
    ));
    let g = &dem.georef;
    let (w, h) = (dem.cells.0 as f64, dem.cells.1 as f64);
    let mut points = Vec::with_capacity(4 * 65);
    const N: usize = 64;
    for k in 0..=N {
        let t = k as f64 / N as f64;
        for (u, v) in [(t, 0.0), (t, 1.0), (0.0, t), (1.0, t)] {
            let (x, y) = (g.west + u * w * g.dx, g.north - v * h * g.dy);
            let (x, y) = (x * dem.native_per_unit, y * dem.native_per_unit);
            let (lon, lat) = match &to {
                Some(t) => t.apply(x, y).ok_or_else(|| {
                    Error::input(
                        &dem.path,
                        format!("its corner region ({x}, {y}) has no longitude/latitude in its CRS"),
                    )
                })?,
                None => (x, y),
            };
            points.push((lon, lat));
        }
    }
    // a projected DEM across the antimeridian comes back with longitudes wrapped into
    // -180..180 (edges at 179 and -179): where taking the western ones past 180 spans
    // less, that is the DEM's extent (from 179 to 181, not -179 to 179)
    let span = |shift: f64| {
        points.iter().fold(
            [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY],
            |b, &(lon, lat)| {
                let lon = if lon < 0.0 { lon + shift } else { lon };
                [b[0].min(lon), b[1].min(lat), b[2].max(lon), b[3].max(lat)]
            },
        )
    };
    let (plain, wrapped) = (span(0.0), span(360.0));
    let b = if wrapped[2] - wrapped[0] < plain[2] - plain[0] && plain[2] - plain[0] > 180.0 {
        wrapped
    } else {
        plain
    };
    let m = pyramid::MERCATOR_MAX_LAT;
    if b[1] >= m || b[3] <= -m || !b.iter().all(|v| v.is_finite()) {
        return Err(Error::input(
            &dem.path,
            format!(
                "lies at latitudes {:.4} .. {:.4}, outside Web Mercator's ±{m:.4}",
                b[1], b[3]
            ),
        ));
    }
    // longitudes kept continuous across the antimeridian: the west edge in -180..180 and
    // the east past 180 where the DEM crosses it (its tiles east of it are columns past
    // the last, written at their wrapped column: [`pyramid::mercator_tiles`])
    let shift = if b[0] < -180.0 {
        360.0
    } else if b[0] >= 180.0 {
        -360.0
    } else {
        0.0
    };
    let (west, east) = (b[0] + shift, b[2] + shift);
    let (west, east) = if east - west >= 360.0 {
        (-180.0, 180.0)
    } else {
        (west, east)
    };
    Ok([west, b[1].max(-m), east, b[3].min(m)])
}

/// The zooms a pyramid gets when none are asked for: from the deepest zoom at which the
/// whole DEM fits one tile, to the zoom whose pixels are no larger than its cells.
pub(super) fn default_zooms(scheme: Scheme, dem: &DemGeometry, bounds: Option<[f64; 4]>, tile_size: u32) -> (u8, u8) {
    match scheme {
        Scheme::Grid { native } => (0, native),
        Scheme::Mercator => {
            let b = bounds.unwrap_or([0.0; 4]);
            let (x0, y0) = pyramid::lonlat_to_mercator(b[0], b[1]);
            let (x1, y1) = pyramid::lonlat_to_mercator(b[2], b[3]);
            let world = pyramid::mercator_pixel_m(0, 1);
            let span = (x1 - x0).max(y1 - y0).max(1e-9);
            let fit = (world / span).log2().floor().clamp(0.0, pyramid::MAX_ZOOM as f64) as u8;
            let lat = 0.5 * (b[1] + b[3]);
            let cell = dem.cell_m.0.min(dem.cell_m.1);
            let native = (world * lat.to_radians().cos() / (tile_size as f64 * cell))
                .log2()
                .ceil()
                .clamp(0.0, pyramid::MAX_ZOOM as f64) as u8;
            (fit.min(native), native)
        }
    }
}
