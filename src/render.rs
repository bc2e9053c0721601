//! The one render entry: a prepared scene and a backend choice in, the image and what
//! made it out. Holds the backend rules (docs/design.md §7): `auto` renders on a
//! hardware GPU, and on the CPU ray caster when wgpu finds no adapter, when the only
//! adapter is a software rasteriser (slower than the ray caster), or when the GPU cannot
//! hold the scene; `gpu` insists; `cpu` is the reference. On the CPU a heightfield seen in
//! plan view is shaded by the image-space kernel ([`crate::terrain::plan`]) unless
//! [`DemRenderer::Triangles`] asks for the ray caster; everything else is ray cast through
//! a BVH of the surface's mesh.

use std::time::{Duration, Instant};

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
pub use crate::image::DemRenderer;
use crate::image::Image;
use crate::pipeline::Prepared;

crate::named_enum! {
    /// Which renderer to use (`--backend`, the Python `backend=`).
    pub enum Backend ("backend", default Auto) {
        /// A hardware GPU when there is one, else the CPU (see the module docs).
        Auto = "auto",
        /// The CPU ray caster (the reference).
        Cpu = "cpu",
        /// The GPU, or fail.
        Gpu = "gpu",
    }
}

/// The renderer that made an image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Used {
    /// The CPU ray caster (BVH of the mesh).
    Cpu,
    /// The CPU plan-view kernel of a heightfield.
    CpuPlan,
    /// The CPU heightfield tracer.
    CpuTracer,
    /// The GPU renderer.
    Gpu,
}

impl Used {
    /// `"cpu"`, `"cpu plan kernel"`, `"cpu heightfield tracer"` or `"gpu"`.
    pub fn name(self) -> &'static str {
        match self {
            Used::Cpu => "cpu",
            Used::CpuPlan => "cpu plan kernel",
            Used::CpuTracer => "cpu heightfield tracer",
            Used::Gpu => "gpu",
        }
    }
}

/// The outcome of [`select`]: the device to render on (none: the CPU) and why.
pub struct Selection {
    /// What was asked for.
    pub requested: Backend,
    /// The GPU to render on; `None` renders on the CPU.
    pub gpu: Option<GpuContext>,
    /// One line saying which backend was chosen and why (`backend: ...`).
    pub reason: String,
}

impl Selection {
    /// The CPU renderers, as asked for.
    pub fn cpu() -> Selection {
        Selection {
            requested: Backend::Cpu,
            gpu: None,
            reason: "backend: cpu (asked for)".to_string(),
        }
    }

    /// The GPU `ctx`, as asked for (no fallback).
    pub fn gpu(ctx: GpuContext) -> Selection {
        let reason = format!("backend: gpu, {}", ctx.describe());
        Selection {
            requested: Backend::Gpu,
            gpu: Some(ctx),
            reason,
        }
    }
}

/// Picks the renderer for `requested`. Fails only for [`Backend::Gpu`] without a usable
/// adapter ([`Error::Device`]).
pub fn select(requested: Backend) -> Result<Selection> {
    let (gpu, reason) = match requested {
        Backend::Cpu => return Ok(Selection::cpu()),
        Backend::Gpu => {
            let ctx = GpuContext::new().map_err(|why| Error::Device(format!("--backend gpu: {why}")))?;
            return Ok(Selection::gpu(ctx));
        }
        Backend::Auto => match GpuContext::new() {
            Ok(ctx) if ctx.info.device_type == wgpu::DeviceType::Cpu => (
                None,
                format!(
                    "backend: cpu (the adapter wgpu found, {}, is a software rasteriser; --backend gpu uses it)",
                    ctx.info.name
                ),
            ),
            Ok(ctx) => {
                let reason = format!("backend: gpu, {}", ctx.describe());
                (Some(ctx), reason)
            }
            Err(why) => (
                None,
                format!("backend: cpu ({why}; the CPU ray caster is the reference renderer)"),
            ),
        },
    };
    Ok(Selection { requested, gpu, reason })
}

/// Picks the renderer for `requested` and `p`: under [`Backend::Auto`] a plan view of a
/// heightfield goes to the CPU's plan kernel without probing for a GPU at all (no GPU
/// instance is made, so nothing from wgpu, EGL or the window system runs, and no time is
/// spent on it: the kernel renders the same pixels as the GPU within 1/255); anything
/// else as [`select`].
pub fn select_for(requested: Backend, p: &Prepared) -> Result<Selection> {
    if requested == Backend::Auto && plan_view(p).is_some() {
        return Ok(Selection {
            requested,
            gpu: None,
            reason:
                "backend: cpu (a plan view: the plan kernel renders it, no GPU probed; --backend gpu renders on a GPU)"
                    .to_string(),
        });
    }
    select(requested)
}

/// A rendered image and how it was made.
pub struct Rendered {
    /// The image.
    pub image: Image,
    /// The renderer that made it.
    pub used: Used,
    /// Lines to show the user: the fallback to the CPU and its cause, if there was one.
    pub notes: Vec<String>,
    /// (stage, time) pairs: `render` for a GPU image; `bvh` and `render` for a CPU one
    /// (a GPU attempt that fell back adds `gpu`); `render` alone for the plan kernel.
    pub timings: Vec<(&'static str, Duration)>,
    /// What per-pixel refinement measured, when the plan kernel refined (`-v`).
    pub refinement: Option<String>,
}

/// Renders `p` with the renderer `selection` chose. Under [`Backend::Auto`] a GPU that
/// cannot render the scene (device limits) falls back to the CPU, and the note says why;
/// under [`Backend::Gpu`] that is an error. `rows` shows the CPU renderer's progress.
pub fn render_with(p: &Prepared, selection: &Selection, rows: Option<&indicatif::ProgressBar>) -> Result<Rendered> {
    let mut notes = Vec::new();
    let mut timings = Vec::new();
    if let Some(ctx) = &selection.gpu {
        let t = Instant::now();
        match crate::gpu::render(ctx, &p.surface, &p.stack, &p.shading, &p.camera, p.options()) {
            Ok(image) => {
                timings.push(("render", t.elapsed()));
                return Ok(Rendered {
                    image,
                    used: Used::Gpu,
                    notes,
                    timings,
                    refinement: None,
                });
            }
            Err(e) if selection.requested == Backend::Auto => {
                timings.push(("gpu", t.elapsed()));
                notes.push(format!("backend: cpu (the GPU could not render this scene: {e})"));
            }
            Err(e) => return Err(e),
        }
    }
    if let Some(r) = render_heightfield(p, rows, &mut timings) {
        return Ok(Rendered {
            image: r.0,
            used: r.1,
            notes,
            timings,
            refinement: r.2,
        });
    }
    let t = Instant::now();
    // the planner's, where it measured a mesh of slivers on one
    let tracer = p
        .view
        .as_ref()
        .and_then(|v| v.tracer.clone())
        .unwrap_or_else(|| std::sync::Arc::new(crate::cpu::Tracer::new(p.surface.mesh())));
    timings.push(("bvh", t.elapsed()));
    let t = Instant::now();
    let image = crate::cpu::render(&cpu_scene(p, &tracer), p.options(), rows);
    timings.push(("render", t.elapsed()));
    Ok(Rendered {
        image,
        used: Used::Cpu,
        notes,
        timings,
        refinement: None,
    })
}

/// The heightfield renderer `p.settings.dem_renderer` allows for `p` on the CPU: the plan kernel
/// for plan views, the tracer (its pyramid built here, timed) otherwise; `None` for
/// meshes, Mitsuba frames and [`DemRenderer::Triangles`].
fn heightfield_renderer<'a>(
    p: &'a Prepared,
    timings: &mut Vec<(&'static str, Duration)>,
) -> Option<HeightfieldRenderer<'a>> {
    use crate::terrain::tracer;
    if !heightfield_renderer_applies(p) {
        return None;
    }
    if let Some(view) = plan_view(p) {
        return Some(HeightfieldRenderer::Plan(view));
    }
    let t = Instant::now();
    let tracer = tracer::HeightTracer::of(&p.surface)?;
    timings.push(("pyramid", t.elapsed()));
    Some(HeightfieldRenderer::Tracer(tracer))
}

/// The plan kernel's view of `p`, where the kernel renders it: the heightfield
/// renderers apply, `--dem-renderer` is `auto` and the camera looks straight down.
fn plan_view(p: &Prepared) -> Option<crate::terrain::plan::PlanView<'_>> {
    if !heightfield_renderer_applies(p) || p.settings.dem_renderer != DemRenderer::Auto {
        return None;
    }
    crate::terrain::plan::PlanView::of(&p.surface, &p.camera)
}

/// True when [`heightfield_renderer`] gives a renderer for `p`: a heightfield of at
/// least 2 x 2 cells with analytic frames, and `p.settings.dem_renderer` not `triangles`.
fn heightfield_renderer_applies(p: &Prepared) -> bool {
    use crate::surface::{tangent::FrameMethod, Source};
    p.settings.dem_renderer != DemRenderer::Triangles
        && p.surface.frames != FrameMethod::Mitsuba
        && matches!(&p.surface.source, Source::HeightField(hf) if hf.width >= 2 && hf.height >= 2)
}

/// True when [`render_rgba8_bands`] renders `p` with `selection` (the CPU's heightfield
/// renderers apply), so a caller can open its output before the first band.
pub fn renders_rgba8_bands(p: &Prepared, selection: &Selection) -> bool {
    selection.gpu.is_none() && heightfield_renderer_applies(p)
}

/// One of the CPU's heightfield renderers, ready to shade.
enum HeightfieldRenderer<'a> {
    Plan(crate::terrain::plan::PlanView<'a>),
    Tracer(crate::terrain::tracer::HeightTracer<'a>),
}

impl HeightfieldRenderer<'_> {
    fn used(&self) -> Used {
        match self {
            HeightfieldRenderer::Plan(_) => Used::CpuPlan,
            HeightfieldRenderer::Tracer(_) => Used::CpuTracer,
        }
    }

    /// What per-pixel refinement measured, when the plan kernel refined (`-v`).
    fn refinement(&self, p: &Prepared) -> Option<String> {
        match self {
            HeightfieldRenderer::Plan(v) if p.options().refine.is_some() => v.report.lock().ok().map(|r| r.describe()),
            _ => None,
        }
    }

    fn shader(&self) -> &dyn crate::terrain::TerrainShader {
        match self {
            HeightfieldRenderer::Plan(v) => v,
            HeightfieldRenderer::Tracer(t) => t,
        }
    }
}

/// A DEM on the CPU through the heightfield itself (see [`heightfield_renderer`]), with
/// what refinement measured.
fn render_heightfield(
    p: &Prepared,
    rows: Option<&indicatif::ProgressBar>,
    timings: &mut Vec<(&'static str, Duration)>,
) -> Option<(Image, Used, Option<String>)> {
    let r = heightfield_renderer(p, timings)?;
    let t = Instant::now();
    let image = crate::terrain::render(&r.shader(), &p.camera, &p.stack, &p.shading, p.options(), rows);
    timings.push(("render", t.elapsed()));
    Some((image, r.used(), r.refinement(p)))
}

/// How a banded 8-bit render went ([`render_rgba8_bands`]).
pub struct Rendered8 {
    /// The renderer that made it.
    pub used: Used,
    /// (stage, time) pairs: `pyramid` (the tracer), `render` (shading and conversion),
    /// `write` (what the band sink took).
    pub timings: Vec<(&'static str, Duration)>,
    /// What per-pixel refinement measured, when the plan kernel refined (`-v`).
    pub refinement: Option<String>,
}

/// `p` straight to 8-bit RGBA on the CPU's heightfield renderers, band by band of
/// `band_rows` rows, each band handed to `sink` while the next is shaded (two band
/// buffers, both on the same pool: the "render" and "write" timings overlap, so they add
/// up to more than the wall time), so neither the float image (16 bytes a pixel) nor the
/// 8-bit one exists whole: what `drape render -o OUT.png|OUT.tif` uses for DEMs. `None`
/// when those renderers do not apply (`selection` chose the GPU, a mesh, Mitsuba frames,
/// `--dem-renderer triangles`): render with [`render_with`] then.
pub fn render_rgba8_bands(
    p: &Prepared,
    selection: &Selection,
    rows: Option<&indicatif::ProgressBar>,
    band_rows: u32,
    mut sink: impl FnMut(&[u8]) -> Result<()> + Send,
) -> Option<Result<Rendered8>> {
    if !renders_rgba8_bands(p, selection) {
        return None;
    }
    let mut timings = Vec::new();
    let r = heightfield_renderer(p, &mut timings)?;
    let (w, h) = (p.camera.width, p.camera.height);
    let band = band_rows.clamp(1, h.max(1));
    let band_bytes = w as usize * band as usize * 4;
    // two band buffers: band k is handed to `sink` (compressed and written) while band
    // k + 1 is shaded, both on the same pool, so neither waits on the other's last task
    let (mut ready, mut next) = (vec![0u8; band_bytes], vec![0u8; band_bytes]);
    let (mut shading, mut writing) = (Duration::ZERO, Duration::ZERO);
    let progress = rows;
    let shade = |rows: std::ops::Range<u32>, out: &mut [u8]| {
        let t = Instant::now();
        let out = &mut out[..rows.len() * w as usize * 4];
        crate::terrain::render_rgba8(
            &r.shader(),
            &p.camera,
            &p.stack,
            &p.shading,
            p.options(),
            p.tone.as_ref(),
            rows,
            progress,
            out,
        );
        t.elapsed()
    };
    let band_at = |y: u32| y..(y + band).min(h);
    if h > 0 {
        shading += shade(band_at(0), &mut ready);
    }
    let mut y = 0;
    while y < h {
        let here = band_at(y);
        let after = band_at(here.end);
        let bytes = here.len() * w as usize * 4;
        let (shaded, written) = rayon::join(
            || (!after.is_empty()).then(|| shade(after.clone(), &mut next)),
            || {
                let t = Instant::now();
                sink(&ready[..bytes]).map(|_| t.elapsed())
            },
        );
        match written {
            Ok(t) => writing += t,
            Err(e) => return Some(Err(e)),
        }
        shading += shaded.unwrap_or_default();
        std::mem::swap(&mut ready, &mut next);
        y = here.end;
    }
    timings.push(("render", shading));
    timings.push(("write", writing));
    Some(Ok(Rendered8 {
        used: r.used(),
        refinement: r.refinement(p),
        timings,
    }))
}

/// [`select`] then [`render_with`]: the image of `p` on the backend `requested` picks,
/// with the selection's reason first among the notes.
pub fn render(p: &Prepared, requested: Backend) -> Result<Rendered> {
    let selection = select(requested)?;
    let mut r = render_with(p, &selection, None)?;
    r.notes.insert(0, selection.reason);
    Ok(r)
}

/// The ray caster's view of `p` with its BVH `tracer`.
pub fn cpu_scene<'a>(p: &'a Prepared, tracer: &'a crate::cpu::Tracer) -> crate::cpu::RenderScene<'a> {
    crate::cpu::RenderScene {
        surface: &p.surface,
        tracer,
        stack: &p.stack,
        shading: &p.shading,
        camera: &p.camera,
    }
}
