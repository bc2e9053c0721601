//! A `source = "raster"` layer or colour: the file read, its CRS and the DEM's resolved
//! (scene `crs`, GeoTIFF keys, `.prj`), the raster placed on the surface (reprojected when
//! the CRSs differ), and categorical classes mapped to their values (docs/design.md §17).

use std::collections::BTreeMap;
use std::path::Path;

use crate::data::{Field, Resample, WarpMethod};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::raster::crs::{Crs, CrsTransform};
use crate::raster::placement::{ExactWarp, Placement, Side, WarpLattice};
use crate::raster::{read_raster, GeoRef, Raster, ReadOptions};
use crate::scene::{ClassSpec, KeyPart, LoadedScene};
use crate::surface::{HeightField, Source, Surface};

/// What a scene says about one raster source.
pub(super) struct RasterRequest<'a> {
    /// The scene key of the layer or colour (`layers[2]`, `material.color`).
    pub at: &'a [KeyPart],
    /// The file, resolved against the scene's folder.
    pub path: &'a Path,
    /// The scene's `crs`, overriding the file's.
    pub crs: Option<&'a str>,
    /// The scene's class table.
    pub classes: Option<&'a BTreeMap<String, ClassSpec>>,
    /// The scene's `resample`.
    pub resample: Option<Resample>,
    /// The scene's `warp`.
    pub warp: Option<WarpMethod>,
}

/// One class of a categorical layer, for the legend.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    /// The code cells hold.
    pub code: i64,
    /// The value it becomes (data units).
    pub value: f64,
    /// What the legend calls it.
    pub label: String,
}

/// Surface points checked per side for overlap with the raster.
const OVERLAP_PROBES: usize = 64;

/// Reads and places the raster `req` names on `surface`; `classes` gets its class table
/// (empty for continuous data).
pub(super) fn raster_field(
    scene: &LoadedScene,
    req: &RasterRequest,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
    classes: &mut Vec<Class>,
) -> Result<Field> {
    let key = |part: &str| {
        let mut k = req.at.to_vec();
        k.push(part.into());
        k
    };
    let mut r = read_raster(req.path, &ReadOptions::default())?;
    let given_crs = req
        .crs
        .map(|c| Crs::from_user(c).map_err(|m| scene.error_at(&key("crs"), m)))
        .transpose()?;
    let resample = match (req.classes, req.resample) {
        (Some(_), Some(Resample::Bilinear)) => {
            return Err(scene.error_at(
                &key("resample"),
                "a categorical raster (classes) is resampled by nearest neighbour: classes cannot be blended",
            ))
        }
        (Some(_), _) => Resample::Nearest,
        (None, r) => r.unwrap_or_default(),
    };
    let mut grid = Grid {
        width: r.width,
        height: r.height,
        // the cells move into the field; placing reads only the georeference and CRS
        data: std::mem::take(&mut r.values),
    };
    if let Some(table) = req.classes {
        *classes = class_table(scene, &key("classes"), table)?;
        map_classes(req.path, &key_text(req.at), &mut grid, classes)?;
    }
    let placement = place(scene, req, &r, given_crs.as_ref(), surface, notes, warnings)?;
    notes.push(format!("raster {}: {}", req.path.display(), placement.describe()));
    Ok(Field::Raster {
        grid,
        placement,
        resample,
    })
}

/// `layers[2]` for messages.
fn key_text(at: &[KeyPart]) -> String {
    let mut s = String::new();
    for p in at {
        match p {
            KeyPart::Name(k) if s.is_empty() => s.push_str(k),
            KeyPart::Name(k) => {
                s.push('.');
                s.push_str(k);
            }
            KeyPart::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The scene's class table, codes checked to be whole numbers and values finite.
fn class_table(scene: &LoadedScene, at: &[KeyPart], table: &BTreeMap<String, ClassSpec>) -> Result<Vec<Class>> {
    if table.is_empty() {
        return Err(scene.error_at(at, "the class table is empty: list each class code = value"));
    }
    let mut out = Vec::new();
    for (code, spec) in table {
        let mut k = at.to_vec();
        k.push(code.as_str().into());
        let c: i64 = code
            .trim()
            .parse()
            .map_err(|_| scene.error_at(&k, format!("class code {code:?} is not a whole number")))?;
        if c.unsigned_abs() > 1 << 24 {
            return Err(scene.error_at(
                &k,
                format!("class code {c} is beyond 2^24, where cells cannot tell codes apart"),
            ));
        }
        let value = spec.value();
        if !value.is_finite() {
            return Err(scene.error_at(&k, format!("class value must be finite (got {value})")));
        }
        out.push(Class {
            code: c,
            value,
            label: spec.label().map_or_else(|| c.to_string(), str::to_string),
        });
    }
    out.sort_by_key(|c| c.code);
    Ok(out)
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

/// The DEM's CRS: the scene's `surface.crs`, else its file's.
pub fn dem_crs(scene: &LoadedScene, hf: &HeightField) -> Result<Option<Crs>> {
    if let Some(c) = &scene.spec.surface.crs {
        return Crs::from_user(c)
            .map(Some)
            .map_err(|m| scene.error_at(&crate::key!["surface", "crs"], m));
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
    scene: &LoadedScene,
    req: &RasterRequest,
    r: &Raster,
    given: Option<&Crs>,
    surface: &Surface,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Placement> {
    let path = req.path;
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
    let dem_crs = dem_crs(scene, hf)?;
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
            match req.warp.unwrap_or_default() {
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
                            format!("{}.crs", key_text(req.at))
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
                    key_text(req.at)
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
