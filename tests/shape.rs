//! Shape analysis (docs/design.md §6): both estimators on analytic normal fields, Gaussian
//! bumps (seed Figures 2.27, 2.28), flats and umbilics, a data step, noise, and
//! scikit-image's shape index on a real DEM.

use drape::grid::Grid;
use drape::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use drape::shape::{analyse, Estimator, NormalField, ShapeMaps, ShapeParams, Walk};
use drape::spots::{SpotArray, SpotParams};
use glam::{Vec2, Vec3};

/// The estimators under test, 16 directions: the seed's forward walk, the centred walk,
/// the shape operator.
const ESTIMATORS: [Variant; 3] = [Variant::Forward, Variant::Central, Variant::ShapeOperator];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Variant {
    Forward,
    Central,
    ShapeOperator,
}

fn params(v: Variant) -> ShapeParams {
    let (estimator, walk) = match v {
        Variant::Forward => (Estimator::Walking, Walk::Forward),
        Variant::Central => (Estimator::Walking, Walk::Central),
        Variant::ShapeOperator => (Estimator::ShapeOperator, Walk::Forward),
    };
    ShapeParams {
        estimator,
        walk,
        directions: 16,
        ..ShapeParams::default()
    }
}

/// The analytic check field: curvatures (ka, kb) rotated phi, 61 x 61 texels of 0.005.
fn quadric(ka: f32, kb: f32, phi_deg: f32) -> NormalField {
    NormalField::quadric(ka, kb, phi_deg, 61, 0.005)
}

/// Values of the interior texels (two texels away from the edge).
fn interior(maps: &ShapeMaps, values: &[f32]) -> Vec<f32> {
    let mut v = Vec::new();
    for j in 2..maps.height - 2 {
        for i in 2..maps.width - 2 {
            v.push(values[j * maps.width + i]);
        }
    }
    v
}

fn max_abs_err(values: &[f32], truth: f32) -> f32 {
    values.iter().map(|v| (v - truth).abs()).fold(0.0, f32::max)
}

#[test]
fn analytic_surfaces_give_their_shape_index_and_curvedness() {
    // (name, k_a, k_b, S, C) with R = 1: C = (2/pi) ln(rms curvature)
    let c_of = |k1: f32, k2: f32| std::f32::consts::FRAC_2_PI * (0.5 * (k1 * k1 + k2 * k2)).sqrt().ln();
    let cases = [
        ("sphere cap", 1.0, 1.0, 1.0),
        ("cup", -1.0, -1.0, -1.0),
        ("cylinder", 1.0, 0.0, 0.5),
        ("saddle", 1.0, -1.0, 0.0),
        ("trough", 0.0, -1.0, -0.5),
    ];
    for est in ESTIMATORS {
        for (name, ka, kb, s_true) in cases {
            let c_true = c_of(ka, kb);
            let mut worst = (0.0f32, 0.0f32);
            for phi in [0.0, 7.0, 11.25, 30.0, 45.0] {
                let maps = analyse(&quadric(ka, kb, phi), &params(est));
                let s = interior(&maps, &maps.shape_index);
                let c = interior(&maps, &maps.curvedness);
                assert!(s.iter().all(|v| v.is_finite()), "{name} {est:?}: non-finite S");
                worst.0 = worst.0.max(max_abs_err(&s, s_true));
                worst.1 = worst.1.max(max_abs_err(&c, c_true));
            }
            println!(
                "{est:?} {name}: max |S error| {:.4}, max |C error| {:.4} over 5 rotations",
                worst.0, worst.1
            );
            // walking: 16 directions sample kappa(theta) every 22.5 degrees (period 180), so a
            // principal direction is missed by up to 11.25 degrees: S error up to 0.026
            let (s_bound, c_bound) = match est {
                Variant::Forward | Variant::Central => (0.03, 0.06),
                Variant::ShapeOperator => (1e-3, 1e-3),
            };
            assert!(worst.0 <= s_bound, "{est:?} {name}: S error {} > {s_bound}", worst.0);
            assert!(worst.1 <= c_bound, "{est:?} {name}: C error {} > {c_bound}", worst.1);
        }
    }
}

/// One layer of spots (sigma 1, `spacing` sigmas apart, no jitter) over a square of
/// `extent` world units, `texels` a side, modulated by `data(u, v)`.
fn layer(spacing: f64, jitter: f64, extent: f32, texels: usize, data: impl Fn(f32, f32) -> f32) -> LayerStack {
    seeded_layer(1, spacing, jitter, extent, texels, data)
}

/// [`layer`] with the placement seed `seed`.
fn seeded_layer(
    seed: u64,
    spacing: f64,
    jitter: f64,
    extent: f32,
    texels: usize,
    data: impl Fn(f32, f32) -> f32,
) -> LayerStack {
    let sp = SpotParams {
        spacing,
        jitter,
        seed,
        ..SpotParams::with_sigma(1.0)
    };
    let spots = SpotArray::new(sp, Vec2::splat(extent)).unwrap();
    let perturbation = perturbation_map(&spots, texels, texels, Derivative::Analytic);
    let modulation = Grid::from_fn(texels, texels, |i, j| {
        data((i as f32 + 0.5) / texels as f32, (j as f32 + 0.5) / texels as f32)
    });
    LayerStack::new(vec![LayerMaps {
        name: "l".into(),
        sigma: 1.0,
        gain: 1.0,
        perturbation,
        modulation,
        spread: None,
    }])
    .unwrap()
}

fn field_of(stack: &LayerStack, texels: usize, extent: f32) -> NormalField {
    NormalField::of_layers(stack, texels, texels, Vec2::splat(extent))
}

fn fraction(values: &[f32], pred: impl Fn(f32) -> bool) -> f64 {
    let n = values.iter().filter(|v| !v.is_nan()).count().max(1);
    values.iter().filter(|v| !v.is_nan() && pred(**v)).count() as f64 / n as f64
}

#[test]
fn flats_and_exact_umbilics_give_the_stated_values() {
    for est in ESTIMATORS {
        // a flat field: S NaN, C -inf, everywhere (edges included)
        let maps = analyse(&NormalField::planar(20, 20, 1.0, |_| Vec3::Z), &params(est));
        assert!(
            maps.shape_index.iter().all(|s| s.is_nan()),
            "{est:?}: flat S must be NaN"
        );
        assert!(
            maps.curvedness.iter().all(|c| *c == f32::NEG_INFINITY),
            "{est:?}: flat C must be -inf"
        );
        // zero data on a bump layer is flat too (DDS: zero data, no bumps)
        let stack = layer(4.0, 0.5, 16.0, 64, |_, _| 0.0);
        let maps = analyse(&field_of(&stack, 64, 16.0), &params(est));
        assert!(
            maps.curvedness.iter().all(|c| *c == f32::NEG_INFINITY),
            "{est:?}: zero data must be flat"
        );
        // a tilted plane (constant normal, not +z) is flat as well
        let n = Vec3::new(0.3, -0.2, 0.9).normalize();
        let maps = analyse(&NormalField::planar(20, 20, 1.0, |_| n), &params(est));
        assert!(
            maps.shape_index.iter().all(|s| s.is_nan()),
            "{est:?}: tilted plane S must be NaN"
        );
        // umbilics: a sphere's normals give +1, a cup's -1, to float precision, never NaN
        for (k, s_true) in [(1.0f32, 1.0f32), (-1.0, -1.0), (4.0, 1.0), (-0.01, -1.0)] {
            let maps = analyse(&quadric(k, k, 0.0), &params(est));
            let s = interior(&maps, &maps.shape_index);
            let err = max_abs_err(&s, s_true);
            // the forward walk's first-order bias shows at k = 4 (0.2 rad per texel): 0.004
            assert!(err < 5e-3, "{est:?}: umbilic k = {k}: S error {err}");
        }
    }
    // off the surface both are NaN
    let mut f = NormalField::planar(10, 10, 1.0, |p| Vec3::new(0.1 * p.x, 0.1 * p.y, 1.0));
    f.normals[55] = Vec3::NAN;
    f.positions[55] = Vec3::NAN;
    let maps = analyse(&f, &ShapeParams::default());
    assert!(maps.shape_index[55].is_nan() && maps.curvedness[55].is_nan());
    assert!(
        maps.shape_index[0].is_finite(),
        "a corner is still analysed (one-sided)"
    );
}

#[test]
fn one_gaussian_bump_is_convex_with_no_concave_ring_but_overlapping_bumps_make_one() {
    for est in ESTIMATORS {
        // one isolated spot (spacing = whole extent), 8 texels per sigma
        let single = layer(24.0, 0.0, 24.0, 192, |_, _| 1.0);
        let maps = analyse(&field_of(&single, 192, 24.0), &params(est));
        let centre = maps.shape_index[96 * 192 + 96];
        let min_s = maps
            .shape_index
            .iter()
            .copied()
            .filter(|s| s.is_finite())
            .fold(1.0, f32::min);
        println!("{est:?} single bump: S at the centre {centre:.3}, minimum S {min_s:.3}");
        // Koenderink's "cap" class is S > 7/8; the forward walk's first-order bias gives
        // 0.906 here (8 texels per sigma), the centred walk and the shape operator 0.98
        assert!(centre > 0.875, "{est:?}: the top of a bump is a cap, S = {centre}");
        // on one Gaussian the flank is a saddle that tends to S = -0.5 far out, never below
        assert!(
            min_s > -0.55,
            "{est:?}: a single bump has no concave region (min S {min_s})"
        );
        // spots 2.5 sigma apart overlap: concave cups appear between them (Figure 2.28)
        let field = layer(2.5, 0.0, 20.0, 160, |_, _| 1.0);
        let maps = analyse(&field_of(&field, 160, 20.0), &params(est));
        let concave = fraction(&maps.shape_index, |s| s < -0.5);
        let convex = fraction(&maps.shape_index, |s| s > 0.5);
        println!(
            "{est:?} overlapping bumps: {:.1} % concave, {:.1} % convex",
            100.0 * concave,
            100.0 * convex
        );
        assert!(
            concave > 0.05,
            "{est:?}: overlapping bumps must give concave regions ({concave})"
        );
        assert!(convex > 0.1, "{est:?}: and convex tops ({convex})");
    }
}

/// Deterministic standard normal noise per texel (splitmix64 + Box-Muller).
fn gauss(i: usize, j: usize, seed: u64) -> f32 {
    drape::spots::normal_deviate(seed ^ (((i as u64) << 32) | j as u64)) as f32
}

#[test]
fn a_sharp_data_step_is_marked_in_the_shape_index() {
    // the seed's SEM boundaries: data 0.25 left of u = 0.5, 1.0 right of it
    let (n, extent) = (256, 32.0);
    // pooled over 8 placements: one placement's 64 spots may happen to sit on the step
    // or beside it, which moves these fractions by +-10 points
    let stacks: Vec<LayerStack> = (1..=8)
        .map(|seed| seeded_layer(seed, 4.0, 0.5, extent, n, |u, _| if u < 0.5 { 0.25 } else { 1.0 }))
        .collect();
    for est in ESTIMATORS {
        let (mut on, mut off) = (Vec::new(), Vec::new());
        let (mut c_on, mut c_off) = (Vec::new(), Vec::new());
        for stack in &stacks {
            let maps = analyse(&field_of(stack, n, extent), &params(est));
            for j in 0..n {
                for i in 0..n {
                    let k = j * n + i;
                    let s = maps.shape_index[k];
                    if s.is_nan() {
                        continue;
                    }
                    // texels 127 and 128 straddle the step; "away" is more than 2 sigma from it
                    if i == 127 || i == 128 {
                        on.push(s);
                        c_on.push(maps.curvedness[k]);
                    } else if (i as f32 - 127.5).abs() > 16.0 {
                        off.push(s);
                        c_off.push(maps.curvedness[k]);
                    }
                }
            }
        }
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        let frac = |v: &[f32], f: &dyn Fn(f32) -> bool| v.iter().filter(|x| f(**x)).count() as f32 / v.len() as f32;
        let umbilic_like = |x: f32| x.abs() > 0.5; // cap, dome, cup, trough
        let ridge_or_rut = |x: f32| (x.abs() - 0.5).abs() < 0.125; // Koenderink's ridge/rut classes
        let (u_on, u_off) = (frac(&on, &umbilic_like), frac(&off, &umbilic_like));
        let (r_on, r_off) = (frac(&on, &ridge_or_rut), frac(&off, &ridge_or_rut));
        let (c_on, c_off) = (mean(&c_on), mean(&c_off));
        println!(
            "{est:?} step: |S| > 0.5 on the step {:.1} % vs away {:.1} %; ridge/rut (|S| in 0.5 +- 0.125) {:.1} % vs {:.1} %; mean C {c_on:.3} vs {c_off:.3}",
            100.0 * u_on, 100.0 * u_off, 100.0 * r_on, 100.0 * r_off
        );
        // across the step the normal jumps: one principal curvature dominates, so the walk
        // sees ridges and ruts (|S| near 0.5) where caps and cups were, and much more curvedness
        // (the seed's forward walk also clears caps and cups off the step; the centred walk
        // and the shape operator straddle it and keep them: reported, not asserted)
        if est == Variant::Forward {
            assert!(
                u_off - u_on > 0.15,
                "{est:?}: caps/cups on the step {u_on} vs away {u_off}"
            );
        }
        assert!(
            r_on - r_off > 0.1,
            "{est:?}: ridges/ruts on the step {r_on} vs away {r_off}"
        );
        assert!(c_on - c_off > 0.5, "{est:?}: C on the step {c_on} vs away {c_off}");
    }
}

#[test]
fn noise_on_the_data_moves_the_walking_estimate_less_than_a_stated_error() {
    let (n, extent) = (192, 24.0);
    let clean = layer(4.0, 0.5, extent, n, |_, _| 1.0);
    let mut report = Vec::new();
    for est in ESTIMATORS {
        let p = params(est);
        let s0 = analyse(&field_of(&clean, n, extent), &p).shape_index;
        for noise in [0.01f32, 0.05, 0.1, 0.2] {
            let noisy = layer(4.0, 0.5, extent, n, |u, v| {
                let (i, j) = ((u * n as f32) as usize, (v * n as f32) as usize);
                1.0 + noise * gauss(i, j, 7)
            });
            let s1 = analyse(&field_of(&noisy, n, extent), &p).shape_index;
            let errs: Vec<f32> = s0
                .iter()
                .zip(&s1)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (a - b).abs())
                .collect();
            let mean = errs.iter().sum::<f32>() / errs.len() as f32;
            let within = errs.iter().filter(|e| **e <= 0.1).count() as f32 / errs.len() as f32;
            println!(
                "{est:?} noise {noise}: mean |S - S_clean| {mean:.4}, {:.1} % within 0.1",
                100.0 * within
            );
            report.push((est, noise, mean, within));
        }
    }
    // stated bounds at 5 % noise (per texel, the worst frequency): the seed's forward walk
    // moves by 0.076 on average, the centred walk 0.047; the shape operator (0.064) is
    // reported, not bounded: it is no worse than the forward walk on this field
    for (est, noise, mean, _) in &report {
        let bound = match est {
            Variant::Forward => 0.1,
            Variant::Central => 0.06,
            Variant::ShapeOperator => continue,
        };
        if *noise == 0.05 {
            assert!(*mean < bound, "{est:?} at noise {noise}: mean S error {mean} > {bound}");
        }
        if *noise == 0.01 {
            assert!(*mean < bound / 4.0, "{est:?} at noise {noise}: mean S error {mean}");
        }
    }
}

/// The Python with scikit-image: `DRAPE_PYTHON`, else `tests/shape/.venv`, which is made
/// here from `tests/shape/requirements.txt` on first use when python3 can (so the README's
/// test command sets it up); `None` when that fails.
fn skimage_python() -> Option<std::path::PathBuf> {
    if let Some(p) = std::env::var_os("DRAPE_PYTHON") {
        return Some(p.into());
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/shape");
    let venv = dir.join(".venv/bin/python");
    let works = |py: &std::path::Path| {
        std::process::Command::new(py)
            .args(["-c", "import skimage"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if works(&venv) {
        return Some(venv);
    }
    eprintln!("setting up tests/shape/.venv (numpy, scikit-image) for the scikit-image comparison");
    let made = std::process::Command::new("python3")
        .args(["-m", "venv"])
        .arg(dir.join(".venv"))
        .status()
        .is_ok_and(|s| s.success())
        && std::process::Command::new(dir.join(".venv/bin/pip"))
            .args(["install", "-q", "--disable-pip-version-check", "-r"])
            .arg(dir.join("requirements.txt"))
            .status()
            .is_ok_and(|s| s.success());
    (made && works(&venv)).then_some(venv)
}

#[test]
fn shape_index_agrees_with_scikit_image_on_a_real_dem() {
    let Some(python) = skimage_python() else {
        let msg = "no Python with scikit-image (set DRAPE_PYTHON or run: python3 -m venv tests/shape/.venv && \
                   tests/shape/.venv/bin/pip install -r tests/shape/requirements.txt)";
        crate::util::skip("SKIMAGE", msg);
        return;
    };
    // Maunga Whau (R's volcano, 10 m cells): a smooth real DEM
    let dem = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/data/volcano.asc");
    let ov = drape::settings::Flags {
        dem: Some(dem),
        no_layers: true,
        ..Default::default()
    };
    let p = drape::pipeline::prepare(&drape::scene::LoadedScene::empty("volcano"), &ov).unwrap();
    let drape::surface::Source::HeightField(hf) = &p.surface.source else {
        panic!("a DEM gives a heightfield")
    };
    let (w, h) = (hf.width, hf.height);
    let dir = tempfile::tempdir().unwrap();
    let (src, dst, smooth) = (
        dir.path().join("z.f32"),
        dir.path().join("s.f32"),
        dir.path().join("zs.f32"),
    );
    let bytes: Vec<u8> = hf.elevation.iter().flat_map(|z| z.to_le_bytes()).collect();
    std::fs::write(&src, bytes).unwrap();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/shape/skimage_shape_index.py");
    // sigma 1 texel: the least smoothing scikit-image's Hessian-of-Gaussian allows without
    // aliasing; drape differentiates the unsmoothed DEM
    let out = std::process::Command::new(&python)
        .arg(&script)
        .args([
            src.to_str().unwrap(),
            &w.to_string(),
            &h.to_string(),
            "1.0",
            dst.to_str().unwrap(),
            smooth.to_str().unwrap(),
        ])
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "scikit-image script failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |p: &std::path::Path| -> Vec<f32> {
        std::fs::read(p)
            .unwrap()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    let (sk, smoothed) = (read(&dst), read(&smooth));
    assert_eq!((sk.len(), smoothed.len()), (w * h, w * h));
    // drape on the DEM as it is, and on the same Gaussian-smoothed heights scikit-image
    // differentiates (so the comparison is of the curvature estimates, not the smoothing)
    let smooth_surface = drape::surface::Surface::from_heightfield(
        drape::surface::HeightField::new(w, h, smoothed, hf.dx, hf.dy, hf.exaggeration, None),
        4096,
    );
    let mut results = Vec::new();
    for variant in ESTIMATORS {
        for (input, surface) in [("raw", &p.surface), ("smoothed", &smooth_surface)] {
            let maps = drape::shape::analyse_surface(surface, &p.stack, &params(variant), 4096);
            assert_eq!((maps.width, maps.height), (w, h), "the analysis grid is the DEM's");
            results.push((variant, input, maps));
        }
    }
    for (variant, input, maps) in &results {
        // compare away from flats and the DEM's one-texel border (skimage pads there)
        let mut pairs = Vec::new();
        for j in 2..h - 2 {
            for i in 2..w - 2 {
                let k = j * w + i;
                let (a, b) = (maps.shape_index[k], sk[k]);
                if a.is_finite() && b.is_finite() && maps.curvedness[k].is_finite() {
                    pairs.push((a as f64, b as f64));
                }
            }
        }
        let n = pairs.len() as f64;
        let within = pairs.iter().filter(|(a, b)| (a - b).abs() <= 0.1).count() as f64 / n;
        let (ma, mb) = (
            pairs.iter().map(|p| p.0).sum::<f64>() / n,
            pairs.iter().map(|p| p.1).sum::<f64>() / n,
        );
        let cov = pairs.iter().map(|(a, b)| (a - ma) * (b - mb)).sum::<f64>();
        let va = pairs.iter().map(|(a, _)| (a - ma) * (a - ma)).sum::<f64>();
        let vb = pairs.iter().map(|(_, b)| (b - mb) * (b - mb)).sum::<f64>();
        let r = cov / (va * vb).sqrt();
        println!(
            "{variant:?} on the {input} DEM vs skimage.feature.shape_index (sigma 1) on volcano.asc: {} texels, correlation {r:.3}, {:.1} % within 0.1",
            pairs.len(),
            100.0 * within
        );
        results_check(*variant, input, r, within);
    }
}

/// Stated agreement with scikit-image (measured: smoothed r 0.968 / 0.995 / 0.999 and
/// 64 / 95 / 99.7 % within 0.1 for forward walk / centred walk / shape operator; raw DEM,
/// integer metres, r 0.83 / 0.88 / 0.79).
fn results_check(variant: Variant, input: &str, r: f64, within: f64) {
    let (r_min, within_min) = match (input, variant) {
        ("smoothed", Variant::Forward) => (0.94, 0.55),
        ("smoothed", Variant::Central) => (0.98, 0.9),
        ("smoothed", Variant::ShapeOperator) => (0.99, 0.97),
        _ => (0.75, 0.2),
    };
    assert!(r >= r_min, "{variant:?} on the {input} DEM: correlation {r} < {r_min}");
    assert!(
        within >= within_min,
        "{variant:?} on the {input} DEM: {within} within 0.1 < {within_min}"
    );
}

#[test]
fn bare_meshes_have_their_own_shape() {
    // a tessellated sphere is a cap everywhere; a torus is convex outside, saddle inside
    for (scene, check) in [
        (
            "sphere",
            &(|s: &[f32]| fraction(s, |v| v > 0.9) > 0.99) as &dyn Fn(&[f32]) -> bool,
        ),
        ("torus", &|s: &[f32]| {
            let (convex, saddle) = (fraction(s, |v| v > 0.5), fraction(s, |v| v.abs() <= 0.5));
            convex > 0.4 && saddle > 0.4 && fraction(s, |v| v < -0.5) < 0.01
        }),
    ] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{scene}.toml"));
        let ov = drape::settings::Flags {
            no_layers: true,
            ..Default::default()
        };
        let p = drape::pipeline::prepare(&drape::scene::LoadedScene::load(&path).unwrap(), &ov).unwrap();
        let maps = drape::shape::analyse_surface(&p.surface, &p.stack, &ShapeParams::default(), 512);
        let on: Vec<f32> = maps.shape_index.iter().copied().filter(|v| !v.is_nan()).collect();
        assert!(on.len() > 100_000, "{scene}: the UV bake covers the mesh");
        assert!(check(&on), "{scene}: unexpected shape-index distribution");
    }
}
