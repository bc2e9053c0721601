//! Family 6: scaling, log axes, the fitted exponent printed (goal: at most 1.1). Time
//! and peak memory against the DEM's cell count (a synthetic 16-bit PNG DEM, 10 m cells,
//! plan view at one pixel a cell, with and without the two default layers), time
//! against the image's pixels (one DEM), against the triangle count (a generated
//! sphere) and against the number of layers. Times are medians in process (prepare and
//! render, nothing written); peak memory is the whole `drape render` process's (a child
//! run, its own `VmHWM` as `--timings` prints it), with its end-to-end time.

use std::path::Path;
use std::time::Instant;

use super::{median_time, Family, Point};
use crate::pipeline::prepare;
use crate::render::{render, Backend};
use crate::scene::{LoadedScene, SceneOrigin};
use crate::settings::Flags;
use crate::{Error, Result};

/// Writes an `n`² synthetic terrain (ridges and valleys over a slope) as a 16-bit PNG.
fn write_dem(path: &Path, n: u32) -> Result<()> {
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(n, n, |i, j| {
        let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
        let z = 0.5
            + 0.2 * (9.0 * x + 2.0 * (5.0 * y).sin()).sin() * (7.0 * y).cos()
            + 0.1 * (31.0 * x * y).sin()
            + 0.15 * (x - y);
        image::Luma([(z.clamp(0.0, 1.0) * 60000.0) as u16])
    });
    img.save(path)
        .map_err(|e| Error::msg(format!("{}: {e}", path.display())))
}

/// Least-squares slope of log y against log x.
fn exponent(points: &[(f64, f64)]) -> f64 {
    let l: Vec<(f64, f64)> = points.iter().map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = l.len() as f64;
    let (mx, my) = (
        l.iter().map(|p| p.0).sum::<f64>() / n,
        l.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = l.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = l.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// The fitted exponent of a series' points past `min_x` (small problems are fixed cost).
fn fit_note(points: &[Point], method: &str, min_x: f64, what: &str) -> String {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.method == method && p.x >= min_x)
        .map(|p| (p.x, p.y))
        .collect();
    format!(
        "{method}: grows as {what}^{:.3} (least squares over {} points from {min_x:.0})",
        exponent(&xy),
        xy.len()
    )
}

/// A scene over `dem` (or a generated sphere when `None`) with `layers` layers.
fn scene(dem: Option<&Path>, layers: usize, segments: usize) -> Result<LoadedScene> {
    let sources = ["slope", "northness", "eastness", "elevation", "aspect", "slope"];
    let mut text = match dem {
        Some(d) => format!(
            "[surface]\ndem = {:?}\ncell_size = 10.0\nelevation_scale = 0.01\n",
            d.display().to_string()
        ),
        None => format!(
            "[surface]\nshape = \"sphere\"\nsegments = [{}, {}]\n",
            segments,
            segments / 2
        ),
    };
    for (k, s) in sources.iter().take(layers).enumerate() {
        let source = if dem.is_some() { s } else { &"gradient" };
        let sigma = if dem.is_some() { 400.0 } else { 0.05 } / (1.0 + k as f64 * 0.7);
        text.push_str(&format!("[[layers]]\nsource = \"{source}\"\nsigma = {sigma}\n"));
    }
    let path = dem.map_or_else(|| std::path::PathBuf::from("sphere.toml"), |d| d.with_extension("toml"));
    LoadedScene::parse(text, path, SceneOrigin::CommandLine)
}

/// Median in-process time to prepare and render `scene` at `size` on the CPU.
fn time_render(scene: &LoadedScene, size: (u32, u32), runs: usize) -> Result<f64> {
    // one fixed configuration at every size (a quality level would pick per size)
    let flags = Flags {
        size: Some(size),
        quality: Some(crate::pipeline::quality::Quality::Fixed),
        ..Flags::default()
    };
    let (t, r) = median_time(runs, true, || -> Result<()> {
        render(&prepare(scene, &flags)?, Backend::Cpu)?;
        Ok(())
    });
    r.map(|_| t)
}

/// `drape render ... --timings` in a child process: (wall seconds, peak resident memory
/// in GB, as the child reports it: a child's own rusage would count the parent's pages
/// it was forked with).
fn child_render(args: &[&str]) -> Result<(f64, f64)> {
    let exe = std::env::current_exe().map_err(|e| Error::msg(format!("drape's own path: {e}")))?;
    let t = Instant::now();
    let o = std::process::Command::new(exe)
        .arg("render")
        .args(args)
        .arg("--timings")
        .output()
        .map_err(|e| Error::msg(format!("drape render: {e}")))?;
    let wall = t.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() {
        return Err(Error::msg(format!("drape render {args:?} failed: {err}")));
    }
    let mb = err
        .lines()
        .find_map(|l| l.strip_prefix("peak  memory:"))
        .and_then(|v| v.trim().trim_end_matches("MB").trim().parse::<f64>().ok())
        .ok_or_else(|| Error::msg("drape render --timings printed no peak memory (not Linux?)"))?;
    Ok((wall, mb / 1e3))
}

fn family(name: &'static str, title: String, y: &str, x: &str, points: Vec<Point>, notes: Vec<String>) -> Family {
    Family {
        name,
        title,
        error_label: y.into(),
        time_label: x.into(),
        reference: "none: a scaling measurement".into(),
        points,
        notes,
        pareto: false,
    }
}

fn point(method: String, setting: String, x: f64, y: f64) -> Point {
    Point {
        method,
        setting,
        y,
        x,
        peer: false,
    }
}

/// Runs the family (`quick`: DEMs up to 2048², else 8192²).
pub fn run(quick: bool) -> Result<Vec<Family>> {
    let sides: &[u32] = if quick {
        &[256, 512, 1024, 2048]
    } else {
        &[256, 512, 1024, 2048, 4096, 8192]
    };
    let runs = if quick { 3 } else { 5 };
    let dir = tempfile::tempdir().map_err(|e| Error::msg(format!("a temporary folder: {e}")))?;
    let dem_of = |n: u32| dir.path().join(format!("dem_{n}.png"));
    for &n in sides {
        write_dem(&dem_of(n), n)?;
    }
    // the DEM's size
    let (mut time, mut memory) = (Vec::new(), Vec::new());
    for layers in [0usize, 2] {
        for &n in sides {
            let cells = n as f64 * n as f64;
            let t = time_render(&scene(Some(&dem_of(n)), layers, 0)?, (n, n), runs)?;
            time.push(point(
                format!("{layers} layers, in process"),
                format!("{n}^2"),
                cells,
                t,
            ));
            let dem = dem_of(n);
            let size = format!("{n}x{n}");
            let out = dir.path().join("out.png");
            let mut args = vec![
                "--dem",
                dem.to_str().unwrap_or_default(),
                "--cell-size",
                "10",
                "--elevation-scale",
                "0.01",
                "--size",
                &size,
                "--backend",
                "cpu",
                "-o",
                out.to_str().unwrap_or_default(),
            ];
            if layers == 0 {
                args.push("--no-layers");
            }
            let (wall, gb) = child_render(&args)?;
            time.push(point(
                format!("{layers} layers, drape render (PNG written)"),
                format!("{n}^2"),
                cells,
                wall,
            ));
            memory.push(point(
                format!("{layers} layers, drape render"),
                format!("{n}^2"),
                cells,
                gb,
            ));
        }
    }
    let min = 512.0 * 512.0;
    let mut notes: Vec<String> = time
        .iter()
        .map(|p| p.method.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .iter()
        .map(|m| fit_note(&time, m, min, "cells"))
        .collect();
    notes.push("drape render's default layers (slope, northness) are the two layers; PNG at the DEM's size".into());
    let mem_notes: Vec<String> = ["0 layers, drape render", "2 layers, drape render"]
        .iter()
        .map(|m| fit_note(&memory, m, min, "cells"))
        .collect();
    let mut out = vec![
        family(
            "scaling_dem",
            "Time against DEM size (plan view, one pixel a cell)".into(),
            "median time, s",
            "DEM cells (= image pixels)",
            time,
            notes,
        ),
        family(
            "scaling_memory",
            "Peak memory against DEM size (drape render, one pixel a cell)".into(),
            "peak resident memory, GB",
            "DEM cells (= image pixels)",
            memory,
            mem_notes,
        ),
    ];
    // the image's size over one DEM
    let n = sides[sides.len() / 2];
    let mut px = Vec::new();
    let images: &[u32] = if quick {
        &[256, 512, 1024, 2048]
    } else {
        &[256, 512, 1024, 2048, 4096]
    };
    for &s in images {
        let t = time_render(&scene(Some(&dem_of(n)), 2, 0)?, (s, s), runs)?;
        px.push(point("2 layers".into(), format!("{s}^2 px"), s as f64 * s as f64, t));
    }
    let note = fit_note(&px, "2 layers", 512.0 * 512.0, "pixels");
    out.push(family(
        "scaling_pixels",
        format!("Time against image size (one {n}^2 DEM, plan view)"),
        "median time, s",
        "image pixels",
        px,
        vec![
            note,
            "the DEM level follows the image (coarser for small images)".into(),
        ],
    ));
    // the triangle count: a generated sphere, one layer, 512 px
    let mut tris = Vec::new();
    let segs: &[usize] = if quick {
        &[64, 128, 256, 512, 1024]
    } else {
        &[64, 128, 256, 512, 1024, 2048, 4096]
    };
    for &s in segs {
        let sc = scene(None, 1, s)?;
        let t = time_render(&sc, (512, 512), runs)?;
        tris.push(point(
            "sphere, 1 layer, 512 px".into(),
            format!("{s} x {} quads", s / 2),
            (s * s) as f64,
            t,
        ));
    }
    let note = fit_note(&tris, "sphere, 1 layer, 512 px", 256.0 * 128.0 * 2.0, "triangles");
    out.push(family(
        "scaling_triangles",
        "Time against triangle count (a generated sphere: mesh, frames, BVH, render)".into(),
        "median time, s",
        "triangles",
        tris,
        vec![note],
    ));
    // the layer count over one DEM
    let mut lay = Vec::new();
    let t0 = time_render(&scene(Some(&dem_of(n)), 0, 0)?, (n, n), runs)?;
    for layers in 1..=6usize {
        let t = time_render(&scene(Some(&dem_of(n)), layers, 0)?, (n, n), runs)?;
        lay.push(point(
            format!("{n}^2 DEM, plan view"),
            format!("{layers} layers"),
            layers as f64,
            t,
        ));
    }
    let note = fit_note(&lay, &format!("{n}^2 DEM, plan view"), 1.0, "layers");
    out.push(family(
        "scaling_layers",
        format!("Time against the number of layers ({n}^2 DEM, plan view)"),
        "median time, s",
        "layers",
        lay,
        vec![note, format!("no layers: {t0:.4} s")],
    ));
    Ok(out)
}
