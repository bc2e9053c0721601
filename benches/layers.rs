//! The layers' and the shape analysis' hot loops, each against its cheaper or more exact
//! peer in the same run: composing two layers per point, eight lanes at a time and along
//! a row of one v; building a perturbation map analytically and by central differences;
//! the walking estimator (16 directions) against the shape operator.
//! `cargo bench --bench layers`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use drape::grid::Grid;
use drape::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack, RowFilter};
use drape::shape::{analyse, Estimator, NormalField, ShapeParams, Walk};
use drape::spots::{SpotArray, SpotParams};
use glam::Vec2;

fn layer(sigma: f64, extent: f32, seed: u64) -> LayerMaps {
    let spots = SpotArray::new(
        SpotParams {
            seed,
            ..SpotParams::with_sigma(sigma)
        },
        Vec2::splat(extent),
    )
    .unwrap();
    let n = (extent as f64 * 6.0 / sigma).ceil() as usize;
    LayerMaps {
        name: format!("s{sigma}"),
        sigma,
        gain: 1.0,
        perturbation: perturbation_map(&spots, n, n, Derivative::Analytic),
        modulation: Grid::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f32 / 5.0 - 1.0),
        spread: None,
    }
}

/// `f(u, v)` over a `side`² grid of texel-centre points, 8 along a row at a time; the
/// sum of what it returns (so nothing is optimised away).
fn sweep_lanes(side: usize, mut f: impl FnMut(&[f32; 8], &[f32; 8]) -> f32) -> f32 {
    let mut acc = 0.0f32;
    for j in 0..side {
        let v = [(j as f32 + 0.5) / side as f32; 8];
        for i in (0..side).step_by(8) {
            let u: [f32; 8] = std::array::from_fn(|k| ((i + k) as f32 + 0.5) / side as f32);
            acc += f(&u, &v);
        }
    }
    acc
}

fn bench(c: &mut Criterion) {
    let stack = LayerStack::new(vec![layer(4.0, 256.0, 1), layer(1.5, 256.0, 2)]).unwrap();
    let side = 512usize;
    let mut g = c.benchmark_group("compose_two_layers_512x512_points");
    g.sample_size(10);
    g.bench_function("per_point", |b| {
        b.iter(|| {
            let mut acc = 0.0f32;
            for j in 0..side {
                for i in 0..side {
                    let uv = Vec2::new((i as f32 + 0.5) / side as f32, (j as f32 + 0.5) / side as f32);
                    acc += stack.tangent_normal(uv).x;
                }
            }
            black_box(acc)
        })
    });
    g.bench_function("lanes_of_8", |b| {
        b.iter(|| {
            black_box(sweep_lanes(side, |u, v| {
                stack.tangent_normal_lanes(u, v).unwrap().0[0][0]
            }))
        })
    });
    g.bench_function("along_the_row", |b| {
        let mut rows = RowFilter::default();
        b.iter(|| {
            black_box(sweep_lanes(side, |u, v| {
                stack.tangent_normal_lanes_along_row(u, v, &mut rows).unwrap().0[0][0]
            }))
        })
    });
    g.finish();

    let spots = SpotArray::new(SpotParams::with_sigma(1.0), Vec2::splat(64.0)).unwrap();
    let mut g = c.benchmark_group("perturbation_map_64_sigma_6_per_sigma");
    g.sample_size(10);
    for (name, d) in [
        ("analytic", Derivative::Analytic),
        ("central", Derivative::Central),
        ("sobel", Derivative::Sobel),
    ] {
        g.bench_function(name, |b| b.iter(|| perturbation_map(&spots, 384, 384, d)));
    }
    g.finish();

    let field = NormalField::of_layers(&stack, 512, 512, Vec2::splat(256.0));
    let mut g = c.benchmark_group("shape_analysis_512x512");
    g.sample_size(10);
    for (name, p) in [
        (
            "walking_forward_16",
            ShapeParams {
                estimator: Estimator::Walking,
                walk: Walk::Forward,
                directions: 16,
                ..ShapeParams::default()
            },
        ),
        (
            "shape_operator",
            ShapeParams {
                estimator: Estimator::ShapeOperator,
                ..ShapeParams::default()
            },
        ),
    ] {
        g.bench_function(name, |b| b.iter(|| analyse(&field, &p)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
