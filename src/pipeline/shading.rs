//! The shading stage: material, lights (view space) and data-driven colour from the
//! scene (docs/design.md §5).

use glam::Vec3;

use super::layers::build_field;
use crate::colormap::ColorMap;
use crate::data::{sample_grid, MapMode, Range};
use crate::error::Result;
use crate::grid::Grid;
use crate::key;
use crate::scene::{ColorSpec, LayerSpec, LoadedScene};
use crate::shade::{ColorField, Light, Lighting, Material, Shading, DEFAULT_LIGHTS_VIEW, DEFAULT_LIGHT_INTENSITY};
use crate::surface::Surface;

fn vec3(a: Option<[f32; 3]>, default: Vec3) -> Vec3 {
    a.map_or(default, Vec3::from)
}

/// Material, lights and data-driven colour from the scene; the colour grid is `color_grid`
/// texels.
pub fn build_shading(
    scene: &LoadedScene,
    specs: &[LayerSpec],
    surface: &Surface,
    color_grid: (usize, usize),
) -> Result<Shading> {
    Ok(Shading {
        material: build_material(scene)?,
        lighting_view: build_lighting(scene)?,
        color: match &scene.spec.material.color {
            None => None,
            Some(c) => Some(build_color(scene, c, specs, surface, color_grid)?),
        },
    })
}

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
        os: vec3(m.os, d.os),
    };
    if !(material.n.is_finite() && material.n >= 0.0) {
        return Err(scene.error_at(&key!["material", "n"], "specular exponent must be >= 0"));
    }
    Ok(material)
}

/// Ambient and directional lights in view space (default: above and right of the viewer).
fn build_lighting(scene: &LoadedScene) -> Result<Lighting> {
    let l = &scene.spec.lights;
    let lights = match &l.directional {
        Some(list) => list
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let dir = Vec3::from(s.direction);
                if !dir.is_finite() || dir.length_squared() == 0.0 {
                    return Err(scene.error_at(
                        &key!["lights", "directional", i, "direction"],
                        "must be a non-zero vector",
                    ));
                }
                Ok(Light {
                    dir: dir.normalize(),
                    intensity: vec3(s.intensity, Vec3::splat(DEFAULT_LIGHT_INTENSITY)),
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

/// The data-driven diffuse colour `c`: a layer's data or a source of its own, mapped to
/// 0..1 (NaN without data) on a `color_grid` texel grid.
fn build_color(
    scene: &LoadedScene,
    c: &ColorSpec,
    specs: &[LayerSpec],
    surface: &Surface,
    color_grid: (usize, usize),
) -> Result<ColorField> {
    let name = c.colormap.clone().unwrap_or_else(|| "viridis".into());
    let map = ColorMap::named(&name).ok_or_else(|| {
        scene.error_at(
            &key!["material", "color", "colormap"],
            format!(
                "unknown colour map {name:?}; known: {}",
                crate::colormap::NAMES.join(", ")
            ),
        )
    })?;
    let (field, mapping, (w, h)) = match (&c.layer, c.source) {
        (Some(layer), None) => {
            let (i, s) = specs
                .iter()
                .enumerate()
                .find(|(i, s)| s.name.clone().unwrap_or_else(|| format!("layer{i}")) == *layer)
                .ok_or_else(|| {
                    scene.error_at(
                        &key!["material", "color", "layer"],
                        format!("no layer is named {layer:?}"),
                    )
                })?;
            let f = build_field(scene, &key!["layers", i], s.source, s.path.as_ref(), Some(s))?;
            (f, s.map, color_grid)
        }
        (None, Some(src)) => {
            let f = build_field(scene, &key!["material", "color"], src, c.path.as_ref(), None)?;
            (f, c.map, color_grid)
        }
        _ => {
            return Err(scene.error_at(
                &key!["material", "color"],
                "give exactly one of layer = \"name\" or source = \"...\"",
            ));
        }
    };
    let raw = sample_grid(&field, surface, w, h);
    let synthetic = field.is_synthetic();
    let stats = mapping
        .bounds(&raw.data, synthetic)
        .map_err(|e| scene.error_at(&key!["material", "color", "map"], e))?;
    let identity = mapping.mode.unwrap_or(if synthetic {
        MapMode::Identity
    } else {
        MapMode::Percentile
    }) == MapMode::Identity;
    let to_unit = |f: f32| {
        if mapping.range == Range::Unsigned && !identity {
            f
        } else {
            0.5 * (f + 1.0)
        }
    };
    let t = raw
        .data
        .iter()
        .map(|&v| {
            if v.is_finite() {
                to_unit(mapping.apply(v, &stats, synthetic))
            } else {
                f32::NAN
            }
        })
        .collect();
    Ok(ColorField {
        t: Grid {
            width: w,
            height: h,
            data: t,
        },
        map,
    })
}
