//! The two-light Phong model (seed eq. 2.5, Table 2.2; docs/design.md §5): material,
//! lights and the Phong equation, the definition `shaders/drape.wgsl` mirrors (`fn phong`).
//! All quantities are linear RGB.

use glam::Vec3;

/// Surface reflectance parameters (seed Table 2.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Ambient reflection coefficient ka.
    pub ka: f32,
    /// Diffuse reflection coefficient kd.
    pub kd: f32,
    /// Specular reflection coefficient ks.
    pub ks: f32,
    /// Specular exponent n (50 in the seed).
    pub n: f32,
    /// Diffuse object colour Od, linear RGB.
    pub od: Vec3,
    /// Specular object colour Os, linear RGB.
    pub os: Vec3,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            ka: 0.15,
            kd: 0.7,
            ks: 0.3,
            n: 50.0,
            od: Vec3::splat(0.7),
            os: Vec3::ONE,
        }
    }
}

/// A light at infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Unit direction toward the light, world space.
    pub dir: Vec3,
    /// Intensity Ip, linear RGB.
    pub intensity: Vec3,
}

/// Ambient light Ia plus directional lights.
#[derive(Clone, Debug, PartialEq)]
pub struct Lighting {
    /// Ambient intensity Ia, linear RGB.
    pub ambient: Vec3,
    /// The directional lights, world space.
    pub lights: Vec<Light>,
}

/// Light directions in view space (x right, y up, z toward the viewer): one above the
/// viewer and one to its right (docs/design.md §5).
pub const DEFAULT_LIGHTS_VIEW: [[f32; 3]; 2] = [[0.0, 1.0, 1.0], [1.0, 0.0, 1.0]];

/// Default intensity Ip of each default light.
pub const DEFAULT_LIGHT_INTENSITY: f32 = 0.55;

/// `I = Ia ka Od + sum_l Ip_l [kd Od max(N.L,0) + ks Os max(R.V,0)^n]`, the specular term
/// only where N.L > 0, `R = 2(N.L)N - L`. `n` unit shading normal, `v` unit direction to
/// the eye, `od` the diffuse colour at this point.
#[inline]
pub fn phong(n: Vec3, v: Vec3, od: Vec3, m: &Material, lighting: &Lighting) -> Vec3 {
    let mut c = lighting.ambient * m.ka * od;
    for l in &lighting.lights {
        let ndl = n.dot(l.dir);
        if ndl > 0.0 {
            let r = 2.0 * ndl * n - l.dir;
            let rdv = r.dot(v);
            let spec = if rdv > 0.0 {
                specular_power(rdv, m.n)
            } else {
                specular_power(0.0, m.n)
            };
            c += l.intensity * (m.kd * od * ndl + m.ks * m.os * spec);
        }
    }
    c
}

/// `x^n` for `x` in 0..1: by repeated multiplication when `n` is a whole number up to
/// 4096 (the seed's n = 50 is; within 2^log2(n) ulps of `powf` (1e-5 relative at n = 128), several times cheaper), else
/// `powf`.
#[inline]
pub fn specular_power(x: f32, n: f32) -> f32 {
    if n == n.trunc() && (0.0..=4096.0).contains(&n) {
        // exponentiation by squaring, inlined (the sequence `powi` runs)
        let (mut r, mut b, mut e) = (1.0f32, x, n as u32);
        while e > 0 {
            if e & 1 == 1 {
                r *= b;
            }
            b *= b;
            e >>= 1;
        }
        r
    } else {
        x.powf(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                assert!((a - b).abs() <= 2e-5 * b + 1e-38, "{x}^{n}: {a} vs {b}");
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
