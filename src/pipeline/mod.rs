//! The seed's pipeline end to end, one module per stage: load and surface with frames
//! ([`surface`]), camera ([`camera`]), layers and perturbation ([`layers`]), shading set-up
//! ([`shading`]). [`build`] runs them on resolved [`Settings`] (after the quality
//! planner, [`quality`], has made its picks) and returns everything a renderer, the shape
//! analysis or an exporter needs; [`crate::render::render`] renders the result.

pub mod camera;
pub mod edge_aliasing;
pub mod layers;
pub mod quality;
mod raster_source;
pub mod readability;
pub mod shading;
pub mod surface;

use std::time::{Duration, Instant};

pub use camera::build_camera;
pub use layers::{build_layers, default_layers, layer_field, layer_grid_size, LayerKey};
pub use raster_source::{dem_crs, to_native};
pub use shading::{build_shading, color_data_field, field_of};
pub use surface::{dem_read_options, load_mesh_surface, BuiltSurface, DEFAULT_MESH_CAP};

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::image::RenderOptions;
use crate::key;
use crate::model::Quality;
use crate::perturb::LayerStack;
use crate::scene::LoadedScene;
use crate::settings::{Flags, Layers, Settings};
use crate::shade::Shading;
use crate::surface::Surface;

/// A scene ready to render, with the settings it was built from, notes for `--verbose`
/// and stage timings.
pub struct Prepared {
    /// The settings, planned: what the quality level picked is in them.
    pub settings: Settings,
    /// The surface (mesh for intersection; heightfield for shading normals).
    pub surface: Surface,
    /// The data layers, composed per sample.
    pub stack: LayerStack,
    /// Material, lights and colour.
    pub shading: Shading,
    /// The camera with the image size.
    pub camera: Camera,
    /// The DEM grid the camera's pixels are, for a GeoTIFF on it (`output.dem_grid`).
    pub dem_grid: Option<crate::dem_grid::DemGrid>,
    /// What the quality level picked, and the error it expects (none for `fixed`).
    pub plan: Option<quality::QualityPlan>,
    /// What the camera makes of the surface's spots, as the planner measured it (none
    /// for `fixed`): kept so that a plan made again after an edit need not measure again.
    pub view: Option<quality::ViewMeasure>,
    /// Human-readable facts about what was built.
    pub notes: Vec<String>,
    /// What a legend says about each layer.
    pub keys: Vec<layers::LayerKey>,
    /// What a user should hear even without `--verbose`: a quality level that cannot meet
    /// its budget here, and why.
    pub warnings: Vec<String>,
    /// (stage, time) pairs.
    pub timings: Vec<(&'static str, Duration)>,
    /// The relief contrast curve 8-bit images of the shading go through (none: radiance
    /// as computed, sRGB-encoded).
    pub tone: Option<crate::display::Tone>,
}

impl Prepared {
    /// What the renderers are asked for: the samples a pixel and what each pixel holds.
    pub fn options(&self) -> RenderOptions {
        RenderOptions {
            supersample: self.settings.output.supersample.value,
            aov: self.settings.output.aov,
            refine: self.settings.output.refine,
        }
    }
}

/// Resolves `scene` with `flags` ([`Settings::resolve`]) and builds it ([`build`]).
pub fn prepare(scene: &LoadedScene, flags: &Flags) -> Result<Prepared> {
    build(Settings::resolve(scene, flags)?)
}

/// Builds resolved settings into a [`Prepared`] scene: the surface and camera, the
/// quality plan (its picks written into the settings; a DEM read again only when the
/// samples picked need another level), the layers and the shading.
pub fn build(mut settings: Settings) -> Result<Prepared> {
    let mut timings = Vec::new();
    let mut notes = Vec::new();
    let mut warnings = Vec::new();
    let mut built = surface::build_surface(&settings, &mut timings, &mut notes)?;
    if let Layers::Defaults { modulation } = settings.layers {
        settings.layers = Layers::Given(default_layers(built.surface.spot_frame.whole_extent, modulation));
    }
    add_flag_layers(&mut settings, built.surface.spot_frame.whole_extent)?;
    let (plan, view) = match settings.quality {
        Quality::Fixed => (None, None),
        q => {
            let t = Instant::now();
            let view = view_measure(&settings, &built.surface, &built.camera);
            let p = quality::plan(q, settings.layer_list(), &view, fixed_picks(&settings, &built.camera));
            // a mesh of slivers' BVH is built here, to measure its rays' cost
            timings.push(("plan", t.elapsed()));
            let before = (settings.output.supersample.value, settings.output.refine);
            p.apply_to(&mut settings);
            if (settings.output.supersample.value, settings.output.refine) != before {
                if !settings.surface.level.given && built.dem_level_changes(&settings) {
                    (timings, notes) = (Vec::new(), Vec::new());
                    built = surface::build_surface(&settings, &mut timings, &mut notes)?;
                } else {
                    built.resample_mesh(&settings);
                }
            }
            notes.push(p.describe());
            warnings.extend(p.warning());
            (Some(p), Some(view))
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
    check_memory(&settings, &surface, &built.camera)?;
    check_work(&settings, &built.camera)?;
    if settings.purpose.is_image() {
        let pixel = readability::pixel_at_centre(&built.camera, surface.bounds());
        let unit = match surface.source {
            crate::surface::Source::HeightField(_) => "m",
            crate::surface::Source::Mesh(_) => "world units",
        };
        warnings.extend(readability::warnings(settings.layer_list(), &built.camera, pixel, unit));
    }
    let mut keys = Vec::new();
    let stack = build_layers(&settings, &surface, &mut notes, &mut warnings, &mut keys)?;
    let shading = build_shading(
        &settings,
        &surface,
        built.color_grid,
        &built.camera,
        &mut notes,
        &mut warnings,
    )?;
    timings.push(("layers", t.elapsed()));
    let t = Instant::now();
    let tone = relief_tone(&settings, &surface, &shading, &built.camera);
    if let Some(tone) = &tone {
        notes.push(tone.describe());
    }
    timings.push(("tone", t.elapsed()));
    Ok(Prepared {
        tone,
        settings,
        surface,
        stack,
        shading,
        camera: built.camera,
        dem_grid: built.dem_grid,
        plan,
        view,
        notes,
        keys,
        warnings,
        timings,
    })
}

/// Joins the layers `--layer` adds to the settings' (the scene's or the defaults'): each
/// one's sigma, where not given, the first of a fixed ladder of fractions of the
/// surface's shorter side that stays [`readability::MIN_SIGMA_RATIO`] from every other
/// layer's (so its spots read as their own size); a name or a sigma another layer has,
/// or more than [`crate::perturb::MAX_LAYERS`] layers, is refused naming the flag.
fn add_flag_layers(settings: &mut Settings, extent: glam::Vec2) -> Result<()> {
    if settings.added_layers.is_empty() {
        return Ok(());
    }
    let added = std::mem::take(&mut settings.added_layers);
    let Layers::Given(layers) = &mut settings.layers else {
        return Err(Error::Internal(
            "the default layers were not sized before --layer".into(),
        ));
    };
    let short = extent.min_element() as f64;
    const LADDER: [f64; 8] = [70.0, 185.0, 30.0, 110.0, 450.0, 45.0, 280.0, 18.0];
    for a in added {
        let mut layer = a.layer;
        let usage = |m: String| Error::Usage(format!("--layer {}: {m}", a.text));
        if a.auto_sigma {
            let distinct = |s: f64| {
                layers.iter().all(|l| {
                    let r = s.max(l.spots.sigma) / s.min(l.spots.sigma);
                    r >= readability::MIN_SIGMA_RATIO
                })
            };
            let sigma = LADDER.iter().map(|f| short / f).find(|&s| distinct(s)).ok_or_else(|| {
                usage(
                    "no spot size is left that reads apart from the other layers': give it a sigma (NAME=SOURCE:SIGMA)"
                        .into(),
                )
            })?;
            layer.set_sigma(sigma);
        }
        if let Some(other) = layers.iter().find(|l| l.name == layer.name) {
            return Err(usage(format!(
                "a layer is already named {:?}: give it another name",
                other.name
            )));
        }
        if let Some(other) = layers.iter().find(|l| l.spots.sigma == layer.spots.sigma) {
            return Err(usage(format!(
                "layer {:?} already uses sigma {}: each layer needs its own sigma so its spots can be told apart",
                other.name,
                crate::numbers::rounded(other.spots.sigma, 6)
            )));
        }
        layers.push(layer);
        if layers.len() > crate::perturb::MAX_LAYERS {
            return Err(usage(format!(
                "{} layers is more than {}, the most drape draws",
                layers.len(),
                crate::perturb::MAX_LAYERS
            )));
        }
    }
    Ok(())
}

/// The relief contrast curve of an image of the shading ([`crate::display::relief_tone`]):
/// none for `contrast = "none"`, the normal AOV, exports and analyses.
fn relief_tone(
    settings: &Settings,
    surface: &Surface,
    shading: &Shading,
    camera: &Camera,
) -> Option<crate::display::Tone> {
    use crate::display::Contrast;
    if settings.output.aov != crate::image::Aov::Shading || !settings.purpose.is_image() {
        return None;
    }
    match settings.output.contrast {
        Contrast::None => None,
        Contrast::Relief => crate::display::relief_tone(surface, shading, camera, None),
        Contrast::Gain(g) => crate::display::relief_tone(surface, shading, camera, Some(g)),
    }
}

/// A layer's new sigma and gain, by name (the viewer's controls).
#[derive(Clone, Debug, PartialEq)]
pub struct LayerEdit {
    /// The layer's name.
    pub name: String,
    /// Its new sigma, world units.
    pub sigma: f64,
    /// Its new gain.
    pub gain: f32,
}

/// Applies layer edits to a prepared scene's settings (checked as a scene's sigma and
/// gain are: positive and distinct sigmas, finite gains; errors name the layer), plans
/// it again with the planner `drape render` uses, and rebuilds the layer maps when a
/// sigma or a pick changed: the texels per sigma, truncation and samples are then what a
/// render of the same settings picks. The surface and camera stay. Returns true when the
/// maps were rebuilt (false: only gains changed, which the renderers take as they are).
pub fn edit_layers(p: &mut Prepared, edits: &[LayerEdit]) -> Result<bool> {
    let mut settings = p.settings.clone();
    if let Layers::Given(layers) = &mut settings.layers {
        for e in edits {
            let Some((i, l)) = layers.iter_mut().enumerate().find(|(_, l)| l.name == e.name) else {
                return Err(crate::error::Error::Usage(format!(
                    "there is no layer named {:?}",
                    e.name
                )));
            };
            l.set_sigma(e.sigma);
            l.gain = e.gain;
            l.spots
                .check()
                .map_err(|err| p.settings.error_at(&key!["layers", i, err.field.key()], err.message))?;
            if !e.gain.is_finite() {
                return Err(p
                    .settings
                    .error_at(&key!["layers", i, "gain"], format!("must be finite, got {}", e.gain)));
            }
        }
        for (i, l) in layers.iter().enumerate() {
            if let Some(j) = layers[..i].iter().position(|o| o.spots.sigma == l.spots.sigma) {
                return Err(crate::error::Error::Usage(format!(
                    "layers {:?} and {:?} would share sigma {}: each layer needs its own sigma so its spots can be told apart",
                    layers[j].name, l.name, l.spots.sigma
                )));
            }
        }
    }
    let plan = (settings.quality != Quality::Fixed).then(|| {
        let view = p
            .view
            .get_or_insert_with(|| view_measure(&settings, &p.surface, &p.camera));
        let plan = quality::plan(
            settings.quality,
            settings.layer_list(),
            view,
            fixed_picks(&settings, &p.camera),
        );
        plan.apply_to(&mut settings);
        plan
    });
    let maps_change = settings.maps != p.settings.maps
        || settings
            .layer_list()
            .iter()
            .zip(p.settings.layer_list())
            .any(|(a, b)| a.spots != b.spots);
    if maps_change {
        let mut keys = Vec::new();
        p.stack = build_layers(&settings, &p.surface, &mut Vec::new(), &mut Vec::new(), &mut keys)?;
        p.keys = keys;
    } else {
        for key in p.keys.iter_mut() {
            if let Some(l) = settings.layer_list().iter().find(|l| l.name == key.name) {
                key.gain = l.gain;
            }
        }
        p.stack
            .set_gains(settings.layer_list().iter().map(|l| (l.name.as_str(), l.gain)));
    }
    p.settings = settings;
    p.plan = plan;
    Ok(maps_change)
}

/// What the scene and flags fix, which the plan keeps, and the most samples a pixel
/// axis the work limit allows for `camera`'s pixels.
fn fixed_picks(settings: &Settings, camera: &Camera) -> quality::Fixed {
    let pixels = (camera.width as u64 * camera.height as u64).max(1);
    quality::Fixed {
        texels_per_sigma: settings
            .maps
            .texels_per_sigma
            .given
            .then_some(settings.maps.texels_per_sigma.value),
        supersample: settings
            .output
            .supersample
            .given
            .then_some(settings.output.supersample.value),
        dem_level: settings.surface.level.given,
        max_supersample: ((settings.limits.max_samples / pixels) as f64)
            .sqrt()
            .floor()
            .clamp(1.0, 16.0) as u32,
    }
}

/// What `camera` makes of the spots on `surface`: how it squeezes them, the mesh's edges
/// in view, and what map texels cost against samples.
fn view_measure(settings: &Settings, surface: &Surface, camera: &Camera) -> quality::ViewMeasure {
    let straight_down =
        settings.camera.straight_down() && matches!(camera.projection, crate::camera::Projection::Orthographic { .. });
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
    let plan_kernel = straight_down
        && settings.dem_renderer == crate::image::DemRenderer::Auto
        && surface.frames != crate::surface::tangent::FrameMethod::Mitsuba
        && matches!(surface.source, crate::surface::Source::HeightField(_));
    // a plan view's pixel is the same square of the ground everywhere (the spots lie in
    // the horizontal plane): the maps can be prefiltered to it, for an image of that view
    // alone (an export is the surface, which any view may show; a viewer's view moves)
    let footprint = match &surface.source {
        crate::surface::Source::HeightField(_)
            if straight_down && settings.purpose == crate::settings::Purpose::Image =>
        {
            quality::orthographic_pixel_side(camera)
        }
        _ => None,
    };
    // a mesh of slivers: what one of its rays costs, measured on its BVH (kept for the
    // render) with rays over the image
    let slivers = match &surface.source {
        crate::surface::Source::Mesh(_) => crate::cpu::Tracer::of_slivers(surface.mesh()),
        crate::surface::Source::HeightField(_) => None,
    };
    let (ray_tests, tracer) = match slivers {
        Some(tracer) => {
            let n = 48u32;
            let rays = (0..n * n).map(|k| {
                let p = glam::Vec2::new(
                    ((k % n) as f32 + 0.5) / n as f32 * camera.width as f32,
                    ((k / n) as f32 + 0.5) / n as f32 * camera.height as f32,
                );
                let r = camera.ray(p);
                (r.origin, r.dir)
            });
            (Some(tracer.tests_per_ray(rays)), Some(std::sync::Arc::new(tracer)))
        }
        None => (None, None),
    };
    quality::ViewMeasure {
        footprint,
        ray_tests,
        tracer,
        plan_kernel,
        pixels_per_metre,
        edges,
        pixels: (camera.width as u64 * camera.height as u64).max(1) as f64,
        spot_area: f64::from(surface.uv_extent.x) * f64::from(surface.uv_extent.y),
        texel_cost: if plan_kernel { 4.0 } else { 1.0 },
    }
}

/// Refuses a render whose DEM, layer maps and image would not fit the memory budget,
/// before the layer maps and the image are allocated.
fn check_memory(settings: &Settings, surface: &Surface, camera: &Camera) -> Result<()> {
    use crate::budget::{BYTES_PER_DEM_CELL, BYTES_PER_LAYER_TEXEL, BYTES_PER_MESH_TRIANGLE, BYTES_PER_PIXEL};
    let (cells, triangles) = match &surface.source {
        crate::surface::Source::HeightField(hf) => ((hf.width * hf.height) as u64, 0),
        crate::surface::Source::Mesh(_) => (0, surface.mesh().triangles.len() as u64),
    };
    let maps = &settings.maps;
    let texels: u64 = settings
        .layer_list()
        .iter()
        .map(|l| {
            let (w, h) = layer_grid_size(
                surface.uv_extent,
                l.spots.sigma,
                maps.texels_per_sigma.value,
                maps.max_texels,
            );
            (w as u64).saturating_mul(h as u64)
        })
        .fold(0, u64::saturating_add);
    let pixels = (camera.width as u64) * (camera.height as u64);
    let ss = u64::from(settings.output.supersample.value).pow(2);
    let parts = [
        ("DEM", cells.saturating_mul(BYTES_PER_DEM_CELL)),
        ("mesh", triangles.saturating_mul(BYTES_PER_MESH_TRIANGLE)),
        ("layer maps", texels.saturating_mul(BYTES_PER_LAYER_TEXEL)),
        // a GPU render holds its samples too
        ("image", pixels.saturating_mul(BYTES_PER_PIXEL).saturating_mul(1 + ss)),
    ];
    let limits = &settings.limits;
    crate::budget::check(&parts, limits.memory_bytes(), limits.max_memory.is_some()).map_err(|m| {
        crate::error::Error::input(
            settings.input_name(),
            format!("a {} x {} render {m}", camera.width, camera.height),
        )
    })
}

/// Refuses, before any work, a render whose samples (pixels x supersample²) pass the
/// work limit (`--max-samples`, default [`crate::settings::MAX_SAMPLES`]): the count that
/// drives its time.
fn check_work(settings: &Settings, camera: &Camera) -> Result<()> {
    let ss = settings.output.supersample.value;
    let samples = (camera.width as u64) * (camera.height as u64) * u64::from(ss).pow(2);
    let limit = settings.limits.max_samples;
    if samples <= limit {
        return Ok(());
    }
    Err(settings.error_at(
        &key!["output", "supersample"],
        format!(
            "a {} x {} image at {ss} x {ss} samples a pixel shades {} samples, past the limit of {} (the default is about a minute's work on two cores); lower the size or the supersampling, or pass --max-samples {samples} to allow it",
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
