//! Surfaces to drape data on: a triangle mesh with normals, UVs and tangent frames, and
//! for terrain the heightfield it came from (which supplies full-resolution normals).

pub mod heightfield;

use glam::{Vec2, Vec3, Vec4};

pub use heightfield::HeightField;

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

/// An orthonormal tangent frame: T follows +u, B points up the image, N out of the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Tangent (+u).
    pub t: Vec3,
    /// Bitangent (up the image, -v).
    pub b: Vec3,
    /// Normal.
    pub n: Vec3,
}

impl Frame {
    /// World direction of a tangent-space vector (x along T, y along B, z along N).
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }

    /// The heightfield frame for a unit normal `n` (+Y up, east +X, north -Z): T is the
    /// surface direction over +X, `T = normalize(n.y, -n.x, 0)`, exactly orthogonal to n,
    /// and `B = n x T` points north (up the image).
    #[inline]
    pub fn for_heightfield_normal(n: Vec3) -> Frame {
        let t = Vec3::new(n.y, -n.x, 0.0).normalize_or(Vec3::X);
        Frame {
            t,
            b: n.cross(t),
            n,
        }
    }
}

/// What kind of surface a mesh came from.
#[derive(Clone, Debug)]
pub enum Source {
    /// A DEM raster: shading normals come from the full-resolution grid.
    HeightField(HeightField),
    /// A mesh file: shading frames are interpolated from the vertices.
    Mesh,
}

/// A surface ready to render: its (possibly decimated) mesh, its source, and the world
/// length of one unit of u and of v, which makes spots round on the surface.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Triangles for ray intersection and export.
    pub mesh: Mesh,
    /// Where the surface came from.
    pub source: Source,
    /// World length (metres) spanned by u in [0,1] and by v in [0,1].
    pub uv_extent: Vec2,
}

impl Surface {
    /// Builds a terrain surface from a heightfield, with a mesh whose vertex grid has at
    /// most `max_side` vertices along its longer side (the full grid when it fits).
    pub fn from_heightfield(hf: HeightField, max_side: usize) -> Surface {
        let stride = heightfield::stride_for(hf.width, hf.height, max_side);
        let mesh = hf.to_mesh(stride);
        let uv_extent = hf.extent();
        Surface {
            mesh,
            source: Source::HeightField(hf),
            uv_extent,
        }
    }

    /// The shading frame and UV at barycentric position `bary` (weights of the triangle's
    /// three vertices) on triangle `tri`.
    #[inline]
    pub fn frame_at(&self, tri: usize, bary: Vec3) -> (Frame, Vec2) {
        let [a, b, c] = self.mesh.triangles[tri].map(|i| i as usize);
        let m = &self.mesh;
        let uv = m.uvs[a] * bary.x + m.uvs[b] * bary.y + m.uvs[c] * bary.z;
        let n_interp = (m.normals[a] * bary.x + m.normals[b] * bary.y + m.normals[c] * bary.z)
            .normalize_or(Vec3::Y);
        match &self.source {
            Source::HeightField(hf) => {
                let n = hf.normal_at_uv(uv).unwrap_or(n_interp);
                (Frame::for_heightfield_normal(n), uv)
            }
            Source::Mesh => {
                let t4 = m.tangents[a] * bary.x + m.tangents[b] * bary.y + m.tangents[c] * bary.z;
                let w = if m.tangents[a].w < 0.0 { -1.0 } else { 1.0 };
                let t = t4.truncate();
                let t = (t - n_interp * n_interp.dot(t))
                    .normalize_or(n_interp.any_orthonormal_vector());
                (
                    Frame {
                        t,
                        b: n_interp.cross(t) * w,
                        n: n_interp,
                    },
                    uv,
                )
            }
        }
    }
}
