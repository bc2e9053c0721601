//! Colour maps for data-driven diffuse colour: a 256-entry linear-RGB table per map,
//! so the CPU and the GPU interpolate the same table.

use glam::Vec3;

/// Entries per colour table.
pub const LUT_SIZE: usize = 256;

/// The colour maps drape knows by name.
pub const NAMES: &[&str] = &[
    "viridis",
    "magma",
    "inferno",
    "plasma",
    "cividis",
    "turbo",
    "greys",
    "terrain",
    "blues",
    "red_blue",
    "shape_index",
    "curvedness",
    "copper_gold",
    "terrain_hue",
];

/// OKLab lightness of [`ColorMap::named`]`("terrain_hue")`: about the default grey
/// Od 0.7's (0.89), a little darker so that its chroma stays in the sRGB gamut.
pub const TERRAIN_HUE_LIGHTNESS: f64 = 0.84;

/// Relative luminance (CIE Y, linear) of every `terrain_hue` entry: L* 82.
pub const TERRAIN_HUE_LUMINANCE: f64 = 0.6;

/// OKLab chroma of `terrain_hue`: the most its hues (155 to 65 degrees) keep in gamut
/// at [`TERRAIN_HUE_LIGHTNESS`].
pub const TERRAIN_HUE_CHROMA: f64 = 0.085;

/// Linear sRGB of OKLab lightness `l`, chroma `c` and hue `h` (degrees), by Björn
/// Ottosson's matrices.
pub fn oklch_to_linear(l: f64, c: f64, h: f64) -> [f64; 3] {
    let (a, b) = (c * h.to_radians().cos(), c * h.to_radians().sin());
    let l_ = l + 0.396_337_777_4 * a + 0.215_803_757_3 * b;
    let m_ = l - 0.105_561_345_8 * a - 0.063_854_172_8 * b;
    let s_ = l - 0.089_484_177_5 * a - 1.291_485_548_0 * b;
    let (l3, m3, s3) = (l_ * l_ * l_, m_ * m_ * m_, s_ * s_ * s_);
    [
        4.076_741_662_1 * l3 - 3.307_711_591_3 * m3 + 0.230_969_929_2 * s3,
        -1.268_438_004_6 * l3 + 2.609_757_401_1 * m3 - 0.341_319_396_5 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_614_7 * m3 + 1.707_614_701_0 * s3,
    ]
}

/// sRGB-encoded 8-bit component to linear.
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear component to sRGB encoding (both 0..1).
#[inline]
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// The 8-bit sRGB code of linear `c`: `round(255 * linear_to_srgb(c))`, what every PNG
/// drape writes holds, by [`Srgb8`]'s tables (exactly the values of the formula: the
/// tests check every f32 around each threshold), so no `powf` per channel.
#[inline]
pub fn srgb8(c: f32) -> u8 {
    Srgb8::get().encode(c)
}

/// Mantissa bits of a linear value that index [`Srgb8`]'s table.
const SRGB8_MANTISSA_BITS: u32 = 8;

/// The smallest power of two [`Srgb8`]'s table covers: below it every code is 0 (the
/// first threshold, 0.5 / 255 / 12.92 = 1.5e-4, lies above 2^-13 = 1.2e-4).
const SRGB8_MIN_EXPONENT: i32 = -13;

/// The linear-to-sRGB 8-bit encoder: a table indexed by a value's exponent and top
/// [`SRGB8_MANTISSA_BITS`] mantissa bits, 2^-13 to 1 (3329 buckets, each at most 1/256 of
/// its value wide), holding the code at the bucket's low end, and the 255 linear
/// thresholds where the code steps up (plus +inf). The code changes by at most 0.44 per
/// bucket (its slope in log c is at most 112), so one comparison with the next threshold
/// finishes it. Get it once per row with [`Srgb8::get`] where many values are encoded.
pub struct Srgb8 {
    lut: Box<[u8]>,
    thresholds: [f32; 256],
}

impl Srgb8 {
    /// The encoder (built on first use).
    pub fn get() -> &'static Srgb8 {
        static T: std::sync::OnceLock<Srgb8> = std::sync::OnceLock::new();
        T.get_or_init(|| {
            let t = srgb8_thresholds();
            let base = Srgb8::base_bits();
            let buckets = ((1.0f32.to_bits() - base) >> (23 - SRGB8_MANTISSA_BITS)) as usize + 1;
            let code = |c: f32| t.partition_point(|&x| x <= c);
            let lut: Box<[u8]> = (0..buckets)
                .map(|i| {
                    let lo = f32::from_bits(base + ((i as u32) << (23 - SRGB8_MANTISSA_BITS)));
                    let hi = f32::from_bits(base + (((i as u32 + 1) << (23 - SRGB8_MANTISSA_BITS)) - 1)).min(1.0);
                    assert!(code(hi) <= code(lo) + 1, "sRGB bucket {i} spans two thresholds");
                    code(lo) as u8
                })
                .collect();
            assert!(
                t[0] > f32::from_bits(base),
                "the first sRGB threshold lies in the table"
            );
            let mut thresholds = [f32::INFINITY; 256];
            thresholds[..255].copy_from_slice(&t);
            Srgb8 { lut, thresholds }
        })
    }

    /// The bit pattern of 2^[`SRGB8_MIN_EXPONENT`], the table's first bucket.
    const fn base_bits() -> u32 {
        ((127 + SRGB8_MIN_EXPONENT) as u32) << 23
    }

    /// The code of linear `c` ([`srgb8`]); NaN and values below 0 give 0, above 1 255.
    #[inline]
    pub fn encode(&self, c: f32) -> u8 {
        if c.is_nan() || c <= 0.0 {
            return 0;
        }
        let bits = c.min(1.0).to_bits();
        let Some(above) = bits.checked_sub(Srgb8::base_bits()) else {
            return 0;
        };
        let code = self.lut[(above >> (23 - SRGB8_MANTISSA_BITS)) as usize];
        code + (self.thresholds[code as usize] <= f32::from_bits(bits)) as u8
    }
}

/// `round(255 * linear_to_srgb(c))` by the formula (the reference for [`srgb8`]).
#[inline]
pub fn srgb8_formula(c: f32) -> u8 {
    (linear_to_srgb(c).clamp(0.0, 1.0) * 255.0).round() as u8
}

/// For k = 1..=255 the smallest f32 in [0, 1] whose code is at least k.
fn srgb8_thresholds() -> [f32; 255] {
    let mut t = [0.0f32; 255];
    for (k, out) in t.iter_mut().enumerate() {
        let want = k as u8 + 1;
        // bisection over the bit patterns of [0, 1] (ordered like the floats)
        let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if srgb8_formula(f32::from_bits(mid)) >= want {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        *out = f32::from_bits(lo);
    }
    t
}

/// A colour table, linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorMap {
    /// Name it was made from.
    pub name: String,
    /// `LUT_SIZE` linear-RGB entries from t = 0 to t = 1.
    pub lut: Vec<Vec3>,
}

/// Piecewise-linear interpolation between sRGB colour stops `(t, [r, g, b])`.
fn stops(t: f64, stops: &[(f64, [f64; 3])]) -> [f64; 3] {
    for w in stops.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        if t <= t1 {
            let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
            return [
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
                a[2] + f * (b[2] - a[2]),
            ];
        }
    }
    stops[stops.len() - 1].1
}

/// Hypsometric tint: green lowlands, yellow, brown, white peaks.
const TERRAIN: [(f64, [f64; 3]); 5] = [
    (0.0, [0.20, 0.45, 0.20]),
    (0.3, [0.55, 0.70, 0.35]),
    (0.55, [0.85, 0.80, 0.50]),
    (0.8, [0.60, 0.45, 0.30]),
    (1.0, [0.97, 0.97, 0.97]),
];

/// The seed's shape-index map over t = (S + 1) / 2: concave purple (S = -1), saddle
/// gray (|S| = 0.5), minimal saddle black (S = 0), convex cyan (S = +1).
const SHAPE_INDEX: [(f64, [f64; 3]); 5] = [
    (0.0, [0.58, 0.18, 0.80]),
    (0.25, [0.55, 0.55, 0.55]),
    (0.5, [0.0, 0.0, 0.0]),
    (0.75, [0.55, 0.55, 0.55]),
    (1.0, [0.0, 0.95, 1.0]),
];

/// Copper's to gold's reflectance at normal incidence (F0, linear RGB, as in Hoffman's
/// "Physics and Math of Shading" tables), for Cook–Torrance's Os blended by data (the
/// seed's Figure 2.25); stored as sRGB stops like the other maps.
const COPPER_GOLD_LINEAR: [[f64; 3]; 2] = [[0.955, 0.638, 0.538], [1.0, 0.766, 0.336]];

/// The seed's curvedness map (a black-body-like scale): black, blue, cyan, white.
const CURVEDNESS: [(f64, [f64; 3]); 4] = [
    (0.0, [0.0, 0.0, 0.0]),
    (0.35, [0.05, 0.15, 0.95]),
    (0.7, [0.0, 0.9, 1.0]),
    (1.0, [1.0, 1.0, 1.0]),
];

impl ColorMap {
    /// The named map, or `None` for an unknown name (see [`NAMES`]).
    pub fn named(name: &str) -> Option<ColorMap> {
        let gradient = match name {
            "viridis" => Some(colorous::VIRIDIS),
            "magma" => Some(colorous::MAGMA),
            "inferno" => Some(colorous::INFERNO),
            "plasma" => Some(colorous::PLASMA),
            "cividis" => Some(colorous::CIVIDIS),
            "turbo" => Some(colorous::TURBO),
            "greys" => Some(colorous::GREYS),
            "blues" => Some(colorous::BLUES),
            "red_blue" => Some(colorous::RED_BLUE),
            "terrain" => None,
            "shape_index" => None,
            "curvedness" => None,
            "copper_gold" => None,
            "terrain_hue" => None,
            _ => return None,
        };
        let lut = (0..LUT_SIZE)
            .map(|k| {
                let t = k as f64 / (LUT_SIZE - 1) as f64;
                let srgb = match gradient {
                    Some(g) => {
                        let c = g.eval_continuous(t);
                        [c.r as f64 / 255.0, c.g as f64 / 255.0, c.b as f64 / 255.0]
                    }
                    None if name == "terrain_hue" => {
                        // one lightness, hue from green (low) through yellow to tan (high):
                        // colour as hue and chroma, lightness left to the shading
                        let c = oklch_to_linear(TERRAIN_HUE_LIGHTNESS, TERRAIN_HUE_CHROMA, 155.0 - 90.0 * t);
                        // OKLab's lightness is near, not exactly, CIE's: scaled to one
                        // relative luminance, so L* is one value along the whole map
                        let y = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
                        c.map(|v| linear_to_srgb((v * TERRAIN_HUE_LUMINANCE / y) as f32) as f64)
                    }
                    None if name == "copper_gold" => {
                        // linear blend of the two metals' F0 (not of their sRGB codes)
                        let [a, b] = COPPER_GOLD_LINEAR;
                        let l = |k: usize| a[k] + t * (b[k] - a[k]);
                        [
                            linear_to_srgb(l(0) as f32) as f64,
                            linear_to_srgb(l(1) as f32) as f64,
                            linear_to_srgb(l(2) as f32) as f64,
                        ]
                    }
                    None => stops(
                        t,
                        match name {
                            "shape_index" => &SHAPE_INDEX,
                            "curvedness" => &CURVEDNESS,
                            _ => &TERRAIN,
                        },
                    ),
                };
                Vec3::new(
                    srgb_to_linear(srgb[0] as f32),
                    srgb_to_linear(srgb[1] as f32),
                    srgb_to_linear(srgb[2] as f32),
                )
            })
            .collect();
        Some(ColorMap {
            name: name.to_string(),
            lut,
        })
    }

    /// Linear colour at `t` in 0..1 (clamped), interpolating the table.
    #[inline(always)]
    pub fn eval(&self, t: f32) -> Vec3 {
        let x = t.clamp(0.0, 1.0) * (LUT_SIZE - 1) as f32;
        // x >= 0 (NaN becomes 0): truncation is floor, without a libm call
        let i = (x as usize).min(LUT_SIZE - 2);
        let f = x - i as f32;
        self.lut[i].lerp(self.lut[i + 1], f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terrain_hue_keeps_one_lightness() {
        let m = ColorMap::named("terrain_hue").unwrap();
        let y = |c: Vec3| 0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z;
        let ys: Vec<f32> = m.lut.iter().map(|c| y(*c)).collect();
        let (lo, hi) = ys.iter().fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
        // one relative luminance (the table is linear f32, from 8-bit-free values)
        assert!(hi / lo < 1.001, "{lo} .. {hi}");
        assert!(m.lut.iter().all(|c| c.min_element() > 0.0 && c.max_element() < 1.0));
        // and it is a colour: green at the low end, tan at the high
        let (a, b) = (m.lut[0], m.lut[LUT_SIZE - 1]);
        assert!(a.y > a.x && b.x > b.z, "{a} {b}");
    }

    #[test]
    fn srgb8_equals_the_formula_around_every_threshold_and_across_the_range() {
        for &t in &Srgb8::get().thresholds[..255] {
            let b = t.to_bits();
            for d in 0..8192u32 {
                for x in [f32::from_bits(b.saturating_sub(d)), f32::from_bits(b + d)] {
                    assert_eq!(srgb8(x), srgb8_formula(x), "at {x:e}");
                }
            }
        }
        for b in (0..=1.0f32.to_bits()).step_by(4099) {
            let x = f32::from_bits(b);
            assert_eq!(srgb8(x), srgb8_formula(x), "at {x:e}");
        }
        for x in [f32::NAN, -1.0, -0.0, 2.0, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(srgb8(x), srgb8_formula(x), "at {x}");
        }
    }

    #[test]
    #[ignore = "exhaustive over every f32 in [0, 1] (about 1e9 values, tens of seconds)"]
    fn srgb8_equals_the_formula_everywhere() {
        use rayon::prelude::*;
        let bad = (0..=1.0f32.to_bits())
            .into_par_iter()
            .filter(|&b| srgb8(f32::from_bits(b)) != srgb8_formula(f32::from_bits(b)))
            .count();
        assert_eq!(bad, 0);
    }

    #[test]
    fn srgb_round_trip_and_names() {
        for k in 0..=255 {
            let c = k as f32 / 255.0;
            assert!((linear_to_srgb(srgb_to_linear(c)) - c).abs() < 1e-5);
        }
        for n in NAMES {
            let m = ColorMap::named(n).unwrap();
            assert_eq!(m.lut.len(), LUT_SIZE);
        }
        assert!(ColorMap::named("nope").is_none());
        let g = ColorMap::named("greys").unwrap();
        assert!(g.eval(0.0).x > g.eval(1.0).x, "greys runs white to black");
    }
}
