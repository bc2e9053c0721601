//! How far a baked normal map (what the glTF and Mitsuba exports carry, cheap to sample)
//! is from drape's per-sample layer composition (exact), by bake resolution: drape renders
//! the default terrain both ways (CPU, normals) and compares pixel by pixel.
//!
//! `cargo run --release --example bake_accuracy` prints the figures and writes
//! docs/bake_accuracy.png.

use drape::chart::{line_chart, Series};
use drape::export::mitsuba::{content, MitsubaOptions};
use drape::export::mitsuba_reference::reference;
use drape::image::Aov;
use drape::pipeline::prepare;
use drape::render::{render, Backend};
use drape::scene::LoadedScene;
use drape::settings::Flags;

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> drape::Result<()> {
    let ov = Flags {
        size: Some((512, 0)),
        aov: Some(Aov::Normal),
        ..Flags::default()
    };
    let p = prepare(&LoadedScene::embedded_default(), &ov)?;
    let exact = render(&p, Backend::Cpu)?.image;
    let (mut mean, mut p99, mut p999) = (Vec::new(), Vec::new(), Vec::new());
    for k in 1..=5usize {
        let opts = MitsubaOptions {
            oversample: k,
            max_texture_side: 8192,
            ..MitsubaOptions::default()
        };
        let c = content(&p, &opts);
        let baked = render(&reference(&p, &c), Backend::Cpu)?.image;
        let mut ang: Vec<f64> = exact
            .pixels
            .iter()
            .zip(&baked.pixels)
            .filter(|(a, b)| a.w == 1.0 && b.w == 1.0)
            .map(|(a, b)| {
                let (a, b) = (a.truncate().as_dvec3(), b.truncate().as_dvec3());
                a.cross(b).length().atan2(a.dot(b)).to_degrees()
            })
            .collect();
        let m = ang.iter().sum::<f64>() / ang.len() as f64;
        let (q99, q999) = (percentile(&mut ang, 0.99), percentile(&mut ang, 0.999));
        println!(
            "bake {k}x ({} x {} texels): per-sample vs baked normals mean {m:.4} deg, p99 {q99:.3}, p99.9 {q999:.3} over {} pixels",
            c.normal_map.width,
            c.normal_map.height,
            ang.len()
        );
        mean.push((k as f64, m));
        p99.push((k as f64, q99));
        p999.push((k as f64, q999));
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/bake_accuracy.png");
    line_chart(
        &path,
        (800, 480),
        "Baked normal map vs per-sample composition (default terrain, 512 px)",
        "bake texels per DEM cell (per axis)",
        "angle between normals, degrees",
        &[
            Series {
                name: "mean".into(),
                points: mean,
            },
            Series {
                name: "99th percentile".into(),
                points: p99,
            },
            Series {
                name: "99.9th percentile".into(),
                points: p999,
            },
        ],
    )?;
    println!("wrote {}", path.display());
    Ok(())
}
