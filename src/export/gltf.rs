//! glTF 2.0 export (`drape export gltf`): POSITION, NORMAL, TEXCOORD_0, TANGENT and indices;
//! the composed tangent-space normal map as `normalTexture`; the diffuse colour as a texture
//! when data drives Od, else as a factor; the scene's camera and its two lights
//! (KHR_lights_punctual); the georeference and the scene's parameters in `extras`. The JSON
//! is built with the `gltf-json` crate's schema types.
//!
//! Material mapping (Phong to metallic-roughness; glTF has no Phong): baseColor = Od,
//! metallic = 0, roughness = (2 / (n + 2))^(1/4) (the Blinn-Phong exponent's Beckmann width
//! alpha = sqrt(2 / (n + 2)), and roughness = sqrt(alpha) as glTF squares it), double
//! sided (drape shades both sides). ka, kd, ks and Os have no glTF counterpart; they are in
//! `extras.drape.phong`. Each light's intensity is pi * kd * Ip lux, so a Lambertian viewer
//! (radiance = Od / pi * E cos) gives Phong's diffuse term kd * Od * Ip * cos.

use std::path::{Path, PathBuf};

use gltf_json as json;

use super::bake::{bake_normal_map, export_mesh, gltf_frame, texture_size};
use super::gltf_builder::Builder;
pub use super::gltf_builder::GltfContent;
use crate::grid::Grid;
use crate::pipeline::Prepared;
use crate::surface::Source;
use crate::{Error, Result};

/// Export settings.
#[derive(Clone, Copy, Debug)]
pub struct GltfOptions {
    /// Most vertices a DEM's mesh may have (it is decimated to fit; meshes are written whole).
    pub max_vertices: usize,
    /// Longest side of the normal and colour textures, texels (rounded down to a power of
    /// two; textures are powers of two at least as fine as the DEM or layer grid).
    pub max_texture_side: usize,
}

impl Default for GltfOptions {
    fn default() -> Self {
        GltfOptions {
            max_vertices: 1 << 20,
            max_texture_side: 4096,
        }
    }
}

/// What was written.
#[derive(Clone, Debug)]
pub struct GltfReport {
    /// Files written (the .glb, or the .gltf and its side files).
    pub files: Vec<PathBuf>,
    /// Total bytes written.
    pub bytes: u64,
    /// Vertices and triangles of the mesh.
    pub vertices: usize,
    /// Triangles.
    pub triangles: usize,
    /// DEM cells per vertex step.
    pub stride: usize,
    /// Normal-map size, texels.
    pub texture: (usize, usize),
}

/// Builds the export's mesh, normal map and colour texture from a prepared scene.
pub fn content(p: &Prepared, opts: &GltfOptions) -> GltfContent {
    let mesh = export_mesh(&p.surface, opts.max_vertices);
    // power-of-two textures (mipmapped everywhere, no validator note), at least the grid
    let cap = 1usize << (usize::BITS - 1 - opts.max_texture_side.max(16).leading_zeros());
    let (w, h) = texture_size(&p.surface, &p.stack, cap);
    let size = (w.next_power_of_two().min(cap), h.next_power_of_two().min(cap));
    let normal_map = bake_normal_map(&p.surface, &p.stack, &mesh.mesh, size, |t, b| {
        gltf_frame(&mesh.mesh, t, b)
    });
    let base_color = p.shading.color.as_ref().map(|_| {
        Grid::from_fn(size.0, size.1, |i, j| {
            p.shading.od_at(glam::Vec2::new(
                (i as f32 + 0.5) / size.0 as f32,
                (j as f32 + 0.5) / size.1 as f32,
            ))
        })
    });
    GltfContent {
        mesh,
        normal_map,
        base_color,
    }
}

fn raw(v: serde_json::Value) -> json::Extras {
    serde_json::value::to_raw_value(&v).ok()
}

/// The `extras.drape` record: units, origin, georeference and the scene's parameters.
fn extras(p: &Prepared, c: &GltfContent) -> serde_json::Value {
    let scene = &p.settings.scene;
    use serde_json::json;
    let m = &p.shading.material;
    let surface = match &p.surface.source {
        Source::HeightField(hf) => {
            let georef = hf.georef.as_ref().map(|g| {
                json!({
                    "west": g.west, "north": g.north, "cell_x": g.dx, "cell_y": g.dy,
                    "geographic": g.geographic,
                    "units": if g.geographic { "degree" } else { "CRS unit" },
                    "grid_centre": [g.west + g.dx * hf.width as f64 / 2.0, g.north - g.dy * hf.height as f64 / 2.0],
                })
            });
            json!({
                "kind": "heightfield",
                "origin": "x = 0, z = 0 is the grid centre (georeference.grid_centre); +X east, -Z north; y = elevation * exaggeration, metres above the DEM's datum (not offset)",
                "dem_size": [hf.width, hf.height],
                "cell_size_m": [hf.dx, hf.dy],
                "exaggeration": hf.exaggeration,
                "decimation_stride": c.mesh.stride,
                "georeference": georef,
            })
        }
        Source::Mesh(_) => json!({
            "kind": "mesh",
            "origin": "the input mesh's own coordinates",
            "tangent_frames": format!("{:?} (written as per-vertex MikkTSpace tangents; the normal map is baked against them)", p.surface.frames),
        }),
    };
    let scene_json = toml::from_str::<toml::Value>(&scene.text)
        .ok()
        .and_then(|v| serde_json::to_value(v).ok());
    json!({
        "drape": {
            "version": env!("CARGO_PKG_VERSION"),
            "units": "metre",
            "up": "+Y",
            "scene_file": scene.path.display().to_string(),
            "scene": scene_json,
            "surface": surface,
            "layers": p.stack.layers().iter().map(|l| json!({"name": l.name, "sigma": l.sigma, "gain": l.gain})).collect::<Vec<_>>(),
            "phong": {"ka": m.ka, "kd": m.kd, "ks": m.ks, "n": m.n, "od": m.od.to_array(), "os": m.os.to_array()},
            "ambient": p.shading.lighting_view.ambient.to_array(),
            "lights_view_space": p.shading.lighting_view.lights.iter().map(|l| json!({"direction_to_light": l.dir.to_array(), "intensity": l.intensity.to_array()})).collect::<Vec<_>>(),
            "normal_map": {
                "size": [c.normal_map.width, c.normal_map.height],
                "encoding": "8-bit linear RGB = 0.5 n + 0.5; R = +X (u), G = +Y (up the image, -v), B = Z; relative to the TANGENT/NORMAL attributes",
            },
            "material_mapping": "baseColor = Od; metallic 0; roughness = (2/(n+2))^(1/4); light intensity = pi * kd * Ip lux",
        }
    })
}

/// Whether `path` asks for binary glTF: true for `.glb`, false for `.gltf`, a usage error
/// for anything else (checked before any work is done).
pub fn is_binary(path: &Path) -> Result<bool> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("glb") => Ok(true),
        Some("gltf") => Ok(false),
        _ => Err(Error::Usage(format!(
            "{}: the output must end in .glb or .gltf",
            path.display()
        ))),
    }
}

/// Writes `p` as glTF 2.0 to `path`: `.glb` (one file) or `.gltf` (plus `NAME.bin`,
/// `NAME_normal.png` and, when data drives Od, `NAME_basecolor.png` next to it). Every
/// file is written to a temporary name and renamed, side files first.
pub fn write(p: &Prepared, c: &GltfContent, path: &Path) -> Result<GltfReport> {
    let scene = &p.settings.scene;
    let binary = is_binary(path)?;
    let mesh = &c.mesh.mesh;
    if mesh.triangles.is_empty() {
        return Err(Error::msg(format!(
            "{}: nothing to export (the surface has no triangles)",
            path.display()
        )));
    }
    let mut b = Builder::new(path, binary);
    let primitive = b.geometry(mesh);
    let material = b.material(p, c)?;
    let mut nodes = vec![b.surface_node(primitive, material)];
    nodes.push(b.camera_node(&p.camera, mesh));
    nodes.extend(b.light_nodes(p));
    let scene_index = b.root.push(json::Scene {
        name: Some(scene.name.clone()),
        nodes,
        extensions: None,
        extras: None,
    });
    b.root.scene = Some(scene_index);
    b.root.extras = raw(extras(p, c));
    let (files, bytes) = b.finish()?;
    Ok(GltfReport {
        files,
        bytes,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        stride: c.mesh.stride,
        texture: (c.normal_map.width, c.normal_map.height),
    })
}
