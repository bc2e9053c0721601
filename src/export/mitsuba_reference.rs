//! drape's own renders of a Mitsuba export, for the cross-check (`drape export mitsuba
//! --reference`, docs/design.md §10): exactly what was exported on the CPU and the GPU,
//! the per-pixel masks the check needs, drape's per-sample composition, and on meshes
//! drape's default frames.

use std::path::{Path, PathBuf};

use super::mitsuba::MitsubaContent;
use crate::bench::median;
use crate::error::Result;
use crate::image::{Aov, Image};
use crate::model::LegendPlace;
use crate::perturb::LayerStack;
use crate::pipeline::{build, Prepared};
use crate::render::{render_with, Selection};
use crate::settings::Settings;
use crate::shade::world_shading_normal;
use crate::surface::tangent::{FrameMethod, TangentReport};
use crate::surface::Surface;

/// drape's scene of exactly what was exported: the PLY's mesh as a mesh surface with
/// Mitsuba's frames, shaded from the baked map ([`LayerStack::baked`]); camera, lights and
/// material unchanged. With data-driven Od the colour is still drape's per-sample lookup.
pub fn reference(p: &Prepared, c: &MitsubaContent) -> Prepared {
    let mesh = c.mesh.mesh.clone();
    let report = TangentReport {
        vertices_in: mesh.positions.len(),
        vertices_out: mesh.positions.len(),
        fallbacks: 0,
        face_tangents: 0,
    };
    let surface = Surface::from_mesh(mesh, FrameMethod::Mitsuba, report);
    let mut settings = p.settings.clone();
    settings.output.legend = LegendPlace::None;
    Prepared {
        settings,
        surface,
        stack: LayerStack::baked(c.normal_map.clone()),
        shading: p.shading.clone(),
        camera: p.camera,
        dem_grid: p.dem_grid,
        plan: p.plan.clone(),
        view: p.view.clone(),
        notes: Vec::new(),
        warnings: Vec::new(),
        keys: Vec::new(),
        timings: Vec::new(),
        tone: p.tone.clone(),
    }
}

/// Per-pixel facts the cross-check needs about drape's view of `p` (pixel centres, CPU
/// ray caster): R = 1 where the surface is seen from behind (drape mirrors the shading
/// normal there; Mitsuba's `sh_normal` AOV reports the front-side one), G = 1 where the
/// hit lies within 1e-3 (barycentric) of its triangle's edge (per-triangle frames jump
/// there, so which side a ray or a rasteriser picks is arbitrary), B = 1 where a
/// light is above the bump-mapped normal's horizon but below the interpolated normal's
/// (Phong lights it; Mitsuba's `normalmap` requires both, so it is dark there), A = coverage.
pub fn pixel_masks(p: &Prepared) -> Image {
    let tracer = crate::cpu::Tracer::new(p.surface.mesh());
    let cam = &p.camera;
    let lights = p.shading.lighting_world(cam).lights;
    let (w, h) = (cam.width, cam.height);
    let pixels = (0..w * h)
        .map(|k| {
            let r = cam.ray(glam::Vec2::new((k % w) as f32 + 0.5, (k / w) as f32 + 0.5));
            match tracer.intersect(r.origin, r.dir) {
                Some(hit) => {
                    let (frame, uv) = p.surface.frame_at(hit.triangle, hit.bary);
                    let v = cam.to_eye(r.origin + r.dir * hit.t);
                    let back = f32::from(u8::from(frame.n.dot(v) < 0.0));
                    let edge = f32::from(u8::from(hit.bary.min_element() < 1e-3));
                    let n = world_shading_normal(&frame, p.stack.tangent_normal(uv));
                    let horizon = lights.iter().any(|l| n.dot(l.dir) > 0.0 && frame.n.dot(l.dir) <= 0.0);
                    glam::Vec4::new(back, edge, f32::from(u8::from(horizon)), 1.0)
                }
                None => glam::Vec4::ZERO,
            }
        })
        .collect();
    Image {
        width: w,
        height: h,
        pixels,
    }
}

/// What [`write_references`] wrote and measured.
pub struct ReferenceReport {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// drape's CPU (and GPU) timing of the exported scene.
    pub timing: String,
    /// Lines to show the user (no GPU, and why).
    pub notes: Vec<String>,
}

/// Writes drape's references into `dir`: the exported scene (`baked_cpu_*`,
/// `baked_gpu_*`, `masks.exr`), the per-sample composition of `prepared` (`per_sample_*`),
/// and with `default_frames` the settings built with drape's default frames
/// (`default_frames_*`). Radiance and normals as linear EXR.
pub fn write_references(
    prepared: &mut Prepared,
    content: &MitsubaContent,
    default_frames: Option<&Settings>,
    dir: &Path,
) -> Result<ReferenceReport> {
    let mut files = Vec::new();
    let mut notes = Vec::new();
    let mut exported = reference(prepared, content);
    let cpu = Selection::cpu();
    both_aovs(&mut exported, &cpu, dir, "baked_cpu", &mut files)?;
    put(&pixel_masks(&exported), Aov::Normal, dir, "masks.exr", &mut files)?;
    // BVH and frame, as a render of the exported scene pays them
    let times: Vec<f64> = (0..3)
        .map(|_| {
            let c = crate::bench::time_cpu(&exported, 1);
            c.bvh + c.frame
        })
        .collect();
    let mut timing = format!("drape cpu {:.4} s (median of 3)", median(times));
    match crate::gpu::GpuContext::new() {
        Ok(ctx) => {
            let gpu = Selection::gpu(ctx);
            both_aovs(&mut exported, &gpu, dir, "baked_gpu", &mut files)?;
            let ctx = gpu.gpu.as_ref().expect("a GPU selection");
            let g = crate::bench::time_gpu(ctx, &exported, 6)?;
            timing += &format!(", drape gpu {:.4} s per frame (median of 5; {})", g.frame, g.adapter);
        }
        Err(why) => notes.push(format!("no GPU reference ({why})")),
    }
    both_aovs(prepared, &cpu, dir, "per_sample", &mut files)?;
    if let Some(settings) = default_frames {
        let mut default = build(settings.clone())?;
        both_aovs(&mut default, &cpu, dir, "default_frames", &mut files)?;
    }
    Ok(ReferenceReport { files, timing, notes })
}

/// Renders `p` as radiance and as normals with `selection`'s renderer into `dir/{stem}_radiance.exr` and
/// `dir/{stem}_normal.exr`.
fn both_aovs(p: &mut Prepared, selection: &Selection, dir: &Path, stem: &str, files: &mut Vec<PathBuf>) -> Result<()> {
    for (aov, name) in [(Aov::Shading, "radiance"), (Aov::Normal, "normal")] {
        p.settings.output.aov = aov;
        let image = render_with(p, selection, None)?.image;
        put(&image, aov, dir, &format!("{stem}_{name}.exr"), files)?;
    }
    p.settings.output.aov = Aov::Shading;
    Ok(())
}

fn put(image: &Image, aov: Aov, dir: &Path, name: &str, files: &mut Vec<PathBuf>) -> Result<()> {
    let path = dir.join(name);
    crate::output::write_image(image, aov, &path)?;
    files.push(path);
    Ok(())
}
