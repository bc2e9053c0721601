//! Meshes: tangent frames against closed forms, MikkTSpace conventions, glTF/OBJ
//! variants, degenerate geometry, and how MikkTSpace and Mitsuba frames differ.

use std::path::{Path, PathBuf};

use base64::Engine;
use drape::pipeline::prepare;
use drape::render::Backend;
use drape::scene::LoadedScene;
use drape::settings::Flags;
use drape::surface::mesh_io::read_mesh;
use drape::surface::procedural::{tessellate, Parametric, Sphere, Torus};
use drape::surface::tangent::{first_bad_frame, mikktspace, FrameMethod, TangentReport};
use drape::surface::{Mesh, Source, Surface};
use glam::{Vec2, Vec3};

use crate::util::{render, repo_file as repo};

fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    crate::util::angle_deg(a, b) as f32
}

/// (mean, max) angle in degrees between each method's tangent and the closed-form dp/du
/// direction, at triangle centroids away from the poles (|v - 0.5| < 0.45 on the sphere).
fn tangent_errors(shape: &dyn Parametric, sphere: bool) -> Vec<(FrameMethod, f32, f32)> {
    let analytic = tessellate(shape, 96, 48);
    let mut mikk = analytic.clone();
    mikktspace(&mut mikk);
    let n = analytic.positions.len();
    let rep = TangentReport {
        vertices_in: n,
        vertices_out: n,
        fallbacks: 0,
        face_tangents: 0,
    };
    let mut out = Vec::new();
    for (method, mesh) in [
        (FrameMethod::Analytic, analytic.clone()),
        (FrameMethod::Mikktspace, mikk),
        (FrameMethod::Mitsuba, analytic),
    ] {
        let surface = Surface::from_mesh(mesh, method, rep.clone());
        let (mut sum, mut max, mut count) = (0.0f32, 0.0f32, 0);
        for t in 0..surface.mesh().triangles.len() {
            let (frame, uv) = surface.frame_at(t, Vec3::splat(1.0 / 3.0));
            if sphere && (uv.y - 0.5).abs() > 0.45 {
                continue;
            }
            let want = shape.tangent(uv);
            let want = (want - frame.n * frame.n.dot(want)).normalize();
            let e = angle_deg(frame.t, want);
            sum += e;
            max = max.max(e);
            count += 1;
            // B points up the image (toward decreasing v)
            let up = shape.position(uv - Vec2::new(0.0, 1e-3)) - shape.position(uv + Vec2::new(0.0, 1e-3));
            assert!(
                frame.b.dot(up) > 0.0,
                "{method:?}: bitangent must point toward decreasing v"
            );
        }
        out.push((method, sum / count as f32, max));
    }
    out
}

#[test]
fn sphere_and_torus_tangents_against_closed_form() {
    for (name, shape, sphere) in [
        ("sphere", &Sphere { radius: 1.0 } as &dyn Parametric, true),
        ("torus", &Torus { major: 1.0, minor: 0.4 } as &dyn Parametric, false),
    ] {
        for (method, mean, max) in tangent_errors(shape, sphere) {
            println!("{name:<7} {method:<11?} mean {mean:.4} max {max:.4} degrees");
            let bound = match method {
                FrameMethod::Analytic => 0.2,   // only interpolation between vertices
                FrameMethod::Mikktspace => 2.0, // per-vertex average of face tangents
                FrameMethod::Mitsuba => 1.0,    // one dp/du per triangle
            };
            assert!(max < bound, "{name} {method:?}: max {max} >= {bound}");
        }
    }
}

#[test]
fn mikktspace_frames_on_real_meshes_are_unit_signed_and_consistent() {
    for file in [
        "scenes/data/suzanne.glb",
        "scenes/data/bunny.obj",
        "scenes/data/teapot.obj",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let scene = LoadedScene::empty("m");
        let ov = Flags {
            mesh: Some(repo(file)),
            no_layers: true,
            size: Some((32, 32)),
            ..Flags::default()
        };
        let _ = dir;
        let p = prepare(&scene, &ov).unwrap_or_else(|e| panic!("{file}: {e}"));
        let m = p.surface.mesh();
        assert!(first_bad_frame(m, 1e-5).is_none(), "{file}");
        for t in &m.triangles {
            let w: Vec<f32> = t.iter().map(|&i| m.tangents[i as usize].w).collect();
            assert!(
                w.iter().all(|&x| x == w[0]),
                "{file}: handedness differs within a triangle"
            );
        }
    }
}

/// A glTF with one triangle pair, written as `.gltf` (buffer as data URI or external
/// file), with index type `index_type` (5121, 5123, 5125) or non-indexed, and a node
/// transform.
fn write_gltf(dir: &Path, name: &str, index_type: Option<u32>, external: bool, uri: Option<&str>) -> PathBuf {
    let pos: [f32; 12] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0];
    let mut buf: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
    let idx = [0u32, 1, 2, 0, 2, 3];
    let (count, idx_bytes) = match index_type {
        Some(5121) => (6, idx.iter().map(|&i| i as u8).collect::<Vec<u8>>()),
        Some(5123) => (6, idx.iter().flat_map(|&i| (i as u16).to_le_bytes()).collect()),
        Some(_) => (6, idx.iter().flat_map(|&i| i.to_le_bytes()).collect()),
        None => (0, Vec::new()),
    };
    let idx_offset = buf.len();
    buf.extend(&idx_bytes);
    while !buf.len().is_multiple_of(4) {
        buf.push(0);
    }
    let (positions_accessor, primitive) = if index_type.is_some() {
        (0, r#"{"attributes":{"POSITION":0},"indices":1}"#.to_string())
    } else {
        (0, r#"{"attributes":{"POSITION":0}}"#.to_string())
    };
    let _ = positions_accessor;
    let mut accessors = vec![
        r#"{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#.to_string(),
    ];
    let mut views = vec![r#"{"buffer":0,"byteOffset":0,"byteLength":48}"#.to_string()];
    if let Some(t) = index_type {
        accessors.push(format!(
            r#"{{"bufferView":1,"componentType":{t},"count":{count},"type":"SCALAR"}}"#
        ));
        views.push(format!(
            r#"{{"buffer":0,"byteOffset":{idx_offset},"byteLength":{}}}"#,
            idx_bytes.len()
        ));
    } else {
        // non-indexed: six vertices
        let tri: [usize; 6] = [0, 1, 2, 0, 2, 3];
        buf = tri
            .iter()
            .flat_map(|&i| {
                pos[i * 3..i * 3 + 3]
                    .iter()
                    .flat_map(|f| f.to_le_bytes())
                    .collect::<Vec<u8>>()
            })
            .collect();
        accessors[0] =
            r#"{"bufferView":0,"componentType":5126,"count":6,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#.to_string();
        views[0] = r#"{"buffer":0,"byteOffset":0,"byteLength":72}"#.to_string();
    }
    let buffer_uri = match (uri, external) {
        (Some(u), _) => u.to_string(),
        (None, true) => {
            std::fs::write(dir.join(format!("{name}.bin")), &buf).unwrap();
            format!("{name}.bin")
        }
        (None, false) => format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&buf)
        ),
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"children":[1],"translation":[10,0,0]}},{{"mesh":0,"scale":[2,2,2]}}],
        "meshes":[{{"primitives":[{primitive}]}}],
        "buffers":[{{"byteLength":{},"uri":"{buffer_uri}"}}],
        "bufferViews":[{}],"accessors":[{}]}}"#,
        buf.len(),
        views.join(","),
        accessors.join(",")
    );
    let p = dir.join(format!("{name}.gltf"));
    std::fs::write(&p, json).unwrap();
    p
}

#[test]
fn gltf_variants_load_with_node_transforms() {
    let dir = tempfile::tempdir().unwrap();
    for (name, idx, ext) in [
        ("u8", Some(5121), false),
        ("u16", Some(5123), true),
        ("u32", Some(5125), false),
        ("flat", None, true),
    ] {
        let p = write_gltf(dir.path(), name, idx, ext, None);
        let m = read_mesh(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(m.triangles.len(), 2, "{name}");
        // child scale 2 under parent translation 10
        let lo = m.positions.iter().fold(Vec3::splat(f32::MAX), |a, p| a.min(*p));
        let hi = m.positions.iter().fold(Vec3::splat(f32::MIN), |a, p| a.max(*p));
        assert!(
            (lo - Vec3::new(10.0, 0.0, 0.0)).length() < 1e-6 && (hi - Vec3::new(12.0, 2.0, 0.0)).length() < 1e-6,
            "{name}: {lo} {hi}"
        );
        assert!(m.normals.is_none() && m.uvs.is_none());
    }
    // KHR_mesh_quantization: the same Suzanne as the float GLB, within quantization error
    let plain = read_mesh(&repo("scenes/data/suzanne.glb")).unwrap();
    let quant = read_mesh(&repo("tests/data/suzanne_quantized.glb")).unwrap();
    let ext = read_mesh(&repo("tests/data/suzanne_quant.gltf")).unwrap();
    assert_eq!(plain.positions.len(), quant.positions.len());
    let worst = plain
        .positions
        .iter()
        .zip(&quant.positions)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f32::max);
    assert!(worst < 1e-3, "dequantized positions off by {worst}");
    let uv_worst = plain
        .uvs
        .as_ref()
        .unwrap()
        .iter()
        .zip(quant.uvs.as_ref().unwrap())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f32::max);
    assert!(uv_worst < 5e-4, "texture coordinates quantized to 12 bits: {uv_worst}");
    assert_eq!(ext.positions, quant.positions, "external .bin and GLB agree");
}

fn cli(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_drape"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn bad_meshes_exit_1_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("range.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    std::fs::write(d.join("nan.obj"), "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::fs::write(d.join("inf.obj"), "v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    std::fs::write(d.join("empty.obj"), "").unwrap();
    std::fs::write(d.join("nofaces.obj"), "v 0 0 0\nv 1 0 0\n").unwrap();
    let glb = std::fs::read(repo("scenes/data/suzanne.glb")).unwrap();
    std::fs::write(d.join("trunc.glb"), &glb[..glb.len() / 2]).unwrap();
    std::fs::write(d.join("junk.glb"), b"glTF\x02\x00\x00\x00garbage").unwrap();
    write_gltf(d, "escape", Some(5125), true, Some("../secret.bin"));
    write_gltf(d, "absolute", Some(5125), true, Some("/etc/passwd"));
    write_gltf(d, "scheme", Some(5125), true, Some("file:///etc/passwd"));
    std::fs::copy(repo("tests/data/suzanne_draco.glb"), d.join("draco.glb")).unwrap();
    // found by tools/fuzz.sh (overflows inside tobj and the gltf crate)
    std::fs::copy(
        repo("tests/data/fuzz/obj_relative_texture_index_overflow.obj"),
        d.join("fuzzed.obj"),
    )
    .unwrap();
    std::fs::copy(repo("tests/data/fuzz/glb_header_length_2.glb"), d.join("fuzzed.glb")).unwrap();
    std::fs::copy(repo("tests/data/fuzz/glb_vec2_position.glb"), d.join("vec2.glb")).unwrap();
    std::fs::copy(repo("tests/data/fuzz/gltf_count_0.gltf"), d.join("count0.gltf")).unwrap();
    std::fs::copy(repo("tests/data/fuzz/gltf_data_uri_not_utf8.gltf"), d.join("uri.gltf")).unwrap();
    // the same UV-covering quad 70 times (duplicated faces): rasterising its UVs would
    // cost 70 grids (2.5 M copies ran for hours); 60 copies are accepted
    let stacked = |copies: usize| {
        let mut s = String::from("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n");
        s += &"f 1/1 2/2 3/3 4/4\n".repeat(copies);
        s
    };
    std::fs::write(d.join("stacked.obj"), stacked(70)).unwrap();
    std::fs::write(d.join("stacked_ok.obj"), stacked(60)).unwrap();
    let o = cli(
        d,
        &["render", "--mesh", "stacked_ok.obj", "--size", "32x32", "-o", "ok.png"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (file, needle) in [
        ("range.obj", "vertex"),
        ("nan.obj", "non-finite"),
        ("inf.obj", "non-finite"),
        ("empty.obj", "empty"),
        ("nofaces.obj", "no vertices"),
        ("trunc.glb", "trunc.glb"),
        ("junk.glb", "invalid glTF"),
        ("escape.gltf", "leaves the file's folder"),
        ("absolute.gltf", "leaves the file's folder"),
        ("scheme.gltf", "leaves the file's folder"),
        ("draco.glb", "KHR_draco_mesh_compression"),
        ("missing.obj", "missing.obj"),
        ("stacked.obj", "cover the UV square 70 times over"),
        (
            "fuzzed.obj",
            "line 13: texture coordinate index -4 refers to no texture coordinate",
        ),
        ("fuzzed.glb", "the GLB header declares 2 bytes"),
        (
            "vec2.glb",
            "POSITION: accessor 0 holds Vec2 elements; glTF requires Vec3",
        ),
        ("count0.gltf", "POSITION: accessor 0 has count 0"),
        ("uri.gltf", "percent-escapes are not UTF-8"),
    ] {
        let o = cli(d, &["render", "--mesh", file, "-o", "out.png"]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{file}: {e}");
        assert!(
            e.contains(&format!("error: {file}")) && e.contains(needle),
            "{file}: expected {needle:?} in {e}"
        );
        assert!(!e.contains("panicked"), "{e}");
        assert!(!d.join("out.png").exists());
    }
}

/// Renders a small OBJ through the whole pipeline with two layers and returns the
/// surface report and whether every pixel is finite.
fn render_obj(text: &str) -> (TangentReport, Mesh, bool) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("m.obj"), text).unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        "[surface]\nmesh = \"m.obj\"\n[[layers]]\nsource = \"radial\"\nsigma = 0.05\n[[layers]]\nsource = \"slope\"\nsigma = 0.02\n[output]\nsize = [48, 48]\n",
    )
    .unwrap();
    let scene = LoadedScene::load(&dir.path().join("s.toml")).unwrap();
    let p = prepare(&scene, &Flags::default()).unwrap_or_else(|e| panic!("{e}"));
    let img = render(&p, Backend::Cpu);
    let finite = img.pixels.iter().all(|px| px.is_finite());
    (p.surface.report.clone(), p.surface.mesh().clone(), finite)
}

#[test]
fn degenerate_geometry_never_gives_nan() {
    let quad_uv = "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
    let cases = [
        // zero-area triangle (repeated vertex) and a sliver beside a good quad
        ("zero area", format!("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\n{quad_uv}f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 1/1 1/1 2/2\nf 1/1 5/1 3/3\n")),
        ("sliver", format!("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 1e-7 0\n{quad_uv}f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 1/1 2/2 5/3\n")),
        ("duplicate vertices", format!("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\n{quad_uv}f 1/1 2/2 3/3\nf 1/1 6/3 4/4\nf 1/1 5/2 6/3\n")),
        ("zero uv area", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0.5 0.5\nf 1/1 2/1 3/1\nf 1/1 3/1 4/1\n".to_string()),
        ("collinear uvs", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 0.5 0.5\nvt 1 1\nf 1/1 2/2 3/3\nf 1/1 3/3 4/2\n".to_string()),
        ("mirrored uvs", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 1 1\nf 1/1 2/2 5/4\nf 1/1 5/4 4/3\nf 2/2 3/1 6/3\nf 2/2 6/3 5/4\n".to_string()),
        ("uv seam", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0.9 0\nvt 1 0\nvt 0.9 1\nvt 1 1\nvt 0 0\nvt 0 1\nf 1/1 2/2 4/4\nf 1/1 4/4 3/3\n".to_string()),
        ("no uvs, no normals", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 1\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n".to_string()),
        ("isolated vertices", format!("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 9 9 9\nv -9 3 1\n{quad_uv}f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")),
        ("quads and n-gons", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0.5 0\nv 1.5 1.5 0\nf 1 2 3 4\nf 2 5 6 3\n".to_string()),
    ];
    for (name, text) in cases {
        let (report, mesh, finite) = render_obj(&text);
        assert!(finite, "{name}: NaN pixel");
        assert!(first_bad_frame(&mesh, 1e-5).is_none(), "{name}: bad frame");
        assert!(
            mesh.normals
                .iter()
                .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-5),
            "{name}: bad normal"
        );
        if name == "zero uv area" || name == "collinear uvs" {
            assert!(report.fallbacks > 0, "{name}: fallbacks are counted");
        }
        println!(
            "{name:<20} fallbacks {} vertices {} -> {}",
            report.fallbacks, report.vertices_in, report.vertices_out
        );
    }
}

#[test]
fn spots_are_round_on_the_surface() {
    // A 4 x 1 m plane whose UVs cover [0,1]²: u spans 4 m and v 1 m, so the measured
    // extent is (4, 1) and a layer's texel grid is four times wider than tall.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.obj"),
        "v 0 0 0\nv 4 0 0\nv 4 0 1\nv 0 0 1\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nf 1/1 3/3 2/2\nf 1/1 4/4 3/3\n",
    )
    .unwrap();
    let scene = LoadedScene::empty("p");
    let ov = Flags {
        mesh: Some(dir.path().join("p.obj")),
        size: Some((32, 32)),
        ..Flags::default()
    };
    let p = prepare(&scene, &ov).unwrap();
    assert!(
        (p.surface.uv_extent - Vec2::new(4.0, 1.0)).length() < 1e-5,
        "{}",
        p.surface.uv_extent
    );
    let l = &p.stack.layers()[0];
    let ratio = l.perturbation.width as f32 / l.perturbation.height as f32;
    assert!(
        (ratio - 4.0).abs() < 0.05,
        "texel grid follows the world aspect: {ratio}"
    );
    assert!(matches!(p.surface.source, Source::Mesh(_)));
}

#[test]
fn mikktspace_and_mitsuba_frames_differ_on_real_meshes() {
    // Not a gate on agreement: a report of how far the two conventions differ, with a
    // sanity bound (they agree on flat, unstretched regions).
    for file in [
        "scenes/data/suzanne.glb",
        "scenes/data/bunny.obj",
        "scenes/data/teapot.obj",
    ] {
        let scene = LoadedScene::empty("m");
        let mk = |frames| {
            let ov = Flags {
                mesh: Some(repo(file)),
                no_layers: true,
                size: Some((16, 16)),
                frames: Some(frames),
                ..Flags::default()
            };
            prepare(&scene, &ov).unwrap().surface
        };
        let mikk = mk(FrameMethod::Mikktspace);
        let mits = mk(FrameMethod::Mitsuba);
        let (mut sum, mut max, mut flipped) = (0.0f32, 0.0f32, 0usize);
        let n = mikk.mesh().triangles.len();
        for t in 0..n {
            let (a, _) = mikk.frame_at(t, Vec3::splat(1.0 / 3.0));
            let (b, _) = mits.frame_at(t, Vec3::splat(1.0 / 3.0));
            let e = angle_deg(a.t, b.t);
            sum += e;
            max = max.max(e);
            flipped += (a.b.dot(b.b) < 0.0) as usize;
        }
        println!("{file}: tangent angle MikkTSpace vs Mitsuba mean {:.3} max {:.3} degrees; bitangent opposite on {flipped} of {n} triangles", sum / n as f32, max);
        assert!(sum / (n as f32) < 20.0, "{file}");
    }
}

#[test]
fn triangle_strips_and_fans_become_triangles() {
    let dir = tempfile::tempdir().unwrap();
    // a unit quad's corners in strip order (0,0) (1,0) (0,1) (1,1) and fan order
    for (mode, order) in [(5, [0usize, 1, 3, 2]), (6, [0, 1, 2, 3])] {
        let corners = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let buf: Vec<u8> = order
            .iter()
            .flat_map(|&i| corners[i].iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>())
            .collect();
        let json = format!(
            r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"mode":{mode}}}]}}],
            "buffers":[{{"byteLength":48,"uri":"data:application/octet-stream;base64,{}"}}],
            "bufferViews":[{{"buffer":0,"byteLength":48}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#,
            base64::engine::general_purpose::STANDARD.encode(&buf)
        );
        let p = dir.path().join(format!("m{mode}.gltf"));
        std::fs::write(&p, json).unwrap();
        let m = read_mesh(&p).unwrap();
        assert_eq!(m.triangles.len(), 2, "mode {mode}");
        // both triangles face the same way (+Z)
        for t in &m.triangles {
            let q = t.map(|i| m.positions[i as usize]);
            assert!((q[1] - q[0]).cross(q[2] - q[0]).z > 0.0, "mode {mode}: {t:?}");
        }
    }
}

#[test]
fn hostile_gltf_accessors_and_node_graphs_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let base = std::fs::read_to_string(write_gltf(d, "base", Some(5125), false, None)).unwrap();
    let variant = |name: &str, from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        std::fs::write(d.join(format!("{name}.gltf")), base.replacen(from, to, 1)).unwrap();
    };
    // a stride smaller than a VEC3 of f32 (the gltf crate asserts on it)
    variant(
        "stride",
        r#"{"buffer":0,"byteOffset":0,"byteLength":48}"#,
        r#"{"buffer":0,"byteOffset":0,"byteLength":48,"byteStride":4}"#,
    );
    // elements past the end of their view
    variant("overrun", r#""count":4,"type":"VEC3""#, r#""count":400,"type":"VEC3""#);
    // a sparse accessor declaring a billion elements with no bytes behind them
    variant(
        "sparse",
        r#"{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}"#,
        r#"{"componentType":5126,"count":1000000000,"type":"VEC3","min":[0,0,0],"max":[1,1,0],"sparse":{"count":1,"indices":{"bufferView":1,"componentType":5125},"values":{"bufferView":0}}}"#,
    );
    let nodes = r#""nodes":[{"children":[1],"translation":[10,0,0]},{"mesh":0,"scale":[2,2,2]}]"#;
    let no_scene = |s: String| s.replacen(r#""scene":0,"scenes":[{"nodes":[0]}],"#, "", 1);
    std::fs::write(
        d.join("cycle.gltf"),
        no_scene(base.replacen(nodes, r#""nodes":[{"children":[1]},{"children":[0],"mesh":0}]"#, 1)),
    )
    .unwrap();
    variant(
        "shared",
        nodes,
        r#""nodes":[{"children":[1,2]},{"children":[2]},{"mesh":0}]"#,
    );
    for (file, needle) in [
        ("stride.gltf", "byteStride 4, smaller than its 12-byte elements"),
        ("overrun.gltf", "reaches byte"),
        ("sparse.gltf", "more than the memory budget"),
        ("cycle.gltf", "cycle"),
        ("shared.gltf", "is a child of both"),
    ] {
        let o = cli(d, &["render", "--backend", "cpu", "--mesh", file, "-o", "out.png"]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{file}: {e}");
        assert!(
            e.contains(&format!("error: {file}")) && e.contains(needle),
            "{file}: expected {needle:?} in {e}"
        );
        assert!(!d.join("out.png").exists());
    }
    // a 300 000-node chain with no scene: the roots are found in one pass (the search
    // was quadratic: past two minutes), and the chain is walked without recursion
    let n = 300_000;
    let mut chain = String::from(r#""nodes":["#);
    for i in 0..n - 1 {
        chain.push_str(&format!(r#"{{"children":[{}]}},"#, i + 1));
    }
    chain.push_str(r#"{"mesh":0}]"#);
    std::fs::write(d.join("chain.gltf"), no_scene(base.replacen(nodes, &chain, 1))).unwrap();
    let m = read_mesh(&d.join("chain.gltf")).unwrap();
    assert_eq!(m.triangles.len(), 2);
}

/// A fan of `n` slivers around one vertex whose rim waves up and down, with UVs, as OBJ.
fn wavy_fan_obj(n: usize) -> String {
    use std::fmt::Write;
    let mut obj = String::with_capacity(n * 100);
    obj.push_str("v 0 0 0\nvt 0.5 0.5\n");
    for i in 0..=n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        let _ = writeln!(obj, "v {:.6} {:.6} {:.6}", a.cos(), 0.1 * (7.0 * a).sin(), a.sin());
        let _ = writeln!(obj, "vt {:.6} {:.6}", 0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin());
    }
    for i in 0..n {
        let _ = writeln!(obj, "f 1/1 {}/{} {}/{}", i + 2, i + 2, i + 3, i + 3);
    }
    obj
}

#[test]
fn a_fan_of_300k_slivers_renders_at_the_default_quality_within_a_minute() {
    // every ray near the shared vertex meets thousands of sliver boxes: the planner
    // measures what a ray costs on the BVH and caps the samples to fit its work budget
    // (16 x 16 samples at 1024 px ran past ten minutes)
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("fan.obj"), wavy_fan_obj(300_000)).unwrap();
    let t = std::time::Instant::now();
    let o = cli(
        d,
        &["render", "-v", "--backend", "cpu", "--mesh", "fan.obj", "-o", "fan.png"],
    );
    let took = t.elapsed();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("triangle tests a ray (measured)"), "{e}");
    // and, without -v too, a warning that the samples were capped
    assert!(e.contains("warning: the mesh's slivers cost"), "{e}");
    assert!(took.as_secs_f64() < 60.0, "{took:?}: {e}");
    let img = image::open(d.join("fan.png")).unwrap().to_rgba8();
    assert!(
        img.pixels().filter(|p| p[3] == 255).count() > 10_000,
        "the fan is in view"
    );
}
