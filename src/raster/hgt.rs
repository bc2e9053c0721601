//! SRTM `.hgt` tiles: big-endian int16, square, size from the file length, position from
//! the name (e.g. `N36W085.hgt`: south-west corner at 36 N, 85 W), nodata -32768.

use std::path::Path;

use super::{check_size, GeoRef, Raster, ReadOptions};
use crate::error::{Error, Result};

/// Parses the south-west corner (lat, lon) in degrees from an SRTM tile name.
pub fn parse_tile_name(name: &str) -> Option<(f64, f64)> {
    let n = name.to_ascii_uppercase();
    let b = n.as_bytes();
    if b.len() < 7 {
        return None;
    }
    let lat_sign = match b[0] {
        b'N' => 1.0,
        b'S' => -1.0,
        _ => return None,
    };
    let lat: f64 = n.get(1..3)?.parse().ok()?;
    let lon_sign = match b[3] {
        b'E' => 1.0,
        b'W' => -1.0,
        _ => return None,
    };
    let lon: f64 = n.get(4..7)?.parse().ok()?;
    if lat > 90.0 || lon > 180.0 {
        return None;
    }
    Some((lat_sign * lat, lon_sign * lon))
}

/// Reads an SRTM tile.
pub(super) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    if !bytes.len().is_multiple_of(2) {
        return Err(Error::input(
            path,
            format!("{} bytes: not a whole number of int16 samples", bytes.len()),
        ));
    }
    let samples = bytes.len() / 2;
    let n = (samples as f64).sqrt().round() as usize;
    if n * n != samples {
        return Err(Error::input(
            path,
            format!(
                "{} bytes is not a square tile of int16 samples (SRTM tiles are 1201 x 1201 or 3601 x 3601); truncated?",
                bytes.len()
            ),
        ));
    }
    check_size(path, n, n, opts)?;
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let (lat, lon) = parse_tile_name(stem)
        .ok_or_else(|| Error::input(path, "SRTM tile name must give its position, like N36W085.hgt"))?;
    let cell = 1.0 / (n - 1) as f64;
    let values = bytes
        .chunks_exact(2)
        .map(|c| {
            let v = i16::from_be_bytes([c[0], c[1]]);
            if v == -32768 {
                f32::NAN
            } else {
                v as f32
            }
        })
        .collect();
    // Samples sit on whole-degree lines (pixel-is-point): edges are half a cell outside.
    let georef = GeoRef {
        west: lon - cell / 2.0,
        north: lat + 1.0 + cell / 2.0,
        dx: cell,
        dy: cell,
        geographic: true,
        ground_scale: 1.0,
    };
    Ok(Raster {
        width: n,
        height: n,
        values,
        georef: Some(georef),
        // SRTM tiles are WGS 84 geographic
        geokeys: Some(super::GeoKeys {
            directory: vec![1, 1, 0, 3, 1024, 0, 1, 2, 1025, 0, 1, 1, 2048, 0, 1, 4326],
            doubles: Vec::new(),
            ascii: None,
            unit_m: 1.0,
        }),
        factor: 1,
        full_size: (n, n),
        file_size: (n, n),
        file_georef: Some(georef),
        prj: None,
        unit: 1.0,
    })
}
