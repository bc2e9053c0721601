//! The analysis result ([`ShapeMaps`]) and the measures it holds: shape index S,
//! curvedness C and the flat test (docs/design.md §6).

/// Shape index and curvedness on the field's texel grid (the principal curvatures
/// follow from the two: [`ShapeMaps::principal_curvatures`]).
#[derive(Clone, Debug)]
pub struct ShapeMaps {
    /// Grid width, texels.
    pub width: usize,
    /// Grid height, texels.
    pub height: usize,
    /// Shape index per texel, -1..1; NaN on flat points and where there is no surface.
    pub shape_index: Vec<f32>,
    /// Curvedness per texel; -inf on flat points, NaN where there is no surface.
    pub curvedness: Vec<f32>,
}

impl ShapeMaps {
    /// The principal curvatures `(k1, k2)`, `k1 >= k2`, 1/world unit, at texel `k`, from
    /// S and C (`k1 + i k2 = sqrt(2) rms e^(i (pi S / 2 - pi / 4))`, rms = e^(pi C / 2));
    /// `None` off the surface and on flat points, where S is not defined. Recomputed
    /// rather than stored: two maps fewer (a 4096² analysis: 134 MB).
    pub fn principal_curvatures(&self, k: usize) -> Option<(f32, f32)> {
        let (s, c) = (self.shape_index[k], self.curvedness[k]);
        if !(s.is_finite() && c.is_finite()) {
            return None;
        }
        let r = std::f32::consts::SQRT_2 * (std::f32::consts::FRAC_PI_2 * c).exp();
        let (sin, cos) = (std::f32::consts::FRAC_PI_2 * s - std::f32::consts::FRAC_PI_4).sin_cos();
        Some((r * cos, r * sin))
    }
}

/// Shape index `S = (2/pi) atan2(k1 + k2, k1 - k2)` for `k1 >= k2`: +1 at a convex
/// umbilic (cap), 0 at a symmetric saddle, -1 at a concave umbilic (cup). atan2 settles
/// the umbilic sign where the seed's atan((k1+k2)/(k1-k2)) divides by zero. Call only on
/// points that are not flat (see [`is_flat`]).
#[inline(always)]
pub fn shape_index(k1: f32, k2: f32) -> f32 {
    std::f32::consts::FRAC_2_PI * atan2(k1 + k2, k1 - k2)
}

/// `y.atan2(x)` without a libm call (a call per texel was a tenth of the analysis): the
/// octant reduced to `|t| <= tan(pi/8)` and Cephes' `atanf` polynomial there, within
/// 2 ulp of libm's. Exact at the axes (0, +-pi/2, pi); NaN in, NaN out.
#[inline(always)]
pub fn atan2(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    // 0..1 (0 / 0 is the origin's: 0)
    let a = if hi > 0.0 { lo / hi } else { lo };
    // past tan(pi/8): atan(a) = pi/4 + atan((a - 1) / (a + 1))
    let (t, base) = if a > 0.414_213_57 {
        ((a - 1.0) / (a + 1.0), FRAC_PI_4)
    } else {
        (a, 0.0)
    };
    let z = t * t;
    let p = (((0.080_537_446 * z - 0.138_776_85) * z + 0.199_777_11) * z - 0.333_329_5) * z * t + t;
    let mut r = base + p;
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y.is_sign_negative() {
        r = -r;
    }
    // (min and max pass a NaN over)
    if x.is_nan() || y.is_nan() {
        f32::NAN
    } else {
        r
    }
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
        use rayon::prelude::*;
        // counts of [on the surface, convex, saddle-like, concave, flat], one pass
        let counts = maps
            .shape_index
            .par_iter()
            .zip(&maps.curvedness)
            .fold(
                || [0u64; 5],
                |mut c, (&s, &cv)| {
                    if !cv.is_nan() {
                        c[0] += 1;
                        let k = if s.is_nan() {
                            4
                        } else if s > 0.5 {
                            1
                        } else if s < -0.5 {
                            3
                        } else {
                            2
                        };
                        c[k] += 1;
                    }
                    c
                },
            )
            .reduce(|| [0u64; 5], |a, b| std::array::from_fn(|k| a[k] + b[k]));
        let pct = |k: usize| 100.0 * counts[k] as f64 / counts[0].max(1) as f64;
        ShapeClasses {
            convex: pct(1),
            saddle: pct(2),
            concave: pct(3),
            flat: pct(4),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_curvatures_come_back_from_s_and_c() {
        for (k1, k2) in [(0.3f32, -0.1f32), (2.0, 2.0), (-0.5, -1.5), (1e-3, 0.0), (4.0, -4.0)] {
            let maps = ShapeMaps {
                width: 1,
                height: 1,
                shape_index: vec![shape_index(k1, k2)],
                curvedness: vec![curvedness(k1, k2)],
            };
            let (a, b) = maps.principal_curvatures(0).unwrap();
            let tol = 1e-5 * k1.abs().max(k2.abs());
            assert!((a - k1).abs() < tol && (b - k2).abs() < tol, "{k1} {k2}: {a} {b}");
        }
        let none = ShapeMaps {
            width: 2,
            height: 1,
            shape_index: vec![f32::NAN, f32::NAN],
            curvedness: vec![f32::NEG_INFINITY, f32::NAN],
        };
        assert_eq!(
            (none.principal_curvatures(0), none.principal_curvatures(1)),
            (None, None)
        );
    }

    #[test]
    fn atan2_is_libms_to_two_ulp() {
        let mut worst = 0.0f64;
        for i in 0..=2000 {
            let t = std::f64::consts::PI * (i as f64 / 1000.0 - 1.0);
            for r in [1e-30f32, 1e-3, 1.0, 7.5, 1e20] {
                let (y, x) = ((t.sin() as f32) * r, (t.cos() as f32) * r);
                let (got, want) = (atan2(y, x) as f64, (y as f64).atan2(x as f64));
                worst = worst.max((got - want).abs());
            }
        }
        assert!(worst < 4.0 * f32::EPSILON as f64, "{worst}");
        for (y, x, want) in [
            (0.0, 1.0, 0.0),
            (1.0, 0.0, std::f32::consts::FRAC_PI_2),
            (0.0, -1.0, std::f32::consts::PI),
        ] {
            assert_eq!(atan2(y, x), want);
        }
        assert_eq!(atan2(-1.0, 0.0), -std::f32::consts::FRAC_PI_2);
        assert!(atan2(f32::NAN, 1.0).is_nan() && atan2(1.0, f32::NAN).is_nan());
    }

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
