//! The shading stage: material, lights (view space) and data-driven colour from the
//! settings (docs/design.md §5).

use super::layers::{build_field, FieldReport};
use crate::data::{sample_grid, Field, MapMode, Range};
use crate::error::Result;
use crate::grid::Grid;
use crate::model::Brdf;
use crate::settings::{DataColor, DataRef, LightDirection, Settings};
use crate::shade::{sun_direction, ColorField, ColorKey, Light, Lighting, MaterialField, Shading};
use crate::surface::Surface;

/// Material, lights and data-driven colour from the settings; the colour grid is
/// `color_grid` texels; `camera` turns suns (lights fixed to the ground) into view space.
pub fn build_shading(
    settings: &Settings,
    surface: &Surface,
    color_grid: (usize, usize),
    camera: &crate::camera::Camera,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Shading> {
    let mut report = FieldReport { notes, warnings };
    let color = settings
        .color
        .as_ref()
        .map(|c| build_color(settings, c, surface, color_grid, &mut report))
        .transpose()?;
    let specular_color = settings
        .vary
        .os
        .as_ref()
        .map(|c| build_color(settings, c, surface, color_grid, &mut report))
        .transpose()?;
    let material = settings.material;
    let mut fields: Vec<(usize, ColorField, [f32; 2])> = Vec::new();
    for (k, p) in settings.vary.params.iter().enumerate() {
        let Some(p) = p else { continue };
        let as_color = DataColor {
            data: p.data.clone(),
            colormap: crate::colormap::ColorMap::named("viridis").expect("viridis is a colour map"),
        };
        fields.push((
            k,
            build_color(settings, &as_color, surface, color_grid, &mut report)?,
            p.range,
        ));
    }
    let vary = (!fields.is_empty()).then(|| {
        let (w, h) = (fields[0].1.t.width, fields[0].1.t.height);
        let mut t = Grid::filled(w, h, [f32::NAN; 4]);
        let fourth = if material.brdf == Brdf::CookTorrance {
            material.roughness
        } else {
            material.n
        };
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
        lighting_view: build_lighting(settings, camera),
        color,
        vary,
        specular_color,
    })
}

/// Ambient and directional lights in view space; a sun's ground-fixed direction is
/// turned into `camera`'s view space.
fn build_lighting(settings: &Settings, camera: &crate::camera::Camera) -> Lighting {
    let l = &settings.lights;
    Lighting {
        ambient: l.ambient,
        lights: l
            .directional
            .iter()
            .map(|d| Light {
                dir: match d.toward {
                    LightDirection::View(v) => v,
                    LightDirection::Sun { azimuth, altitude } => {
                        camera.world_to_view(sun_direction(azimuth, altitude)).normalize()
                    }
                },
                intensity: d.intensity,
            })
            .collect(),
    }
}

/// The data field `data` reads on `surface`.
pub fn field_of(settings: &Settings, data: &DataRef, surface: &Surface) -> Result<Field> {
    let (mut notes, mut warnings) = (Vec::new(), Vec::new());
    let mut report = FieldReport {
        notes: &mut notes,
        warnings: &mut warnings,
    };
    build_field(settings, &data.at, &data.source, surface, &mut report)
}

/// A data-driven colour or parameter: its data mapped to 0..1 (NaN without data) on a
/// `color_grid` texel grid, with its colour map.
fn build_color(
    settings: &Settings,
    c: &DataColor,
    surface: &Surface,
    color_grid: (usize, usize),
    report: &mut FieldReport,
) -> Result<ColorField> {
    let data = &c.data;
    let field = build_field(settings, &data.at, &data.source, surface, report)?;
    let (w, h) = color_grid;
    let raw = sample_grid(&field, surface, w, h);
    let synthetic = data.source.is_synthetic();
    let mapping = data.map;
    let stats = mapping.bounds(&raw.data, synthetic).map_err(|e| {
        let mut at = data.at.clone();
        at.push("map".into());
        settings.error_at(&at, e)
    })?;
    let rule = crate::shade::ColorRule {
        mapping,
        stats,
        synthetic,
    };
    let identity = mapping.mode_for(synthetic) == MapMode::Identity;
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
        map: c.colormap.clone(),
        key: Some(ColorKey {
            name: data.name.clone(),
            source: data.source.kind(),
            range,
        }),
        rule: Some(rule),
    })
}

/// The data field the settings' `material.color` reads on `surface`, or `None` without
/// one: for renderers that read the colour's data at each sample
/// ([`crate::shade::ColorRule`]).
pub fn color_data_field(settings: &Settings, surface: &Surface) -> Result<Option<Field>> {
    settings
        .color
        .as_ref()
        .map(|c| field_of(settings, &c.data, surface))
        .transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::prepare;
    use crate::scene::{LoadedScene, SceneOrigin};
    use crate::settings::Flags;
    use glam::Vec3;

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
        let flags = Flags {
            size: Some((32, 32)),
            ..Flags::default()
        };
        let p = prepare(
            &scene("[[lights.directional]]\nazimuth = 315.0\naltitude = 45.0"),
            &flags,
        )
        .unwrap();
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
            let e = prepare(&scene(&format!("[[lights.directional]]\n{bad}")), &flags)
                .err()
                .unwrap_or_else(|| panic!("{bad} was accepted"))
                .to_string();
            assert!(e.contains(says) && e.contains("lights.directional"), "{bad}: {e}");
        }
    }
}
