//! `--quality`: on eight scenes the rules were not fitted to (a flat DEM with tiny spots,
//! a steep volcano seen straight down, a stair-stepped hill in whole metres, a cube whose
//! edges are creases, a real DEM seen at a grazing angle, real topography and bathymetry
//! under spots of 0.7 px, a smooth dome under spots of 50 px, a mesh in perspective), the
//! settings picked for draft and balanced meet their p99.9
//! normal-error budget against a reference (16 x 16 samples a pixel, 48 x 48 for the
//! cube; maps at 48 texels per sigma with truncation 6, the DEM at full resolution), or
//! say they cannot and meet the error they expect, and cost less than exact's. The data are continuous: data that jump
//! (aspect-derived sources where the ground is flat, steps) move their jumps with the map
//! grid, which no setting but the grid itself bounds (docs/design.md §15).

use std::path::Path;

use drape::image::Aov;
use drape::pipeline::quality::Quality;
use drape::pipeline::{prepare, Prepared};
use drape::scene::LoadedScene;
use drape::settings::Flags;

use crate::util::{angle_deg, repo};

fn scene_in(dir: &Path, name: &str, toml: &str) -> LoadedScene {
    let p = dir.join(name);
    std::fs::write(&p, toml).unwrap();
    LoadedScene::load(&p).unwrap()
}

/// The normals image of `scene` prepared with `ov` (normals AOV).
fn normals(scene: &LoadedScene, ov: &Flags) -> (Prepared, drape::image::Image) {
    let ov = Flags {
        aov: Some(Aov::Normal),
        ..ov.clone()
    };
    let p = prepare(scene, &ov).unwrap_or_else(|e| panic!("{e}"));
    let img = crate::util::render(&p, drape::render::Backend::Cpu);
    (p, img)
}

/// p99.9 angle between the two images' normals over the pixels whose 3 x 3
/// neighbourhood both images cover fully (silhouettes are coverage, not normals), of
/// which there must be more than `1 / min_share_inv` of the image.
fn p999_deg(a: &drape::image::Image, b: &drape::image::Image, min_share_inv: usize) -> f64 {
    let (w, h) = (a.width as usize, a.height as usize);
    assert_eq!((w, h), (b.width as usize, b.height as usize));
    let full = |img: &drape::image::Image, i: usize, j: usize| {
        (j.saturating_sub(1)..(j + 2).min(h))
            .all(|y| (i.saturating_sub(1)..(i + 2).min(w)).all(|x| img.pixels[y * w + x].w >= 1.0))
    };
    let mut d = Vec::new();
    for j in 0..h {
        for i in 0..w {
            if full(a, i, j) && full(b, i, j) {
                let (p, q) = (a.pixels[j * w + i], b.pixels[j * w + i]);
                d.push(angle_deg(p.truncate(), q.truncate()));
            }
        }
    }
    assert!(d.len() > w * h / min_share_inv, "too few pixels compared: {}", d.len());
    d.sort_by(f64::total_cmp);
    d[((d.len() - 1) as f64 * 0.999).round() as usize]
}

/// The normals image of `scene` with `base` at `n` x `n` samples a pixel (past the
/// flag's limit of 16 by setting the prepared render's options) with the DEM at full
/// resolution.
fn reference_normals(scene: &LoadedScene, base: &Flags, n: u32) -> drape::image::Image {
    let ov = Flags {
        aov: Some(Aov::Normal),
        supersample: Some(16),
        dem_level: Some(drape::raster::level::DemLevel::Level(0)),
        ..base.clone()
    };
    let mut p = prepare(scene, &ov).unwrap_or_else(|e| panic!("{e}"));
    p.settings.output.supersample.value = n;
    crate::util::render(&p, drape::render::Backend::Cpu)
}

/// An OBJ cube of side 2, each face `n` x `n` quads, without normals or UVs: its edges
/// are 90 degree creases once normals are generated.
fn subdivided_cube(n: usize) -> String {
    let mut obj = String::from("# subdivided cube\n");
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([-1.0, -1.0, 1.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]),
        ([1.0, -1.0, -1.0], [-2.0, 0.0, 0.0], [0.0, 2.0, 0.0]),
        ([1.0, -1.0, 1.0], [0.0, 0.0, -2.0], [0.0, 2.0, 0.0]),
        ([-1.0, -1.0, -1.0], [0.0, 0.0, 2.0], [0.0, 2.0, 0.0]),
        ([-1.0, 1.0, 1.0], [2.0, 0.0, 0.0], [0.0, 0.0, -2.0]),
        ([-1.0, -1.0, -1.0], [2.0, 0.0, 0.0], [0.0, 0.0, 2.0]),
    ];
    let mut base = 1;
    for (o, u, v) in faces {
        for j in 0..=n {
            for i in 0..=n {
                let (a, b) = (i as f32 / n as f32, j as f32 / n as f32);
                let p: Vec<String> = (0..3).map(|k| (o[k] + u[k] * a + v[k] * b).to_string()).collect();
                obj += &format!("v {}\n", p.join(" "));
            }
        }
        for j in 0..n {
            for i in 0..n {
                let a = base + j * (n + 1) + i;
                let (b, c, dd) = (a + 1, a + n + 2, a + n + 1);
                obj += &format!("f {a} {b} {c}\nf {a} {c} {dd}\n");
            }
        }
        base += (n + 1) * (n + 1);
    }
    obj
}

/// The `-v` line saying what the quality level picked.
fn plan_note(p: &Prepared) -> String {
    p.notes
        .iter()
        .find(|n| n.starts_with("quality"))
        .cloned()
        .unwrap_or_default()
}

/// `scene` with maps exact enough that only the sampling differs: 48 texels per sigma,
/// truncation 6.
fn with_exact_maps(scene: &LoadedScene) -> LoadedScene {
    let mut s = scene.clone();
    s.spec.perturbation.texels_per_sigma = Some(48.0);
    for l in s.spec.layers.iter_mut() {
        l.truncate = Some(6.0);
    }
    s
}

/// A temporary folder holding `flat.png`, a flat 64 x 64 DEM (grey level 9).
fn with_flat_png() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    image::GrayImage::from_pixel(64, 64, image::Luma([9]))
        .save(dir.path().join("flat.png"))
        .unwrap();
    dir
}

/// Samples shaded times map texels: what a setting costs, in proportion.
fn cost(p: &Prepared) -> f64 {
    let ss = p.options().supersample as f64;
    let texels: usize = p
        .stack
        .layers()
        .iter()
        .map(|l| l.perturbation.width * l.perturbation.height)
        .sum();
    (p.camera.width * p.camera.height) as f64 * ss * ss + texels as f64
}

#[test]
fn the_picked_settings_meet_their_budget_on_new_scenes_and_cost_less_than_exact() {
    let dir = with_flat_png();
    let d = dir.path();
    std::fs::write(d.join("cube.obj"), subdivided_cube(8)).unwrap();
    // a hill in whole metres, as SRTM gives it: terraces one metre high with cliffs
    // between them, under the default layers
    let mut asc = String::from("ncols 90\nnrows 70\nxllcorner 500000\nyllcorner 4000000\ncellsize 30\n");
    for j in 0..70 {
        let row: Vec<String> = (0..90)
            .map(|i| {
                let (x, y) = (i as f64 - 40.0, j as f64 - 30.0);
                let z = 300.0 + 140.0 * (-(x * x + 0.6 * y * y) / 900.0).exp() + 6.0 * (0.3 * x).sin();
                format!("{}", z.round())
            })
            .collect();
        asc += &(row.join(" ") + "\n");
    }
    std::fs::write(d.join("terraces.asc"), asc).unwrap();
    // a smooth dome under spots fifty pixels across
    let mut asc = String::from("ncols 100\nnrows 100\nxllcorner 0\nyllcorner 0\ncellsize 10\n");
    for j in 0..100 {
        let row: Vec<String> = (0..100)
            .map(|i| {
                let (x, y) = (i as f64 - 50.0, j as f64 - 45.0);
                format!("{:.3}", 80.0 * (-(x * x + y * y) / 1800.0).exp())
            })
            .collect();
        asc += &(row.join(" ") + "\n");
    }
    std::fs::write(d.join("dome.asc"), asc).unwrap();
    let volcano = repo().join("scenes/data/volcano.asc");
    let jacksboro = repo().join("scenes/data/jacksboro.tif");
    let topobathy = repo().join("scenes/data/topobathy.tif");
    let scenes = [
        (
            "flat DEM, tiny spots",
            scene_in(
                d,
                "flat.toml",
                "[surface]\ndem = \"flat.png\"\ncell_size = 1.0\n\
                 [[layers]]\nsource = \"gradient\"\nsigma = 1.1\n\
                 [[layers]]\nsource = \"radial\"\nsigma = 2.3\n[output]\nsize = [128, 0]\n",
            ),
        ),
        (
            "steep volcano, straight down",
            scene_in(
                d,
                "steep.toml",
                &format!(
                    "[surface]\ndem = {:?}\nexaggeration = 3.0\n\
                     [[layers]]\nsource = \"slope\"\nsigma = 25.0\nmap = {{ mode = \"percentile\", lo = 2, hi = 98 }}\n\
                     [[layers]]\nsource = \"elevation\"\nsigma = 9.0\nrelief = 3.0\n\
                     map = {{ mode = \"minmax\" }}\n[output]\nsize = [150, 0]\n",
                    volcano.display().to_string()
                ),
            ),
        ),
        (
            "stair-stepped hill, the default layers",
            scene_in(
                d,
                "terraces.toml",
                "[surface]\ndem = \"terraces.asc\"\n\
                 [[layers]]\nsource = \"slope\"\nsigma = 30.0\n\
                 [[layers]]\nsource = \"northness\"\nsigma = 11.4\nmap = { mode = \"fixed\", lo = -1, hi = 1, range = \"signed\" }\n\
                 [output]\nsize = [180, 0]\n",
            ),
        ),
        (
            "creased cube, perspective",
            scene_in(
                d,
                "cube.toml",
                "[surface]\nmesh = \"cube.obj\"\nprojection = \"box\"\ncrease_angle = 60\n\
                 [[layers]]\nsource = \"elevation\"\nsigma = 0.25\nmap = { mode = \"minmax\" }\n\
                 [camera]\nprojection = \"perspective\"\nazimuth = 35\nelevation = 30\n[output]\nsize = [200, 0]\n",
            ),
        ),
        (
            // a real 3-arcsecond DEM (a fault scarp) seen at a low, grazing angle
            "real fault DEM, grazing view",
            scene_in(
                d,
                "fault.toml",
                &format!(
                    "[surface]\ndem = {:?}\n\
                     [[layers]]\nsource = \"slope\"\nsigma = 700.0\n\
                     [[layers]]\nsource = \"elevation\"\nsigma = 260.0\nmap = {{ mode = \"minmax\" }}\n\
                     [camera]\nazimuth = 200\nelevation = 18\n[output]\nsize = [200, 0]\n",
                    jacksboro.display().to_string()
                ),
            ),
        ),
        (
            // real topography and bathymetry (negative data), spots of 0.7 px
            "real topobathy, spots of 0.7 px",
            scene_in(
                d,
                "bathy.toml",
                &format!(
                    "[surface]\ndem = {:?}\n\
                     [[layers]]\nsource = \"elevation\"\nsigma = 1300.0\nmap = {{ mode = \"minmax\", range = \"signed\" }}\n\
                     [[layers]]\nsource = \"slope\"\nsigma = 3100.0\n[output]\nsize = [240, 0]\n",
                    topobathy.display().to_string()
                ),
            ),
        ),
        (
            "smooth dome, spots of 50 px",
            scene_in(
                d,
                "dome.toml",
                "[surface]\ndem = \"dome.asc\"\n\
                 [[layers]]\nsource = \"elevation\"\nsigma = 250.0\nmap = { mode = \"minmax\" }\n\
                 [[layers]]\nsource = \"northness\"\nsigma = 110.0\nmap = { mode = \"fixed\", lo = -1, hi = 1, range = \"signed\" }\n\
                 [output]\nsize = [200, 0]\n",
            ),
        ),
        (
            "torus mesh, perspective",
            scene_in(
                d,
                "torus.toml",
                "[surface]\nshape = \"torus\"\n[[layers]]\nsource = \"gradient\"\nsigma = 0.04\n[output]\nsize = [140, 0]\n",
            ),
        ),
    ];
    for (name, scene) in &scenes {
        // the cube's creases need more samples than 16 x 16 can check
        let truth = reference_normals(
            &with_exact_maps(scene),
            &Flags::default(),
            if name.contains("cube") { 48 } else { 16 },
        );
        // exact's maps may pass perturbation.max_texels here: at the bound they reach,
        // which is what costs are compared with
        let (exact, _) = normals(
            scene,
            &Flags {
                quality: Some(Quality::Exact),
                best_effort: true,
                ..Flags::default()
            },
        );
        for q in [Quality::Draft, Quality::Balanced] {
            let (p, img) = normals(
                scene,
                &Flags {
                    quality: Some(q),
                    ..Flags::default()
                },
            );
            let plan = plan_note(&p);
            let err = p999_deg(&img, &truth, 5);
            eprintln!("{name}, {q:?}: p99.9 {err:.3} deg (budget {}); {plan}", q.budget_deg());
            // where the most samples cannot meet the budget (the cube's creases at 0.5
            // deg), the plan must say so, and its expected error must hold
            let expected: f64 = plan
                .split("expected p99.9 ")
                .nth(1)
                .and_then(|t| t.split(' ').next())
                .and_then(|t| t.parse().ok())
                .expect("the plan's expected error");
            let bound = if expected > q.budget_deg() && !plan.contains("spots under a pixel") {
                assert!(plan.contains("over budget"), "{plan}");
                expected
            } else {
                q.budget_deg()
            };
            assert!(err <= bound, "{name}, {q:?}: p99.9 {err:.3} deg over {bound}: {plan}");
            assert!(
                cost(&p) < cost(&exact),
                "{name}, {q:?} costs {} against exact's {}",
                cost(&p),
                cost(&exact)
            );
        }
    }
}

/// The sampling rule's spot size for meshes and views that are not straight down,
/// measured (run with `--ignored --nocapture`): p99.9 normal error against 16 x 16 samples
/// at N x N samples, the maps exact enough that only the sampling differs, beside the
/// rule's prediction at the median squeeze (`quality::SQUEEZED_SHARE`). The spot size a
/// scene behaves as is `2.8 px / N * (13.4 deg / measured)^(1 / 2.2)`. Fitted on the
/// bunny, the sphere, Suzanne, `scenes/torus.toml` and the volcano seen at 35 degrees;
/// `DRAPE_FIT_SCENES=a,b` (scene names or .toml paths) runs others. The torus of the test
/// above has other layers and size but the same geometry as `scenes/torus.toml`.
#[test]
#[ignore]
fn sampling_fit_for_meshes_and_oblique_views() {
    let mut scenes = Vec::new();
    let names: Vec<String> = std::env::var("DRAPE_FIT_SCENES")
        .map(|v| v.split(',').map(String::from).collect())
        .unwrap_or_else(|_| {
            ["bunny", "sphere", "suzanne", "torus", "volcano"]
                .map(String::from)
                .to_vec()
        });
    for name in names.iter().map(String::as_str) {
        let file = if name.ends_with(".toml") {
            std::path::PathBuf::from(name)
        } else {
            repo().join(format!("scenes/{name}.toml"))
        };
        let mut s = LoadedScene::load(&file).unwrap();
        if name == "volcano" {
            s.spec.camera.elevation = Some(35.0);
        }
        if let Ok(g) = std::env::var("DRAPE_FIT_GAIN") {
            let g: f32 = g.parse().expect("DRAPE_FIT_GAIN: a number");
            for l in s.spec.layers.iter_mut() {
                l.gain = Some(l.gain.unwrap_or(1.0) * g);
            }
        }
        scenes.push((name, s));
    }
    // DRAPE_FIT_REFERENCE=32: a finer reference, and N up to 16
    let reference: u32 = std::env::var("DRAPE_FIT_REFERENCE").map_or(16, |v| v.parse().expect("a number"));
    for (name, scene) in &scenes {
        let sc = with_exact_maps(scene);
        let at = |n: u32| Flags {
            supersample: Some(n),
            size: Some((200, 0)),
            quality: Some(Quality::Balanced),
            ..Flags::default()
        };
        let truth = if reference > 16 {
            reference_normals(&sc, &at(16), reference)
        } else {
            normals(&sc, &at(reference)).1
        };
        for n in [1u32, 2, 3, 4, 6, 8, 12, 16]
            .into_iter()
            .filter(|&n| 2 * n <= reference)
        {
            let (p, img) = normals(&sc, &at(n));
            let plan = plan_note(&p);
            // meshes such as the bunny cover less of a 200 px view than the DEMs above
            let err = p999_deg(&img, &truth, 10);
            eprintln!("{name} N={n}: measured {err:.3} deg | {plan}");
        }
    }
}

/// Spots a quarter of a pixel across, one sample a pixel: prefiltered to the pixel
/// (what `quality` plans on a plan view) they fade to nearly flat, where bare spots alias
/// into speckle whose normals swing tens of degrees from the pixel's mean.
#[test]
fn spots_under_a_pixel_fade_to_flat_instead_of_aliasing() {
    let dir = with_flat_png();
    let d = dir.path();
    // 64 m across 128 px: a sigma of 0.125 m is a quarter of a pixel
    let scene = with_exact_maps(&scene_in(
        d,
        "tiny.toml",
        "[surface]\ndem = \"flat.png\"\ncell_size = 1.0\n\
         [[layers]]\nsource = \"gradient\"\nsigma = 0.125\n[output]\nsize = [128, 0]\n",
    ));
    let at = |n: u32, q: Quality| Flags {
        supersample: Some(n),
        quality: Some(q),
        ..Flags::default()
    };
    let truth = normals(&scene, &at(16, Quality::Fixed)).1;
    let (p, img) = normals(&scene, &at(1, Quality::Balanced));
    assert!(
        plan_note(&p).contains("prefiltered to a sample's 0.5 footprint"),
        "{}",
        plan_note(&p)
    );
    let filtered = p999_deg(&img, &truth, 5);
    let bare = p999_deg(&normals(&scene, &at(1, Quality::Fixed)).1, &truth, 5);
    eprintln!("spots of 0.25 px, one sample: p99.9 {filtered:.2} deg prefiltered, {bare:.2} deg bare");
    assert!(filtered < 6.0 && bare > 20.0, "{filtered} vs {bare}");
}

/// Filtered normals lit as the bumps they stand for (Toksvig): spots of 0.35 to 2 px on a
/// flat DEM, one sample a pixel with the maps prefiltered to it, radiance against 16 x 16
/// samples of the bare spots. Lit at the filtered normal alone, a pixel's highlight is
/// that of the smoothed bumps: too sharp and too bright where spots are under a few
/// pixels. With the normals' spread (the maps' spread channel, `MapSettings::spread`),
/// the highlight widens and dims as the supersampled pixel's does, and the radiance
/// error halves from spots of half a pixel up to four, past which (a footprint under a
/// quarter sigma) the spread is not carried.
#[test]
fn filtered_normals_light_their_highlights_as_the_bumps_do() {
    let dir = with_flat_png();
    let d = dir.path();
    let mut rows = Vec::new();
    for sigma_px in [0.35f64, 0.5, 0.7, 1.0, 1.4, 2.0, 4.0, 6.0] {
        // 64 m across 128 px: a pixel is 0.5 m
        let toml = format!(
            "[surface]\ndem = \"flat.png\"\ncell_size = 1.0\n\
             [[layers]]\nsource = \"gradient\"\nsigma = {}\n[output]\nsize = [128, 0]\n",
            sigma_px * 0.5
        );
        let scene = with_exact_maps(&scene_in(d, "hl.toml", &toml));
        let at = |n: u32, q: Quality| Flags {
            supersample: Some(n),
            quality: Some(q),
            aov: Some(Aov::Shading),
            ..Flags::default()
        };
        let radiance = |flags: &Flags, spread: bool| {
            let mut settings = drape::settings::Settings::resolve(&scene, flags).unwrap();
            settings.maps.spread = spread;
            let p = drape::pipeline::build(settings).unwrap();
            crate::util::render(&p, drape::render::Backend::Cpu)
        };
        let truth = radiance(&at(16, Quality::Fixed), false);
        let rmse = |img: &drape::image::Image| {
            let (mut sum, mut n) = (0.0f64, 0usize);
            for (a, b) in img.pixels.iter().zip(&truth.pixels) {
                if a.w >= 1.0 && b.w >= 1.0 {
                    sum += (a.truncate() - b.truncate()).length_squared() as f64 / 3.0;
                    n += 1;
                }
            }
            (sum / n.max(1) as f64).sqrt()
        };
        let toksvig = rmse(&radiance(&at(1, Quality::Balanced), true));
        let plain = rmse(&radiance(&at(1, Quality::Balanced), false));
        rows.push((sigma_px, toksvig, plain));
    }
    for (sigma_px, toksvig, plain) in &rows {
        eprintln!("spots of {sigma_px} px, one sample: radiance RMSE {toksvig:.5} with the spread, {plain:.5} without");
    }
    // measured: 0.0158 vs 0.0191 at 0.35 px, then about half from 0.5 px up to 4 px
    // (a quarter sigma, SPREAD_MIN_FOOTPRINT); at 6 px it is not carried (the same
    // image), the error without it already a third of an 8-bit level
    for &(sigma_px, toksvig, plain) in &rows {
        if sigma_px > 4.0 {
            assert_eq!(toksvig, plain, "{sigma_px} px: spots of 6 samples carry no spread");
            assert!(plain < 0.0015, "{sigma_px} px: {plain}");
            continue;
        }
        let gain = if sigma_px < 0.5 { 0.95 } else { 0.6 };
        assert!(
            toksvig < gain * plain,
            "{sigma_px} px: {toksvig} with the spread vs {plain}"
        );
    }
}

/// The prefiltered sampling rule, measured (run with `--ignored --nocapture`): a flat DEM
/// seen straight down under one layer of spots from 0.2 to 8 px, p99.9 normal error
/// against 16 x 16 samples at N x N samples, with the maps prefiltered to a sample's
/// footprint (`quality balanced` with the samples given) beside the same samples of the
/// bare spots (`quality fixed`), maps exact enough that only the sampling differs.
#[test]
#[ignore]
fn prefiltered_sampling_fit() {
    let dir = with_flat_png();
    let d = dir.path();
    let sigmas: Vec<f64> = std::env::var("DRAPE_FIT_SIGMA_PX")
        .map(|v| v.split(',').map(|t| t.parse().expect("a number")).collect())
        .unwrap_or_else(|_| vec![0.2, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0, 8.0]);
    let source = std::env::var("DRAPE_FIT_SOURCE").unwrap_or_else(|_| "gradient".into());
    // DRAPE_FIT_DEFAULT=512: the embedded default terrain at that size instead (its DEM
    // at full resolution), with and without its layers
    if let Ok(side) = std::env::var("DRAPE_FIT_DEFAULT") {
        let side: u32 = side.parse().expect("a size");
        let scene = with_exact_maps(&LoadedScene::embedded_default());
        for layers in [true, false] {
            let at = |n: u32, q: Quality| Flags {
                supersample: Some(n),
                quality: Some(q),
                size: Some((side, 0)),
                no_layers: !layers,
                dem_level: Some(drape::raster::level::DemLevel::Level(0)),
                ..Flags::default()
            };
            let truth = normals(&scene, &at(16, Quality::Fixed)).1;
            let mut row = format!("default terrain at {side} px, layers {layers}:");
            for n in [1u32, 2, 3, 4] {
                let (p, img) = normals(&scene, &at(n, Quality::Balanced));
                let filtered = p999_deg(&img, &truth, 5);
                let bare = p999_deg(&normals(&scene, &at(n, Quality::Fixed)).1, &truth, 5);
                row += &format!(" N={n} {filtered:.3} (bare {bare:.3});");
                if n == 1 {
                    eprintln!("{}", plan_note(&p));
                }
            }
            eprintln!("{row}");
        }
        return;
    }
    // 64 m across 128 px: half a metre a pixel
    for sigma_px in sigmas {
        let scene = scene_in(
            d,
            "fit.toml",
            &format!(
                "[surface]\ndem = \"flat.png\"\ncell_size = 1.0\n\
                 [[layers]]\nsource = \"{source}\"\nsigma = {}\n[output]\nsize = [128, 0]\n",
                0.5 * sigma_px
            ),
        );
        let sc = with_exact_maps(&scene);
        let at = |n: u32, q: Quality| Flags {
            supersample: Some(n),
            quality: Some(q),
            ..Flags::default()
        };
        let truth = normals(&sc, &at(16, Quality::Fixed)).1;
        let mut row = format!("sigma {sigma_px:.2} px:");
        for n in [1u32, 2, 3, 4, 6] {
            let filtered = p999_deg(&normals(&sc, &at(n, Quality::Balanced)).1, &truth, 5);
            let bare = p999_deg(&normals(&sc, &at(n, Quality::Fixed)).1, &truth, 5);
            row += &format!(" N={n} {filtered:.3} (bare {bare:.3});");
        }
        eprintln!("{row}");
    }
}
