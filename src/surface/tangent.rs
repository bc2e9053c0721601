//! Tangent frames for meshes: MikkTSpace (the glTF standard, via `bevy_mikktspace`),
//! Mitsuba 3's per-triangle frame, or the analytic frame a generator supplies.
//!
//! Convention (docs/design.md §3): T follows +u, `B = w * cross(N, T)` points up the image
//! (toward decreasing v). MikkTSpace makes its bitangent follow +dp/dv of the UVs it is
//! given, so it is fed (u, 1 - v).

use std::collections::HashMap;

use glam::{Vec2, Vec3, Vec4};

use super::mesh::Mesh;

crate::named_enum! {
    /// Which tangent frames shading uses (`surface.frames`, `--tangent-frames`).
    pub enum FrameMethod ("frame method", default Mikktspace) {
        /// MikkTSpace per vertex, interpolated (the glTF standard; default for mesh files).
        Mikktspace = "mikktspace",
        /// Mitsuba 3's `normalmap`: per triangle, `T = normalize(dp/du - N (N . dp/du))`
        /// with N the interpolated normal, `B = N x T` (dp/dv ignored, always
        /// right-handed).
        Mitsuba = "mitsuba",
        /// The closed-form frame of a heightfield or a generated shape (DEMs' and
        /// generated shapes' default).
        Analytic = "analytic",
    }
}

/// What building frames did, for `--verbose`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TangentReport {
    /// Vertices before splitting.
    pub vertices_in: usize,
    /// Vertices after splitting at seams where tangents or handedness differ.
    pub vertices_out: usize,
    /// Corners or triangles whose frame had to fall back to one built from the normal
    /// (degenerate UVs: zero area, collinear, duplicate vertices).
    pub fallbacks: usize,
    /// Corners MikkTSpace gave no tangent (past [`MAX_MIKKTSPACE_VALENCE`], or refused by
    /// it), which took their face's dp/du.
    pub face_tangents: usize,
}

/// `(dp/du, dp/dv)` of a triangle from its positions and UVs; `None` when the UV
/// triangle is degenerate (zero area) or the result is not finite.
pub fn triangle_derivatives(p: [Vec3; 3], uv: [Vec2; 3]) -> Option<(Vec3, Vec3)> {
    let (d1, d2) = (uv[1] - uv[0], uv[2] - uv[0]);
    let (e1, e2) = (p[1] - p[0], p[2] - p[0]);
    let det = d1.x * d2.y - d1.y * d2.x;
    if det.abs() <= f32::EPSILON * (d1.length_squared() + d2.length_squared()) * 1e-3 || det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let dpdu = (e1 * d2.y - e2 * d1.y) * inv;
    let dpdv = (e2 * d1.x - e1 * d2.x) * inv;
    (dpdu.is_finite() && dpdv.is_finite() && dpdu.length_squared() > 0.0).then_some((dpdu, dpdv))
}

/// A unit tangent orthogonal to unit `n`, from `t` when it is usable, else a fixed basis
/// built from `n` alone. Second value: whether the fallback was taken.
pub fn orthonormal_tangent(n: Vec3, t: Vec3) -> (Vec3, bool) {
    let g = t - n * n.dot(t);
    match g.try_normalize() {
        Some(u) if g.length_squared() > 1e-12 * t.length_squared().max(1e-30) => (u, false),
        _ => (n.any_orthonormal_vector(), true),
    }
}

struct Mikk<'a> {
    mesh: &'a Mesh,
    out: Vec<Option<bevy_mikktspace::TangentSpace>>,
}

impl bevy_mikktspace::Geometry for Mikk<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.triangles.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.triangles[face][vert] as usize].to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.normals[self.mesh.triangles[face][vert] as usize].to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let uv = self.mesh.uvs[self.mesh.triangles[face][vert] as usize];
        [uv.x, 1.0 - uv.y]
    }
    fn set_tangent(&mut self, ts: Option<bevy_mikktspace::TangentSpace>, face: usize, vert: usize) {
        self.out[face * 3 + vert] = ts;
    }
}

/// Highest vertex valence (faces around one vertex) MikkTSpace is run for; past it, each
/// corner takes its face's tangent ([`mikktspace`]).
pub const MAX_MIKKTSPACE_VALENCE: u32 = 4096;

/// Replaces `mesh.tangents` with MikkTSpace tangents, splitting vertices whose corners got
/// different tangents or handedness (mirrored-UV seams). Every tangent is unit,
/// orthogonal to its normal within 1e-5, and has w = ±1.
pub fn mikktspace(mesh: &mut Mesh) -> TangentReport {
    let corners = {
        let mut g = Mikk {
            mesh,
            out: vec![None; mesh.triangles.len() * 3],
        };
        // bevy_mikktspace groups a vertex's corners recursively and pairwise: a vertex of
        // high valence (a fan of 300 000 triangles) overflows the stack, or runs for
        // minutes. Such meshes (no modelled surface has a vertex of 4096 faces) get each
        // corner's face tangent instead, counted as fallbacks in the report.
        let mut valence = vec![0u32; g.mesh.positions.len()];
        for t in &g.mesh.triangles {
            for &v in t {
                valence[v as usize] += 1;
            }
        }
        if valence.iter().all(|&k| k < MAX_MIKKTSPACE_VALENCE) {
            let _ = bevy_mikktspace::generate_tangents(&mut g);
        }
        g.out
    };
    let mut report = TangentReport {
        vertices_in: mesh.positions.len(),
        ..Default::default()
    };
    let mut remap: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let mut out = Mesh::default();
    let mut triangles = mesh.triangles.clone();
    for (f, tri) in mesh.triangles.iter().enumerate() {
        let p = tri.map(|i| mesh.positions[i as usize]);
        let uv = tri.map(|i| mesh.uvs[i as usize]);
        let face_dpdu = triangle_derivatives(p, uv).map(|d| d.0);
        for c in 0..3 {
            let v = tri[c] as usize;
            let n = mesh.normals[v];
            let (t, w, fell_back) = match corners[f * 3 + c] {
                Some(ts) if Vec3::from(ts.tangent()).is_finite() => {
                    let e = ts.tangent_encoded();
                    let (t, fb) = orthonormal_tangent(n, Vec3::new(e[0], e[1], e[2]));
                    (t, if e[3] < 0.0 { -1.0 } else { 1.0 }, fb)
                }
                _ => {
                    report.face_tangents += 1;
                    let (t, fb) = orthonormal_tangent(n, face_dpdu.unwrap_or(Vec3::ZERO));
                    (t, 1.0, fb || face_dpdu.is_none())
                }
            };
            report.fallbacks += fell_back as usize;
            let key = (tri[c], Vec4::new(t.x, t.y, t.z, w).to_array().map(f32::to_bits));
            let idx = *remap.entry(key).or_insert_with(|| {
                out.positions.push(mesh.positions[v]);
                out.normals.push(n);
                out.uvs.push(mesh.uvs[v]);
                out.tangents.push(t.extend(w));
                (out.positions.len() - 1) as u32
            });
            triangles[f][c] = idx;
        }
    }
    out.triangles = triangles;
    *mesh = out;
    report.vertices_out = mesh.positions.len();
    report
}

/// Mitsuba 3's per-triangle dp/du for every triangle (a fallback direction where the
/// UVs are degenerate, counted in the report), for [`FrameMethod::Mitsuba`].
pub fn mitsuba_dpdu(mesh: &Mesh) -> (Vec<Vec3>, TangentReport) {
    let mut report = TangentReport {
        vertices_in: mesh.positions.len(),
        vertices_out: mesh.positions.len(),
        fallbacks: 0,
        face_tangents: 0,
    };
    let dpdu = mesh
        .triangles
        .iter()
        .map(|t| {
            let p = t.map(|i| mesh.positions[i as usize]);
            let uv = t.map(|i| mesh.uvs[i as usize]);
            match triangle_derivatives(p, uv) {
                Some((d, _)) => d,
                None => {
                    report.fallbacks += 1;
                    let n = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize().unwrap_or(Vec3::Y);
                    n.any_orthonormal_vector()
                }
            }
        })
        .collect();
    (dpdu, report)
}

/// Mitsuba's frame at a shading point with interpolated unit normal `n` on a triangle with
/// `dpdu`: `T = normalize(dpdu - n (n . dpdu))`, `B = n x T`.
#[inline]
pub fn mitsuba_frame(n: Vec3, dpdu: Vec3) -> (Vec3, Vec3) {
    let (t, _) = orthonormal_tangent(n, dpdu);
    (t, n.cross(t))
}

/// Checks that every stored frame is usable: unit tangent orthogonal to its normal within
/// `tol`, w = ±1, finite. Returns the index of the first bad vertex.
pub fn first_bad_frame(mesh: &Mesh, tol: f32) -> Option<usize> {
    mesh.tangents.iter().zip(&mesh.normals).position(|(t, n)| {
        let x = t.truncate();
        !(t.is_finite() && n.is_finite())
            || (x.length() - 1.0).abs() > tol
            || (n.length() - 1.0).abs() > tol
            || x.dot(*n).abs() > tol
            || t.w.abs() != 1.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertex_of_huge_valence_gets_face_tangents_not_a_stack_overflow() {
        let n = 300_000u32;
        let mut m = Mesh::default();
        m.positions.push(Vec3::ZERO);
        m.uvs.push(Vec2::splat(0.5));
        for k in 0..n {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            m.positions.push(Vec3::new(a.cos(), 0.0, -a.sin()));
            m.uvs.push(Vec2::new(0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin()));
        }
        m.normals = vec![Vec3::Y; m.positions.len()];
        m.tangents = vec![Vec4::ZERO; m.positions.len()];
        m.triangles = (0..n).map(|k| [0, k + 1, (k + 1) % n + 1]).collect();
        let report = mikktspace(&mut m);
        assert_eq!(
            report.face_tangents,
            3 * n as usize,
            "the fan's corners take their faces' tangents"
        );
        assert_eq!(first_bad_frame(&m, 1e-4), None);
    }

    /// A unit quad in the xz plane facing +Y with the given corner UVs.
    fn quad(uvs: [Vec2; 4]) -> Mesh {
        Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(0.0, 0.0, 1.0),
            ],
            normals: vec![Vec3::Y; 4],
            uvs: uvs.to_vec(),
            tangents: vec![Vec4::ZERO; 4],
            triangles: vec![[0, 2, 1], [0, 3, 2]],
        }
    }

    #[test]
    fn known_quad_gives_known_frames() {
        // u along +X, v along +Z (south, down the image): T = +X, B = up the image = -Z,
        // and cross(N, T) = cross(+Y, +X) = -Z, so w = +1.
        let mut m = quad([
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ]);
        let r = mikktspace(&mut m);
        assert_eq!(r.fallbacks, 0);
        for t in &m.tangents {
            assert!((t.truncate() - Vec3::X).length() < 1e-5 && t.w == 1.0, "{t}");
        }
        // mirrored in v (v grows toward -Z): B must still point to decreasing v, now +Z: w = -1
        let mut m = quad([
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ]);
        mikktspace(&mut m);
        for (t, n) in m.tangents.iter().zip(&m.normals) {
            assert!((t.truncate() - Vec3::X).length() < 1e-5 && t.w == -1.0, "{t}");
            assert!((n.cross(t.truncate()) * t.w - Vec3::Z).length() < 1e-5);
        }
        // Mitsuba's frame ignores dp/dv: B = N x T = -Z on both
        let (d, _) = mitsuba_dpdu(&m);
        let (_, b) = mitsuba_frame(Vec3::Y, d[0]);
        assert!((b - Vec3::NEG_Z).length() < 1e-5);
    }

    #[test]
    fn mirrored_seam_splits_vertices() {
        // two quads sharing an edge, the second mirrored in u: shared vertices need two tangents
        let mut m = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(2.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
                Vec3::new(2.0, 0.0, 1.0),
            ],
            normals: vec![Vec3::Y; 6],
            uvs: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(1.0, 0.0),
                Vec2::new(0.0, 0.0),
                Vec2::new(0.0, 1.0),
                Vec2::new(1.0, 1.0),
                Vec2::new(0.0, 1.0),
            ],
            tangents: vec![Vec4::ZERO; 6],
            triangles: vec![[0, 4, 1], [0, 3, 4], [1, 5, 2], [1, 4, 5]],
        };
        let r = mikktspace(&mut m);
        assert_eq!(r.vertices_out, 8, "the two seam vertices are split");
        assert!(first_bad_frame(&m, 1e-5).is_none());
        // every triangle's corners agree on handedness
        for t in &m.triangles {
            let w: Vec<f32> = t.iter().map(|&i| m.tangents[i as usize].w).collect();
            assert!(w.iter().all(|&x| x == w[0]), "{w:?}");
        }
    }

    #[test]
    fn degenerate_uvs_fall_back_to_a_defined_frame() {
        let mut m = quad([Vec2::ZERO; 4]);
        let r = mikktspace(&mut m);
        assert!(r.fallbacks > 0);
        assert!(first_bad_frame(&m, 1e-5).is_none());
        let (d, r) = mitsuba_dpdu(&m);
        assert_eq!(r.fallbacks, 2);
        assert!(d.iter().all(|v| v.is_finite() && v.length() > 0.5));
    }
}
