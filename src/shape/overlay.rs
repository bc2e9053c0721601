//! S or C draped on the surface: a [`Shading`] that shows the analysis colour map unlit
//! (ambient only, Ia = ka = 1, no diffuse or specular), so both renderers draw it.

use glam::Vec3;

use super::maps::ShapeMaps;
use super::output::{curvedness_position, shape_index_position};
use crate::colormap::ColorMap;
use crate::grid::Grid;
use crate::shade::{ColorField, Lighting, Material, Shading};

crate::named_enum! {
    /// Which analysis map an overlay shows (`--overlay`).
    pub enum OverlayKind ("overlay") {
        /// Shape index S with the seed's purple-gray-black-gray-cyan map (flats black).
        ShapeIndex = "shape-index",
        /// Curvedness C over a range with the black-blue-cyan-white map (flats black).
        Curvedness = "curvedness",
    }
}

/// The shading that draws `maps`' S or C on the surface instead of Phong; `c_range` maps
/// curvedness to the colour map's ends. The light directions are kept (they do not matter).
pub fn overlay_shading(maps: &ShapeMaps, kind: OverlayKind, c_range: (f32, f32), base: &Shading) -> Shading {
    let (values, map): (Vec<f32>, &str) = match kind {
        OverlayKind::ShapeIndex => (
            maps.shape_index.iter().map(|&s| shape_index_position(s)).collect(),
            "shape_index",
        ),
        OverlayKind::Curvedness => (
            maps.curvedness
                .iter()
                // flat (NaN, as is a non-finite position) is the material's black
                .map(|&c| curvedness_position(c, c_range))
                .collect(),
            "curvedness",
        ),
    };
    Shading {
        material: Material {
            ka: 1.0,
            kd: 0.0,
            ks: 0.0,
            od: Vec3::ZERO,
            ..base.material
        },
        lighting_view: Lighting {
            ambient: Vec3::ONE,
            lights: base.lighting_view.lights.clone(),
        },
        color: Some(ColorField {
            t: Grid {
                width: maps.width,
                height: maps.height,
                data: values,
            },
            map: ColorMap::named(map).expect("built-in map"),
            key: None,
            rule: None,
        }),
        // the overlay is ambient colour only
        vary: None,
        specular_color: None,
    }
}
