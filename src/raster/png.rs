//! 8/16-bit grayscale PNG heightmaps: elevation = offset + scale * grey level.

use std::path::Path;

use super::{check_size, Raster, ReadOptions};
use crate::error::{Error, Result};

/// Reads a grayscale PNG; colour PNGs are refused (their channels are not elevations).
pub(super) fn read(path: &Path, bytes: &[u8], opts: &ReadOptions) -> Result<Raster> {
    let reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    let (w, h) = reader
        .into_dimensions()
        .map_err(|e| Error::input(path, format!("invalid PNG: {e}")))?;
    check_size(path, w as usize, h as usize, opts)?;
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png)
        .map_err(|e| Error::input(path, format!("invalid PNG: {e}")))?;
    let scale = opts.elevation_scale.unwrap_or(1.0);
    let offset = opts.elevation_offset.unwrap_or(0.0);
    let grey: Vec<f64> = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(f64::from).collect(),
        image::DynamicImage::ImageLuma16(g) => g.into_raw().into_iter().map(f64::from).collect(),
        image::DynamicImage::ImageLumaA8(g) => {
            mask_alpha(g.into_raw().chunks_exact(2).map(|p| (p[0] as f64, p[1] == 0)))
        }
        image::DynamicImage::ImageLumaA16(g) => {
            mask_alpha(g.into_raw().chunks_exact(2).map(|p| (p[0] as f64, p[1] == 0)))
        }
        other => {
            return Err(Error::input(
                path,
                format!(
                    "PNG is {:?}, not grayscale: convert the heightmap to 8- or 16-bit gray",
                    other.color()
                ),
            ))
        }
    };
    Ok(Raster {
        width: w as usize,
        height: h as usize,
        values: grey
            .into_iter()
            .map(|g| {
                if g.is_nan() {
                    f32::NAN
                } else {
                    (offset + scale * g) as f32
                }
            })
            .collect(),
        georef: None,
        geokeys: None,
        factor: 1,
        full_size: (w as usize, h as usize),
        file_size: (w as usize, h as usize),
        file_georef: None,
    })
}

/// Grey levels with fully transparent pixels as NaN (holes).
fn mask_alpha(it: impl Iterator<Item = (f64, bool)>) -> Vec<f64> {
    it.map(|(g, transparent)| if transparent { f64::NAN } else { g })
        .collect()
}
