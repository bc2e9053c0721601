//! The relief contrast curve: how a terrain's linear radiance is shown in an 8-bit image
//! so that the bare relief reads as strongly as a standard hillshade of the same grid
//! (issue 29, item 6; docs/design.md §5.2).
//!
//! The seed's two lights (above the viewer and to its right, 45° each) add up to one
//! high light: seen from above, slopes facing between them cancel, and the bare relief's
//! CIE L* spread is about a third of `gdaldem hillshade`'s (one light at 315°, 45°) on
//! the same DEM. The renderers keep the seed's lights and Phong equation and compute
//! radiance as before (EXR outputs, the Mitsuba cross-check and the parity tests see
//! it unchanged); the 8-bit encoders map each pixel's lightness through [`Tone`], a
//! smooth S-curve in L* about the bare relief's median with the gain at which the bare
//! relief's L* spread, measured on the surface as lit in this view, matches the
//! hillshade's. Hue and chroma ratios are kept (the colour is scaled by the change in
//! luminance), black stays black and white white.

use glam::{Vec3, Vec4};

use crate::camera::Camera;
use crate::shade::Shading;
use crate::surface::{HeightField, Source, Surface};

/// The largest gain the measured curve may take (slope of L* out over L* in at the
/// centre): past it the relief is posterised into black and white.
pub const MAX_GAIN: f64 = 6.0;

/// Entries of [`Tone`]'s luminance table over 0..1.
const TABLE: usize = 4096;

/// Cells sampled per side of the surface when the bare relief is measured.
const MEASURE_SIDE: usize = 256;

/// The gdaldem hillshade the bare relief is matched to: its default sun (azimuth 315°,
/// altitude 45°, degrees).
pub const REFERENCE_SUN: (f32, f32) = (315.0, 45.0);

/// How an 8-bit image shows a terrain's relief (`output.contrast`, `--contrast`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Contrast {
    /// The measured curve ([`relief_tone`]): the bare relief reads as a standard
    /// hillshade of the same grid does (the default for terrain; meshes are not curved).
    #[default]
    Relief,
    /// Radiance as computed, sRGB-encoded (the seed's image).
    None,
    /// A curve of this slope (1..[`MAX_GAIN`]) about the bare relief's median L*.
    Gain(f64),
}

impl Contrast {
    /// `relief`, `none` or a gain 1..[`MAX_GAIN`] (what the flag and the scene key take).
    pub fn parse(text: &str) -> Result<Contrast, String> {
        match text.trim() {
            "relief" => Ok(Contrast::Relief),
            "none" => Ok(Contrast::None),
            t => match t.parse::<f64>() {
                Ok(g) => Contrast::gain(g),
                Err(_) => Err(format!(
                    "{text:?} is not a contrast: give relief (measured, the default), none, or a gain 1..{MAX_GAIN}"
                )),
            },
        }
    }

    /// A fixed gain, checked: finite and within 1..[`MAX_GAIN`].
    pub fn gain(g: f64) -> Result<Contrast, String> {
        if g.is_finite() && (1.0..=MAX_GAIN).contains(&g) {
            Ok(Contrast::Gain(g))
        } else {
            Err(format!(
                "a contrast gain must be a number within 1..{MAX_GAIN}, got {g}"
            ))
        }
    }
}

/// Relief contrast: an L* S-curve of slope `gain` at L* `centre`, applied to the colour
/// of every pixel an 8-bit image shows.
#[derive(Clone, Debug)]
pub struct Tone {
    /// Slope of the curve at its centre (L* out per L* in; 1 is no change).
    pub gain: f64,
    /// L* (0..100) the curve turns about: the bare relief's median.
    pub centre: f64,
    /// The bare relief's L* standard deviation before the curve.
    pub bare_spread: f64,
    /// The reference hillshade's L* standard deviation the gain was chosen to reach.
    pub target_spread: f64,
    /// True when the gain was measured (false: given by the user).
    pub measured: bool,
    /// Luminance factor Y'/Y at Y = i / (TABLE - 1).
    scale: Box<[f32]>,
}

/// CIE L* (0..100) of relative luminance `y` (0..1).
pub fn lstar(y: f64) -> f64 {
    let f = if y > 216.0 / 24389.0 {
        y.cbrt()
    } else {
        (24389.0 / 27.0 * y + 16.0) / 116.0
    };
    116.0 * f - 16.0
}

/// Relative luminance (0..1) of CIE L* `l` (0..100): [`lstar`]'s inverse.
pub fn luminance_of_lstar(l: f64) -> f64 {
    let f = (l + 16.0) / 116.0;
    if f > 6.0 / 29.0 {
        f * f * f
    } else {
        l * 27.0 / 24389.0
    }
}

/// Relative luminance of linear RGB `c` (Rec. 709 primaries, as sRGB).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// The sharpness k of `tanh(k x) / tanh(k)`, whose slope at 0 is `k / tanh(k)`, for a
/// centre slope `gain` (>= 1; k = 0 is the identity).
fn sharpness(gain: f64) -> f64 {
    if gain <= 1.0 + 1e-9 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 2.0 * gain + 1.0);
    for _ in 0..60 {
        let k = 0.5 * (lo + hi);
        if k / k.tanh() < gain {
            lo = k;
        } else {
            hi = k;
        }
    }
    0.5 * (lo + hi)
}

/// `tanh(k x) / tanh(k)` for x in -1..1 (x itself when k is 0).
fn bend(x: f64, k: f64) -> f64 {
    if k == 0.0 {
        x
    } else {
        (k * x).tanh() / k.tanh()
    }
}

/// L* through the curve of sharpness `k` about `centre`: each side of the centre is
/// bent by [`bend`] over its own range, so 0 stays 0, 100 stays 100, and the slope at
/// the centre is `k / tanh(k)` from both sides.
fn curve(l: f64, centre: f64, k: f64) -> f64 {
    let l = l.clamp(0.0, 100.0);
    if l >= centre {
        let room = (100.0 - centre).max(1e-9);
        centre + room * bend((l - centre) / room, k)
    } else {
        let room = centre.max(1e-9);
        centre - room * bend((centre - l) / room, k)
    }
}

impl Tone {
    /// The curve of slope `gain` (1..[`MAX_GAIN`]) at L* `centre`, with the spreads it
    /// was chosen from (for `-v`).
    pub fn new(gain: f64, centre: f64, bare_spread: f64, target_spread: f64, measured: bool) -> Tone {
        let k = sharpness(gain);
        let centre = centre.clamp(1.0, 99.0);
        let scale = (0..TABLE)
            .map(|i| {
                let y = i as f64 / (TABLE - 1) as f64;
                if y <= 0.0 {
                    // the limit of Y'/Y at black: the curve's slope there in luminance
                    let dy = 1e-6;
                    (luminance_of_lstar(curve(lstar(dy), centre, k)) / dy) as f32
                } else {
                    (luminance_of_lstar(curve(lstar(y), centre, k)) / y) as f32
                }
            })
            .collect();
        Tone {
            gain,
            centre,
            bare_spread,
            target_spread,
            measured,
            scale,
        }
    }

    /// The curve as the viewer's blit (`shaders/blit.wgsl`) takes it: centre L*,
    /// sharpness k, 1 when there is a curve, 0.
    pub fn uniform(tone: Option<&Tone>) -> [f32; 4] {
        match tone {
            Some(t) => [t.centre as f32, sharpness(t.gain) as f32, 1.0, 0.0],
            None => [50.0, 0.0, 0.0, 0.0],
        }
    }

    /// Linear colour `c` with its lightness through the curve (hue and chroma ratios
    /// kept: the colour is scaled by the luminance's change).
    #[inline]
    pub fn apply(&self, c: Vec3) -> Vec3 {
        let y = luminance(c).clamp(0.0, 1.0) * (TABLE - 1) as f32;
        let i = (y as usize).min(TABLE - 2);
        let t = y - i as f32;
        let s = self.scale[i] + (self.scale[i + 1] - self.scale[i]) * t;
        c * s
    }

    /// [`Tone::apply`] on premultiplied linear RGBA pixels (alpha kept), on this core.
    pub fn apply_rows(&self, pixels: &mut [Vec4]) {
        for p in pixels {
            if p.w > 0.0 {
                // covered pixels (alpha 1) need no division
                let c = if p.w == 1.0 { p.truncate() } else { p.truncate() / p.w };
                *p = (self.apply(c) * p.w).extend(p.w);
            }
        }
    }

    /// [`Tone::apply_rows`] on every core.
    pub fn apply_pixels(&self, pixels: &mut [Vec4]) {
        use rayon::prelude::*;
        pixels.par_chunks_mut(4096).for_each(|chunk| self.apply_rows(chunk));
    }

    /// One line for `-v` and the legend.
    pub fn describe(&self) -> String {
        if self.measured {
            format!(
                "relief contrast {:.2}x about L* {:.0} (measured: the bare relief's L* spread {:.1} brought to {:.1}, a {}°/{}° hillshade's of the same grid; --contrast none turns it off)",
                self.gain, self.centre, self.bare_spread, self.target_spread, REFERENCE_SUN.0, REFERENCE_SUN.1
            )
        } else {
            format!("relief contrast {:.2}x about L* {:.0} (given)", self.gain, self.centre)
        }
    }
}

/// L* of the bare relief (grey material, no layers, the scene's lights in `camera`'s
/// view) and of the reference hillshade at up to [`MEASURE_SIDE`]² points of `hf`.
fn bare_and_reference(hf: &HeightField, shading: &Shading, camera: &Camera) -> (Vec<f64>, Vec<f64>) {
    let lighting = shading.lighting_world(camera);
    let reference = crate::shade::sun_direction(REFERENCE_SUN.0, REFERENCE_SUN.1);
    let v = camera.view_to_world(Vec3::Z).normalize();
    let m = shading.material;
    let (nx, ny) = (hf.width.clamp(2, MEASURE_SIDE), hf.height.clamp(2, MEASURE_SIDE));
    // L* of each code gdaldem writes (1 + 254 cos), shown as sRGB
    let code_lstar: Vec<f64> = (0..256)
        .map(|k| lstar(f64::from(crate::colormap::srgb_to_linear(k as f32 / 255.0))))
        .collect();
    use rayon::prelude::*;
    let rows: Vec<(Vec<f64>, Vec<f64>)> = (0..ny)
        .into_par_iter()
        .map(|j| {
            let (mut bare, mut hill) = (Vec::with_capacity(nx), Vec::with_capacity(nx));
            for i in 0..nx {
                let uv = glam::Vec2::new((i as f32 + 0.5) / nx as f32, (j as f32 + 0.5) / ny as f32);
                let Some(n) = hf.normal_at_uv(uv) else { continue };
                let c = crate::shade::lanes::shade_brdf(n, v, m.od, &m, &lighting);
                bare.push(lstar(f64::from(luminance(c)).clamp(0.0, 1.0)));
                let code = (1.0 + 254.0 * n.dot(reference).max(0.0)).round() as usize;
                hill.push(code_lstar[code.min(255)]);
            }
            (bare, hill)
        })
        .collect();
    rows.into_iter()
        .fold((Vec::new(), Vec::new()), |(mut b, mut h), (rb, rh)| {
            b.extend(rb);
            h.extend(rh);
            (b, h)
        })
}

/// Standard deviation of `v`.
fn spread(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}

/// The median of `v` (50 when empty).
fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 50.0;
    }
    let mut s = v.to_vec();
    let mid = s.len() / 2;
    *s.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The measured relief contrast of a heightfield `surface` seen by `camera` under
/// `shading`'s lights: the gain (1..[`MAX_GAIN`]) at which the bare relief's L* spread
/// reaches the reference hillshade's, or the `given` gain about the measured centre.
/// None for meshes, and where the bare relief already reads as strongly (gain 1).
pub fn relief_tone(surface: &Surface, shading: &Shading, camera: &Camera, given: Option<f64>) -> Option<Tone> {
    let Source::HeightField(hf) = &surface.source else {
        return None;
    };
    let (bare, hill) = bare_and_reference(hf, shading, camera);
    let (centre, have, target) = (median(&bare), spread(&bare), spread(&hill));
    if let Some(g) = given {
        return (g > 1.0).then(|| Tone::new(g, centre, have, target, false));
    }
    if bare.len() < 16 || have <= 1e-6 || have >= target {
        return None;
    }
    // the spread through a curve, from a histogram of the bare L* (bins of 0.05)
    let mut counts = vec![0u32; 2001];
    for &l in &bare {
        counts[(l.clamp(0.0, 100.0) * 20.0).round() as usize] += 1;
    }
    let bins: Vec<(f64, f64)> = counts
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(i, &c)| (i as f64 / 20.0, f64::from(c)))
        .collect();
    let spread_at = |g: f64| {
        let k = sharpness(g);
        let (mut n, mut s, mut s2) = (0.0, 0.0, 0.0);
        for &(l, c) in &bins {
            let x = curve(l, centre, k);
            (n, s, s2) = (n + c, s + c * x, s2 + c * x * x);
        }
        (s2 / n - (s / n) * (s / n)).max(0.0).sqrt()
    };
    let (mut lo, mut hi) = (1.0f64, MAX_GAIN);
    if spread_at(hi) <= target {
        lo = hi;
    } else {
        for _ in 0..30 {
            let g = 0.5 * (lo + hi);
            if spread_at(g) < target {
                lo = g;
            } else {
                hi = g;
            }
        }
        lo = hi;
    }
    Some(Tone::new(lo, centre, have, target, true))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_keeps_its_ends_and_its_centre_and_has_its_gain() {
        for gain in [1.0, 1.5, 3.0, MAX_GAIN] {
            let k = sharpness(gain);
            for centre in [20.0, 50.0, 75.0] {
                assert!(curve(0.0, centre, k).abs() < 1e-9);
                assert!((curve(100.0, centre, k) - 100.0).abs() < 1e-9);
                assert!((curve(centre, centre, k) - centre).abs() < 1e-9);
                let d = 1e-4;
                let slope = (curve(centre + d, centre, k) - curve(centre - d, centre, k)) / (2.0 * d);
                assert!((slope - gain).abs() < 1e-3 * gain, "slope {slope} for gain {gain}");
                // monotone
                let mut last = -1.0;
                for i in 0..=1000 {
                    let l = curve(i as f64 / 10.0, centre, k);
                    assert!(l >= last, "not monotone at {i}");
                    last = l;
                }
            }
        }
    }

    #[test]
    fn a_tone_keeps_hue_black_and_white_and_gain_one_changes_nothing() {
        let t = Tone::new(3.0, 70.0, 4.0, 12.0, true);
        let c = Vec3::new(0.2, 0.4, 0.1);
        let out = t.apply(c);
        assert!((out.x / out.y - c.x / c.y).abs() < 1e-5 && (out.z / out.y - c.z / c.y).abs() < 1e-5);
        assert!(t.apply(Vec3::ZERO).length() < 1e-6);
        assert!((luminance(t.apply(Vec3::ONE)) - 1.0).abs() < 1e-3);
        // darker below the centre, brighter above
        let at = |l: f64| lstar(f64::from(luminance(t.apply(Vec3::splat(luminance_of_lstar(l) as f32))))) - l;
        assert!(at(50.0) < -5.0 && at(85.0) > 5.0 && at(70.0).abs() < 0.5);
        let one = Tone::new(1.0, 70.0, 4.0, 4.0, true);
        for y in [0.01f32, 0.2, 0.5, 0.9] {
            assert!((one.apply(Vec3::splat(y)).x - y).abs() < 1e-4 * y.max(0.01));
        }
        for l in [0.0, 30.0, 99.0] {
            assert!((lstar(luminance_of_lstar(l)) - l).abs() < 1e-9);
        }
    }
}
