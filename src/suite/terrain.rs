//! Family 3: terrain shading against `gdaldem hillshade`. drape's plan view set to
//! gdaldem's light and model (one sun at azimuth 315, altitude 45; Lambert only: ka = ks
//! = 0, kd = 1, white, no ambient; the default plan view, one pixel a cell) and gdaldem's two gradients on the
//! same projected float32 GeoTIFF (the Jacksboro DEM upsampled, 30 m cells). Reference:
//! the Lambert cosine of each cell's central-difference normal, in f64 (what gdaldem's
//! `-alg ZevenbergenThorne` computes, and drape's plan kernel). Error: p99.9 absolute
//! difference over the interior cells, in gdaldem's output levels (1 + 254 cos); time:
//! the whole process, median of three. Needs Debian gdal-bin (`gdal_translate`,
//! `gdaldem`); without it the family has drape's points only and says why.

use std::path::{Path, PathBuf};
use std::process::Command;

use super::{median_time, quantile, Family, Point};
use crate::pipeline::prepare;
use crate::raster::{read_raster, ReadOptions};
use crate::render::{render, Backend};
use crate::scene::{LoadedScene, SceneOrigin};
use crate::settings::Flags;
use crate::{Error, Result};

/// Cell size of the test DEM, metres.
const CELL: f64 = 30.0;
/// gdaldem's default sun.
const AZIMUTH: f64 = 315.0;
const ALTITUDE: f64 = 45.0;

/// Runs `cmd` to its end, or says why it could not run or failed.
fn run_ok(cmd: &mut Command) -> std::result::Result<(), String> {
    let o = cmd.output().map_err(|e| format!("{:?}: {e}", cmd.get_program()))?;
    if !o.status.success() {
        return Err(format!("{cmd:?} failed: {}", String::from_utf8_lossy(&o.stderr)));
    }
    Ok(())
}

/// Median wall time of three runs of the command `make()` builds ([`median_time`]), or
/// why one of them failed.
fn median_run(mut make: impl FnMut() -> Command) -> std::result::Result<f64, String> {
    let mut failed = None;
    let (t, ()) = median_time(3, false, || {
        if let Err(e) = run_ok(&mut make()) {
            failed.get_or_insert(e);
        }
    });
    failed.map_or(Ok(t), Err)
}

/// The scene: drape set to gdaldem's light and model over `dem` (the default plan view
/// frames the DEM pixel for cell at its own size).
fn scene_text(dem: &Path) -> String {
    format!(
        "[surface]\ndem = {:?}\nexaggeration = 1.0\n\
         [material]\nka = 0.0\nkd = 1.0\nks = 0.0\nod = [1.0, 1.0, 1.0]\n\
         [lights]\nambient = [0.0, 0.0, 0.0]\n\
         [[lights.directional]]\nazimuth = {AZIMUTH:.1}\naltitude = {ALTITUDE:.1}\nintensity = [1.0, 1.0, 1.0]\n\
         [output]\ncontrast = \"none\"\n",
        dem.display().to_string(),
    )
}

/// The reference: 1 + 254 max(0, cos) of each interior cell's central-difference normal
/// under the sun, row-major over the `side`² grid (NaN on the edge ring).
fn reference(z: &[f32], side: usize) -> Vec<f64> {
    let (sa, ca) = AZIMUTH.to_radians().sin_cos();
    let (se, ce) = ALTITUDE.to_radians().sin_cos();
    // toward the sun in (east, north, up)
    let l = [sa * ce, ca * ce, se];
    let mut out = vec![f64::NAN; side * side];
    for j in 1..side - 1 {
        for i in 1..side - 1 {
            let at = |i: usize, j: usize| z[j * side + i] as f64;
            let zx = (at(i + 1, j) - at(i - 1, j)) / (2.0 * CELL);
            // row 0 is north
            let zy = (at(i, j - 1) - at(i, j + 1)) / (2.0 * CELL);
            let cos = (-zx * l[0] - zy * l[1] + l[2]) / (1.0 + zx * zx + zy * zy).sqrt();
            out[j * side + i] = 1.0 + 254.0 * cos.max(0.0);
        }
    }
    out
}

/// p99.9 and max of |a - b| where both are numbers, and their correlation.
fn compare(a: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let pairs: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect();
    let mut d: Vec<f64> = pairs.iter().map(|(x, y)| (x - y).abs()).collect();
    let n = pairs.len().max(1) as f64;
    let (mx, my) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    let max = d.iter().copied().fold(0.0, f64::max);
    (quantile(&mut d, 0.999), max, sxy / (sxx * syy).sqrt())
}

/// gdaldem's output (8-bit, 0 = nodata) as levels, NaN where it wrote nodata.
fn read_levels(path: &Path) -> Result<Vec<f64>> {
    let r = read_raster(path, &ReadOptions::default())?;
    Ok(r.values
        .iter()
        .map(|&v| if v >= 1.0 { v as f64 } else { f64::NAN })
        .collect())
}

fn point(method: &str, setting: &str, y: f64, x: f64, peer: bool) -> Point {
    Point {
        method: method.into(),
        setting: setting.into(),
        y,
        x,
        peer,
    }
}

/// The source DEM the family upsamples: the repository's Jacksboro DEM.
fn source_dem() -> Result<PathBuf> {
    super::repository_with(&["scenes/data/jacksboro.tif"])
        .map(|r| r.join("scenes/data/jacksboro.tif"))
        .ok_or_else(|| Error::msg("the terrain family needs scenes/data/jacksboro.tif (run it from the repository)"))
}

/// Runs the family (`quick`: a 1024² DEM, else 4096²).
pub fn run(quick: bool) -> Result<Family> {
    let side = if quick { 1024 } else { 4096 };
    let dir = tempfile::tempdir().map_err(|e| Error::msg(format!("a temporary directory: {e}")))?;
    let dem = dir.path().join("dem.tif");
    let extent = format!("{}", side as f64 * CELL);
    let made = run_ok(Command::new("gdal_translate").args([
        "-q",
        "-ot",
        "Float32",
        "-outsize",
        &side.to_string(),
        &side.to_string(),
        "-r",
        "bilinear",
        "-a_srs",
        "EPSG:32614",
        "-a_ullr",
        "0",
        &extent,
        &extent,
        "0",
        "-co",
        "TILED=YES",
        "-co",
        "COMPRESS=DEFLATE",
        "-co",
        "PREDICTOR=3",
        source_dem()?.to_str().unwrap_or_default(),
        dem.to_str().unwrap_or_default(),
    ]));
    let mut notes = Vec::new();
    let mut points = Vec::new();
    if let Err(why) = made {
        return Ok(family(
            side,
            points,
            vec![format!(
                "gdal_translate could not make the DEM, so nothing was measured: {why}"
            )],
        ));
    }
    let z = read_raster(&dem, &ReadOptions::default())?.values;
    let truth = reference(&z, side);
    // drape: pixels in process, time as a whole `drape render` writing EXR and GeoTIFF
    let scene_path = dir.path().join("hillshade.toml");
    let text = scene_text(&dem);
    std::fs::write(&scene_path, &text).map_err(|e| Error::io(&scene_path, e))?;
    let scene = LoadedScene::parse(text, scene_path.clone(), SceneOrigin::CommandLine)?;
    // gdaldem shades each cell centre once: so does drape here
    let flags = Flags {
        size: Some((side as u32, side as u32)),
        quality: Some(crate::pipeline::quality::Quality::Fixed),
        ..Flags::default()
    };
    let img = render(&prepare(&scene, &flags)?, Backend::Cpu)?.image;
    let ours: Vec<f64> = img
        .pixels
        .iter()
        .map(|p| if p.w > 0.0 { 1.0 + 254.0 * p.x as f64 } else { f64::NAN })
        .collect();
    let exe = std::env::current_exe().map_err(|e| Error::msg(format!("drape's own path: {e}")))?;
    let (p999, max, r) = compare(&ours, &truth);
    for ext in ["exr", "tif"] {
        let out = dir.path().join(format!("drape.{ext}"));
        let t = median_run(|| {
            let mut c = Command::new(&exe);
            c.args(["render", "--backend", "cpu", "--size", &format!("{side}x{side}"), "-o"])
                .arg(&out)
                .arg(&scene_path);
            c
        })
        .map_err(Error::msg)?;
        // the float EXR holds the pixels as rendered; the GeoTIFF's are 8-bit sRGB
        let err = if ext == "tif" {
            let decoded: Vec<f64> = read_raster(&out, &ReadOptions::default())?
                .values
                .iter()
                .map(|&v| 1.0 + 254.0 * crate::colormap::srgb_to_linear(v / 255.0) as f64)
                .collect();
            compare(&decoded, &truth).0
        } else {
            p999
        };
        points.push(point(
            &format!("drape plan kernel, Lambert ({ext} written)"),
            if ext == "tif" {
                "1 sample a cell, 8-bit sRGB"
            } else {
                "1 sample a cell, float"
            },
            err,
            t,
            false,
        ));
    }
    notes.push(format!(
        "drape against the reference: p99.9 {p999:.2e}, max {max:.2e} levels, r = {r:.9}"
    ));
    // gdaldem, both gradients
    let mut gdal = Vec::new();
    for (alg, args) in [
        ("ZevenbergenThorne", vec!["-alg", "ZevenbergenThorne"]),
        ("Horn (default)", vec![]),
    ] {
        let out = dir.path().join(format!("gdaldem_{}.tif", gdal.len()));
        let t = median_run(|| {
            let mut c = Command::new("gdaldem");
            c.args(["hillshade", "-q", "-az", "315", "-alt", "45"])
                .args(&args)
                .arg(&dem)
                .arg(&out);
            c
        });
        match t {
            Ok(t) => {
                let levels = read_levels(&out)?;
                let (p, _, _) = compare(&levels, &truth);
                let (dp, dmax, dr) = compare(&ours, &levels);
                let within = ours
                    .iter()
                    .zip(&levels)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .fold((0usize, 0usize), |(w, n), (a, b)| {
                        (w + ((a - b).abs() <= 1.0) as usize, n + 1)
                    });
                notes.push(format!(
                    "drape against gdaldem {alg}: r = {dr:.6}, p99.9 {dp:.2} levels, max {dmax:.2}, within 1 level {:.2} %",
                    100.0 * within.0 as f64 / within.1.max(1) as f64
                ));
                points.push(point(&format!("gdaldem hillshade, {alg}"), "8-bit GeoTIFF", p, t, true));
                gdal.push(t);
            }
            Err(why) => notes.push(format!("gdaldem hillshade ({alg}) did not run: {why}")),
        }
    }
    if let (Some(g), Some(d)) = (gdal.first(), points.iter().find(|p| p.method.contains("tif written"))) {
        notes.push(format!(
            "time: drape writing a GeoTIFF {:.3} s, gdaldem ZevenbergenThorne {:.3} s: {:.2}x gdaldem's",
            d.x,
            g,
            d.x / g
        ));
    }
    Ok(family(side, points, notes))
}

fn family(side: usize, points: Vec<Point>, notes: Vec<String>) -> Family {
    Family {
        name: "terrain",
        title: format!("Terrain shading: drape set to gdaldem's model vs gdaldem hillshade ({side}² DEM)"),
        error_label: "p99.9 |difference| from the exact Lambert shade, gdaldem levels".into(),
        time_label: "median time, whole process, s".into(),
        reference: "1 + 254 cos of each cell's central-difference normal under the sun (az 315, alt 45), f64".into(),
        points,
        notes,
        pareto: true,
    }
}
