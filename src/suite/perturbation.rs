//! Family 1: perturbation maps. Analytic, central-difference and Sobel maps at several
//! texels per sigma and truncation radii, against the closed form: the composed normal
//! (one layer, F = 1) from the bilinearly sampled map against the same from the exact
//! gradient of the untruncated spots, at random points; time to build the map.

use glam::{DVec2, Vec2, Vec3};

use super::{median_time, quantile, Family, Point};
use crate::angle::angle_deg;
use crate::grid::Grid;
use crate::perturb::{perturbation_from_gradient, perturbation_map, Derivative, LayerMaps, LayerStack};
use crate::spots::{SpotArray, SpotParams};
use crate::Result;

/// Runs the family (`quick`: fewer settings and points).
pub fn run(quick: bool) -> Result<Family> {
    let extent = 48.0f32; // sigmas (sigma = 1)
    let sigma = 1.0;
    let exact = SpotArray::new(
        SpotParams {
            truncate: 12.0,
            ..SpotParams::with_sigma(sigma)
        },
        Vec2::splat(extent),
    )
    .map_err(crate::Error::msg)?;
    let n_points = if quick { 20_000 } else { 100_000 };
    // points by a fixed hash, away from the domain's edges (one truncation radius)
    let points: Vec<DVec2> = (0..n_points as u64)
        .map(|k| {
            let a = crate::spots::normal_deviate(k * 2 + 1).abs().fract();
            let b = crate::spots::normal_deviate(k * 2 + 2).abs().fract();
            DVec2::new(6.0 + a * (extent as f64 - 12.0), 6.0 + b * (extent as f64 - 12.0))
        })
        .collect();
    let truth: Vec<Vec3> = points
        .iter()
        .map(|p| {
            let d = perturbation_from_gradient(exact.gradient(*p));
            Vec3::new(d[0], d[1], 1.0).normalize()
        })
        .collect();
    let tps: &[f64] = if quick {
        &[2.0, 3.0, 4.0, 6.0, 8.0]
    } else {
        &[2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0]
    };
    let truncs: &[f64] = if quick { &[3.0, 4.0] } else { &[2.5, 3.0, 4.0, 6.0] };
    let runs = if quick { 3 } else { 5 };
    let mut pts = Vec::new();
    for method in [Derivative::Analytic, Derivative::Central, Derivative::Sobel] {
        for &truncate in truncs {
            let spots = SpotArray::new(
                SpotParams {
                    truncate,
                    ..SpotParams::with_sigma(sigma)
                },
                Vec2::splat(extent),
            )
            .map_err(crate::Error::msg)?;
            for &t in tps {
                let side = (extent as f64 * t / sigma).ceil() as usize;
                let (time, map) = median_time(runs, true, || perturbation_map(&spots, side, side, method));
                let stack = LayerStack::new(vec![LayerMaps {
                    name: "l".into(),
                    sigma,
                    gain: 1.0,
                    perturbation: map,
                    modulation: Grid::filled(side, side, 1.0),
                    spread: None,
                }])
                .map_err(crate::Error::msg)?;
                let mut err: Vec<f64> = points
                    .iter()
                    .zip(&truth)
                    .map(|(p, want)| {
                        let uv = Vec2::new(p.x as f32 / extent, p.y as f32 / extent);
                        angle_deg(stack.tangent_normal(uv), *want)
                    })
                    .collect();
                pts.push(Point {
                    method: format!("{method:?}, truncate {truncate}"),
                    setting: format!("{t} texels/sigma ({side}^2)"),
                    y: quantile(&mut err, 0.999),
                    x: time,
                    peer: false,
                });
            }
        }
    }
    Ok(Family {
        name: "perturbation",
        title: "Perturbation maps: error against build time".into(),
        error_label: "p99.9 normal error, degrees".into(),
        time_label: format!("median time to build a {extent} x {extent} sigma map, s"),
        reference: format!(
            "the closed-form gradient of the same spots untruncated (12 sigma), composed as drape composes (F = 1), at {n_points} points"
        ),
        points: pts,
        notes: vec!["no peer: no other tool builds DDS perturbation maps".into()],
        pareto: true,
    })
}
