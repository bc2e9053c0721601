//! The CPU renderer through the whole pipeline: a flat plane against hand-computed Phong,
//! holes, no NaN, the sRGB encoding of PNG output.

use std::path::Path;

use drape::pipeline::prepare;
use drape::scene::LoadedScene;
use drape::settings::Flags;

fn scene_in(dir: &Path, toml: &str) -> LoadedScene {
    let p = dir.join("scene.toml");
    std::fs::write(&p, toml).unwrap();
    LoadedScene::load(&p).unwrap()
}

fn flat_png(dir: &Path, name: &str, w: u32, h: u32) {
    image::GrayImage::from_pixel(w, h, image::Luma([7]))
        .save(dir.join(name))
        .unwrap();
}

fn render_scene(scene: &LoadedScene, ov: &Flags) -> drape::image::Image {
    let p = prepare(scene, ov).unwrap_or_else(|e| panic!("{e}"));
    crate::util::render(&p, drape::render::Backend::Cpu)
}

#[test]
fn flat_plane_without_layers_is_uniform_and_matches_hand_computed_phong() {
    let dir = tempfile::tempdir().unwrap();
    flat_png(dir.path(), "flat.png", 32, 24);
    let scene = scene_in(
        dir.path(),
        "[surface]\ndem = \"flat.png\"\ncell_size = 2.0\n[output]\nsize = [96, 0]\n",
    );
    let img = render_scene(&scene, &Flags::default());
    // the plan view frames the raster's cell edges: 64 x 48 m, so 96 pixels wide gives
    // 72 rows, 1.5 pixels a cell
    assert_eq!((img.width, img.height), (96, 72));
    // Plan view: N = V = +Y; lights (0,1,1) and (1,0,1) in view space are 45 degrees off N,
    // so N.L = 1/sqrt2 and R.V = 1/sqrt2 for both. Defaults: Ia = 1, ka = 0.15, kd = 0.7,
    // ks = 0.3, Od = 0.7, Os = 1, Ip = 0.55, n = 50.
    let c = std::f32::consts::FRAC_1_SQRT_2;
    let expect = 0.15 * 0.7 + 2.0 * 0.55 * (0.7 * 0.7 * c + 0.3 * c.powi(50));
    let mut covered = 0;
    for p in &img.pixels {
        if p.w == 1.0 {
            covered += 1;
            for ch in [p.x, p.y, p.z] {
                assert!((ch - expect).abs() < 2e-6, "pixel {ch} vs {expect}");
            }
        } else {
            assert_eq!(*p, glam::Vec4::ZERO, "background is transparent black");
        }
    }
    assert!(covered > 88 * 64, "the plane fills the framed view ({covered} pixels)");
}

#[test]
fn layers_vary_the_image_and_never_produce_nan() {
    let dir = tempfile::tempdir().unwrap();
    flat_png(dir.path(), "flat.png", 40, 40);
    let scene = scene_in(
        dir.path(),
        "[surface]\ndem = \"flat.png\"\n[[layers]]\nsource = \"gradient\"\nsigma = 1.5\n[[layers]]\nsource = \"radial\"\nsigma = 0.6\n[output]\nsize = [80, 80]\nsupersample = 2\n",
    );
    let img = render_scene(&scene, &Flags::default());
    assert!(img.pixels.iter().all(|p| p.is_finite()));
    let lit: Vec<f32> = img.pixels.iter().filter(|p| p.w == 1.0).map(|p| p.x).collect();
    let (lo, hi) = lit.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(hi - lo > 0.1, "bumps change the shading: {lo}..{hi}");
}

#[test]
fn holes_render_as_background_and_shading_stays_finite() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("ncols 30\nnrows 20\nxllcorner 0\nyllcorner 0\ncellsize 5\nNODATA_value -9999\n");
    for j in 0..20 {
        for i in 0..30 {
            let v = if (10..20).contains(&i) && (5..15).contains(&j) {
                -9999.0
            } else {
                (i as f64 * 0.3).sin() * 4.0 + j as f64
            };
            text.push_str(&format!("{v} "));
        }
        text.push('\n');
    }
    std::fs::write(dir.path().join("holes.asc"), text).unwrap();
    let scene = scene_in(
        dir.path(),
        "[surface]\ndem = \"holes.asc\"\n[[layers]]\nsource = \"slope\"\nsigma = 4\n[[layers]]\nsource = \"aspect\"\nsigma = 9\n[output]\nsize = [120, 0]\n",
    );
    let img = render_scene(&scene, &Flags::default());
    assert!(img.pixels.iter().all(|p| p.is_finite()));
    // the middle of the hole is background
    let (w, h) = (img.width as usize, img.height as usize);
    assert_eq!(img.pixels[(h / 2) * w + w / 2].w, 0.0);
    // and the terrain around it is not
    assert_eq!(img.pixels[(h / 8) * w + w / 8].w, 1.0);
}

#[test]
fn png_output_is_srgb_encoded_and_exr_linear() {
    let dir = tempfile::tempdir().unwrap();
    flat_png(dir.path(), "flat.png", 16, 16);
    let scene = scene_in(dir.path(), "[surface]\ndem = \"flat.png\"\n[output]\nsize = [32, 32]\n");
    let p = prepare(&scene, &Flags::default()).unwrap();
    let img = render_scene(&scene, &Flags::default());
    let png = dir.path().join("o.png");
    let exr = dir.path().join("o.exr");
    drape::output::write_image(&img, p.options().aov, &png).unwrap();
    drape::output::write_image(&img, p.options().aov, &exr).unwrap();
    let lin = img.pixels[16 * 32 + 16].x;
    let srgb = drape::colormap::linear_to_srgb(lin);
    let back = image::open(&png).unwrap().to_rgba8();
    assert_eq!(back.get_pixel(16, 16)[0], (srgb * 255.0).round() as u8);
    assert_eq!(back.get_pixel(0, 0)[3], 0, "background transparent");
    let e = image::open(&exr).unwrap().to_rgba32f();
    assert!((e.get_pixel(16, 16)[0] - lin).abs() < 1e-6);
    assert_eq!(e.get_pixel(0, 0)[3], 0.0, "background flagged alpha 0");
}
