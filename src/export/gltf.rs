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

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Mat3, Quat, Vec3};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;

use super::bake::{bake_normal_map, encode_normal, export_mesh, gltf_frame, texture_size, ExportMesh};
use crate::grid::Grid;
use crate::pipeline::Prepared;
use crate::scene::LoadedScene;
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

/// The data an export writes, before encoding (also what the round-trip test compares).
#[derive(Clone, Debug)]
pub struct GltfContent {
    /// The mesh with cleaned frames.
    pub mesh: ExportMesh,
    /// The tangent-space normal map (unit vectors), row 0 at v = 0.
    pub normal_map: Grid<Vec3>,
    /// Linear diffuse colour per texel when data drives Od.
    pub base_color: Option<Grid<Vec3>>,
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

fn png_bytes(w: usize, h: usize, rgb: &[u8], what: &str) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Default, FilterType::Adaptive)
        .write_image(rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::msg(format!("encoding the {what} texture: {e}")))?;
    Ok(out)
}

/// Appends `bytes` to the binary buffer at a 4-byte boundary; returns (offset, length).
fn append(bin: &mut Vec<u8>, bytes: &[u8]) -> (usize, usize) {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let off = bin.len();
    bin.extend_from_slice(bytes);
    (off, bytes.len())
}

fn f32_bytes<const N: usize>(v: impl Iterator<Item = [f32; N]>) -> Vec<u8> {
    v.flat_map(|a| a.into_iter().flat_map(f32::to_le_bytes)).collect()
}

fn raw(v: serde_json::Value) -> json::Extras {
    serde_json::value::to_raw_value(&v).ok()
}

/// The `extras.drape` record: units, origin, georeference and the scene's parameters.
fn extras(p: &Prepared, scene: &LoadedScene, c: &GltfContent) -> serde_json::Value {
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
    let scene_json = toml::from_str::<toml::Value>(scene.text())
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
pub fn write(p: &Prepared, scene: &LoadedScene, c: &GltfContent, path: &Path) -> Result<GltfReport> {
    let binary = is_binary(path)?;
    let mesh = &c.mesh.mesh;
    if mesh.triangles.is_empty() {
        return Err(Error::msg(format!(
            "{}: nothing to export (the surface has no triangles)",
            path.display()
        )));
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "drape".into());
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("drape {}", env!("CARGO_PKG_VERSION"))),
            version: "2.0".into(),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut bin = Vec::new();
    let view = |root: &mut json::Root, bin: &mut Vec<u8>, bytes: &[u8], target: Option<json::buffer::Target>| {
        let (off, len) = append(bin, bytes);
        root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(len),
            byte_offset: Some(USize64::from(off)),
            byte_stride: None,
            extensions: None,
            extras: None,
            name: None,
            target: target.map(Valid),
        })
    };
    let accessor = |root: &mut json::Root,
                    view: json::Index<json::buffer::View>,
                    count: usize,
                    ct: json::accessor::ComponentType,
                    ty: json::accessor::Type,
                    minmax: Option<(Vec<f32>, Vec<f32>)>| {
        root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(ct)),
            extensions: None,
            extras: None,
            type_: Valid(ty),
            min: minmax.as_ref().map(|m| json::Value::from(m.0.clone())),
            max: minmax.as_ref().map(|m| json::Value::from(m.1.clone())),
            name: None,
            normalized: false,
            sparse: None,
        })
    };
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target::{ArrayBuffer, ElementArrayBuffer};
    let n = mesh.positions.len();
    let (lo, hi) = mesh.bounds();
    // one tightly packed f32 buffer view and accessor per vertex attribute
    let mut attribute = |root: &mut json::Root, bytes: Vec<u8>, ty: T, minmax: Option<(Vec<f32>, Vec<f32>)>| {
        let v = view(root, &mut bin, &bytes, Some(ArrayBuffer));
        accessor(root, v, n, C::F32, ty, minmax)
    };
    let positions = attribute(
        &mut root,
        f32_bytes(mesh.positions.iter().map(|p| p.to_array())),
        T::Vec3,
        Some((lo.to_array().to_vec(), hi.to_array().to_vec())),
    );
    let normals = attribute(
        &mut root,
        f32_bytes(mesh.normals.iter().map(|p| p.to_array())),
        T::Vec3,
        None,
    );
    let uvs = attribute(
        &mut root,
        f32_bytes(mesh.uvs.iter().map(|p| p.to_array())),
        T::Vec2,
        None,
    );
    let tangents = attribute(
        &mut root,
        f32_bytes(mesh.tangents.iter().map(|p| p.to_array())),
        T::Vec4,
        None,
    );
    let indices = if n <= u16::MAX as usize {
        let b: Vec<u8> = mesh
            .triangles
            .iter()
            .flatten()
            .flat_map(|i| (*i as u16).to_le_bytes())
            .collect();
        let v = view(&mut root, &mut bin, &b, Some(ElementArrayBuffer));
        accessor(&mut root, v, mesh.triangles.len() * 3, C::U16, T::Scalar, None)
    } else {
        let b: Vec<u8> = mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
        let v = view(&mut root, &mut bin, &b, Some(ElementArrayBuffer));
        accessor(&mut root, v, mesh.triangles.len() * 3, C::U32, T::Scalar, None)
    };

    // textures: the normal map and, with data-driven Od, the colour (sRGB)
    let nm = &c.normal_map;
    let nm_png = png_bytes(
        nm.width,
        nm.height,
        &nm.data.iter().flat_map(|v| encode_normal(*v)).collect::<Vec<u8>>(),
        "normal",
    )?;
    let bc_png = match &c.base_color {
        Some(g) => {
            let q = |v: f32| (crate::colormap::linear_to_srgb(v.clamp(0.0, 1.0)) * 255.0).round() as u8;
            Some(png_bytes(
                g.width,
                g.height,
                &g.data
                    .iter()
                    .flat_map(|v| [q(v.x), q(v.y), q(v.z)])
                    .collect::<Vec<u8>>(),
                "colour",
            )?)
        }
        None => None,
    };
    let sampler = root.push(json::texture::Sampler {
        mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
        min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
        wrap_s: Valid(json::texture::WrappingMode::ClampToEdge),
        wrap_t: Valid(json::texture::WrappingMode::ClampToEdge),
        ..Default::default()
    });
    let mut side_files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let mut image = |root: &mut json::Root, bin: &mut Vec<u8>, png: Vec<u8>, name: &str| {
        let img = if binary {
            let v = view(root, bin, &png, None);
            json::Image {
                buffer_view: Some(v),
                mime_type: Some(json::image::MimeType("image/png".into())),
                name: Some(name.into()),
                uri: None,
                extensions: None,
                extras: None,
            }
        } else {
            let file = format!("{stem}_{name}.png");
            side_files.push((path.with_file_name(&file), png));
            json::Image {
                buffer_view: None,
                mime_type: None,
                name: Some(name.into()),
                uri: Some(file),
                extensions: None,
                extras: None,
            }
        };
        let img = root.push(img);
        root.push(json::Texture {
            name: Some(name.into()),
            sampler: Some(sampler),
            source: img,
            extensions: None,
            extras: None,
        })
    };
    let normal_tex = image(&mut root, &mut bin, nm_png, "normal");
    let color_tex = bc_png.map(|png| image(&mut root, &mut bin, png, "basecolor"));
    let m = &p.shading.material;
    let material = root.push(json::Material {
        name: Some("drape DDS bumps".into()),
        double_sided: true,
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(match color_tex {
                Some(_) => [1.0, 1.0, 1.0, 1.0],
                None => [m.od.x, m.od.y, m.od.z, 1.0],
            }),
            base_color_texture: color_tex.map(|t| json::texture::Info {
                index: t,
                tex_coord: 0,
                extensions: None,
                extras: None,
            }),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor((2.0 / (m.n + 2.0)).powf(0.25)),
            ..Default::default()
        },
        normal_texture: Some(json::material::NormalTexture {
            index: normal_tex,
            scale: 1.0,
            tex_coord: 0,
            extensions: None,
            extras: None,
        }),
        ..Default::default()
    });
    let mut attributes = BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
    attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
    attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), uvs);
    attributes.insert(Valid(json::mesh::Semantic::Tangents), tangents);
    let gl_mesh = root.push(json::Mesh {
        name: Some("surface".into()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: None,
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        extensions: None,
        extras: None,
        weights: None,
    });
    let mut nodes = vec![root.push(json::Node {
        mesh: Some(gl_mesh),
        name: Some("surface".into()),
        ..Default::default()
    })];

    // the scene's camera: glTF cameras look down their local -Z with +Y up
    let cam = &p.camera;
    let (near, far) = super::bake::clip_range(mesh, cam);
    let aspect = cam.width as f32 / cam.height as f32;
    let camera = root.push(match cam.projection {
        crate::camera::Projection::Orthographic { height } => json::Camera {
            name: Some("drape view".into()),
            orthographic: Some(json::camera::Orthographic {
                xmag: 0.5 * height * aspect,
                ymag: 0.5 * height,
                zfar: far,
                znear: near,
                extensions: None,
                extras: None,
            }),
            perspective: None,
            type_: Valid(json::camera::Type::Orthographic),
            extensions: None,
            extras: None,
        },
        crate::camera::Projection::Perspective { fov_y } => json::Camera {
            name: Some("drape view".into()),
            orthographic: None,
            perspective: Some(json::camera::Perspective {
                aspect_ratio: Some(aspect),
                yfov: fov_y.to_radians(),
                zfar: Some(far),
                znear: near,
                extensions: None,
                extras: None,
            }),
            type_: Valid(json::camera::Type::Perspective),
            extensions: None,
            extras: None,
        },
    });
    let rot = Quat::from_mat3(&Mat3::from_cols(cam.right, cam.up, -cam.forward)).normalize();
    nodes.push(root.push(json::Node {
        camera: Some(camera),
        name: Some("drape view".into()),
        rotation: Some(json::scene::UnitQuaternion(rot.to_array())),
        translation: Some(cam.eye.to_array()),
        ..Default::default()
    }));

    // the two lights, fixed in the world as drape places them for this camera
    use json::extensions::scene::khr_lights_punctual as klp;
    let world = p.shading.lighting_world(cam);
    let mut lights = Vec::new();
    for (k, l) in world.lights.iter().enumerate() {
        let ip = l.intensity.max_element().max(1e-6);
        lights.push(klp::Light {
            color: (l.intensity / ip).to_array(),
            extensions: None,
            extras: None,
            intensity: std::f32::consts::PI * m.kd * ip,
            name: Some(format!("drape light {}", k + 1)),
            range: None,
            spot: None,
            type_: Valid(klp::Type::Directional),
        });
        // a directional light shines along its local -Z: toward -dir (dir points to the light)
        let q = Quat::from_rotation_arc(Vec3::NEG_Z, -l.dir.normalize());
        nodes.push(root.push(json::Node {
            name: Some(format!("drape light {}", k + 1)),
            rotation: Some(json::scene::UnitQuaternion(q.normalize().to_array())),
            extensions: Some(json::extensions::scene::Node {
                khr_lights_punctual: Some(klp::KhrLightsPunctual {
                    light: json::Index::new(k as u32),
                }),
            }),
            ..Default::default()
        }));
    }
    if !lights.is_empty() {
        root.extensions = Some(json::extensions::Root {
            khr_lights_punctual: Some(json::extensions::root::KhrLightsPunctual { lights }),
        });
        root.extensions_used.push("KHR_lights_punctual".into());
    }
    let scene_index = root.push(json::Scene {
        name: Some(scene.name.clone()),
        nodes,
        extensions: None,
        extras: None,
    });
    root.scene = Some(scene_index);
    root.extras = raw(extras(p, scene, c));
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: (!binary).then(|| format!("{stem}.bin")),
        extensions: None,
        extras: None,
    });
    let to_err = |e: serde_json::Error| Error::msg(format!("{}: serialising glTF JSON: {e}", path.display()));
    let mut files = Vec::new();
    let mut bytes = 0u64;
    let mut put = |file: &Path, data: &[u8]| -> Result<()> {
        crate::output::write_atomic(file, |tmp| std::fs::write(tmp, data).map_err(|e| Error::io(file, e)))?;
        files.push(file.to_path_buf());
        bytes += data.len() as u64;
        Ok(())
    };
    if binary {
        let json_text = json::serialize::to_vec(&root).map_err(to_err)?;
        let glb = ::gltf::binary::Glb {
            header: ::gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                length: 0, // to_writer computes it
            },
            json: Cow::Owned(json_text),
            bin: Some(Cow::Owned(bin)),
        };
        let mut out = Vec::new();
        glb.to_writer(&mut out)
            .map_err(|e| Error::msg(format!("{}: writing GLB: {e}", path.display())))?;
        if out.len() > u32::MAX as usize {
            return Err(Error::msg(format!(
                "{}: {} bytes is over GLB's 4 GiB limit; lower --max-vertices or --max-texture-side, or write .gltf",
                path.display(),
                out.len()
            )));
        }
        put(path, &out)?;
    } else {
        put(&path.with_file_name(format!("{stem}.bin")), &bin)?;
        for (file, data) in &side_files {
            put(file, data)?;
        }
        let json_text = json::serialize::to_vec_pretty(&root).map_err(to_err)?;
        put(path, &json_text)?;
    }
    Ok(GltfReport {
        files,
        bytes,
        vertices: n,
        triangles: mesh.triangles.len(),
        stride: c.mesh.stride,
        texture: (nm.width, nm.height),
    })
}
