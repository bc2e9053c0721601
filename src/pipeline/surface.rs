//! The surface stage: which surface a scene drapes on (DEM, mesh file or generated
//! shape), loading it, and completing normals, UVs and tangent frames
//! (docs/design.md §2, §3).

use std::path::Path;
use std::time::{Duration, Instant};

use super::camera::build_camera;
use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::key;
use crate::model::{ProjectionKind, ShapeKind};
use crate::raster::level::{DemLevel, LevelChoice};
use crate::raster::{read_raster, read_raster_bytes, ReadOptions};
use crate::settings::{DemFile, Purpose, Settings, ShapeSettings, SurfaceKind, CELL_RANGE_M};
use crate::spots::SpotFrame;
use crate::surface::mesh_io::read_mesh;
use crate::surface::procedural::{tessellate, Sphere, Torus};
use crate::surface::tangent::{self, FrameMethod, TangentReport};
use crate::surface::{normals, uv, HeightField, Mesh, Surface};
use glam::{DVec2, Vec2};

/// The smallest and largest bounding-box diagonal of a mesh surface, world units.
pub const MIN_MESH_SPAN: f64 = 1e-4;
/// See [`MIN_MESH_SPAN`].
pub const MAX_MESH_SPAN: f64 = 1e12;

/// The largest elevation magnitude a DEM may hold, metres.
pub const MAX_ELEVATION: f32 = 1e7;

/// Default cap on the mesh's vertices along its longer side (about 8 million triangles,
/// 2 GiB with the BVH): shading normals and perturbation maps keep full resolution, so
/// a coarser mesh only moves silhouettes by a fraction of a cell.
pub const DEFAULT_MESH_CAP: usize = 2048;

/// Largest true relief (highest minus lowest valid elevation) per metre of the DEM's
/// narrower side: 1e4 lets a DEM stored in millimetres through (a 1 km cliff over 1 km is
/// 1e3 then) and stops cells a unit mistake made micrometres.
pub const MAX_RELIEF_PER_WIDTH: f64 = 1e4;

/// How the settings' DEM is read: nodata, PNG elevation scale and offset, and the
/// memory budget; full resolution, no window.
pub fn dem_read_options(settings: &Settings) -> ReadOptions {
    let surf = &settings.surface;
    ReadOptions {
        nodata: surf.nodata,
        elevation_scale: surf.elevation_scale,
        elevation_offset: surf.elevation_offset,
        max_bytes: settings.limits.max_memory.map(|gb| crate::budget::budget(Some(gb))),
        level: LevelChoice::Fixed(0),
        window: None,
    }
}

/// Loads the DEM `dem` as a heightfield at `level`, with the settings' cell size, nodata,
/// PNG scale and exaggeration.
fn load_dem(settings: &Settings, dem: &DemFile, level: LevelChoice) -> Result<(HeightField, DemRead, SpotFrame)> {
    let surf = &settings.surface;
    let path = dem.path.as_path();
    let opts = ReadOptions {
        level,
        window: surf.window,
        ..dem_read_options(settings)
    };
    let mut raster = match dem.embedded {
        Some(bytes) => read_raster_bytes(path, bytes, &opts)?,
        None => read_raster(path, &opts)?,
    };
    // elevations are metres as they are: 64-bit values past single precision were read
    // in a power-of-ten unit ([`crate::raster::Raster::unit`]); huge ones are no terrain,
    // tiny ones are flat ground
    if raster.unit > 1.0 {
        let extreme = raster.valid_range().map_or(0.0, |(lo, hi)| lo.abs().max(hi.abs())) as f64 * raster.unit;
        return Err(Error::input(
            path,
            format!(
                "elevations reach {extreme:e} m, past any terrain (at most {MAX_ELEVATION:e} m): is its nodata value declared, or its unit not metres? (--elevation-scale, --cell-size)"
            ),
        ));
    }
    if raster.unit < 1.0 {
        let unit = raster.unit;
        raster.values.iter_mut().for_each(|v| *v = (*v as f64 * unit) as f32);
        raster.unit = 1.0;
    }
    // full-resolution cells of the whole file, metres: its own (the georeference at the
    // file's centre latitude), or the one given (checked in the settings), or 1
    let (fw, fh) = raster.full_size;
    let given = surf.cell_size;
    let full_cell = match (given, raster.file_georef) {
        (Some(c), _) => c,
        (None, Some(g)) => g.cell_size_m(raster.file_size.1),
        (None, None) => (1.0, 1.0),
    };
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
    // a cell outside 1 micrometre .. 10000 km is a wrong geotransform, not a terrain:
    // refused before anything is sized by it (a cell size given is checked where it
    // enters, in the settings)
    if !(CELL_RANGE_M.0..=CELL_RANGE_M.1).contains(&full_cell.0)
        || !(CELL_RANGE_M.0..=CELL_RANGE_M.1).contains(&full_cell.1)
    {
        return Err(Error::input(
            path,
            format!(
                "cells of {:e} x {:e} m (from its georeference) are outside {:e} .. {:e} m: check the geotransform or the CRS, or give surface.cell_size (--cell-size)",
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
    let exaggeration = surf.exaggeration;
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

/// The level of the DEM the settings' view needs ([`DemLevel`]): a fixed level when
/// given (or when exact quality or an export reads full resolution); for `auto`, the
/// coarsest level whose cells are no larger than a sample when the camera frames the
/// whole DEM (a placed camera may zoom in: full resolution then). Oblique and
/// perspective views ask for twice the samples, as their near ground is seen larger. An
/// analysis asks for its grid's side instead.
pub(super) fn dem_level_choice(settings: &Settings) -> LevelChoice {
    let c = &settings.camera;
    match settings.surface.level.value {
        DemLevel::Level(l) => LevelChoice::Fixed(l),
        DemLevel::Auto if c.placed() => LevelChoice::Fixed(0),
        DemLevel::Auto => match settings.purpose {
            Purpose::Analysis { side } => {
                let side = side.min(u32::MAX as usize) as u32;
                LevelChoice::Fit {
                    width_px: side,
                    height_px: side,
                    samples_per_px: 1,
                }
            }
            Purpose::Image | Purpose::View | Purpose::Export => {
                let (w, h) = settings.output.size;
                let perspective = c.projection == ProjectionKind::Perspective;
                let plan = !perspective && c.elevation >= 90.0;
                // refinement samples a plan view at half-pixel spacing (centres and
                // corners): the level whose cells are that, the DEM's relief filtered to
                // the lattice (the bumps are what refinement measures)
                let samples_per_px = match settings.output.refine {
                    Some(_) if plan => 2,
                    _ => settings.output.supersample.value * if plan { 1 } else { 2 },
                };
                match settings.output.dem_grid {
                    Some(g) => LevelChoice::Grid {
                        within: g.within,
                        samples_per_px,
                    },
                    None => LevelChoice::Fit {
                        width_px: w,
                        // perspective views are 4:3 unless sized
                        height_px: if perspective && h == 0 { (w * 3).div_ceil(4) } else { h },
                        samples_per_px,
                    },
                }
            }
        },
    }
}

/// Loads a mesh file or generates a shape, completes normals, UVs and tangent frames,
/// and returns the surface with notes on what was done.
pub fn load_mesh_surface(settings: &Settings) -> Result<(Surface, Vec<String>)> {
    let mut notes = Vec::new();
    let frames = settings.surface.frames.value;
    let (mesh, report) = match &settings.surface.kind {
        SurfaceKind::Shape(shape) => generated_mesh(settings, shape, frames, &mut notes)?,
        SurfaceKind::MeshFile(path) => file_mesh(settings, path, &mut notes)?,
        SurfaceKind::Dem(d) => return Err(Error::Internal(format!("{} is a DEM, not a mesh", d.path.display()))),
    };
    // single-precision geometry: measured, a sphere renders whole from radius 1e-4 to
    // 1e12 and shows nothing past 1e13 or under 1e-5 (squared distances overflow or
    // vanish under the renderers' epsilons); refuse what would render an empty image
    let (lo, hi) = mesh.bounds();
    let span = (hi.as_dvec3() - lo.as_dvec3()).length();
    if !(MIN_MESH_SPAN..=MAX_MESH_SPAN).contains(&span) {
        let what = format!(
            "the surface spans {span:.3e} world units, outside the {MIN_MESH_SPAN:e} .. {MAX_MESH_SPAN:e} drape's single-precision renderers resolve; scale it into that range"
        );
        return Err(match &settings.surface.kind {
            SurfaceKind::MeshFile(path) => Error::input(path, what),
            _ => settings.error_at(&key!["surface", "radius"], what),
        });
    }
    // overlapping UVs (duplicated faces, say) make every UV raster cost a grid per layer
    // of overlap: 2.5 M copies of one face would take hours
    if let SurfaceKind::MeshFile(path) = &settings.surface.kind {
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

/// A generated sphere or torus with closed-form frames (or MikkTSpace when asked).
fn generated_mesh(
    settings: &Settings,
    shape: &ShapeSettings,
    frames: FrameMethod,
    notes: &mut Vec<String>,
) -> Result<(Mesh, TangentReport)> {
    let [nu, nv] = shape.segments;
    // two triangles a quad, budgeted before any is made (8192 x 8192 is 134 M triangles,
    // about 43 GB through the renderer)
    let triangles = 2 * nu as u64 * nv as u64;
    let limits = &settings.limits;
    crate::budget::check(
        &[(
            "the mesh",
            triangles.saturating_mul(crate::budget::BYTES_PER_MESH_TRIANGLE),
        )],
        limits.memory_bytes(),
        limits.max_memory.is_some(),
    )
    .map_err(|m| {
        settings.error_at(
            &key!["surface", "segments"],
            format!("{nu} x {nv} segments make {triangles} triangles, which {m}"),
        )
    })?;
    let mut mesh = match shape.kind {
        ShapeKind::Sphere => tessellate(&Sphere { radius: shape.radius }, nu, nv),
        ShapeKind::Torus => tessellate(
            &Torus {
                major: shape.radius,
                minor: shape.minor_radius,
            },
            nu,
            nv,
        ),
    };
    notes.push(format!("surface: generated {:?}, {nu} x {nv} quads", shape.kind));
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
    Ok((mesh, report))
}

/// A mesh file with normals (generated or repaired), UVs (from the file or projected)
/// and MikkTSpace tangents.
fn file_mesh(settings: &Settings, path: &Path, notes: &mut Vec<String>) -> Result<(Mesh, TangentReport)> {
    let s = &settings.surface;
    let mut raw = read_mesh(path)?;
    let crease = s.crease_angle;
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
        let proj = s.projection;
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
    Ok((mesh, report))
}

/// A surface with the camera that views it and the grid the data colour is sampled on.
pub struct BuiltSurface {
    /// The surface.
    pub surface: Surface,
    /// The camera with the image size.
    pub camera: Camera,
    /// The DEM grid the camera's pixels are, for a GeoTIFF on it.
    pub dem_grid: Option<crate::dem_grid::DemGrid>,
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
    /// True when a DEM whose level follows the view must be read again for the
    /// settings' samples a pixel: the level those samples need is not the one read.
    pub fn dem_level_changes(&self, settings: &Settings) -> bool {
        self.dem_read
            .is_some_and(|r| dem_level_choice(settings).choose(r.full_cells.0, r.full_cells.1) != r.level)
    }

    /// Sets a DEM surface's triangle mesh (for the renderers that need one; built on first
    /// use) to the resolution the settings' samples a pixel need.
    pub fn resample_mesh(&mut self, settings: &Settings) {
        if let crate::surface::Source::HeightField(hf) = &self.surface.source {
            let side = dem_mesh_side(settings, &self.camera);
            self.surface.mesh_stride = crate::surface::heightfield::stride_for(hf.width, hf.height, side);
        }
    }
}

/// Largest side, in vertices, of a DEM's triangle mesh: the settings' `mesh_resolution`,
/// or the image's samples along its longer side (within 256 .. the default cap).
fn dem_mesh_side(settings: &Settings, camera: &Camera) -> usize {
    let ss = settings.output.supersample.value;
    settings
        .surface
        .mesh_resolution
        .unwrap_or(((camera.width.max(camera.height) * ss) as usize).clamp(256, DEFAULT_MESH_CAP))
        .max(2)
}

/// Loads or generates the settings' surface and builds its camera; the samples a pixel
/// set a DEM's level and mesh resolution. Adds `load` and `mesh` timings and notes.
pub fn build_surface(
    settings: &Settings,
    timings: &mut Vec<(&'static str, Duration)>,
    notes: &mut Vec<String>,
) -> Result<BuiltSurface> {
    let t0 = Instant::now();
    if let SurfaceKind::Dem(dem) = &settings.surface.kind {
        return dem_surface(settings, dem, timings, notes);
    }
    let (surface, n) = load_mesh_surface(settings)?;
    notes.extend(n);
    timings.push(("load", t0.elapsed()));
    let camera = build_camera(settings, surface.mesh().bounds())?;
    Ok(BuiltSurface {
        surface,
        camera,
        dem_grid: None,
        color_grid: (1024, 1024),
        dem_read: None,
    })
}

/// A DEM as terrain: the heightfield, a camera over its bounds, and a mesh of about one
/// vertex per sample (at most [`DEFAULT_MESH_CAP`] a side unless the settings say).
fn dem_surface(
    settings: &Settings,
    dem: &DemFile,
    timings: &mut Vec<(&'static str, Duration)>,
    notes: &mut Vec<String>,
) -> Result<BuiltSurface> {
    let t0 = Instant::now();
    let (hf, read, spot_frame) = load_dem(settings, dem, dem_level_choice(settings))?;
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
    // no terrain reaches 1e7 m (the Earth's radius is 6.4e6): such values are an
    // undeclared nodata or a unit error, and f32 positions cannot resolve relief there
    let extreme = hf
        .elevation
        .iter()
        .copied()
        .filter(|z| z.is_finite())
        .fold(0.0f32, |m, z| m.max(z.abs()));
    if extreme > MAX_ELEVATION {
        return Err(Error::input(
            &dem.path,
            format!(
                "elevations reach {extreme:e} m, past any terrain (at most {MAX_ELEVATION:e} m): is its nodata value declared, or its unit not metres? (--elevation-scale, --cell-size)"
            ),
        ));
    }
    let half = glam::Vec3::new(0.5 * hf.dx, 0.0, 0.5 * hf.dy);
    let dem_grid = settings
        .output
        .dem_grid
        .and_then(|r| crate::dem_grid::DemGrid::of(&hf, read.full_cells, r.within));
    let camera = match &dem_grid {
        Some(g) => g.camera(&hf),
        None => build_camera(settings, (lo - half, hi + half))?,
    };
    let max_side = dem_mesh_side(settings, &camera);
    let t1 = Instant::now();
    let max_t = settings.maps.max_texels;
    let color_grid = (hf.width.min(max_t), hf.height.min(max_t));
    if !hf.has_triangle() {
        return Err(Error::input(
            &dem.path,
            "the DEM has no 2 x 2 block of valid cells to make a triangle from",
        ));
    }
    let mut surface = Surface::from_heightfield(hf, max_side);
    surface.spot_frame = spot_frame;
    if settings.surface.frames.value == FrameMethod::Mitsuba {
        surface.use_mitsuba_frames();
    }
    timings.push(("mesh", t1.elapsed()));
    Ok(BuiltSurface {
        surface,
        camera,
        dem_grid,
        color_grid,
        dem_read: Some(read),
    })
}
