//! The DDS method itself: derivative methods against the closed form, dimple sign,
//! layer-order independence, zero data.

use drape::grid::Grid;
use drape::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use drape::spots::{SpotArray, SpotParams};
use glam::{DVec2, Vec2, Vec3};

use crate::util::angle_deg;

/// One isolated spot in the middle of a 20 sigma square, no truncation to speak of: the
/// world's grid of 60 sigma cells, the square placed so that one cell's centre is its
/// centre and no other spot comes within 12 sigma of it.
fn single_spot(sigma: f64) -> SpotArray {
    let extent = 20.0 * sigma;
    let params = SpotParams {
        sigma,
        spacing: 60.0 * sigma,
        jitter: 0.0,
        relief: 1.0,
        seed: 1,
        truncate: 12.0,
    };
    let a = SpotArray::anchored(params, Vec2::splat(extent as f32), DVec2::splat(20.0 * sigma)).unwrap();
    assert_eq!(a.centres.len(), 1);
    a
}

/// Closed-form unit normal of h = A exp(-r^2 / 2 sigma^2) in tangent axes (y up the image).
fn exact_normal(spot: &SpotArray, p: DVec2) -> Vec3 {
    let s = spot.params.sigma;
    let d = p - spot.centres[0];
    let g = -spot.params.amplitude() * d / (s * s) * (-d.length_squared() / (2.0 * s * s)).exp();
    Vec3::new(-g.x as f32, g.y as f32, 1.0).normalize()
}

fn map_normal(d: Vec2) -> Vec3 {
    let d = d.as_dvec2();
    glam::DVec3::new(d.x, d.y, (1.0 - d.length_squared()).max(0.0).sqrt()).as_vec3()
}

/// (mean, max) angular error in degrees at texel centres and at points between them
/// (what bilinear reconstruction gives a renderer), within 3 sigma of the spot.
fn errors(method: Derivative, texels_per_sigma: usize) -> ((f64, f64), (f64, f64)) {
    let sigma = 1.0;
    let spot = single_spot(sigma);
    let n = 20 * texels_per_sigma;
    let map = perturbation_map(&spot, n, n, method);
    let ext = spot.extent;
    let mut at_centres = (0.0, 0.0, 0usize);
    for j in 0..n {
        for i in 0..n {
            let uv = map.texel_uv(i, j);
            let p = DVec2::new(uv.x as f64 * ext.x, uv.y as f64 * ext.y);
            if (p - spot.centres[0]).length() > 3.0 * sigma {
                continue;
            }
            let d = map.at(i, j);
            let e = angle_deg(map_normal(Vec2::new(d[0], d[1])), exact_normal(&spot, p));
            at_centres = (at_centres.0 + e, f64::max(at_centres.1, e), at_centres.2 + 1);
        }
    }
    let mut between = (0.0, 0.0, 0usize);
    let steps = 301;
    for j in 0..steps {
        for i in 0..steps {
            let p = spot.centres[0] + DVec2::new(i as f64, j as f64) / (steps - 1) as f64 * 6.0 * sigma
                - DVec2::splat(3.0 * sigma);
            if (p - spot.centres[0]).length() > 3.0 * sigma {
                continue;
            }
            let uv = Vec2::new((p.x / ext.x) as f32, (p.y / ext.y) as f32);
            let e = angle_deg(map_normal(map.sample2(uv)), exact_normal(&spot, p));
            between = (between.0 + e, f64::max(between.1, e), between.2 + 1);
        }
    }
    (
        (at_centres.0 / at_centres.2 as f64, at_centres.1),
        (between.0 / between.2 as f64, between.1),
    )
}

#[test]
fn single_spot_derivative_errors_against_closed_form() {
    println!("method    texels/sigma  centres mean/max (deg)   bilinear mean/max (deg)");
    for method in [Derivative::Analytic, Derivative::Central, Derivative::Sobel] {
        let mut last_between = f64::INFINITY;
        for tps in [2usize, 4, 8] {
            let ((cm, cx), (bm, bx)) = errors(method, tps);
            println!("{method:<9?} {tps:>5}        {cm:>8.4} / {cx:>7.4}        {bm:>8.4} / {bx:>7.4}");
            match method {
                Derivative::Analytic => {
                    assert!(cx < 1e-4, "analytic at texel centres is exact: {cx}")
                }
                // second-order differences: error falls ~4x per doubling
                Derivative::Central | Derivative::Sobel => {
                    let bound = [4.5, 1.2, 0.35][[2, 4, 8].iter().position(|&t| t == tps).unwrap()];
                    assert!(cx < bound, "{method:?} at {tps} texels/sigma: max {cx} >= {bound}");
                }
            }
            // reconstruction error must shrink as the map gets finer
            assert!(
                bm < last_between,
                "{method:?}: bilinear mean error did not fall at {tps}"
            );
            last_between = bm;
        }
    }
    // the exact variant is the most accurate, and Sobel's smoothing costs accuracy on a
    // clean Gaussian, at every resolution
    for tps in [2usize, 4, 8] {
        let a = errors(Derivative::Analytic, tps).1 .0;
        let c = errors(Derivative::Central, tps).1 .0;
        let s = errors(Derivative::Sobel, tps).1 .0;
        assert!(
            a < c && c < s,
            "at {tps} texels/sigma: analytic {a}, central {c}, sobel {s}"
        );
    }
}

fn layer(name: &str, sigma: f64, f: f32, seed: u64) -> LayerMaps {
    let params = SpotParams {
        seed,
        ..SpotParams::with_sigma(sigma)
    };
    let spots = SpotArray::new(params, Vec2::splat(40.0)).unwrap();
    let n = (40.0 * 6.0 / sigma).ceil() as usize;
    LayerMaps {
        name: name.into(),
        sigma,
        gain: 1.0,
        perturbation: perturbation_map(&spots, n, n, Derivative::Analytic),
        modulation: Grid::filled(n, n, f),
        spread: None,
    }
}

#[test]
fn negative_data_dimples_positive_data_bumps() {
    // one spot: on its right flank (+u) a bump's normal tips right (+x), a dimple's left
    let spot = single_spot(1.0);
    let n = 160;
    let map = perturbation_map(&spot, n, n, Derivative::Analytic);
    let c = spot.centres[0];
    let right = Vec2::new(((c.x + 1.0) / spot.extent.x) as f32, (c.y / spot.extent.y) as f32);
    let above = Vec2::new((c.x / spot.extent.x) as f32, ((c.y - 1.0) / spot.extent.y) as f32);
    let mk = |f: f32| {
        LayerStack::new(vec![LayerMaps {
            name: "a".into(),
            sigma: 1.0,
            gain: 1.0,
            perturbation: map.clone(),
            modulation: Grid::filled(n, n, f),
            spread: None,
        }])
        .unwrap()
    };
    let bump = mk(1.0);
    let dimple = mk(-1.0);
    assert!(bump.tangent_normal(right).x > 0.2, "bump tips away from its centre");
    assert!(dimple.tangent_normal(right).x < -0.2, "dimple tips toward its centre");
    // "above" the centre in the image is tangent +y
    assert!(bump.tangent_normal(above).y > 0.2);
    assert!(dimple.tangent_normal(above).y < -0.2);
    // mirror images of each other
    let (b, d) = (bump.tangent_normal(right), dimple.tangent_normal(right));
    assert!((b.x + d.x).abs() < 1e-6 && (b.z - d.z).abs() < 1e-6);
}

#[test]
fn zero_data_leaves_the_surface_unperturbed() {
    let stack = LayerStack::new(vec![layer("a", 2.0, 0.0, 1), layer("b", 0.9, 0.0, 2)]).unwrap();
    for k in 0..100 {
        let uv = Vec2::new((k as f32 * 0.618).fract(), (k as f32 * 0.377).fract());
        assert_eq!(stack.tangent_normal(uv), Vec3::Z);
    }
    assert_eq!(LayerStack::default().tangent_normal(Vec2::splat(0.3)), Vec3::Z);
}

#[test]
fn layer_order_does_not_matter() {
    let a = || layer("big", 3.0, 0.8, 1);
    let b = || layer("mid", 1.5, -0.5, 2);
    let c = || layer("small", 0.7, 1.0, 3);
    let s1 = LayerStack::new(vec![a(), b(), c()]).unwrap();
    let s2 = LayerStack::new(vec![c(), a(), b()]).unwrap();
    let s3 = LayerStack::new(vec![b(), c(), a()]).unwrap();
    for k in 0..2000 {
        let uv = Vec2::new((k as f32 * 0.618_034).fract(), (k as f32 * 0.414_214).fract());
        let n = s1.tangent_normal(uv);
        assert_eq!(n, s2.tangent_normal(uv), "bit-identical at {uv}");
        assert_eq!(n, s3.tangent_normal(uv));
    }
}

#[test]
fn equal_sigmas_are_refused() {
    let err = LayerStack::new(vec![layer("a", 2.0, 1.0, 1), layer("b", 2.0, 1.0, 2)]).unwrap_err();
    assert!(err.contains("share sigma"), "{err}");
}

#[test]
fn derivative_methods_agree_on_a_spot_field() {
    // a whole jittered field: finite differences at 8 texels per sigma are close to analytic
    let spots = SpotArray::new(SpotParams::with_sigma(1.0), Vec2::new(30.0, 20.0)).unwrap();
    let (w, h) = (240, 160);
    let exact = perturbation_map(&spots, w, h, Derivative::Analytic);
    for m in [Derivative::Central, Derivative::Sobel] {
        let fd = perturbation_map(&spots, w, h, m);
        let worst = exact
            .data
            .iter()
            .zip(&fd.data)
            .map(|(a, b)| angle_deg(map_normal(Vec2::from(*a)), map_normal(Vec2::from(*b))))
            .fold(0.0, f64::max);
        assert!(worst < 2.5, "{m:?}: worst {worst} degrees");
    }
}
