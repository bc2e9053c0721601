//! glTF export: every scene through the Khronos glTF-Validator (0 errors, 0 warnings), a
//! round trip through the gltf crate, the normal map reproducing drape's shading normals,
//! decimation of large DEMs, and three.js in headless Chromium rendering the export.
//!
//! The validator and three.js need Node with `tests/gltf/node_modules` (`npm ci --prefix
//! tests/gltf`) and Debian's `chromium`; without them those tests say SKIPPED, and
//! `DRAPE_REQUIRE_NODE=1` (set by CI) makes that a failure.

use std::path::Path;
use std::process::Command;

use drape::export::gltf::{content, write, GltfContent, GltfOptions};
use drape::pipeline::{prepare, Prepared};
use drape::render::Backend;
use drape::scene::LoadedScene;
use drape::settings::Flags;
use glam::{Vec2, Vec3};

use crate::util::{angle_deg, percentile, render, repo, skip};

/// Runs `npm ci --prefix tests/gltf` once per test binary when the packages are missing
/// and npm is there (so the README's test command sets them up).
fn npm_install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let modules = repo().join("tests/gltf/node_modules");
        if ["three", "gltf-validator", "puppeteer-core"]
            .iter()
            .any(|m| !modules.join(m).exists())
        {
            eprintln!("installing tests/gltf's npm packages (gltf-validator, three, puppeteer-core)");
            let _ = Command::new("npm")
                .args(["ci", "--no-audit", "--no-fund", "--loglevel=error", "--prefix"])
                .arg(repo().join("tests/gltf"))
                .status();
        }
    });
}

/// `Some(())` when Node, the npm packages and (for `browser`) Chromium are there.
fn node_tools(browser: bool) -> Option<()> {
    let have_node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if have_node {
        npm_install();
    }
    let have_modules = repo().join("tests/gltf/node_modules/gltf-validator").exists()
        && repo().join("tests/gltf/node_modules/three").exists();
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let have_browser = !browser || Path::new(&chromium).exists();
    if have_node && have_modules && have_browser {
        return Some(());
    }
    let msg = format!(
        "needs node (found: {have_node}), tests/gltf/node_modules (`npm ci --prefix tests/gltf` failed or npm is missing; found: {have_modules}){}",
        if browser { format!(", chromium at {chromium} (found: {have_browser})") } else { String::new() }
    );
    skip("NODE", &msg);
    None
}

fn prepared(scene: Option<&str>, ov: Flags) -> Prepared {
    let s = match scene {
        Some(name) => LoadedScene::load(&repo().join("scenes").join(name)).unwrap(),
        None if ov.dem.is_some() || ov.mesh.is_some() => LoadedScene::empty("input"),
        None => LoadedScene::embedded_default(),
    };
    prepare(&s, &ov).unwrap()
}

fn export(scene: Option<&str>, ov: Flags, opts: &GltfOptions, out: &Path) -> (Prepared, GltfContent) {
    let p = prepared(scene, ov);
    let c = content(&p, opts);
    write(&p, &c, out).unwrap();
    (p, c)
}

fn scene_files() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(repo().join("scenes"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_scene_export_passes_the_khronos_validator() {
    let Some(()) = node_tools(false) else { return };
    let tmp = tempfile::tempdir().unwrap();
    let opts = GltfOptions {
        max_texture_side: 1024,
        ..GltfOptions::default()
    };
    let mut files = Vec::new();
    for name in scene_files() {
        for ext in ["glb", "gltf"] {
            let out = tmp
                .path()
                .join(format!("{}/{}.{ext}", name.trim_end_matches(".toml"), ext));
            export(Some(&name), Flags::default(), &opts, &out);
            files.push(out);
        }
    }
    // and inputs with no scene: the embedded default, a bare DEM, a mesh with no UVs
    let out = tmp.path().join("default.glb");
    export(None, Flags::default(), &opts, &out);
    files.push(out);
    let out = tmp.path().join("webmercator.glb");
    let ov = Flags {
        dem: Some(repo().join("tests/data/webmercator.tif")),
        no_layers: true,
        ..Flags::default()
    };
    export(None, ov, &opts, &out);
    files.push(out);
    // half nodata (GDAL's 16-pixel LZW tiles), decimated: holes drop triangles, never NaN
    let out = tmp.path().join("holes.glb");
    let ov = Flags {
        dem: Some(repo().join("tests/data/gdal_i16_tiled16_lzw_pred2.tif")),
        ..Flags::default()
    };
    let small = GltfOptions {
        max_vertices: 2_000,
        ..opts
    };
    export(None, ov, &small, &out);
    files.push(out);
    let out = tmp.path().join("teapot.gltf");
    let ov = Flags {
        mesh: Some(repo().join("scenes/data/teapot.obj")),
        ..Flags::default()
    };
    export(None, ov, &opts, &out);
    files.push(out);
    let o = Command::new("node")
        .arg(repo().join("tests/gltf/validate.mjs"))
        .args(&files)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&o.stdout);
    for line in report.lines() {
        eprintln!("{line}");
    }
    assert_eq!(
        report.lines().count(),
        files.len(),
        "one report per file: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for line in report.lines() {
        assert!(line.contains("\"errors\":0,\"warnings\":0"), "validator: {line}");
    }
    assert!(o.status.success());
}

#[test]
fn round_trip_through_the_gltf_crate_gives_the_same_data() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = GltfOptions {
        max_texture_side: 512,
        ..GltfOptions::default()
    };
    for (scene, file) in [
        (None, "default.glb"),
        (Some("suzanne.toml"), "suzanne.gltf"),
        (Some("volcano.toml"), "volcano.glb"),
    ] {
        let out = tmp.path().join(file);
        let (_, c) = export(scene, Flags::default(), &opts, &out);
        let (doc, buffers, images) = gltf::import(&out).unwrap();
        let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
        let r = prim.reader(|b| Some(&buffers[b.index()]));
        let m = &c.mesh.mesh;
        let pos: Vec<[f32; 3]> = r.read_positions().unwrap().collect();
        let nrm: Vec<[f32; 3]> = r.read_normals().unwrap().collect();
        let uv: Vec<[f32; 2]> = r.read_tex_coords(0).unwrap().into_f32().collect();
        let tan: Vec<[f32; 4]> = r.read_tangents().unwrap().collect();
        let idx: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
        assert_eq!(pos.len(), m.positions.len());
        for k in 0..pos.len() {
            assert!(
                (Vec3::from(pos[k]) - m.positions[k]).abs().max_element()
                    <= 1e-6 * (1.0 + m.positions[k].abs().max_element())
            );
            assert!((Vec3::from(nrm[k]) - m.normals[k]).abs().max_element() <= 1e-6);
            assert!((Vec2::from(uv[k]) - m.uvs[k]).abs().max_element() <= 1e-7);
            let t = glam::Vec4::from(tan[k]);
            assert!((t - m.tangents[k]).abs().max_element() <= 1e-6);
            assert!(
                (t.truncate().length() - 1.0).abs() < 1e-5 && t.w.abs() == 1.0,
                "{file}: tangent {t}"
            );
            assert!(
                t.truncate().dot(Vec3::from(nrm[k])).abs() < 1e-4,
                "{file}: tangent not orthogonal to the normal"
            );
        }
        assert_eq!(idx, m.triangles.iter().flatten().copied().collect::<Vec<u32>>());
        // the normal map's texels, bit for bit
        let mat = prim.material();
        let tex = mat.normal_texture().expect("normalTexture");
        let img = &images[tex.texture().source().index()];
        assert_eq!(
            (img.width as usize, img.height as usize),
            (c.normal_map.width, c.normal_map.height)
        );
        assert_eq!(img.format, gltf::image::Format::R8G8B8);
        let expect: Vec<u8> = c
            .normal_map
            .data
            .iter()
            .flat_map(|n| drape::export::encode_normal(*n))
            .collect();
        assert_eq!(img.pixels, expect, "{file}: normal-map texels differ");
        // the scene's camera and lights came along
        assert_eq!(doc.cameras().count(), 1, "{file}");
        let extras = doc.as_json().extras.as_ref().expect("extras").get();
        assert!(
            extras.contains("\"units\":\"metre\"") && extras.contains("\"phong\""),
            "{file}: {extras}"
        );
    }
}

#[test]
fn the_normal_map_reproduces_drapes_shading_normals() {
    // what a glTF viewer computes from the file (interpolated TBN x decoded texel) against
    // drape's own shading normal, at texel centres covered by the mesh
    for (scene, dem_side_budget) in [
        (None, 1 << 20),
        (None, 20_000),
        (Some("suzanne.toml"), 1 << 20),
        (Some("torus.toml"), 1 << 20),
    ] {
        let p = prepared(scene, Flags::default());
        let opts = GltfOptions {
            max_vertices: dem_side_budget,
            max_texture_side: 1024,
        };
        let c = content(&p, &opts);
        let m = &c.mesh.mesh;
        let (w, h) = (c.normal_map.width, c.normal_map.height);
        let located = drape::surface::locate_uv_texels(m, w, h);
        let mut errs = Vec::new();
        for (k, loc) in located.iter().enumerate() {
            let Some((tri, bary)) = *loc else { continue };
            let uv = Vec2::new(((k % w) as f32 + 0.5) / w as f32, ((k / w) as f32 + 0.5) / h as f32);
            let Some(want) = drape::export::shading_normal(&p.surface, &p.stack, uv, Some((tri, bary))) else {
                continue;
            };
            let texel = drape::export::decode_normal(drape::export::encode_normal(c.normal_map.data[k]));
            let got = (drape::export::gltf_frame(m, tri, bary) * texel).normalize();
            errs.push(angle_deg(got, want));
        }
        let n = errs.len();
        let mean = errs.iter().sum::<f64>() / n as f64;
        let p99 = percentile(&mut errs, 0.99);
        let max = errs[n - 1];
        eprintln!(
            "{scene:?} (budget {dem_side_budget} vertices, stride {}): {n} texels, viewer normal vs drape: mean {mean:.3} deg, p99 {p99:.3}, max {max:.3}",
            c.mesh.stride
        );
        // 8-bit texels quantise a direction to about 0.45 degrees at worst
        assert!(p99 < 0.6 && mean < 0.3, "{scene:?}: mean {mean}, p99 {p99}");
    }
}

#[test]
fn large_dems_are_decimated_to_the_budget_and_keep_full_resolution_normals() {
    let p = prepared(None, Flags::default());
    let drape::surface::Source::HeightField(hf) = &p.surface.source else {
        panic!()
    };
    let (dw, dh) = (hf.width, hf.height);
    let tmp = tempfile::tempdir().unwrap();
    for budget in [5_000usize, 50_000, 1 << 20] {
        let c = content(
            &p,
            &GltfOptions {
                max_vertices: budget,
                max_texture_side: 4096,
            },
        );
        let r = write(&p, &c, &tmp.path().join(format!("d{budget}.glb"))).unwrap();
        eprintln!(
            "budget {budget}: {} vertices (stride {}), normal map {:?}, {:.1} MB",
            r.vertices,
            r.stride,
            r.texture,
            r.bytes as f64 / 1e6
        );
        assert!(r.vertices <= budget);
        assert!(
            r.vertices * 4 > budget.min(dw * dh),
            "decimated far more than needed: {}",
            r.vertices
        );
        assert!(
            r.texture.0 >= dw && r.texture.1 >= dh,
            "the normal map keeps the DEM's resolution"
        );
    }
}

/// Linear RGBA8 pixels of a PNG.
fn png(path: &Path) -> image::RgbaImage {
    image::open(path).unwrap().to_rgba8()
}

#[test]
fn three_js_in_chromium_renders_the_export_like_drape() {
    let Some(()) = node_tools(true) else { return };
    let tmp = tempfile::tempdir().unwrap();
    for (scene, size) in [(None, (256u32, 0u32)), (Some("suzanne.toml"), (256, 0))] {
        let out = tmp.path().join("model.glb");
        // three.js samples each pixel centre once: drape does too (fixed quality)
        let ov = Flags {
            size: Some(size),
            quality: Some(drape::pipeline::quality::Quality::Fixed),
            ..Flags::default()
        };
        let (mut p, _) = export(scene, ov, &GltfOptions::default(), &out);
        let (w, h) = (p.camera.width, p.camera.height);
        let run = |mode: &str, png_out: &Path| {
            let o = Command::new("node")
                .arg(repo().join("tests/gltf/render.mjs"))
                .args([
                    out.to_str().unwrap(),
                    &w.to_string(),
                    &h.to_string(),
                    mode,
                    png_out.to_str().unwrap(),
                ])
                .output()
                .unwrap();
            assert!(
                o.status.success(),
                "three.js render failed: {}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
            let info = String::from_utf8_lossy(&o.stdout).into_owned();
            assert!(
                info.contains("\"tangents\":1") && info.contains("\"lights\":2"),
                "{info}"
            );
            png(png_out)
        };
        let three_n = run("normal", &tmp.path().join("n.png"));
        let three_l = run("lit", &tmp.path().join("l.png"));
        assert_eq!((three_n.width(), three_n.height()), (w, h));
        // drape's own renders of the same view
        let lit = render(&p, Backend::Cpu);
        p.settings.output.aov = drape::image::Aov::Normal;
        let nrm = render(&p, Backend::Cpu);
        let cam = p.camera;
        let covered = |x: i64, y: i64| {
            (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    u >= 0 && v >= 0 && u < w as i64 && v < h as i64 && {
                        let k = (v as u32 * w + u as u32) as usize;
                        nrm.pixels[k].w == 1.0 && three_n.get_pixel(u as u32, v as u32)[3] == 255
                    }
                })
            })
        };
        let (mut errs, mut a, mut b) = (Vec::new(), Vec::new(), Vec::new());
        for y in 0..h {
            for x in 0..w {
                if !covered(x as i64, y as i64) {
                    continue;
                }
                let k = (y * w + x) as usize;
                let n = nrm.pixels[k].truncate();
                let view = Vec3::new(n.dot(cam.right), n.dot(cam.up), -n.dot(cam.forward));
                let t = three_n.get_pixel(x, y);
                let tv = Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) / 255.0 * 2.0 - 1.0;
                errs.push(angle_deg(view, tv.normalize()));
                // luminance: drape's Phong (sRGB-encoded as in its PNG) vs three.js' PBR
                let c = lit.pixels[k].truncate() / lit.pixels[k].w;
                let s = |v: f32| drape::colormap::linear_to_srgb(v.clamp(0.0, 1.0)) as f64;
                a.push(0.2126 * s(c.x) + 0.7152 * s(c.y) + 0.0722 * s(c.z));
                let l = three_l.get_pixel(x, y);
                b.push((0.2126 * l[0] as f64 + 0.7152 * l[1] as f64 + 0.0722 * l[2] as f64) / 255.0);
            }
        }
        let n = errs.len();
        let mean = errs.iter().sum::<f64>() / n as f64;
        let p99 = percentile(&mut errs, 0.99);
        let (ma, mb) = (a.iter().sum::<f64>() / n as f64, b.iter().sum::<f64>() / n as f64);
        let cov: f64 = a.iter().zip(&b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let r = cov
            / (a.iter().map(|x| (x - ma).powi(2)).sum::<f64>() * b.iter().map(|y| (y - mb).powi(2)).sum::<f64>())
                .sqrt();
        eprintln!(
            "{scene:?} {w} x {h}: three.js vs drape on {n} interior pixels: view-space normals mean {mean:.2} deg, p99 {p99:.2} deg; lit luminance correlation {r:.3} (mean {mb:.3} vs {ma:.3})"
        );
        assert!(n as u32 > w * h / 8, "too few pixels compared");
        // measured: mean 0.53 / 0.64 deg, p99 2.7 / 3.4 deg (8-bit map and 8-bit canvas)
        assert!(
            mean < 1.0 && p99 < 4.5,
            "{scene:?}: normals differ: mean {mean}, p99 {p99}"
        );
        // three.js' PBR is not Phong: the same light placement and a Lambertian diffuse
        // matched to kd * Ip give the same brightness and pattern (measured r 0.95 / 0.97)
        assert!(r > 0.9, "{scene:?}: lit images disagree: correlation {r}");
        assert!((ma - mb).abs() < 0.05, "{scene:?}: mean brightness {mb} vs drape {ma}");
    }
}
