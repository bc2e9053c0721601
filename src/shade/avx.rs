//! [`super::lanes::heightfield_point`] for eight points in AVX registers ([`crate::simd`]):
//! the same operations in the same order on every lane, so the same bits as the generic
//! lanes and the scalar [`super::shade_point`] (tests below), several times faster than
//! the generic lane loops, which the compiler leaves half scalar.

use super::lanes::{specular_cut, Lanes3};
use super::phong::{Lighting, Material};
use crate::simd::{Avx, F8, M8, V3};

/// [`super::lanes::heightfield_point`] with `L = 8` on AVX (the arguments and results
/// are the same).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn heightfield_point(
    a: Avx,
    gx: &[f32; 8],
    gy: &[f32; 8],
    e: f32,
    tn: &Lanes3<8>,
    spread: &[f32; 8],
    v: &Lanes3<8>,
    od: &Lanes3<8>,
    m: &Material,
    lighting: &Lighting,
) -> (Lanes3<8>, Lanes3<8>) {
    let (zero, one) = (a.splat(0.0), a.splat(1.0));
    let ne = a.splat(-e);
    let n = V3 {
        x: ne * a.load(gx),
        y: one,
        z: ne * a.load(gy),
    }
    .normalize(a);
    let t = V3::load(a, tn);
    let flat = t.x.equals(zero) & t.y.equals(zero) & t.z.equals(one);
    let mut w = if flat.all() { n } else { perturbed_normal(a, n, t, flat) };
    // seen from behind: mirrored through the tangent plane
    let v = V3::load(a, v);
    let behind = n.dot(v).lt(zero);
    if behind.any() {
        let twice = a.splat(2.0) * w.dot(n);
        w = V3::select(behind, w - n.scale(twice), w);
    }
    let c = phong(a, w, v, V3::load(a, od), m, lighting, spread);
    (w.to_lanes(), c)
}

/// The lane form of `lanes::perturbed_normal`: tangent-space normals `tn` in the frames of
/// unit normals `n`, normalised; `n` where `flat`.
#[inline(always)]
fn perturbed_normal(a: Avx, n: V3, tn: V3, flat: M8) -> V3 {
    let zero = a.splat(0.0);
    let t0 = V3 {
        x: n.y,
        y: -n.x,
        z: zero,
    };
    let (t0, ok) = t0.normalize_or_zero(a);
    let t = V3::select(
        ok,
        t0,
        V3 {
            x: a.splat(1.0),
            y: zero,
            z: zero,
        },
    );
    let b = n.cross(t);
    let w0 = t.scale(tn.x) + b.scale(tn.y) + n.scale(tn.z);
    V3::select(flat, n, w0.normalize(a))
}

/// `x^n` per lane ([`super::lanes::specular_power_lanes`]'s rule and operations).
#[inline(always)]
fn specular_power(a: Avx, x: F8, n: f32) -> F8 {
    if !((0.0..=4096.0).contains(&n) && n == n as u32 as f32) {
        let lanes = x.to_array().map(|x| x.powf(n));
        return a.load(&lanes);
    }
    let cut = a.splat(specular_cut(n));
    let (mut r, mut b, mut e) = (a.splat(1.0), x.lt(cut).select(a.splat(0.0), x), n as u32);
    loop {
        if e & 1 == 1 {
            r = r * b;
        }
        e >>= 1;
        if e == 0 {
            return r;
        }
        b = b * b;
    }
}

/// [`super::lanes::phong_lanes`] with `L = 8`, every channel computed (a grey light's
/// channels are alike there, so the bits are the same).
#[inline(always)]
fn phong(a: Avx, n: V3, v: V3, od: V3, m: &Material, lighting: &Lighting, spread: &[f32; 8]) -> Lanes3<8> {
    let amb = lighting.ambient * m.ka;
    let ks_os = m.ks * m.os;
    let zero = a.splat(0.0);
    let od = [od.x, od.y, od.z];
    // no closures here: one would not inherit the caller's AVX, so the intrinsics in it
    // would stay calls
    let mut c = [
        a.splat(amb[0]) * od[0],
        a.splat(amb[1]) * od[1],
        a.splat(amb[2]) * od[2],
    ];
    let kd = a.splat(m.kd);
    let kd_od = [kd * od[0], kd * od[1], kd * od[2]];
    let spec0 = a.splat(super::lanes::specular_power(0.0, m.n));
    // Toksvig's lobes where the normals spread (lanes::phong_lanes's rule and operations)
    let filtered = spread.iter().any(|&s| s > 0.0);
    let lobes: [(f32, f32); 8] = if filtered {
        std::array::from_fn(|i| super::lanes::toksvig(m.n, spread[i]))
    } else {
        [(m.n, 1.0); 8]
    };
    let wide_n = lobes.map(|l| l.0);
    let (peak, spreads) = (a.load(&lobes.map(|l| l.1)), a.load(spread));
    let nn = [n.x, n.y, n.z];
    for l in &lighting.lights {
        let dir = V3 {
            x: a.splat(l.dir.x),
            y: a.splat(l.dir.y),
            z: a.splat(l.dir.z),
        };
        let ndl = n.dot(dir);
        let twice = a.splat(2.0) * ndl;
        let d = [dir.x, dir.y, dir.z];
        let r = V3 {
            x: twice * nn[0] - d[0],
            y: twice * nn[1] - d[1],
            z: twice * nn[2] - d[2],
        };
        let rdv = r.dot(v);
        let x = rdv.max(zero);
        let mut pow = specular_power(a, x, m.n);
        if filtered {
            let wide = a.load(&super::lanes::pow_lanes(x.to_array(), wide_n));
            pow = spreads.gt(zero).select(peak * wide, pow);
        }
        let spec = rdv.gt(zero).select(pow, spec0);
        let lit = ndl.gt(zero);
        for k in 0..3 {
            let add = a.splat(l.intensity[k]) * (kd_od[k] * ndl + a.splat(ks_os[k]) * spec);
            c[k] = c[k] + lit.select(add, zero);
        }
    }
    [c[0].to_array(), c[1].to_array(), c[2].to_array()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shade::lanes;
    use crate::shade::lanes::tests::{rng, test_lighting};
    use glam::Vec3;

    #[test]
    fn avx_lanes_give_the_generic_lanes_bits() {
        let Some(a) = Avx::detect() else {
            eprintln!("SKIPPED: this CPU has no AVX2, so the AVX kernel is never used here");
            return;
        };
        let mut seed = 0x2545_f491_4f6c_dd1d;
        for (n_exp, grey) in [
            (50.0, true),
            (50.0, false),
            (7.0, false),
            (12.5, false),
            (0.0, true),
            (4096.0, true),
        ] {
            let m = Material {
                n: n_exp,
                ..Material::default()
            };
            let lighting = test_lighting(grey);
            for round in 0..400 {
                let e = 1.0 + 3.0 * rng(&mut seed).abs();
                let scale = if round % 5 == 0 { 0.0 } else { 4.0 };
                let gx: [f32; 8] = std::array::from_fn(|_| scale * rng(&mut seed));
                let gy: [f32; 8] = std::array::from_fn(|_| scale * rng(&mut seed));
                let mut tn = [[0.0; 8], [0.0; 8], [1.0; 8]];
                let (mut v, mut od) = ([[0.0; 8]; 3], [[0.7; 8]; 3]);
                for i in 0..8 {
                    if round % 4 != 0 && i % 3 != 0 {
                        let t = Vec3::new(rng(&mut seed), rng(&mut seed), 1.0).normalize();
                        (tn[0][i], tn[1][i], tn[2][i]) = (t.x, t.y, t.z);
                    }
                    let vi = Vec3::new(rng(&mut seed), rng(&mut seed), rng(&mut seed)).normalize();
                    (v[0][i], v[1][i], v[2][i]) = (vi.x, vi.y, vi.z);
                    if !grey {
                        (od[0][i], od[1][i]) = (rng(&mut seed).abs(), rng(&mut seed).abs());
                    }
                }
                // filtered normals in some rounds, some lanes
                let spread: [f32; 8] = std::array::from_fn(|i| {
                    if round % 3 == 0 && i % 2 == 0 {
                        0.02 * rng(&mut seed).abs()
                    } else {
                        0.0
                    }
                });
                let want = lanes::heightfield_point(&gx, &gy, e, &tn, &spread, &v, &od, &m, &lighting);
                let got = heightfield_point(a, &gx, &gy, e, &tn, &spread, &v, &od, &m, &lighting);
                let bits = |l: &Lanes3<8>| l.map(|c| c.map(f32::to_bits));
                assert_eq!(bits(&got.0), bits(&want.0), "normals, n = {n_exp}, round {round}");
                assert_eq!(bits(&got.1), bits(&want.1), "radiance, n = {n_exp}, round {round}");
            }
        }
    }
}
