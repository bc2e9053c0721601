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

/// Temporary files written and not yet renamed into place or removed: what
/// [`remove_pending`] deletes when the process is interrupted.
static PENDING: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// While a [`Staged`] guard lives, the renames [`write_atomic`] defers: (temporary, final).
static DEFERRED: std::sync::Mutex<Option<Vec<(PathBuf, PathBuf)>>> = std::sync::Mutex::new(None);

fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn unregister(tmp: &Path) {
    lock(&PENDING).retain(|p| p != tmp);
}

/// Deletes every temporary output file this process has not finished (for an interrupt
/// handler: an interrupted run leaves nothing behind).
pub fn remove_pending() {
    for p in lock(&PENDING).drain(..) {
        let _ = std::fs::remove_file(p);
    }
}

/// Several outputs made as one (a glTF with its buffer and textures, a Mitsuba scene
/// folder, the shape maps): while the guard from [`stage_outputs`] lives, every
/// [`write_atomic`] writes its temporary file and defers the rename; [`Staged::commit`]
/// renames them all, and a guard dropped without it (an error on the way) removes them,
/// so the outputs appear together or not at all.
#[must_use = "dropping the guard removes what was written: call commit()"]
pub struct Staged(());

/// Starts a [`Staged`] set of outputs.
pub fn stage_outputs() -> Staged {
    *lock(&DEFERRED) = Some(Vec::new());
    Staged(())
}

impl Staged {
    /// Renames every staged output into place (on a failure, removes the ones left).
    pub fn commit(self) -> Result<()> {
        let staged = lock(&DEFERRED).take().unwrap_or_default();
        let mut result = Ok(());
        for (tmp, path) in staged {
            if result.is_ok() {
                result = std::fs::rename(&tmp, &path).map_err(|e| Error::io(&path, e));
            }
            if result.is_err() {
                let _ = std::fs::remove_file(&tmp);
            }
            unregister(&tmp);
        }
        result
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in lock(&DEFERRED).take().unwrap_or_default() {
            let _ = std::fs::remove_file(&tmp);
            unregister(&tmp);
        }
    }
}

/// The temporary name beside `path`'s file name `name` in `dir`: `.NAME.tmp-PID`, or for a
/// name too long to take the suffix (file names stop at 255 bytes), `.drape-PID-N.tmp`.
fn temp_path(dir: &Path, name: &str) -> PathBuf {
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let pid = std::process::id();
    if name.len() <= 200 {
        dir.join(format!(".{name}.tmp-{pid}"))
    } else {
        let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        dir.join(format!(".drape-{pid}-{n}.tmp"))
    }
}

/// True when process `pid` is running (Linux: `/proc/PID` exists); elsewhere always
/// true, so nothing of another process is ever taken for stale.
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Removes the temporary files in `dir` that a writer killed outright (SIGKILL, power
/// loss) left beside `name`: `.NAME.tmp-PID` and `.drape-PID-N.tmp`, where PID is no
/// longer a running process. A write to the same output so leaves nothing of an earlier,
/// interrupted one; failures to remove are ignored (the next run tries again).
fn sweep_stale(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let beside = format!(".{name}.tmp-");
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let pid = if let Some(pid) = file.strip_prefix(&beside) {
            pid.parse::<u32>().ok()
        } else if let Some(rest) = file.strip_prefix(".drape-").and_then(|r| r.strip_suffix(".tmp")) {
            rest.split('-').next().and_then(|p| p.parse::<u32>().ok())
        } else {
            None
        };
        if pid.is_some_and(|p| p != std::process::id() && !process_alive(p)) {
            let _ = std::fs::remove_file(dir.join(&file));
        }
    }
}

/// Writes `path` atomically: `write` makes a temporary file in the same folder, then it
/// is renamed into place (deferred while outputs are [`Staged`]). Creates the folder if
/// needed; refuses a path that is a directory before writing anything; on an error or an
/// interrupt the temporary file is removed, and the temporaries a killed writer of the
/// same output left are swept first ([`sweep_stale`]).
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    if path.is_dir() {
        return Err(Error::input(path, "is a directory: give a file name to write"));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    sweep_stale(&dir, &name);
    let tmp = temp_path(&dir, &name);
    lock(&PENDING).push(tmp.clone());
    let result = write(&tmp).and_then(|_| {
        if let Some(staged) = lock(&DEFERRED).as_mut() {
            staged.push((tmp.clone(), path.to_path_buf()));
            return Ok(true);
        }
        std::fs::rename(&tmp, path)
            .map(|_| false)
            .map_err(|e| Error::io(path, e))
    });
    match result {
        Ok(true) => Ok(()),
        Ok(false) => {
            unregister(&tmp);
            Ok(())
        }
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            unregister(&tmp);
            Err(e)
        }
    }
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
        ImageKind::Exr => {
            let channel = |k: usize| image.pixels.iter().map(|p| p[k]).collect::<Vec<f32>>();
            let channels = vec![
                ("R", channel(0)),
                ("G", channel(1)),
                ("B", channel(2)),
                ("A", channel(3)),
            ];
            write_exr(
                path,
                (image.width as usize, image.height as usize),
                None,
                channels,
                true,
            )
        }
    }
}

/// Writes float `channels` (name, row-major values) of a `size` image as one OpenEXR
/// layer (named `layer` when given), atomically: run-length coded in 64 x 64 tiles when `compress`, else
/// uncompressed scan lines (float maps gain nothing from it: 64.998 MB of 67.1 MB at
/// 4096²). Chunks are written in increasing order, so the same image gives the same
/// bytes (the encoder compresses on every core and orders what it wrote).
pub fn write_exr(
    path: &Path,
    size: (usize, usize),
    layer: Option<&str>,
    channels: Vec<(&str, Vec<f32>)>,
    compress: bool,
) -> Result<()> {
    use exr::prelude::*;
    let list = channels
        .into_iter()
        .map(|(name, values)| AnyChannel::new(name, FlatSamples::F32(values)))
        .collect();
    let encoding = Encoding {
        line_order: LineOrder::Increasing,
        ..if compress {
            Encoding::FAST_LOSSLESS
        } else {
            Encoding::UNCOMPRESSED
        }
    };
    let attributes = layer.map_or_else(LayerAttributes::default, LayerAttributes::named);
    let layer = Layer::new(size, attributes, encoding, AnyChannels::sort(list));
    write_atomic(path, |tmp| {
        Image::from_layer(layer)
            .write()
            .to_file(tmp)
            .map_err(|e| crate::Error::input(path, format!("cannot write EXR: {e}")))
    })
}

/// Writes one f32 channel `Y` of `values` (`size` = (width, height), row-major) to `path`
/// as an uncompressed EXR, atomically, read from the slice in place (no copy of it).
pub fn write_exr_y(path: &Path, size: (usize, usize), layer: &str, values: &[f32]) -> Result<()> {
    use exr::prelude::*;
    let width = size.0;
    let channels = SpecificChannels::build()
        .with_channel("Y")
        .with_pixel_fn(|p: Vec2<usize>| (values[p.1 * width + p.0],));
    let encoding = Encoding {
        line_order: LineOrder::Increasing,
        ..Encoding::UNCOMPRESSED
    };
    let layer = Layer::new(size, LayerAttributes::named(layer), encoding, channels);
    write_atomic(path, |tmp| {
        Image::from_layer(layer)
            .write()
            .to_file(tmp)
            .map_err(|e| crate::Error::input(path, format!("cannot write EXR: {e}")))
    })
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

/// The folder `path` is in ("." for a bare file name).
pub fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The buffered file an image for `path` is written to (`tmp`, [`write_atomic`]'s), and
/// how a write error on it is reported (naming `path`).
fn image_file<'a>(
    path: &'a Path,
    tmp: &Path,
) -> Result<(
    std::io::BufWriter<std::fs::File>,
    impl Fn(std::io::Error) -> Error + Copy + 'a,
)> {
    let file = std::fs::File::create(tmp).map_err(|e| Error::io(path, e))?;
    let io = move |e: std::io::Error| Error::input(path, format!("cannot write image: {e}"));
    Ok((std::io::BufWriter::with_capacity(1 << 20, file), io))
}

/// Writes a `width x height` 8-bit RGBA image ([`png_pixel`]'s encoding) to `path`
/// atomically, as it is made band by band: `produce` is given a sink for each band's
/// rows, in order, and returns what it made. A PNG when `geo` is `None` (neither the
/// image nor its compressed bytes held whole), else a georeferenced Cloud-Optimized
/// GeoTIFF ([`crate::raster::cog`]: its compressed tiles are held until the file is
/// written, the full resolution going last).
pub fn write_rgba8_bands<T>(
    path: &Path,
    width: u32,
    height: u32,
    geo: Option<&crate::raster::tiff_writer::GeoTags>,
    produce: impl FnOnce(u32, &mut (dyn FnMut(&[u8]) -> Result<()> + Send)) -> Result<T>,
) -> Result<T> {
    use crate::png_bands::PngBands;
    use crate::raster::cog::CogWriter;
    use crate::raster::tiff_writer::SampleType;
    let mut made = None;
    write_atomic(path, |tmp| {
        let (file, io) = image_file(path, tmp)?;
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
                let mut tif = CogWriter::new(size, (4, SampleType::U8), true, Some(tags))
                    .spill_to(folder_of(tmp))
                    .map_err(io)?;
                let band = band_rows(width, crate::raster::cog::TILE);
                made = Some(produce(band, &mut |rows| tif.write_rows(rows).map_err(tiff_err))?);
                tif.finish(file).map_err(tiff_err)?;
            }
        }
        Ok(())
    })?;
    Ok(made.expect("written"))
}

/// Writes the palette image `indices` (`width x height`, one index a pixel into
/// `palette`, `alpha` the entries' opacities as [`PngBands::new_indexed`] takes them) to
/// `path` as a PNG, atomically, deflated on every core.
///
/// [`PngBands::new_indexed`]: crate::png_bands::PngBands::new_indexed
pub fn write_indexed8(
    path: &Path,
    indices: &[u8],
    (width, height): (u32, u32),
    palette: &[[u8; 3]],
    alpha: &[u8],
) -> Result<()> {
    write_atomic(path, |tmp| {
        let (file, io) = image_file(path, tmp)?;
        let mut png = crate::png_bands::PngBands::new_indexed(file, width, height, palette, alpha).map_err(io)?;
        let band = (band_rows(width, 1) as usize * 4 * width as usize).max(1);
        for rows in indices.chunks(band) {
            png.write_rows(rows).map_err(io)?;
        }
        png.finish().map_err(io)?;
        Ok(())
    })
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
