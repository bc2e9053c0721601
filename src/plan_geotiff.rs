//! Plan views written as georeferenced GeoTIFFs (`drape render -o OUT.tif`): the image's
//! pixel corners mapped to the DEM's CRS through the camera and the DEM's georeference,
//! the DEM's own CRS keys, RGBA8 for shading and float32 (nx, ny, nz, coverage) for
//! normals, so the output lines up with the DEM in QGIS or GDAL (docs/design.md §8).
//!
//! A north-up plan view that drape frames is written on the DEM's own grid
//! ([`crate::dem_grid::DemGrid`]):
//! the DEM's width, height, origin, cell size and CRS, as `gdaldem` writes, or an integer
//! decimation of that grid for a smaller `--size`; the file is a Cloud-Optimized GeoTIFF
//! ([`crate::raster::cog`]).

use std::path::Path;

use glam::DVec3;

use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::image::{Aov, Image};
use crate::pipeline::Prepared;
use crate::raster::cog::CogWriter;
use crate::raster::tiff_writer::{GeoTags, SampleType};
use crate::surface::{HeightField, Source};

/// The georeference of `p`'s image, or a usage error saying why a GeoTIFF cannot be
/// written: it needs a plan view (orthographic, looking straight down) of a
/// georeferenced DEM.
pub fn geotags(p: &Prepared, path: &Path) -> Result<GeoTags> {
    let refuse = |why: &str| {
        Error::Usage(format!(
            "{}: a GeoTIFF is written for plan views of georeferenced DEMs ({why}); write .png or .exr",
            path.display()
        ))
    };
    let Source::HeightField(hf) = &p.surface.source else {
        return Err(refuse("this scene is a mesh"));
    };
    let Some(g) = hf.georef else {
        return Err(refuse("the DEM has no georeference"));
    };
    let cam = &p.camera;
    let Projection::Orthographic { height, pixel_aspect } = cam.projection else {
        return Err(refuse("the camera is perspective"));
    };
    if !looks_straight_down(cam) {
        return Err(refuse("the camera does not look straight down"));
    }
    if let Some(grid) = &p.dem_grid {
        // the DEM's own grid: its georeference, exactly (not through the f32 camera)
        return Ok(GeoTags {
            transform: grid.transform,
            keys: hf.geokeys.clone(),
            geographic: g.geographic,
        });
    }
    let unit = hf.geokeys.as_ref().map_or(1.0, |k| k.unit_m);
    // image position (pixels) -> world (x, z) on the camera plane, in f64
    let world = |px: f64, py: f64| -> DVec3 {
        let (w, h) = (cam.width as f64, cam.height as f64);
        let half = (0.5 * height as f64 * w / h * pixel_aspect as f64, 0.5 * height as f64);
        cam.eye.as_dvec3()
            + cam.right.as_dvec3() * ((2.0 * px / w - 1.0) * half.0)
            + cam.up.as_dvec3() * ((1.0 - 2.0 * py / h) * half.1)
    };
    let crs = |p: DVec3| crs_of(hf, &g, unit, p);
    let o = crs(world(0.0, 0.0));
    let ex = crs(world(1.0, 0.0));
    let ey = crs(world(0.0, 1.0));
    let mut t = [o.0, ex.0 - o.0, ey.0 - o.0, o.1, ex.1 - o.1, ey.1 - o.1];
    // snap rounding-level shear of a north-up view to exactly zero
    for k in [2, 4] {
        if t[k].abs() < 1e-6 * (t[1].abs() + t[5].abs()) {
            t[k] = 0.0;
        }
    }
    Ok(GeoTags {
        transform: t,
        keys: hf.geokeys.clone(),
        geographic: g.geographic,
    })
}

/// The georeference of a `width x height` grid laid over the whole of `hf` (texel
/// centres at `(i + 0.5) / width` of its extent, as the shape analysis samples it): the
/// DEM's CRS with its cell-edge extent split into that many pixels; `None` without a
/// georeference.
pub fn surface_grid_geotags(hf: &HeightField, (width, height): (usize, usize)) -> Option<GeoTags> {
    let g = hf.georef?;
    let unit = hf.geokeys.as_ref().map_or(1.0, |k| k.unit_m);
    let (w, h) = (width.max(1) as f64, height.max(1) as f64);
    Some(GeoTags {
        transform: [
            g.west / unit,
            g.dx * hf.width as f64 / w / unit,
            0.0,
            g.north / unit,
            0.0,
            -(g.dy * hf.height as f64 / h / unit),
        ],
        keys: hf.geokeys.clone(),
        geographic: g.geographic,
    })
}

/// CRS coordinates of world point `p` on `hf` georeferenced by `g` (metres per CRS unit
/// `unit`): world x = 0 at the grid centre, +x east; z = 0 at the centre, +z south.
fn crs_of(hf: &HeightField, g: &crate::raster::GeoRef, unit: f64, p: DVec3) -> (f64, f64) {
    let (dx, dy) = (hf.dx as f64, hf.dy as f64);
    let col = (p.x + 0.5 * hf.width as f64 * dx) / dx;
    let row = (p.z + 0.5 * hf.height as f64 * dy) / dy;
    ((g.west + col * g.dx) / unit, (g.north - row * g.dy) / unit)
}

/// Writes `image` as a Cloud-Optimized GeoTIFF with `tags`: RGBA8 for shading (PNG's
/// encoding), float32 (nx, ny, nz, coverage) for normals.
pub fn write_image(image: &Image, aov: Aov, tags: &GeoTags, path: &Path) -> Result<()> {
    match aov {
        Aov::Shading => {
            let mut rgba = vec![0u8; image.pixels.len() * 4];
            crate::output::rgba8_into(&image.pixels, aov, &mut rgba);
            crate::output::write_rgba8(path, &rgba, image.width, image.height, Some(tags))
        }
        Aov::Normal => crate::output::write_atomic(path, |tmp| {
            let tiff_err = |e: String| Error::input(path, format!("cannot write GeoTIFF: {e}"));
            let floats: Vec<f32> = image.pixels.iter().flat_map(|p| p.to_array()).collect();
            let file = std::io::BufWriter::new(std::fs::File::create(tmp).map_err(|e| Error::io(path, e))?);
            let size = (image.width as usize, image.height as usize);
            let mut tif = CogWriter::new(size, (4, SampleType::F32), false, Some(tags))
                .spill_to(crate::output::folder_of(tmp))
                .map_err(|e| Error::io(path, e))?;
            // little-endian on every target drape builds for
            tif.write_rows(bytemuck::cast_slice(&floats)).map_err(tiff_err)?;
            tif.finish(file).map_err(tiff_err)?;
            Ok(())
        }),
    }
}

/// True when `camera` looks straight down (what [`geotags`] requires).
pub fn looks_straight_down(camera: &Camera) -> bool {
    camera.forward.y <= -(1.0 - 1e-6)
}
