//! Vertex normals for meshes that have none: angle-weighted face normals, smoothed only
//! across edges whose faces meet within a crease angle (vertices are split at creases).

use std::collections::HashMap;

use glam::Vec3;

use super::mesh_io::RawMesh;

/// Unit normal and corner angles (radians) of a triangle; `None` when degenerate.
fn face(p: [Vec3; 3]) -> Option<(Vec3, [f32; 3])> {
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    if n.length_squared() <= 0.0 || !n.is_finite() {
        return None;
    }
    let angle = |a: Vec3, b: Vec3, c: Vec3| (b - a).normalize_or_zero().angle_between((c - a).normalize_or_zero());
    Some((
        n.normalize(),
        [
            angle(p[0], p[1], p[2]),
            angle(p[1], p[2], p[0]),
            angle(p[2], p[0], p[1]),
        ],
    ))
}

/// Gives `mesh` angle-weighted vertex normals, smooth across edges whose faces differ by
/// less than `crease_deg` degrees (180 = smooth everywhere). Corners on either side of a
/// crease get separate vertices. Degenerate triangles take their neighbours' normal;
/// a vertex with no usable face gets +Y. Returns the number of vertices split off.
pub fn generate(mesh: &mut RawMesh, crease_deg: f32) -> usize {
    let faces: Vec<Option<(Vec3, [f32; 3])>> = mesh
        .triangles
        .iter()
        .map(|t| face(t.map(|i| mesh.positions[i as usize])))
        .collect();
    // faces around each position (welded by exact position, so split OBJ/glTF vertices smooth too)
    let mut key_of = HashMap::new();
    let keys: Vec<usize> = mesh
        .positions
        .iter()
        .map(|p| {
            let n = key_of.len();
            *key_of.entry(p.to_array().map(f32::to_bits)).or_insert(n)
        })
        .collect();
    let mut around: Vec<Vec<(usize, usize)>> = vec![Vec::new(); key_of.len()];
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (c, &v) in t.iter().enumerate() {
            around[keys[v as usize]].push((f, c));
        }
    }
    let crease = crease_deg.clamp(0.0, 180.0).to_radians();
    let cos_crease = crease.cos();
    // Per position, the angle-weighted sum of all its faces, and whether every pair of
    // them lies within the crease angle (each within half of it of their mean
    // direction): then every corner there takes that sum, and a vertex of valence k
    // costs k, not k^2 (a fan of 300 000 triangles around one vertex).
    let smooth: Vec<Option<Vec3>> = around
        .iter()
        .map(|fs| {
            let mut sum = Vec3::ZERO;
            let mut mean = Vec3::ZERO;
            for &(g, gc) in fs {
                if let Some((n, angles)) = faces[g] {
                    sum += n * angles[gc];
                    mean += n;
                }
            }
            let mean = mean.try_normalize()?;
            let spread = fs
                .iter()
                .filter_map(|&(g, _)| faces[g].map(|f| f.0.dot(mean).clamp(-1.0, 1.0).acos()))
                .fold(0.0f32, f32::max);
            // every face usable, and a margin for rounding in the pairwise test below
            let all_faces = fs.iter().all(|&(g, _)| faces[g].is_some());
            (all_faces && 2.0 * spread + 1e-4 <= crease).then_some(sum)
        })
        .collect();
    let mut new_positions = Vec::new();
    let mut new_normals = Vec::new();
    let mut new_uvs = mesh.uvs.as_ref().map(|_| Vec::new());
    let mut remap: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
    let mut triangles = mesh.triangles.clone();
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (c, &v) in t.iter().enumerate() {
            let own = faces[f].map(|x| x.0);
            let sum = match smooth[keys[v as usize]] {
                Some(all) => all,
                None => {
                    let mut sum = Vec3::ZERO;
                    for &(g, gc) in &around[keys[v as usize]] {
                        if let Some((n, angles)) = faces[g] {
                            if own.is_none_or(|o| o.dot(n) >= cos_crease) {
                                sum += n * angles[gc];
                            }
                        }
                    }
                    sum
                }
            };
            let n = sum.try_normalize().or(own).unwrap_or(Vec3::Y);
            let key = (v, n.to_array().map(f32::to_bits));
            let idx = *remap.entry(key).or_insert_with(|| {
                new_positions.push(mesh.positions[v as usize]);
                new_normals.push(n);
                if let (Some(out), Some(uv)) = (new_uvs.as_mut(), mesh.uvs.as_ref()) {
                    out.push(uv[v as usize]);
                }
                (new_positions.len() - 1) as u32
            });
            triangles[f][c] = idx;
        }
    }
    let split = new_positions.len().saturating_sub(mesh.positions.len());
    mesh.positions = new_positions;
    mesh.normals = Some(new_normals);
    mesh.uvs = new_uvs;
    mesh.triangles = triangles;
    split
}

/// Replaces zero-length or non-finite normals of `mesh` (e.g. from a file) by generated
/// ones; returns how many were replaced.
pub fn repair(mesh: &mut RawMesh) -> usize {
    let Some(normals) = mesh.normals.as_mut() else {
        return 0;
    };
    let mut bad = 0;
    let mut acc = vec![Vec3::ZERO; normals.len()];
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        if n.is_finite() {
            for &i in t {
                acc[i as usize] += n;
            }
        }
    }
    for (n, a) in normals.iter_mut().zip(acc) {
        match n.try_normalize() {
            Some(u) => *n = u,
            None => {
                *n = a.try_normalize().unwrap_or(Vec3::Y);
                bad += 1;
            }
        }
    }
    bad
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fan_of_300k_triangles_around_one_vertex_is_linear() {
        // one vertex shared by every face: k^2 corner-face visits would be 9e10
        let n = 300_000u32;
        let mut positions = vec![Vec3::ZERO];
        positions.extend((0..n).map(|k| {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            Vec3::new(a.cos(), 0.0, -a.sin())
        }));
        let triangles = (0..n).map(|k| [0, k + 1, (k + 1) % n + 1]).collect();
        let mut mesh = RawMesh {
            positions,
            normals: None,
            uvs: None,
            triangles,
        };
        let t = std::time::Instant::now();
        generate(&mut mesh, 180.0);
        let normals = mesh.normals.unwrap();
        assert!(
            normals.iter().all(|n| n.abs_diff_eq(Vec3::Y, 1e-5)),
            "a flat fan faces +Y"
        );
        // a hang guard, not a benchmark: quadratic took minutes
        assert!(t.elapsed().as_secs() < 30, "{:?}", t.elapsed());
    }

    fn cube_corner() -> RawMesh {
        // two faces of a cube meeting at a right angle along the x axis
        RawMesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            normals: None,
            uvs: None,
            triangles: vec![[0, 2, 1], [0, 1, 3]],
        }
    }

    #[test]
    fn creases_split_and_smooth_angles_blend() {
        let mut m = cube_corner();
        let split = generate(&mut m, 60.0);
        assert_eq!(split, 2, "the two shared vertices split");
        let n = m.normals.as_ref().unwrap();
        assert!(n.iter().all(|v| (v.length() - 1.0).abs() < 1e-6));
        assert!(
            n.iter()
                .all(|v| v.abs_diff_eq(Vec3::Y, 1e-6) || v.abs_diff_eq(Vec3::Z, 1e-6)),
            "{n:?}"
        );
        let mut m = cube_corner();
        assert_eq!(generate(&mut m, 180.0), 0);
        let shared = m.normals.as_ref().unwrap()[0];
        assert!(
            (shared - Vec3::new(0.0, 1.0, 1.0).normalize()).length() < 1e-5,
            "{shared}"
        );
    }

    #[test]
    fn degenerate_faces_get_a_defined_normal() {
        let mut m = RawMesh {
            positions: vec![Vec3::ZERO, Vec3::ZERO, Vec3::X, Vec3::new(5.0, 5.0, 5.0)],
            normals: None,
            uvs: None,
            triangles: vec![[0, 1, 2], [3, 3, 3]],
        };
        generate(&mut m, 60.0);
        assert!(m
            .normals
            .unwrap()
            .iter()
            .all(|n| n.is_finite() && (n.length() - 1.0).abs() < 1e-6));
    }
}
