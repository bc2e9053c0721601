//! Exports of a prepared scene to other tools: glTF 2.0 ([`gltf`]) and Mitsuba 3
//! ([`mitsuba`]). Both write the surface as a mesh plus the composed perturbation baked
//! into a tangent-space normal map relative to the frames the *receiving* renderer builds,
//! so that it reproduces drape's shading normals.

pub mod bake;
pub mod gltf;
mod gltf_builder;
pub mod mitsuba;
pub mod mitsuba_reference;

pub use bake::{
    bake_normal_map, clip_range, decode_normal, encode_normal, export_mesh, gltf_frame, shading_normal, texture_size,
    ExportMesh,
};
