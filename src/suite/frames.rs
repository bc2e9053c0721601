//! Family 4: tangent frames. MikkTSpace (per vertex, what drape uses on meshes) and
//! Mitsuba 3's per-triangle frames (dp/du of the triangle, what the Mitsuba export and
//! check use) on a tessellated sphere and torus, against the closed-form tangent
//! (dp/du of the parametric surface): the angle between tangents, and the time per
//! million triangles. The analytic frames are the reference (error 0 by definition).

use glam::{Vec2, Vec3};

use super::{median_time, quantile, Family, Point};
use crate::angle::angle_deg;
use crate::surface::procedural::{tessellate, Parametric, Sphere, Torus};
use crate::surface::tangent::{mikktspace, mitsuba_dpdu, mitsuba_frame};
use crate::Result;

/// Runs the family (`quick`: smaller meshes).
pub fn run(quick: bool) -> Result<Family> {
    let grids: &[(usize, usize)] = if quick {
        &[(32, 16), (128, 64), (256, 128)]
    } else {
        &[(32, 16), (128, 64), (512, 256), (1024, 512)]
    };
    let runs = if quick { 3 } else { 5 };
    let sphere = Sphere { radius: 1.0 };
    let torus = Torus {
        major: 1.0,
        minor: 0.35,
    };
    let shapes: [(&str, &dyn Parametric); 2] = [("sphere", &sphere), ("torus", &torus)];
    let mut pts = Vec::new();
    for (shape_name, shape) in shapes {
        for &(nu, nv) in grids {
            let mesh = tessellate(shape, nu, nv);
            let tris = mesh.triangles.len() as f64;
            // MikkTSpace: the tangent at each vertex against dp/du there (away from the
            // poles, where dp/du vanishes and any tangent is right)
            let (t, m) = median_time(runs, false, || {
                let mut m = mesh.clone();
                mikktspace(&mut m);
                m
            });
            let mut err: Vec<f64> = (0..m.positions.len())
                .filter(|&v| pole_free(m.uvs[v]))
                .map(|v| angle_deg(m.tangents[v].truncate(), shape.tangent(m.uvs[v])))
                .collect();
            let point = |method: &str, t: f64, err: &mut Vec<f64>| Point {
                method: format!("{method}, {shape_name}"),
                setting: format!("{nu} x {nv} quads"),
                y: quantile(err, 0.999),
                x: t / tris * 1e6,
                peer: false,
            };
            pts.push(point("MikkTSpace", t, &mut err));
            // Mitsuba's per-triangle frame at each triangle's centroid
            let (t, dpdu) = median_time(runs, false, || mitsuba_dpdu(&mesh).0);
            let mut err: Vec<f64> = mesh
                .triangles
                .iter()
                .zip(&dpdu)
                .filter_map(|(tri, d)| {
                    let uv = tri.iter().map(|&i| mesh.uvs[i as usize]).sum::<Vec2>() / 3.0;
                    let n = tri.iter().map(|&i| mesh.normals[i as usize]).sum::<Vec3>().normalize();
                    pole_free(uv).then(|| angle_deg(mitsuba_frame(n, *d).0, shape.tangent(uv)))
                })
                .collect();
            pts.push(point("Mitsuba per-triangle", t, &mut err));
        }
    }
    Ok(Family {
        name: "frames",
        title: "Tangent frames on the analytic sphere and torus: error against time".into(),
        error_label: "p99.9 tangent error against dp/du, degrees".into(),
        time_label: "median time per million triangles, s".into(),
        reference: "the closed-form dp/du of the parametric surface (drape's analytic frames, error 0)".into(),
        points: pts,
        notes: vec![
            "points within 0.05 in v of a pole are left out: dp/du vanishes there, any tangent is right".into(),
        ],
        pareto: true,
    })
}

fn pole_free(uv: Vec2) -> bool {
    uv.y > 0.05 && uv.y < 0.95
}
