//! A `source = "raster"` layer or colour: the file read, its CRS and the DEM's resolved
//! (scene `crs`, GeoTIFF keys, `.prj`), the raster placed on the surface (reprojected when
//! the CRSs differ), and categorical classes mapped to their values (docs/design.md §17).

use std::collections::BTreeMap;
use std::path::Path;

use crate::data::{Class, Field, WarpMethod};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::raster::crs::{Crs, CrsTransform};
use crate::raster::placement::{ExactWarp, Placement, Side, WarpLattice};
use crate::raster::{read_raster, GeoRef, Raster, ReadOptions};
use crate::scene::{key_string, KeyPart};
use crate::settings::{RasterSource, Settings};
use crate::surface::{HeightField, Source, Surface};

/// Surface points checked per side for overlap with the raster.
const OVERLAP_PROBES: usize = 64;

/// Reads the raster `r` (given at scene key `at`: `layers[2]`, `material.color`) and
/// places it on `surface`, its classes mapped to their values.
pub(super) fn raster_field(
    settings: &Settings,
    at: &[KeyPart],
    r: &RasterSource,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Field> {
    let mut raster = read_raster(&r.path, &raster_read_options(settings, surface))?;
    let mut grid = Grid {
        width: raster.width,
        height: raster.height,
        // the cells move into the field; placing reads only the georeference and CRS
        data: std::mem::take(&mut raster.values),
    };
    if !r.classes.is_empty() {
        map_classes(&r.path, &key_string(at), &mut grid, &r.classes)?;
    }
    let placement = place(settings, at, r, &raster, surface, notes, warnings)?;
    notes.push(format!("raster {}: {}", r.path.display(), placement.describe()));
    if raster.unit != 1.0 {
        notes.push(format!(
            "raster {}: 64-bit values past single precision, read in units of {:e} (the data and the legend show them so)",
            r.path.display(),
            raster.unit
        ));
    }
    Ok(Field::Raster {
        grid,
        placement,
        resample: r.resample,
        unit: raster.unit,
    })
}

/// How a layer's or colour's raster is read: against what `--max-memory` leaves once the
/// DEM's cells are held (the whole budget on a mesh); without the flag, the default
/// budget's check alone.
fn raster_read_options(settings: &Settings, surface: &Surface) -> ReadOptions {
    let held = match &surface.source {
        Source::HeightField(hf) => (hf.width * hf.height) as u64 * crate::budget::BYTES_PER_DEM_CELL,
        Source::Mesh(_) => 0,
    };
    ReadOptions {
        max_bytes: settings
            .limits
            .max_memory
            .map(|gb| crate::budget::budget(Some(gb)).saturating_sub(held).max(1)),
        ..ReadOptions::default()
    }
}

/// Replaces each cell's class code with its value; an error names the codes the table
/// misses (with their cell counts) or a cell that is not a whole code.
fn map_classes(path: &Path, at: &str, grid: &mut Grid<f32>, classes: &[Class]) -> Result<()> {
    let mut missing: BTreeMap<i64, usize> = BTreeMap::new();
    for v in grid.data.iter_mut() {
        if v.is_nan() {
            continue;
        }
        if v.fract() != 0.0 || !v.is_finite() {
            return Err(Error::input(
                path,
                format!(
                    "cell value {v} is not a whole class code, but {at} gives classes: is this raster categorical?"
                ),
            ));
        }
        let code = *v as i64;
        match classes.binary_search_by_key(&code, |c| c.code) {
            Ok(k) => *v = classes[k].value as f32,
            Err(_) => *missing.entry(code).or_default() += 1,
        }
    }
    if !missing.is_empty() {
        let list: Vec<String> = missing
            .iter()
            .take(12)
            .map(|(c, n)| format!("{c} ({n} cells)"))
            .collect();
        let more = if missing.len() > 12 {
            format!(" and {} more", missing.len() - 12)
        } else {
            String::new()
        };
        return Err(Error::input(
            path,
            format!(
                "class {}{more} not in {at}.classes: give every class present a value",
                list.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The raster's CRS: the scene's, else its GeoTIFF keys', else its `.prj`'s.
fn raster_crs(r: &Raster, path: &Path, given: Option<&Crs>) -> Result<Option<Crs>> {
    if let Some(c) = given {
        return Ok(Some(c.clone()));
    }
    file_crs(r.geokeys.as_ref(), r.prj.as_deref(), path)
}

/// The CRS a file's keys or `.prj` name.
fn file_crs(keys: Option<&crate::raster::GeoKeys>, prj: Option<&str>, path: &Path) -> Result<Option<Crs>> {
    if let Some(k) = keys {
        if let Some(c) = Crs::from_geokeys(k).map_err(|m| Error::input(path, m))? {
            return Ok(Some(c));
        }
    }
    match prj {
        Some(w) => Crs::from_wkt(w)
            .map(Some)
            .map_err(|m| Error::input(path.with_extension("prj"), m)),
        None => Ok(None),
    }
}

/// The DEM's CRS: the settings' `surface.crs`, else its file's.
pub fn dem_crs(settings: &Settings, hf: &HeightField) -> Result<Option<Crs>> {
    if let Some(c) = &settings.surface.crs {
        return Ok(Some(c.clone()));
    }
    let path = hf.file.as_ref().map_or_else(|| "the DEM".into(), |f| f.path.clone());
    file_crs(
        hf.geokeys.as_ref(),
        hf.file.as_ref().and_then(|f| f.prj.as_deref()),
        &path,
    )
}

/// CRS units per georeference unit: drape holds a foot CRS's GeoTIFF georeference in
/// metres.
pub fn to_native(keys: Option<&crate::raster::GeoKeys>) -> f64 {
    1.0 / keys.map_or(1.0, |k| k.unit_m)
}

/// Where the raster lies on the surface.
fn place(
    settings: &Settings,
    at: &[KeyPart],
    req: &RasterSource,
    r: &Raster,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Placement> {
    let path = req.path.as_path();
    let given = req.crs.as_ref();
    let hf = match &surface.source {
        Source::HeightField(hf) => hf,
        Source::Mesh(_) => {
            if r.georef.is_some() {
                notes.push(format!(
                    "raster {}: a mesh has no georeference, so its georeference is not used: stretched over the mesh's UVs",
                    path.display()
                ));
            }
            return Ok(Placement::Uv);
        }
    };
    let (Some(dem_geo), Some(ras_geo)) = (hf.georef, r.georef) else {
        if hf.georef.is_some() {
            warnings.push(format!(
                "{} has no georeference: it is stretched over the DEM's extent",
                path.display()
            ));
        }
        return Ok(Placement::Uv);
    };
    let dem_name = hf
        .file
        .as_ref()
        .map_or_else(|| "the DEM".into(), |f| f.path.display().to_string());
    let surface_side = Side {
        georef: dem_geo,
        size: (hf.width, hf.height),
        to_native: to_native(hf.geokeys.as_ref()),
    };
    let raster_side = Side {
        georef: ras_geo,
        size: (r.width, r.height),
        to_native: to_native(r.geokeys.as_ref()),
    };
    let dem_crs = dem_crs(settings, hf)?;
    let ras_crs = raster_crs(r, path, given)?;
    let kind = |g: &GeoRef| if g.geographic { "degrees" } else { "projected units" };
    let placement = match (&dem_crs, &ras_crs) {
        (Some(d), Some(s)) if d.same_as(s) => Placement::affine(&surface_side, &raster_side),
        (Some(d), Some(s)) => {
            let exact = ExactWarp {
                surface: surface_side,
                raster: raster_side,
                transform: CrsTransform::new(d, s),
            };
            // the method and its error follow in `Placement::describe`'s line
            notes.push(format!(
                "raster {}: from {} onto the DEM's {}",
                path.display(),
                s.label,
                d.label
            ));
            match req.warp {
                WarpMethod::Exact => Placement::Exact(Box::new(exact)),
                WarpMethod::Lattice => Placement::Lattice(Box::new(WarpLattice::build(&exact))),
            }
        }
        (d, s) => {
            if dem_geo.geographic != ras_geo.geographic {
                return Err(Error::input(
                    path,
                    format!(
                        "its georeference is in {} and {dem_name}'s in {}, and {} names no CRS, so it cannot be reprojected: give {} (\"EPSG:<code>\")",
                        kind(&ras_geo),
                        kind(&dem_geo),
                        if s.is_none() { "it" } else { "the DEM" },
                        if s.is_none() {
                            format!("{}.crs", key_string(at))
                        } else {
                            "surface.crs".into()
                        }
                    ),
                ));
            }
            match (d, s) {
                (Some(d), None) => warnings.push(format!(
                    "{} names no CRS: assumed to be {dem_name}'s ({}); set {}.crs if it is not",
                    path.display(),
                    d.label,
                    key_string(at)
                )),
                (None, Some(s)) => warnings.push(format!(
                    "{dem_name} names no CRS: assumed to be {}'s ({}); set surface.crs if it is not",
                    path.display(),
                    s.label
                )),
                _ => {}
            }
            Placement::affine(&surface_side, &raster_side)
        }
    };
    if placement.overlap(OVERLAP_PROBES) == 0.0 {
        let ext = |g: &GeoRef, w: usize, h: usize| {
            format!(
                "west {:.6} .. east {:.6}, south {:.6} .. north {:.6}",
                g.west,
                g.west + g.dx * w as f64,
                g.north - g.dy * h as f64,
                g.north
            )
        };
        return Err(Error::input(
            path,
            format!(
                "does not overlap {dem_name}: the raster covers {}{}, the DEM {}{}",
                ext(&ras_geo, r.width, r.height),
                ras_crs.as_ref().map_or(String::new(), |c| format!(" ({})", c.label)),
                ext(&dem_geo, hf.width, hf.height),
                dem_crs.as_ref().map_or(String::new(), |c| format!(" ({})", c.label)),
            ),
        ));
    }
    Ok(placement)
}
