//! Texture coordinates for meshes that have none, by projection. Vertices are split where
//! a projection needs different UVs for one vertex (seams, box faces).

use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::mesh_io::RawMesh;

crate::named_enum! {
    /// How UVs are made for a mesh without them (`surface.projection`).
    pub enum Projection ("UV projection", default Box) {
        /// Each triangle is projected along the axis its normal is closest to, onto one of
        /// six tiles of a 3 x 2 atlas at one common scale: little stretch, seams between
        /// tiles.
        Box = "box",
        /// Straight down the Y axis (u east/+X, v south/+Z).
        PlanarY = "planar_y",
        /// Along the X axis (u toward -Z... +Z, v down).
        PlanarX = "planar_x",
        /// Along the Z axis (u +X, v down).
        PlanarZ = "planar_z",
        /// Longitude/latitude about the bounding-box centre, poles on the Y axis; one seam.
        Spherical = "spherical",
        /// Angle about the Y axis and height; one seam.
        Cylindrical = "cylindrical",
    }
}

/// Fraction of each box tile left empty around it, so filtering does not mix tiles.
const TILE_GUTTER: f32 = 0.02;

fn bounds(p: &[Vec3]) -> (Vec3, Vec3) {
    p.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), v| (lo.min(*v), hi.max(*v)),
    )
}

/// Gives `mesh` UVs by `projection`; returns the number of vertices split off.
pub fn project(mesh: &mut RawMesh, projection: Projection) -> usize {
    let (lo, hi) = bounds(&mesh.positions);
    let size = (hi - lo).max(Vec3::splat(1e-12));
    let s = size.max_element();
    let centre = (lo + hi) * 0.5;
    let tau = std::f32::consts::TAU;
    let corner_uvs: Vec<[Vec2; 3]> = mesh
        .triangles
        .iter()
        .map(|t| {
            let p = t.map(|i| mesh.positions[i as usize]);
            match projection {
                Projection::PlanarY => p.map(|q| Vec2::new((q.x - lo.x) / s, (q.z - lo.z) / s)),
                Projection::PlanarX => p.map(|q| Vec2::new((q.z - lo.z) / s, (hi.y - q.y) / s)),
                Projection::PlanarZ => p.map(|q| Vec2::new((q.x - lo.x) / s, (hi.y - q.y) / s)),
                Projection::Box => {
                    let n = (p[1] - p[0]).cross(p[2] - p[0]);
                    let a = n.abs();
                    let (tile, local): (usize, Box<dyn Fn(Vec3) -> Vec2>) = if a.x >= a.y && a.x >= a.z {
                        if n.x >= 0.0 {
                            (
                                0,
                                Box::new(move |q: Vec3| Vec2::new((hi.z - q.z) / s, (hi.y - q.y) / s)),
                            )
                        } else {
                            (
                                1,
                                Box::new(move |q: Vec3| Vec2::new((q.z - lo.z) / s, (hi.y - q.y) / s)),
                            )
                        }
                    } else if a.y >= a.z {
                        if n.y >= 0.0 {
                            (
                                2,
                                Box::new(move |q: Vec3| Vec2::new((q.x - lo.x) / s, (q.z - lo.z) / s)),
                            )
                        } else {
                            (
                                3,
                                Box::new(move |q: Vec3| Vec2::new((q.x - lo.x) / s, (hi.z - q.z) / s)),
                            )
                        }
                    } else if n.z >= 0.0 {
                        (
                            4,
                            Box::new(move |q: Vec3| Vec2::new((q.x - lo.x) / s, (hi.y - q.y) / s)),
                        )
                    } else {
                        (
                            5,
                            Box::new(move |q: Vec3| Vec2::new((hi.x - q.x) / s, (hi.y - q.y) / s)),
                        )
                    };
                    let origin = Vec2::new((tile % 3) as f32, (tile / 3) as f32);
                    p.map(|q| {
                        (origin + Vec2::splat(TILE_GUTTER) + local(q) * (1.0 - 2.0 * TILE_GUTTER)) / Vec2::new(3.0, 2.0)
                    })
                }
                Projection::Spherical | Projection::Cylindrical => {
                    let d = p.map(|q| q - centre);
                    let mut u = d.map(|v| 0.5 + v.x.atan2(v.z) / tau);
                    if u.iter().cloned().fold(f32::MIN, f32::max) - u.iter().cloned().fold(f32::MAX, f32::min) > 0.5 {
                        for x in u.iter_mut() {
                            if *x < 0.5 {
                                *x += 1.0; // across the seam: keep the triangle contiguous
                            }
                        }
                    }
                    // at a pole the angle is undefined: take the other corners' mean
                    for k in 0..3 {
                        let r = d[k].length();
                        if Vec2::new(d[k].x, d[k].z).length() <= 1e-6 * r.max(1e-30) {
                            u[k] = 0.5 * (u[(k + 1) % 3] + u[(k + 2) % 3]);
                        }
                    }
                    let v = if projection == Projection::Spherical {
                        d.map(|q| (q.y / q.length().max(1e-30)).clamp(-1.0, 1.0).acos() / std::f32::consts::PI)
                    } else {
                        p.map(|q| (hi.y - q.y) / size.y)
                    };
                    [Vec2::new(u[0], v[0]), Vec2::new(u[1], v[1]), Vec2::new(u[2], v[2])]
                }
            }
        })
        .collect();
    weld_corners(mesh, &corner_uvs)
}

/// Rebuilds the vertex arrays so each distinct (vertex, uv) corner is one vertex.
fn weld_corners(mesh: &mut RawMesh, corner_uvs: &[[Vec2; 3]]) -> usize {
    let mut remap: HashMap<(u32, [u32; 2]), u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut normals = mesh.normals.as_ref().map(|_| Vec::new());
    let mut uvs = Vec::new();
    let before = mesh.positions.len();
    for (t, tri) in mesh.triangles.iter_mut().enumerate() {
        for c in 0..3 {
            let v = tri[c];
            let uv = corner_uvs[t][c];
            let idx = *remap.entry((v, uv.to_array().map(f32::to_bits))).or_insert_with(|| {
                positions.push(mesh.positions[v as usize]);
                if let (Some(out), Some(n)) = (normals.as_mut(), mesh.normals.as_ref()) {
                    out.push(n[v as usize]);
                }
                uvs.push(uv);
                (positions.len() - 1) as u32
            });
            tri[c] = idx;
        }
    }
    mesh.positions = positions;
    mesh.normals = normals;
    mesh.uvs = Some(uvs);
    mesh.positions.len().saturating_sub(before)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_facing(n: Vec3) -> RawMesh {
        let (t, b) = n.any_orthonormal_pair();
        let p = [Vec3::ZERO, t, t + b, b];
        let flip = t.cross(b).dot(n) < 0.0;
        let tris = if flip {
            vec![[0, 2, 1], [0, 3, 2]]
        } else {
            vec![[0, 1, 2], [0, 2, 3]]
        };
        RawMesh {
            positions: p.to_vec(),
            normals: Some(vec![n; 4]),
            uvs: None,
            triangles: tris,
        }
    }

    #[test]
    fn box_tiles_do_not_overlap() {
        for (k, n) in [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z]
            .into_iter()
            .enumerate()
        {
            let mut m = quad_facing(n);
            project(&mut m, Projection::Box);
            let tile = Vec2::new((k % 3) as f32, (k / 3) as f32) / Vec2::new(3.0, 2.0);
            for uv in m.uvs.unwrap() {
                let local = (uv - tile) * Vec2::new(3.0, 2.0);
                assert!(
                    local.cmpge(Vec2::ZERO).all() && local.cmple(Vec2::ONE).all(),
                    "face {n}: {uv}"
                );
            }
        }
    }

    #[test]
    fn spherical_seam_splits_and_stays_contiguous() {
        // a triangle straddling the -Z seam
        let mut m = RawMesh {
            positions: vec![
                Vec3::new(-0.1, 0.0, -1.0),
                Vec3::new(0.1, 0.0, -1.0),
                Vec3::new(0.0, 0.5, -1.0),
                Vec3::new(0.0, 0.0, 1.0),
            ],
            normals: None,
            uvs: None,
            triangles: vec![[0, 1, 2], [3, 0, 1]],
        };
        project(&mut m, Projection::Spherical);
        let uvs = m.uvs.unwrap();
        let t = m.triangles[0].map(|i| uvs[i as usize].x);
        let spread = t.iter().cloned().fold(f32::MIN, f32::max) - t.iter().cloned().fold(f32::MAX, f32::min);
        assert!(spread < 0.1, "contiguous across the seam: {t:?}");
    }
}
