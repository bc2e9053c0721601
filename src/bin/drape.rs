//! The `drape` command: parses the command line, calls the library, prints.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use drape::cli::{
    BenchArgs, Cli, Command, ExportCommand, GltfArgs, MitsubaArgs, RenderArgs, ShapeCmdArgs, TilesArgs, ViewArgs,
};
use drape::error::EXIT_INTERNAL;
use drape::pipeline::{build, Prepared};
use drape::settings::{Flags, Purpose, Settings};
use drape::shape::OverlayKind;
use drape::{Error, Result};

fn main() -> ExitCode {
    let cli = Cli::parse(); // bad usage: clap prints it and exits 2
    let runtime_dir = quiet_runtime_dir();
    let cleanup = runtime_dir.clone();
    // interrupted (Ctrl-C, SIGTERM): remove the outputs not yet finished, exit 130
    let _ = ctrlc::set_handler(move || {
        drape::output::remove_pending();
        if let Some(d) = &cleanup {
            let _ = std::fs::remove_dir_all(d);
        }
        eprintln!("interrupted: nothing was left half-written");
        std::process::exit(130);
    });
    let outcome = std::panic::catch_unwind(|| run(cli));
    if let Some(d) = &runtime_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
        Err(_) => {
            eprintln!("error: internal error (a bug in drape; please report it with the input that caused it)");
            ExitCode::from(EXIT_INTERNAL)
        }
    }
}

/// Gives the process a private `XDG_RUNTIME_DIR` where the session has none (a
/// container, a batch job, `su`): Mesa's EGL and winit print "XDG_RUNTIME_DIR is invalid
/// or not set" on every GPU probe otherwise (issue 31, item 4). Called before any thread
/// starts; returns the folder made, which `main` removes at exit.
fn quiet_runtime_dir() -> Option<std::path::PathBuf> {
    let usable = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| std::path::Path::new(&d).is_dir());
    if usable {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("drape-runtime-{}", std::process::id()));
    #[cfg(unix)]
    let made = {
        use std::os::unix::fs::DirBuilderExt as _;
        std::fs::DirBuilder::new().mode(0o700).create(&dir).is_ok()
    };
    #[cfg(not(unix))]
    let made = std::fs::create_dir(&dir).is_ok();
    if !made {
        return None;
    }
    std::env::set_var("XDG_RUNTIME_DIR", &dir);
    Some(dir)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(args) => cmd_render(args),
        Command::Bench(args) => cmd_bench(args),
        Command::Shape(args) => cmd_shape(args),
        Command::Export(ExportCommand::Gltf(args)) => cmd_export_gltf(args),
        Command::Export(ExportCommand::Mitsuba(args)) => cmd_export_mitsuba(args),
        Command::View(args) => cmd_view(args),
        Command::Tiles(args) => cmd_tiles(args),
    }
}

fn cmd_tiles(args: TilesArgs) -> Result<()> {
    use drape::tiles::TileSet;
    let started = Instant::now();
    let settings = args.surface.settings(&args.flags())?;
    let set = with_spinner("fixing the scene for every tile", || {
        TileSet::open(&settings, &args.options())
    })?;
    for w in &set.warnings {
        eprintln!("warning: {w}");
    }
    if args.surface.verbose {
        for n in &set.notes {
            eprintln!("{n}");
        }
        for z in set.zooms.0..=set.zooms.1 {
            let r = set.range(z);
            eprintln!(
                "zoom {z}: {} tiles (x {}..{}, y {}..{}), DEM level {}, {}",
                r.count(),
                r.x0,
                r.x1,
                r.y0,
                r.y1,
                set.level_for_zoom(z),
                set.zoom_plan(z).describe(&set.layer_names())
            );
        }
    }
    let dir = &args.output;
    let created = !dir.exists();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // one run per folder (a second is refused before it touches anything)
    let lock = drape::tiles::lock::FolderLock::take(dir)?;
    let result = write_tiles(&set, &args, started);
    drop(lock);
    if result.is_err() && created {
        // a folder this run made holds nothing a user had: a failed run leaves none
        let _ = std::fs::remove_dir_all(dir);
    }
    result
}

/// The tiles of `set` into `args.output` (which exists), then the page and its
/// metadata, written only once every tile is: a failed run leaves no page.
fn write_tiles(set: &drape::tiles::TileSet, args: &TilesArgs, started: Instant) -> Result<()> {
    use drape::tiles::TileOutcome;
    use rayon::prelude::*;
    let dir = &args.output;
    let tiles = set.tiles();
    let scheme = match set.scheme {
        drape::tiles::Scheme::Mercator => "Web Mercator",
        drape::tiles::Scheme::Grid { .. } => "DEM-grid",
    };
    eprintln!(
        "{} {scheme} tiles of {} px, zooms {}..{}, into {}",
        tiles.len(),
        set.tile_size,
        set.zooms.0,
        set.zooms.1,
        dir.display()
    );
    let pb = ProgressBar::new(tiles.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} tiles, {per_sec}, {eta} left").expect("valid template"),
    );
    let counts = std::sync::Mutex::new([0u64; 3]);
    let result = tiles.par_iter().try_for_each(|id| {
        let outcome = set.write_tile(dir, *id, !args.overwrite)?;
        let k = match outcome {
            TileOutcome::Written => 0,
            TileOutcome::Kept => 1,
            TileOutcome::Empty => 2,
        };
        counts.lock().unwrap_or_else(|e| e.into_inner())[k] += 1;
        pb.inc(1);
        Ok::<(), Error>(())
    });
    pb.finish_and_clear();
    result?;
    set.write_metadata(dir)?;
    // a run killed earlier may have left a temporary file of a tile it was writing
    set.remove_temporaries(dir)?;
    let [written, kept, empty] = *counts.lock().unwrap_or_else(|e| e.into_inner());
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "wrote {written} tiles, kept {kept} already there, {empty} with no terrain not written; {secs:.2} s ({:.1} tiles/s); open {}",
        (written + empty) as f64 / secs.max(1e-9),
        dir.join("index.html").display()
    );
    if args.timings {
        let stages = set.times.seconds();
        let total: f64 = stages.iter().map(|s| s.1).sum();
        // the stages' shares of the process's CPU time (getrusage), which also holds
        // what no stage times (start-up, the metadata, waits)
        let cpu = drape::budget::process_cpu_seconds().unwrap_or(total);
        for (stage, t) in &stages {
            eprintln!(
                "time {stage:>7}: {t:8.3} CPU s ({:4.1}% of the process's)",
                100.0 * t / cpu.max(1e-12)
            );
        }
        eprintln!(
            "time    wall: {secs:8.3} s (CPU/wall {:.2}; the stages {:.2})",
            cpu / secs.max(1e-9),
            total / secs.max(1e-9)
        );
        print_timings(&[], None);
    }
    Ok(())
}

fn spinner(msg: &'static str) -> ProgressBar {
    let pb = ProgressBar::new_spinner();
    pb.set_style(ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"));
    pb.set_message(msg);
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

/// Runs `f` behind a spinner saying `msg`.
fn with_spinner<T>(msg: &'static str, f: impl FnOnce() -> T) -> T {
    let pb = spinner(msg);
    let out = f();
    pb.finish_and_clear();
    out
}

/// Builds the settings behind a spinner; with `verbose`, prints what was built.
fn prepare_verbose(settings: Settings, verbose: bool) -> Result<Prepared> {
    let prepared = with_spinner("preparing surface and layers", || build(settings))?;
    for w in &prepared.warnings {
        eprintln!("warning: {w}");
    }
    if verbose {
        for n in &prepared.notes {
            eprintln!("{n}");
        }
    }
    Ok(prepared)
}

fn print_timings(timings: &[(&str, Duration)], total: Option<Duration>) {
    for (stage, d) in timings {
        eprintln!("time {stage:>7}: {:8.3} s", d.as_secs_f64());
    }
    if let Some(t) = total {
        eprintln!("time   total: {:8.3} s", t.as_secs_f64());
    }
    if let Some(cpu) = drape::budget::process_cpu_seconds() {
        eprintln!("time     cpu: {cpu:8.3} CPU s (user + system, every thread: getrusage)");
    }
    if let Some(b) = drape::budget::peak_resident() {
        eprintln!("peak  memory: {:8.1} MB", b as f64 / 1e6);
    }
}

fn cmd_render(args: RenderArgs) -> Result<()> {
    let started = Instant::now();
    let settings = args.surface.settings(&args.flags())?;
    let params = match args.overlay {
        Some(_) => Some(args.shape.checked_params(settings.quality)?),
        None => None,
    };
    // an explicit backend is checked before the work; `auto` once the view is known
    let asked = match args.backend {
        drape::render::Backend::Auto => None,
        b => Some(drape::render::select(b)?),
    };
    let mut prepared = prepare_verbose(settings, args.surface.verbose)?;
    let selection = match asked {
        Some(s) => s,
        None => drape::render::select_for(drape::render::Backend::Auto, &prepared)?,
    };
    eprintln!("{}", selection.reason);
    if let (Some(kind), Some(params)) = (args.overlay, params) {
        let t = Instant::now();
        let maps = with_spinner("shape analysis", || {
            drape::shape::analyse_surface(&prepared.surface, &prepared.stack, &params, args.shape.max_side())
        });
        let c_range = args
            .shape
            .c_range
            .or_else(|| drape::shape::curvedness_range(&maps))
            .unwrap_or((-1.0, 1.0));
        if kind == OverlayKind::Curvedness {
            eprintln!(
                "overlay: curvedness mapped black..white over {:.3}..{:.3}",
                c_range.0, c_range.1
            );
        }
        prepared.shading = drape::shape::overlay_shading(&maps, kind, c_range, &prepared.shading);
        prepared.timings.push(("shape", t.elapsed()));
    }
    let rows = ProgressBar::new(prepared.camera.height as u64);
    rows.set_style(
        ProgressStyle::with_template("rendering {bar:40} {pos}/{len} rows {elapsed} (eta {eta})")
            .expect("valid template"),
    );
    let output = prepared.settings.output.path.clone();
    let aov = prepared.settings.output.aov;
    let kind = drape::output::kind_for(&output)?;
    let geo = match kind {
        drape::output::ImageKind::GeoTiff => Some(drape::plan_geotiff::geotags(&prepared, &output)?),
        _ => None,
    };
    let eight_bit = kind == drape::output::ImageKind::Png || (geo.is_some() && aov == drape::image::Aov::Shading);
    // PNG (or RGBA GeoTIFF) of a DEM on the CPU: shaded band by band straight to 8 bits
    // and written as each band is done
    // the legend goes into PNGs of shading (a GeoTIFF's pixels are the map, an EXR's data)
    let (w, h) = (prepared.camera.width, prepared.camera.height);
    // the spot list is written with the image, or neither is
    let spots = match &prepared.settings.output.spots {
        Some(path) => Some((
            path.clone(),
            drape::spot_list::spots_on(&prepared.keys, &prepared.surface),
            drape::spot_list::MapPlace::of(&prepared.settings, &prepared.surface)?,
        )),
        None => None,
    };
    let staged = spots.as_ref().map(|_| drape::output::stage_outputs());
    let t = Instant::now();
    let panel = match drape::legend::legend(&prepared) {
        Some(l) if kind == drape::output::ImageKind::Png && aov == drape::image::Aov::Shading => {
            Some((drape::legend::draw(&l, (w, h))?, l.place))
        }
        _ => None,
    };
    if panel.is_some() {
        prepared.timings.push(("legend", t.elapsed()));
    }
    // a GeoTIFF on the DEM's grid: pixels over nodata cells stay nodata
    let holes = match (&geo, &prepared.dem_grid, &prepared.surface.source) {
        (Some(_), Some(grid), drape::surface::Source::HeightField(hf)) if hf.valid_cells() < hf.elevation.len() => {
            Some((grid, hf))
        }
        _ => None,
    };
    let direct = if eight_bit && drape::render::renders_rgba8_bands(&prepared, &selection) {
        let made = match &panel {
            None => drape::output::write_rgba8_bands(&output, w, h, geo.as_ref(), |band, sink| {
                let mut first = 0u32;
                let mut masked = |rows: &[u8]| -> drape::error::Result<()> {
                    let Some((grid, hf)) = holes else {
                        return sink(rows);
                    };
                    let mut rows = rows.to_vec();
                    grid.clear_holes_rgba8(hf, first, &mut rows);
                    first += (rows.len() / (w as usize * 4).max(1)) as u32;
                    sink(&rows)
                };
                drape::render::render_rgba8_bands(&prepared, &selection, Some(&rows), band, &mut masked)
                    .expect("renders_rgba8_bands said it applies")
            }),
            Some((panel, place)) => {
                drape::legend::write_png_with_panel(&output, (w, h), panel, *place, |band, sink| {
                    drape::render::render_rgba8_bands(&prepared, &selection, Some(&rows), band, sink)
                        .expect("renders_rgba8_bands said it applies")
                })
            }
        };
        rows.finish_and_clear();
        Some(made?)
    } else {
        None
    };
    let used = match direct {
        Some(r) => {
            prepared.timings.extend(r.timings.iter().copied());
            if let (true, Some(line)) = (args.surface.verbose, &r.refinement) {
                eprintln!("{line}");
            }
            r.used
        }
        None => {
            let rendered = drape::render::render_with(&prepared, &selection, Some(&rows));
            rows.finish_and_clear();
            let mut rendered = rendered?;
            if let (true, drape::image::Aov::Shading, Some(tone)) = (eight_bit, aov, &prepared.tone) {
                tone.apply_pixels(&mut rendered.image.pixels);
            }
            if let Some((grid, hf)) = holes {
                grid.clear_holes(hf, &mut rendered.image);
            }
            for note in &rendered.notes {
                eprintln!("{note}");
            }
            if let (true, Some(line)) = (args.surface.verbose, &rendered.refinement) {
                eprintln!("{line}");
            }
            prepared.timings.extend(rendered.timings.iter().copied());
            let t = Instant::now();
            match (&geo, &panel) {
                (Some(tags), _) => drape::plan_geotiff::write_image(&rendered.image, aov, tags, &output)?,
                (None, Some((panel, place))) => {
                    drape::legend::write_png_with_panel(&output, (w, h), panel, *place, |band, sink| {
                        let mut bytes = Vec::new();
                        for rows in rendered.image.pixels.chunks((band.max(1) * w) as usize) {
                            bytes.resize(rows.len() * 4, 0);
                            drape::output::rgba8_into(rows, aov, &mut bytes);
                            sink(&bytes)?;
                        }
                        Ok(())
                    })?
                }
                (None, None) => drape::output::write_image(&rendered.image, aov, &output)?,
            }
            prepared.timings.push(("write", t.elapsed()));
            rendered.used
        }
    };
    if let Some((path, listed, place)) = &spots {
        drape::spot_list::write_geojson(path, listed, &prepared.keys, place)?;
        eprintln!("spots: {} listed in {}", listed.len(), path.display());
    }
    if let Some(s) = staged {
        s.commit()?;
    }
    if args.timings {
        print_timings(&prepared.timings, Some(started.elapsed()));
    }
    // the file's own size: the image with its legend panel
    let (fw, fh) = match &panel {
        Some((panel, place)) => drape::legend::canvas((w, h), panel, *place).0,
        None => (w, h),
    };
    let what = match (&panel, &prepared.dem_grid, &geo) {
        (Some(_), _, _) => format!(": an image of {w} x {h} and its legend"),
        (None, Some(grid), Some(_)) => format!(": {}", grid.describe()),
        _ => String::new(),
    };
    println!(
        "wrote {} ({fw} x {fh}{what}, {}, {:.2} s)",
        output.display(),
        used.name(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `drape bench`: frame times of the GPU and CPU renderers on one scene, same run.
fn cmd_bench(args: BenchArgs) -> Result<()> {
    if args.suite {
        let opts = drape::suite::SuiteOptions {
            quick: args.quick,
            out: args.suite_dir.clone(),
            only: args.family.clone(),
        };
        let t = Instant::now();
        let families = drape::suite::run(&opts)?;
        for line in drape::suite::table(&families) {
            println!("{line}");
        }
        println!(
            "wrote {}/results.csv{} in {:.0} s",
            opts.out.display(),
            if cfg!(feature = "charts") {
                " and a chart per family (.png, .svg)"
            } else {
                " (no charts: built without the charts feature)"
            },
            t.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    let settings = args.surface.settings(&Flags {
        size: Some(args.size),
        ..args.surface.flags()
    })?;
    let t = Instant::now();
    let p = build(settings)?;
    println!(
        "scene: {} x {} px, {} triangles, {} layers (prepared in {:.2} s)",
        p.camera.width,
        p.camera.height,
        p.surface.mesh().triangles.len(),
        p.stack.layers().len(),
        t.elapsed().as_secs_f64()
    );
    for line in drape::bench::run(&p, args.frames, args.cpu_frames)?.lines() {
        println!("{line}");
    }
    Ok(())
}

#[cfg(not(feature = "viewer"))]
fn cmd_view(_args: ViewArgs) -> Result<()> {
    Err(Error::Usage(
        "drape view: this drape was built without the viewer (the `viewer` feature: winit and egui); build it with `cargo build --release` (the default features) or `cargo build --release --features viewer`".into(),
    ))
}

#[cfg(feature = "viewer")]
fn cmd_view(args: ViewArgs) -> Result<()> {
    let settings = args.surface.settings(&Flags {
        size: args.size.or(Some((960, 0))),
        purpose: Purpose::View,
        ..args.surface.flags()
    })?;
    let prepared = build(settings)?;
    let opts = drape::viewer::ViewOptions {
        frames: args.frames,
        screenshot: args.screenshot,
    };
    drape::viewer::run(prepared, opts)
}

/// `drape shape`: S and C of the final shading normals, written as PNG and EXR.
fn cmd_shape(args: ShapeCmdArgs) -> Result<()> {
    let started = Instant::now();
    // the DEM level the analysis grid needs (at most --max-side cells a side)
    let settings = args.surface.settings(&Flags {
        purpose: Purpose::Analysis {
            side: args.shape.max_side(),
        },
        ..args.surface.flags()
    })?;
    let quality = settings.quality;
    let params = args.shape.checked_params(quality)?;
    if args.surface.verbose && params.estimator == drape::shape::Estimator::Walking {
        eprintln!(
            "shape: quality {quality:?}: {} walking directions ({:?} walk; expected worst |S| error {:.4} on the analytic fields, budget {})",
            params.directions,
            params.walk,
            drape::pipeline::quality::walking_error(params.directions, params.walk),
            drape::pipeline::quality::shape_budget(quality)
        );
    }
    let prepared = prepare_verbose(settings, args.surface.verbose)?;
    let t_prep = started.elapsed();
    let t = Instant::now();
    let maps = with_spinner("shape analysis", || {
        drape::shape::analyse_surface(&prepared.surface, &prepared.stack, &params, args.shape.max_side())
    });
    let t_analyse = t.elapsed();
    let t = Instant::now();
    // the maps appear together or not at all
    let staged = drape::output::stage_outputs();
    let mut written = drape::shape::write_outputs(&maps, &args.output, args.shape.c_range)?;
    // on a georeferenced DEM, S and C as float COGs in its CRS too
    if let drape::surface::Source::HeightField(hf) = &prepared.surface.source {
        if let Some(tags) = drape::plan_geotiff::surface_grid_geotags(hf, (maps.width, maps.height)) {
            written
                .files
                .extend(drape::shape::write_geotiffs(&maps, &tags, &args.output)?);
        }
    }
    staged.commit()?;
    let t_write = t.elapsed();
    let classes = drape::shape::ShapeClasses::of(&maps);
    println!(
        "shape: {} x {} texels ({}, step {} texel), {} layers",
        maps.width,
        maps.height,
        params.describe(),
        params.step,
        prepared.stack.layers().len()
    );
    println!(
        "  convex (S > 0.5) {:.1} %, saddle-like (|S| <= 0.5) {:.1} %, concave (S < -0.5) {:.1} %, flat {:.1} %",
        classes.convex, classes.saddle, classes.concave, classes.flat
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
    // exports read a DEM at full resolution unless --dem-level says otherwise: what they
    // write is the surface, not one view of it
    let settings = args.surface.settings(&Flags {
        purpose: Purpose::Export,
        ..args.surface.flags()
    })?;
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from(format!("out/{}.glb", settings.scene.name)));
    drape::export::gltf::is_binary(&out)?;
    let prepared = prepare_verbose(settings, args.surface.verbose)?;
    let t_prep = started.elapsed();
    let opts = drape::export::gltf::GltfOptions {
        max_vertices: args.max_vertices as usize,
        max_texture_side: args.max_texture_side as usize,
    };
    let t = Instant::now();
    let content = with_spinner("baking the normal map", || {
        drape::export::gltf::content(&prepared, &opts)
    });
    let t_bake = t.elapsed();
    let t = Instant::now();
    // the .gltf, its .bin and its textures appear together or not at all
    let staged = drape::output::stage_outputs();
    let report = drape::export::gltf::write(&prepared, &content, &out)?;
    staged.commit()?;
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

/// `drape export mitsuba`: a Mitsuba 3 scene directory, and drape's references.
fn cmd_export_mitsuba(args: MitsubaArgs) -> Result<()> {
    let started = Instant::now();
    let user = args.surface.settings(&Flags {
        size: args.size,
        purpose: Purpose::Export,
        ..args.surface.flags()
    })?;
    let dir = args
        .output
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from(format!("out/{}_mitsuba", user.scene.name)));
    let bake = drape::export::mitsuba::bake_settings(&user);
    let frames_differ = bake.surface.frames != user.surface.frames;
    let mut prepared = prepare_verbose(bake, args.surface.verbose)?;
    let ss = prepared.settings.output.supersample.value;
    let opts = drape::export::mitsuba::MitsubaOptions {
        max_vertices: args.max_vertices as usize,
        max_texture_side: args.max_texture_side as usize,
        spp: args.spp.unwrap_or(ss * ss),
        oversample: args.oversample as usize,
    };
    let content = with_spinner("baking the normal map against Mitsuba's frames", || {
        drape::export::mitsuba::content(&prepared, &opts)
    });
    // the scene folder's files (and drape's references) appear together or not at all
    let staged = drape::output::stage_outputs();
    let written = drape::export::mitsuba::write(&prepared, &content, &dir, &opts)?;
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
        staged.commit()?;
        for f in written {
            println!("wrote {}", f.display());
        }
        return Ok(());
    }
    // drape's default frames on a mesh (MikkTSpace), for comparison with Mitsuba's
    let default_frames = frames_differ.then_some(&user);
    let report = drape::export::mitsuba_reference::write_references(
        &mut prepared,
        &content,
        default_frames,
        &dir.join("drape"),
    )?;
    staged.commit()?;
    for f in written {
        println!("wrote {}", f.display());
    }
    for note in &report.notes {
        println!("{note}");
    }
    for f in &report.files {
        println!("wrote {}", f.display());
    }
    println!("reference timing: {}", report.timing);
    Ok(())
}
