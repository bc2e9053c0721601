//! The material, the data-driven colours and parameters, and the lights, resolved and
//! checked (seed eq. 2.5, Table 2.2; docs/design.md §5, §18, §19).

use glam::Vec3;

use super::resolve::Resolver;
use super::resolve_data::sub;
use super::{DataColor, DirectionalLight, LightDirection, LightSettings, Vary, VaryParam, MAX_EXPONENT};
use crate::colormap::ColorMap;
use crate::error::Result;
use crate::key;
use crate::model::Brdf;
use crate::scene::{ColorSpec, KeyPart};
use crate::shade::{parameter_name, Material, DEFAULT_LIGHTS_VIEW, DEFAULT_LIGHT_INTENSITY};

/// The colour `drape render --dem FILE` gets: elevation, 2nd to 98th percentile, in
/// `terrain_hue` (the default scene's).
fn default_dem_color() -> ColorSpec {
    ColorSpec {
        layer: None,
        source: Some(crate::model::SourceKind::Elevation),
        path: None,
        crs: None,
        classes: None,
        resample: None,
        map: crate::scene::MapSpec {
            mode: Some(crate::data::MapMode::Percentile),
            lo: Some(2.0),
            hi: Some(98.0),
            range: None,
            clamp: None,
        },
        colormap: Some("terrain_hue".into()),
        range: None,
    }
}

impl Resolver<'_> {
    /// `[material]` (with its data-driven colour and parameters) and `[lights]`.
    pub(super) fn shading(&mut self) -> Result<(Material, Option<DataColor>, Vary, LightSettings)> {
        let material = self.material()?;
        let scene = self.scene;
        let m = &scene.spec.material;
        let at = key!["material", "color"];
        if self.flags.colormap.is_some() {
            self.origins
                .set(&sub(&at, "colormap"), super::origin::Origin::Flag("--colormap"));
        }
        // --colormap: the colour's map, over the scene's
        let with_map = |c: &ColorSpec| match &self.flags.colormap {
            Some(name) => ColorSpec {
                colormap: Some(name.clone()),
                ..c.clone()
            },
            None => c.clone(),
        };
        let dem = scene.spec.surface.dem.is_some() || self.flags.dem.is_some();
        let color = match &m.color {
            // `--dem FILE` alone gets the default scene's look: colour by elevation in
            // terrain_hue (hue only, lightness left to the shading); `--no-layers` stays a
            // plain grey shaded relief
            None if self.flags.dem.is_some() && !self.flags.no_layers && self.surface_by_flags_alone() => {
                Some(self.color(&at, &with_map(&default_dem_color()), "Od")?)
            }
            // a colour map asked for with no colour: a DEM by elevation, a mesh refused
            None if self.flags.colormap.is_some() && dem && self.flags.mesh.is_none() => {
                Some(self.color(&at, &with_map(&default_dem_color()), "Od")?)
            }
            None if self.flags.colormap.is_some() => {
                return Err(self.error(
                    &sub(&at, "colormap"),
                    "nothing here is coloured from data (a mesh has no elevation to colour by): give material.color in a scene",
                ))
            }
            None => None,
            Some(c) => Some(self.color(&at, &with_map(c), "Od")?),
        };
        let vary = match &m.vary {
            None => Vary::default(),
            Some(v) => {
                let ct = material.brdf == Brdf::CookTorrance;
                let (wrong, name) = if ct { (&v.n, "n") } else { (&v.roughness, "roughness") };
                if wrong.is_some() {
                    return Err(self.error(
                        &key!["material", "vary", name],
                        if ct {
                            "Cook–Torrance has no exponent n: drive roughness instead"
                        } else {
                            "Phong has no roughness: drive n instead, or set material.brdf = \"cook_torrance\""
                        },
                    ));
                }
                let fourth = if ct { &v.roughness } else { &v.n };
                let mut params: [Option<VaryParam>; 4] = Default::default();
                for (k, spec) in [&v.ka, &v.kd, &v.ks, fourth].into_iter().enumerate() {
                    if let Some(c) = spec {
                        params[k] = Some(self.vary_param(k, material.brdf, c)?);
                    }
                }
                let os = match &v.os {
                    None => None,
                    Some(c) => Some(self.color(&key!["material", "vary", "os"], c, "Os")?),
                };
                Vary { params, os }
            }
        };
        Ok((material, color, vary, self.lights()?))
    }

    /// The Phong parameters (seed Table 2.2), defaults where the scene is silent.
    fn material(&self) -> Result<Material> {
        let m = &self.scene.spec.material;
        let d = Material::default();
        let at = |k: &str| key!["material", k];
        let unit = |name: &str, v: Option<f32>, default: f32| -> Result<f32> {
            self.number(&at(name), v.unwrap_or(default), 0.0..=1.0, "a coefficient within 0..1")
        };
        let colour = |name: &str, v: Option<[f32; 3]>, default: Vec3| -> Result<Vec3> {
            match v {
                Some(v) => self.vector(&at(name), v, 0.0..=1.0, "linear RGB components within 0..1"),
                None => Ok(default),
            }
        };
        let brdf = m.brdf.unwrap_or_default();
        let material = Material {
            ka: unit("ka", m.ka, d.ka)?,
            kd: unit("kd", m.kd, d.kd)?,
            ks: unit("ks", m.ks, d.ks)?,
            n: self.number(
                &at("n"),
                m.n.unwrap_or(d.n),
                0.0..=f64::from(MAX_EXPONENT),
                &format!("a specular exponent within 0..{MAX_EXPONENT}"),
            )?,
            od: colour("od", m.od, d.od)?,
            // Cook–Torrance's Os is F0: 0.04, a dielectric, unless given
            os: colour(
                "os",
                m.os,
                if brdf == Brdf::CookTorrance {
                    Vec3::splat(0.04)
                } else {
                    d.os
                },
            )?,
            brdf,
            roughness: m.roughness.unwrap_or(d.roughness),
        };
        if !(material.roughness.is_finite() && material.roughness > 0.0 && material.roughness <= 1.0) {
            return Err(self.error(&at("roughness"), "the Beckmann roughness must be within 0 < m <= 1"));
        }
        if brdf == Brdf::Phong && m.roughness.is_some() {
            return Err(self.error(
                &at("roughness"),
                "roughness is Cook–Torrance's: set brdf = \"cook_torrance\"",
            ));
        }
        Ok(material)
    }

    /// A colour from data (`what`: Od or Os) at key `at`.
    fn color(&self, at: &[KeyPart], c: &ColorSpec, what: &str) -> Result<DataColor> {
        if c.range.is_some() {
            return Err(self.error(at, format!("{what} is a colour: give colormap, not range")));
        }
        let name = c.colormap.clone().unwrap_or_else(|| "viridis".into());
        let colormap = ColorMap::named(&name).ok_or_else(|| {
            self.error(
                &sub(at, "colormap"),
                format!(
                    "unknown colour map {name:?}; known: {}",
                    crate::colormap::NAMES.join(", ")
                ),
            )
        })?;
        Ok(DataColor {
            data: self.data_ref(at, c)?,
            colormap,
        })
    }

    /// Number-valued parameter `k` from data, with its range checked.
    fn vary_param(&self, k: usize, brdf: Brdf, c: &ColorSpec) -> Result<VaryParam> {
        let name = parameter_name(k, brdf);
        let at = key!["material", "vary", name];
        if c.colormap.is_some() {
            return Err(self.error(
                &at,
                format!("{name} is a number: give range = [at t = 0, at t = 1], not colormap"),
            ));
        }
        let range = c.range.ok_or_else(|| {
            self.error(
                &at,
                format!("give range = [{name} at the data's low end, at its high end]"),
            )
        })?;
        let cook_torrance = brdf == Brdf::CookTorrance;
        let ok = |v: f32| {
            v.is_finite()
                && match (k, cook_torrance) {
                    (3, false) => (0.0..=MAX_EXPONENT).contains(&v),
                    (3, true) => v > 0.0 && v <= 1.0,
                    _ => (0.0..=1.0).contains(&v),
                }
        };
        if !(ok(range[0]) && ok(range[1])) {
            return Err(self.error(
                &sub(&at, "range"),
                match (k, cook_torrance) {
                    (3, false) => format!("the specular exponent must stay within 0..{MAX_EXPONENT} (got {range:?})"),
                    (3, true) => format!("the roughness must stay within 0 < m <= 1 (got {range:?})"),
                    _ => format!("{name} must stay within 0..1 (got {range:?})"),
                },
            ));
        }
        Ok(VaryParam {
            data: self.data_ref(&at, c)?,
            range,
        })
    }

    /// `[lights]`: the ambient light and the directional lights (default: above the
    /// viewer and to its right), each a direction in view space or a sun on the ground.
    fn lights(&mut self) -> Result<LightSettings> {
        let l = &self.scene.spec.lights;
        let ambient = match l.ambient {
            Some(a) => self.vector(&key!["lights", "ambient"], a, 0.0..=1e6, "finite intensities >= 0")?,
            None => Vec3::ONE,
        };
        if !self.flags.suns.is_empty() {
            // --sun: suns on the ground instead of the scene's or the default lights
            self.origins
                .set(&key!["lights", "directional"], super::origin::Origin::Flag("--sun"));
            return Ok(LightSettings {
                ambient,
                directional: self
                    .flags
                    .suns
                    .iter()
                    .map(|&(azimuth, altitude)| DirectionalLight {
                        toward: LightDirection::Sun {
                            azimuth: azimuth as f32,
                            altitude: altitude as f32,
                        },
                        intensity: Vec3::splat(DEFAULT_LIGHT_INTENSITY),
                    })
                    .collect(),
            });
        }
        let Some(list) = &l.directional else {
            return Ok(LightSettings {
                ambient,
                directional: DEFAULT_LIGHTS_VIEW
                    .iter()
                    .map(|d| DirectionalLight {
                        toward: LightDirection::View(Vec3::from(*d).normalize()),
                        intensity: Vec3::splat(DEFAULT_LIGHT_INTENSITY),
                    })
                    .collect(),
            });
        };
        let mut directional = Vec::new();
        for (i, s) in list.iter().enumerate() {
            let light = key!["lights", "directional", i];
            let at = |k: &str| sub(&light, k);
            let toward = match (s.direction, s.azimuth, s.altitude) {
                (Some(d), None, None) => {
                    let d = Vec3::from(d);
                    if !d.is_finite() || d.length_squared() == 0.0 {
                        return Err(self.error(&at("direction"), "must be a non-zero vector"));
                    }
                    LightDirection::View(d.normalize())
                }
                (None, Some(az), Some(alt)) => {
                    if !az.is_finite() {
                        return Err(self.error(&at("azimuth"), "must be a finite number of degrees"));
                    }
                    if !(alt.is_finite() && (-90.0..=90.0).contains(&alt)) {
                        return Err(self.error(&at("altitude"), "must be degrees in -90..90"));
                    }
                    LightDirection::Sun {
                        azimuth: az,
                        altitude: alt,
                    }
                }
                (None, None, None) => {
                    return Err(self.error(&light, "needs a direction, or an azimuth and an altitude"))
                }
                (Some(_), _, _) => {
                    return Err(self.error(
                        &at("direction"),
                        "give a direction or an azimuth and altitude, not both",
                    ))
                }
                (None, _, _) => return Err(self.error(&light, "a sun needs both an azimuth and an altitude")),
            };
            let intensity = match s.intensity {
                Some(v) => self.vector(&at("intensity"), v, 0.0..=1e6, "finite numbers >= 0")?,
                None => Vec3::splat(DEFAULT_LIGHT_INTENSITY),
            };
            directional.push(DirectionalLight { toward, intensity });
        }
        Ok(LightSettings { ambient, directional })
    }
}
