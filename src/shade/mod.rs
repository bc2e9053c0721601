//! Shading, the one definition both renderers, the exporters and the shape analysis use
//! (docs/design.md §5): the Phong model ([`phong`]), what a scene shades with
//! ([`Shading`]: material, lights, data-driven colour), the world shading normal
//! ([`world_shading_normal`]) and the evaluation at a surface point ([`shade_point`]).
//! `shaders/drape.wgsl` mirrors these functions under the same names.

#[cfg(target_arch = "x86_64")]
pub mod avx;
pub mod lanes;
mod phong;

use glam::{Vec2, Vec3};

pub use lanes::{
    cook_torrance, phong, phong_filtered, shade_brdf, shade_brdf_filtered, specular_power, spread_matters,
    spread_shows, toksvig, SPREAD_MIN_FOOTPRINT, SPREAD_VISIBLE,
};
pub use phong::{sun_direction, Brdf, Light, Lighting, Material, DEFAULT_LIGHTS_VIEW, DEFAULT_LIGHT_INTENSITY};

use crate::camera::Camera;
use crate::colormap::ColorMap;
use crate::grid::Grid;
use crate::perturb::LayerStack;
use crate::surface::Frame;

/// Diffuse colour Od driven by data: `t` in 0..1 per texel (NaN where there is no data,
/// which falls back to the material's Od), looked up in a colour map.
#[derive(Clone, Debug)]
pub struct ColorField {
    /// Normalised data per texel over UV [0,1]².
    pub t: Grid<f32>,
    /// The colour map.
    pub map: ColorMap,
    /// What the colour shows, for the legend's colour bar: a name, the data's units,
    /// and the data values at t = 0 and t = 1.
    pub key: Option<ColorKey>,
    /// How a data value became `t` (`None` where `t` was made some other way), for
    /// renderers that read the data at each sample instead of from `t` (map tiles).
    pub rule: Option<ColorRule>,
}

/// How a data value becomes a colour map's `t`: the mapping and the bounds it found over
/// the data (the same rule for every texel of [`ColorField::t`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColorRule {
    /// The data-to-modulation mapping.
    pub mapping: crate::data::Mapping,
    /// The bounds it found.
    pub stats: crate::data::MapStats,
    /// True for made-up fields and classes (identity by default).
    pub synthetic: bool,
}

impl ColorRule {
    /// `t` in 0..1 for data value `v` (data units); NaN where `v` is not finite.
    #[inline]
    pub fn t(&self, v: f32) -> f32 {
        if !v.is_finite() {
            return f32::NAN;
        }
        let m = &self.mapping;
        let identity = m.mode.unwrap_or(if self.synthetic {
            crate::data::MapMode::Identity
        } else {
            crate::data::MapMode::Percentile
        }) == crate::data::MapMode::Identity;
        let f = m.apply(v, &self.stats, self.synthetic);
        if m.range == crate::data::Range::Unsigned && !identity {
            f
        } else {
            0.5 * (f + 1.0)
        }
    }
}

/// What a data-driven colour shows: the legend's colour bar.
#[derive(Clone, Debug, PartialEq)]
pub struct ColorKey {
    /// The layer's or source's name.
    pub name: String,
    /// Where its data came from (which decides its units).
    pub source: crate::model::SourceKind,
    /// The data values at the colour map's two ends, data units.
    pub range: (f64, f64),
}

/// The scalar Phong parameters ka, kd, ks, n driven by data (seed §2.4: the PixelFlow
/// version put a variable on every lighting parameter): per texel `t` in 0..1 for each
/// (NaN where that parameter has no data or is not driven, which falls back to the
/// material's constant), spread linearly over `lo[k]..hi[k]`. Linear in `t`, so a
/// bilinear sample of `t` gives the same value as a bilinear sample of the values.
#[derive(Clone, Debug)]
pub struct MaterialField {
    /// (ka, kd, ks, n) t per texel over UV [0,1]².
    pub t: Grid<[f32; 4]>,
    /// Each parameter's value at t = 0.
    pub lo: [f32; 4],
    /// Each parameter's value at t = 1.
    pub hi: [f32; 4],
    /// What each driven parameter shows (`None` where it is constant).
    pub keys: [Option<ColorKey>; 4],
}

/// Names of [`MaterialField`]'s four channels.
pub const MATERIAL_PARAMETERS: [&str; 4] = ["ka", "kd", "ks", "n"];

/// The name of [`MaterialField`] channel `k` under `brdf`: ka, kd, ks, then n or, for
/// Cook–Torrance, the roughness.
pub fn parameter_name(k: usize, brdf: Brdf) -> &'static str {
    match (k, brdf) {
        (3, Brdf::CookTorrance) => "roughness",
        (k, _) => MATERIAL_PARAMETERS[k],
    }
}

/// Everything shading needs besides the geometry.
#[derive(Clone, Debug)]
pub struct Shading {
    /// Phong parameters.
    pub material: Material,
    /// Ambient intensity Ia and lights, directions in *view space*.
    pub lighting_view: Lighting,
    /// Optional data-driven diffuse colour.
    pub color: Option<ColorField>,
    /// Optional data-driven ka, kd, ks, n (on the colour's texel grid when both exist).
    pub vary: Option<MaterialField>,
    /// Optional data-driven specular colour Os.
    pub specular_color: Option<ColorField>,
}

impl Shading {
    /// The lights turned into world space for `camera`.
    pub fn lighting_world(&self, camera: &Camera) -> Lighting {
        Lighting {
            ambient: self.lighting_view.ambient,
            lights: self
                .lighting_view
                .lights
                .iter()
                .map(|l| Light {
                    dir: camera.view_to_world(l.dir).normalize(),
                    intensity: l.intensity,
                })
                .collect(),
        }
    }

    /// True when any of ka, kd, ks, n or Os comes from data (then every point needs
    /// [`Shading::material_at`]).
    pub fn material_varies(&self) -> bool {
        self.vary.is_some() || self.specular_color.is_some() || self.material.brdf != Brdf::Phong
    }

    /// The material at `uv`: the constant one with each data-driven parameter read from
    /// its data (WGSL `material_at`; Od stays [`Shading::od_at`]'s).
    #[inline]
    pub fn material_at(&self, uv: Vec2) -> Material {
        let mut m = self.material;
        if let Some(f) = &self.vary {
            let fp = f.t.footprint(uv);
            let fourth = if m.brdf == Brdf::Phong { m.n } else { m.roughness };
            let mut out = [m.ka, m.kd, m.ks, fourth];
            for (c, o) in out.iter_mut().enumerate() {
                let t = fp.valid_mean(|i| f.t.data[i][c]);
                if t.is_finite() {
                    *o = f.lo[c] + (f.hi[c] - f.lo[c]) * t.clamp(0.0, 1.0);
                }
            }
            // the fourth channel is n for Phong, the roughness for Cook–Torrance
            match m.brdf {
                Brdf::Phong => [m.ka, m.kd, m.ks, m.n] = out,
                Brdf::CookTorrance => [m.ka, m.kd, m.ks, m.roughness] = out,
            }
        }
        if let Some(c) = &self.specular_color {
            let t = c.t.sample_valid(uv);
            if t.is_finite() {
                m.os = c.map.eval(t);
            }
        }
        m
    }

    /// Diffuse colour at `uv` (WGSL `od_at`; inlined always: the plan kernel, compiled
    /// for AVX2, calls it per sample).
    #[inline(always)]
    pub fn od_at(&self, uv: Vec2) -> Vec3 {
        match &self.color {
            Some(c) => {
                let t = c.t.sample_valid(uv);
                if t.is_finite() {
                    c.map.eval(t)
                } else {
                    self.material.od
                }
            }
            None => self.material.od,
        }
    }
}

/// The unit world shading normal: the composed tangent-space normal `tangent_normal`
/// ([`LayerStack::tangent_normal`]) taken to world space through `frame` and normalised
/// (WGSL `world_shading_normal`).
#[inline]
pub fn world_shading_normal(frame: &Frame, tangent_normal: Vec3) -> Vec3 {
    frame.to_world(tangent_normal).normalize()
}

/// [`lanes::heightfield_point`] for eight points, in AVX registers when `simd` says the CPU has
/// them ([`avx`]: the same bits), else the lane loops.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn heightfield_point8(
    simd: Option<crate::simd::Avx>,
    gx: &[f32; 8],
    gy: &[f32; 8],
    e: f32,
    tn: &lanes::Lanes3<8>,
    spread: &[f32; 8],
    v: &lanes::Lanes3<8>,
    od: &lanes::Lanes3<8>,
    m: &Material,
    lighting: &Lighting,
) -> (lanes::Lanes3<8>, lanes::Lanes3<8>) {
    #[cfg(target_arch = "x86_64")]
    if let Some(a) = simd {
        return avx::heightfield_point(a, gx, gy, e, tn, spread, v, od, m, lighting);
    }
    let _ = simd;
    lanes::heightfield_point(gx, gy, e, tn, spread, v, od, m, lighting)
}

/// The shading normal and linear Phong colour at a surface point: `frame` and `uv` of the
/// point, `v` the unit direction to the eye, `lighting` in world space
/// ([`Shading::lighting_world`]). Seen from behind (`frame.n . v < 0`) the normal is
/// mirrored through the tangent plane, so both sides are shaded (WGSL `shade_point`).
#[inline]
pub fn shade_point(
    frame: &Frame,
    uv: Vec2,
    v: Vec3,
    stack: &LayerStack,
    shading: &Shading,
    lighting: &Lighting,
) -> (Vec3, Vec3) {
    let (tn, spread) = stack.tangent_normal_spread(uv);
    // an unperturbed normal is the frame's own (unit already)
    let mut n = if tn == Vec3::Z {
        frame.n
    } else {
        world_shading_normal(frame, tn)
    };
    if frame.n.dot(v) < 0.0 {
        n -= 2.0 * n.dot(frame.n) * frame.n;
    }
    let od = shading.od_at(uv);
    let material = if shading.material_varies() {
        shading.material_at(uv)
    } else {
        shading.material
    };
    (n, shade_brdf_filtered(n, v, od, &material, lighting, spread))
}
