//! The shading stage: material, lights (view space) and data-driven colour from the
//! scene (docs/design.md §5).

use glam::Vec3;

use super::layers::{build_field, layer_data, FieldReport, RasterSpec};
use crate::colormap::ColorMap;
use crate::data::{sample_grid, MapMode, Range};
use crate::error::Result;
use crate::grid::Grid;
use crate::key;
use crate::scene::{ColorSpec, KeyPart, LayerSpec, LoadedScene, SourceKind};
use crate::shade::{
    Brdf, ColorField, ColorKey, Light, Lighting, Material, MaterialField, Shading, DEFAULT_LIGHTS_VIEW,
    DEFAULT_LIGHT_INTENSITY, MATERIAL_PARAMETERS,
};
use crate::surface::Surface;

fn vec3(a: Option<[f32; 3]>, default: Vec3) -> Vec3 {
    a.map_or(default, Vec3::from)
}

/// Material, lights and data-driven colour from the scene; the colour grid is `color_grid`
/// texels; `camera` turns suns (lights fixed to the ground) into view space.
pub fn build_shading(
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
    color_grid: (usize, usize),
    camera: &crate::camera::Camera,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Shading> {
    let at_color = key!["material", "color"];
    let color = match &scene.spec.material.color {
        Some(c) if c.range.is_some() => {
            return Err(scene.error_at(&at_color, "Od is a colour: give colormap, not range"));
        }
        None => None,
        Some(c) => Some(build_color(
            scene, &at_color, c, specs, surface, color_grid, notes, warnings,
        )?),
    };
    let vary = scene.spec.material.vary.clone().unwrap_or_default();
    let specular_color = match &vary.os {
        None => None,
        Some(c) => {
            let at = key!["material", "vary", "os"];
            if c.range.is_some() {
                return Err(scene.error_at(&at, "Os is a colour: give colormap, not range"));
            }
            Some(build_color(scene, &at, c, specs, surface, color_grid, notes, warnings)?)
        }
    };
    let material = build_material(scene)?;
    let cook_torrance = material.brdf == Brdf::CookTorrance;
    let (wrong, name) = if cook_torrance {
        (&vary.n, "n")
    } else {
        (&vary.roughness, "roughness")
    };
    if wrong.is_some() {
        return Err(scene.error_at(
            &key!["material", "vary", name],
            if cook_torrance {
                "Cook–Torrance has no exponent n: drive roughness instead"
            } else {
                "Phong has no roughness: drive n instead, or set material.brdf = \"cook_torrance\""
            },
        ));
    }
    let fourth = if cook_torrance { &vary.roughness } else { &vary.n };
    let mut fields: Vec<(usize, ColorField, [f32; 2])> = Vec::new();
    for (k, spec) in [&vary.ka, &vary.kd, &vary.ks, fourth].into_iter().enumerate() {
        let Some(c) = spec else { continue };
        let name = parameter_name(k, material.brdf);
        let at = key!["material", "vary", name];
        if c.colormap.is_some() {
            return Err(scene.error_at(
                &at,
                format!("{name} is a number: give range = [at t = 0, at t = 1], not colormap"),
            ));
        }
        let range = c.range.ok_or_else(|| {
            scene.error_at(
                &at,
                format!("give range = [{name} at the data's low end, at its high end]"),
            )
        })?;
        let ok = |v: f32| {
            v.is_finite()
                && match (k, cook_torrance) {
                    (3, false) => (0.0..=MAX_EXPONENT).contains(&v),
                    (3, true) => v > 0.0 && v <= 1.0,
                    _ => (0.0..=1.0).contains(&v),
                }
        };
        if !(ok(range[0]) && ok(range[1])) {
            return Err(scene.error_at(
                &key!["material", "vary", name, "range"],
                match (k, cook_torrance) {
                    (3, false) => format!("the specular exponent must stay within 0..{MAX_EXPONENT} (got {range:?})"),
                    (3, true) => format!("the roughness must stay within 0 < m <= 1 (got {range:?})"),
                    _ => format!("{name} must stay within 0..1 (got {range:?})"),
                },
            ));
        }
        fields.push((
            k,
            build_color(scene, &at, c, specs, surface, color_grid, notes, warnings)?,
            range,
        ));
    }
    let vary = (!fields.is_empty()).then(|| {
        let (w, h) = (fields[0].1.t.width, fields[0].1.t.height);
        let mut t = Grid::filled(w, h, [f32::NAN; 4]);
        let fourth = if cook_torrance { material.roughness } else { material.n };
        let (mut lo, mut hi) = ([material.ka, material.kd, material.ks, fourth], [0.0f32; 4]);
        hi.copy_from_slice(&lo);
        let mut keys: [Option<ColorKey>; 4] = Default::default();
        for (k, f, range) in fields {
            for (cell, v) in t.data.iter_mut().zip(&f.t.data) {
                cell[k] = *v;
            }
            (lo[k], hi[k]) = (range[0], range[1]);
            keys[k] = f.key;
        }
        MaterialField { t, lo, hi, keys }
    });
    Ok(Shading {
        material,
        lighting_view: build_lighting(scene, camera)?,
        color,
        vary,
        specular_color,
    })
}

/// The name of [`MaterialField`] channel `k` under `brdf` (the fourth is n or the
/// roughness).
pub fn parameter_name(k: usize, brdf: Brdf) -> &'static str {
    match (k, brdf) {
        (3, Brdf::CookTorrance) => "roughness",
        (k, _) => MATERIAL_PARAMETERS[k],
    }
}

/// Largest specular exponent data may drive n to (a mirror at the image's scale).
pub const MAX_EXPONENT: f32 = 10_000.0;

/// The Phong parameters (seed Table 2.2), defaults where the scene is silent.
fn build_material(scene: &LoadedScene) -> Result<Material> {
    let m = &scene.spec.material;
    let d = Material::default();
    let material = Material {
        ka: m.ka.unwrap_or(d.ka),
        kd: m.kd.unwrap_or(d.kd),
        ks: m.ks.unwrap_or(d.ks),
        n: m.n.unwrap_or(d.n),
        od: vec3(m.od, d.od),
        // Cook–Torrance's Os is F0: 0.04, a dielectric, unless given
        os: vec3(
            m.os,
            if m.brdf == Some(Brdf::CookTorrance) {
                Vec3::splat(0.04)
            } else {
                d.os
            },
        ),
        brdf: m.brdf.unwrap_or_default(),
        roughness: m.roughness.unwrap_or(d.roughness),
    };
    if !(material.roughness.is_finite() && material.roughness > 0.0 && material.roughness <= 1.0) {
        return Err(scene.error_at(
            &key!["material", "roughness"],
            "the Beckmann roughness must be within 0 < m <= 1",
        ));
    }
    if material.brdf == Brdf::Phong && m.roughness.is_some() {
        return Err(scene.error_at(
            &key!["material", "roughness"],
            "roughness is Cook–Torrance's: set brdf = \"cook_torrance\"",
        ));
    }
    if !(material.n.is_finite() && material.n >= 0.0) {
        return Err(scene.error_at(&key!["material", "n"], "specular exponent must be >= 0"));
    }
    Ok(material)
}

/// World direction toward a sun at compass `azimuth` (degrees clockwise from north) and
/// `altitude` (degrees above the horizon): north is -Z, east +X, up +Y (docs/design.md §2).
pub fn sun_direction(azimuth: f32, altitude: f32) -> Vec3 {
    let (sa, ca) = (azimuth as f64).to_radians().sin_cos();
    let (se, ce) = (altitude as f64).to_radians().sin_cos();
    glam::DVec3::new(sa * ce, se, -ca * ce).as_vec3()
}

/// Ambient and directional lights in view space (default: above and right of the viewer);
/// a sun's ground-fixed direction is turned into `camera`'s view space.
fn build_lighting(scene: &LoadedScene, camera: &crate::camera::Camera) -> Result<Lighting> {
    let l = &scene.spec.lights;
    let lights = match &l.directional {
        Some(list) => list
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let at = |k: &str| key!["lights", "directional", i, k];
                let dir = match (s.direction, s.azimuth, s.altitude) {
                    (Some(d), None, None) => Vec3::from(d),
                    (None, Some(az), Some(alt)) => {
                        if !az.is_finite() {
                            return Err(scene.error_at(&at("azimuth"), "must be a finite number of degrees"));
                        }
                        if !(alt.is_finite() && (-90.0..=90.0).contains(&alt)) {
                            return Err(scene.error_at(&at("altitude"), "must be degrees in -90..90"));
                        }
                        camera.world_to_view(sun_direction(az, alt))
                    }
                    (None, None, None) => {
                        return Err(scene.error_at(
                            &key!["lights", "directional", i],
                            "needs a direction, or an azimuth and an altitude",
                        ))
                    }
                    (Some(_), _, _) => {
                        return Err(scene.error_at(
                            &at("direction"),
                            "give a direction or an azimuth and altitude, not both",
                        ))
                    }
                    (None, _, _) => {
                        return Err(scene.error_at(
                            &key!["lights", "directional", i],
                            "a sun needs both an azimuth and an altitude",
                        ))
                    }
                };
                if !dir.is_finite() || dir.length_squared() == 0.0 {
                    return Err(scene.error_at(&at("direction"), "must be a non-zero vector"));
                }
                let intensity = vec3(s.intensity, Vec3::splat(DEFAULT_LIGHT_INTENSITY));
                if !(intensity.is_finite() && intensity.min_element() >= 0.0) {
                    return Err(scene.error_at(&at("intensity"), "must be three finite numbers >= 0"));
                }
                Ok(Light {
                    dir: dir.normalize(),
                    intensity,
                })
            })
            .collect::<Result<Vec<_>>>()?,
        None => DEFAULT_LIGHTS_VIEW
            .iter()
            .map(|d| Light {
                dir: Vec3::from(*d).normalize(),
                intensity: Vec3::splat(DEFAULT_LIGHT_INTENSITY),
            })
            .collect(),
    };
    Ok(Lighting {
        ambient: vec3(l.ambient, Vec3::ONE),
        lights,
    })
}

/// A data-driven colour or parameter `c` (scene key `at`): a layer's data or a source of
/// its own, mapped to 0..1 (NaN without data) on a `color_grid` texel grid, with its
/// colour map.
#[allow(clippy::too_many_arguments)]
fn build_color(
    scene: &LoadedScene,
    at: &[KeyPart],
    c: &ColorSpec,
    specs: &[LayerSpec],
    surface: &Surface,
    color_grid: (usize, usize),
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<ColorField> {
    let mut report = FieldReport {
        notes,
        warnings,
        classes: Vec::new(),
    };
    let name = c.colormap.clone().unwrap_or_else(|| "viridis".into());
    let map = ColorMap::named(&name).ok_or_else(|| {
        scene.error_at(
            &sub(at, "colormap"),
            format!(
                "unknown colour map {name:?}; known: {}",
                crate::colormap::NAMES.join(", ")
            ),
        )
    })?;
    let (field, mapping, name, source) = color_source(scene, at, c, specs, surface, &mut report)?;
    let (w, h) = color_grid;
    let raw = sample_grid(&field, surface, w, h);
    let synthetic = field.is_synthetic() || !report.classes.is_empty();
    let stats = mapping
        .bounds(&raw.data, synthetic)
        .map_err(|e| scene.error_at(&sub(at, "map"), e))?;
    let rule = crate::shade::ColorRule {
        mapping,
        stats,
        synthetic,
    };
    let identity = mapping.mode.unwrap_or(if synthetic {
        MapMode::Identity
    } else {
        MapMode::Percentile
    }) == MapMode::Identity;
    let t = raw.data.iter().map(|&v| rule.t(v)).collect();
    // the data values at t = 0 and 1: the mapping's bounds, symmetric for `zero`
    let range = if identity {
        (-1.0, 1.0)
    } else if mapping.range == Range::Zero {
        let m = stats.lo.abs().max(stats.hi.abs());
        (-m, m)
    } else {
        (stats.lo, stats.hi)
    };
    Ok(ColorField {
        t: Grid {
            width: w,
            height: h,
            data: t,
        },
        map,
        key: Some(crate::shade::ColorKey { name, source, range }),
        rule: Some(rule),
    })
}

/// The data field a colour spec `c` (at scene key `at`) reads on `surface`, its mapping,
/// its name and kind: a layer's (`layer = "name"`) or a source of its own.
fn color_source(
    scene: &LoadedScene,
    at: &[KeyPart],
    c: &ColorSpec,
    specs: &[LayerSpec],
    surface: &Surface,
    report: &mut FieldReport,
) -> Result<(crate::data::Field, crate::data::Mapping, String, SourceKind)> {
    Ok(match (&c.layer, c.source) {
        (Some(layer), None) => {
            let (i, s) = specs
                .iter()
                .enumerate()
                .find(|(i, s)| s.name.clone().unwrap_or_else(|| format!("layer{i}")) == *layer)
                .ok_or_else(|| scene.error_at(&sub(at, "layer"), format!("no layer is named {layer:?}")))?;
            let (f, classes) = layer_data(scene, i, s, surface, report.notes, report.warnings)?;
            report.classes = classes;
            (f, s.map, layer.clone(), s.source)
        }
        (None, Some(src)) => {
            let raster = RasterSpec {
                path: c.path.as_ref(),
                crs: c.crs.as_deref(),
                classes: c.classes.as_ref(),
                resample: c.resample,
                warp: None,
            };
            let f = build_field(scene, at, src, &raster, None, surface, report)?;
            (f, c.map, format!("{src:?}").to_lowercase(), src)
        }
        _ => {
            return Err(scene.error_at(at, "give exactly one of layer = \"name\" or source = \"...\""));
        }
    })
}

/// The data field the scene's `material.color` reads on `surface` (`specs`: the layers
/// the render uses), or `None` without one: for renderers that read the colour's data
/// at each sample ([`crate::shade::ColorRule`]).
pub fn color_data_field(
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
) -> Result<Option<crate::data::Field>> {
    let Some(c) = &scene.spec.material.color else {
        return Ok(None);
    };
    let (mut notes, mut warnings) = (Vec::new(), Vec::new());
    let mut report = FieldReport {
        notes: &mut notes,
        warnings: &mut warnings,
        classes: Vec::new(),
    };
    let at = key!["material", "color"];
    Ok(Some(color_source(scene, &at, c, specs, surface, &mut report)?.0))
}

/// `at` and one more key.
fn sub(at: &[KeyPart], part: &str) -> Vec<KeyPart> {
    let mut k = at.to_vec();
    k.push(part.into());
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::{prepare, Overrides};
    use crate::scene::SceneOrigin;

    fn scene(lights: &str) -> LoadedScene {
        let text = format!("[surface]\nshape = \"sphere\"\n[lights]\n{lights}\n");
        LoadedScene::parse(text, "sun.toml".into(), SceneOrigin::CommandLine).unwrap()
    }

    #[test]
    fn a_sun_is_fixed_to_the_ground_and_checked_where_it_enters() {
        // north-west at 45 degrees: west (-X), up (+Y), north (-Z)
        let d = sun_direction(315.0, 45.0);
        assert!(
            (d - Vec3::new(-0.5, std::f32::consts::FRAC_1_SQRT_2, -0.5)).length() < 1e-6,
            "{d}"
        );
        assert!((sun_direction(90.0, 0.0) - Vec3::X).length() < 1e-6);
        let ov = Overrides {
            size: Some((32, 32)),
            ..Overrides::default()
        };
        let p = prepare(&scene("[[lights.directional]]\nazimuth = 315.0\naltitude = 45.0"), &ov).unwrap();
        // whatever the camera, the world direction is the sun's
        let world = p.shading.lighting_world(&p.camera).lights[0].dir;
        assert!((world - d).length() < 1e-5, "{world} vs {d}");
        for (bad, says) in [
            ("azimuth = 315.0", "both an azimuth and an altitude"),
            ("altitude = 95.0\nazimuth = 0.0", "-90..90"),
            ("azimuth = nan\naltitude = 10.0", "finite"),
            ("direction = [0.0, 1.0, 0.0]\nazimuth = 1.0\naltitude = 2.0", "not both"),
            ("intensity = [1.0, 1.0, 1.0]", "needs a direction"),
            ("direction = [0.0, 1.0, 0.0]\nintensity = [1.0, -1.0, 1.0]", ">= 0"),
        ] {
            let e = prepare(&scene(&format!("[[lights.directional]]\n{bad}")), &ov)
                .err()
                .unwrap_or_else(|| panic!("{bad} was accepted"))
                .to_string();
            assert!(e.contains(says) && e.contains("lights.directional"), "{bad}: {e}");
        }
    }
}
