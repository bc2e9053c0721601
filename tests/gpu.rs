//! The GPU renderer: WGSL validated by naga, the uniform layout checked against naga's,
//! and GPU-vs-CPU parity on every scene. Needs a GPU adapter (lavapipe counts); without
//! one the parity tests say SKIPPED loudly, and `DRAPE_REQUIRE_GPU=1` (set by CI) turns
//! that into a failure.

use std::path::PathBuf;

use drape::cpu::Tracer;
use drape::gpu::shared::{struct_layouts, Vertex, WgslValue, WGSL_CONSTANTS};
use drape::image::{Aov, Image};
use drape::pipeline::prepare;
use drape::render::Backend;
use drape::scene::LoadedScene;
use drape::settings::Flags;

use crate::util::{gpu_context, render, repo};

fn context() -> Option<drape::gpu::GpuContext> {
    gpu_context("GPU parity tests")
}

fn shaders() -> Vec<(PathBuf, String)> {
    let dir = repo().join("shaders");
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "wgsl") {
            let src = std::fs::read_to_string(&p).unwrap();
            out.push((p, src));
        }
    }
    out
}

#[test]
fn naga_parses_and_validates_every_wgsl_file() {
    let all = shaders();
    assert!(!all.is_empty());
    for (p, src) in all {
        let module = naga::front::wgsl::parse_str(&src)
            .unwrap_or_else(|e| panic!("{}: {}", p.display(), e.emit_to_string(&src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {e:?}", p.display()));
    }
}

fn parse(name: &str) -> naga::Module {
    let src = std::fs::read_to_string(repo().join("shaders").join(name)).unwrap();
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&src)))
}

#[test]
fn uniform_structs_match_the_wgsl_layout() {
    for (file, rust) in struct_layouts() {
        let module = parse(file);
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let (_, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(rust.name))
            .unwrap_or_else(|| panic!("{file}: no struct {}", rust.name));
        let naga::TypeInner::Struct { members, span } = &ty.inner else {
            panic!("{file}: {} is not a struct", rust.name)
        };
        assert_eq!(*span as usize, rust.size, "{file}: {} size", rust.name);
        let wgsl: Vec<(String, usize)> = members
            .iter()
            .map(|m| (m.name.clone().unwrap(), m.offset as usize))
            .collect();
        let rust_fields: Vec<(String, usize)> = rust.fields.iter().map(|(n, o)| (n.to_string(), *o)).collect();
        assert_eq!(wgsl, rust_fields, "{file}: {} fields and offsets", rust.name);
    }
}

#[test]
fn vertex_attributes_match_the_wgsl_vertex_input() {
    let module = parse("drape.wgsl");
    let (_, ty) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("VertexIn"))
        .expect("struct VertexIn");
    let naga::TypeInner::Struct { members, .. } = &ty.inner else {
        panic!("VertexIn is not a struct")
    };
    assert_eq!(
        members.len(),
        Vertex::ATTRIBUTES.len(),
        "one attribute per VertexIn member"
    );
    for (k, (m, attr)) in members.iter().zip(Vertex::ATTRIBUTES).enumerate() {
        let Some(naga::Binding::Location { location, .. }) = m.binding else {
            panic!("VertexIn.{:?} has no location", m.name)
        };
        assert_eq!(location, attr.shader_location, "VertexIn.{:?} location", m.name);
        assert_eq!(attr.offset as usize, Vertex::OFFSETS[k], "attribute {k} offset");
        let size = module.types[m.ty].inner.size(module.to_ctx()) as u64;
        assert_eq!(size, attr.format.size(), "VertexIn.{:?} size", m.name);
    }
    let last = Vertex::ATTRIBUTES.last().unwrap();
    assert_eq!(
        (last.offset + last.format.size()) as usize,
        std::mem::size_of::<Vertex>(),
        "the attributes cover the vertex"
    );
}

#[test]
fn shared_constants_have_one_name_and_value_in_both_languages() {
    let module = parse("drape.wgsl");
    let mut wgsl = std::collections::BTreeMap::new();
    for (_, c) in module.constants.iter() {
        let name = c.name.clone().expect("named constant");
        let value = match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => WgslValue::U32(v),
            naga::Expression::Literal(naga::Literal::F32(v)) => WgslValue::F32(v),
            ref e => panic!("{name}: not a u32 or f32 literal: {e:?}"),
        };
        wgsl.insert(name, value);
    }
    let rust: std::collections::BTreeMap<String, WgslValue> =
        WGSL_CONSTANTS.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    assert_eq!(
        wgsl, rust,
        "every WGSL constant is named and valued as in src/gpu/shared.rs"
    );
    // the hole sentinel: one value, and below any valid datum
    assert_eq!(rust["HOLE"], WgslValue::F32(drape::gpu::shared::HOLE));
}

/// Converts linear to 8-bit sRGB like the PNG writer.
fn q(v: f32) -> i32 {
    (drape::colormap::linear_to_srgb(v) * 255.0).round() as i32
}

/// Triangles with an edge not shared by exactly two triangles in index space: mesh
/// boundaries and attribute seams (UV seams, creases), where vertices are split.
fn seam_triangles(mesh: &drape::surface::Mesh) -> Vec<bool> {
    let mut count = std::collections::HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    mesh.triangles
        .iter()
        .map(|t| (0..3).any(|k| count[&(t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))] != 2))
        .collect()
}

/// Pixels away from discontinuities: covered in both images with all 8 neighbours, whose
/// pixel-centre rays (cast here through the CPU tracer) show no depth jump (occlusion
/// boundary, > 5%), and whose own samples all lie more than 1e-3 (barycentric) from the
/// edges of triangles with a discontinuous edge (a seam or boundary in index space; with
/// per-triangle frames, every triangle). Both renderers sample the same positions, so
/// only samples on such an edge can land on different sides of it.
fn interior(a: &Image, b: &Image, hits: &[Option<(usize, f32)>], near_edge: &[bool], x: usize, y: usize) -> bool {
    let (w, h) = (a.width as usize, a.height as usize);
    if x == 0 || y == 0 || x + 1 >= w || y + 1 >= h {
        return false;
    }
    let Some((_, tc)) = hits[y * w + x] else {
        return false;
    };
    if near_edge[y * w + x] {
        return false;
    }
    (y - 1..=y + 1).all(|j| {
        (x - 1..=x + 1).all(|i| {
            let k = j * w + i;
            a.pixels[k].w == 1.0 && b.pixels[k].w == 1.0 && hits[k].is_some_and(|(_, d)| (d - tc).abs() <= 0.05 * tc)
        })
    })
}

#[test]
fn gpu_matches_cpu_on_every_scene() {
    let Some(ctx) = context() else { return };
    eprintln!("GPU: {}", ctx.describe());
    let dir = repo().join("scenes");
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    for path in scenes {
        let scene = LoadedScene::load(&path).unwrap();
        for (aov, ss, frames) in [
            (Aov::Shading, 1, None),
            (Aov::Normal, 1, None),
            (Aov::Shading, 2, Some(drape::surface::tangent::FrameMethod::Mitsuba)),
        ] {
            let ov = Flags {
                size: Some((160, 0)),
                aov: Some(aov),
                supersample: Some(ss),
                frames,
                ..Flags::default()
            };
            let p = prepare(&scene, &ov).unwrap();
            let tracer = Tracer::new(p.surface.mesh());
            let cpu = render(&p, Backend::Cpu);
            let gpu = render(&p, Backend::Gpu);
            let (w, h) = (cpu.width as usize, cpu.height as usize);
            let seams = seam_triangles(p.surface.mesh());
            let hits: Vec<Option<(usize, f32)>> = (0..w * h)
                .map(|k| {
                    let r = p
                        .camera
                        .ray(glam::Vec2::new((k % w) as f32 + 0.5, (k / w) as f32 + 0.5));
                    tracer.intersect(r.origin, r.dir).map(|h| (h.triangle, h.t))
                })
                .collect();
            let same_triangle = frames.is_some();
            let near_edge: Vec<bool> = (0..w * h)
                .map(|k| {
                    (0..ss * ss).any(|s| {
                        let sub =
                            glam::Vec2::new(((s % ss) as f32 + 0.5) / ss as f32, ((s / ss) as f32 + 0.5) / ss as f32);
                        let r = p.camera.ray(glam::Vec2::new((k % w) as f32, (k / w) as f32) + sub);
                        tracer
                            .intersect(r.origin, r.dir)
                            .is_some_and(|h| (same_triangle || seams[h.triangle]) && h.bary.min_element() < 1e-3)
                    })
                })
                .collect();
            let (mut worst, mut worst_deg, mut compared, mut silhouette, mut over) =
                (0i32, 0f64, 0usize, 0usize, 0usize);
            for y in 0..h {
                for x in 0..w {
                    let (c, g) = (cpu.pixels[y * w + x], gpu.pixels[y * w + x]);
                    if !interior(&cpu, &gpu, &hits, &near_edge, x, y) {
                        silhouette += (c.w != g.w) as usize;
                        continue;
                    }
                    compared += 1;
                    match aov {
                        Aov::Shading => {
                            let d = (0..3).map(|k| (q(c[k]) - q(g[k])).abs()).max().unwrap();
                            over += (d > 1) as usize;
                            worst = worst.max(d);
                        }
                        Aov::Normal => {
                            let (a, b) = (c.truncate().as_dvec3(), g.truncate().as_dvec3());
                            worst_deg = worst_deg.max(a.cross(b).length().atan2(a.dot(b)).to_degrees());
                        }
                    }
                }
            }
            let name = path.file_name().unwrap().to_string_lossy();
            eprintln!("{name:<26} {aov:?} ss {ss} {frames:?}: {compared} pixels compared, {silhouette} silhouette pixels differ in coverage; max diff {worst}/255 ({over} over 1/255), normals {worst_deg:.4} deg");
            assert!(compared > w * h / 20, "{name}: too few pixels compared");
            assert!(worst <= 1, "{name} {aov:?} {frames:?}: {worst}/255 ({over} pixels)");
            assert!(
                worst_deg <= 0.05,
                "{name} {aov:?}: normals differ by {worst_deg} degrees"
            );
        }
    }
}

#[test]
fn shape_overlay_matches_cpu() {
    if context().is_none() {
        return;
    }
    let scene = LoadedScene::embedded_default();
    let ov = Flags {
        size: Some((200, 0)),
        ..Flags::default()
    };
    let mut p = prepare(&scene, &ov).unwrap();
    // the renderers agree at the same samples: the plan kernel's per-pixel refinement
    // (issue 30) is the CPU's alone, so both take the plan's samples everywhere here
    p.settings.output.refine = None;
    let maps = drape::shape::analyse_surface(&p.surface, &p.stack, &drape::shape::ShapeParams::default(), 4096);
    for kind in [
        drape::shape::OverlayKind::ShapeIndex,
        drape::shape::OverlayKind::Curvedness,
    ] {
        let range = drape::shape::curvedness_range(&maps).unwrap();
        p.shading = drape::shape::overlay_shading(&maps, kind, range, &p.shading);
        let cpu = render(&p, Backend::Cpu);
        let gpu = render(&p, Backend::Gpu);
        let (mut worst, mut compared) = (0, 0);
        for (c, g) in cpu.pixels.iter().zip(&gpu.pixels) {
            if c.w < 1.0 || g.w < 1.0 {
                continue;
            }
            compared += 1;
            worst = worst.max((0..3).map(|k| (q(c[k]) - q(g[k])).abs()).max().unwrap());
        }
        eprintln!("overlay {kind:?}: {compared} pixels, max diff {worst}/255");
        assert!(compared > 10_000);
        assert!(worst <= 1, "overlay {kind:?}: GPU and CPU differ by {worst}/255");
    }
}

/// The CLI with `WGPU_BACKEND=backend`: a plan view of the default scene, `args` added.
fn drape_on(backend: &str, dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_drape"))
        .current_dir(dir)
        .args(["render", "--size", "96x0", "--quality", "fixed", "--legend", "none"])
        .args(args)
        .env("WGPU_BACKEND", backend)
        .env("XDG_RUNTIME_DIR", "/tmp")
        .output()
        .unwrap()
}

/// wgpu's GL backend (llvmpipe has no renderable 32-bit float format): the renderer picks
/// an `Rgba32Uint` target holding the floats' bits and matches the CPU.
#[test]
fn the_gl_backend_renders_and_matches_the_cpu() {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: wgpu::Backends::GL,
        ..wgpu::InstanceDescriptor::new_without_display_handle_from_env()
    });
    let Ok(adapter) = pollster::block_on(instance.request_adapter(&Default::default())) else {
        crate::util::skip(
            "GPU",
            "the GL backend test needs Mesa's EGL/GL (libegl1, libgl1-mesa-dri)",
        );
        return;
    };
    let caps = drape::gpu::context::Capabilities::of(&adapter).expect("GL on llvmpipe is usable");
    eprintln!(
        "GL adapter: {:?}, colour target {:?}",
        adapter.get_info().name,
        caps.color_format
    );
    let dir = tempfile::tempdir().unwrap();
    let gl = drape_on("gl", dir.path(), &["--backend", "gpu", "-o", "gl.png"]);
    assert!(gl.status.success(), "{}", String::from_utf8_lossy(&gl.stderr));
    assert!(
        String::from_utf8_lossy(&gl.stderr).contains("Gl"),
        "{}",
        String::from_utf8_lossy(&gl.stderr)
    );
    let cpu = drape_on("gl", dir.path(), &["--backend", "cpu", "-o", "cpu.png"]);
    assert!(cpu.status.success());
    let a = image::open(dir.path().join("gl.png")).unwrap().to_rgba8();
    let b = image::open(dir.path().join("cpu.png")).unwrap().to_rgba8();
    let mut diffs: Vec<i32> = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(&x, &y)| (i32::from(x) - i32::from(y)).abs())
        .collect();
    diffs.sort_unstable();
    let p999 = diffs[diffs.len() * 999 / 1000];
    assert!(p999 <= 1, "GL against CPU: p99.9 {p999} levels of 8 bits");
}

/// No adapter at all (a backend this machine has none of): `auto` says in one line that
/// it renders on the CPU; `--backend gpu` exits 3 saying there is no adapter. Nothing panics.
#[test]
fn without_an_adapter_auto_falls_back_and_gpu_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    // Metal and DX12 adapters do not exist on Linux
    let none = if cfg!(target_os = "linux") { "dx12" } else { return };
    let auto = drape_on(none, dir.path(), &["-o", "auto.png"]);
    let err = String::from_utf8_lossy(&auto.stderr);
    assert!(auto.status.success(), "{err}");
    assert!(err.lines().any(|l| l.starts_with("backend: cpu")), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let gpu = drape_on(none, dir.path(), &["--backend", "gpu", "-o", "gpu.png"]);
    let err = String::from_utf8_lossy(&gpu.stderr);
    assert_eq!(gpu.status.code(), Some(3), "{err}");
    assert!(err.contains("no GPU adapter") && !err.contains("panicked"), "{err}");
    assert!(!dir.path().join("gpu.png").exists());
}

/// wgpu's errors become drape's: an oversize texture (a validation error) and a lost
/// device are [`drape::Error::Device`] (exit 3), not wgpu's panic.
#[test]
fn gpu_errors_become_drape_errors() {
    let Some(ctx) = context() else { return };
    let huge = ctx.device.limits().max_texture_dimension_2d + 1;
    let made = ctx.checked(|| {
        let _t = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("oversize"),
            size: wgpu::Extent3d {
                width: huge,
                height: 1,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::R32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        Ok(())
    });
    match made {
        Err(drape::Error::Device(why)) => assert!(why.contains("Dimension") || why.contains("dimension"), "{why}"),
        other => panic!("an oversize texture gave {other:?}"),
    }
    // the context still works after a caught error
    let scene = LoadedScene::load(&repo().join("scenes/sphere.toml")).unwrap();
    let p = prepare(
        &scene,
        &Flags {
            size: Some((32, 32)),
            ..Flags::default()
        },
    )
    .unwrap();
    let run = |ctx: &drape::gpu::GpuContext| {
        drape::gpu::render(ctx, &p.surface, &p.stack, &p.shading, &p.camera, p.options())
    };
    run(&ctx).expect("a render after a caught error");
    ctx.device.destroy();
    match run(&ctx) {
        Err(e @ drape::Error::Device(_)) => {
            assert_eq!(e.exit_code(), 3, "{e}");
        }
        other => panic!("a render on a destroyed device gave {:?}", other.map(|_| ())),
    }
}

/// A render the CPU does makes no GPU instance: a plan view under `auto` (the plan
/// kernel) and a mesh under `--backend cpu` print nothing from wgpu, EGL or Wayland,
/// even without `XDG_RUNTIME_DIR`.
#[test]
fn cpu_renders_probe_no_gpu_and_stay_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let sphere = repo().join("scenes/sphere.toml").display().to_string();
    for (args, reason) in [
        (&["-o", "plan.png"][..], "backend: cpu (a plan view"),
        (
            &[sphere.as_str(), "--backend", "cpu", "-o", "sphere.png"][..],
            "backend: cpu (asked for)",
        ),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_drape"))
            .current_dir(dir.path())
            .args(["render", "--size", "64x0", "--quality", "fixed", "--legend", "none"])
            .args(args)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("WGPU_BACKEND")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{args:?}: {err}");
        assert!(err.lines().any(|l| l.starts_with(reason)), "{args:?}: {err}");
        for noise in ["XDG_RUNTIME_DIR", "EGL", "wgpu", "MESA", "libEGL"] {
            assert!(!err.contains(noise), "{args:?} printed {noise}: {err}");
        }
    }
}
