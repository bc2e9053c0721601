//! The heightfield renderers' hot loops against the triangle path on one DEM, same run:
//! the plan-view kernel and the triangle ray caster on the default scene's plan view, and
//! the heightfield tracer (pyramid included) against mesh + BVH + ray caster on an
//! oblique perspective view of it. `cargo bench --bench terrain`.

use criterion::{criterion_group, criterion_main, Criterion};
use drape::camera::{auto_frame, Framing};
use drape::pipeline::{prepare, Prepared};
use drape::render::{render, Backend, DemRenderer};
use drape::scene::LoadedScene;
use drape::settings::Flags;

fn prepared(size: u32) -> Prepared {
    let ov = Flags {
        size: Some((size, 0)),
        ..Flags::default()
    };
    prepare(&LoadedScene::embedded_default(), &ov).expect("the default scene prepares")
}

fn bench(c: &mut Criterion) {
    let mut p = prepared(512);
    let mut g = c.benchmark_group("plan_view_512px");
    g.sample_size(10);
    for (name, method) in [
        ("plan_kernel", DemRenderer::Auto),
        ("triangles", DemRenderer::Triangles),
    ] {
        p.settings.dem_renderer = method;
        g.bench_function(name, |b| b.iter(|| render(&p, Backend::Cpu).unwrap()));
    }
    g.finish();
    // a perspective view of the same terrain: tracer (with its pyramid) against a fresh
    // mesh + BVH each time (what a render of a new scene pays)
    let (lo, hi) = drape::surface::HeightField::bounds(match &p.surface.source {
        drape::surface::Source::HeightField(hf) => hf,
        drape::surface::Source::Mesh(_) => unreachable!("a DEM scene"),
    });
    let framing = Framing {
        azimuth: 200.0,
        elevation: 35.0,
        perspective: Some(35.0),
        margin: 0.02,
    };
    let mut g = c.benchmark_group("perspective_512x384");
    g.sample_size(10);
    g.bench_function("heightfield_tracer", |b| {
        b.iter(|| {
            let mut q = prepared(512);
            q.camera = auto_frame((lo, hi), &framing, 512, 384);
            render(&q, Backend::Cpu).unwrap()
        })
    });
    g.bench_function("mesh_bvh_triangles", |b| {
        b.iter(|| {
            let mut q = prepared(512);
            q.camera = auto_frame((lo, hi), &framing, 512, 384);
            q.settings.dem_renderer = DemRenderer::Triangles;
            render(&q, Backend::Cpu).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
