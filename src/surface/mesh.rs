//! The triangle mesh every surface is drawn with (docs/design.md §2).

use glam::{Vec2, Vec3, Vec4};

/// A triangle mesh in world space (metres, +Y up).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions, metres.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, (0,0) at the top-left of the image (glTF).
    pub uvs: Vec<Vec2>,
    /// Unit tangents (xyz, following +u) with handedness w = ±1: `B = w * cross(N, T)`
    /// points up the image (toward decreasing v).
    pub tangents: Vec<Vec4>,
    /// Counter-clockwise triangles (seen from the side the normal points to).
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Axis-aligned bounds (min, max) of the vertices, metres.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in &self.positions {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        (lo, hi)
    }
}
