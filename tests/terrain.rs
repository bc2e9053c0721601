//! The heightfield renderers against the triangle path: the plan-view kernel and the
//! heightfield tracer must give the ray caster's image (within 1/255 per sRGB channel,
//! normals within 0.05 degrees, the same coverage but for edge-on samples) on every DEM
//! scene and on the DEMs in tests/data, in plan, oblique and perspective views, and must
//! step aside where they do not apply (Mitsuba frames, `--dem-renderer triangles`).

use drape::image::{Aov, Image};
use drape::pipeline::{prepare, Prepared};
use drape::render::{render, Backend, DemRenderer, Used};
use drape::scene::LoadedScene;
use drape::settings::Flags;
use glam::Vec3;

use crate::util::{angle_deg, repo, repo_file};

fn srgb8(v: f32) -> i32 {
    (drape::colormap::linear_to_srgb(v.clamp(0.0, 1.0)) * 255.0).round() as i32
}

/// (max channel difference /255 over pixels covered in both, max normal angle in
/// degrees, pixels whose coverage differs).
fn compare(a: &Image, b: &Image, aov: Aov) -> (i32, f64, usize) {
    let (mut worst, mut worst_deg, mut coverage) = (0, 0.0f64, 0);
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        if (p.w > 0.0) != (q.w > 0.0) || (p.w - q.w).abs() > 1e-6 {
            coverage += 1;
            continue;
        }
        if p.w == 0.0 {
            continue;
        }
        match aov {
            Aov::Shading => {
                let (p, q) = (p.truncate() / p.w, q.truncate() / q.w);
                worst = worst.max((0..3).map(|k| (srgb8(p[k]) - srgb8(q[k])).abs()).max().unwrap());
            }
            Aov::Normal => worst_deg = worst_deg.max(angle_deg(p.truncate(), q.truncate())),
        }
    }
    (worst, worst_deg, coverage)
}

fn both(p: &mut Prepared) -> ((Image, Used), (Image, Used)) {
    with(p, DemRenderer::Auto, DemRenderer::Triangles)
}

fn with(p: &mut Prepared, a: DemRenderer, b: DemRenderer) -> ((Image, Used), (Image, Used)) {
    p.settings.dem_renderer = a;
    let a = render(p, Backend::Cpu).unwrap();
    p.settings.dem_renderer = b;
    let b = render(p, Backend::Cpu).unwrap();
    ((a.image, a.used), (b.image, b.used))
}

/// Every DEM scene and test DEM, seen in plan view (full-resolution mesh, so the
/// triangle path's coverage is the terrain's own).
fn plan_views() -> Vec<(String, LoadedScene, Flags)> {
    let mut out = Vec::new();
    for name in [
        "default",
        "jacksboro_two_layers",
        "lighting_parameters",
        "bathymetry",
        "fig2_22_two_layers",
        "fig2_23_gradient",
        "volcano",
    ] {
        let scene = LoadedScene::load(&repo().join(format!("scenes/{name}.toml"))).unwrap();
        out.push((name.to_string(), scene, Flags::default()));
    }
    for e in std::fs::read_dir(repo_file("tests/data")).unwrap().flatten() {
        let p = e.path();
        if p.extension().is_some_and(|x| x == "tif") {
            let ov = Flags {
                dem: Some(p.clone()),
                ..Flags::default()
            };
            out.push((
                p.file_name().unwrap().to_string_lossy().into(),
                LoadedScene::empty("dem"),
                ov,
            ));
        }
    }
    out
}

#[test]
fn the_plan_kernel_matches_the_triangle_path_on_every_dem() {
    let mut n = 0;
    for (name, scene, ov) in plan_views() {
        for (aov, ss) in [(Aov::Shading, 1), (Aov::Normal, 1), (Aov::Shading, 2)] {
            let mut ov = ov.clone();
            ov.size = Some((240, 0));
            ov.aov = Some(aov);
            ov.supersample = Some(ss);
            let mut p = prepare(&scene, &ov).unwrap();
            // a perspective scene becomes a plan view: orthographic, straight down
            p.camera = plan_camera(&p);
            if p.surface.mesh_stride != 1 {
                continue;
            }
            let ((plan, used_plan), (tri, used_tri)) = both(&mut p);
            assert_eq!(used_plan, Used::CpuPlan, "{name}: the kernel applies to a plan view");
            assert_eq!(used_tri, Used::Cpu);
            let (worst, deg, coverage) = compare(&plan, &tri, aov);
            let covered = plan.pixels.iter().filter(|p| p.w > 0.0).count();
            eprintln!(
                "{name:<36} {aov:?} ss {ss}: {covered} px, max {worst}/255, normals {deg:.5} deg, coverage differs on {coverage} px (steepest {:.2} deg)",
                max_slope_deg(&p)
            );
            assert!(covered > 1000, "{name}: the terrain fills the view");
            assert!(worst <= 1, "{name} {aov:?} ss {ss}: {worst}/255");
            // On terrain steeper than 89 degrees (a test fixture with elevations in
            // millimetres) the triangle path's f32 barycentrics are off by ~1e-4 cells,
            // which turns its normals by up to a degree; the kernel's UV is exact there.
            if max_slope_deg(&p) < 89.0 {
                assert!(deg <= 0.05, "{name}: normals differ by {deg} degrees");
            }
            // edge-on samples may fall either way: at most one pixel in a thousand
            assert!(
                coverage * 1000 <= covered,
                "{name}: coverage differs on {coverage} pixels"
            );
            n += 1;
        }
    }
    assert!(n >= 30, "only {n} comparisons");
}

#[test]
fn the_heightfield_tracer_matches_the_triangle_path_in_every_view() {
    let mut n = 0;
    for (name, scene, ov) in plan_views() {
        for (view, azimuth, elevation) in [
            ("plan", 180.0, 90.0),
            ("oblique", 210.0, 40.0),
            ("perspective", 160.0, 25.0),
        ] {
            let mut ov = ov.clone();
            ov.size = Some((200, 150));
            ov.aov = Some(if view == "oblique" { Aov::Normal } else { Aov::Shading });
            // one ray a pixel: coverage is compared ray by ray
            ov.supersample = Some(1);
            let mut p = prepare(&scene, &ov).unwrap();
            if p.surface.mesh_stride != 1 {
                continue;
            }
            let (lo, hi) = p.surface.mesh().bounds();
            let framing = drape::camera::Framing {
                azimuth,
                elevation,
                perspective: (view == "perspective").then_some(35.0),
                margin: 0.02,
            };
            p.camera = drape::camera::auto_frame((lo, hi), &framing, 200, 150);
            let ((traced, used), (tri, _)) = with(&mut p, DemRenderer::Tracer, DemRenderer::Triangles);
            assert_eq!(used, Used::CpuTracer, "{name}: the tracer applies");
            let aov = p.options().aov;
            let (worst, deg, coverage) = compare(&traced, &tri, aov);
            let covered = tri.pixels.iter().filter(|p| p.w > 0.0).count();
            eprintln!("{name:<36} {view:<11} {aov:?}: {covered} px, max {worst}/255, normals {deg:.5} deg, coverage differs on {coverage} px");
            assert!(covered > 100, "{name} {view}: the terrain is in view");
            assert!(worst <= 1, "{name} {view}: {worst}/255");
            if max_slope_deg(&p) < 89.0 {
                // the two paths' hit points agree within a fixed fraction of a cell; the
                // normal difference that follows grows with the spots' curvature, which
                // is proportional to their relief (2 sigmas by default)
                let relief = p
                    .settings
                    .layer_list()
                    .iter()
                    .map(|l| l.spots.relief)
                    .fold(2.0, f64::max);
                let tolerance = 0.05 * relief / 2.0;
                assert!(
                    deg <= tolerance,
                    "{name} {view}: normals differ by {deg} degrees (tolerance {tolerance})"
                );
            }
            // rays through a shared edge or a silhouette may fall either way
            assert!(
                coverage * 200 <= covered.max(200),
                "{name} {view}: coverage differs on {coverage} pixels"
            );
            n += 1;
        }
    }
    assert!(n >= 30, "only {n} comparisons");
}

/// The steepest cell slope of a prepared DEM, degrees (exaggeration applied).
fn max_slope_deg(p: &Prepared) -> f64 {
    let drape::surface::Source::HeightField(hf) = &p.surface.source else {
        return 0.0;
    };
    let g = hf
        .gradients()
        .iter()
        .filter(|g| !g[0].is_nan())
        .map(|g| (g[0].hypot(g[1]) * hf.exaggeration) as f64)
        .fold(0.0, f64::max);
    g.atan().to_degrees()
}

/// The prepared camera turned into a plan view of the same terrain: orthographic, looking
/// straight down, north up, framing the whole DEM.
fn plan_camera(p: &Prepared) -> drape::camera::Camera {
    let (lo, hi) = p.surface.mesh().bounds();
    let framing = drape::camera::Framing {
        azimuth: 180.0,
        elevation: 90.0,
        perspective: None,
        margin: 0.02,
    };
    // the mesh's own aspect and a margin, so that no sample lies on the mesh's edge,
    // where rounding alone decides coverage (the scene's default plan view frames the
    // raster's cell-edge extent, whose outer samples do)
    let aspect = drape::camera::framed_aspect((lo, hi), 180.0, 90.0);
    let h = ((p.camera.width as f32 / aspect).round() as u32).max(1);
    drape::camera::auto_frame((lo, hi), &framing, p.camera.width, h)
}

#[test]
fn the_plan_kernel_steps_aside_where_it_does_not_apply() {
    let volcano = LoadedScene::load(&repo().join("scenes/volcano.toml")).unwrap();
    let small = Flags {
        size: Some((64, 0)),
        ..Flags::default()
    };
    // the volcano scene is a perspective view: the tracer
    let p = prepare(&volcano, &small).unwrap();
    assert_eq!(render(&p, Backend::Cpu).unwrap().used, Used::CpuTracer);
    // Mitsuba's per-triangle frames need triangles
    let default = LoadedScene::embedded_default();
    let mitsuba = Flags {
        frames: Some(drape::surface::tangent::FrameMethod::Mitsuba),
        ..small.clone()
    };
    let p = prepare(&default, &mitsuba).unwrap();
    assert_eq!(render(&p, Backend::Cpu).unwrap().used, Used::Cpu);
    // an oblique orthographic view is not a plan view: the tracer
    let mut p = prepare(&default, &small).unwrap();
    assert_eq!(render(&p, Backend::Cpu).unwrap().used, Used::CpuPlan);
    p.camera = drape::camera::Camera::look_at(
        Vec3::new(0.0, 30_000.0, 10_000.0),
        Vec3::ZERO,
        Vec3::Y,
        p.camera.projection,
        p.camera.width,
        p.camera.height,
    );
    assert_eq!(render(&p, Backend::Cpu).unwrap().used, Used::CpuTracer);
    p.settings.dem_renderer = DemRenderer::Triangles;
    assert_eq!(render(&p, Backend::Cpu).unwrap().used, Used::Cpu);
    // and a plan render builds no terrain mesh
    let p = prepare(&default, &small).unwrap();
    let r = render(&p, Backend::Cpu).unwrap();
    assert_eq!(r.used, Used::CpuPlan);
    assert!(!r.timings.iter().any(|(s, _)| *s == "bvh"), "no BVH for a plan view");
    assert!(!p.surface.has_mesh(), "no terrain mesh for a plan view");
    let p = prepare(&volcano, &small).unwrap();
    let r = render(&p, Backend::Cpu).unwrap();
    assert_eq!(r.used, Used::CpuTracer);
    assert!(!p.surface.has_mesh(), "no terrain mesh for the tracer");
}

#[test]
fn the_plan_kernel_gives_the_same_image_from_its_own_gradient_rows_as_from_the_grid() {
    let mut n = 0;
    for (name, scene, ov) in plan_views() {
        for ss in [1, 3] {
            let ov = Flags {
                no_layers: true,
                size: Some((200, 0)),
                supersample: Some(ss),
                ..ov.clone()
            };
            let mut p = prepare(&scene, &ov).unwrap();
            let drape::surface::Source::HeightField(hf) = &p.surface.source else {
                continue;
            };
            // a plan view framed on the heightfield's bounds (not the mesh's: building the
            // mesh computes the gradient grid)
            let framing = drape::camera::Framing {
                azimuth: 180.0,
                elevation: 90.0,
                perspective: None,
                margin: 0.02,
            };
            let camera = drape::camera::auto_frame(hf.bounds(), &framing, p.camera.width, p.camera.height);
            p.camera = camera;
            let drape::surface::Source::HeightField(hf) = &p.surface.source else {
                continue;
            };
            // a fresh heightfield has no gradient grid: the kernel computes its rows (unless
            // a lighting parameter from slope or aspect computed it, sampling its data)
            if p.shading.material_varies() && hf.gradients_if_computed().is_some() {
                continue;
            }
            assert!(hf.gradients_if_computed().is_none(), "{name}: no grid yet");
            let rows = render(&p, Backend::Cpu).unwrap();
            assert_eq!(rows.used, Used::CpuPlan);
            let _ = hf.gradients();
            let grid = render(&p, Backend::Cpu).unwrap();
            assert!(
                rows.image.pixels == grid.image.pixels,
                "{name} ss {ss}: the images differ"
            );
            n += 1;
        }
    }
    assert!(n >= 10, "{n} comparisons");
}

/// The plan kernel through [`drape::terrain::TerrainShader::shade`] alone: one camera ray
/// per sample, the scalar shading, no lanes, rows or blocks.
struct PerSample<'a>(drape::terrain::plan::PlanView<'a>);

impl drape::terrain::TerrainShader for PerSample<'_> {
    fn shade(&self, ray: &drape::camera::CameraRay, view: &drape::terrain::View) -> Option<(Vec3, Vec3)> {
        self.0.shade(ray, view)
    }
}

#[test]
fn the_plan_kernel_lanes_and_blocks_agree_with_its_scalar_shading_per_sample() {
    let mut n = 0;
    for (name, scene, ov) in plan_views() {
        for (aov, ss) in [(Aov::Shading, 1), (Aov::Normal, 1), (Aov::Shading, 2)] {
            let ov = Flags {
                size: Some((150, 0)),
                aov: Some(aov),
                supersample: Some(ss),
                ..ov.clone()
            };
            let mut p = prepare(&scene, &ov).unwrap();
            p.camera = plan_camera(&p);
            let Some(kernel) = drape::terrain::plan::PlanView::of(&p.surface, &p.camera) else {
                continue;
            };
            let (c, s) = (&p.camera, &p.shading);
            let lanes = drape::terrain::render(&kernel, c, &p.stack, s, p.options(), None);
            let scalar = drape::terrain::render(&PerSample(kernel), c, &p.stack, s, p.options(), None);
            let (worst, deg, coverage) = compare(&lanes, &scalar, aov);
            eprintln!(
                "{name:<36} {aov:?} ss {ss}: max {worst}/255, normals {deg:.6} deg, coverage differs on {coverage} px"
            );
            // the kernel's samples sit where the affine image-to-cell map puts them, the
            // scalar path's where each camera ray meets the mid elevation: the same points
            // but for f32 rounding (0.07 degrees on the steepest fixture, whose spots
            // are smallest in texels)
            assert!(worst <= 1, "{name} {aov:?} ss {ss}: {worst}/255");
            assert!(deg <= 0.1, "{name} {aov:?} ss {ss}: normals differ by {deg} degrees");
            assert_eq!(coverage, 0, "{name} {aov:?} ss {ss}: coverage differs");
            assert!(lanes.pixels.iter().any(|p| p.w > 0.0), "{name}: the terrain is in view");
            n += 1;
        }
    }
    assert!(n >= 30, "only {n} comparisons");
}
