//! Shape analysis of a normal field (seed eqs. 2.6, 2.7; DESIGN.md §6): principal
//! curvatures k1 >= k2 per texel, then Koenderink's shape index S and curvedness C.
//!
//! Units: curvatures are in 1/world-unit of the field's positions — 1/metre on terrain
//! (with the vertical exaggeration applied, since that is the shape that is shaded), 1/model
//! unit on meshes. S is dimensionless in -1..1; C is (2/pi) ln of the RMS curvature in those
//! units, so it shifts by (2/pi) ln(k) when lengths are scaled by 1/k.
//!
//! Sign: a curvature is positive where the normal tips *forward* along the walking
//! direction (convex, the top of a bump), negative where it falls back (concave, a dimple).

mod estimators;
mod field;
mod output;
mod overlay;

pub use estimators::{direction_table, shape_operator, walking, walking_with};
pub use field::NormalField;
pub use output::{curvedness_color, curvedness_range, shape_index_color, write_outputs, ShapeImages};
pub use overlay::{overlay_shading, OverlayKind};

use rayon::prelude::*;

/// Which principal-curvature estimator to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Estimator {
    /// The seed's method: kappa(w) = ((N(p + h w) - N(p)) . w) / h along `directions`
    /// walking directions, k1 = max, k2 = min. Needs no smoothness.
    #[default]
    Walking,
    /// Eigenvalues of the symmetric part of the shape operator dN (dP)^-1, from central
    /// differences: cheaper, exact on smooth fields, assumes the field is differentiable.
    ShapeOperator,
}

/// How the walking estimator walks from a texel p along a direction w.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Walk {
    /// The seed's walk (DESIGN.md §6): from p to p + h w, directions over 360 degrees.
    /// First order: it measures the curvature half a step ahead of p.
    #[default]
    Forward,
    /// From p - h w to p + h w, directions over 180 degrees (kappa(w) = kappa(-w)):
    /// second order, centred on p.
    Central,
}

/// Parameters of the analysis.
#[derive(Clone, Copy, Debug)]
pub struct ShapeParams {
    /// The estimator.
    pub estimator: Estimator,
    /// Walking directions (walking estimator only; at least 4).
    pub directions: usize,
    /// How to walk (walking estimator only).
    pub walk: Walk,
    /// Step length in texels (the walking distance, and the half-baseline of the central
    /// differences of the shape operator).
    pub step: f32,
    /// A point is flat when its RMS curvature times the step is below this: the normal
    /// turns by less than `flat_epsilon` radians over one step. Dimensionless.
    pub flat_epsilon: f32,
}

impl Default for ShapeParams {
    fn default() -> Self {
        ShapeParams {
            estimator: Estimator::Walking,
            directions: 16,
            walk: Walk::Forward,
            step: 1.0,
            flat_epsilon: 1e-4,
        }
    }
}

/// Principal curvatures, shape index and curvedness on the field's texel grid.
#[derive(Clone, Debug)]
pub struct ShapeMaps {
    /// Grid width, texels.
    pub width: usize,
    /// Grid height, texels.
    pub height: usize,
    /// Largest principal curvature per texel, 1/world unit (NaN where there is no surface).
    pub k1: Vec<f32>,
    /// Smallest principal curvature per texel, 1/world unit.
    pub k2: Vec<f32>,
    /// Shape index per texel, -1..1; NaN on flat points and where there is no surface.
    pub shape_index: Vec<f32>,
    /// Curvedness per texel; -inf on flat points, NaN where there is no surface.
    pub curvedness: Vec<f32>,
}

/// Shape index `S = (2/pi) atan2(k1 + k2, k1 - k2)` for `k1 >= k2`: +1 at a convex
/// umbilic (cap), 0 at a symmetric saddle, -1 at a concave umbilic (cup). atan2 settles
/// the umbilic sign where the seed's atan((k1+k2)/(k1-k2)) divides by zero. Call only on
/// points that are not flat (see [`is_flat`]).
#[inline]
pub fn shape_index(k1: f32, k2: f32) -> f32 {
    std::f32::consts::FRAC_2_PI * (k1 + k2).atan2(k1 - k2)
}

/// Curvedness `C = (2/pi) ln(sqrt((k1^2 + k2^2) / 2))`; -inf when both are zero.
#[inline]
pub fn curvedness(k1: f32, k2: f32) -> f32 {
    std::f32::consts::FRAC_2_PI * rms_curvature(k1, k2).ln()
}

/// RMS curvature sqrt((k1^2 + k2^2) / 2), 1/world unit.
#[inline]
pub fn rms_curvature(k1: f32, k2: f32) -> f32 {
    (0.5 * (k1 * k1 + k2 * k2)).sqrt()
}

/// True when a point with these curvatures has no shape: the normal turns by less than
/// `flat_epsilon` radians over `step_world` (world units).
#[inline]
pub fn is_flat(k1: f32, k2: f32, step_world: f32, flat_epsilon: f32) -> bool {
    rms_curvature(k1, k2) * step_world < flat_epsilon
}

/// Analyses `field` with `params`: principal curvatures by the chosen estimator, then S
/// and C with DESIGN.md §6's values on flats (S NaN, C -inf) and NaN off the surface.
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
    let mut maps = ShapeMaps {
        width: w,
        height: h,
        k1: Vec::with_capacity(w * h),
        k2: Vec::with_capacity(w * h),
        shape_index: Vec::with_capacity(w * h),
        curvedness: Vec::with_capacity(w * h),
    };
    for [k1, k2, step_world] in k {
        maps.k1.push(k1);
        maps.k2.push(k2);
        if k1.is_nan() || k2.is_nan() {
            maps.shape_index.push(f32::NAN);
            maps.curvedness.push(f32::NAN);
        } else if is_flat(k1, k2, step_world, params.flat_epsilon) {
            maps.shape_index.push(f32::NAN);
            maps.curvedness.push(f32::NEG_INFINITY);
        } else {
            maps.shape_index.push(shape_index(k1, k2));
            maps.curvedness.push(curvedness(k1, k2));
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn umbilics_and_saddles_have_their_exact_values() {
        assert_eq!(shape_index(2.0, 2.0), 1.0);
        assert_eq!(shape_index(-2.0, -2.0), -1.0);
        assert_eq!(shape_index(1.0, -1.0), 0.0);
        assert!((shape_index(1.0, 0.0) - 0.5).abs() < 1e-6);
        assert!((shape_index(0.0, -1.0) + 0.5).abs() < 1e-6);
        assert_eq!(curvedness(0.0, 0.0), f32::NEG_INFINITY);
        assert!((curvedness(1.0, 1.0)).abs() < 1e-7);
        assert!(is_flat(0.0, 0.0, 1.0, 1e-4));
        assert!(!is_flat(1e-3, 0.0, 1.0, 1e-4));
    }
}
