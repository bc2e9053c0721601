//! Family 2: rendering. The embedded default terrain in plan view, normals AOV, against a
//! heavily supersampled render at full resolution with per-sample composition: the
//! supersampling count, baked maps (what the exports carry) at several oversamplings, the
//! DEM's pyramid level, the three CPU renderers (plan kernel, heightfield tracer,
//! triangles), the GPU, and Mitsuba 3 rendering the exported scene as the peer.

use std::path::Path;

use glam::{Vec3, Vec4};

use super::{median_time, quantile, Family, Point};
use crate::angle::angle_deg;
use crate::camera::Camera;
use crate::export::mitsuba::{content, MitsubaOptions};
use crate::export::mitsuba_reference::reference;
use crate::image::{Aov, DemRenderer, Image};
use crate::pipeline::{prepare, Prepared};
use crate::raster::level::DemLevel;
use crate::render::{render, Backend};
use crate::scene::LoadedScene;
use crate::settings::Flags;
use crate::Result;

/// The default scene prepared at `side` px, `ss`² samples, DEM level `level`, seen
/// through `camera` when given (the reference's: a coarser level's bounds would frame
/// the image a fraction of a pixel differently).
fn prepared(side: u32, ss: u32, level: u32, camera: Option<&Camera>) -> Result<Prepared> {
    let mut p = prepare(&LoadedScene::embedded_default(), &flags_for(side, ss, level))?;
    if let Some(c) = camera {
        p.camera = *c;
    }
    Ok(p)
}

/// The flags of [`prepared`]: normals at `side` px, `ss`² samples, DEM level `level`,
/// each setting as given (`fixed`: nothing picked for a budget).
fn flags_for(side: u32, ss: u32, level: u32) -> Flags {
    Flags {
        size: Some((side, 0)),
        aov: Some(Aov::Normal),
        supersample: Some(ss),
        dem_level: Some(DemLevel::Level(level)),
        quality: Some(crate::pipeline::quality::Quality::Fixed),
        ..Flags::default()
    }
}

/// The side of one sample on the ground at `side` px and `ss`² samples, world units:
/// the footprint `--quality` prefilters a plan view's maps to.
fn sample_footprint(side: u32, ss: u32) -> Result<f64> {
    let p = prepared(side, ss, 0, None)?;
    Ok(crate::pipeline::quality::orthographic_pixel_side(&p.camera).map_or(0.0, |side| side / ss as f64))
}

/// [`prepared`] with the layers' maps prefiltered to `footprint` (world units), as
/// `--quality` plans a plan view: resolved and built once, as a user's run is.
fn prepared_prefiltered(side: u32, ss: u32, footprint: f64, camera: Option<&Camera>) -> Result<Prepared> {
    let mut settings = crate::settings::Settings::resolve(&LoadedScene::embedded_default(), &flags_for(side, ss, 0))?;
    settings.maps.footprint = footprint;
    let mut p = crate::pipeline::build(settings)?;
    if let Some(c) = camera {
        p.camera = *c;
    }
    Ok(p)
}

/// p99.9 angle between the normals of the pixels both images cover, degrees.
fn normal_error(reference: &[Vec4], got: &[Vec4]) -> f64 {
    let mut e: Vec<f64> = reference
        .iter()
        .zip(got)
        .filter(|(a, b)| a.w == 1.0 && b.w == 1.0)
        .map(|(a, b)| angle_deg(a.truncate(), b.truncate()))
        .collect();
    quantile(&mut e, 0.999)
}

/// Runs the family (`quick`: a smaller image, an 8x8 reference instead of 16x16).
pub fn run(quick: bool) -> Result<Family> {
    let side = if quick { 256 } else { 512 };
    let ref_ss = if quick { 8 } else { 16 };
    let runs = if quick { 3 } else { 5 };
    let reference_scene = prepared(side, ref_ss, 0, None)?;
    let camera = reference_scene.camera;
    let truth = render(&reference_scene, Backend::Cpu)?.image.pixels;
    drop(reference_scene);
    let cam = Some(&camera);
    let mut pts = Vec::new();
    let mut notes = Vec::new();
    let mut point = |method: &str, setting: String, time_s: f64, image: &Image, peer: bool| {
        pts.push(Point {
            method: method.into(),
            setting,
            y: normal_error(&truth, &image.pixels),
            x: time_s,
            peer,
        })
    };
    // what a user's render costs: prepare (layers, level) and render, end to end
    for ss in 1..=4u32 {
        let (t, img) = median_time(runs, true, || -> Result<Image> {
            Ok(render(&prepared(side, ss, 0, cam)?, Backend::Cpu)?.image)
        });
        point(
            "plan kernel, supersampling",
            format!("{ss}x{ss} samples"),
            t,
            &img?,
            false,
        );
    }
    // the cheaper variant: the maps prefiltered to a sample's footprint, fewer samples
    for ss in 1..=4u32 {
        let footprint = sample_footprint(side, ss)?;
        let (t, img) = median_time(runs, true, || -> Result<Image> {
            Ok(render(&prepared_prefiltered(side, ss, footprint, cam)?, Backend::Cpu)?.image)
        });
        point(
            "plan kernel, maps prefiltered to the sample",
            format!("{ss}x{ss} samples"),
            t,
            &img?,
            false,
        );
    }
    // the render alone, prepared once (what Mitsuba's and the GPU's times are)
    for ss in 1..=4u32 {
        let p = prepared(side, ss, 0, cam)?;
        let (t, img) = median_time(runs, true, || render(&p, Backend::Cpu).map(|r| r.image));
        point(
            "plan kernel, render only",
            format!("{ss}x{ss} samples"),
            t,
            &img?,
            false,
        );
    }
    for level in 1..=3u32 {
        let (t, img) = median_time(runs, true, || -> Result<Image> {
            Ok(render(&prepared(side, 1, level, cam)?, Backend::Cpu)?.image)
        });
        point("plan kernel, DEM level", format!("level {level}"), t, &img?, false);
    }
    for (name, r) in [
        ("heightfield tracer", DemRenderer::Tracer),
        ("triangles (BVH)", DemRenderer::Triangles),
    ] {
        let (t, img) = median_time(runs, true, || -> Result<Image> {
            let mut p = prepared(side, 1, 0, cam)?;
            p.settings.dem_renderer = r;
            Ok(render(&p, Backend::Cpu)?.image)
        });
        point(name, "1 sample".into(), t, &img?, false);
    }
    for k in 1..=3usize {
        let (t, img) = median_time(runs, true, || -> Result<Image> {
            let p = prepared(side, 1, 0, cam)?;
            let opts = MitsubaOptions {
                oversample: k,
                max_texture_side: 8192,
                ..MitsubaOptions::default()
            };
            let c = content(&p, &opts);
            Ok(render(&reference(&p, &c), Backend::Cpu)?.image)
        });
        point(
            "baked normal map (export)",
            format!("{k} texels per cell"),
            t,
            &img?,
            false,
        );
    }
    match prepared(side, 1, 0, cam).and_then(|p| {
        let (t, img) = median_time(runs, true, || render(&p, Backend::Gpu).map(|r| r.image));
        Ok((t, img?))
    }) {
        Ok((t, img)) => point("GPU (render only)", "1 sample".into(), t, &img, false),
        Err(e) => notes.push(format!("GPU point left out: {e}")),
    }
    match mitsuba_peer(side) {
        Ok((t, normals)) => {
            let e = normal_error(&truth, &normals);
            pts.push(Point {
                method: "Mitsuba 3 (exported scene)".into(),
                setting: "1 sample at the pixel centre".into(),
                y: e,
                x: t,
                peer: true,
            });
        }
        Err(why) => notes.push(format!("Mitsuba peer left out: {why}")),
    }
    notes.push("times are end to end in process (prepare: layers and DEM level; render) except the 'render only' rows, the GPU's (prepared once) and Mitsuba's (its own render time of the exported scene, the median of its radiance renders after the first)".into());
    Ok(Family {
        name: "rendering",
        title: format!("Rendering the default terrain at {side} px: normal error against time"),
        error_label: "p99.9 normal error, degrees".into(),
        time_label: "median time, s".into(),
        reference: format!(
            "drape's plan kernel at {ref_ss}x{ref_ss} samples a pixel, full-resolution DEM, per-sample composition"
        ),
        points: pts,
        notes,
        pareto: true,
    })
}

/// Mitsuba 3 rendering the exported default scene (tests/mitsuba/run.sh, the repository's
/// check): its render time and its shading normals.
fn mitsuba_peer(side: u32) -> std::result::Result<(f64, Vec<Vec4>), String> {
    let root = super::repository_with(&["tests/mitsuba/.venv/bin/python", "tests/mitsuba/run.sh"])
        .ok_or("no tests/mitsuba/.venv here (run tests/mitsuba/run.sh once to make it)")?;
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let out = dir.path().join("scene");
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let o = std::process::Command::new(root.join("tests/mitsuba/run.sh"))
        .args(["--size", &format!("{side}x0")])
        .current_dir(&root)
        .env("DRAPE_BIN", exe)
        .env("MITSUBA_CHECK_DIR", &out)
        .output()
        .map_err(|e| format!("tests/mitsuba/run.sh: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "tests/mitsuba/run.sh failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    let report = std::fs::read_to_string(out.join("check_report.json")).map_err(|e| e.to_string())?;
    let json: serde_json::Value = serde_json::from_str(&report).map_err(|e| e.to_string())?;
    let t = json["mitsuba_radiance_s"]["median_of_next"]
        .as_f64()
        .ok_or("check_report.json has no mitsuba_radiance_s")?;
    Ok((t, read_normals(&out.join("mitsuba_normal.exr"))?))
}

/// An EXR of normals as pixels (w = 1 where the normal is not zero).
fn read_normals(path: &Path) -> std::result::Result<Vec<Vec4>, String> {
    let img = image::open(path)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .into_rgba32f();
    Ok(img
        .pixels()
        .map(|p| {
            let n = Vec3::new(p[0], p[1], p[2]);
            n.extend(if n.length_squared() > 0.5 { 1.0 } else { 0.0 })
        })
        .collect())
}
