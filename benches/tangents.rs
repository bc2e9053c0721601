//! Tangent-frame generation time per method on a real mesh subdivided to about 1 and
//! 4 million triangles (Suzanne, with its own UVs): MikkTSpace (with the seam split)
//! against Mitsuba's per-triangle dp/du. `cargo bench --bench tangents`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use drape::pipeline::prepare;
use drape::scene::LoadedScene;
use drape::settings::Flags;
use drape::surface::tangent::{mikktspace, mitsuba_dpdu};
use drape::surface::Mesh;
use glam::Vec4;

/// Splits every triangle into four at its edge midpoints (positions, normals, UVs
/// interpolated; shared edges are not welded, which MikkTSpace welds back by value).
fn subdivide(m: &Mesh) -> Mesh {
    let mut out = Mesh::default();
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| i as usize);
        let mid = |i: usize, j: usize| {
            (
                (m.positions[i] + m.positions[j]) * 0.5,
                (m.normals[i] + m.normals[j]).normalize_or_zero(),
                (m.uvs[i] + m.uvs[j]) * 0.5,
            )
        };
        let corner = |i: usize| (m.positions[i], m.normals[i], m.uvs[i]);
        let v = [corner(a), corner(b), corner(c), mid(a, b), mid(b, c), mid(c, a)];
        let base = out.positions.len() as u32;
        for (p, n, uv) in v {
            out.positions.push(p);
            out.normals.push(n);
            out.uvs.push(uv);
            out.tangents.push(Vec4::X);
        }
        for [i, j, k] in [[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]] {
            out.triangles.push([base + i, base + j, base + k]);
        }
    }
    out
}

fn suzanne() -> Mesh {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes/data/suzanne.glb");
    let ov = Flags {
        mesh: Some(path),
        no_layers: true,
        size: Some((16, 16)),
        ..Flags::default()
    };
    prepare(&LoadedScene::empty("s"), &ov)
        .expect("suzanne loads")
        .surface
        .mesh()
        .clone()
}

fn bench(c: &mut Criterion) {
    let mut mesh = suzanne();
    for level in 1..=5 {
        mesh = subdivide(&mesh);
        if level < 4 {
            continue;
        }
        let n = mesh.triangles.len();
        let mut g = c.benchmark_group(format!("tangents_{}k_triangles", n / 1000));
        g.sample_size(10);
        g.bench_function("mikktspace", |b| {
            b.iter_batched(|| mesh.clone(), |mut m| mikktspace(&mut m), BatchSize::LargeInput)
        });
        g.bench_function("mitsuba_dpdu", |b| b.iter(|| mitsuba_dpdu(&mesh)));
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
