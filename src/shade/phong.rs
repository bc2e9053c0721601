//! What the Phong model (seed eq. 2.5, Table 2.2; docs/design.md §5) shades with:
//! material and lights; the equation itself is [`super::lanes`]. All quantities are
//! linear RGB.

use glam::Vec3;

pub use crate::model::Brdf;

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
    /// Specular object colour Os, linear RGB; for [`Brdf::CookTorrance`] the Fresnel
    /// reflectance at normal incidence F0 (Schlick).
    pub os: Vec3,
    /// The reflection model.
    pub brdf: Brdf,
    /// Cook–Torrance: the Beckmann distribution's RMS microfacet slope m (> 0).
    pub roughness: f32,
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
            brdf: Brdf::Phong,
            roughness: 0.3,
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

/// World direction toward a sun at compass `azimuth` (degrees clockwise from north) and
/// `altitude` (degrees above the horizon): north is -Z, east +X, up +Y (docs/design.md §2).
pub fn sun_direction(azimuth: f32, altitude: f32) -> Vec3 {
    let (sa, ca) = (azimuth as f64).to_radians().sin_cos();
    let (se, ce) = (altitude as f64).to_radians().sin_cos();
    glam::DVec3::new(sa * ce, se, -ca * ce).as_vec3()
}
