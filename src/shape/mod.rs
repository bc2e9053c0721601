//! Shape analysis of a normal field (seed eqs. 2.6, 2.7; docs/design.md §6): principal
//! curvatures k1 >= k2 per texel, then Koenderink's shape index S and curvedness C.
//!
//! Units: curvatures are in 1/world-unit of the field's positions — 1/metre on terrain
//! (with the vertical exaggeration applied, since that is the shape that is shaded), 1/model
//! unit on meshes. S is dimensionless in -1..1; C is (2/pi) ln of the RMS curvature in those
//! units, so it shifts by (2/pi) ln(k) when lengths are scaled by 1/k.
//!
//! Sign: a curvature is positive where the normal tips *forward* along the walking
//! direction (convex, the top of a bump), negative where it falls back (concave, a dimple).

mod analysis;
#[cfg(target_arch = "x86_64")]
mod avx;
mod estimators;
mod field;
mod maps;
mod output;
mod overlay;
mod params;

pub use analysis::{analyse, analyse_surface};
pub use estimators::{direction_table, shape_operator, walking, walking_with};
pub use field::NormalField;
pub use maps::{curvedness, is_flat, rms_curvature, shape_index, ShapeClasses, ShapeMaps};
pub use output::{
    curvedness_position, curvedness_range, shape_index_position, write_geotiffs, write_outputs, ShapeImages,
};
pub use overlay::{overlay_shading, OverlayKind};
pub use params::{Estimator, ShapeParams, Walk};
