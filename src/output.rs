//! Writing images: PNG (sRGB 8-bit, straight alpha) and OpenEXR (linear float RGBA,
//! premultiplied), always through a temporary file renamed into place, so a failed run
//! never leaves a partial output.

use std::path::{Path, PathBuf};

use glam::Vec4;

use crate::colormap::Srgb8;
use crate::error::{Error, Result};
use crate::image::{Aov, Image};

/// Image container chosen from the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageKind {
    /// `.png`
    Png,
    /// `.exr`
    Exr,
    /// `.tif`, `.tiff`: a georeferenced GeoTIFF of a plan view ([`crate::plan_geotiff`]).
    GeoTiff,
}

/// The output kind for `path`, or a usage error for an unknown extension.
pub fn kind_for(path: &Path) -> Result<ImageKind> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Ok(ImageKind::Png),
        Some("exr") => Ok(ImageKind::Exr),
        Some("tif" | "tiff") => Ok(ImageKind::GeoTiff),
        _ => Err(Error::Usage(format!(
            "{}: output must end in .png, .exr or .tif",
            path.display()
        ))),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then rename.
/// Creates the folder if needed.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = write(&tmp).and_then(|_| std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// PNG bytes-per-pixel values for one pixel: shading is sRGB-encoded from straight
/// colour; normals are encoded linearly as `0.5 * n + 0.5`.
pub fn png_pixel(p: Vec4, aov: Aov) -> [u8; 4] {
    png_pixel_with(Srgb8::get(), p, aov)
}

/// [`png_pixel`] with the sRGB encoder at hand.
#[inline]
fn png_pixel_with(srgb: &Srgb8, p: Vec4, aov: Aov) -> [u8; 4] {
    let srgb8 = |c: f32| srgb.encode(c);
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    if p.w <= 0.0 {
        return [0, 0, 0, 0];
    }
    match aov {
        Aov::Shading => {
            // straight colour: covered pixels (alpha 1) need no division
            let c = if p.w == 1.0 { p.truncate() } else { p.truncate() / p.w };
            // covered pixels need no rounding of alpha
            let a = if p.w == 1.0 { 255 } else { q(p.w) };
            if c.x == c.y && c.y == c.z {
                // grey (white lights on a grey material): one code for three channels
                let g = srgb8(c.x);
                return [g, g, g, a];
            }
            [srgb8(c.x), srgb8(c.y), srgb8(c.z), a]
        }
        Aov::Normal => {
            let n = p.truncate() * 0.5 + 0.5;
            [q(n.x), q(n.y), q(n.z), q(p.w)]
        }
    }
}

/// Writes `image` to `path` (.png or .exr) atomically.
pub fn write_image(image: &Image, aov: Aov, path: &Path) -> Result<()> {
    match kind_for(path)? {
        ImageKind::Png => {
            let mut rgba = vec![0u8; image.pixels.len() * 4];
            rgba8_into(&image.pixels, aov, &mut rgba);
            write_rgba8(path, &rgba, image.width, image.height, None)
        }
        ImageKind::GeoTiff => Err(Error::Usage(format!(
            "{}: GeoTIFF output needs its georeference: use plan_geotiff::write_image",
            path.display()
        ))),
        ImageKind::Exr => write_atomic(path, |tmp| {
            let floats: Vec<f32> = image.pixels.iter().flat_map(|p| p.to_array()).collect();
            image::Rgba32FImage::from_raw(image.width, image.height, floats)
                .expect("pixel count matches")
                .save_with_format(tmp, image::ImageFormat::OpenExr)
                .map_err(|e| Error::input(path, format!("cannot write image: {e}")))
        }),
    }
}

/// Converts one row of `pixels` to 8-bit RGBA ([`png_pixel`]) into `out` (4 bytes a
/// pixel), on the calling core.
#[inline]
pub fn rgba8_row(pixels: &[Vec4], aov: Aov, out: &mut [u8]) {
    let srgb = Srgb8::get();
    for (o, p) in out.chunks_exact_mut(4).zip(pixels) {
        o.copy_from_slice(&png_pixel_with(srgb, *p, aov));
    }
}

/// Converts `pixels` to 8-bit RGBA ([`png_pixel`]) into `out` (4 bytes a pixel), on every core.
pub fn rgba8_into(pixels: &[Vec4], aov: Aov, out: &mut [u8]) {
    use rayon::prelude::*;
    out.par_chunks_mut(4)
        .zip(pixels.par_iter())
        .for_each(|(o, p)| o.copy_from_slice(&png_pixel(*p, aov)));
}

/// Rows per band of [`write_rgba8_bands`]: the multiple of `multiple_of` rows nearest
/// 16 MB of RGBA8 for `width` pixels.
pub fn band_rows(width: u32, multiple_of: usize) -> u32 {
    let m = multiple_of.max(1);
    let rows = ((16usize << 20) / (width as usize * 4).max(1)).max(1);
    (rows.div_ceil(m) * m) as u32
}

/// Writes a `width x height` 8-bit RGBA image ([`png_pixel`]'s encoding) to `path`
/// atomically, as it is made band by band: `produce` is given a sink for each band's
/// rows, in order, and returns what it made. A PNG when `geo` is `None`, else a
/// georeferenced GeoTIFF. Neither the image nor its compressed bytes are held whole.
pub fn write_rgba8_bands<T>(
    path: &Path,
    width: u32,
    height: u32,
    geo: Option<&crate::raster::tiff_writer::GeoTags>,
    produce: impl FnOnce(u32, &mut (dyn FnMut(&[u8]) -> Result<()> + Send)) -> Result<T>,
) -> Result<T> {
    use crate::png_bands::PngBands;
    use crate::raster::tiff_writer::{SampleType, StripWriter};
    let mut made = None;
    write_atomic(path, |tmp| {
        let io = |e: std::io::Error| Error::input(path, format!("cannot write image: {e}"));
        let file =
            std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(tmp).map_err(|e| Error::io(path, e))?);
        match geo {
            None => {
                let mut png = PngBands::new(file, width, height).map_err(io)?;
                let band = band_rows(width, 1);
                made = Some(produce(band, &mut |rows| png.write_rows(rows).map_err(io))?);
                png.finish().map_err(io)?;
            }
            Some(tags) => {
                let tiff_err = |e: String| Error::input(path, format!("cannot write GeoTIFF: {e}"));
                let size = (width as usize, height as usize);
                let mut tif = StripWriter::new(file, size, (4, SampleType::U8), true, Some(tags)).map_err(io)?;
                let band = band_rows(width, tif.rows_per_strip());
                made = Some(produce(band, &mut |rows| tif.write_rows(rows).map_err(tiff_err))?);
                tif.finish().map_err(tiff_err)?;
            }
        }
        Ok(())
    })?;
    Ok(made.expect("written"))
}

/// Writes the whole 8-bit RGBA image `rgba` (`width x height`, [`png_pixel`]'s
/// encoding) to `path` atomically through [`write_rgba8_bands`]: a PNG, or with `geo` a
/// georeferenced GeoTIFF.
pub fn write_rgba8(
    path: &Path,
    rgba: &[u8],
    width: u32,
    height: u32,
    geo: Option<&crate::raster::tiff_writer::GeoTags>,
) -> Result<()> {
    write_rgba8_bands(path, width, height, geo, |band, sink| {
        for rows in rgba.chunks((band as usize * width as usize * 4).max(1)) {
            sink(rows)?;
        }
        Ok(())
    })
}
