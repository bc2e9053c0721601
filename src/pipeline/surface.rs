//! The surface stage: which surface a scene drapes on (DEM, mesh file or generated
//! shape), loading it, and completing normals, UVs and tangent frames
//! (docs/design.md §2, §3).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::camera::build_camera;
use super::overrides::Overrides;
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::key;
use crate::raster::level::{DemLevel, LevelChoice};
use crate::raster::{read_raster, read_raster_bytes, ReadOptions};
use crate::scene::{LoadedScene, ProjectionKind, SceneOrigin, ShapeKind, DEFAULT_SCENE_DEM, DEFAULT_SCENE_DEM_PATH};
use crate::spots::SpotFrame;
use crate::surface::mesh_io::read_mesh;
use crate::surface::procedural::{tessellate, Sphere, Torus};
use crate::surface::tangent::{self, FrameMethod, TangentReport};
use crate::surface::{normals, uv, HeightField, Mesh, Surface};
use glam::{DVec2, Vec2};

/// Default cap on the mesh's vertices along its longer side (about 8 million triangles,
/// 2 GiB with the BVH): shading normals and perturbation maps keep full resolution, so
/// a coarser mesh only moves silhouettes by a fraction of a cell.
pub const DEFAULT_MESH_CAP: usize = 2048;

/// A DEM to read: its path, and its bytes when it is embedded in the binary.
pub type DemSource = (PathBuf, Option<&'static [u8]>);

/// What a scene drapes on.
pub enum SurfaceChoice {
    /// A DEM (path, embedded bytes).
    Dem(DemSource),
    /// A mesh file.
    MeshFile(PathBuf),
    /// A generated shape.
    Shape(ShapeKind),
}

/// True when `scene` with `ov` drapes on a mesh (a mesh file or a generated shape), false
/// for a DEM — decided from the scene and flags alone, without loading anything.
pub fn drapes_a_mesh(scene: &LoadedScene, ov: &Overrides) -> Result<bool> {
    Ok(!matches!(surface_choice(scene, ov)?, SurfaceChoice::Dem(_)))
}

pub fn surface_choice(scene: &LoadedScene, ov: &Overrides) -> Result<SurfaceChoice> {
    if let Some(m) = &ov.mesh {
        return Ok(SurfaceChoice::MeshFile(m.clone()));
    }
    if ov.dem.is_none() {
        let s = &scene.spec.surface;
        let given = [s.dem.is_some(), s.mesh.is_some(), s.shape.is_some()]
            .iter()
            .filter(|&&b| b)
            .count();
        if given > 1 {
            return Err(scene.error_at(&key!["surface"], "give only one of dem, mesh or shape"));
        }
        if let Some(m) = &s.mesh {
            return Ok(SurfaceChoice::MeshFile(scene.resolve(m)));
        }
        if let Some(k) = s.shape {
            return Ok(SurfaceChoice::Shape(k));
        }
    }
    scene_dem(scene, ov)?.map(SurfaceChoice::Dem).ok_or_else(|| {
        scene.error_at(
            &key!["surface"],
            "the scene names no surface: set surface.dem, surface.mesh or surface.shape (or pass --dem/--mesh FILE)",
        )
    })
}

fn scene_dem(scene: &LoadedScene, ov: &Overrides) -> Result<Option<DemSource>> {
    if let Some(d) = &ov.dem {
        return Ok(Some((d.clone(), None)));
    }
    match &scene.spec.surface.dem {
        Some(d) => match scene.origin {
            SceneOrigin::EmbeddedDefault if d == Path::new(DEFAULT_SCENE_DEM_PATH) => {
                Ok(Some((d.clone(), Some(DEFAULT_SCENE_DEM))))
            }
            _ => Ok(Some((scene.resolve(d), None))),
        },
        None => Ok(None),
    }
}

/// The cell sizes a DEM may have, metres.
pub const CELL_RANGE_M: (f64, f64) = (1e-6, 1e7);

/// Largest true relief (highest minus lowest valid elevation) per metre of the DEM's
/// narrower side: 1e4 lets a DEM stored in millimetres through (a 1 km cliff over 1 km is
/// 1e3 then) and stops cells a unit mistake made micrometres.
pub const MAX_RELIEF_PER_WIDTH: f64 = 1e4;

/// Largest vertical exaggeration accepted.
pub const MAX_EXAGGERATION: f64 = 1e4;

/// How the scene's DEM is read: the scene's and the overrides' nodata, PNG elevation
/// scale and offset, and memory budget; full resolution, no window.
pub fn dem_read_options(scene: &LoadedScene, ov: &Overrides) -> ReadOptions {
    let surf = &scene.spec.surface;
    ReadOptions {
        nodata: surf.nodata,
        elevation_scale: ov.elevation_scale.or(surf.elevation_scale),
        elevation_offset: surf.elevation_offset,
        max_bytes: ov.max_memory.map(|gb| crate::budget::budget(Some(gb))),
        level: LevelChoice::Fixed(0),
        window: None,
    }
}

/// Loads the DEM at `path` (or its embedded bytes) as a heightfield, with the scene's
/// and the overrides' cell size, nodata, PNG scale and exaggeration.
fn load_dem(
    scene: &LoadedScene,
    ov: &Overrides,
    path: &Path,
    embedded: Option<&'static [u8]>,
    level: LevelChoice,
) -> Result<(HeightField, DemRead, SpotFrame)> {
    let surf = &scene.spec.surface;
    let opts = ReadOptions {
        level,
        window: ov.window.or(surf.window),
        ..dem_read_options(scene, ov)
    };
    let raster = match embedded {
        Some(bytes) => read_raster_bytes(path, bytes, &opts)?,
        None => read_raster(path, &opts)?,
    };
    // full-resolution cells of the whole file, metres: its own (the georeference at the
    // file's centre latitude), or the one given, or 1
    let (fw, fh) = raster.full_size;
    let given = ov.cell_size.map(|c| (c, c)).or(surf.cell_size.map(|c| c.pair()));
    let full_cell = match (given, raster.file_georef) {
        (Some(c), _) => c,
        (None, Some(g)) => g.cell_size_m(raster.file_size.1),
        (None, None) => (1.0, 1.0),
    };
    if !(full_cell.0 > 0.0 && full_cell.1 > 0.0 && full_cell.0.is_finite() && full_cell.1.is_finite()) {
        return Err(scene.error_at(
            &key!["surface", "cell_size"],
            format!("cell size must be positive, got {} x {}", full_cell.0, full_cell.1),
        ));
    }
    // this raster's cells (a level's are larger), and where its corner lies in the world
    // frame spots are placed in: CRS units times the file's metres per unit
    let (dx, dy, anchor) = match (raster.georef, raster.file_georef) {
        (Some(g), Some(file)) => {
            let per_unit = (full_cell.0 / file.dx, full_cell.1 / file.dy);
            let anchor = DVec2::new(g.west * per_unit.0, -g.north * per_unit.1);
            (g.dx * per_unit.0, g.dy * per_unit.1, anchor)
        }
        _ => (
            full_cell.0 * fw as f64 / raster.width as f64,
            full_cell.1 * fh as f64 / raster.height as f64,
            DVec2::ZERO,
        ),
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite() && anchor.is_finite()) {
        return Err(Error::input(
            path,
            format!("cell size {dx} x {dy} m (or the corner {anchor}) is not a positive finite number"),
        ));
    }
    // a cell outside 1 micrometre .. 10000 km is a wrong geotransform or --cell-size, not
    // a terrain: refused before anything is sized by it
    if !(CELL_RANGE_M.0..=CELL_RANGE_M.1).contains(&full_cell.0)
        || !(CELL_RANGE_M.0..=CELL_RANGE_M.1).contains(&full_cell.1)
    {
        let from = if given.is_some() {
            "the cell size given"
        } else {
            "its georeference"
        };
        return Err(Error::input(
            path,
            format!(
                "cells of {:e} x {:e} m (from {from}) are outside {:e} .. {:e} m: check the geotransform, the CRS or --cell-size",
                full_cell.0, full_cell.1, CELL_RANGE_M.0, CELL_RANGE_M.1
            ),
        ));
    }
    let frame = SpotFrame {
        anchor,
        whole_extent: Vec2::new(
            (raster.file_size.0 as f64 * full_cell.0) as f32,
            (raster.file_size.1 as f64 * full_cell.1) as f32,
        ),
    };
    let exaggeration = ov.exaggeration.or(surf.exaggeration).unwrap_or(1.0);
    // past 1e4 the exaggerated relief of any real DEM dwarfs its extent by orders of
    // magnitude, and f32 geometry (and the tracer's boxes) degenerate
    if !(0.0..=MAX_EXAGGERATION).contains(&exaggeration) {
        return Err(scene.error_at(
            &key!["surface", "exaggeration"],
            format!("must be a number within 0..{MAX_EXAGGERATION}, got {exaggeration:e}"),
        ));
    }
    let read = DemRead {
        level: raster.factor.trailing_zeros(),
        full_cells: raster.full_size,
    };
    let mut hf = HeightField::from_raster(raster, dx, dy, exaggeration);
    let file = hf.file.get_or_insert_with(Default::default);
    file.path = path.to_path_buf();
    file.cell_m = full_cell;
    // a true relief ten thousand times the DEM's width is no terrain: cells far too small
    // or elevations in the wrong unit
    if let Some((lo, hi)) = hf.z_range() {
        let width = hf.extent().min_element() as f64;
        let relief = (hi - lo) as f64;
        if relief > MAX_RELIEF_PER_WIDTH * width {
            return Err(Error::input(
                path,
                format!(
                    "elevations span {relief:.6e} m over a {width:.6e} m wide surface (more than {MAX_RELIEF_PER_WIDTH}x): the elevation unit (--elevation-scale), the cell size or the georeference is wrong"
                ),
            ));
        }
    }
    Ok((hf, read, frame))
}

/// The level of the DEM a scene's view needs ([`DemLevel`]): a fixed level when the
/// scene or `--dem-level` says; for `auto` (the default), the coarsest level whose cells
/// are no larger than a sample when the camera frames the whole DEM (an explicit eye,
/// target or view height may zoom in: full resolution then). Oblique and perspective
/// views ask for twice the samples, as their near ground is seen larger. An analysis
/// (`ov.analysis_side`) asks for its grid's side instead.
pub(super) fn dem_level_choice(scene: &LoadedScene, ov: &Overrides, supersample: u32) -> LevelChoice {
    let c = &scene.spec.camera;
    match ov.dem_level.or(scene.spec.surface.level).unwrap_or_default() {
        DemLevel::Level(l) => LevelChoice::Fixed(l),
        DemLevel::Auto if c.eye.is_some() || c.target.is_some() || c.view_height.is_some() => LevelChoice::Fixed(0),
        DemLevel::Auto if ov.analysis_side.is_some() => {
            let side = ov.analysis_side.unwrap_or(0).min(u32::MAX as usize) as u32;
            LevelChoice::Fit {
                width_px: side,
                height_px: side,
                samples_per_px: 1,
            }
        }
        DemLevel::Auto => {
            let (w, h) = ov
                .size
                .or(scene.spec.output.size.map(|[w, h]| (w, h)))
                .unwrap_or((1024, 0));
            let perspective = c.projection == Some(ProjectionKind::Perspective);
            let plan = !perspective && c.elevation.unwrap_or(90.0) >= 90.0;
            LevelChoice::Fit {
                width_px: w,
                // perspective views are 4:3 unless sized
                height_px: if perspective && h == 0 { (w * 3).div_ceil(4) } else { h },
                samples_per_px: supersample * if plan { 1 } else { 2 },
            }
        }
    }
}

/// Loads a mesh file or generates a shape, completes normals, UVs and tangent frames,
/// and returns the surface with notes on what was done.
pub fn load_mesh_surface(
    scene: &LoadedScene,
    ov: &Overrides,
    choice: &SurfaceChoiceRef,
) -> Result<(Surface, Vec<String>)> {
    let mut notes = Vec::new();
    let frames = ov.frames.or(scene.spec.surface.frames);
    let (mesh, frames, report) = match choice {
        SurfaceChoiceRef::Shape(kind) => generated_mesh(scene, *kind, frames, ov.max_memory, &mut notes)?,
        SurfaceChoiceRef::MeshFile(path) => file_mesh(scene, path, frames, &mut notes)?,
    };
    // overlapping UVs (duplicated faces, say) make every UV raster cost a grid per layer
    // of overlap: 2.5 M copies of one face would take hours
    if let SurfaceChoiceRef::MeshFile(path) = choice {
        let cover = crate::surface::uv_cover(&mesh);
        if cover > crate::surface::MAX_UV_COVER {
            return Err(Error::input(
                path,
                format!(
                    "the triangles' UVs cover the UV square {cover:.0} times over (at most {} is accepted): duplicated or stacked faces; remove them, or give the mesh UVs that do not overlap",
                    crate::surface::MAX_UV_COVER
                ),
            ));
        }
    }
    if let Some(v) = tangent::first_bad_frame(&mesh, 1e-5) {
        return Err(Error::Internal(format!("vertex {v} has an unusable tangent frame")));
    }
    let surface = Surface::from_mesh(mesh, frames, report);
    notes.push(format!(
        "frames: {:?}; {} vertices ({} after splitting at tangent seams), {} fallbacks to a frame from the normal (degenerate UVs), {} corners with their face's tangent (no MikkTSpace tangent: a vertex of {} faces or more); {:.4} x {:.4} world units per unit of u, v",
        surface.frames,
        surface.report.vertices_in,
        surface.report.vertices_out,
        surface.report.fallbacks,
        surface.report.face_tangents,
        crate::surface::tangent::MAX_MIKKTSPACE_VALENCE,
        surface.uv_extent.x,
        surface.uv_extent.y
    ));
    Ok((surface, notes))
}

/// A mesh with its frame method and what building its frames did.
type FramedMesh = (Mesh, FrameMethod, TangentReport);

/// A generated sphere or torus with closed-form frames (or MikkTSpace when asked).
fn generated_mesh(
    scene: &LoadedScene,
    kind: ShapeKind,
    frames: Option<FrameMethod>,
    max_memory: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<FramedMesh> {
    let s = &scene.spec.surface;
    let [nu, nv] = s.segments.unwrap_or([192, 96]);
    if !(3..=8192).contains(&nu) || !(2..=8192).contains(&nv) {
        return Err(scene.error_at(
            &key!["surface", "segments"],
            "segments must be within 3..8192 around and 2..8192 along",
        ));
    }
    // two triangles a quad, budgeted before any is made (8192 x 8192 is 134 M triangles,
    // about 43 GB through the renderer)
    let triangles = 2 * nu as u64 * nv as u64;
    crate::budget::check(
        &[(
            "the mesh",
            triangles.saturating_mul(crate::budget::BYTES_PER_MESH_TRIANGLE),
        )],
        crate::budget::budget(max_memory),
        max_memory.is_some(),
    )
    .map_err(|m| {
        scene.error_at(
            &key!["surface", "segments"],
            format!("{nu} x {nv} segments make {triangles} triangles, which {m}"),
        )
    })?;
    let r = s.radius.unwrap_or(1.0);
    let minor = s.minor_radius.unwrap_or(0.35);
    if !(r > 0.0 && r.is_finite() && minor > 0.0 && minor.is_finite()) {
        return Err(scene.error_at(&key!["surface", "radius"], "radii must be positive"));
    }
    let mut mesh = match kind {
        ShapeKind::Sphere => tessellate(&Sphere { radius: r }, nu, nv),
        ShapeKind::Torus => tessellate(&Torus { major: r, minor }, nu, nv),
    };
    notes.push(format!("surface: generated {kind:?}, {nu} x {nv} quads"));
    let frames = frames.unwrap_or(FrameMethod::Analytic);
    let n = mesh.positions.len();
    let report = match frames {
        FrameMethod::Mikktspace => tangent::mikktspace(&mut mesh),
        _ => TangentReport {
            vertices_in: n,
            vertices_out: n,
            fallbacks: 0,
            face_tangents: 0,
        },
    };
    Ok((mesh, frames, report))
}

/// A mesh file with normals (generated or repaired), UVs (from the file or projected)
/// and MikkTSpace tangents.
fn file_mesh(
    scene: &LoadedScene,
    path: &Path,
    frames: Option<FrameMethod>,
    notes: &mut Vec<String>,
) -> Result<FramedMesh> {
    let s = &scene.spec.surface;
    let frames = frames.unwrap_or(FrameMethod::Mikktspace);
    if frames == FrameMethod::Analytic {
        return Err(scene.error_at(
            &key!["surface", "frames"],
            "analytic frames exist only for DEMs and generated shapes; use mikktspace or mitsuba",
        ));
    }
    let mut raw = read_mesh(path)?;
    let crease = s.crease_angle.unwrap_or(60.0);
    match raw.normals {
        None => {
            let split = normals::generate(&mut raw, crease);
            notes.push(format!(
                "normals: generated, angle-weighted, crease {crease} degrees ({split} vertices split)"
            ));
        }
        Some(_) => {
            let fixed = normals::repair(&mut raw);
            notes.push(format!("normals: from the file ({fixed} unusable ones rebuilt)"));
        }
    }
    if raw.uvs.is_none() {
        let proj = s.projection.unwrap_or_default();
        let split = uv::project(&mut raw, proj);
        notes.push(format!(
            "uvs: none in the file, {proj:?} projection ({split} vertices split at seams)"
        ));
    } else {
        notes.push("uvs: from the file".into());
    }
    let n = raw.positions.len();
    let mut mesh = Mesh {
        positions: raw.positions,
        normals: raw.normals.unwrap_or_default(),
        uvs: raw.uvs.unwrap_or_default(),
        tangents: vec![glam::Vec4::new(1.0, 0.0, 0.0, 1.0); n],
        triangles: raw.triangles,
    };
    let report = tangent::mikktspace(&mut mesh);
    Ok((mesh, frames, report))
}

/// A borrowed [`SurfaceChoice`] for mesh surfaces.
pub enum SurfaceChoiceRef<'a> {
    /// A mesh file.
    MeshFile(&'a Path),
    /// A generated shape.
    Shape(ShapeKind),
}

/// A surface with the camera that views it and the grid the data colour is sampled on.
pub struct BuiltSurface {
    /// The surface.
    pub surface: Surface,
    /// The camera with the image size.
    pub camera: Camera,
    /// Texels of the data-colour grid.
    pub color_grid: (usize, usize),
    /// The DEM's level as read, for a heightfield surface.
    pub dem_read: Option<DemRead>,
}

/// Which level of a DEM was read, and of how many full-resolution cells (the file's or
/// its window's: what [`LevelChoice::choose`] was given).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DemRead {
    /// The level read (cells of `2^level` full-resolution cells a side).
    pub level: u32,
    /// Full-resolution cells (columns, rows) the level was chosen for.
    pub full_cells: (usize, usize),
}

impl BuiltSurface {
    /// True when a DEM whose level follows the view must be read again for
    /// `supersample` samples a pixel: the level those samples need is not the one read.
    pub fn dem_level_changes(&self, scene: &LoadedScene, ov: &Overrides, supersample: u32) -> bool {
        self.dem_read
            .is_some_and(|r| dem_level_choice(scene, ov, supersample).choose(r.full_cells.0, r.full_cells.1) != r.level)
    }

    /// Sets a DEM surface's triangle mesh (for the renderers that need one; built on first
    /// use) to the resolution `supersample` samples a pixel need.
    pub fn resample_mesh(&mut self, scene: &LoadedScene, supersample: u32) {
        if let crate::surface::Source::HeightField(hf) = &self.surface.source {
            let side = dem_mesh_side(scene, &self.camera, supersample);
            self.surface.mesh_stride = crate::surface::heightfield::stride_for(hf.width, hf.height, side);
        }
    }
}

/// Largest side, in vertices, of a DEM's triangle mesh: the scene's `mesh_resolution`, or
/// the image's samples along its longer side (within 256 .. the default cap).
fn dem_mesh_side(scene: &LoadedScene, camera: &Camera, supersample: u32) -> usize {
    scene
        .spec
        .surface
        .mesh_resolution
        .unwrap_or(((camera.width.max(camera.height) * supersample) as usize).clamp(256, DEFAULT_MESH_CAP))
        .max(2)
}

/// Loads or generates the surface `choice` names and builds its camera; `supersample`
/// sets a DEM's mesh resolution. Adds `load` and `mesh` timings and notes.
pub fn build_surface(
    scene: &LoadedScene,
    ov: &Overrides,
    choice: &SurfaceChoice,
    supersample: u32,
    timings: &mut Vec<(&'static str, Duration)>,
    notes: &mut Vec<String>,
) -> Result<BuiltSurface> {
    let t0 = Instant::now();
    let source = match choice {
        SurfaceChoice::Dem((path, embedded)) => {
            return dem_surface(scene, ov, (path, *embedded), supersample, timings, notes);
        }
        SurfaceChoice::MeshFile(path) => SurfaceChoiceRef::MeshFile(path),
        SurfaceChoice::Shape(kind) => SurfaceChoiceRef::Shape(*kind),
    };
    let (surface, n) = load_mesh_surface(scene, ov, &source)?;
    notes.extend(n);
    timings.push(("load", t0.elapsed()));
    let camera = build_camera(scene, ov, surface.mesh().bounds(), true)?;
    Ok(BuiltSurface {
        surface,
        camera,
        color_grid: (1024, 1024),
        dem_read: None,
    })
}

/// A DEM as terrain: the heightfield, a camera over its bounds, and a mesh of about one
/// vertex per sample (at most [`DEFAULT_MESH_CAP`] a side unless the scene says).
fn dem_surface(
    scene: &LoadedScene,
    ov: &Overrides,
    (path, embedded): (&Path, Option<&'static [u8]>),
    supersample: u32,
    timings: &mut Vec<(&'static str, Duration)>,
    notes: &mut Vec<String>,
) -> Result<BuiltSurface> {
    let t0 = Instant::now();
    let (hf, read, spot_frame) = load_dem(scene, ov, path, embedded, dem_level_choice(scene, ov, supersample))?;
    timings.push(("load", t0.elapsed()));
    let full = read.full_cells;
    if read.level > 0 {
        notes.push(format!(
            "surface: level {} of the DEM ({} x {} of its {} x {} cells): the view needs no finer (--dem-level 0 reads full resolution)",
            read.level,
            hf.width,
            hf.height,
            full.0,
            full.1
        ));
    }
    notes.push(format!(
        "surface: {} x {} cells of {:.2} x {:.2} m ({:.1}% valid), exaggeration {}",
        hf.width,
        hf.height,
        hf.dx,
        hf.dy,
        100.0 * hf.valid_cells() as f64 / hf.elevation.len() as f64,
        hf.exaggeration
    ));
    // framed on the raster's cell-edge extent (the valid cells' centres half a cell out):
    // a plan view of W x H pixels is then the W x H cells, pixel for cell, at any level
    let (lo, hi) = hf.bounds();
    let half = glam::Vec3::new(0.5 * hf.dx, 0.0, 0.5 * hf.dy);
    let camera = build_camera(scene, ov, (lo - half, hi + half), false)?;
    let max_side = dem_mesh_side(scene, &camera, supersample);
    let t1 = Instant::now();
    let max_t = scene.spec.perturbation.max_texels;
    let color_grid = (hf.width.min(max_t), hf.height.min(max_t));
    if !hf.has_triangle() {
        return Err(Error::input(
            path,
            "the DEM has no 2 x 2 block of valid cells to make a triangle from",
        ));
    }
    let mut surface = Surface::from_heightfield(hf, max_side);
    surface.spot_frame = spot_frame;
    match ov.frames.or(scene.spec.surface.frames) {
        Some(FrameMethod::Mitsuba) => surface.use_mitsuba_frames(),
        Some(FrameMethod::Mikktspace) => {
            return Err(scene.error_at(
                &key!["surface", "frames"],
                "DEMs use analytic (default) or mitsuba frames",
            ))
        }
        _ => {}
    }
    timings.push(("mesh", t1.elapsed()));
    Ok(BuiltSurface {
        surface,
        camera,
        color_grid,
        dem_read: Some(read),
    })
}
