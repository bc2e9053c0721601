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
    // the size fits the memory budget (checked just now): the decoder may allocate what
    // it declares, not the image crate's default 512 MiB (a 17000² 16-bit PNG is 578 MB)
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(opts.max_bytes.unwrap_or_else(|| crate::budget::budget(None)));
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), image::ImageFormat::Png);
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| Error::input(path, format!("invalid PNG: {e}")))?;
    let scale = opts.elevation_scale.unwrap_or(1.0);
    let offset = opts.elevation_offset.unwrap_or(0.0);
    // grey level to elevation, straight to f32; fully transparent pixels are holes
    let elevation = |g: f64| (offset + scale * g) as f32;
    let masked = |g: f64, transparent: bool| if transparent { f32::NAN } else { elevation(g) };
    let values: Vec<f32> = match img {
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(|v| elevation(v.into())).collect(),
        image::DynamicImage::ImageLuma16(g) => g.into_raw().into_iter().map(|v| elevation(v.into())).collect(),
        image::DynamicImage::ImageLumaA8(g) => g
            .into_raw()
            .chunks_exact(2)
            .map(|p| masked(p[0].into(), p[1] == 0))
            .collect(),
        image::DynamicImage::ImageLumaA16(g) => g
            .into_raw()
            .chunks_exact(2)
            .map(|p| masked(p[0].into(), p[1] == 0))
            .collect(),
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
        values,
        georef: None,
        geokeys: None,
        factor: 1,
        full_size: (w as usize, h as usize),
        file_size: (w as usize, h as usize),
        file_georef: None,
        prj: None,
        unit: 1.0,
    })
}
