//! Running an estimator over a whole field, and over a surface's shading normals.

use rayon::prelude::*;

use super::estimators::{direction_table, shape_operator, walking_with};
use super::field::NormalField;
use super::maps::{curvedness, is_flat, shape_index, ShapeMaps};
use super::params::{Estimator, ShapeParams};

/// Analyses `field` with `params`: principal curvatures by the chosen estimator, then S
/// and C with docs/design.md §6's values on flats (S NaN, C -inf) and NaN off the surface.
pub fn analyse(field: &NormalField, params: &ShapeParams) -> ShapeMaps {
    let (w, h) = (field.width, field.height);
    let n = w * h;
    // zeroed (calloc: no serial fill); every texel is written below
    let mut maps = ShapeMaps {
        width: w,
        height: h,
        shape_index: vec![0.0; n],
        curvedness: vec![0.0; n],
    };
    let table = direction_table(params.directions.max(4), params.walk);
    let row = w.max(1);
    let simd = crate::simd::Avx::detect();
    // one pass: the estimate, then S and C, straight into the two maps, row by row
    maps.shape_index
        .par_chunks_mut(row)
        .zip(maps.curvedness.par_chunks_mut(row))
        .enumerate()
        .for_each(|(j, (ss, cs))| {
            let mut out = RowOut { ss, cs };
            estimate_row(simd, field, params, &table, j, &mut out);
        });
    maps
}

/// One row of the two maps being written.
struct RowOut<'a> {
    ss: &'a mut [f32],
    cs: &'a mut [f32],
}

impl RowOut<'_> {
    /// Texel `i` from the estimate `r` (the curvatures): S and C with the flat and
    /// off-surface values.
    #[inline(always)]
    fn put(&mut self, i: usize, r: Option<(f32, f32, f32)>, flat_epsilon: f32) {
        let Some((k1, k2, step_world)) = r else {
            (self.ss[i], self.cs[i]) = (f32::NAN, f32::NAN);
            return;
        };
        (self.ss[i], self.cs[i]) = if k1.is_nan() || k2.is_nan() {
            (f32::NAN, f32::NAN)
        } else if is_flat(k1, k2, step_world, flat_epsilon) {
            (f32::NAN, f32::NEG_INFINITY)
        } else {
            (shape_index(k1, k2), curvedness(k1, k2))
        };
    }
}

/// Row `j` of the analysis: eight texels at a time in AVX registers where the CPU has
/// them and the texels' neighbours are inside the grid (the same values:
/// `super::avx`), the scalar estimators elsewhere.
fn estimate_row(
    simd: Option<crate::simd::Avx>,
    field: &NormalField,
    params: &ShapeParams,
    table: &[(f32, f32)],
    j: usize,
    out: &mut RowOut,
) {
    #[cfg(target_arch = "x86_64")]
    if let Some(a) = simd {
        // SAFETY: `a` proves the CPU has AVX2
        return unsafe { estimate_row_avx2(a, field, params, table, j, out) };
    }
    let _ = simd;
    estimate_texels(field, params, table, j, 0..field.width, out);
}

/// The scalar estimator on texels `cols` of row `j`.
#[inline(always)]
fn estimate_texels(
    field: &NormalField,
    params: &ShapeParams,
    table: &[(f32, f32)],
    j: usize,
    cols: std::ops::Range<usize>,
    out: &mut RowOut,
) {
    for i in cols {
        out.put(i, estimate(field, params, table, i, j), params.flat_epsilon);
    }
}

/// The chosen scalar estimator at texel (i, j).
#[inline(always)]
fn estimate(
    field: &NormalField,
    params: &ShapeParams,
    table: &[(f32, f32)],
    i: usize,
    j: usize,
) -> Option<(f32, f32, f32)> {
    match params.estimator {
        Estimator::Walking => walking_with(field, i, j, table, params.step, params.walk),
        Estimator::ShapeOperator => shape_operator(field, i, j, params.step),
    }
}

/// [`estimate_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn estimate_row_avx2(
    a: crate::simd::Avx,
    field: &NormalField,
    params: &ShapeParams,
    table: &[(f32, f32)],
    j: usize,
    out: &mut RowOut,
) {
    let (w, h) = (field.width, field.height);
    let s = params.step as usize;
    let whole = s >= 1 && s as f32 == params.step;
    if !whole || j < s || j + s >= h || w < 2 * s + 8 {
        return estimate_texels(field, params, table, j, 0..w, out);
    }
    estimate_texels(field, params, table, j, 0..s, out);
    let mut i = s;
    while i + 8 + s <= w {
        let lanes = match params.estimator {
            Estimator::Walking => super::avx::walking8(a, field, i, j, table, params.step, params.walk),
            Estimator::ShapeOperator => super::avx::shape_operator8(a, field, j * w + i, params.step),
        };
        match lanes {
            Some((k1, k2, hw, ok)) => {
                for l in 0..8 {
                    let r = if ok[l] {
                        Some((k1[l], k2[l], hw[l]))
                    } else {
                        estimate(field, params, table, i + l, j)
                    };
                    out.put(i + l, r, params.flat_epsilon);
                }
            }
            None => estimate_texels(field, params, table, j, i..i + 8, out),
        }
        i += 8;
    }
    estimate_texels(field, params, table, j, i..w, out);
}

/// Analyses the final shading-normal field of a surface with its layers composed (or the
/// bare surface for an empty stack) on [`NormalField::grid_size_for`]'s grid, at most
/// `max_side` texels a side.
pub fn analyse_surface(
    surface: &crate::surface::Surface,
    stack: &crate::perturb::LayerStack,
    params: &ShapeParams,
    max_side: usize,
) -> ShapeMaps {
    let (w, h) = NormalField::grid_size_for(surface, stack, max_side);
    analyse(&NormalField::from_surface(surface, stack, w, h), params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A field with curvature, noise, holes and a ragged edge: every case of the fast
    /// paths and their fallbacks.
    fn rough_field(n: usize) -> NormalField {
        let base = NormalField::quadric(0.02, -0.013, 31.0, n, 0.5);
        let mut f = base.clone();
        for (k, nrm) in f.normals.iter_mut().enumerate() {
            let h = (k as u32).wrapping_mul(2_654_435_761);
            let jitter = Vec3::new((h >> 8 & 255) as f32 - 127.5, (h >> 16 & 255) as f32 - 127.5, 0.0) * 2e-4;
            *nrm = (*nrm + jitter).normalize();
            if h.is_multiple_of(97) || (k % n) + k / n * 3 < 40 {
                (f.positions[k], *nrm) = (Vec3::NAN, Vec3::NAN);
            }
        }
        f
    }

    fn same_bits(a: &[f32], b: &[f32]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    /// Every map row by the scalar estimators only.
    fn scalar(field: &NormalField, params: &ShapeParams) -> ShapeMaps {
        let (w, h) = (field.width, field.height);
        let mut m = analyse(field, params);
        let table = direction_table(params.directions.max(4), params.walk);
        for j in 0..h {
            let r = j * w..(j + 1) * w;
            let mut out = RowOut {
                ss: &mut m.shape_index[r.clone()],
                cs: &mut m.curvedness[r],
            };
            estimate_row(None, field, params, &table, j, &mut out);
        }
        m
    }

    #[test]
    fn the_eight_lane_estimators_give_the_scalar_bits() {
        let field = rough_field(67);
        for params in [
            ShapeParams {
                estimator: Estimator::ShapeOperator,
                ..ShapeParams::default()
            },
            ShapeParams::default(),
            ShapeParams {
                walk: super::super::params::Walk::Central,
                directions: 12,
                ..ShapeParams::default()
            },
            ShapeParams {
                step: 2.0,
                ..ShapeParams::default()
            },
            ShapeParams {
                step: 1.5,
                ..ShapeParams::default()
            },
        ] {
            let (fast, slow) = (analyse(&field, &params), scalar(&field, &params));
            let what = params.describe();
            assert!(same_bits(&fast.shape_index, &slow.shape_index), "{what}: S");
            assert!(same_bits(&fast.curvedness, &slow.curvedness), "{what}: C");
            assert!(
                fast.curvedness.iter().filter(|v| v.is_finite()).count() > 3000,
                "{what}: too few on the surface"
            );
        }
    }
}
