//! The glTF document [`super::gltf::write`] fills: the JSON root (the `gltf-json`
//! crate's schema types), the binary buffer and, for `.gltf`, the PNG side files; the
//! mesh's accessors, the material and textures, the camera and lights, and the files
//! written through temporary names.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Mat3, Quat, Vec3};
use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;

use super::bake::{encode_normal, ExportMesh};
use crate::grid::Grid;
use crate::pipeline::Prepared;
use crate::{Error, Result};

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

use json::accessor::{ComponentType as C, Type as T};
use json::buffer::Target::{ArrayBuffer, ElementArrayBuffer};

/// The glTF document being written: its JSON root, its binary buffer, and for `.gltf`
/// the PNG side files.
pub(super) struct Builder<'a> {
    pub(super) root: json::Root,
    bin: Vec<u8>,
    binary: bool,
    path: &'a Path,
    stem: String,
    side_files: Vec<(PathBuf, Vec<u8>)>,
}

/// A primitive's vertex attributes and its index accessor.
type Primitive = (
    BTreeMap<json::validation::Checked<json::mesh::Semantic>, json::Index<json::Accessor>>,
    json::Index<json::Accessor>,
);

impl<'a> Builder<'a> {
    pub(super) fn new(path: &'a Path, binary: bool) -> Builder<'a> {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "drape".into());
        let root = json::Root {
            asset: json::Asset {
                generator: Some(format!("drape {}", env!("CARGO_PKG_VERSION"))),
                version: "2.0".into(),
                ..Default::default()
            },
            ..Default::default()
        };
        Builder {
            root,
            bin: Vec::new(),
            binary,
            path,
            stem,
            side_files: Vec::new(),
        }
    }

    /// Appends `bytes` to the buffer as a new buffer view.
    fn view(&mut self, bytes: &[u8], target: Option<json::buffer::Target>) -> json::Index<json::buffer::View> {
        let (off, len) = append(&mut self.bin, bytes);
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(len),
            byte_offset: Some(USize64::from(off)),
            byte_stride: None,
            extensions: None,
            extras: None,
            name: None,
            target: target.map(Valid),
        })
    }

    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        count: usize,
        ct: C,
        ty: T,
        minmax: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        self.root.push(json::Accessor {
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
    }

    /// One tightly packed f32 buffer view and accessor for a vertex attribute.
    fn attribute(
        &mut self,
        bytes: Vec<u8>,
        n: usize,
        ty: T,
        minmax: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        let v = self.view(&bytes, Some(ArrayBuffer));
        self.accessor(v, n, C::F32, ty, minmax)
    }

    /// POSITION, NORMAL, TEXCOORD_0, TANGENT and the indices (u16 when they fit).
    pub(super) fn geometry(&mut self, mesh: &crate::surface::Mesh) -> Primitive {
        let n = mesh.positions.len();
        let (lo, hi) = mesh.bounds();
        let positions = self.attribute(
            f32_bytes(mesh.positions.iter().map(|p| p.to_array())),
            n,
            T::Vec3,
            Some((lo.to_array().to_vec(), hi.to_array().to_vec())),
        );
        let normals = self.attribute(f32_bytes(mesh.normals.iter().map(|p| p.to_array())), n, T::Vec3, None);
        let uvs = self.attribute(f32_bytes(mesh.uvs.iter().map(|p| p.to_array())), n, T::Vec2, None);
        let tangents = self.attribute(f32_bytes(mesh.tangents.iter().map(|p| p.to_array())), n, T::Vec4, None);
        let count = mesh.triangles.len() * 3;
        let indices = if n <= u16::MAX as usize {
            let b: Vec<u8> = mesh
                .triangles
                .iter()
                .flatten()
                .flat_map(|i| (*i as u16).to_le_bytes())
                .collect();
            let v = self.view(&b, Some(ElementArrayBuffer));
            self.accessor(v, count, C::U16, T::Scalar, None)
        } else {
            let b: Vec<u8> = mesh.triangles.iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
            let v = self.view(&b, Some(ElementArrayBuffer));
            self.accessor(v, count, C::U32, T::Scalar, None)
        };
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        attributes.insert(Valid(json::mesh::Semantic::TexCoords(0)), uvs);
        attributes.insert(Valid(json::mesh::Semantic::Tangents), tangents);
        (attributes, indices)
    }

    /// A PNG as an image (in the GLB's buffer, or a side file beside a `.gltf`) and a
    /// texture sampling it with `sampler`.
    fn texture(
        &mut self,
        png: Vec<u8>,
        name: &str,
        sampler: json::Index<json::texture::Sampler>,
    ) -> json::Index<json::Texture> {
        let img = if self.binary {
            let v = self.view(&png, None);
            json::Image {
                buffer_view: Some(v),
                mime_type: Some(json::image::MimeType("image/png".into())),
                name: Some(name.into()),
                uri: None,
                extensions: None,
                extras: None,
            }
        } else {
            let file = format!("{}_{name}.png", self.stem);
            self.side_files.push((self.path.with_file_name(&file), png));
            json::Image {
                buffer_view: None,
                mime_type: None,
                name: Some(name.into()),
                uri: Some(file),
                extensions: None,
                extras: None,
            }
        };
        let img = self.root.push(img);
        self.root.push(json::Texture {
            name: Some(name.into()),
            sampler: Some(sampler),
            source: img,
            extensions: None,
            extras: None,
        })
    }

    /// The material: the normal map, and with data-driven Od the colour (sRGB), else a
    /// base colour factor; roughness from the Phong exponent.
    pub(super) fn material(&mut self, p: &Prepared, c: &GltfContent) -> Result<json::Index<json::Material>> {
        let nm = &c.normal_map;
        let nm_png = png_bytes(
            nm.width,
            nm.height,
            &nm.data.iter().flat_map(|v| encode_normal(*v)).collect::<Vec<u8>>(),
            "normal",
        )?;
        let bc_png = match &c.base_color {
            Some(g) => {
                let q = crate::colormap::srgb8;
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
        let sampler = self.root.push(json::texture::Sampler {
            mag_filter: Some(Valid(json::texture::MagFilter::Linear)),
            min_filter: Some(Valid(json::texture::MinFilter::LinearMipmapLinear)),
            wrap_s: Valid(json::texture::WrappingMode::ClampToEdge),
            wrap_t: Valid(json::texture::WrappingMode::ClampToEdge),
            ..Default::default()
        });
        let normal_tex = self.texture(nm_png, "normal", sampler);
        let color_tex = bc_png.map(|png| self.texture(png, "basecolor", sampler));
        let m = &p.shading.material;
        Ok(self.root.push(json::Material {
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
        }))
    }

    pub(super) fn surface_node(
        &mut self,
        (attributes, indices): Primitive,
        material: json::Index<json::Material>,
    ) -> json::Index<json::Node> {
        let gl_mesh = self.root.push(json::Mesh {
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
        self.root.push(json::Node {
            mesh: Some(gl_mesh),
            name: Some("surface".into()),
            ..Default::default()
        })
    }

    /// The scene's camera: glTF cameras look down their local -Z with +Y up.
    pub(super) fn camera_node(
        &mut self,
        cam: &crate::camera::Camera,
        mesh: &crate::surface::Mesh,
    ) -> json::Index<json::Node> {
        let (near, far) = super::bake::clip_range(mesh, cam);
        let aspect = cam.width as f32 / cam.height as f32;
        let camera = self.root.push(match cam.projection {
            crate::camera::Projection::Orthographic { height, pixel_aspect } => json::Camera {
                name: Some("drape view".into()),
                orthographic: Some(json::camera::Orthographic {
                    xmag: 0.5 * height * aspect * pixel_aspect,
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
        self.root.push(json::Node {
            camera: Some(camera),
            name: Some("drape view".into()),
            rotation: Some(json::scene::UnitQuaternion(rot.to_array())),
            translation: Some(cam.eye.to_array()),
            ..Default::default()
        })
    }

    /// The lights as KHR_lights_punctual directional lights, fixed in the world as drape
    /// places them for this camera, intensity pi kd Ip lux (docs/design.md §9).
    pub(super) fn light_nodes(&mut self, p: &Prepared) -> Vec<json::Index<json::Node>> {
        use json::extensions::scene::khr_lights_punctual as klp;
        let world = p.shading.lighting_world(&p.camera);
        let kd = p.shading.material.kd;
        let mut lights = Vec::new();
        let mut nodes = Vec::new();
        for (k, l) in world.lights.iter().enumerate() {
            let ip = l.intensity.max_element().max(1e-6);
            lights.push(klp::Light {
                color: (l.intensity / ip).to_array(),
                extensions: None,
                extras: None,
                intensity: std::f32::consts::PI * kd * ip,
                name: Some(format!("drape light {}", k + 1)),
                range: None,
                spot: None,
                type_: Valid(klp::Type::Directional),
            });
            // a directional light shines along its local -Z: toward -dir (dir points to the light)
            let q = Quat::from_rotation_arc(Vec3::NEG_Z, -l.dir.normalize());
            nodes.push(self.root.push(json::Node {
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
            self.root.extensions = Some(json::extensions::Root {
                khr_lights_punctual: Some(json::extensions::root::KhrLightsPunctual { lights }),
            });
            self.root.extensions_used.push("KHR_lights_punctual".into());
        }
        nodes
    }

    /// Pads and declares the buffer, then writes the GLB, or the `.gltf` with its `.bin`
    /// and PNG side files, each atomically. Returns the files and their total size.
    pub(super) fn finish(mut self) -> Result<(Vec<PathBuf>, u64)> {
        let path = self.path;
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            name: None,
            uri: (!self.binary).then(|| format!("{}.bin", self.stem)),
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
        if self.binary {
            let json_text = json::serialize::to_vec(&self.root).map_err(to_err)?;
            let glb = ::gltf::binary::Glb {
                header: ::gltf::binary::Header {
                    magic: *b"glTF",
                    version: 2,
                    length: 0, // to_writer computes it
                },
                json: Cow::Owned(json_text),
                bin: Some(Cow::Owned(self.bin)),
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
            put(&path.with_file_name(format!("{}.bin", self.stem)), &self.bin)?;
            for (file, data) in &self.side_files {
                put(file, data)?;
            }
            let json_text = json::serialize::to_vec_pretty(&self.root).map_err(to_err)?;
            put(path, &json_text)?;
        }
        Ok((files, bytes))
    }
}
