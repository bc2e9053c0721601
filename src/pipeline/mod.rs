//! The seed's pipeline end to end, one module per stage: load and surface with frames
//! ([`surface`]), camera ([`camera`]), layers and perturbation ([`layers`]), shading set-up
//! ([`shading`]). [`prepare`] runs them and returns everything a renderer, the shape
//! analysis or an exporter needs; [`crate::render::render`] renders the result.

pub mod camera;
pub mod edge_aliasing;
pub mod layers;
pub mod overrides;
pub mod quality;
mod raster_source;
pub mod shading;
pub mod surface;

use std::path::PathBuf;
use std::time::{Duration, Instant};

pub use camera::{build_camera, MAX_IMAGE_SIDE};
pub use layers::{build_layers, default_layers, layer_data, layer_field, layer_grid_size, LayerKey};
pub use overrides::Overrides;
pub use raster_source::{dem_crs, to_native, Class};
pub use shading::{build_shading, color_data_field};
pub use surface::{
    dem_read_options, drapes_a_mesh, load_mesh_surface, surface_choice, DemSource, SurfaceChoice, SurfaceChoiceRef,
    DEFAULT_MESH_CAP,
};

use crate::camera::Camera;
use crate::error::Result;
use crate::image::{Aov, RenderOptions};
use crate::key;
use crate::perturb::{Derivative, LayerStack};
use crate::scene::{AovKind, LayerSpec, LoadedScene, SceneOrigin};
use crate::shade::Shading;
use crate::surface::Surface;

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
    /// What a legend says about each layer.
    pub keys: Vec<layers::LayerKey>,
    /// Where the legend goes in a PNG output.
    pub legend: crate::scene::LegendPlace,
    /// What a user should hear even without `--verbose`: a quality level that cannot meet
    /// its budget here, and why.
    pub warnings: Vec<String>,
    /// (stage, time) pairs.
    pub timings: Vec<(&'static str, Duration)>,
    /// The layer specifications the stack was built from (for rebuilding one).
    pub specs: Vec<LayerSpec>,
    /// The derivative method the maps use.
    pub derivative: Derivative,
    /// How the CPU renders a DEM.
    pub dem_renderer: crate::image::DemRenderer,
}

/// Turns a scene and overrides into a [`Prepared`] render.
pub fn prepare(scene: &LoadedScene, ov: &Overrides) -> Result<Prepared> {
    let mut timings = Vec::new();
    let mut notes = Vec::new();
    let mut warnings = Vec::new();
    let choice = surface::surface_choice(scene, ov)?;
    let given_supersample = ov.supersample.or(scene.spec.output.supersample);
    let mut supersample = given_supersample.unwrap_or(1);
    if !(1..=16).contains(&supersample) {
        return Err(scene.error_at(
            &key!["output", "supersample"],
            format!("must be within 1..16, got {supersample}"),
        ));
    }
    let quality = quality::Quality::chosen(ov.quality, &scene.spec);
    // exact quality reads the DEM at full resolution unless a level is given
    let level_given = ov.dem_level.is_some() || scene.spec.surface.level.is_some();
    let exact_ov;
    let ov = if quality.full_resolution(level_given) {
        exact_ov = Overrides {
            dem_level: Some(crate::raster::level::DemLevel::Level(0)),
            ..ov.clone()
        };
        &exact_ov
    } else {
        ov
    };
    let mut built = surface::build_surface(scene, ov, &choice, supersample, &mut timings, &mut notes)?;
    // a quality level's picks; a DEM whose level follows the view is read again only when
    // the samples picked need another level
    let plan = match quality {
        quality::Quality::Fixed => None,
        q => {
            let p = quality_plan(q, scene, ov, &built, given_supersample, level_given);
            if p.supersample != supersample {
                if !level_given && built.dem_level_changes(scene, ov, p.supersample) {
                    (timings, notes) = (Vec::new(), Vec::new());
                    built = surface::build_surface(scene, ov, &choice, p.supersample, &mut timings, &mut notes)?;
                } else {
                    built.resample_mesh(scene, p.supersample);
                }
            }
            supersample = p.supersample;
            Some(p)
        }
    };
    let surface = built.surface;
    notes.push(match &surface.source {
        crate::surface::Source::Mesh(_) => format!(
            "mesh: {} vertices, {} triangles",
            surface.mesh().positions.len(),
            surface.mesh().triangles.len()
        ),
        crate::surface::Source::HeightField(_) => format!(
            "mesh: built only for renderers that need triangles, one vertex per {} cells",
            surface.mesh_stride
        ),
    });

    let t = Instant::now();
    let mut specs = layer_specs(scene, ov, &surface);
    for s in specs.iter_mut() {
        s.truncate = s.truncate.or(plan.as_ref().map(|p| p.truncate));
    }
    let planned_scene;
    let scene = match &plan {
        Some(p) => {
            notes.push(p.describe());
            warnings.extend(p.warning());
            let mut s = scene.clone();
            s.spec.perturbation.texels_per_sigma = Some(p.texels_per_sigma);
            planned_scene = s;
            &planned_scene
        }
        None => scene,
    };
    check_memory(scene, ov, &surface, &built.camera, &specs, supersample)?;
    check_work(scene, ov, &built.camera, supersample)?;
    let derivative = ov.derivative.unwrap_or(scene.spec.perturbation.derivative);
    let mut keys = Vec::new();
    let stack = build_layers(
        scene,
        &specs,
        &surface,
        derivative,
        &mut notes,
        &mut warnings,
        &mut keys,
    )?;
    let legend = ov.legend.or(scene.spec.legend.place).unwrap_or(match surface.source {
        crate::surface::Source::HeightField(_) => crate::scene::LegendPlace::Right,
        crate::surface::Source::Mesh(_) => crate::scene::LegendPlace::None,
    });
    let shading = build_shading(
        scene,
        &specs,
        &surface,
        built.color_grid,
        &built.camera,
        &mut notes,
        &mut warnings,
    )?;
    timings.push(("layers", t.elapsed()));

    let aov = ov.aov.unwrap_or(match scene.spec.output.aov {
        AovKind::Shading => Aov::Shading,
        AovKind::Normal => Aov::Normal,
    });
    let output = output_path(scene, ov, aov)?;
    Ok(Prepared {
        warnings,
        keys,
        legend,
        surface,
        stack,
        shading,
        camera: built.camera,
        options: RenderOptions { supersample, aov },
        output,
        notes,
        timings,
        specs,
        derivative,
        dem_renderer: ov.dem_renderer.unwrap_or_default(),
    })
}

/// The plan of quality level `q` for the surface and camera `built` (the layers the
/// scene would get, what the scene and flags fix kept).
fn quality_plan(
    q: quality::Quality,
    scene: &LoadedScene,
    ov: &Overrides,
    built: &surface::BuiltSurface,
    given_supersample: Option<u32>,
    level_given: bool,
) -> quality::QualityPlan {
    let surface = &built.surface;
    let specs = layer_specs(scene, ov, surface);
    let camera = &built.camera;
    let straight_down = scene.spec.camera.elevation.is_none_or(|e| e >= 89.0)
        && matches!(camera.projection, crate::camera::Projection::Orthographic { .. });
    let (pixels_per_metre, edges) = match &surface.source {
        // seen from above, a heightfield's spots are squeezed by its steep ground alone,
        // and nothing occludes
        crate::surface::Source::HeightField(hf) if straight_down => (
            quality::steep_foreshortening(hf) / quality::pixel_world(camera, hf.bounds()),
            None,
        ),
        // any other view: measured on the surface's triangles (a DEM's at most 512² cells)
        crate::surface::Source::HeightField(hf) => {
            let step = ((hf.width * hf.height) as f64 / 262_144.0).sqrt().ceil().max(1.0) as usize;
            let mesh = hf.to_mesh(step);
            (
                quality::mesh_pixels_per_metre(&mesh, surface.uv_extent, camera),
                edge_aliasing::census(&mesh, camera),
            )
        }
        crate::surface::Source::Mesh(_) => (
            quality::mesh_pixels_per_metre(surface.mesh(), surface.uv_extent, camera),
            edge_aliasing::census(surface.mesh(), camera),
        ),
    };
    let pixels = (camera.width as u64 * camera.height as u64).max(1);
    let limit = ov.max_samples.unwrap_or(MAX_SAMPLES);
    let fixed = quality::Fixed {
        texels_per_sigma: scene.spec.perturbation.texels_per_sigma,
        supersample: given_supersample,
        dem_level: level_given,
        max_supersample: ((limit / pixels) as f64).sqrt().floor().clamp(1.0, 16.0) as u32,
    };
    let plan_kernel = straight_down && matches!(surface.source, crate::surface::Source::HeightField(_));
    let view = quality::ViewMeasure {
        pixels_per_metre,
        edges,
        pixels: pixels as f64,
        spot_area: f64::from(surface.uv_extent.x) * f64::from(surface.uv_extent.y),
        texel_cost: if plan_kernel { 4.0 } else { 1.0 },
    };
    quality::plan(q, &specs, &view, fixed)
}

/// Refuses a render whose DEM, layer maps and image would not fit the memory budget,
/// before the layer maps and the image are allocated.
fn check_memory(
    scene: &LoadedScene,
    ov: &Overrides,
    surface: &Surface,
    camera: &crate::camera::Camera,
    specs: &[LayerSpec],
    supersample: u32,
) -> Result<()> {
    use crate::budget::{BYTES_PER_DEM_CELL, BYTES_PER_LAYER_TEXEL, BYTES_PER_MESH_TRIANGLE, BYTES_PER_PIXEL};
    let (cells, triangles) = match &surface.source {
        crate::surface::Source::HeightField(hf) => ((hf.width * hf.height) as u64, 0),
        crate::surface::Source::Mesh(_) => (0, surface.mesh().triangles.len() as u64),
    };
    let pert = &scene.spec.perturbation;
    let texels: u64 = specs
        .iter()
        .filter(|s| s.sigma.is_finite() && s.sigma > 0.0)
        .map(|s| {
            let (w, h) = layer_grid_size(surface.uv_extent, s.sigma, pert.texels(), pert.max_texels);
            (w as u64).saturating_mul(h as u64)
        })
        .fold(0, u64::saturating_add);
    let pixels = (camera.width as u64) * (camera.height as u64);
    let ss = (supersample as u64).pow(2);
    let parts = [
        ("DEM", cells.saturating_mul(BYTES_PER_DEM_CELL)),
        ("mesh", triangles.saturating_mul(BYTES_PER_MESH_TRIANGLE)),
        ("layer maps", texels.saturating_mul(BYTES_PER_LAYER_TEXEL)),
        // a GPU render holds its samples too
        ("image", pixels.saturating_mul(BYTES_PER_PIXEL).saturating_mul(1 + ss)),
    ];
    let named = ov.dem.clone().or(ov.mesh.clone()).unwrap_or_else(|| scene.path.clone());
    crate::budget::check(&parts, crate::budget::budget(ov.max_memory), ov.max_memory.is_some())
        .map_err(|m| crate::error::Error::input(named, format!("a {} x {} render {m}", camera.width, camera.height)))
}

/// Most samples (pixels x supersample²) a render shades unless `--max-samples` allows
/// more: 2^32, over a minute of the CPU kernels on a 2-core machine (16384² at one sample
/// a pixel is 0.27 G; at 16 x 16, 69 G, most of an hour).
pub const MAX_SAMPLES: u64 = 1 << 32;

/// Refuses, before any work, a render whose samples (pixels x supersample²) pass
/// [`MAX_SAMPLES`] or `--max-samples`: the count that drives its time.
fn check_work(scene: &LoadedScene, ov: &Overrides, camera: &crate::camera::Camera, supersample: u32) -> Result<()> {
    let samples = (camera.width as u64) * (camera.height as u64) * (supersample as u64).pow(2);
    let limit = ov.max_samples.unwrap_or(MAX_SAMPLES);
    if samples <= limit {
        return Ok(());
    }
    Err(scene.error_at(
        &key!["output", "supersample"],
        format!(
            "a {} x {} image at {supersample} x {supersample} samples a pixel shades {} samples, past the limit of {} (the default is about a minute's work on two cores); lower the size or the supersampling, or pass --max-samples {samples} to allow it",
            camera.width,
            camera.height,
            count_text(samples),
            count_text(limit)
        ),
    ))
}

/// `n` for a message: 17.18 G, 4.10 k, or the number itself under a thousand.
fn count_text(n: u64) -> String {
    match n {
        0..1_000 => n.to_string(),
        1_000..1_000_000 => format!("{:.2} k", n as f64 / 1e3),
        1_000_000..1_000_000_000 => format!("{:.2} M", n as f64 / 1e6),
        _ => format!("{:.2} G", n as f64 / 1e9),
    }
}

/// The layers to build: none with `--no-layers`; the default layers (slope, northness)
/// for a surface given by flags alone; else the scene's.
fn layer_specs(scene: &LoadedScene, ov: &Overrides, surface: &Surface) -> Vec<LayerSpec> {
    if ov.no_layers {
        Vec::new()
    } else if (ov.dem.is_some() || ov.mesh.is_some())
        && scene.spec.layers.is_empty()
        && scene.origin == SceneOrigin::CommandLine
    {
        default_layers(surface.spot_frame.whole_extent)
    } else {
        scene.spec.layers.clone()
    }
}

/// Where the image goes: the flag, the scene's `output.path`, or `out/<scene>.png`
/// (`out/<scene>_normal.exr` for normals); refuses an unknown extension.
fn output_path(scene: &LoadedScene, ov: &Overrides, aov: Aov) -> Result<PathBuf> {
    let output = ov.output.clone().or(scene.spec.output.path.clone()).unwrap_or_else(|| {
        let suffix = if aov == Aov::Normal { "_normal.exr" } else { ".png" };
        PathBuf::from("out").join(format!("{}{suffix}", scene.name))
    });
    crate::output::kind_for(&output)?;
    refuse_overwriting_an_input(scene, ov, &output)?;
    Ok(output)
}

/// Refuses an output path that names one of the run's input files (the scene, its DEM or
/// mesh, a layer's or the colour's raster): writing it would destroy what was read.
pub fn refuse_overwriting_an_input(scene: &LoadedScene, ov: &Overrides, output: &std::path::Path) -> Result<()> {
    let Ok(out) = output.canonicalize() else {
        // nothing there yet: it cannot be an input
        return Ok(());
    };
    let spec = &scene.spec;
    let mut inputs: Vec<PathBuf> = [ov.dem.clone(), ov.mesh.clone()].into_iter().flatten().collect();
    if matches!(scene.origin, crate::scene::SceneOrigin::File { .. }) {
        inputs.push(scene.path.clone());
    }
    let written = [spec.surface.dem.as_ref(), spec.surface.mesh.as_ref()]
        .into_iter()
        .chain(spec.layers.iter().map(|l| l.path.as_ref()))
        .chain(spec.material.color.iter().map(|c| c.path.as_ref()))
        .flatten();
    inputs.extend(written.map(|p| scene.resolve(p)));
    match inputs.iter().find(|p| p.canonicalize().is_ok_and(|p| p == out)) {
        Some(p) => Err(crate::Error::Usage(format!(
            "{}: the output would overwrite the input {}; write somewhere else",
            output.display(),
            p.display()
        ))),
        None => Ok(()),
    }
}
