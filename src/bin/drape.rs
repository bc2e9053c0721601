//! The `drape` command.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use drape::cli::{
    Backend, BenchArgs, Cli, Command, ExportCommand, GltfArgs, MitsubaArgs, OverlayArg, RenderArgs, ShapeArgs,
    ShapeCmdArgs, SurfaceArgs,
};
use drape::cpu::{render, RenderScene, Tracer};
use drape::gpu::GpuContext;
use drape::scene::LoadedScene;
use drape::{Error, Result};

fn main() -> ExitCode {
    let cli = Cli::parse(); // bad usage: clap prints it and exits 2
    let outcome = std::panic::catch_unwind(|| run(cli));
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_usage() { 2 } else { 1 })
        }
        Err(_) => {
            eprintln!("error: internal error (a bug in drape; please report it with the input that caused it)");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(args) => cmd_render(args),
        Command::Bench(args) => cmd_bench(args),
        Command::Shape(args) => cmd_shape(args),
        Command::Export(ExportCommand::Gltf(args)) => cmd_export_gltf(args),
        Command::Export(ExportCommand::Mitsuba(args)) => cmd_export_mitsuba(args),
        Command::View(args) => {
            let scene = load_scene(&args.surface)?;
            let ov = drape::pipeline::Overrides {
                size: args.size.or(Some((960, 0))),
                ..args.surface.overrides()
            };
            let prepared = drape::pipeline::prepare(&scene, &ov)?;
            let opts = drape::viewer::ViewOptions {
                frames: args.frames,
                screenshot: args.screenshot,
            };
            drape::viewer::run(prepared, scene, opts)
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `drape bench`: frame times of the GPU and CPU renderers on one scene, same run.
fn cmd_bench(args: BenchArgs) -> Result<()> {
    let scene = load_scene(&args.surface)?;
    let ov = drape::pipeline::Overrides {
        size: Some(args.size),
        ..args.surface.overrides()
    };
    let t = Instant::now();
    let p = drape::pipeline::prepare(&scene, &ov)?;
    let prep = t.elapsed().as_secs_f64();
    let cam = p.camera;
    println!(
        "scene: {} x {} px, {} triangles, {} layers (prepared in {prep:.2} s)",
        cam.width,
        cam.height,
        p.surface.mesh.triangles.len(),
        p.stack.layers().len()
    );
    let mut gpu_frame = None;
    match GpuContext::new() {
        Ok(ctx) => {
            let t = Instant::now();
            let mut gs = drape::gpu::GpuScene::new(&ctx, &p.surface, &p.stack, &p.shading)?;
            let upload = t.elapsed().as_secs_f64();
            let frames = drape::gpu::time_frames(&ctx, &mut gs, &p.shading, &cam, args.frames.max(3));
            let frames: Vec<f64> = frames.iter().skip(1).map(|d| d.as_secs_f64()).collect();
            let m = median(frames.clone());
            let t = Instant::now();
            drape::gpu::render_scene(&ctx, &mut gs, &p.shading, &cam, p.options)?;
            let with_readback = t.elapsed().as_secs_f64();
            println!(
                "gpu {}: upload {upload:.3} s; frame median {:.2} ms ({:.1} fps) over {} frames; one frame with readback {:.1} ms",
                ctx.describe(),
                1e3 * m,
                1.0 / m,
                frames.len(),
                1e3 * with_readback
            );
            gpu_frame = Some(m);
        }
        Err(why) => println!("gpu: none ({why})"),
    }
    let t = Instant::now();
    let tracer = Tracer::new(&p.surface.mesh);
    let bvh = t.elapsed().as_secs_f64();
    let rs = RenderScene {
        surface: &p.surface,
        tracer: &tracer,
        stack: &p.stack,
        shading: &p.shading,
        camera: &cam,
    };
    let cpu: Vec<f64> = (0..args.cpu_frames.max(1))
        .map(|_| {
            let t = Instant::now();
            render(&rs, p.options, None);
            t.elapsed().as_secs_f64()
        })
        .collect();
    let c = median(cpu.clone());
    println!(
        "cpu: BVH {bvh:.3} s; frame median {:.1} ms ({:.2} fps) over {} frames",
        1e3 * c,
        1.0 / c,
        cpu.len()
    );
    if let Some(g) = gpu_frame {
        println!("ratio: the CPU frame takes {:.1}x the GPU frame", c / g);
    }
    Ok(())
}

/// The scene a surface-taking command works on: the given file, an empty scene for a
/// bare `--dem/--mesh`, or the embedded default.
fn load_scene(args: &SurfaceArgs) -> Result<LoadedScene> {
    match (&args.scene, &args.dem, &args.mesh) {
        (Some(p), _, _) => LoadedScene::load(p),
        (None, Some(p), _) | (None, None, Some(p)) => Ok(LoadedScene::empty(
            &p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "surface".into()),
        )),
        (None, None, None) => Ok(LoadedScene::embedded_default()),
    }
}

fn spinner(msg: &'static str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"));
    pb.set_message(msg);
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

fn cmd_render(args: RenderArgs) -> Result<()> {
    let started = Instant::now();
    let scene = load_scene(&args.surface)?;
    // Pick the renderer: the GPU when asked for or available, else the CPU reference.
    let gpu = match args.backend {
        Backend::Cpu => None,
        Backend::Gpu => Some(GpuContext::new().map_err(|why| Error::input("--backend gpu", why))?),
        Backend::Auto => match GpuContext::new() {
            // A software rasteriser (lavapipe, llvmpipe) is slower than the ray caster.
            Ok(ctx) if ctx.info.device_type == wgpu::DeviceType::Cpu => {
                eprintln!(
                    "backend: cpu (the adapter wgpu found, {}, is a software rasteriser; --backend gpu uses it)",
                    ctx.info.name
                );
                None
            }
            Ok(ctx) => Some(ctx),
            Err(why) => {
                eprintln!("backend: cpu ({why}; the CPU ray caster is the reference renderer)");
                None
            }
        },
    };
    if let Some(ctx) = &gpu {
        eprintln!("backend: gpu, {}", ctx.describe());
    }
    let mut prepared = prepare_verbose(&scene, &args.overrides(), args.surface.verbose)?;
    if let Some(kind) = args.overlay {
        let t = Instant::now();
        let pb = spinner("shape analysis");
        let params = shape_params(&args.shape)?;
        let maps = drape::shape::analyse_surface(&prepared.surface, &prepared.stack, &params, args.shape.max_side);
        pb.finish_and_clear();
        let kind = match kind {
            OverlayArg::ShapeIndex => drape::shape::OverlayKind::ShapeIndex,
            OverlayArg::Curvedness => drape::shape::OverlayKind::Curvedness,
        };
        let c_range = args
            .shape
            .c_range
            .or_else(|| drape::shape::curvedness_range(&maps))
            .unwrap_or((-1.0, 1.0));
        if kind == drape::shape::OverlayKind::Curvedness {
            eprintln!(
                "overlay: curvedness mapped black..white over {:.3}..{:.3}",
                c_range.0, c_range.1
            );
        }
        prepared.shading = drape::shape::overlay_shading(&maps, kind, c_range, &prepared.shading);
        prepared.timings.push(("shape", t.elapsed()));
    }
    let cam = prepared.camera;
    let gpu_image = match &gpu {
        Some(ctx) => {
            let t = Instant::now();
            let pb = spinner("rendering on the GPU");
            let image = drape::gpu::render(
                ctx,
                &prepared.surface,
                &prepared.stack,
                &prepared.shading,
                &cam,
                prepared.options,
            );
            pb.finish_and_clear();
            prepared.timings.push(("render", t.elapsed()));
            match image {
                Ok(img) => Some(img),
                Err(e) if args.backend == Backend::Auto => {
                    eprintln!("backend: cpu (the GPU could not render this scene: {e})");
                    None
                }
                Err(e) => return Err(Error::input("--backend gpu", e.to_string())),
            }
        }
        None => None,
    };
    let backend = if gpu_image.is_some() { "gpu" } else { "cpu" };
    let image = match gpu_image {
        Some(img) => img,
        None => {
            let t = Instant::now();
            let pb = spinner("building BVH");
            let tracer = Tracer::new(&prepared.surface.mesh);
            pb.finish_and_clear();
            prepared.timings.push(("bvh", t.elapsed()));
            let pb = ProgressBar::new(cam.height as u64);
            pb.set_style(
                ProgressStyle::with_template("rendering {bar:40} {pos}/{len} rows {elapsed} (eta {eta})")
                    .expect("valid template"),
            );
            let t = Instant::now();
            let image = render(
                &RenderScene {
                    surface: &prepared.surface,
                    tracer: &tracer,
                    stack: &prepared.stack,
                    shading: &prepared.shading,
                    camera: &cam,
                },
                prepared.options,
                Some(&pb),
            );
            pb.finish_and_clear();
            prepared.timings.push(("render", t.elapsed()));
            image
        }
    };
    let t = Instant::now();
    drape::output::write_image(&image, prepared.options.aov, &prepared.output)?;
    prepared.timings.push(("write", t.elapsed()));
    if args.timings {
        for (stage, d) in &prepared.timings {
            eprintln!("time {stage:>7}: {:8.3} s", d.as_secs_f64());
        }
        eprintln!("time   total: {:8.3} s", started.elapsed().as_secs_f64());
    }
    println!(
        "wrote {} ({} x {}, {backend}, {:.2} s)",
        prepared.output.display(),
        cam.width,
        cam.height,
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The analysis parameters of `args`, checked.
fn shape_params(args: &ShapeArgs) -> Result<drape::shape::ShapeParams> {
    if !(args.step.is_finite() && args.step > 0.0 && args.step <= 64.0) {
        return Err(Error::Usage(format!("--step {}: must be in (0, 64] texels", args.step)));
    }
    if !(args.flat_epsilon.is_finite() && args.flat_epsilon >= 0.0) {
        return Err(Error::Usage(format!(
            "--flat-epsilon {}: must be >= 0",
            args.flat_epsilon
        )));
    }
    if args.max_side < 8 || args.max_side > 16384 {
        return Err(Error::Usage(format!(
            "--max-side {}: must be in 8..=16384",
            args.max_side
        )));
    }
    Ok(args.params())
}

/// `drape shape`: S and C of the final shading normals, written as PNG and EXR.
fn cmd_shape(args: ShapeCmdArgs) -> Result<()> {
    let started = Instant::now();
    let params = shape_params(&args.shape)?;
    let scene = load_scene(&args.surface)?;
    let prepared = prepare_verbose(&scene, &args.surface.overrides(), args.surface.verbose)?;
    let t_prep = started.elapsed();
    let t = Instant::now();
    let pb = spinner("shape analysis");
    let maps = drape::shape::analyse_surface(&prepared.surface, &prepared.stack, &params, args.shape.max_side);
    pb.finish_and_clear();
    let t_analyse = t.elapsed();
    let t = Instant::now();
    let written = drape::shape::write_outputs(&maps, &args.output, args.shape.c_range)?;
    let t_write = t.elapsed();
    let on: Vec<f32> = maps
        .shape_index
        .iter()
        .zip(&maps.curvedness)
        .filter(|(_, c)| !c.is_nan())
        .map(|(s, _)| *s)
        .collect();
    let n = on.len().max(1) as f64;
    let pct = |f: &dyn Fn(f32) -> bool| 100.0 * on.iter().filter(|s| !s.is_nan() && f(**s)).count() as f64 / n;
    let method = match params.estimator {
        drape::shape::Estimator::Walking => {
            format!("walking, {} directions, {:?} walk", params.directions, params.walk)
        }
        drape::shape::Estimator::ShapeOperator => "shape operator".to_string(),
    };
    println!(
        "shape: {} x {} texels ({method}, step {} texel), {} layers",
        maps.width,
        maps.height,
        params.step,
        prepared.stack.layers().len()
    );
    println!(
        "  convex (S > 0.5) {:.1} %, saddle-like (|S| <= 0.5) {:.1} %, concave (S < -0.5) {:.1} %, flat {:.1} %",
        pct(&|s| s > 0.5),
        pct(&|s| s.abs() <= 0.5),
        pct(&|s| s < -0.5),
        100.0 * on.iter().filter(|s| s.is_nan()).count() as f64 / n
    );
    println!(
        "  curvedness mapped black..white over {:.3}..{:.3}",
        written.c_range.0, written.c_range.1
    );
    if args.timings {
        eprintln!("time prepare: {:8.3} s", t_prep.as_secs_f64());
        eprintln!("time analyse: {:8.3} s", t_analyse.as_secs_f64());
        eprintln!("time   write: {:8.3} s", t_write.as_secs_f64());
    }
    for f in &written.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `drape export gltf`: the bumped surface as glTF 2.0.
fn cmd_export_gltf(args: GltfArgs) -> Result<()> {
    let started = Instant::now();
    let scene = load_scene(&args.surface)?;
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from(format!("out/{}.glb", scene.name)));
    drape::export::gltf::is_binary(&out)?;
    if args.max_vertices < 4 {
        return Err(Error::Usage("--max-vertices must be at least 4".into()));
    }
    let prepared = prepare_verbose(&scene, &args.surface.overrides(), args.surface.verbose)?;
    let t_prep = started.elapsed();
    let opts = drape::export::gltf::GltfOptions {
        max_vertices: args.max_vertices,
        max_texture_side: args.max_texture_side as usize,
    };
    let t = Instant::now();
    let pb = spinner("baking the normal map");
    let content = drape::export::gltf::content(&prepared, &opts);
    pb.finish_and_clear();
    let t_bake = t.elapsed();
    let t = Instant::now();
    let report = drape::export::gltf::write(&prepared, &scene, &content, &out)?;
    let t_write = t.elapsed();
    if args.timings {
        eprintln!("time prepare: {:8.3} s", t_prep.as_secs_f64());
        eprintln!("time   bake: {:8.3} s", t_bake.as_secs_f64());
        eprintln!("time  write: {:8.3} s", t_write.as_secs_f64());
    }
    println!(
        "exported {} vertices, {} triangles{}, normal map {} x {}, {:.1} MB in {:.2} s",
        report.vertices,
        report.triangles,
        if report.stride > 1 {
            format!(" (DEM decimated to every {} cells)", report.stride)
        } else {
            String::new()
        },
        report.texture.0,
        report.texture.1,
        report.bytes as f64 / 1e6,
        started.elapsed().as_secs_f64()
    );
    for f in &report.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// Prepares the scene behind a spinner; with `verbose`, prints what was built.
fn prepare_verbose(
    scene: &LoadedScene,
    ov: &drape::pipeline::Overrides,
    verbose: bool,
) -> Result<drape::pipeline::Prepared> {
    let pb = spinner("preparing surface and layers");
    let prepared = drape::pipeline::prepare(scene, ov);
    pb.finish_and_clear();
    let prepared = prepared?;
    if verbose {
        for n in &prepared.notes {
            eprintln!("{n}");
        }
    }
    Ok(prepared)
}

/// Writes `image` as linear EXR to `dir/name` and reports it.
fn write_reference(image: &drape::cpu::Image, aov: drape::cpu::Aov, dir: &std::path::Path, name: &str) -> Result<()> {
    let path = dir.join(name);
    drape::output::write_image(image, aov, &path)?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Renders `p` as radiance and as normals on the CPU (and returns the radiance time).
fn render_both_aovs(p: &mut drape::pipeline::Prepared, dir: &std::path::Path, stem: &str) -> Result<f64> {
    use drape::cpu::Aov;
    p.options.aov = Aov::Shading;
    let t = Instant::now();
    let img = p.render_cpu(None);
    let secs = t.elapsed().as_secs_f64();
    write_reference(&img, Aov::Shading, dir, &format!("{stem}_radiance.exr"))?;
    p.options.aov = Aov::Normal;
    write_reference(&p.render_cpu(None), Aov::Normal, dir, &format!("{stem}_normal.exr"))?;
    p.options.aov = Aov::Shading;
    Ok(secs)
}

/// `drape export mitsuba`: a Mitsuba 3 scene directory, and drape's references.
fn cmd_export_mitsuba(args: MitsubaArgs) -> Result<()> {
    use drape::cpu::Aov;
    let started = Instant::now();
    let scene = load_scene(&args.surface)?;
    let dir = args
        .output
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from(format!("out/{}_mitsuba", scene.name)));
    if args.max_vertices < 4 || args.spp == 0 {
        return Err(Error::Usage(
            "--max-vertices must be at least 4 and --spp at least 1".into(),
        ));
    }
    // The scene the map is baked from: on a mesh with Mitsuba's frames (so drape's
    // `--tangent-frames mitsuba` and Mitsuba agree); on a DEM with its analytic frames, which
    // are the exact limit of Mitsuba's dp/du frames on the full-resolution terrain.
    let user = drape::pipeline::Overrides {
        size: args.size,
        ..args.surface.overrides()
    };
    let mesh_frames_defaulted = drape::pipeline::drapes_a_mesh(&scene, &user)? && user.frames.is_none();
    let bake_ov = drape::pipeline::Overrides {
        frames: if mesh_frames_defaulted {
            Some(drape::tangent::FrameMethod::Mitsuba)
        } else {
            user.frames
        },
        ..user.clone()
    };
    let mut prepared = prepare_verbose(&scene, &bake_ov, args.surface.verbose)?;
    let opts = drape::export::mitsuba::MitsubaOptions {
        max_vertices: args.max_vertices,
        max_texture_side: args.max_texture_side as usize,
        spp: args.spp,
        oversample: args.oversample as usize,
    };
    let pb = spinner("baking the normal map against Mitsuba's frames");
    let content = drape::export::mitsuba::content(&prepared, &opts);
    pb.finish_and_clear();
    let files = drape::export::mitsuba::write(&prepared, &scene, &content, &dir, &opts)?;
    for f in &files {
        println!("wrote {}", f.display());
    }
    println!(
        "exported {} vertices, {} triangles, normal map {} x {} for a {} x {} view in {:.2} s",
        content.mesh.mesh.positions.len(),
        content.mesh.mesh.triangles.len(),
        content.normal_map.width,
        content.normal_map.height,
        prepared.camera.width,
        prepared.camera.height,
        started.elapsed().as_secs_f64()
    );
    if !args.reference {
        return Ok(());
    }
    let refdir = dir.join("drape");
    // 1. exactly what was exported (baked map, Mitsuba's frames on the PLY's mesh)
    let mut exported = drape::export::mitsuba::reference(&prepared, &content);
    render_both_aovs(&mut exported, &refdir, "baked_cpu")?;
    write_reference(
        &drape::export::mitsuba::pixel_masks(&exported),
        Aov::Normal,
        &refdir,
        "masks.exr",
    )?;
    let cpu: Vec<f64> = (0..3)
        .map(|_| {
            let t = Instant::now();
            exported.render_cpu(None);
            t.elapsed().as_secs_f64()
        })
        .collect();
    let mut timing = format!("drape cpu {:.4} s (median of 3)", median(cpu));
    match GpuContext::new() {
        Ok(ctx) => {
            for aov in [Aov::Shading, Aov::Normal] {
                let opts = drape::cpu::RenderOptions {
                    aov,
                    ..exported.options
                };
                let img = drape::gpu::render(
                    &ctx,
                    &exported.surface,
                    &exported.stack,
                    &exported.shading,
                    &exported.camera,
                    opts,
                )
                .map_err(|e| Error::msg(format!("GPU reference render: {e}")))?;
                let name = if aov == Aov::Shading {
                    "baked_gpu_radiance.exr"
                } else {
                    "baked_gpu_normal.exr"
                };
                write_reference(&img, aov, &refdir, name)?;
            }
            let mut gs = drape::gpu::GpuScene::new(&ctx, &exported.surface, &exported.stack, &exported.shading)?;
            let frames: Vec<f64> = drape::gpu::time_frames(&ctx, &mut gs, &exported.shading, &exported.camera, 6)
                .iter()
                .skip(1)
                .map(|d| d.as_secs_f64())
                .collect();
            timing += &format!(
                ", drape gpu {:.4} s per frame (median of 5; {})",
                median(frames),
                ctx.describe()
            );
        }
        Err(why) => println!("no GPU reference ({why})"),
    }
    // 2. drape's own per-sample composition of the scene the map was baked from
    render_both_aovs(&mut prepared, &refdir, "per_sample")?;
    // 3. drape's default frames on a mesh (MikkTSpace), for comparison with Mitsuba's
    if mesh_frames_defaulted {
        let mut default = drape::pipeline::prepare(&scene, &user)?;
        render_both_aovs(&mut default, &refdir, "default_frames")?;
    }
    println!("reference timing: {timing}");
    Ok(())
}
