//! Family 5: shape analysis. The walking estimator (forward and central walks, several
//! direction counts) and the shape operator on analytic quadric fields of known
//! principal curvatures (a cylinder, S = 0.5, and a saddle, S = -0.2, at rotations
//! that do not line up with the walking directions): the worst |S - S_true| over the
//! interior; time to analyse a field of bumps. scikit-image's `shape_index` is the peer
//! (on the quadrics' height images; its Hessian is exact on a quadric), when its venv is
//! there.

use glam::Vec2;

use super::{median_time, Family, Point};
use crate::grid::Grid;
use crate::perturb::{perturbation_map, Derivative, LayerMaps, LayerStack};
use crate::shape::{analyse, Estimator, NormalField, ShapeParams, Walk};
use crate::spots::{SpotArray, SpotParams};
use crate::Result;

/// The two check fields: principal curvatures (ka, kb).
const FIELDS: [(f32, f32); 2] = [(1.0, 0.0), (1.0, -0.5)];

/// Worst |S - S_true| over the interior, both fields, `rotations` rotations.
fn s_error(p: &ShapeParams, rotations: usize) -> f64 {
    let n = 41;
    let mut worst = 0.0f64;
    for (ka, kb) in FIELDS {
        let want = crate::shape::shape_index(ka, kb) as f64;
        for k in 0..rotations {
            let f = NormalField::quadric(ka, kb, 90.0 * k as f32 / rotations as f32, n, 0.01);
            let m = analyse(&f, p);
            for j in 3..n - 3 {
                for i in 3..n - 3 {
                    let s = m.shape_index[j * n + i] as f64;
                    worst = worst.max(if s.is_nan() { 2.0 } else { (s - want).abs() });
                }
            }
        }
    }
    worst
}

/// A field of bumps (sigma 1, 8 texels per sigma), `n` texels a side.
fn bumps(n: usize) -> Result<NormalField> {
    let extent = n as f32 / 8.0;
    let spots = SpotArray::new(SpotParams::with_sigma(1.0), Vec2::splat(extent)).map_err(crate::Error::msg)?;
    let stack = LayerStack::new(vec![LayerMaps {
        name: "bumps".into(),
        sigma: 1.0,
        gain: 1.0,
        perturbation: perturbation_map(&spots, n, n, Derivative::Analytic),
        modulation: Grid::filled(n, n, 1.0),
        spread: None,
    }])
    .map_err(crate::Error::msg)?;
    Ok(NormalField::of_layers(&stack, n, n, Vec2::splat(extent)))
}

/// Runs the family (`quick`: a smaller field, fewer rotations and settings).
pub fn run(quick: bool) -> Result<Family> {
    let n = if quick { 1024 } else { 2048 };
    let rotations = if quick { 7 } else { 23 };
    let runs = if quick { 3 } else { 5 };
    let field = bumps(n)?;
    let mut variants: Vec<(String, String, ShapeParams)> = Vec::new();
    let dirs: &[usize] = if quick {
        &[4, 8, 16, 32]
    } else {
        &[4, 6, 8, 12, 16, 24, 32, 64]
    };
    for (name, walk) in [("walking, forward", Walk::Forward), ("walking, central", Walk::Central)] {
        for &d in dirs {
            let p = ShapeParams {
                estimator: Estimator::Walking,
                walk,
                directions: d,
                ..ShapeParams::default()
            };
            variants.push((name.into(), format!("{d} directions"), p));
        }
    }
    let so = ShapeParams {
        estimator: Estimator::ShapeOperator,
        ..ShapeParams::default()
    };
    variants.push(("shape operator".into(), "3x3 normals".into(), so));
    let mut pts = Vec::new();
    for (method, setting, p) in variants {
        let (t, _) = median_time(runs, true, || analyse(&field, &p));
        pts.push(Point {
            method,
            setting,
            y: s_error(&p, rotations).max(1e-7),
            x: t,
            peer: false,
        });
    }
    let mut notes = vec![format!(
        "errors below 1e-7 are drawn at 1e-7 (log axis); time: analyse() on {n}^2 texels of bumps, all cores"
    )];
    match skimage_peer(n, rotations) {
        Ok((t, e)) => pts.push(Point {
            method: "scikit-image shape_index".into(),
            setting: "sigma 1, height image".into(),
            y: e.max(1e-7),
            x: t,
            peer: true,
        }),
        Err(why) => notes.push(format!("scikit-image peer left out: {why}")),
    }
    Ok(Family {
        name: "shape",
        title: format!("Shape analysis: S error against time ({n}^2 texels)"),
        error_label: "worst |S - S_true| on a rotated cylinder and saddle".into(),
        time_label: format!("median time to analyse {n}^2 texels, s"),
        reference: "closed-form principal curvatures of quadric normal fields (S = 0.5 and -0.2)".into(),
        points: pts,
        notes,
        pareto: true,
    })
}

/// scikit-image's `shape_index` (sigma 1) on the height images of the same quadrics
/// (its convention mapped to drape's on an unrotated cap and cylinder) and its time on an `n`² image, through the venv the
/// shape tests use (`tests/shape/.venv`).
fn skimage_peer(n: usize, rotations: usize) -> std::result::Result<(f64, f64), String> {
    let python = super::repository_with(&["tests/shape/.venv/bin/python"])
        .map(|r| r.join("tests/shape/.venv/bin/python"))
        .ok_or("no tests/shape/.venv (the shape tests make it)")?;
    let script = format!(
        r#"
import time, statistics, numpy as np
from skimage.feature import shape_index
def quadric(ka, kb, phi, m=61, cell=0.01):
    y, x = (np.mgrid[0:m, 0:m] - (m - 1) / 2) * cell
    c, s = np.cos(np.radians(phi)), np.sin(np.radians(phi))
    a, b = c * x + s * y, -s * x + c * y
    return -(ka * a * a + kb * b * b) / 2
def s_true(k1, k2):
    k1, k2 = max(k1, k2), min(k1, k2)
    return 2 / np.pi * np.arctan2(k1 + k2, k1 - k2)
# scikit-image's convention (an intensity image's Hessian) against drape's: the one of
# S(z), -S(z), S(-z), -S(-z) that gives an elliptic cap (1, 0.5) and a cylinder (1, 0)
# drape's S (not an umbilic cap: there k1 = k2 and S is +-1 by rounding)
conventions = [lambda z: shape_index(z, sigma=1), lambda z: -shape_index(z, sigma=1),
               lambda z: shape_index(-z, sigma=1), lambda z: -shape_index(-z, sigma=1)]
def miss(f):
    return abs(f(quadric(1, 0.5, 0))[30, 30] - s_true(1, 0.5)) + abs(f(quadric(1, 0, 0))[30, 30] - 0.5)
si = min(conventions, key=miss)
worst = 0.0
for ka, kb in [(1, 0), (1, -0.5)]:
    for k in range({rotations}):
        # 61 px with the middle 35 compared: its Gaussian (4 sigma) stays off the edges
        s = si(quadric(ka, kb, 90 * k / {rotations}))[13:-13, 13:-13]
        worst = max(worst, float(np.nanmax(np.abs(s - s_true(ka, kb)))))
rng = np.random.default_rng(1)
z = rng.standard_normal(({n}, {n})).cumsum(0).cumsum(1)
shape_index(z, sigma=1)
ts = []
for _ in range(3):
    t = time.perf_counter(); shape_index(z, sigma=1); ts.append(time.perf_counter() - t)
print(statistics.median(ts), worst)
"#
    );
    let o = std::process::Command::new(&python)
        .args(["-c", &script])
        .env("NUMPY_MADVISE_HUGEPAGE", "0")
        .output()
        .map_err(|e| format!("{}: {e}", python.display()))?;
    if !o.status.success() {
        return Err(format!("scikit-image failed: {}", String::from_utf8_lossy(&o.stderr)));
    }
    let out = String::from_utf8_lossy(&o.stdout);
    let v: Vec<f64> = out.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    match v[..] {
        [t, e] => Ok((t, e)),
        _ => Err(format!("unexpected output {out:?}")),
    }
}
