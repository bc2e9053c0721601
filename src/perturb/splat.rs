//! A layer's analytic maps on a texel grid by splatting spots row band by row band
//! instead of gathering spots texel by texel: a spot's Gaussian is separable,
//! `exp(-(dx² + dy²) / 2σ²) = exp(-dx² / 2σ²) exp(-dy² / 2σ²)`, so each spot's column
//! factors are computed once per band of rows and each texel it reaches costs a few
//! multiplies instead of an exponential (docs/design.md §4). The gradient and the spots'
//! blended values ([`SpotArray::blend`]) come from the same factors in one pass. Each
//! texel adds its spots in the order [`SpotArray::for_each_near`] visits them (cell rows,
//! then cells along a row), within the same truncation radius.

use glam::DVec2;
use rayon::prelude::*;

use super::perturbation_from_gradient;
use crate::grid::Grid;
use crate::spots::{perturbation_spread, reach2, spot_variance, AxisFilter, SpotArray};

/// What [`spot_maps`] makes: the perturbation map, the spots' blended values (given
/// their values), and the perturbation's spread over each texel's footprint (asked for
/// through a footprint: [`SpotArray::gradient_blend_spread`]'s, for lighting filtered
/// normals).
pub type SpotMaps = (Grid<[f32; 2]>, Option<Grid<f32>>, Option<Grid<f32>>);

/// The analytic perturbation map of `spots` on a `width x height` texel grid over the
/// extent, and, given each spot's value (`values[k]` for spot k), the values blended at
/// every texel centre: the two [`super::perturbation_map`] (analytic) and
/// [`SpotArray::blend`] give, from one pass; with `spread` and a footprint, the spread
/// map too ([`SpotMaps`]).
pub fn spot_maps(spots: &SpotArray, width: usize, height: usize, values: Option<&[f32]>, spread: bool) -> SpotMaps {
    let prm = &spots.params;
    let ext = spots.extent;
    let step = DVec2::new(ext.x / width as f64, ext.y / height as f64);
    let s2 = prm.sigma * prm.sigma;
    let inv = 1.0 / (2.0 * s2);
    let r = prm.truncate * prm.sigma;
    let r2 = r * r;
    let amplitude = prm.amplitude();
    let (nx, ny) = (spots.cells.0, spots.cells.1);
    let mut perturbation = vec![[0.0f32; 2]; width * height];
    let mut blended = values.map(|_| vec![0.0f32; width * height]);
    // bands of about one spot cell's height: each spot's column factors serve every
    // row of the band (taller bands recompute fewer factors but spill the band's sums
    // out of the cache: three cells measured 30 % slower)
    let band = ((prm.spacing / step.y).ceil() as usize).clamp(1, height.max(1));
    let half = 0.5 * prm.jitter;
    // seen through a footprint, spots reach half of it further
    let through = (spots.footprint > 0.0).then(|| AxisFilter::new(prm.sigma, spots.footprint));
    let spread = spread && through.is_some();
    let mut spreads = spread.then(|| vec![0.0f32; width * height]);
    let foot = 0.5 * spots.footprint;
    let reach = (r + foot) / prm.spacing;
    let cell_rows = |ya: f64, yb: f64| -> Option<(usize, usize)> {
        // for_each_near's cell range for the rows' extreme y
        let lo = ((ya - spots.origin.y) / prm.spacing - (reach + 0.5 + half + 1e-6)).floor();
        let hi = ((yb - spots.origin.y) / prm.spacing + (reach - 0.5 + half + 1e-6)).floor();
        if ny == 0 || hi < 0.0 || lo > (ny - 1) as f64 {
            return None;
        }
        Some(((lo.max(0.0) as usize).min(ny - 1), (hi as usize).min(ny - 1)))
    };
    let work = |b: usize, pert: &mut [[f32; 2]], blend: Option<&mut [f32]>, spread_out: Option<&mut [f32]>| {
        let j0 = b * band;
        let rows = pert.len() / width.max(1);
        let y = |j: usize| (j as f64 + 0.5) * step.y;
        let n = rows * width;
        let (mut gx, mut gy) = (vec![0.0f64; n], vec![0.0f64; n]);
        let (mut num, mut den) = if values.is_some() {
            (vec![0.0f64; n], vec![0.0f64; n])
        } else {
            (Vec::new(), Vec::new())
        };
        let mut var = if spread { vec![0.0f64; n] } else { Vec::new() };
        let mut ex: Vec<f64> = Vec::new();
        let mut dxs: Vec<f64> = Vec::new();
        let mut filtered: Vec<(f64, (f64, f64, f64, f64))> = Vec::new();
        if let Some((cy0, cy1)) = cell_rows(y(j0), y(j0 + rows - 1)) {
            for cy in cy0..=cy1 {
                for cx in 0..nx {
                    let k = cy * nx + cx;
                    let c = spots.centres[k];
                    // the columns within r of the centre, and the rows
                    let i_lo = ((c.x - r - foot) / step.x - 0.5).ceil().max(0.0);
                    let i_hi = ((c.x + r + foot) / step.x - 0.5).floor().min(width as f64 - 1.0);
                    if i_hi < i_lo || !i_lo.is_finite() {
                        continue;
                    }
                    let (i_lo, i_hi) = (i_lo as usize, i_hi as usize);
                    let reaches = (0..rows).any(|jr| (y(j0 + jr) - c.y).abs() <= r + foot);
                    if !reaches {
                        continue;
                    }
                    let value = values.map(|v| f64::from(v[k]));
                    if let Some(a) = &through {
                        // through a footprint: each column's and row's filtered factors
                        // (and, for the spread, their second moments)
                        let factors = |t: f64| a.factors(t, spread);
                        filtered.clear();
                        for i in i_lo..=i_hi {
                            let dx = (i as f64 + 0.5) * step.x - c.x;
                            filtered.push((dx, factors(dx)));
                        }
                        for jr in 0..rows {
                            let dy = y(j0 + jr) - c.y;
                            if dy.abs() > r + foot {
                                continue;
                            }
                            let fy = factors(dy);
                            let (ey, dey) = (fy.0, fy.1);
                            let at = jr * width + i_lo;
                            for (q, &(dx, fx)) in filtered.iter().enumerate() {
                                if reach2(DVec2::new(dx, dy), foot) > r2 {
                                    continue;
                                }
                                let (e, d) = (fx.0, fx.1);
                                gx[at + q] += d * ey;
                                gy[at + q] += e * dey;
                                if let Some(f) = value {
                                    let g = e * ey;
                                    num[at + q] += g * f;
                                    den[at + q] += g;
                                }
                                if spread {
                                    var[at + q] += spot_variance(fx, fy);
                                }
                            }
                        }
                        continue;
                    }
                    dxs.clear();
                    ex.clear();
                    for i in i_lo..=i_hi {
                        let dx = (i as f64 + 0.5) * step.x - c.x;
                        dxs.push(dx);
                        ex.push((-dx * dx * inv).exp());
                    }
                    for jr in 0..rows {
                        let dy = y(j0 + jr) - c.y;
                        let dy2 = dy * dy;
                        if dy2 > r2 {
                            continue;
                        }
                        let ey = (-dy2 * inv).exp();
                        let room = r2 - dy2;
                        let at = jr * width + i_lo;
                        for (q, (&dx, &e)) in dxs.iter().zip(&ex).enumerate() {
                            if dx * dx > room {
                                continue;
                            }
                            let g = e * ey;
                            gx[at + q] -= dx / s2 * g;
                            gy[at + q] -= dy / s2 * g;
                            if let Some(f) = value {
                                num[at + q] += g * f;
                                den[at + q] += g;
                            }
                        }
                    }
                }
            }
        }
        for (t, out) in pert.iter_mut().enumerate() {
            *out = perturbation_from_gradient(DVec2::new(gx[t], gy[t]) * amplitude);
        }
        if let Some(out) = spread_out {
            for (t, o) in out.iter_mut().enumerate() {
                *o = perturbation_spread(var[t], amplitude, DVec2::new(gx[t], gy[t]) * amplitude);
            }
        }
        if let Some(blend) = blend {
            for (t, out) in blend.iter_mut().enumerate() {
                *out = if den[t] > 0.0 { (num[t] / den[t]) as f32 } else { 0.0 };
            }
        }
    };
    let chunk = (band * width).max(1);
    // each band's rows of the maps asked for (`None` for a map not asked)
    let bands = perturbation.len().div_ceil(chunk);
    let (blend_bands, spread_bands) = (
        bands_of(blended.as_mut(), chunk, bands),
        bands_of(spreads.as_mut(), chunk, bands),
    );
    perturbation
        .par_chunks_mut(chunk)
        .zip(blend_bands)
        .zip(spread_bands)
        .enumerate()
        .for_each(|(k, ((p, b), s))| work(k, p, b, s));
    let grid = |data: Vec<f32>| Grid { width, height, data };
    (
        Grid {
            width,
            height,
            data: perturbation,
        },
        blended.map(grid),
        spreads.map(grid),
    )
}

/// `map`'s bands of `chunk` values (`bands` of them), or `None` for each where there is
/// no map.
fn bands_of(map: Option<&mut Vec<f32>>, chunk: usize, bands: usize) -> Vec<Option<&mut [f32]>> {
    match map {
        Some(m) => m.chunks_mut(chunk).map(Some).collect(),
        None => (0..bands).map(|_| None).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spots::SpotParams;

    #[test]
    fn splatting_gives_what_gathering_gives() {
        for (sigma, truncate, jitter) in [(3.0, 4.0, 0.5), (1.3, 6.0, 1.0), (7.0, 3.0, 0.0)] {
            let params = SpotParams {
                truncate,
                jitter,
                ..SpotParams::with_sigma(sigma)
            };
            let at_a_point =
                SpotArray::anchored(params, glam::Vec2::new(97.0, 61.0), DVec2::new(1234.5, -77.25)).unwrap();
            // at a point, and through footprints under, near and over the spots' size
            for footprint in [0.0, 0.4, 2.5, 9.0] {
                let spots = at_a_point.seen_through(footprint).unwrap();
                let values: Vec<f32> = (0..spots.centres.len()).map(|k| (k as f32 * 0.37).sin()).collect();
                let (w, h) = (113, 71);
                let (pert, blend, spread) = spot_maps(&spots, w, h, Some(&values), true);
                let blend = blend.expect("asked for");
                assert_eq!(spread.is_some(), footprint > 0.0, "a spread only through a footprint");
                let gathered = super::super::perturbation_map(&spots, w, h, super::super::Derivative::Analytic);
                let step = DVec2::new(97.0 / w as f64, 61.0 / h as f64);
                for j in 0..h {
                    for i in 0..w {
                        let p = DVec2::new((i as f64 + 0.5) * step.x, (j as f64 + 0.5) * step.y);
                        let (a, b) = (pert.data[j * w + i], gathered.data[j * w + i]);
                        assert!(
                            (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
                            "sigma {sigma}, footprint {footprint}: texel ({i}, {j}) {a:?} vs {b:?}"
                        );
                        let want = spots.blend(p, |k| values[k]);
                        assert!((blend.data[j * w + i] - want).abs() < 1e-5, "blend at ({i}, {j})");
                        if let Some(spread) = &spread {
                            let (_, _, want) = spots.gradient_blend_spread(p, |k| values[k]);
                            let got = spread.data[j * w + i];
                            assert!(
                                (got - want).abs() <= 1e-5 * want.abs() + 1e-12,
                                "spread at ({i}, {j}): {got} vs {want}"
                            );
                        }
                    }
                }
                // without values, the same perturbation; without the spread, no spread
                let (alone, none, no_spread) = spot_maps(&spots, w, h, None, false);
                assert!(none.is_none() && no_spread.is_none());
                assert_eq!(alone.data, pert.data);
            }
        }
    }
}
