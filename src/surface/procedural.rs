//! Generated shapes with closed-form UVs and tangent frames: a UV sphere and a torus.
//! They are the ground truth for the tangent-frame tests and need no files.

use glam::{Vec2, Vec3, Vec4};

use super::mesh::Mesh;

/// A parametric surface: position, dp/du and outward normal at (u, v) in [0,1]².
pub trait Parametric {
    /// Position, metres.
    fn position(&self, uv: Vec2) -> Vec3;
    /// Unit direction of dp/du (defined even where dp/du vanishes, e.g. at poles).
    fn tangent(&self, uv: Vec2) -> Vec3;
    /// Unit outward normal.
    fn normal(&self, uv: Vec2) -> Vec3;
}

/// A sphere: `p = r (sin(pi v) sin(2 pi u), cos(pi v), sin(pi v) cos(2 pi u))`, v = 0 at the
/// top (+Y) pole.
#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    /// Radius, metres.
    pub radius: f32,
}

/// A torus about the Y axis: `p = ((R + r cos b) sin a, r sin b, (R + r cos b) cos a)`
/// with a = 2 pi u, b = 2 pi v... measured so that v grows downward on the outside.
#[derive(Clone, Copy, Debug)]
pub struct Torus {
    /// Distance from the centre to the tube's centre, metres.
    pub major: f32,
    /// Tube radius, metres.
    pub minor: f32,
}

use std::f32::consts::{PI, TAU};

impl Parametric for Sphere {
    fn position(&self, uv: Vec2) -> Vec3 {
        self.normal(uv) * self.radius
    }
    fn tangent(&self, uv: Vec2) -> Vec3 {
        let a = TAU * uv.x;
        Vec3::new(a.cos(), 0.0, -a.sin())
    }
    fn normal(&self, uv: Vec2) -> Vec3 {
        let (a, t) = (TAU * uv.x, PI * uv.y);
        Vec3::new(t.sin() * a.sin(), t.cos(), t.sin() * a.cos())
    }
}

impl Parametric for Torus {
    fn position(&self, uv: Vec2) -> Vec3 {
        let (a, b) = (TAU * uv.x, -TAU * uv.y);
        let ring = self.major + self.minor * b.cos();
        Vec3::new(ring * a.sin(), self.minor * b.sin(), ring * a.cos())
    }
    fn tangent(&self, uv: Vec2) -> Vec3 {
        let a = TAU * uv.x;
        Vec3::new(a.cos(), 0.0, -a.sin())
    }
    fn normal(&self, uv: Vec2) -> Vec3 {
        let (a, b) = (TAU * uv.x, -TAU * uv.y);
        Vec3::new(b.cos() * a.sin(), b.sin(), b.cos() * a.cos())
    }
}

/// Tessellates `shape` on a `nu x nv` grid of quads (a seam column duplicated at u = 1,
/// zero-area triangles at poles dropped), with the closed-form frames: T along dp/du and
/// w chosen so that `w * cross(N, T)` points toward decreasing v.
pub fn tessellate(shape: &dyn Parametric, nu: usize, nv: usize) -> Mesh {
    let (nu, nv) = (nu.max(3), nv.max(2));
    let mut m = Mesh::default();
    for j in 0..=nv {
        for i in 0..=nu {
            let uv = Vec2::new(i as f32 / nu as f32, j as f32 / nv as f32);
            let n = shape.normal(uv);
            let t = shape.tangent(uv);
            let h = 1e-3;
            let up = shape.position(uv - Vec2::new(0.0, h)) - shape.position(uv + Vec2::new(0.0, h));
            let w = if n.cross(t).dot(up) >= 0.0 { 1.0 } else { -1.0 };
            m.positions.push(shape.position(uv));
            m.normals.push(n);
            m.uvs.push(uv);
            m.tangents.push(Vec4::new(t.x, t.y, t.z, w));
        }
    }
    let idx = |i: usize, j: usize| (j * (nu + 1) + i) as u32;
    for j in 0..nv {
        for i in 0..nu {
            for tri in [
                [idx(i, j), idx(i, j + 1), idx(i + 1, j)],
                [idx(i + 1, j), idx(i, j + 1), idx(i + 1, j + 1)],
            ] {
                let p = tri.map(|k| m.positions[k as usize]);
                let cross = (p[1] - p[0]).cross(p[2] - p[0]);
                if cross.length_squared() <= 1e-12 * (p[1] - p[0]).length_squared().max(1e-30) {
                    continue; // collapsed at a pole
                }
                let n = m.normals[tri[0] as usize] + m.normals[tri[1] as usize] + m.normals[tri[2] as usize];
                m.triangles.push(if cross.dot(n) >= 0.0 {
                    tri
                } else {
                    [tri[0], tri[2], tri[1]]
                });
            }
        }
    }
    m
}
