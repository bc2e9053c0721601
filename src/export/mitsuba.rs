//! Mitsuba 3 export (`drape export mitsuba`, docs/design.md §10): a self-contained scene
//! directory that `mitsuba DIR/scene.xml` renders with built-in plugins only —
//! `mesh.ply` (positions, normals, UVs), `normalmap.exr` (the composed bumps baked against
//! Mitsuba's own per-triangle frames, stored as raw float `0.5 n + 0.5`), a `normalmap`
//! BSDF over `diffuse` (reflectance kd * Od), the two lights as `directional` emitters with
//! irradiance pi * Ip (so `diffuse` gives Phong's diffuse term), the same camera, one
//! sample at each pixel centre through a box filter — plus `check.json` with what Mitsuba
//! lacks (ka, Ia, ks, Os, n) for the cross-check in `tests/mitsuba/`.
//!
//! [`reference`] is drape's view of exactly what was exported (the PLY's mesh with
//! Mitsuba's frames and the baked map, sampled with Mitsuba's bilinear filter), which both
//! of drape's renderers can draw.

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec3};

use super::bake::{bake_normal_map, export_mesh, texture_size, ExportMesh};
use crate::camera::Projection;
use crate::grid::Grid;
use crate::pipeline::Prepared;
use crate::settings::{Chosen, Settings};
use crate::surface::tangent::{mitsuba_dpdu, mitsuba_frame, FrameMethod};
use crate::{Error, Result};

/// Export settings.
#[derive(Clone, Copy, Debug)]
pub struct MitsubaOptions {
    /// Most vertices a DEM's mesh may have.
    pub max_vertices: usize,
    /// Longest side of the normal map, texels.
    pub max_texture_side: usize,
    /// Samples per pixel `scene.xml` asks for by default (`-D spp=N` overrides).
    pub spp: u32,
    /// Normal-map texels per analysis-grid texel along each axis (1: the DEM or finest
    /// layer grid; more bakes finer, closer to drape's per-sample composition).
    pub oversample: usize,
}

impl Default for MitsubaOptions {
    fn default() -> Self {
        MitsubaOptions {
            max_vertices: 1 << 20,
            max_texture_side: 4096,
            spp: 1,
            oversample: 1,
        }
    }
}

/// The exported data before encoding.
#[derive(Clone, Debug)]
pub struct MitsubaContent {
    /// The mesh written as PLY.
    pub mesh: ExportMesh,
    /// Unit tangent-space normals relative to Mitsuba's frames on `mesh`.
    pub normal_map: Grid<Vec3>,
    /// kd * Od per texel (linear) when data drives Od.
    pub reflectance: Option<Grid<Vec3>>,
}

/// Mitsuba 3.9's `normalmap` frame at barycentric `bary` of triangle `tri` of `mesh`:
/// N = normalized interpolated vertex normal, T = dp/du of the triangle made orthogonal to
/// N, B = N x T (docs/design.md §3), as columns (T, B, N).
pub fn frame(mesh: &crate::surface::Mesh, dpdu: &[Vec3], tri: u32, bary: Vec3) -> Mat3 {
    let [a, b, c] = mesh.triangles[tri as usize].map(|i| i as usize);
    let n = (mesh.normals[a] * bary.x + mesh.normals[b] * bary.y + mesh.normals[c] * bary.z).normalize_or(Vec3::Y);
    let (t, bt) = mitsuba_frame(n, dpdu[tri as usize]);
    Mat3::from_cols(t, bt, n)
}

/// Builds the export: the mesh, the normal map baked against Mitsuba's frames, and the
/// reflectance texture when data drives Od.
pub fn content(p: &Prepared, opts: &MitsubaOptions) -> MitsubaContent {
    let mesh = export_mesh(&p.surface, opts.max_vertices);
    let (dpdu, _) = mitsuba_dpdu(&mesh.mesh);
    let (w, h) = texture_size(&p.surface, &p.stack, opts.max_texture_side);
    let k = opts.oversample.max(1);
    let long = (w.max(h) * k).min(opts.max_texture_side.max(16));
    let size = (
        (w * long).div_ceil(w.max(h)).max(1),
        (h * long).div_ceil(w.max(h)).max(1),
    );
    let normal_map = bake_normal_map(&p.surface, &p.stack, &mesh.mesh, size, |t, b| {
        frame(&mesh.mesh, &dpdu, t, b)
    });
    // baked at the normal map's (oversampled) size, not the colour grid's: drape maps the
    // interpolated data through the colour map, Mitsuba interpolates the baked colours,
    // and the two agree only where texels are fine enough for the map to be linear
    // between them (at the colour grid's own size the default scene's terrain colours
    // measured RMSE 2.4e-3 against Mitsuba). kd Od is a texture when Od or kd comes from
    // data; ka, ks, n and Os from data have no place in the scene's diffuse BSDF
    // (docs/design.md §18).
    let kd_driven = p.shading.vary.as_ref().is_some_and(|v| v.keys[1].is_some());
    let grid = p.shading.color.as_ref().map(|c| (c.t.width, c.t.height)).or(p
        .shading
        .vary
        .as_ref()
        .filter(|_| kd_driven)
        .map(|v| (v.t.width, v.t.height)));
    let reflectance = grid.map(|(tw, th)| {
        let (w, h) = (size.0.max(tw), size.1.max(th));
        Grid::from_fn(w, h, |i, j| {
            let uv = glam::Vec2::new((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
            p.shading.material_at(uv).kd * p.shading.od_at(uv)
        })
    });
    MitsubaContent {
        mesh,
        normal_map,
        reflectance,
    }
}

/// Data t per texel as (t, 1, 0), or (0, 0, 0) without data: bilinear lookups of the two
/// channels, divided, give drape's lookup over the texels with data ([`Grid::sample_valid`]).
fn weighted(t: &[f32]) -> Vec<Vec3> {
    t.iter()
        .map(|&t| {
            if t.is_finite() {
                Vec3::new(t, 1.0, 0.0)
            } else {
                Vec3::ZERO
            }
        })
        .collect()
}

fn ply_bytes(mesh: &crate::surface::Mesh) -> Vec<u8> {
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment drape {} export (glTF UVs: v = 0 is the first image row)\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nproperty float u\nproperty float v\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        env!("CARGO_PKG_VERSION"),
        mesh.positions.len(),
        mesh.triangles.len()
    );
    let mut out = header.into_bytes();
    for k in 0..mesh.positions.len() {
        let (p, n, uv) = (mesh.positions[k], mesh.normals[k], mesh.uvs[k]);
        for v in [p.x, p.y, p.z, n.x, n.y, n.z, uv.x, uv.y] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for t in &mesh.triangles {
        out.push(3);
        for i in t {
            out.extend_from_slice(&(*i as i32).to_le_bytes());
        }
    }
    out
}

/// Writes an RGB float EXR (`values` row-major, row 0 at v = 0).
pub fn write_rgb_exr(path: &Path, width: usize, height: usize, values: &[Vec3]) -> Result<()> {
    let channel = |f: fn(&Vec3) -> f32| values.iter().map(f).collect::<Vec<f32>>();
    let channels = vec![
        ("R", channel(|v| v.x)),
        ("G", channel(|v| v.y)),
        ("B", channel(|v| v.z)),
    ];
    crate::output::write_exr(path, (width, height), Some("rgb"), channels, true)
}

fn xyz(v: Vec3) -> String {
    format!("x=\"{:.9}\" y=\"{:.9}\" z=\"{:.9}\"", v.x, v.y, v.z)
}

fn rgb(v: Vec3) -> String {
    format!("{:.9}, {:.9}, {:.9}", v.x, v.y, v.z)
}

fn rgb64(v: glam::DVec3) -> String {
    format!("{:.12}, {:.12}, {:.12}", v.x, v.y, v.z)
}

/// Writes the scene directory `dir`: `scene.xml`, `mesh.ply`, `normalmap.exr`,
/// `reflectance.exr` (with data-driven Od) and `check.json`. Returns the files written.
pub fn write(p: &Prepared, c: &MitsubaContent, dir: &Path, opts: &MitsubaOptions) -> Result<Vec<PathBuf>> {
    let mesh = &c.mesh.mesh;
    if mesh.triangles.is_empty() {
        return Err(Error::msg(format!(
            "{}: nothing to export (the surface has no triangles)",
            dir.display()
        )));
    }
    let mut files = Vec::new();
    let put = |name: &str, data: &[u8], files: &mut Vec<PathBuf>| -> Result<()> {
        let path = dir.join(name);
        crate::output::write_atomic(&path, |tmp| std::fs::write(tmp, data).map_err(|e| Error::io(&path, e)))?;
        files.push(path);
        Ok(())
    };
    put("mesh.ply", &ply_bytes(mesh), &mut files)?;
    let nm = &c.normal_map;
    let encoded: Vec<Vec3> = nm.data.iter().map(|n| *n * 0.5 + 0.5).collect();
    write_rgb_exr(&dir.join("normalmap.exr"), nm.width, nm.height, &encoded)?;
    files.push(dir.join("normalmap.exr"));
    if let Some(r) = &c.reflectance {
        write_rgb_exr(&dir.join("reflectance.exr"), r.width, r.height, &r.data)?;
        files.push(dir.join("reflectance.exr"));
    }
    if let Some(color) = &p.shading.color {
        // the check's exact colour: the data drape interpolates (t, NaN without data) and
        // the colour map's table, applied after interpolation as drape does
        write_rgb_exr(
            &dir.join("color_data.exr"),
            color.t.width,
            color.t.height,
            &weighted(&color.t.data),
        )?;
        files.push(dir.join("color_data.exr"));
    }
    if let Some(c) = &p.shading.specular_color {
        write_rgb_exr(
            &dir.join("specular_data.exr"),
            c.t.width,
            c.t.height,
            &weighted(&c.t.data),
        )?;
        files.push(dir.join("specular_data.exr"));
    }
    if let Some(v) = &p.shading.vary {
        // the parameters' values, linear in their t (so a bilinear lookup of values equals
        // drape's lookup of t then mapping), times their texel's validity, and the
        // validities: value = bilinear(value x valid) / bilinear(valid), as drape weighs
        // only the texels with data
        let value = |cell: &[f32; 4], k: usize| {
            let t = cell[k];
            if t.is_finite() {
                v.lo[k] + (v.hi[k] - v.lo[k]) * t.clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        let valid = |cell: &[f32; 4], k: usize| if cell[k].is_finite() { 1.0 } else { 0.0 };
        let (w, h) = (v.t.width, v.t.height);
        let abc: Vec<Vec3> =
            v.t.data
                .iter()
                .map(|c| Vec3::new(value(c, 0), value(c, 1), value(c, 2)))
                .collect();
        let abc_valid: Vec<Vec3> =
            v.t.data
                .iter()
                .map(|c| Vec3::new(valid(c, 0), valid(c, 1), valid(c, 2)))
                .collect();
        let fourth: Vec<Vec3> =
            v.t.data
                .iter()
                .map(|c| Vec3::new(value(c, 3), valid(c, 3), 0.0))
                .collect();
        for (name, data) in [
            ("material_abc.exr", &abc),
            ("material_abc_valid.exr", &abc_valid),
            ("material_fourth.exr", &fourth),
        ] {
            write_rgb_exr(&dir.join(name), w, h, data)?;
            files.push(dir.join(name));
        }
    }
    put("scene.xml", scene_xml(p, c, opts).as_bytes(), &mut files)?;
    let check = check_json(p, c);
    let text = serde_json::to_vec_pretty(&check).map_err(|e| Error::msg(format!("check.json: {e}")))?;
    put("check.json", &text, &mut files)?;
    Ok(files)
}

/// The settings the normal map is baked with, from the user's: on a mesh Mitsuba's
/// frames unless the user chose frames (so drape's `--tangent-frames mitsuba` and Mitsuba
/// agree); on a DEM the user's (analytic by default: the exact limit of Mitsuba's dp/du
/// frames on the full-resolution terrain).
pub fn bake_settings(user: &Settings) -> Settings {
    let mut bake = user.clone();
    if bake.surface.is_mesh() && !bake.surface.frames.given {
        bake.surface.frames = Chosen::default(FrameMethod::Mitsuba);
    }
    bake
}

/// The `<sensor>` opening of `p`'s camera. A target one unit ahead of an eye ~1 km away
/// loses the view direction to float rounding (1e-4 rad, a visible shift of the bumps in
/// oblique views): it aims at a point as far ahead as the surface, computed in f64.
fn sensor_xml(cam: &crate::camera::Camera, mesh: &crate::surface::Mesh) -> String {
    let reach = {
        let (lo, hi) = mesh.bounds();
        ((0.5 * (lo + hi) - cam.eye).length() as f64).max(1.0)
    };
    let t64 = cam.eye.as_dvec3() + cam.forward.as_dvec3() * reach;
    match cam.projection {
        Projection::Orthographic { height, pixel_aspect } => {
            // Mitsuba's orthographic camera sees x in [-1, 1] and y in [-1/aspect, 1/aspect]
            // of the film's aspect: x scaled by the half width, y so the half height
            // comes out (the same scale unless the pixels are not square)
            let half_width = 0.5 * height * cam.width as f32 / cam.height as f32 * pixel_aspect;
            let y_scale = half_width / pixel_aspect;
            format!(
                "    <sensor type=\"orthographic\">\n        <transform name=\"to_world\">\n            <scale x=\"{half_width:.9}\" y=\"{y_scale:.9}\"/>\n            <lookat origin=\"{}\" target=\"{}\" up=\"{}\"/>\n        </transform>",
                rgb(cam.eye),
                rgb64(t64),
                rgb(cam.up)
            )
        }
        Projection::Perspective { fov_y } => format!(
            "    <sensor type=\"perspective\">\n        <float name=\"fov\" value=\"{fov_y:.9}\"/>\n        <string name=\"fov_axis\" value=\"y\"/>\n        <transform name=\"to_world\">\n            <lookat origin=\"{}\" target=\"{}\" up=\"{}\"/>\n        </transform>",
            rgb(cam.eye),
            rgb64(t64),
            rgb(cam.up)
        ),
    }
}

/// `scene.xml`: sensor, film, the PLY with the `normalmap` over `diffuse`, the lights.
fn scene_xml(p: &Prepared, c: &MitsubaContent, opts: &MitsubaOptions) -> String {
    let scene = &p.settings.scene;
    let mesh = &c.mesh.mesh;
    let cam = &p.camera;
    let m = &p.shading.material;
    let world = p.shading.lighting_world(cam);
    let sensor = sensor_xml(cam, mesh);
    let (near, far) = super::bake::clip_range(mesh, cam);
    let reflectance = match &c.reflectance {
        Some(_) => "            <texture name=\"reflectance\" type=\"bitmap\">\n                <string name=\"filename\" value=\"reflectance.exr\"/>\n                <boolean name=\"raw\" value=\"true\"/>\n                <string name=\"filter_type\" value=\"bilinear\"/>\n                <string name=\"wrap_mode\" value=\"clamp\"/>\n            </texture>".to_string(),
        None => format!("            <rgb name=\"reflectance\" value=\"{}\"/>", rgb(m.kd * m.od)),
    };
    let mut emitters = String::new();
    for l in &world.lights {
        emitters += &format!(
            "    <emitter type=\"directional\">\n        <vector name=\"direction\" {}/>\n        <rgb name=\"irradiance\" value=\"{}\"/>\n    </emitter>\n",
            xyz(-l.dir),
            rgb(std::f32::consts::PI * l.intensity)
        );
    }
    format!(
        r#"<?xml version="1.0" encoding="utf-8"?>
<!-- drape {version} export of {scene_name}: Mitsuba 3 (built-in plugins only).
     Render: mitsuba -m scalar_rgb scene.xml  (-D spp=64 for more than one sample at each pixel centre).
     Direct lighting from the two directional lights through normalmap + diffuse gives
     Phong's diffuse term (reflectance kd*Od, irradiance pi*Ip). Phong's ambient and
     specular terms have no built-in plugin: check.json holds them, and tests/mitsuba
     adds them exactly. Unlike Phong, Mitsuba's direct integrator casts shadow rays. -->
<scene version="3.0.0">
    <default name="spp" value="{spp}"/>
    <integrator type="direct"/>
{sensor}
        <float name="near_clip" value="{near:.9}"/>
        <float name="far_clip" value="{far:.9}"/>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="{width}"/>
            <integer name="height" value="{height}"/>
            <string name="pixel_format" value="rgba"/>
            <string name="component_format" value="float32"/>
            <boolean name="sample_border" value="false"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="ply" id="surface">
        <string name="filename" value="mesh.ply"/>
        <boolean name="face_normals" value="false"/>
        <bsdf type="normalmap" id="bumps">
            <texture name="normalmap" type="bitmap">
                <string name="filename" value="normalmap.exr"/>
                <boolean name="raw" value="true"/>
                <string name="filter_type" value="bilinear"/>
                <string name="wrap_mode" value="clamp"/>
            </texture>
            <boolean name="use_shadowing_function" value="false"/>
            <boolean name="flip_invalid_normals" value="false"/>
            <bsdf type="diffuse">
{reflectance}
            </bsdf>
        </bsdf>
    </shape>
{emitters}</scene>
"#,
        version = env!("CARGO_PKG_VERSION"),
        scene_name = scene.path.display().to_string().replace("--", "- -"),
        spp = opts.spp,
        width = cam.width,
        height = cam.height,
    )
}

/// `check.json`: what Mitsuba has no plugin for (ka, Ia, ks, Os, n) and what the check
/// needs to know about the export.
fn check_json(p: &Prepared, c: &MitsubaContent) -> serde_json::Value {
    let scene = &p.settings.scene;
    let (mesh, nm, cam) = (&c.mesh.mesh, &c.normal_map, &p.camera);
    let m = &p.shading.material;
    let world = p.shading.lighting_world(cam);
    serde_json::json!({
        "drape_version": env!("CARGO_PKG_VERSION"),
        "scene": scene.path.display().to_string(),
        "width": cam.width,
        "height": cam.height,
        "phong": {"ka": m.ka, "kd": m.kd, "ks": m.ks, "n": m.n, "od": m.od.to_array(), "os": m.os.to_array()},
        "ambient": world.ambient.to_array(),
        "kd_od": (m.kd * m.od).to_array(),
        "ks_os": (m.ks * m.os).to_array(),
        "reflectance_texture": c.reflectance.as_ref().map(|_| "reflectance.exr"),
        "brdf": {
            "model": match m.brdf { crate::shade::Brdf::Phong => "phong", crate::shade::Brdf::CookTorrance => "cook_torrance" },
            "roughness": m.roughness,
        },
        "material_textures": p.shading.vary.as_ref().map(|_| serde_json::json!({
            "abc": "material_abc.exr",
            "abc_valid": "material_abc_valid.exr",
            "fourth": "material_fourth.exr",
        })),
        "specular_color": p.shading.specular_color.as_ref().map(|c| serde_json::json!({
            "data": "specular_data.exr",
            "lut": c.map.lut.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
            "no_data_os": m.os.to_array(),
        })),
        "color": p.shading.color.as_ref().map(|color| serde_json::json!({
            "data": "color_data.exr",
            "lut": color.map.lut.iter().map(|v| v.to_array()).collect::<Vec<_>>(),
            "no_data_od": m.od.to_array(),
        })),
        "lights": world.lights.iter().map(|l| serde_json::json!({
            "direction_to_light": l.dir.normalize().to_array(),
            "intensity": l.intensity.to_array(),
            "irradiance": (std::f32::consts::PI * l.intensity).to_array(),
        })).collect::<Vec<_>>(),
        "camera": {
            "eye": cam.eye.to_array(), "forward": cam.forward.to_array(), "up": cam.up.to_array(), "right": cam.right.to_array(),
            "projection": match cam.projection { Projection::Orthographic { .. } => "orthographic", Projection::Perspective { .. } => "perspective" },
        },
        "mesh": {"vertices": mesh.positions.len(), "triangles": mesh.triangles.len(), "decimation_stride": c.mesh.stride},
        "normal_map": {"size": [nm.width, nm.height], "frames": "Mitsuba 3 normalmap: T = dp/du orthogonalised to the interpolated normal, B = N x T", "encoding": "raw float RGB = 0.5 n + 0.5"},
    })
}
