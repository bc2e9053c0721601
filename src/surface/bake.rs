//! A map from UV texels back to surface points: each mesh triangle rasterised into a texel
//! grid over UV [0,1]², storing position and normal. Data derived from a mesh's geometry
//! (height, slope, aspect) is sampled through it.

use glam::{Vec2, Vec3};

use super::mesh::Mesh;
use crate::grid::Grid;

/// Surface position and unit normal per UV texel (NaN where no triangle covers it).
#[derive(Clone, Debug)]
pub struct UvBake {
    /// `[px, py, pz, nx, ny, nz]` per texel.
    pub texels: Grid<[f32; 6]>,
}

impl UvBake {
    /// Rasterises `mesh` at a resolution that follows its triangle count (256..2048 texels
    /// a side). Where UVs overlap, the last triangle wins.
    pub fn new(mesh: &Mesh) -> UvBake {
        let side = ((mesh.triangles.len() as f64).sqrt() * 4.0).clamp(256.0, 2048.0) as usize;
        Self::with_size(mesh, side, side)
    }

    /// Rasterises `mesh` on a `w x h` grid.
    pub fn with_size(mesh: &Mesh, w: usize, h: usize) -> UvBake {
        let located = locate_uv_texels(mesh, w, h);
        let data = located
            .iter()
            .map(|l| match *l {
                Some((tri, l)) => {
                    let [a, b, c] = mesh.triangles[tri as usize].map(|i| i as usize);
                    let pos = mesh.positions[a] * l.x + mesh.positions[b] * l.y + mesh.positions[c] * l.z;
                    let n =
                        (mesh.normals[a] * l.x + mesh.normals[b] * l.y + mesh.normals[c] * l.z).normalize_or(Vec3::Y);
                    [pos.x, pos.y, pos.z, n.x, n.y, n.z]
                }
                None => [f32::NAN; 6],
            })
            .collect();
        UvBake {
            texels: Grid {
                width: w,
                height: h,
                data,
            },
        }
    }

    /// Position and unit normal at `uv` (nearest covered texel), if a triangle covers it.
    pub fn at(&self, uv: Vec2) -> Option<(Vec3, Vec3)> {
        let g = &self.texels;
        let x = ((uv.x * g.width as f32) as isize).clamp(0, g.width as isize - 1) as usize;
        let y = ((uv.y * g.height as f32) as isize).clamp(0, g.height as isize - 1) as usize;
        let v = g.at(x, y);
        v[0].is_finite()
            .then(|| (Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5])))
    }
}

/// Most times over the UV square a file's triangles may cover ([`uv_cover`]): an atlas
/// covers it once, mirrored or stacked charts a few times; rasterising UVs (the mesh's
/// own bake, a normal-map export, shape analysis) costs texels in proportion.
pub const MAX_UV_COVER: f64 = 64.0;

/// How many times over the triangles' UVs cover the UV square [0,1]²: the sum of their
/// UV areas, each clipped to its bounding box's part inside the square. What
/// [`locate_uv_texels`] costs, in grids of texels.
pub fn uv_cover(mesh: &Mesh) -> f64 {
    mesh.triangles
        .iter()
        .map(|t| {
            let q = t.map(|i| mesh.uvs[i as usize].as_dvec2());
            let area = 0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs();
            let lo = q[0].min(q[1]).min(q[2]).clamp(glam::DVec2::ZERO, glam::DVec2::ONE);
            let hi = q[0].max(q[1]).max(q[2]).clamp(glam::DVec2::ZERO, glam::DVec2::ONE);
            let inside = (hi - lo).max(glam::DVec2::ZERO);
            if area.is_finite() {
                area.min(inside.x * inside.y)
            } else {
                0.0
            }
        })
        .sum()
}

/// For each texel of a `w x h` grid over UV [0,1]² (row-major, texel centres), the
/// triangle covering it and the barycentric weights of its three vertices there; `None`
/// where no triangle covers it. Where UVs overlap, the last triangle wins; triangles with
/// zero UV area are skipped.
pub fn locate_uv_texels(mesh: &Mesh, w: usize, h: usize) -> Vec<Option<(u32, Vec3)>> {
    let mut out = vec![None; w * h];
    let size = Vec2::new(w as f32, h as f32);
    for (ti, t) in mesh.triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| i as usize);
        let q = [mesh.uvs[a] * size, mesh.uvs[b] * size, mesh.uvs[c] * size];
        let det = (q[1] - q[0]).perp_dot(q[2] - q[0]);
        if det.abs() < 1e-12 || !det.is_finite() {
            continue;
        }
        let lo = q[0].min(q[1]).min(q[2]);
        let hi = q[0].max(q[1]).max(q[2]);
        let x0 = (lo.x - 0.5).ceil().max(0.0) as isize;
        let x1 = ((hi.x - 0.5).floor() as isize).min(w as isize - 1);
        let y0 = (lo.y - 0.5).ceil().max(0.0) as isize;
        let y1 = ((hi.y - 0.5).floor() as isize).min(h as isize - 1);
        // the barycentric weights are linear in x along a row: each row scans only the
        // texels between where they turn negative, widened by one for rounding (each
        // texel is still tested below), so a sliver costs its rows, not its box (a fan
        // of 300 000 slivers took half a minute)
        let slope = [
            (-(q[2].y - q[0].y) + (q[1].y - q[0].y)) as f64 / det as f64,
            (q[2].y - q[0].y) as f64 / det as f64,
            -(q[1].y - q[0].y) as f64 / det as f64,
        ];
        for y in y0..=y1 {
            let py = y as f32 + 0.5;
            let at = |x: f64| {
                let p = glam::DVec2::new(x, py as f64);
                let (q0, q1, q2) = (q[0].as_dvec2(), q[1].as_dvec2(), q[2].as_dvec2());
                let l1 = (p - q0).perp_dot(q2 - q0) / det as f64;
                let l2 = (q1 - q0).perp_dot(p - q0) / det as f64;
                [1.0 - l1 - l2, l1, l2]
            };
            let start = at(x0 as f64 + 0.5);
            let (mut from, mut to) = (x0 as f64, x1 as f64);
            for k in 0..3 {
                // start[k] + slope[k] (x - x0) >= 0
                if slope[k] > 0.0 {
                    from = from.max(x0 as f64 - start[k] / slope[k]);
                } else if slope[k] < 0.0 {
                    to = to.min(x0 as f64 - start[k] / slope[k]);
                } else if start[k] < -1e-6 {
                    to = f64::NEG_INFINITY;
                }
            }
            if !(from.is_finite() && to.is_finite()) || from > to + 2.0 {
                continue;
            }
            let xa = ((from.floor() as isize) - 1).max(x0);
            let xb = ((to.ceil() as isize) + 1).min(x1);
            for x in xa..=xb {
                let p = Vec2::new(x as f32 + 0.5, py);
                let l1 = (p - q[0]).perp_dot(q[2] - q[0]) / det;
                let l2 = (q[1] - q[0]).perp_dot(p - q[0]) / det;
                let l0 = 1.0 - l1 - l2;
                if l0 < -1e-6 || l1 < -1e-6 || l2 < -1e-6 {
                    continue;
                }
                out[y as usize * w + x as usize] = Some((ti as u32, Vec3::new(l0, l1, l2)));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texels of `locate_uv_texels` by testing every texel of each triangle's box
    /// (what it did before scanning rows), for comparison.
    fn by_boxes(mesh: &Mesh, w: usize, h: usize) -> Vec<Option<(u32, Vec3)>> {
        let mut out = vec![None; w * h];
        let size = Vec2::new(w as f32, h as f32);
        for (ti, t) in mesh.triangles.iter().enumerate() {
            let q = t.map(|i| mesh.uvs[i as usize] * size);
            let det = (q[1] - q[0]).perp_dot(q[2] - q[0]);
            if det.abs() < 1e-12 || !det.is_finite() {
                continue;
            }
            for y in 0..h {
                for x in 0..w {
                    let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let l1 = (p - q[0]).perp_dot(q[2] - q[0]) / det;
                    let l2 = (q[1] - q[0]).perp_dot(p - q[0]) / det;
                    let l0 = 1.0 - l1 - l2;
                    if l0 >= -1e-6 && l1 >= -1e-6 && l2 >= -1e-6 {
                        out[y * w + x] = Some((ti as u32, Vec3::new(l0, l1, l2)));
                    }
                }
            }
        }
        out
    }

    #[test]
    fn row_scans_find_the_texels_a_full_box_test_finds() {
        let mut rng = crate::test_rng::unit(0x1234_5678_9abc_def1u64);
        // random triangles (either winding), slivers, texel-aligned and off-map corners
        let mut uvs = Vec::new();
        for k in 0..300 {
            let corner = |r: &mut dyn FnMut() -> f32| Vec2::new(1.4 * r() - 0.2, 1.4 * r() - 0.2);
            let (a, b) = (corner(&mut rng), corner(&mut rng));
            let c = match k % 4 {
                0 => a + (b - a) * 0.5 + Vec2::new(1e-3, -2e-3),
                1 => Vec2::new((a.x * 37.0).round() / 37.0, (b.y * 29.0).round() / 29.0),
                _ => corner(&mut rng),
            };
            uvs.extend([a, b, c]);
        }
        let n = uvs.len();
        let mesh = Mesh {
            positions: vec![Vec3::ZERO; n],
            normals: vec![Vec3::Y; n],
            tangents: vec![glam::Vec4::X; n],
            triangles: (0..n as u32 / 3).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect(),
            uvs,
        };
        for (w, h) in [(37, 29), (64, 64), (5, 80)] {
            assert_eq!(locate_uv_texels(&mesh, w, h), by_boxes(&mesh, w, h), "{w} x {h}");
        }
    }
}
