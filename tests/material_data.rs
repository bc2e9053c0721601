//! Every Phong parameter from data (issue 14, item 3): on a flat DEM seen straight down,
//! each of ka, kd, ks, n and Os driven by a gradient across the image must give, pixel by
//! pixel, Phong with that parameter at its data's value (the normal, view and lights are
//! known there), on the CPU and, where there is a GPU adapter, the GPU. The GPU/CPU
//! parity on `scenes/lighting_parameters.toml` is `gpu::gpu_matches_cpu_on_every_scene`.

use drape::pipeline::prepare;
use drape::render::Backend;
use drape::scene::{LoadedScene, SceneOrigin};
use drape::settings::Flags;
use glam::Vec3;

use crate::util::{gpu_context, render, repo};

/// A flat DEM, no layers, parameter `param` driven by `vary` (TOML lines), lit near the
/// view direction so that the highlight (ks, n, Os) shows on flat ground.
fn scene(param: &str, vary: &str) -> LoadedScene {
    scene_with(param, vary, "")
}

/// [`scene`] with more `[material]` lines.
fn scene_with(param: &str, vary: &str, material: &str) -> LoadedScene {
    let text = format!(
        "[surface]\ndem = {:?}\n[material]\nks = 0.4\nn = 20\n{material}\n[material.vary.{param}]\nsource = \"gradient\"\n{vary}\n[[lights.directional]]\ndirection = [0.1, 0.15, 1.0]\n[camera]\nprojection = \"orthographic\"\nazimuth = 180\nelevation = 90\n[legend]\nplace = \"none\"\n",
        repo().join("scenes/data/flat.png").display().to_string()
    );
    LoadedScene::parse(text, "vary.toml".into(), SceneOrigin::CommandLine).unwrap()
}

/// Sets a material's parameter to its value at data t.
type SetParameter = fn(f32, &mut drape::shade::Material);

#[test]
fn each_driven_parameter_shades_as_its_data_says() {
    let gpu = gpu_context("the data-driven parameters test");
    let cases: [(&str, &str, SetParameter); 7] = [
        ("ka", "range = [0.0, 0.6]", |t, m| m.ka = 0.6 * t),
        ("kd", "range = [0.9, 0.1]", |t, m| m.kd = 0.9 - 0.8 * t),
        ("ks", "range = [0.0, 1.0]", |t, m| m.ks = t),
        ("n", "range = [2, 200]", |t, m| m.n = 2.0 + 198.0 * t),
        ("os", "colormap = \"turbo\"", |t, m| {
            m.os = drape::colormap::ColorMap::named("turbo").unwrap().eval(t)
        }),
        // Cook–Torrance (the seed's Figure 2.25): roughness and F0 (copper to gold)
        ("roughness", "range = [0.05, 0.8]", |t, m| m.roughness = 0.05 + 0.75 * t),
        ("os", "colormap = \"copper_gold\"", |t, m| {
            m.os = drape::colormap::ColorMap::named("copper_gold").unwrap().eval(t)
        }),
    ];
    for (k, (param, vary, set)) in cases.into_iter().enumerate() {
        let brdf = if k >= 5 { "brdf = \"cook_torrance\"" } else { "" };
        let scene = scene_with(param, vary, brdf);
        let ov = Flags {
            size: Some((64, 64)),
            quality: Some(drape::model::Quality::Fixed),
            ..Flags::default()
        };
        let p = prepare(&scene, &ov).unwrap();
        let lighting = p.shading.lighting_world(&p.camera);
        let view = -p.camera.forward;
        let mut images = vec![("cpu", render(&p, Backend::Cpu))];
        if gpu.is_some() {
            images.push(("gpu", render(&p, Backend::Gpu)));
        }
        for (backend, img) in images {
            let mut worst = 0.0f32;
            let mut spread = (f32::INFINITY, f32::NEG_INFINITY);
            let extent = p.surface.uv_extent;
            for j in 0..img.height {
                for i in 0..img.width {
                    // the pixel's u: a heightfield is centred on the origin, u = 0 at x = -extent/2
                    let ray = p.camera.ray(glam::Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
                    let (u, v) = (ray.origin.x / extent.x + 0.5, ray.origin.z / extent.y + 0.5);
                    // away from the edges, where the data's grid clamps
                    if !(0.05..0.95).contains(&u) || !(0.05..0.95).contains(&v) {
                        continue;
                    }
                    // the gradient is -1..1 across u; t = (F + 1) / 2 = u
                    let t = u;
                    let mut m = p.shading.material;
                    set(t, &mut m);
                    let want = drape::shade::shade_brdf(Vec3::Y, view, m.od, &m, &lighting);
                    let got = img.pixels[(j * img.width + i) as usize].truncate();
                    worst = worst.max((got - want).abs().max_element());
                    spread = (spread.0.min(got.x), spread.1.max(got.x));
                }
            }
            eprintln!(
                "{param} on {backend}: worst {worst:.2e} (linear), red {:.3}..{:.3}",
                spread.0, spread.1
            );
            assert!(
                worst < 2e-3,
                "{param} on {backend}: {worst} from Phong at the data's value"
            );
            assert!(
                spread.1 - spread.0 > 0.01,
                "{param} on {backend}: the data must change the image"
            );
        }
    }
}

#[test]
fn driven_parameters_are_checked_where_they_enter() {
    let bad = [
        ("ks", "range = [0.0, 1.5]", "within 0..1"),
        ("n", "range = [-1, 10]", "exponent"),
        ("n", "range = [1, nan]", "exponent"),
        ("ks", "colormap = \"turbo\"", "not colormap"),
        ("os", "range = [0, 1]", "not range"),
        ("kd", "", "give range"),
    ];
    for (param, vary, why) in bad {
        let err = prepare(&scene(param, vary), &Flags::default())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("vary.toml") && err.contains(why), "{param} {vary}: {err}");
    }
    let ct = "brdf = \"cook_torrance\"";
    for (param, vary, material, why) in [
        ("n", "range = [1, 10]", ct, "drive roughness instead"),
        ("roughness", "range = [0.1, 0.5]", "", "Phong has no roughness"),
        ("roughness", "range = [0.0, 0.5]", ct, "0 < m <= 1"),
        (
            "ks",
            "range = [0, 1]",
            "roughness = 0.3",
            "roughness is Cook–Torrance's",
        ),
        (
            "ks",
            "range = [0, 1]",
            "brdf = \"cook_torrance\"\nroughness = 2.0",
            "0 < m <= 1",
        ),
    ] {
        let err = prepare(&scene_with(param, vary, material), &Flags::default())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("vary.toml") && err.contains(why),
            "{param} {vary} {material}: {err}"
        );
    }
    let text = "[surface]\nshape = \"sphere\"\n[material.vary.od]\nsource = \"gradient\"\n";
    let err = LoadedScene::parse(text.into(), "vary.toml".into(), SceneOrigin::CommandLine)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains("od"), "od is material.color's: {err}");
}
