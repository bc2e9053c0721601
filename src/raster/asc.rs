//! ESRI ASCII grids (`.asc`): a short `key value` header, then rows from the north.

use std::path::Path;

use super::{check_size, GeoRef, Raster, ReadOptions};
use crate::error::{Error, Result};

/// Reads an ESRI ASCII grid. The CRS is geographic when a `.prj` beside the file says
/// `GEOGCS` first, or (without `.prj`) when the extent fits longitude/latitude ranges
/// and the cell is under 0.1 units.
pub(super) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    let text = std::str::from_utf8(bytes).map_err(|_| Error::input(path, "ESRI ASCII grid is not valid text"))?;
    let mut tokens = text.split_ascii_whitespace().peekable();
    let mut header = std::collections::HashMap::new();
    while let Some(tok) = tokens.peek() {
        let key = tok.to_ascii_lowercase();
        if key.parse::<f64>().is_ok() || key == "nan" || key == "-nan" {
            break;
        }
        tokens.next();
        let value = tokens
            .next()
            .ok_or_else(|| Error::input(path, format!("header key {key} has no value")))?;
        let value: f64 = value
            .parse()
            .map_err(|_| Error::input(path, format!("header key {key} has a non-numeric value {value:?}")))?;
        header.insert(key, value);
    }
    let get = |k: &str| header.get(k).copied();
    let need = |k: &str| get(k).ok_or_else(|| Error::input(path, format!("ESRI ASCII header lacks {k}")));
    let ncols = need("ncols")?;
    let nrows = need("nrows")?;
    if ncols.fract() != 0.0 || nrows.fract() != 0.0 || ncols < 0.0 || nrows < 0.0 {
        return Err(Error::input(path, "ncols/nrows must be non-negative integers"));
    }
    let (width, height) = (ncols as usize, nrows as usize);
    check_size(path, width, height, opts)?;
    let (dx, dy) = match (get("cellsize"), get("dx"), get("dy")) {
        (Some(c), _, _) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        _ => return Err(Error::input(path, "ESRI ASCII header lacks cellsize (or dx and dy)")),
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
        return Err(Error::input(
            path,
            format!("cellsize must be positive (got {dx} x {dy})"),
        ));
    }
    let west = match (get("xllcorner"), get("xllcenter")) {
        (Some(x), _) => x,
        (None, Some(x)) => x - dx / 2.0,
        _ => return Err(Error::input(path, "ESRI ASCII header lacks xllcorner or xllcenter")),
    };
    let south = match (get("yllcorner"), get("yllcenter")) {
        (Some(y), _) => y,
        (None, Some(y)) => y - dy / 2.0,
        _ => return Err(Error::input(path, "ESRI ASCII header lacks yllcorner or yllcenter")),
    };
    let north = south + dy * height as f64;
    let nodata = get("nodata_value");

    let mut values = Vec::with_capacity(width * height);
    for tok in tokens {
        if values.len() == width * height {
            return Err(Error::input(
                path,
                format!("more values than ncols x nrows = {}", width * height),
            ));
        }
        let v: f64 = tok.parse().map_err(|_| {
            Error::input(
                path,
                format!(
                    "value {} (row {}) is not a number: {tok:?}",
                    values.len() + 1,
                    values.len() / width + 1
                ),
            )
        })?;
        values.push(if Some(v) == nodata { f64::NAN } else { v });
    }
    if values.len() != width * height {
        return Err(Error::input(
            path,
            format!(
                "truncated: {} values, expected ncols x nrows = {}",
                values.len(),
                width * height
            ),
        ));
    }
    // values past single precision in a power-of-ten unit ([`super::narrowing_unit`])
    let (values, unit) = super::narrow_f64(&values, &super::Holes::default());
    let geographic = match std::fs::read_to_string(path.with_extension("prj")) {
        Ok(prj) => prj.trim_start().to_ascii_uppercase().starts_with("GEOGCS"),
        Err(_) => {
            west >= -180.0
                && west + dx * width as f64 <= 360.0
                && south >= -90.0
                && north <= 90.0
                && dx < 0.1
                && dy < 0.1
        }
    };
    let georef = GeoRef {
        west,
        north,
        dx,
        dy,
        geographic,
        ground_scale: 1.0,
    };
    Ok(Raster {
        width,
        height,
        values,
        georef: Some(georef),
        geokeys: None,
        factor: 1,
        full_size: (width, height),
        file_size: (width, height),
        file_georef: Some(georef),
        prj: None,
        unit,
    })
}
