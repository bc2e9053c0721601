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
    let mut k = vec![[f32::NAN; 3]; w * h];
    let table = direction_table(params.directions.max(4), params.walk);
    k.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
        for (i, out) in row.iter_mut().enumerate() {
            let r = match params.estimator {
                Estimator::Walking => walking_with(field, i, j, &table, params.step, params.walk),
                Estimator::ShapeOperator => shape_operator(field, i, j, params.step),
            };
            if let Some((k1, k2, step_world)) = r {
                *out = [k1, k2, step_world];
            }
        }
    });
    let n = w * h;
    let mut maps = ShapeMaps {
        width: w,
        height: h,
        k1: vec![0.0; n],
        k2: vec![0.0; n],
        shape_index: vec![0.0; n],
        curvedness: vec![0.0; n],
    };
    let rows = (w.max(1) * 64).min(n.max(1));
    maps.k1
        .par_chunks_mut(rows)
        .zip(maps.k2.par_chunks_mut(rows))
        .zip(maps.shape_index.par_chunks_mut(rows))
        .zip(maps.curvedness.par_chunks_mut(rows))
        .zip(k.par_chunks(rows))
        .for_each(|((((k1s, k2s), ss), cs), ks)| {
            for (q, &[k1, k2, step_world]) in ks.iter().enumerate() {
                (k1s[q], k2s[q]) = (k1, k2);
                (ss[q], cs[q]) = if k1.is_nan() || k2.is_nan() {
                    (f32::NAN, f32::NAN)
                } else if is_flat(k1, k2, step_world, params.flat_epsilon) {
                    (f32::NAN, f32::NEG_INFINITY)
                } else {
                    (shape_index(k1, k2), curvedness(k1, k2))
                };
            }
        });
    maps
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
