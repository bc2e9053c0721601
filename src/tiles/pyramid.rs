//! Tile pyramids: which tiles a zoom level has, and where each tile's pixels lie.
//!
//! Two schemes ([`Scheme`]):
//! - **Web Mercator** (EPSG:3857, the XYZ `z/x/y` scheme of OpenStreetMap, Leaflet and
//!   every web map) for georeferenced DEMs: zoom `z` is `tile_size * 2^z` pixels around
//!   the equator, row 0 at the north edge (85.05°N).
//! - **The DEM's own grid** for DEMs without a georeference (a Web Mercator position
//!   needs a place on the Earth): zoom `z` has pixels of `2^(native - z)` full-resolution
//!   cells, where at the `native` zoom one pixel is one cell and at zoom 0 the whole DEM
//!   fits one tile. Leaflet shows it with `L.CRS.Simple`.
//!
//! Pixel positions are *global*: pixel `(px, py)` of zoom `z` is the same point of the
//! plane whichever tile (or block of tiles) it is rendered in, which is what makes tiles
//! join without seams ([`super::render`]).

use std::f64::consts::PI;

/// Web Mercator's sphere radius, metres (EPSG:3857, WGS 84's semi-major axis).
pub const MERCATOR_RADIUS_M: f64 = 6_378_137.0;

/// Web Mercator's northern and southern limit, degrees: where the square world ends.
pub const MERCATOR_MAX_LAT: f64 = 85.051_128_779_806_6;

/// Deepest zoom level drape makes (Web Mercator pixels of 9 mm at the equator).
pub const MAX_ZOOM: u8 = 24;

/// Most tiles `drape tiles` writes unless `--max-tiles` allows more.
pub const DEFAULT_MAX_TILES: u64 = 50_000;

/// How tiles cover the plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scheme {
    /// Web Mercator XYZ tiles.
    Mercator,
    /// The DEM's own grid: `native` is the zoom at which a pixel is one full-resolution
    /// cell.
    Grid {
        /// Zoom level of one pixel per cell.
        native: u8,
    },
}

/// One tile: zoom, column (west to east), row (north to south).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TileId {
    /// Zoom level.
    pub z: u8,
    /// Column, from the west (left) edge.
    pub x: u32,
    /// Row, from the north (top) edge.
    pub y: u32,
}

impl std::fmt::Display for TileId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}/{}", self.z, self.x, self.y)
    }
}

/// A rectangle of tiles of one zoom: columns `x0..x1`, rows `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TileRange {
    /// Zoom level.
    pub z: u8,
    /// First column.
    pub x0: u32,
    /// One past the last column.
    pub x1: u32,
    /// First row.
    pub y0: u32,
    /// One past the last row.
    pub y1: u32,
}

impl TileRange {
    /// Number of tiles.
    pub fn count(&self) -> u64 {
        (self.x1.saturating_sub(self.x0) as u64) * (self.y1.saturating_sub(self.y0) as u64)
    }

    /// The tiles, row after row.
    pub fn tiles(&self) -> impl Iterator<Item = TileId> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| TileId { z: self.z, x, y }))
    }
}

/// Web Mercator metres of longitude/latitude `(lon, lat)` (degrees).
#[inline]
pub fn lonlat_to_mercator(lon: f64, lat: f64) -> (f64, f64) {
    let lat = lat.clamp(-MERCATOR_MAX_LAT, MERCATOR_MAX_LAT).to_radians();
    (
        MERCATOR_RADIUS_M * lon.to_radians(),
        MERCATOR_RADIUS_M * (PI / 4.0 + lat / 2.0).tan().ln(),
    )
}

/// Longitude/latitude (degrees) of Web Mercator metres `(x, y)`.
#[inline]
pub fn mercator_to_lonlat(x: f64, y: f64) -> (f64, f64) {
    (
        (x / MERCATOR_RADIUS_M).to_degrees(),
        (2.0 * (y / MERCATOR_RADIUS_M).exp().atan() - PI / 2.0).to_degrees(),
    )
}

/// Web Mercator metres a pixel spans at zoom `z` for tiles of `tile_size` pixels.
pub fn mercator_pixel_m(z: u8, tile_size: u32) -> f64 {
    2.0 * PI * MERCATOR_RADIUS_M / (tile_size as f64 * (1u64 << z) as f64)
}

/// Web Mercator metres of global pixel position `(px, py)` (pixels from the world's
/// north-west corner; a pixel's centre is at `+ 0.5`) at zoom `z`.
#[inline]
pub fn mercator_of_pixel(z: u8, tile_size: u32, px: f64, py: f64) -> (f64, f64) {
    let res = mercator_pixel_m(z, tile_size);
    let half = PI * MERCATOR_RADIUS_M;
    (-half + px * res, half - py * res)
}

/// The Web Mercator tiles of zoom `z` that a longitude/latitude box
/// `[west, south, east, north]` (degrees) touches.
pub fn mercator_tiles(z: u8, bounds: [f64; 4]) -> TileRange {
    let n = 1u64 << z;
    let (x_w, y_n) = lonlat_to_mercator(bounds[0], bounds[3]);
    let (x_e, y_s) = lonlat_to_mercator(bounds[2], bounds[1]);
    let half = PI * MERCATOR_RADIUS_M;
    // an east edge past 180 degrees (a DEM across the antimeridian) reaches columns past
    // the last: the world's columns again, east of it
    let col = |x: f64, last: u64| ((x + half) / (2.0 * half) * n as f64).floor().clamp(0.0, last as f64) as u32;
    let row = |y: f64| {
        ((half - y) / (2.0 * half) * n as f64)
            .floor()
            .clamp(0.0, (n - 1) as f64) as u32
    };
    TileRange {
        z,
        x0: col(x_w, n - 1),
        x1: col(x_e, 2 * n - 1) + 1,
        y0: row(y_n),
        y1: row(y_s) + 1,
    }
}

/// The grid-scheme tiles of zoom `z` over a DEM of `cells` full-resolution cells
/// (columns, rows) whose native zoom is `native`.
pub fn grid_tiles(z: u8, native: u8, tile_size: u32, cells: (usize, usize)) -> TileRange {
    let side = grid_pixel_cells(z, native) * tile_size as f64;
    let n = |c: usize| ((c as f64 / side).ceil() as u32).max(1);
    TileRange {
        z,
        x0: 0,
        x1: n(cells.0),
        y0: 0,
        y1: n(cells.1),
    }
}

/// Full-resolution cells a grid-scheme pixel spans at zoom `z` (native zoom `native`).
pub fn grid_pixel_cells(z: u8, native: u8) -> f64 {
    2f64.powi(native as i32 - z as i32)
}

/// The grid scheme's native zoom for a DEM of `cells`: the zoom at which the whole DEM
/// fits one tile is 0, and each zoom halves the pixel down to one cell.
pub fn grid_native_zoom(cells: (usize, usize), tile_size: u32) -> u8 {
    let long = cells.0.max(cells.1).max(1) as f64;
    (long / tile_size as f64).log2().ceil().clamp(0.0, MAX_ZOOM as f64) as u8
}

/// Parses a zoom range `MIN..MAX` (or `MIN-MAX`, as gdal2tiles writes it, or one zoom `Z`).
pub fn parse_zoom_range(s: &str) -> Result<(u8, u8), String> {
    let one = |t: &str| -> Result<u8, String> {
        let z: u8 = t
            .trim()
            .parse()
            .map_err(|_| format!("zoom {t:?} is not a whole number 0..{MAX_ZOOM}"))?;
        if z > MAX_ZOOM {
            return Err(format!("zoom {z} is past the deepest, {MAX_ZOOM}"));
        }
        Ok(z)
    };
    // MIN..MAX, or MIN-MAX as gdal2tiles' -z writes it
    let (lo, hi) = match s.split_once("..").or_else(|| s.split_once('-')) {
        Some((a, b)) => (one(a)?, one(b)?),
        None => {
            let z = one(s)?;
            (z, z)
        }
    };
    if lo > hi {
        return Err(format!("zoom range {s:?}: the first zoom must not pass the second"));
    }
    Ok((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mercator_round_trips_and_tiles_match_the_osm_scheme() {
        for (lon, lat) in [(0.0, 0.0), (-84.3, 36.4), (151.2, -33.9), (179.9, 85.0)] {
            let (x, y) = lonlat_to_mercator(lon, lat);
            let (a, b) = mercator_to_lonlat(x, y);
            assert!(
                (a - lon).abs() < 1e-9 && (b - lat).abs() < 1e-9,
                "{lon},{lat} -> {a},{b}"
            );
        }
        // OpenStreetMap's tile of Knoxville, TN at zoom 10 is 272/401
        let r = mercator_tiles(10, [-83.92, 35.96, -83.92, 35.96]);
        assert_eq!((r.x0, r.y0, r.count()), (273, 402, 1));
        // the whole world at zoom 2 is 4 x 4
        assert_eq!(mercator_tiles(2, [-180.0, -85.0, 179.99, 85.0]).count(), 16);
        let (x, y) = mercator_of_pixel(0, 256, 128.0, 128.0);
        assert!(x.abs() < 1e-6 && y.abs() < 1e-6);
    }

    #[test]
    fn grid_zooms_fit_the_dem_in_one_tile_at_zoom_0() {
        assert_eq!(grid_native_zoom((1000, 600), 256), 2);
        assert_eq!(grid_tiles(0, 2, 256, (1000, 600)).count(), 1);
        assert_eq!(grid_tiles(2, 2, 256, (1000, 600)).count(), 4 * 3);
        assert_eq!(grid_native_zoom((200, 100), 256), 0);
        assert_eq!(parse_zoom_range("3..7"), Ok((3, 7)));
        assert_eq!(parse_zoom_range("5"), Ok((5, 5)));
        assert_eq!(parse_zoom_range("9-12"), Ok((9, 12)));
        assert!(parse_zoom_range("12-9").is_err() && parse_zoom_range("-3").is_err());
        assert!(parse_zoom_range("7..3").is_err() && parse_zoom_range("x").is_err() && parse_zoom_range("40").is_err());
    }
}
