//! The seed's pipeline end to end: load -> surface with frames -> layers -> perturbation
//! -> shading set-up -> camera. [`prepare`] turns a scene (plus command-line overrides)
//! into everything a renderer needs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::{Vec2, Vec3};

use crate::camera::{auto_frame, framed_aspect, Camera, Framing, Projection};
use crate::colormap::ColorMap;
use crate::cpu::{Aov, ColorField, RenderOptions, Shading};
use crate::data::{modulation_grid, sample_grid, Field, MapMode, Mapping, Range};
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::key;
use crate::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use crate::raster::{read_raster, read_raster_bytes, ReadOptions};
use crate::scene::{
    AovKind, Assets, LayerSpec, LoadedScene, ProjectionKind, ShapeKind, SourceKind, DEFAULT_SCENE_DEM,
    DEFAULT_SCENE_DEM_PATH,
};
use crate::shade::{Light, Lighting, Material, DEFAULT_LIGHTS_VIEW, DEFAULT_LIGHT_INTENSITY};
use crate::spots::{SpotArray, SpotParams};
use crate::surface::mesh_io::read_mesh;
use crate::surface::procedural::{tessellate, Sphere, Torus};
use crate::surface::{normals, uv, Mesh};
use crate::surface::{HeightField, Surface};
use crate::tangent::{self, FrameMethod, TangentReport};

/// Default cap on the mesh's vertices along its longer side (about 8 million triangles,
/// 2 GiB with the BVH): shading normals and perturbation maps keep full resolution, so
/// a coarser mesh only moves silhouettes by a fraction of a cell.
pub const DEFAULT_MESH_CAP: usize = 2048;

/// Largest image side accepted, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Command-line choices that override the scene.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// DEM to drape on instead of the scene's surface.
    pub dem: Option<PathBuf>,
    /// Mesh to drape on instead of the scene's surface.
    pub mesh: Option<PathBuf>,
    /// Render the bare surface (no layers).
    pub no_layers: bool,
    /// Output file.
    pub output: Option<PathBuf>,
    /// Image size, pixels (height 0: from the framed aspect).
    pub size: Option<(u32, u32)>,
    /// What to write per pixel.
    pub aov: Option<Aov>,
    /// Sub-pixel samples per axis.
    pub supersample: Option<u32>,
    /// Derivative method of the perturbation maps.
    pub derivative: Option<Derivative>,
    /// Vertical exaggeration.
    pub exaggeration: Option<f64>,
    /// Cell size, metres.
    pub cell_size: Option<f64>,
    /// PNG heightmaps: metres per grey level.
    pub elevation_scale: Option<f64>,
    /// Tangent frames.
    pub frames: Option<FrameMethod>,
}

impl Prepared {
    /// Renders with the CPU ray caster (building the BVH first).
    pub fn render_cpu(&self, progress: Option<&indicatif::ProgressBar>) -> crate::cpu::Image {
        let tracer = crate::cpu::Tracer::new(&self.surface.mesh);
        crate::cpu::render(
            &crate::cpu::RenderScene {
                surface: &self.surface,
                tracer: &tracer,
                stack: &self.stack,
                shading: &self.shading,
                camera: &self.camera,
            },
            self.options,
            progress,
        )
    }
}

/// A scene ready to render, with notes for `--verbose` and stage timings.
pub struct Prepared {
    /// The surface (mesh for intersection; heightfield for shading normals).
    pub surface: Surface,
    /// The data layers, composed per sample.
    pub stack: LayerStack,
    /// Material, lights and colour.
    pub shading: Shading,
    /// The camera with the image size.
    pub camera: Camera,
    /// Supersampling and AOV.
    pub options: RenderOptions,
    /// Where the image goes.
    pub output: PathBuf,
    /// Human-readable facts about what was built.
    pub notes: Vec<String>,
    /// (stage, time) pairs.
    pub timings: Vec<(&'static str, Duration)>,
    /// The layer specifications the stack was built from (for rebuilding one).
    pub specs: Vec<LayerSpec>,
    /// The derivative method the maps use.
    pub derivative: Derivative,
}

/// A DEM to read: its path, and its bytes when it is embedded in the binary.
type DemSource = (PathBuf, Option<&'static [u8]>);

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

fn surface_choice(scene: &LoadedScene, ov: &Overrides) -> Result<SurfaceChoice> {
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
        Some(d) => match scene.assets {
            Assets::Embedded if d == Path::new(DEFAULT_SCENE_DEM_PATH) => {
                Ok(Some((d.clone(), Some(DEFAULT_SCENE_DEM))))
            }
            _ => Ok(Some((scene.resolve(d), None))),
        },
        None => Ok(None),
    }
}

/// Loads the DEM at `path` (or its embedded bytes) as a heightfield, with the scene's
/// and the overrides' cell size, nodata, PNG scale and exaggeration.
fn load_dem(scene: &LoadedScene, ov: &Overrides, path: &Path, embedded: Option<&'static [u8]>) -> Result<HeightField> {
    let surf = &scene.spec.surface;
    let opts = ReadOptions {
        nodata: surf.nodata,
        elevation_scale: ov.elevation_scale.or(surf.elevation_scale),
        elevation_offset: surf.elevation_offset,
    };
    let raster = match embedded {
        Some(bytes) => read_raster_bytes(path, bytes, &opts)?,
        None => read_raster(path, &opts)?,
    };
    let (dx, dy) = match (
        ov.cell_size.map(|c| (c, c)),
        surf.cell_size.map(|c| c.pair()),
        raster.georef,
    ) {
        (Some(c), _, _) | (None, Some(c), _) => c,
        (None, None, Some(g)) => g.cell_size_m(raster.height),
        (None, None, None) => (1.0, 1.0),
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
        return Err(scene.error_at(
            &key!["surface", "cell_size"],
            format!("cell size must be positive, got {dx} x {dy}"),
        ));
    }
    let exaggeration = ov.exaggeration.or(surf.exaggeration).unwrap_or(1.0);
    if !exaggeration.is_finite() || exaggeration < 0.0 {
        return Err(scene.error_at(
            &key!["surface", "exaggeration"],
            format!("must be a finite number >= 0, got {exaggeration}"),
        ));
    }
    Ok(HeightField::from_raster(raster, dx, dy, exaggeration))
}

/// Loads a mesh file or generates a shape, completes normals, UVs and tangent frames,
/// and returns the surface with notes on what was done.
pub fn load_mesh_surface(
    scene: &LoadedScene,
    ov: &Overrides,
    choice: &SurfaceChoiceRef,
) -> Result<(Surface, Vec<String>)> {
    let s = &scene.spec.surface;
    let mut notes = Vec::new();
    let frames = ov.frames.or(s.frames);
    let (mesh, frames, report) = match choice {
        SurfaceChoiceRef::Shape(kind) => {
            let [nu, nv] = s.segments.unwrap_or([192, 96]);
            if !(3..=8192).contains(&nu) || !(2..=8192).contains(&nv) {
                return Err(scene.error_at(
                    &key!["surface", "segments"],
                    "segments must be within 3..8192 around and 2..8192 along",
                ));
            }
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
                },
            };
            (mesh, frames, report)
        }
        SurfaceChoiceRef::MeshFile(path) => {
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
            (mesh, frames, report)
        }
    };
    if let Some(v) = tangent::first_bad_frame(&mesh, 1e-5) {
        return Err(Error::Usage(format!(
            "internal: vertex {v} has an unusable tangent frame"
        )));
    }
    let surface = Surface::from_mesh(mesh, frames, report);
    notes.push(format!(
        "frames: {:?}; {} vertices ({} after splitting at tangent seams), {} fallbacks to a frame from the normal (degenerate UVs); {:.4} x {:.4} world units per unit of u, v",
        surface.frames,
        surface.report.vertices_in,
        surface.report.vertices_out,
        surface.report.fallbacks,
        surface.uv_extent.x,
        surface.uv_extent.y
    ));
    Ok((surface, notes))
}

/// A borrowed [`SurfaceChoice`] for mesh surfaces.
pub enum SurfaceChoiceRef<'a> {
    /// A mesh file.
    MeshFile(&'a Path),
    /// A generated shape.
    Shape(ShapeKind),
}

/// The layers `drape render --dem FILE` uses without a scene: slope in large spots and
/// northness in small bumps/dimples, sigmas scaled to the surface's shorter side.
pub fn default_layers(extent: Vec2) -> Vec<LayerSpec> {
    let short = extent.min_element() as f64;
    let layer = |name: &str, source, sigma: f64, map| LayerSpec {
        name: Some(name.into()),
        source,
        path: None,
        angle: 0.0,
        center: None,
        at: 0.0,
        low: 0.0,
        high: None,
        value: None,
        sigma,
        spacing: None,
        jitter: None,
        relief: None,
        seed: None,
        gain: None,
        truncate: None,
        map,
    };
    vec![
        layer("slope", SourceKind::Slope, short / 70.0, Mapping::default()),
        layer(
            "northness",
            SourceKind::Northness,
            short / 185.0,
            Mapping {
                mode: Some(MapMode::Fixed),
                lo: Some(-1.0),
                hi: Some(1.0),
                range: Range::Signed,
                clamp: true,
            },
        ),
    ]
}

/// Builds the data field a layer (or the colour) reads.
fn build_field(
    scene: &LoadedScene,
    at: &[crate::scene::KeyPart],
    source: SourceKind,
    path: Option<&PathBuf>,
    spec: Option<&LayerSpec>,
) -> Result<Field> {
    Ok(match source {
        SourceKind::Elevation => Field::Elevation,
        SourceKind::Slope => Field::Slope,
        SourceKind::Aspect => Field::Aspect,
        SourceKind::Northness => Field::Northness,
        SourceKind::Eastness => Field::Eastness,
        SourceKind::Raster => {
            let mut k = at.to_vec();
            k.push("path".into());
            let p = path.ok_or_else(|| scene.error_at(&k, "source = \"raster\" needs a path"))?;
            let r = read_raster(&scene.resolve(p), &ReadOptions::default())?;
            Field::Raster {
                grid: Grid {
                    width: r.width,
                    height: r.height,
                    data: r.values,
                },
                georef: r.georef,
            }
        }
        SourceKind::Gradient => Field::Gradient {
            angle: spec.map_or(0.0, |s| s.angle),
        },
        SourceKind::Radial => Field::Radial {
            center: spec.and_then(|s| s.center).map_or(Vec2::splat(0.5), Vec2::from),
        },
        SourceKind::Step => Field::Step {
            angle: spec.map_or(0.0, |s| s.angle),
            at: spec.map_or(0.0, |s| s.at),
            low: spec.map_or(0.0, |s| s.low),
            high: spec.and_then(|s| s.high).unwrap_or(1.0),
        },
        SourceKind::Constant => Field::Constant(spec.and_then(|s| s.value).unwrap_or(1.0)),
    })
}

/// Texel grid size for a layer of `sigma` on a surface of `extent`.
pub fn layer_grid_size(extent: Vec2, sigma: f64, texels_per_sigma: f64, max_texels: usize) -> (usize, usize) {
    let side = |len: f32| ((len as f64 * texels_per_sigma / sigma).ceil() as usize).clamp(4, max_texels.max(4));
    (side(extent.x), side(extent.y))
}

/// Builds every layer's perturbation and modulation maps.
pub fn build_layers(
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
    derivative: Derivative,
    notes: &mut Vec<String>,
) -> Result<LayerStack> {
    let pert = &scene.spec.perturbation;
    if !(pert.texels_per_sigma.is_finite() && pert.texels_per_sigma >= 1.0) {
        return Err(scene.error_at(&key!["perturbation", "texels_per_sigma"], "must be at least 1"));
    }
    for (i, a) in specs.iter().enumerate() {
        for (j, b) in specs.iter().enumerate().take(i) {
            if a.sigma == b.sigma {
                return Err(scene.error_at(
                    &key!["layers", i, "sigma"],
                    format!(
                        "layers[{j}] already uses sigma {}: each layer needs its own sigma so its spots can be told apart",
                        a.sigma
                    ),
                ));
            }
        }
    }
    let mut layers = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let name = s.name.clone().unwrap_or_else(|| format!("layer{i}"));
        let d = SpotParams::with_sigma(s.sigma);
        let params = SpotParams {
            sigma: s.sigma,
            spacing: s.spacing.unwrap_or(d.spacing),
            jitter: s.jitter.unwrap_or(d.jitter),
            relief: s.relief.unwrap_or(d.relief),
            seed: s.seed.unwrap_or(d.seed),
            truncate: s.truncate.unwrap_or(d.truncate),
        };
        let spots =
            SpotArray::new(params, surface.uv_extent).map_err(|m| scene.error_at(&key!["layers", i, "sigma"], m))?;
        let (w, h) = layer_grid_size(surface.uv_extent, s.sigma, pert.texels_per_sigma, pert.max_texels);
        let field = build_field(scene, &key!["layers", i], s.source, s.path.as_ref(), Some(s))?;
        let raw = sample_grid(&field, surface, w, h);
        let (modulation, stats) = modulation_grid(&raw, &s.map, field.is_synthetic())
            .map_err(|m| scene.error_at(&key!["layers", i, "map"], m))?;
        let perturbation = perturbation_map(&spots, w, h, derivative);
        notes.push(format!(
            "layer {name:?}: {:?}, sigma {} ({} spots), maps {w} x {h} texels ({:.1} per sigma), data {:.4} .. {:.4} -> modulation, {:.1}% of texels with data",
            s.source,
            s.sigma,
            spots.centres.len(),
            s.sigma * w as f64 / surface.uv_extent.x as f64,
            stats.lo,
            stats.hi,
            100.0 * stats.valid_fraction
        ));
        layers.push(LayerMaps {
            name,
            sigma: s.sigma,
            gain: s.gain.unwrap_or(1.0),
            perturbation,
            modulation,
        });
    }
    LayerStack::new(layers).map_err(Error::Usage)
}

fn vec3(a: Option<[f32; 3]>, default: Vec3) -> Vec3 {
    a.map_or(default, Vec3::from)
}

/// Material, lights and data-driven colour from the scene.
pub fn build_shading(
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
    hf_size: (usize, usize),
) -> Result<Shading> {
    let m = &scene.spec.material;
    let d = Material::default();
    let material = Material {
        ka: m.ka.unwrap_or(d.ka),
        kd: m.kd.unwrap_or(d.kd),
        ks: m.ks.unwrap_or(d.ks),
        n: m.n.unwrap_or(d.n),
        od: vec3(m.od, d.od),
        os: vec3(m.os, d.os),
    };
    if !(material.n.is_finite() && material.n >= 0.0) {
        return Err(scene.error_at(&key!["material", "n"], "specular exponent must be >= 0"));
    }
    let l = &scene.spec.lights;
    let lights = match &l.directional {
        Some(list) => list
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let dir = Vec3::from(s.direction);
                if !dir.is_finite() || dir.length_squared() == 0.0 {
                    return Err(scene.error_at(
                        &key!["lights", "directional", i, "direction"],
                        "must be a non-zero vector",
                    ));
                }
                Ok(Light {
                    dir: dir.normalize(),
                    intensity: vec3(s.intensity, Vec3::splat(DEFAULT_LIGHT_INTENSITY)),
                })
            })
            .collect::<Result<Vec<_>>>()?,
        None => DEFAULT_LIGHTS_VIEW
            .iter()
            .map(|d| Light {
                dir: Vec3::from(*d).normalize(),
                intensity: Vec3::splat(DEFAULT_LIGHT_INTENSITY),
            })
            .collect(),
    };
    let lighting_view = Lighting {
        ambient: vec3(l.ambient, Vec3::ONE),
        lights,
    };

    let color = match &m.color {
        None => None,
        Some(c) => {
            let name = c.colormap.clone().unwrap_or_else(|| "viridis".into());
            let map = ColorMap::named(&name).ok_or_else(|| {
                scene.error_at(
                    &key!["material", "color", "colormap"],
                    format!(
                        "unknown colour map {name:?}; known: {}",
                        crate::colormap::NAMES.join(", ")
                    ),
                )
            })?;
            let (field, mapping, (w, h)) = match (&c.layer, c.source) {
                (Some(layer), None) => {
                    let (i, s) = specs
                        .iter()
                        .enumerate()
                        .find(|(i, s)| s.name.clone().unwrap_or_else(|| format!("layer{i}")) == *layer)
                        .ok_or_else(|| {
                            scene.error_at(
                                &key!["material", "color", "layer"],
                                format!("no layer is named {layer:?}"),
                            )
                        })?;
                    let f = build_field(scene, &key!["layers", i], s.source, s.path.as_ref(), Some(s))?;
                    (f, s.map, hf_size)
                }
                (None, Some(src)) => {
                    let f = build_field(scene, &key!["material", "color"], src, c.path.as_ref(), None)?;
                    (f, c.map, hf_size)
                }
                _ => {
                    return Err(scene.error_at(
                        &key!["material", "color"],
                        "give exactly one of layer = \"name\" or source = \"...\"",
                    ));
                }
            };
            let raw = sample_grid(&field, surface, w, h);
            let synthetic = field.is_synthetic();
            let stats = mapping
                .bounds(&raw.data, synthetic)
                .map_err(|e| scene.error_at(&key!["material", "color", "map"], e))?;
            let identity = mapping.mode.unwrap_or(if synthetic {
                MapMode::Identity
            } else {
                MapMode::Percentile
            }) == MapMode::Identity;
            let to_unit = |f: f32| {
                if mapping.range == Range::Unsigned && !identity {
                    f
                } else {
                    0.5 * (f + 1.0)
                }
            };
            let t = raw
                .data
                .iter()
                .map(|&v| {
                    if v.is_finite() {
                        to_unit(mapping.apply(v, &stats, synthetic))
                    } else {
                        f32::NAN
                    }
                })
                .collect();
            Some(ColorField {
                t: Grid {
                    width: w,
                    height: h,
                    data: t,
                },
                map,
            })
        }
    };
    Ok(Shading {
        material,
        lighting_view,
        color,
    })
}

/// Builds the camera for the scene over `bounds`.
pub fn build_camera(scene: &LoadedScene, ov: &Overrides, bounds: (Vec3, Vec3), mesh: bool) -> Result<Camera> {
    let c = &scene.spec.camera;
    let default = if mesh {
        ProjectionKind::Perspective
    } else {
        ProjectionKind::Orthographic
    };
    let perspective = c.projection.unwrap_or(default) == ProjectionKind::Perspective;
    let azimuth = c.azimuth.unwrap_or(if mesh { 160.0 } else { 180.0 });
    let elevation = c.elevation.unwrap_or(if mesh {
        20.0
    } else if perspective {
        35.0
    } else {
        90.0
    });
    let fov = c.fov.unwrap_or(35.0);
    if !(fov > 0.0 && fov < 179.0) {
        return Err(scene.error_at(
            &key!["camera", "fov"],
            format!("field of view must be within 0..179 degrees, got {fov}"),
        ));
    }
    let margin = c.margin.unwrap_or(0.02);
    let (w, h) = ov
        .size
        .or(scene.spec.output.size.map(|[w, h]| (w, h)))
        .unwrap_or((1024, 0));
    let explicit = c.eye.zip(c.target);
    let h = if h == 0 {
        let aspect = if explicit.is_some() || perspective {
            4.0 / 3.0
        } else {
            framed_aspect(bounds, azimuth, elevation)
        };
        ((w as f32 / aspect.clamp(0.05, 20.0)).round() as u32).max(1)
    } else {
        h
    };
    if w == 0 || w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
        return Err(scene.error_at(
            &key!["output", "size"],
            format!("image size {w} x {h} must be within 1..{MAX_IMAGE_SIDE} per side"),
        ));
    }
    let framing = Framing {
        azimuth,
        elevation,
        perspective: perspective.then_some(fov),
        margin,
    };
    let mut cam = match explicit {
        Some((eye, target)) => {
            let up = vec3(c.up, Vec3::Y);
            let projection = if perspective {
                Projection::Perspective { fov_y: fov }
            } else {
                let framed = auto_frame(bounds, &framing, w, h);
                match framed.projection {
                    Projection::Orthographic { height } => Projection::Orthographic {
                        height: c.view_height.unwrap_or(height),
                    },
                    p => p,
                }
            };
            if (Vec3::from(eye) - Vec3::from(target)).length_squared() == 0.0 {
                return Err(scene.error_at(&key!["camera", "eye"], "eye and target must differ"));
            }
            Camera::look_at(eye.into(), target.into(), up, projection, w, h)
        }
        None => auto_frame(bounds, &framing, w, h),
    };
    if let (Some(vh), Projection::Orthographic { .. }) = (c.view_height, cam.projection) {
        cam.projection = Projection::Orthographic { height: vh };
    }
    Ok(cam)
}

/// Turns a scene and overrides into a [`Prepared`] render.
pub fn prepare(scene: &LoadedScene, ov: &Overrides) -> Result<Prepared> {
    let mut timings = Vec::new();
    let mut notes = Vec::new();
    let t0 = Instant::now();
    let choice = surface_choice(scene, ov)?;
    let supersample = ov.supersample.or(scene.spec.output.supersample).unwrap_or(1);
    if !(1..=16).contains(&supersample) {
        return Err(scene.error_at(
            &key!["output", "supersample"],
            format!("must be within 1..16, got {supersample}"),
        ));
    }
    let (surface, camera, hf_size) = match &choice {
        SurfaceChoice::Dem((path, embedded)) => {
            let hf = load_dem(scene, ov, path, *embedded)?;
            timings.push(("load", t0.elapsed()));
            notes.push(format!(
                "surface: {} x {} cells of {:.2} x {:.2} m ({:.1}% valid), exaggeration {}",
                hf.width,
                hf.height,
                hf.dx,
                hf.dy,
                100.0 * hf.elevation.iter().filter(|v| v.is_finite()).count() as f64 / hf.elevation.len() as f64,
                hf.exaggeration
            ));
            let camera = build_camera(scene, ov, hf.bounds(), false)?;
            let max_side = scene
                .spec
                .surface
                .mesh_resolution
                .unwrap_or(((camera.width.max(camera.height) * supersample) as usize).clamp(256, DEFAULT_MESH_CAP))
                .max(2);
            let t1 = Instant::now();
            let max_t = scene.spec.perturbation.max_texels;
            let hf_size = (hf.width.min(max_t), hf.height.min(max_t));
            let mut surface = Surface::from_heightfield(hf, max_side);
            if surface.mesh.triangles.is_empty() {
                return Err(Error::input(
                    path,
                    "the DEM has no 2 x 2 block of valid cells to make a triangle from",
                ));
            }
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
            (surface, camera, hf_size)
        }
        SurfaceChoice::MeshFile(_) | SurfaceChoice::Shape(_) => {
            let source = match &choice {
                SurfaceChoice::MeshFile(path) => SurfaceChoiceRef::MeshFile(path),
                SurfaceChoice::Shape(kind) => SurfaceChoiceRef::Shape(*kind),
                SurfaceChoice::Dem(_) => unreachable!("handled above"),
            };
            let (surface, n) = load_mesh_surface(scene, ov, &source)?;
            notes.extend(n);
            timings.push(("load", t0.elapsed()));
            let camera = build_camera(scene, ov, surface.mesh.bounds(), true)?;
            (surface, camera, (1024, 1024))
        }
    };
    notes.push(format!(
        "mesh: {} vertices, {} triangles",
        surface.mesh.positions.len(),
        surface.mesh.triangles.len()
    ));

    let t2 = Instant::now();
    let specs: Vec<LayerSpec> = if ov.no_layers {
        Vec::new()
    } else if (ov.dem.is_some() || ov.mesh.is_some())
        && scene.spec.layers.is_empty()
        && scene.path == Path::new("<command line>")
    {
        default_layers(surface.uv_extent)
    } else {
        scene.spec.layers.clone()
    };
    let derivative = ov.derivative.unwrap_or(scene.spec.perturbation.derivative);
    let stack = build_layers(scene, &specs, &surface, derivative, &mut notes)?;
    let shading = build_shading(scene, &specs, &surface, hf_size)?;
    timings.push(("layers", t2.elapsed()));

    let aov = ov.aov.unwrap_or(match scene.spec.output.aov {
        AovKind::Shading => Aov::Shading,
        AovKind::Normal => Aov::Normal,
    });
    let output = ov.output.clone().or(scene.spec.output.path.clone()).unwrap_or_else(|| {
        let suffix = if aov == Aov::Normal { "_normal.exr" } else { ".png" };
        PathBuf::from("out").join(format!("{}{suffix}", scene.name))
    });
    crate::output::kind_for(&output)?;
    Ok(Prepared {
        surface,
        stack,
        shading,
        camera,
        options: RenderOptions { supersample, aov },
        output,
        notes,
        timings,
        specs,
        derivative,
    })
}
