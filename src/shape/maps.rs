//! The analysis result ([`ShapeMaps`]) and the measures it holds: shape index S,
//! curvedness C and the flat test (docs/design.md §6).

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

/// The share of on-surface texels in each class, percent: convex (S > 0.5), saddle-like
/// (|S| <= 0.5), concave (S < -0.5), flat (no shape).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeClasses {
    /// S > 0.5, percent.
    pub convex: f64,
    /// |S| <= 0.5, percent.
    pub saddle: f64,
    /// S < -0.5, percent.
    pub concave: f64,
    /// Flat, percent.
    pub flat: f64,
}

impl ShapeClasses {
    /// The classes of `maps`' texels on the surface (C not NaN).
    pub fn of(maps: &ShapeMaps) -> ShapeClasses {
        let on: Vec<f32> = maps
            .shape_index
            .iter()
            .zip(&maps.curvedness)
            .filter(|(_, c)| !c.is_nan())
            .map(|(s, _)| *s)
            .collect();
        let n = on.len().max(1) as f64;
        let pct = |f: &dyn Fn(f32) -> bool| 100.0 * on.iter().filter(|s| !s.is_nan() && f(**s)).count() as f64 / n;
        ShapeClasses {
            convex: pct(&|s| s > 0.5),
            saddle: pct(&|s| s.abs() <= 0.5),
            concave: pct(&|s| s < -0.5),
            flat: 100.0 * on.iter().filter(|s| s.is_nan()).count() as f64 / n,
        }
    }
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
