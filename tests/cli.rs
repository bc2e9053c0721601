//! The `drape` command as a user runs it: the default scene, every scene in scenes/,
//! help with examples, and bad input (exit 1, file named, nothing written) or bad usage
//! (exit 2).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::util::{drape, repo, stderr};

/// Files in `dir` and below (to check nothing, not even a temporary, was left).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(files(&p));
            } else {
                out.push(p);
            }
        }
    }
    out
}

#[test]
fn default_scene_renders_from_any_folder() {
    let dir = tempfile::tempdir().unwrap();
    let o = drape(dir.path(), &["render", "--size", "256x0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("out/default.png"), "says where it wrote: {stdout}");
    let img = image::open(dir.path().join("out/default.png")).unwrap().to_rgba8();
    // the render and, right of it, the legend terrain gets by default
    assert_eq!(img.width(), 256 + drape::legend::BLOCK_WIDTH);
    let e = stderr(&o);
    assert!(
        e.contains("backend: cpu") || e.contains("backend: gpu"),
        "says which backend: {e}"
    );
}

#[test]
fn every_scene_renders() {
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for e in std::fs::read_dir(repo().join("scenes")).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "toml") {
            let out = dir
                .path()
                .join(format!("{}.png", p.file_stem().unwrap().to_string_lossy()));
            let o = drape(
                dir.path(),
                &[
                    "render",
                    p.to_str().unwrap(),
                    "--size",
                    "160x0",
                    "-o",
                    out.to_str().unwrap(),
                ],
            );
            assert!(o.status.success(), "{}: {}", p.display(), stderr(&o));
            assert!(out.exists());
            n += 1;
        }
    }
    assert!(
        n >= 4,
        "scenes/ holds the default, Figure 2.23, two-layer and bathymetry scenes"
    );
}

#[test]
fn dem_flag_renders_with_default_layers_and_bare() {
    let dir = tempfile::tempdir().unwrap();
    let dem = repo().join("scenes/data/volcano.asc");
    let o = drape(
        dir.path(),
        &["render", "--dem", dem.to_str().unwrap(), "--size", "128x0", "-v"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("layer \"slope\"") && stderr(&o).contains("layer \"northness\""),
        "{}",
        stderr(&o)
    );
    assert!(dir.path().join("out/volcano.png").exists());
    // issue 30: -v says what refinement measured, not only what the plan expected
    let line = stderr(&o)
        .lines()
        .find(|l| l.starts_with("refinement (measured)"))
        .map(str::to_string)
        .unwrap_or_else(|| panic!("no refinement line: {}", stderr(&o)));
    assert!(line.contains("samples a pixel") && line.contains("p99.9"), "{line}");
    let o = drape(
        dir.path(),
        &[
            "render",
            "--dem",
            dem.to_str().unwrap(),
            "--size",
            "128x0",
            "--no-layers",
            "-o",
            "bare.png",
            "-v",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("layer \""), "no layers: {}", stderr(&o));
    let o = drape(
        dir.path(),
        &[
            "render",
            "--dem",
            dem.to_str().unwrap(),
            "--size",
            "64x0",
            "--aov",
            "normal",
            "-o",
            "n.exr",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let n = image::open(dir.path().join("n.exr")).unwrap().to_rgba32f();
    let px = n.get_pixel(32, n.height() / 2);
    let len = (px[0] * px[0] + px[1] * px[1] + px[2] * px[2]).sqrt();
    assert!(
        (len - 1.0).abs() < 1e-4 && px[1] > 0.5 && px[3] == 1.0,
        "unit, mostly up: {px:?}"
    );
}

#[test]
fn help_shows_working_examples() {
    let dir = tempfile::tempdir().unwrap();
    for args in [vec!["--help"], vec!["render", "--help"]] {
        let o = drape(dir.path(), &args);
        assert!(o.status.success());
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains("Examples:") && text.contains("drape render"), "{text}");
    }
}

fn assert_input_error(dir: &Path, args: &[&str], needle: &str) {
    assert_error(dir, args, needle, 1)
}

/// A flag's value refused: bad usage (exit 2), the flag named, nothing written.
fn assert_usage_error(dir: &Path, args: &[&str], needle: &str) {
    assert_error(dir, args, needle, 2)
}

fn assert_error(dir: &Path, args: &[&str], needle: &str, code: i32) {
    let before = files(dir);
    let o = drape(dir, args);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("error: ") && e.contains(needle),
        "{args:?}: expected {needle:?} in {e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    assert_eq!(files(dir), before, "{args:?} wrote something");
}

#[test]
fn bad_input_exits_1_naming_the_file_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tif = std::fs::read(repo().join("scenes/data/jacksboro.tif")).unwrap();
    std::fs::write(d.join("trunc.tif"), &tif[..tif.len() / 2]).unwrap();
    std::fs::write(d.join("magic.tif"), b"GIF89a this is no tiff").unwrap();
    std::fs::write(
        d.join("unknown.toml"),
        "[surface]\ndem = \"x.tif\"\n\n[camera]\nzoom = 3\n",
    )
    .unwrap();
    std::fs::write(
        d.join("twins.toml"),
        "[surface]\ndem = \"trunc.tif\"\n[[layers]]\nsource = \"slope\"\nsigma = 5\n[[layers]]\nsource = \"aspect\"\nsigma = 5\n",
    )
    .unwrap();
    std::fs::write(d.join("flat.png"), image_bytes()).unwrap();
    std::fs::write(
        d.join("twins2.toml"),
        "[surface]\ndem = \"flat.png\"\n[[layers]]\nsource = \"gradient\"\nsigma = 5\n[[layers]]\nsource = \"radial\"\nsigma = 5\n",
    )
    .unwrap();
    std::fs::write(d.join("badtoml.toml"), "[surface\ndem = 1\n").unwrap();
    std::fs::write(d.join("nodem.toml"), "[surface]\ndem = \"missing.tif\"\n").unwrap();
    assert_input_error(d, &["render", "--dem", "nope.tif", "-o", "o.png"], "nope.tif");
    assert_input_error(d, &["render", "--dem", "trunc.tif", "-o", "o.png"], "trunc.tif");
    assert_input_error(
        d,
        &["render", "--dem", "magic.tif", "-o", "o.png"],
        "magic.tif: not a TIFF",
    );
    assert_input_error(
        d,
        &["render", "unknown.toml", "-o", "o.png"],
        "unknown.toml:5: camera.zoom: unknown field `zoom`",
    );
    assert_input_error(
        d,
        &["render", "twins2.toml", "-o", "o.png"],
        "twins2.toml:8: layers[1].sigma",
    );
    assert_input_error(d, &["render", "badtoml.toml", "-o", "o.png"], "badtoml.toml:1");
    assert_input_error(d, &["render", "nodem.toml", "-o", "o.png"], "missing.tif");
    assert_input_error(d, &["render", "absent.toml"], "absent.toml");
}

fn image_bytes() -> Vec<u8> {
    let mut v = Vec::new();
    image::GrayImage::from_pixel(20, 20, image::Luma([3]))
        .write_to(&mut std::io::Cursor::new(&mut v), image::ImageFormat::Png)
        .unwrap();
    v
}

#[test]
fn bad_usage_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec!["frobnicate"],
        vec!["render", "--size", "big"],
        vec!["render", "--backend", "quantum"],
        vec!["render", "--dem", "a.tif", "--mesh", "b.obj"],
        vec!["render", "-o", "picture.jpg"],
    ] {
        let o = drape(dir.path(), &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    assert!(files(dir.path()).is_empty());
}

/// A single-channel ("Y") float EXR as written by `drape shape`.
fn read_y_exr(path: &Path) -> (usize, usize, Vec<f32>) {
    use exr::prelude::*;
    let img = read_first_flat_layer_from_file(path).unwrap();
    let size = img.layer_data.size;
    let ch = &img.layer_data.channel_data.list[0];
    assert_eq!(ch.name.to_string(), "Y");
    (size.0, size.1, ch.sample_data.values_as_f32().collect())
}

#[test]
fn shape_writes_maps_with_colour_bars_and_raw_values() {
    let tmp = tempfile::tempdir().unwrap();
    let o = drape(tmp.path(), &["shape", "-o", "sh"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("convex (S > 0.5)"), "{out}");
    let (w, h, s) = read_y_exr(&tmp.path().join("sh/shape_index.exr"));
    let (_, _, c) = read_y_exr(&tmp.path().join("sh/curvedness.exr"));
    assert!(w > 500 && h > 500 && s.len() == w * h && c.len() == w * h);
    assert!(s.iter().filter(|v| v.is_finite()).all(|v| (-1.0..=1.0).contains(v)));
    assert!(
        s.iter().any(|v| *v > 0.9) && s.iter().any(|v| *v < -0.9),
        "bumps give caps and cups"
    );
    for name in ["shape_index.png", "curvedness.png"] {
        let img = image::open(tmp.path().join("sh").join(name)).unwrap();
        // the map, then a colour bar below it
        assert_eq!(img.width() as usize, w);
        assert!(img.height() as usize > h + 40, "{name}: no colour bar");
    }
    // a flat DEM has no shape: S NaN and C -inf everywhere (the bare surface)
    let flat = repo().join("scenes/data/flat.png");
    let o = drape(
        tmp.path(),
        &["shape", "--dem", flat.to_str().unwrap(), "--no-layers", "-o", "flat"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, _, s) = read_y_exr(&tmp.path().join("flat/shape_index.exr"));
    let (_, _, c) = read_y_exr(&tmp.path().join("flat/curvedness.exr"));
    assert!(s.iter().all(|v| v.is_nan()), "flat S must be NaN");
    assert!(c.iter().all(|v| *v == f32::NEG_INFINITY), "flat C must be -inf");
    // the same analysis draped on the terrain
    for overlay in ["shape-index", "curvedness"] {
        let o = drape(
            tmp.path(),
            &[
                "render",
                "--overlay",
                overlay,
                "--size",
                "160x0",
                "--backend",
                "cpu",
                "-o",
                "ov.png",
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(tmp.path().join("ov.png").exists());
    }
}

#[test]
fn shape_rejects_bad_settings() {
    let tmp = tempfile::tempdir().unwrap();
    for args in [
        &["shape", "--step", "0", "-o", "x"][..],
        &["shape", "--c-range=3,1", "-o", "x"],
        &["shape", "--directions", "2", "-o", "x"],
        &["shape", "--flat-epsilon", "nan", "-o", "x"],
    ] {
        let o = drape(tmp.path(), args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(!tmp.path().join("x").exists(), "{args:?} wrote output");
    }
    // a bad DEM names the file and writes nothing
    std::fs::write(tmp.path().join("junk.tif"), b"II*\0junk").unwrap();
    let o = drape(tmp.path(), &["shape", "--dem", "junk.tif", "-o", "y"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("junk.tif"), "{}", stderr(&o));
    assert!(!tmp.path().join("y").exists());
}

#[test]
fn shape_takes_its_walking_directions_from_the_quality_level_unless_given() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (
            &["--quality", "draft"][..],
            "quality Draft: 8 walking directions (Forward walk",
        ),
        (&[][..], "quality Balanced: 16 walking directions"),
        (
            &["--quality", "exact", "--best-effort", "--walk", "central"][..],
            "quality Exact: 25 walking directions (Central walk",
        ),
        (
            &["--quality", "exact", "--best-effort", "--directions", "6"][..],
            "quality Exact: 6 walking directions",
        ),
    ] {
        let mut all = vec!["shape", "--max-side", "64", "-v", "-o", "s"];
        all.extend(args);
        let o = drape(tmp.path(), &all);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}

#[test]
fn export_gltf_writes_glb_or_gltf_and_refuses_bad_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let o = drape(tmp.path(), &["export", "gltf"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let glb = std::fs::read(tmp.path().join("out/default.glb")).unwrap();
    assert_eq!(&glb[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
        glb.len(),
        "GLB length field"
    );
    let o = drape(
        tmp.path(),
        &["export", "gltf", "--max-vertices", "5000", "-o", "t/terrain.gltf"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["terrain.gltf", "terrain.bin", "terrain_normal.png"] {
        assert!(tmp.path().join("t").join(f).exists(), "{f} missing");
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains("decimated"));
    // a colour layer exports a base-colour texture
    let volcano = repo().join("scenes/volcano.toml");
    let o = drape(
        tmp.path(),
        &["export", "gltf", volcano.to_str().unwrap(), "-o", "v/v.gltf"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(tmp.path().join("v/v_basecolor.png").exists());
    // bad output names and bad inputs
    let before = files(tmp.path()).len();
    let o = drape(tmp.path(), &["export", "gltf", "-o", "x.obj"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = drape(tmp.path(), &["export", "gltf", "--max-vertices", "2", "-o", "x.glb"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    std::fs::write(tmp.path().join("junk.obj"), b"v 1 2\nf 1 2 3\n").unwrap();
    let o = drape(tmp.path(), &["export", "gltf", "--mesh", "junk.obj", "-o", "j.glb"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("junk.obj"), "{}", stderr(&o));
    assert_eq!(files(tmp.path()).len(), before + 1, "only junk.obj was added");
}

#[test]
fn export_mitsuba_writes_a_self_contained_scene_and_references() {
    let tmp = tempfile::tempdir().unwrap();
    let suzanne = repo().join("scenes/suzanne.toml");
    let o = drape(
        tmp.path(),
        &[
            "export",
            "mitsuba",
            suzanne.to_str().unwrap(),
            "--size",
            "96x0",
            "--reference",
            "-o",
            "mi",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let dir = tmp.path().join("mi");
    let xml = std::fs::read_to_string(dir.join("scene.xml")).unwrap();
    for needle in [
        "type=\"ply\"",
        "type=\"normalmap\"",
        "name=\"raw\" value=\"true\"",
        "type=\"directional\"",
        "type=\"perspective\"",
        "type=\"box\"",
    ] {
        assert!(xml.contains(needle), "scene.xml lacks {needle}");
    }
    assert_eq!(xml.matches("type=\"directional\"").count(), 2, "two lights");
    let ply = std::fs::read(dir.join("mesh.ply")).unwrap();
    let header_end = ply.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = String::from_utf8_lossy(&ply[..header_end]);
    let count = |what: &str| -> usize {
        header
            .lines()
            .find(|l| l.starts_with(what))
            .unwrap()
            .split_whitespace()
            .nth(2)
            .unwrap()
            .parse()
            .unwrap()
    };
    let (nv, nf) = (count("element vertex"), count("element face"));
    assert_eq!(ply.len() - header_end, nv * 32 + nf * 13, "PLY body size");
    let check: String = std::fs::read_to_string(dir.join("check.json")).unwrap();
    assert!(check.contains("\"ks_os\"") && check.contains("\"irradiance\""));
    for f in [
        "baked_cpu_normal.exr",
        "baked_cpu_radiance.exr",
        "per_sample_normal.exr",
        "default_frames_normal.exr",
        "masks.exr",
    ] {
        assert!(dir.join("drape").join(f).exists(), "{f} missing");
    }
    let o = drape(tmp.path(), &["export", "mitsuba", "--spp", "0", "-o", "bad"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!tmp.path().join("bad").exists());
}

#[test]
fn a_render_over_the_memory_budget_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let dem = repo().join("tests/data/gdal_f32_tiled32_deflate_pred3.tif");
    let dem = dem.to_str().unwrap();
    // the DEM alone is over a tiny budget: refused while reading its header
    let o = drape(
        dir.path(),
        &["render", "--dem", dem, "--max-memory", "0.00001", "-o", "a.png"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(dem) && e.contains("memory budget") && e.contains("--max-memory"),
        "{e}"
    );
    // the DEM fits, the 16384 px image does not: refused before the layers and the image
    let o = drape(
        dir.path(),
        &[
            "render",
            "--dem",
            dem,
            "--max-memory",
            "0.1",
            "--size",
            "16384x16384",
            "-o",
            "b.png",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("image"), "{}", stderr(&o));
    assert!(files(dir.path()).is_empty(), "nothing written");
    // the DEM fits, a layer's raster (1500^2 cells) does not: refused naming that file
    // and the flag, before its cells are allocated
    let big = dir.path().join("layer.tif");
    let spec = drape::raster::tiff_writer::TiffSpec {
        georef: Some((500000.0, 4001500.0, 1.0, 1.0, false)),
        ..Default::default()
    };
    std::fs::write(
        &big,
        drape::raster::tiff_writer::encode(1500, 1500, &vec![1.0; 1500 * 1500], &spec),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("layer.toml"),
        format!("[surface]\ndem = {dem:?}\n[[layers]]\nsource = \"raster\"\npath = \"layer.tif\"\nsigma = 300.0\n"),
    )
    .unwrap();
    let o = drape(
        dir.path(),
        &[
            "render",
            "layer.toml",
            "--max-memory",
            "0.03",
            "--size",
            "64x64",
            "-o",
            "c.png",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("layer.tif") && e.contains("--max-memory"), "{e}");
    assert!(!dir.path().join("c.png").exists());
    // a budget that is not a number is bad usage
    let o = drape(dir.path(), &["render", "--max-memory", "lots"]);
    assert_eq!(o.status.code(), Some(2));
    // memory to spare, but 8192² x 16² samples is most of an hour: refused up front with
    // the count and the flag that allows it, and --max-samples lowers the limit
    for (args, needle) in [
        (
            vec!["--max-memory", "100000", "--size", "8192x8192", "--supersample", "16"],
            "17.18 G samples",
        ),
        (vec!["--size", "64x64", "--max-samples", "1000"], "--max-samples 4096"),
    ] {
        let mut all = vec!["render", "--backend", "cpu", "-o", "c.png"];
        // the samples given by a flag are bad usage, the ones the planner picked an input's
        let code = if args.contains(&"--supersample") { 2 } else { 1 };
        all.extend(args);
        let o = drape(dir.path(), &all);
        assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{}", stderr(&o));
    }
    // the samples the default quality picks stay within the limit (64 x 64 x 2 x 2 here,
    // where the default scene's spots, a third of a pixel, would ask for 16 x 16)
    let elsewhere = tempfile::tempdir().unwrap();
    let o = drape(
        elsewhere.path(),
        &[
            "render",
            "--backend",
            "cpu",
            "--size",
            "64x64",
            "--max-samples",
            "16384",
            "-v",
            "-o",
            "d.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("quality Balanced") && stderr(&o).contains("2x2 samples a pixel"),
        "{}",
        stderr(&o)
    );
    // a generated sphere of 134 M triangles is budgeted before one is made (it was
    // killed for memory at 24 GB after 96 s)
    std::fs::write(
        dir.path().join("sphere.toml"),
        "[surface]\nshape = \"sphere\"\nsegments = [8192, 8192]\n",
    )
    .unwrap();
    let o = drape(
        dir.path(),
        &["render", "sphere.toml", "--max-memory", "20", "-o", "d.png"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("sphere.toml:3: surface.segments") && e.contains("134217728 triangles"),
        "{e}"
    );
    assert!(!dir.path().join("d.png").exists(), "nothing written");
}

/// Numbers checked where they enter, and inputs never overwritten: a NaN or infinite
/// camera number, an exaggeration that no f32 geometry survives, and an output path that
/// names an input are refused with the key or the file, and nothing is written or changed.
#[test]
fn nonsense_numbers_and_overwriting_an_input_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("flat.png"), image_bytes()).unwrap();
    for (name, camera, needle) in [
        ("azimuth.toml", "azimuth = nan", "camera.azimuth"),
        ("elevation.toml", "elevation = inf", "camera.elevation"),
        ("margin.toml", "margin = -1.0", "camera.margin"),
        (
            "eye.toml",
            "eye = [1.0, 2.0, inf]\ntarget = [0.0, 0.0, 0.0]",
            "camera.eye",
        ),
        ("height.toml", "view_height = nan", "camera.view_height"),
    ] {
        std::fs::write(
            d.join(name),
            format!("[surface]\ndem = \"flat.png\"\n[camera]\n{camera}\n"),
        )
        .unwrap();
        assert_input_error(d, &["render", name, "-o", "o.png"], needle);
    }
    assert_usage_error(
        d,
        &["render", "--dem", "flat.png", "--exaggeration", "1e300", "-o", "o.png"],
        "--exaggeration: must be a number within 0..10000, got 1e300",
    );
    // the output naming the DEM (directly, by another path, or through a scene): usage
    // error, the input untouched (a scene cannot be overwritten: outputs are images)
    std::fs::write(d.join("ok.toml"), "[surface]\ndem = \"flat.png\"\n").unwrap();
    let before = std::fs::read(d.join("flat.png")).unwrap();
    for (args, input) in [
        (vec!["render", "--dem", "flat.png", "-o", "flat.png"], "flat.png"),
        (
            vec!["render", "--dem", "flat.png", "-o", "./sub/../flat.png"],
            "flat.png",
        ),
        (vec!["render", "ok.toml", "-o", "flat.png"], "flat.png"),
    ] {
        std::fs::create_dir_all(d.join("sub")).unwrap();
        let o = drape(d, &args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("would overwrite the input") && e.contains(input), "{e}");
    }
    assert_eq!(
        std::fs::read(d.join("flat.png")).unwrap(),
        before,
        "the DEM is unchanged"
    );
}

/// An ESRI ASCII grid of `rows` over `cell` m cells (lower-left corner `(x, y)`).
fn asc(path: &Path, rows: &[&[f32]], cell: f64, (x, y): (f64, f64)) {
    let mut s = format!(
        "ncols {}\nnrows {}\nxllcorner {x}\nyllcorner {y}\ncellsize {cell}\n",
        rows[0].len(),
        rows.len()
    );
    for r in rows {
        s.push_str(&r.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(" "));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn impossible_georeferences_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let z: &[&[f32]] = &[
        &[0.0, 10.0, 20.0, 30.0],
        &[5.0, 15.0, 25.0, 35.0],
        &[9.0, 19.0, 29.0, 39.0],
    ];
    // cells of 1e30 m; cells of 1e-5 m under 39 m of relief (a unit mistake)
    asc(&d.join("huge.asc"), z, 1e30, (5e5, 4e6));
    assert_input_error(d, &["render", "--dem", "huge.asc", "-o", "o.png"], "huge.asc: cells of");
    asc(&d.join("tiny.asc"), z, 1e-5, (5e5, 4e6));
    assert_input_error(
        d,
        &["render", "--dem", "tiny.asc", "-o", "o.png"],
        "tiny.asc: elevations span",
    );
    // --cell-size is checked where it enters, naming the flag (bad usage)
    std::fs::write(d.join("flat.png"), image_bytes()).unwrap();
    assert_usage_error(
        d,
        &["render", "--dem", "flat.png", "--cell-size", "1e9", "-o", "o.png"],
        "--cell-size: cells of 1e9 x 1e9 m are outside",
    );
    // a geographic raster whose rows run past the pole (GDAL writes the GeoTIFF)
    let src = repo().join("scenes/data/jacksboro.tif");
    let pole = d.join("pole.tif");
    match Command::new("gdal_translate")
        .args([
            "-q",
            "-a_ullr",
            "-84",
            "95",
            "-83",
            "94",
            src.to_str().unwrap(),
            pole.to_str().unwrap(),
        ])
        .output()
    {
        Ok(o) if o.status.success() => {
            let _ = std::fs::remove_file(d.join("pole.tif.aux.xml"));
            assert_input_error(
                d,
                &["render", "--dem", "pole.tif", "-o", "o.png"],
                "pole.tif: georeference",
            );
        }
        _ => crate::util::skip(
            "GDAL",
            "gdal_translate (Debian gdal-bin) is needed to write the past-the-pole GeoTIFF",
        ),
    }
}

#[test]
fn outputs_appear_together_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // a glTF whose name is a folder: neither its .bin nor its textures are left
    std::fs::create_dir(d.join("x.gltf")).unwrap();
    assert_input_error(
        d,
        &["export", "gltf", "-o", "x.gltf", "--max-texture-side", "64"],
        "x.gltf: is a directory",
    );
    // the shape maps with their last file blocked: none of them appears
    std::fs::create_dir_all(d.join("sh/curvedness.exr")).unwrap();
    assert_input_error(
        d,
        &["shape", "--max-side", "64", "-o", "sh"],
        "curvedness.exr: is a directory",
    );
    // a Mitsuba scene folder whose scene.xml is blocked: no mesh, no maps
    std::fs::create_dir_all(d.join("mi/scene.xml")).unwrap();
    assert_input_error(
        d,
        &[
            "export",
            "mitsuba",
            "--size",
            "32x0",
            "--max-texture-side",
            "64",
            "-o",
            "mi",
        ],
        "scene.xml: is a directory",
    );
    // a 250-character file name: the temporary name still fits the file system
    let long = format!("{}.png", "a".repeat(246));
    let o = drape(d, &["render", "--size", "32x0", "-o", &long]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join(&long).exists());
    // interrupted mid-render (SIGINT): exit 130 and no temporary left; or, if it was
    // done first, the whole image
    let status = signalled_after(
        d,
        &["render", "--size", "6000x0", "--supersample", "2", "-o", "big.png"],
        std::time::Duration::from_millis(700),
        "INT",
    );
    let temps: Vec<PathBuf> = files(d)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains(".tmp")))
        .collect();
    assert!(temps.is_empty(), "left behind: {temps:?}");
    match status.code() {
        Some(130) => assert!(!d.join("big.png").exists(), "an interrupted render wrote its image"),
        Some(0) => assert!(image::open(d.join("big.png")).is_ok()),
        other => panic!("interrupted render exited {other:?}"),
    }
}

/// `drape ARGS` in `dir`, sent `signal` (`kill -SIGNAL`: INT, KILL) after `delay`; how
/// it ended.
fn signalled_after(dir: &Path, args: &[&str], delay: std::time::Duration, signal: &str) -> std::process::ExitStatus {
    let mut child = Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(args)
        .current_dir(dir)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    let _ = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status();
    child.wait().unwrap()
}

#[test]
fn a_killed_run_leaves_the_previous_outputs_whole_and_the_next_sweeps_its_temporaries() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let whole = |name: &str, bytes: &[u8]| -> Result<(), String> {
        if name.ends_with(".png") {
            image::load_from_memory(bytes).map(|_| ()).map_err(|e| e.to_string())
        } else {
            gltf::Gltf::from_slice(bytes).map(|_| ()).map_err(|e| e.to_string())
        }
    };
    let small: [&[&str]; 2] = [
        &["render", "--size", "48x0", "-o", "out.png"],
        &["export", "gltf", "--max-texture-side", "64", "-o", "out.glb"],
    ];
    let large: [&[&str]; 2] = [
        &["render", "--size", "3000x0", "-o", "out.png"],
        &["export", "gltf", "--max-texture-side", "2048", "-o", "out.glb"],
    ];
    for (small, large) in small.iter().zip(large) {
        let name = small[small.len() - 1];
        let o = drape(d, small);
        assert!(o.status.success(), "{}", stderr(&o));
        let previous = std::fs::read(d.join(name)).unwrap();
        // SIGKILL while loading, rendering and writing: the output is the previous one
        // or a whole new one, never a part
        for ms in [100u64, 300, 700, 1200, 2000, 3500] {
            signalled_after(d, large, std::time::Duration::from_millis(ms), "KILL");
            let now = std::fs::read(d.join(name)).unwrap();
            if now != previous {
                whole(name, &now).unwrap_or_else(|e| panic!("{name} after SIGKILL at {ms} ms is not whole: {e}"));
            }
        }
    }
    // a writer killed mid-write leaves its temporary (it cannot remove it): the next write
    // of that output removes it, and leaves a live writer's alone
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    for name in ["out.png", "out.glb"] {
        std::fs::write(d.join(format!(".{name}.tmp-{dead}")), b"partial").unwrap();
    }
    let live = d.join(format!(".out.png.tmp-{}", std::process::id()));
    std::fs::write(&live, b"being written").unwrap();
    for args in small {
        let o = drape(d, args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let left: Vec<PathBuf> = files(d)
        .into_iter()
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().contains(".tmp")))
        .collect();
    assert_eq!(left, vec![live], "only the live writer's temporary stays");
}

#[test]
fn a_full_disk_fails_naming_the_output_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 64 KiB: no 1024 px image or 512-texel glTF fits
    let Some(small) = crate::util::small_tmpfs(d, "small", "64k", "the full-disk cases of render and export") else {
        return;
    };
    let runs: [&[&str]; 3] = [
        &["render", "--size", "1024x0", "-o", "small/out.png"],
        &["render", "--size", "1024x0", "-o", "small/out.exr"],
        &["export", "gltf", "--max-texture-side", "512", "-o", "small/out.glb"],
    ];
    let mut outcomes = Vec::new();
    for args in runs {
        let o = drape(d, args);
        outcomes.push((args, o.status.code(), stderr(&o), files(&small)));
    }
    let _ = Command::new("umount").arg(&small).status();
    for (args, code, err, left) in outcomes {
        let name = args[args.len() - 1];
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(
            err.contains(name.trim_start_matches("small/")) && err.to_lowercase().contains("no space"),
            "{args:?}: {err}"
        );
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

#[test]
fn meshes_without_a_drapeable_surface_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (name, obj, needle) in [
        (
            "far.obj",
            "v 0 0 0\nv 1e38 0 0\nv 0 0 1e38\nf 1 2 3\n",
            "far.obj: vertex 1",
        ),
        (
            "same.obj",
            "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n",
            "same.obj: every vertex",
        ),
        (
            "tiny.obj",
            "v 0 0 0\nv 1e-30 0 0\nv 0 0 1e-30\nf 1 2 3\n",
            "tiny.obj: the mesh spans only",
        ),
    ] {
        std::fs::write(d.join(name), obj).unwrap();
        assert_input_error(d, &["render", "--mesh", name, "-o", "o.png"], needle);
    }
}

#[test]
fn layer_settings_past_any_use_are_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("flat.png"), image_bytes()).unwrap();
    // truncate = 1e6 ran for minutes; it is named, not blamed on sigma
    std::fs::write(
        d.join("trunc.toml"),
        "[surface]\ndem = \"flat.png\"\n[[layers]]\nsource = \"slope\"\nsigma = 2.0\ntruncate = 1e6\n",
    )
    .unwrap();
    assert_input_error(d, &["render", "trunc.toml", "-o", "o.png"], "layers[0].truncate");
    // 9 layers: more sizes of spots than anyone can tell apart, and than the renderers
    // draw
    let mut many = String::from("[surface]\ndem = \"flat.png\"\n");
    for k in 0..9 {
        many.push_str(&format!("[[layers]]\nsource = \"slope\"\nsigma = {}\n", 1.0 + k as f64));
    }
    std::fs::write(d.join("many.toml"), many).unwrap();
    assert_input_error(d, &["render", "many.toml", "-o", "o.png"], "9 layers is more than 8");
}

/// Issue 33: a DEM whose elevations no terrain reaches (1e30, an undeclared nodata) is
/// refused naming the file, and a constant DEM renders flat spots with one warning
/// naming the layer instead of a field of half bumps.
#[test]
fn extreme_elevations_are_refused_and_constant_data_is_flat_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let huge: Vec<f32> = vec![1e30; 6];
    let rows: Vec<&[f32]> = huge.chunks(3).collect();
    asc(&d.join("sentinel.asc"), &rows, 30.0, (5e5, 4e6));
    assert_input_error(
        d,
        &["render", "--dem", "sentinel.asc", "-o", "o.png"],
        "sentinel.asc: elevations reach 1e30 m",
    );
    assert!(!d.join("o.png").exists());
    let flat: Vec<f32> = vec![1234.567; 40 * 40];
    let rows: Vec<&[f32]> = flat.chunks(40).collect();
    asc(&d.join("flat.asc"), &rows, 30.0, (5e5, 4e6));
    let o = drape(
        d,
        &[
            "render", "--dem", "flat.asc", "--legend", "none", "--size", "160x0", "-o", "flat.png",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("layer \"slope\": its data is the same everywhere it shows (0)"),
        "{}",
        stderr(&o)
    );
    // every spot flat (northness on level ground is the middle of its signed range, 0,
    // too): one colour over the whole terrain
    let a = image::open(d.join("flat.png")).unwrap().to_rgba8();
    let opaque: Vec<[u8; 4]> = a.pixels().filter(|p| p.0[3] == 255).map(|p| p.0).collect();
    assert!(opaque.len() > 100);
    let first = opaque[0];
    let off = opaque
        .iter()
        .filter(|p| (0..3).any(|c| p[c].abs_diff(first[c]) > 1))
        .count();
    assert_eq!(off, 0, "{off} of {} pixels show something on a flat DEM", opaque.len());
}

/// Issue 33: the memory budget sees an address-space limit (`ulimit -v`, as a container
/// or a batch system sets it), so a raster past it is refused with a message naming the
/// budget, not aborted by the allocator; a sparse GeoTIFF (tiles never written) reads
/// as GDAL reads it.
#[test]
fn the_memory_budget_honours_ulimit_and_sparse_geotiffs_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let made = std::process::Command::new("gdal_create")
        .args([
            "-q",
            "-outsize",
            "30000",
            "30000",
            "-ot",
            "Float32",
            "-co",
            "COMPRESS=LZW",
            "-co",
            "SPARSE_OK=TRUE",
            "-co",
            "TILED=YES",
            "-a_srs",
            "EPSG:32616",
            "-a_ullr",
            "500000",
            "4000000",
            "800000",
            "3700000",
            "sparse.tif",
        ])
        .current_dir(d)
        .output();
    if !made.is_ok_and(|o| o.status.success()) {
        return crate::util::skip("GDAL", "the ulimit test needs gdal_create (Debian gdal-bin)");
    }
    let bin = env!("CARGO_BIN_EXE_drape");
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 3000000 && exec '{bin}' render --dem sparse.tif --dem-level 0 -o full.png"
        ))
        .current_dir(d)
        .env("XDG_RUNTIME_DIR", std::env::temp_dir())
        .output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("sparse.tif") && err.contains("memory budget"), "{err}");
    assert!(!d.join("full.png").exists());
    // the view's level of the same file renders (its unwritten tiles are zeros)
    let o = drape(
        d,
        &["render", "--dem", "sparse.tif", "--size", "256x0", "-o", "view.png"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Issue 33: a surface too large or too small for single-precision geometry (a sphere of
/// radius 1e20 or 1e-5, an OBJ in the wrong units) is refused naming the key or the
/// file; it rendered an empty image with exit 0. The ends of the range render.
#[test]
fn surfaces_past_single_precision_are_refused_and_the_range_renders() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for r in ["1e20", "1e-5"] {
        std::fs::write(
            d.join("s.toml"),
            format!("[surface]\nshape = \"sphere\"\nradius = {r}\n"),
        )
        .unwrap();
        assert_input_error(
            d,
            &["render", "s.toml", "--size", "64x0", "-o", "s.png"],
            "surface.radius: the surface spans",
        );
    }
    std::fs::write(
        d.join("tiny.obj"),
        "v 0 0 0\nv 1e-6 0 0\nv 0 1e-6 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n",
    )
    .unwrap();
    assert_input_error(
        d,
        &["render", "--mesh", "tiny.obj", "-o", "t.png"],
        "tiny.obj: the surface spans",
    );
    for r in ["2e-4", "1e11"] {
        std::fs::write(
            d.join("s.toml"),
            format!("[surface]\nshape = \"sphere\"\nradius = {r}\n"),
        )
        .unwrap();
        let o = drape(d, &["render", "s.toml", "--size", "64x0", "-o", "s.png"]);
        assert!(o.status.success(), "{r}: {}", stderr(&o));
        let img = image::open(d.join("s.png")).unwrap().to_rgba8();
        let covered = img.pixels().filter(|p| p.0[3] > 0).count();
        assert!(
            covered * 10 > img.pixels().len(),
            "radius {r}: {covered} pixels covered"
        );
    }
}

/// Issue 30: `exact` is what it says. Where `perturbation.max_texels` caps the maps below
/// the density exact needs, it refuses, naming the limit and the bound it would reach,
/// and writes nothing; `--best-effort` renders at that bound with the same words as a
/// warning.
#[test]
fn exact_refuses_maps_a_limit_caps_unless_best_effort() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["render", "--size", "512x0", "--quality", "exact", "-o", "exact.png"];
    let o = drape(dir.path(), &args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("perturbation.max_texels") && err.contains("texels per sigma") && err.contains("--best-effort"),
        "{err}"
    );
    assert!(!dir.path().join("exact.png").exists(), "no output after a refusal");
    let o = drape(dir.path(), &[&args[..], &["--best-effort"]].concat());
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("expected p99.9 map error"),
        "{err}"
    );
    assert!(dir.path().join("exact.png").exists());
}
