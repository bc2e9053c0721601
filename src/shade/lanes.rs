//! The Phong model (seed eq. 2.5; docs/design.md §5), the definition
//! `shaders/drape.wgsl` mirrors (`fn phong`): [`phong`] for one point, [`phong_lanes`]
//! over `L` points at once (structure of arrays; [`phong`] is it with one lane), and the
//! specular power, written as straight-line loops over lanes that the compiler turns into SIMD,
//! so a kernel that shades many points (the plan kernel) runs several per instruction.
//! Each lane computes exactly what the scalar expression computes, operation for
//! operation: a lane's result does not depend on the lane count.

use glam::Vec3;

use super::phong::{Lighting, Material};

/// Three coordinates of `L` vectors: `v[axis][lane]`.
pub type Lanes3<const L: usize> = [[f32; L]; 3];

/// Lane-wise dot product, summed x, y, z in that order (as `glam::Vec3::dot`).
#[inline(always)]
pub fn dot<const L: usize>(a: &Lanes3<L>, b: &Lanes3<L>) -> [f32; L] {
    std::array::from_fn(|i| (a[0][i] * b[0][i]) + (a[1][i] * b[1][i]) + (a[2][i] * b[2][i]))
}

/// Lane-wise `v * (1 / |v|)` (as `glam::Vec3::normalize`).
#[inline(always)]
pub fn normalize<const L: usize>(v: &Lanes3<L>) -> Lanes3<L> {
    let d = dot(v, v);
    let rcp: [f32; L] = std::array::from_fn(|i| 1.0 / d[i].sqrt());
    std::array::from_fn(|k| std::array::from_fn(|i| v[k][i] * rcp[i]))
}

/// `x^n` lane by lane for `x` in 0..1 ([`specular_power`] is it with one lane): by
/// repeated squaring when `n` is a whole number up to 4096, with 0 for every `x` whose
/// power is below 2^-100 ([`specular_cut`]), so no product is ever subnormal (subnormal
/// arithmetic costs a hundred cycles) and no lane needs a test per squaring; else `powf`.
#[inline(always)]
pub fn specular_power_lanes<const L: usize>(x: [f32; L], n: f32) -> [f32; L] {
    // a whole number up to 4096 (no libm trunc: the range is checked first)
    if !((0.0..=4096.0).contains(&n) && n == n as u32 as f32) {
        return x.map(|x| x.powf(n));
    }
    let cut = specular_cut(n);
    // every factor and partial product lies between x^n >= 2^-100 and 1
    let (mut r, mut b, mut e) = ([1.0f32; L], x.map(|x| if x < cut { 0.0 } else { x }), n as u32);
    loop {
        if e & 1 == 1 {
            for i in 0..L {
                r[i] *= b[i];
            }
        }
        e >>= 1;
        if e == 0 {
            return r;
        }
        for v in b.iter_mut() {
            *v *= *v;
        }
    }
}

/// The `x` below which `x^n < 2^-100` (`2^(-100 / n)`; 0 for `n = 0`), kept per thread
/// for the last `n` asked, as a kernel asks for one `n` millions of times.
#[inline]
pub fn specular_cut(n: f32) -> f32 {
    thread_local! {
        static LAST: std::cell::Cell<(u32, f32)> = const { std::cell::Cell::new((0, 0.0)) };
    }
    LAST.with(|last| {
        let (bits, cut) = last.get();
        if bits == n.to_bits() {
            return cut;
        }
        let cut = if n > 0.0 { (-100.0 / n).exp2() } else { 0.0 };
        last.set((n.to_bits(), cut));
        cut
    })
}

/// Toksvig's highlight of a filtered normal (1994; "Mipmapping normal maps", 2005): a
/// sample whose normals spread with slope variance `spread` (both axes) within it
/// reflects each light into a lobe widened by it. Phong's `cos^n` is a Gaussian of
/// variance `1/n` per axis about R, and R turns twice as far as N, so the lobe's becomes
/// `1/n + 2 spread`: the exponent `n' = n / (1 + 2 n spread)`, its peak lowered by
/// `n'/n` so that it reflects the same energy. Returns `(n', n'/n)`; `(n, 1)` at 0.
#[inline(always)]
pub fn toksvig(n: f32, spread: f32) -> (f32, f32) {
    let k = 1.0 / (1.0 + (2.0 * n) * spread.max(0.0));
    (n * k, k)
}

/// The least change [`spread_matters`] counts: 5 % of a lobe's exponent (Phong) or of
/// its squared roughness (Cook–Torrance), at the spot tops where the spread is largest.
pub const SPREAD_VISIBLE: f32 = 0.05;

/// The smallest footprint, in spot sigmas, whose spread [`spread_shows`] carries.
/// Measured on a flat DEM at one sample a pixel (tests/quality.rs,
/// `filtered_normals_light_their_highlights_as_the_bumps_do`), the highlight's radiance
/// RMSE against 16 x 16 samples without the spread is 0.0031 at a quarter sigma (spots
/// of 4 samples) and the spread halves it (0.0014); at a sixth it is 0.0014 (0.0008 with
/// it), a third of an 8-bit level, and on the default scene (a tenth and under) carrying
/// it moves the 8-bit RMSE from 0.342 to 0.339 levels for 20 % more time.
pub const SPREAD_MIN_FOOTPRINT: f64 = 0.25;

/// True when normals spread by up to `spread` (slope variance) within a sample change
/// the highlight of material `m` by [`SPREAD_VISIBLE`] or more; below it the maps need
/// not carry the spread at all.
pub fn spread_matters(m: &Material, spread: f32) -> bool {
    match m.brdf {
        super::phong::Brdf::Phong => 1.0 - toksvig(m.n, spread).1 >= SPREAD_VISIBLE,
        super::phong::Brdf::CookTorrance => spread >= SPREAD_VISIBLE * m.roughness * m.roughness,
    }
}

/// True when a layer of spots `spots` under gain `gain`, seen through a footprint of
/// side `footprint` (world units), can spread its normals enough to change a highlight of
/// `m` visibly: a footprint of [`SPREAD_MIN_FOOTPRINT`] sigmas or more, and
/// [`spread_matters`] of [`crate::spots::SpotParams::spread_bound`] (always where the
/// material `varies` with data). Else a renderer need not carry the spread, which costs a
/// second moment per spot factor and a power per sample.
pub fn spread_shows(m: &Material, varies: bool, spots: &crate::spots::SpotParams, gain: f32, footprint: f64) -> bool {
    // NaN footprints carry none
    if footprint.is_nan() || footprint < SPREAD_MIN_FOOTPRINT * spots.sigma {
        return false;
    }
    let bound = f64::from(gain).powi(2) * spots.spread_bound(footprint);
    varies || spread_matters(m, bound as f32)
}

/// `x^p` lane by lane for `x` in 0..1 and `p` > 0, as `2^(p log2 x)` with a polynomial
/// log2 (the mantissa in [√½, √2), its atanh series to t⁹) and exp2 (a degree-6 series
/// about the nearest integer), within 3e-5 relative of `powf` (f32's rounding of
/// `p log2 x`, up to 100 in size, is most of it; far under 1/255); 0 where the power is
/// below 2^-100 (as [`specular_power_lanes`]) or `x <= 0`. Straight-line code the
/// compiler vectorises, the same operations in every lane.
#[inline(always)]
pub fn pow_lanes<const L: usize>(x: [f32; L], p: [f32; L]) -> [f32; L] {
    // one step at a time over the lanes: loops the compiler turns into SIMD
    let mut e = [0.0f32; L];
    let mut m = [0.0f32; L];
    for i in 0..L {
        let bits = x[i].to_bits();
        let big = (bits & 0x007f_ffff) > 0x0035_04f3; // the mantissa past √2
        e[i] = ((bits >> 23) & 0xff) as i32 as f32 - if big { 126.0 } else { 127.0 };
        let mantissa = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
        m[i] = if big { 0.5 * mantissa } else { mantissa };
    }
    let mut y = [0.0f32; L];
    for i in 0..L {
        let t = (m[i] - 1.0) / (m[i] + 1.0);
        let t2 = t * t;
        let series = t * (1.0 + t2 * (1.0 / 3.0 + t2 * (1.0 / 5.0 + t2 * (1.0 / 7.0 + t2 * (1.0 / 9.0)))));
        y[i] = p[i] * (e[i] + series * (2.0 / std::f32::consts::LN_2));
    }
    let mut out = [0.0f32; L];
    for i in 0..L {
        // 2^y = 2^k 2^f, k the nearest integer (y <= 0 here, clamped to -126), |f| <= 1/2
        let yc = y[i].max(-126.0);
        // floor(yc + 1/2) by truncation (toward zero: one too high below zero)
        let a = yc + 0.5;
        let t = a as i32;
        let k = if (t as f32) > a { t - 1 } else { t };
        let f = (yc - k as f32) * std::f32::consts::LN_2;
        let poly =
            1.0 + f * (1.0 + f * (0.5 + f * (1.0 / 6.0 + f * (1.0 / 24.0 + f * (1.0 / 120.0 + f * (1.0 / 720.0))))));
        let scale = f32::from_bits(((k + 127).max(1) as u32) << 23);
        out[i] = if x[i] > 0.0 && y[i] >= -100.0 {
            poly * scale
        } else {
            0.0
        };
    }
    out
}

/// `I = Ia ka Od + sum_l Ip_l [kd Od max(N.L,0) + ks Os max(R.V,0)^n]` for `L` points:
/// unit shading normals `n`, unit directions to the eye `v`, diffuse colours `od`; the
/// specular term only where N.L > 0, `R = 2(N.L)N - L`. Lights in world space. Where a
/// lane's normals spread within its sample (`spread`, [`toksvig`]), its highlight is
/// Toksvig's, `(n'/n) max(R.V,0)^n'`; lanes of spread 0 are unchanged (the same bits).
#[inline(always)]
pub fn phong_lanes<const L: usize>(
    n: &Lanes3<L>,
    v: &Lanes3<L>,
    od: &Lanes3<L>,
    m: &Material,
    lighting: &Lighting,
    spread: &[f32; L],
) -> Lanes3<L> {
    let amb = lighting.ambient * m.ka;
    let ks_os = m.ks * m.os;
    // grey light on a grey material: the three channels are computed alike, so one is
    // computed and copied (the same bits)
    let grey3 = |v: Vec3| v.x == v.y && v.y == v.z;
    let grey = grey3(amb)
        && grey3(ks_os)
        && lighting.lights.iter().all(|l| grey3(l.intensity))
        && (0..L).all(|i| od[0][i] == od[1][i] && od[1][i] == od[2][i]);
    let channels = if grey { 1 } else { 3 };
    let mut c: Lanes3<L> = [[0.0; L]; 3];
    for k in 0..channels {
        for i in 0..L {
            c[k][i] = amb[k] * od[k][i];
        }
    }
    let spec0 = specular_power_lanes([0.0f32; 1], m.n)[0];
    // Toksvig's exponents and peaks where the normals spread
    let filtered = spread.iter().any(|&s| s > 0.0);
    let lobes: [(f32, f32); L] = if filtered {
        std::array::from_fn(|i| toksvig(m.n, spread[i]))
    } else {
        [(m.n, 1.0); L]
    };
    for l in &lighting.lights {
        let dir = [[l.dir.x; L], [l.dir.y; L], [l.dir.z; L]];
        let ndl = dot(n, &dir);
        let r: Lanes3<L> = std::array::from_fn(|k| std::array::from_fn(|i| (2.0 * ndl[i]) * n[k][i] - l.dir[k]));
        let rdv = dot(&r, v);
        let x: [f32; L] = std::array::from_fn(|i| rdv[i].max(0.0));
        let mut pow = specular_power_lanes::<L>(x, m.n);
        if filtered {
            let wide = pow_lanes(x, lobes.map(|l| l.0));
            for i in 0..L {
                if spread[i] > 0.0 {
                    pow[i] = lobes[i].1 * wide[i];
                }
            }
        }
        let spec: [f32; L] = std::array::from_fn(|i| if rdv[i] > 0.0 { pow[i] } else { spec0 });
        for k in 0..channels {
            for i in 0..L {
                let add = l.intensity[k] * (((m.kd * od[k][i]) * ndl[i]) + (ks_os[k] * spec[i]));
                // adding 0 where N.L <= 0 leaves c as it was (c >= 0): no branch per lane
                c[k][i] += if ndl[i] > 0.0 { add } else { 0.0 };
            }
        }
    }
    if grey {
        (c[1], c[2]) = (c[0], c[0]);
    }
    c
}

/// `I = Ia ka Od + sum_l Ip_l [kd Od max(N.L,0) + ks Os max(R.V,0)^n]`, the specular term
/// only where N.L > 0, `R = 2(N.L)N - L`. `n` unit shading normal, `v` unit direction to
/// the eye, `od` the diffuse colour at this point.
#[inline]
pub fn phong(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting) -> Vec3 {
    phong_filtered(n, v, od, m, lighting, 0.0)
}

/// [`phong`] of a sample whose normals spread by `spread` within it ([`toksvig`]).
#[inline]
pub fn phong_filtered(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting, spread: f32) -> Vec3 {
    let one = |v: Vec3| [[v.x], [v.y], [v.z]];
    let c = phong_lanes::<1>(&one(n), &one(v), &one(od), m, lighting, &[spread]);
    Vec3::new(c[0][0], c[1][0], c[2][0])
}

/// The material's reflection model at one point: [`phong`] or [`cook_torrance`].
#[inline]
pub fn shade_brdf(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting) -> Vec3 {
    shade_brdf_filtered(n, v, od, m, lighting, 0.0)
}

/// [`shade_brdf`] of a sample whose normals spread by `spread` (slope variance, both
/// axes) within it: Phong's lobe by [`toksvig`], Cook–Torrance's Beckmann roughness
/// widened to `sqrt(m² + spread)` (its m² is the facets' mean squared slope, to which
/// the normals' own spread adds).
#[inline]
pub fn shade_brdf_filtered(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting, spread: f32) -> Vec3 {
    match m.brdf {
        super::phong::Brdf::Phong => phong_filtered(n, v, od, m, lighting, spread),
        super::phong::Brdf::CookTorrance if spread > 0.0 => {
            let wide = Material {
                roughness: (m.roughness * m.roughness + spread).sqrt(),
                ..*m
            };
            cook_torrance(n, v, od, &wide, lighting)
        }
        super::phong::Brdf::CookTorrance => cook_torrance(n, v, od, m, lighting),
    }
}

/// Cook–Torrance (1982; the seed's Figure 2.25) in Phong's frame:
/// `I = Ia ka Od + sum_l Ip_l [kd Od N.L + ks pi f N.L]` with the microfacet BRDF
/// `f = F D G / (4 (N.L)(N.V))`: Beckmann `D = exp(-tan^2 a / m^2) / (pi m^2 cos^4 a)`
/// (`a` the angle of the half vector `H` from N, `m` = `roughness`), the V-cavity
/// `G = min(1, 2 (N.H)(N.V) / (V.H), 2 (N.H)(N.L) / (V.H))`, Schlick's
/// `F = F0 + (1 - F0)(1 - V.H)^5` with F0 = Os. The factor pi makes `ks pi f` the lobe
/// Phong's `ks Os cos^n` stands for under the same Ip (Mitsuba: a BSDF of
/// `(kd Od N.L) / pi + ks f N.L` under irradiance `pi Ip`). Only where N.L > 0 and
/// N.V > 0 has the lobe a value.
#[inline]
pub fn cook_torrance(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting) -> Vec3 {
    let mut c = lighting.ambient * m.ka * od;
    let ndv = n.dot(v);
    let m2 = (m.roughness * m.roughness).max(1e-8);
    for l in &lighting.lights {
        let ndl = n.dot(l.dir);
        if ndl <= 0.0 {
            continue;
        }
        let mut add = m.kd * od * ndl;
        if ndv > 0.0 {
            let h = (l.dir + v).normalize();
            let ndh = n.dot(h).max(1e-6);
            let vdh = v.dot(h).max(1e-6);
            let c2 = ndh * ndh;
            let d = ((c2 - 1.0) / (m2 * c2)).exp() / (std::f32::consts::PI * m2 * c2 * c2);
            let g = (2.0 * ndh * ndv / vdh).min(2.0 * ndh * ndl / vdh).min(1.0);
            let f = m.os + (Vec3::ONE - m.os) * (1.0 - vdh).powi(5);
            add += m.ks * std::f32::consts::PI * f * (d * g / (4.0 * ndv));
        }
        c += l.intensity * add;
    }
    c
}

/// `x^n` for `x` in 0..1: by repeated squaring when `n` is a whole number up to 4096
/// (the seed's n = 50 is: several times cheaper than `powf`, within 1e-5 relative of it
/// at n = 128, as each squaring doubles the rounding error), else `powf`. Results below
/// 1e-30 may come back as 0 ([`specular_power_lanes`] with one lane).
#[inline]
pub fn specular_power(x: f32, n: f32) -> f32 {
    specular_power_lanes([x], n)[0]
}

/// Shades `L` heightfield points at once: the lane mirror of
/// [`super::shade_point`]`(&Frame::for_heightfield_normal(n), ..)` with `n` the unit
/// normal of true-elevation gradient `(gx, gy)` under exaggeration `e`
/// ([`crate::surface::HeightField::normal_at_uv`]), tangent-space normals `tn`
/// ([`crate::perturb::LayerStack::tangent_normal`]), unit directions to the eye `v` and
/// diffuse colours `od`. Returns the world shading normals and the linear radiance.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn heightfield_point<const L: usize>(
    gx: &[f32; L],
    gy: &[f32; L],
    e: f32,
    tn: &Lanes3<L>,
    spread: &[f32; L],
    v: &Lanes3<L>,
    od: &Lanes3<L>,
    m: &Material,
    lighting: &Lighting,
) -> (Lanes3<L>, Lanes3<L>) {
    // the geometric normal (-e gx, 1, -e gy), normalised
    let n = normalize(&[
        std::array::from_fn(|i| -e * gx[i]),
        [1.0; L],
        std::array::from_fn(|i| -e * gy[i]),
    ]);
    // the perturbed normal in world space; an unperturbed one is the frame's own (so a
    // chunk of unperturbed points needs no tangent frame)
    let flat: [bool; L] = std::array::from_fn(|i| tn[0][i] == 0.0 && tn[1][i] == 0.0 && tn[2][i] == 1.0);
    let mut w = if flat == [true; L] {
        n
    } else {
        perturbed_normal(&n, tn, &flat)
    };
    // seen from behind: mirrored through the tangent plane
    let nv = dot(&n, v);
    let wn = dot(&w, &n);
    for k in 0..3 {
        for i in 0..L {
            if nv[i] < 0.0 {
                w[k][i] -= (2.0 * wn[i]) * n[k][i];
            }
        }
    }
    let c = phong_lanes(&w, v, od, m, lighting, spread);
    (w, c)
}

/// The world normal of tangent-space normals `tn` in the heightfield frames of unit
/// normals `n` ([`crate::surface::Frame::for_heightfield_normal`]), normalised; `n`
/// itself where `flat`.
#[inline(always)]
fn perturbed_normal<const L: usize>(n: &Lanes3<L>, tn: &Lanes3<L>, flat: &[bool; L]) -> Lanes3<L> {
    // T = normalize_or((n.y, -n.x, 0), X), B = n x T
    let t0: Lanes3<L> = [n[1], std::array::from_fn(|i| -n[0][i]), [0.0; L]];
    let d = dot(&t0, &t0);
    let rcp: [f32; L] = std::array::from_fn(|i| 1.0 / d[i].sqrt());
    let ok: [bool; L] = std::array::from_fn(|i| rcp[i].is_finite() && rcp[i] > 0.0);
    let x_axis = [1.0, 0.0, 0.0];
    let t: Lanes3<L> =
        std::array::from_fn(|k| std::array::from_fn(|i| if ok[i] { t0[k][i] * rcp[i] } else { x_axis[k] }));
    let b: Lanes3<L> = [
        std::array::from_fn(|i| n[1][i] * t[2][i] - t[1][i] * n[2][i]),
        std::array::from_fn(|i| n[2][i] * t[0][i] - t[2][i] * n[0][i]),
        std::array::from_fn(|i| n[0][i] * t[1][i] - t[0][i] * n[1][i]),
    ];
    let w0: Lanes3<L> = std::array::from_fn(|k| {
        std::array::from_fn(|i| ((t[k][i] * tn[0][i]) + (b[k][i] * tn[1][i])) + (n[k][i] * tn[2][i]))
    });
    let w1 = normalize(&w0);
    std::array::from_fn(|k| std::array::from_fn(|i| if flat[i] { n[k][i] } else { w1[k][i] }))
}

#[cfg(test)]
pub(crate) mod tests {
    use glam::{Vec2, Vec3};

    use super::*;
    use crate::shade::{shade_point, Light, Shading};
    use crate::surface::Frame;

    /// A small deterministic generator (xorshift), values in -1..1.
    pub(crate) fn rng(seed: &mut u64) -> f32 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    /// Two lights, one above and one to the side and behind: coloured (ambient and the
    /// second light), or all grey (the defaults' kind, which [`phong_lanes`] computes one
    /// channel of).
    pub(crate) fn test_lighting(grey: bool) -> Lighting {
        let colour = |c: Vec3| if grey { Vec3::splat(0.6) } else { c };
        Lighting {
            ambient: if grey { Vec3::ONE } else { Vec3::new(1.0, 0.9, 0.8) },
            lights: vec![
                Light {
                    dir: Vec3::new(0.2, 0.9, 0.3).normalize(),
                    intensity: colour(Vec3::splat(0.55)),
                },
                Light {
                    dir: Vec3::new(0.8, 0.3, -0.4).normalize(),
                    intensity: colour(Vec3::new(0.5, 0.55, 0.6)),
                },
            ],
        }
    }

    #[test]
    fn cook_torrance_at_normal_incidence_is_its_closed_form() {
        // l = v = n: H = N, D = 1 / (pi m^2), G = 1, F = F0, so the lobe is
        // ks pi F0 / (4 pi m^2) = ks F0 / (4 m^2)
        let m = Material {
            brdf: crate::shade::Brdf::CookTorrance,
            roughness: 0.4,
            os: Vec3::new(0.955, 0.638, 0.538),
            ..Material::default()
        };
        let l = Lighting {
            ambient: Vec3::splat(0.2),
            lights: vec![Light {
                dir: Vec3::Z,
                intensity: Vec3::splat(0.5),
            }],
        };
        let od = Vec3::splat(0.6);
        let c = cook_torrance(Vec3::Z, Vec3::Z, od, &m, &l);
        let want = 0.2 * m.ka * od + 0.5 * (m.kd * od + m.ks * m.os / (4.0 * 0.4 * 0.4));
        assert!((c - want).abs().max_element() < 1e-5, "{c} vs {want}");
        // rougher: a lower, wider lobe; behind the surface: nothing but ambient
        let rough = Material { roughness: 0.8, ..m };
        assert!(cook_torrance(Vec3::Z, Vec3::Z, od, &rough, &l).x < c.x);
        let below = Lighting {
            lights: vec![Light {
                dir: -Vec3::Z,
                intensity: Vec3::splat(0.5),
            }],
            ..l.clone()
        };
        assert_eq!(cook_torrance(Vec3::Z, Vec3::Z, od, &m, &below), 0.2 * m.ka * od);
    }

    #[test]
    fn eight_lanes_give_the_scalar_shading_of_each_point() {
        let mut seed = 0x9e37_79b9_7f4a_7c15;
        let (coloured, grey) = (test_lighting(false), test_lighting(true));
        let rounds = [
            (50.0, &coloured),
            (7.0, &coloured),
            (12.5, &coloured),
            (0.0, &coloured),
            (50.0, &grey),
        ];
        for (n_exp, lighting) in rounds {
            let all_grey = std::ptr::eq(lighting, &grey);
            let lighting = lighting.clone();
            let shading = Shading {
                material: Material {
                    n: n_exp,
                    ..Material::default()
                },
                lighting_view: lighting.clone(),
                color: None,
                vary: None,
                specular_color: None,
            };
            let stack = crate::perturb::LayerStack::default();
            for _ in 0..200 {
                let e = 1.0 + 3.0 * rng(&mut seed).abs();
                let (mut gx, mut gy) = ([0.0; 8], [0.0; 8]);
                let (mut tn, mut v, mut od) = ([[0.0; 8]; 3], [[0.0; 8]; 3], [[0.0; 8]; 3]);
                let mut want = Vec::new();
                // filtered normals in some lanes: Toksvig's highlight, lane by lane
                let spread: [f32; 8] = std::array::from_fn(|i| if i % 4 == 1 { 0.003 * i as f32 } else { 0.0 });
                for i in 0..8 {
                    let scale = if i == 0 { 0.0 } else { 4.0 };
                    gx[i] = scale * rng(&mut seed);
                    gy[i] = scale * rng(&mut seed);
                    let t = if i % 3 == 0 {
                        Vec3::Z
                    } else {
                        Vec3::new(rng(&mut seed), rng(&mut seed), 1.0).normalize()
                    };
                    let vi = Vec3::new(rng(&mut seed), rng(&mut seed), rng(&mut seed)).normalize();
                    let o = if all_grey {
                        Vec3::splat(0.7)
                    } else {
                        Vec3::new(rng(&mut seed).abs(), rng(&mut seed).abs(), 0.5)
                    };
                    for k in 0..3 {
                        tn[k][i] = t[k];
                        v[k][i] = vi[k];
                        od[k][i] = o[k];
                    }
                    let normal = Vec3::new(-e * gx[i], 1.0, -e * gy[i]).normalize();
                    let frame = Frame::for_heightfield_normal(normal);
                    // shade_point with this tangent normal and colour
                    let (ns, _) = shade_point(&frame, Vec2::ZERO, vi, &stack, &shading, &lighting);
                    let world = if t == Vec3::Z {
                        ns
                    } else {
                        let mut w = crate::shade::world_shading_normal(&frame, t);
                        if frame.n.dot(vi) < 0.0 {
                            w -= 2.0 * w.dot(frame.n) * frame.n;
                        }
                        w
                    };
                    let c = crate::shade::phong_filtered(world, vi, o, &shading.material, &lighting, spread[i]);
                    want.push((world, c));
                }
                let m = &shading.material;
                let plain = heightfield_point(&gx, &gy, e, &tn, &spread, &v, &od, m, &lighting);
                // and what the plan kernel runs: in AVX registers where the CPU has them
                let simd = crate::simd::Avx::detect();
                let fast = crate::shade::heightfield_point8(simd, &gx, &gy, e, &tn, &spread, &v, &od, m, &lighting);
                let kinds = [("lanes", plain), (if simd.is_some() { "avx" } else { "lanes8" }, fast)];
                for (kind, (n, c)) in kinds {
                    for (i, (wn, wc)) in want.iter().enumerate() {
                        let got_n = Vec3::new(n[0][i], n[1][i], n[2][i]);
                        let got_c = Vec3::new(c[0][i], c[1][i], c[2][i]);
                        assert_eq!(got_n, *wn, "{kind}: normal, lane {i}");
                        assert_eq!(got_c, *wc, "{kind}: radiance, lane {i}, n = {n_exp}");
                    }
                }
            }
        }
    }

    #[test]
    fn pow_lanes_is_powf_within_3e_5() {
        let mut worst = 0.0f64;
        for i in 0..20_000 {
            let x = ((i as f32 + 0.5) / 20_000.0).powf(0.25);
            for p in [1.0f32, 3.7, 12.5, 25.0, 49.9, 50.0, 300.0] {
                let got = pow_lanes([x], [p])[0] as f64;
                let want = (x as f64).powf(p as f64);
                if want > 2f64.powi(-90) {
                    worst = worst.max((got - want).abs() / want);
                } else {
                    assert!(got <= 2f64.powi(-89), "{x}^{p}: {got} for {want}");
                }
            }
        }
        assert!(worst < 3e-5, "worst relative error {worst}");
        assert_eq!(pow_lanes([0.0, -0.5, 1.0], [3.0, 2.0, 50.0]), [0.0, 0.0, 1.0]);
    }

    /// Toksvig's lobe is the average of the lobes of normals spread with that variance:
    /// a sample whose normal tilts by a Gaussian of slope variance `spread/2` per axis
    /// reflects, on average, what `(n'/n) cos^n'` gives at its mean normal (checked
    /// where the highlight matters, near its peak, by Monte Carlo over the tilts).
    #[test]
    fn toksvig_is_the_mean_lobe_of_spread_normals() {
        let (n, spread) = (50.0f32, 0.004f32);
        let (np, k) = toksvig(n, spread);
        assert!(
            (np - 50.0 / 1.4).abs() < 1e-4 && (k - 1.0 / 1.4).abs() < 1e-6,
            "{np} {k}"
        );
        assert_eq!(toksvig(n, 0.0), (n, 1.0));
        let m = Material {
            n,
            ka: 0.0,
            kd: 0.0,
            ks: 1.0,
            os: Vec3::ONE,
            ..Material::default()
        };
        let light = Vec3::new(0.0, 0.0, 1.0);
        let l = Lighting {
            ambient: Vec3::ZERO,
            lights: vec![Light {
                dir: light,
                intensity: Vec3::ONE,
            }],
        };
        let mut seed = 0x1234_5678_9abc_def1u64;
        let gauss = |s: &mut u64| {
            let (a, b) = (rng(s).abs().max(1e-9) as f64, rng(s) as f64);
            ((-2.0 * a.ln()).sqrt() * (std::f64::consts::PI * b).cos()) as f32
        };
        let sd = (spread / 2.0).sqrt();
        for view_deg in [0.0f32, 4.0, 8.0, 12.0] {
            let t = view_deg.to_radians();
            let v = Vec3::new(t.sin(), 0.0, t.cos());
            let trials = 200_000;
            let mut mean = 0.0f64;
            for _ in 0..trials {
                let nrm = Vec3::new(sd * gauss(&mut seed), sd * gauss(&mut seed), 1.0).normalize();
                mean += phong(nrm, v, Vec3::ZERO, &m, &l).x as f64;
            }
            let mean = mean / trials as f64;
            let got = phong_filtered(Vec3::Z, v, Vec3::ZERO, &m, &l, spread).x as f64;
            let plain = phong(Vec3::Z, v, Vec3::ZERO, &m, &l).x as f64;
            assert!(
                (got - mean).abs() < 0.02 + 0.08 * mean,
                "view {view_deg} deg: Toksvig {got}, the spread normals' mean {mean}, the mean normal's {plain}"
            );
        }
    }

    fn lighting(dirs: &[Vec3]) -> Lighting {
        Lighting {
            ambient: Vec3::ONE,
            lights: dirs
                .iter()
                .map(|d| Light {
                    dir: d.normalize(),
                    intensity: Vec3::splat(0.6),
                })
                .collect(),
        }
    }

    #[test]
    fn hand_computed_pixels() {
        let m = Material::default();
        let od = m.od;
        // Normal toward the viewer, lights above (0,1,1) and right (1,0,1).
        let l = lighting(&[Vec3::new(0.0, 1.0, 1.0), Vec3::new(1.0, 0.0, 1.0)]);
        let c = phong(Vec3::Z, Vec3::Z, od, &m, &l);
        // ambient 1*0.15*0.7 = 0.105; each light: N.L = 1/sqrt2, R = (0,-1,1)/sqrt2 or
        // (-1,0,1)/sqrt2, R.V = 1/sqrt2 -> (0.7071)^50 = 2^-25.
        let ndl = std::f32::consts::FRAC_1_SQRT_2;
        let spec = 0.3 * (0.5f32).powf(25.0);
        let expect = 0.105 + 2.0 * 0.6 * (0.7 * 0.7 * ndl + spec);
        assert!((c.x - expect).abs() < 1e-6, "{} vs {expect}", c.x);
        // Mirror direction: normal halfway between L and V gives the full highlight.
        let l1 = lighting(&[Vec3::new(0.0, 1.0, 1.0)]);
        let n = (Vec3::new(0.0, 1.0, 1.0).normalize() + Vec3::Z).normalize();
        let c = phong(n, Vec3::Z, od, &m, &l1);
        let ndl = n.dot(Vec3::new(0.0, 1.0, 1.0).normalize());
        let expect = 0.105 + 0.6 * (0.7 * 0.7 * ndl + 0.3 * 1.0);
        assert!((c.x - expect).abs() < 1e-5, "{} vs {expect}", c.x);
    }

    #[test]
    fn specular_power_matches_powf() {
        for n in [0.0f32, 1.0, 2.0, 7.0, 50.0, 128.0, 2.5, 50.5] {
            for k in 0..=1000 {
                let x = k as f32 / 1000.0;
                let (a, b) = (specular_power(x, n), x.powf(n));
                // each squaring doubles the relative error: 2^7 ulps at n = 128
                assert!((a - b).abs() <= 2e-5 * b + 1e-30, "{x}^{n}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn light_behind_the_surface_adds_nothing() {
        let m = Material::default();
        let l = lighting(&[Vec3::new(0.0, 0.0, -1.0)]);
        let c = phong(Vec3::Z, Vec3::Z, m.od, &m, &l);
        assert!((c - Vec3::splat(0.105)).length() < 1e-6);
        // grazing light: N.L = 0 exactly gives no diffuse and no specular
        let l = lighting(&[Vec3::X]);
        let c = phong(Vec3::Z, Vec3::X, m.od, &m, &l);
        assert!((c - Vec3::splat(0.105)).length() < 1e-6);
    }
}
