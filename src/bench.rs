//! `drape bench`: the GPU and CPU renderers timed on one prepared scene in the same run
//! (medians, and their ratio), as the performance figures in the README quote them.

use std::time::Instant;

use crate::error::Result;
use crate::gpu::{time_frames, GpuContext, GpuScene};
use crate::pipeline::Prepared;

/// The median of `v` (the upper one for an even count); 0 for none.
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// GPU figures of one bench run, seconds.
#[derive(Clone, Debug)]
pub struct GpuTimes {
    /// The adapter.
    pub adapter: String,
    /// Uploading the scene.
    pub upload: f64,
    /// Median frame (draw, submit, wait) over `frames` frames after the first.
    pub frame: f64,
    /// Frames timed.
    pub frames: usize,
    /// One frame with readback.
    pub with_readback: f64,
}

/// CPU figures of one bench run, seconds.
#[derive(Clone, Debug)]
pub struct CpuTimes {
    /// Building the BVH.
    pub bvh: f64,
    /// Median frame.
    pub frame: f64,
    /// Frames timed.
    pub frames: usize,
}

/// The outcome of [`run`].
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// The GPU's figures, or why there are none.
    pub gpu: std::result::Result<GpuTimes, String>,
    /// The CPU's figures.
    pub cpu: CpuTimes,
}

impl BenchReport {
    /// The report as the lines `drape bench` prints.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        match &self.gpu {
            Ok(g) => out.push(format!(
                "gpu {}: upload {:.3} s; frame median {:.2} ms ({:.1} fps) over {} frames; one frame with readback {:.1} ms",
                g.adapter,
                g.upload,
                1e3 * g.frame,
                1.0 / g.frame,
                g.frames,
                1e3 * g.with_readback
            )),
            Err(why) => out.push(format!("gpu: none ({why})")),
        }
        let c = &self.cpu;
        out.push(format!(
            "cpu: BVH {:.3} s; frame median {:.1} ms ({:.2} fps) over {} frames",
            c.bvh,
            1e3 * c.frame,
            1.0 / c.frame,
            c.frames
        ));
        if let Ok(g) = &self.gpu {
            out.push(format!(
                "ratio: the CPU frame takes {:.1}x the GPU frame",
                c.frame / g.frame
            ));
        }
        out
    }
}

/// Times `gpu_frames` GPU frames (at least 3; the first is dropped) and `cpu_frames` CPU
/// frames (at least 1) of `p`; a GPU that is missing or fails is reported in the GPU row.
pub fn run(p: &Prepared, gpu_frames: usize, cpu_frames: usize) -> Result<BenchReport> {
    // a GPU that fails (a wgpu error, a lost device) is a row saying so, not the end
    let gpu =
        GpuContext::new().and_then(|ctx| ctx.checked(|| time_gpu(&ctx, p, gpu_frames)).map_err(|e| e.to_string()));
    Ok(BenchReport {
        gpu,
        cpu: time_cpu(p, cpu_frames),
    })
}

/// GPU frame medians of `p` on `ctx` (see [`run`]).
pub fn time_gpu(ctx: &GpuContext, p: &Prepared, frames: usize) -> Result<GpuTimes> {
    let t = Instant::now();
    let mut gs = GpuScene::new(ctx, &p.surface, &p.stack, &p.shading)?;
    let upload = t.elapsed().as_secs_f64();
    let times: Vec<f64> = time_frames(ctx, &mut gs, &p.shading, &p.camera, frames.max(3))
        .iter()
        .skip(1)
        .map(|d| d.as_secs_f64())
        .collect();
    let n = times.len();
    let t = Instant::now();
    crate::gpu::render_scene(ctx, &mut gs, &p.shading, &p.camera, p.options())?;
    Ok(GpuTimes {
        adapter: ctx.describe(),
        upload,
        frame: median(times),
        frames: n,
        with_readback: t.elapsed().as_secs_f64(),
    })
}

/// CPU frame medians of `p` (see [`run`]).
pub fn time_cpu(p: &Prepared, frames: usize) -> CpuTimes {
    let t = Instant::now();
    let tracer = crate::cpu::Tracer::new(p.surface.mesh());
    let bvh = t.elapsed().as_secs_f64();
    let scene = crate::render::cpu_scene(p, &tracer);
    let times: Vec<f64> = (0..frames.max(1))
        .map(|_| {
            let t = Instant::now();
            crate::cpu::render(&scene, p.options(), None);
            t.elapsed().as_secs_f64()
        })
        .collect();
    CpuTimes {
        bvh,
        frames: times.len(),
        frame: median(times),
    }
}
