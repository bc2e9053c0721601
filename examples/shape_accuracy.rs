//! Accuracy of the shape-analysis estimators, charted: S error against the number of
//! walking directions (worst case over rotations of a cylinder and a saddle) and against
//! noise on the data (mean |S - S without noise| on a field of bumps).
//!
//! `cargo run --release --example shape_accuracy` writes docs/shape_directions.png and
//! docs/shape_noise.png and prints the figures.

use drape::chart::{line_chart, Series};
use drape::grid::Grid;
use drape::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use drape::shape::{analyse, Estimator, NormalField, ShapeParams, Walk};
use drape::spots::{SpotArray, SpotParams};
use glam::Vec2;

fn walking(walk: Walk, directions: usize) -> ShapeParams {
    ShapeParams {
        estimator: Estimator::Walking,
        walk,
        directions,
        ..ShapeParams::default()
    }
}

fn shape_operator() -> ShapeParams {
    ShapeParams {
        estimator: Estimator::ShapeOperator,
        ..ShapeParams::default()
    }
}

/// Worst |S error| over the interior and over 97 rotations spread over 0..90 degrees
/// (a prime count, so they do not line up with the walking directions), cylinder (S 0.5).
fn direction_error(p: &ShapeParams) -> f64 {
    let mut worst = 0.0f64;
    for k in 0..97 {
        let f = NormalField::quadric(1.0, 0.0, 90.0 * k as f32 / 97.0, 41, 0.01);
        let m = analyse(&f, p);
        for j in 2..39 {
            for i in 2..39 {
                worst = worst.max((m.shape_index[j * 41 + i] as f64 - 0.5).abs());
            }
        }
    }
    worst
}

/// Standard normal noise per texel, fixed by the texel.
fn gauss(i: usize, j: usize) -> f32 {
    drape::spots::normal_deviate(((i as u64) << 32) | j as u64) as f32
}

/// Bumps of sigma 1 (8 texels per sigma) with data 1 + noise * N(0, 1) per texel.
fn bumps(noise: f32) -> NormalField {
    let (n, extent) = (192, 24.0);
    let spots = SpotArray::new(SpotParams::with_sigma(1.0), Vec2::splat(extent)).unwrap();
    let stack = LayerStack::new(vec![LayerMaps {
        name: "bumps".into(),
        sigma: 1.0,
        gain: 1.0,
        perturbation: perturbation_map(&spots, n, n, Derivative::Analytic),
        modulation: Grid::from_fn(n, n, |i, j| 1.0 + noise * gauss(i, j)),
        spread: None,
    }])
    .unwrap();
    NormalField::of_layers(&stack, n, n, Vec2::splat(extent))
}

fn main() -> drape::Result<()> {
    let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let dirs = [4usize, 8, 12, 16, 24, 32, 64];
    let mut series = Vec::new();
    for (name, walk) in [("walking, forward", Walk::Forward), ("walking, central", Walk::Central)] {
        let pts: Vec<(f64, f64)> = dirs
            .iter()
            .map(|&d| (d as f64, direction_error(&walking(walk, d))))
            .collect();
        println!("{name}: worst |S error| on a rotated cylinder by directions {pts:?}");
        series.push(Series {
            name: name.into(),
            points: pts,
        });
    }
    let so = direction_error(&shape_operator());
    println!("shape operator: {so:.5}");
    series.push(Series {
        name: "shape operator".into(),
        points: dirs.iter().map(|&d| (d as f64, so)).collect(),
    });
    line_chart(
        &docs.join("shape_directions.png"),
        (800, 480),
        "Worst S error on a cylinder (S = 0.5), all rotations",
        "walking directions",
        "max |S - 0.5|",
        &series,
    )?;

    let noise = [0.0f32, 0.01, 0.02, 0.05, 0.1, 0.2];
    let variants = [
        ("walking, forward, 16", walking(Walk::Forward, 16)),
        ("walking, central, 16", walking(Walk::Central, 16)),
        ("shape operator", shape_operator()),
    ];
    let mut series = Vec::new();
    for (name, p) in variants {
        let clean = analyse(&bumps(0.0), &p).shape_index;
        let pts: Vec<(f64, f64)> = noise
            .iter()
            .map(|&s| {
                let noisy = analyse(&bumps(s), &p).shape_index;
                let e: Vec<f64> = clean
                    .iter()
                    .zip(&noisy)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (a - b).abs() as f64)
                    .collect();
                (s as f64, e.iter().sum::<f64>() / e.len() as f64)
            })
            .collect();
        println!("{name}: mean |S - S_clean| by noise {pts:?}");
        series.push(Series {
            name: name.into(),
            points: pts,
        });
    }
    line_chart(
        &docs.join("shape_noise.png"),
        (800, 480),
        "S error from noise on the data (bumps, 8 texels per sigma)",
        "noise (standard deviation, data units; data = 1)",
        "mean |S - S without noise|",
        &series,
    )?;
    println!(
        "wrote {} and {}",
        docs.join("shape_directions.png").display(),
        docs.join("shape_noise.png").display()
    );
    Ok(())
}
