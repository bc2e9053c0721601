//! Surfaces to drape data on, the pipeline's "surface with frames" stage: a triangle mesh
//! ([`mesh`]) with normals ([`normals`]), UVs ([`uv`]) and tangent frames ([`tangent`]),
//! read from a file ([`mesh_io`]) or generated ([`procedural`]), and for terrain the
//! heightfield it came from ([`heightfield`], which supplies full-resolution normals).
//! [`Surface::frame_at`] is the shading frame both renderers use (docs/design.md §3).

pub mod bake;
pub mod heightfield;
pub mod mesh;
pub mod mesh_io;
pub mod normals;
pub mod procedural;
pub mod tangent;
pub mod uv;

use glam::{Vec2, Vec3};

pub use bake::{locate_uv_texels, uv_cover, UvBake, MAX_UV_COVER};
pub use heightfield::{DemFile, HeightField};
pub use mesh::Mesh;

use tangent::{mitsuba_dpdu, mitsuba_frame, triangle_derivatives, FrameMethod, TangentReport};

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
        Frame { t, b: n.cross(t), n }
    }
}

/// What kind of surface a mesh came from.
#[derive(Clone, Debug)]
pub enum Source {
    /// A DEM raster: shading normals come from the full-resolution grid.
    HeightField(HeightField),
    /// A mesh (file or generated): shading frames come from the vertices; the bake maps UV
    /// texels back to surface points for data derived from the geometry.
    Mesh(UvBake),
}

/// A surface ready to render: its (possibly decimated) mesh, its source, and the world
/// length of one unit of u and of v, which makes spots round on the surface. A
/// heightfield's mesh is built on first use ([`Surface::mesh`]): renderers that read the
/// heightfield itself never pay for triangles.
#[derive(Clone, Debug)]
pub struct Surface {
    /// Triangles for ray intersection, rasterising and export (see [`Surface::mesh`]).
    mesh: std::sync::OnceLock<Mesh>,
    /// Cells per mesh vertex step of a heightfield's mesh (1 for meshes).
    pub mesh_stride: usize,
    /// Where the surface came from.
    pub source: Source,
    /// World length (metres) spanned by u in [0,1] and by v in [0,1].
    pub uv_extent: Vec2,
    /// Where the surface lies in the world frame spots are placed in (a DEM window's
    /// corner, the whole DEM's extent); at the origin unless the loader says.
    pub spot_frame: crate::spots::SpotFrame,
    /// Which tangent frames shading uses.
    pub frames: FrameMethod,
    /// Per-triangle dp/du, for [`FrameMethod::Mitsuba`] (empty otherwise).
    pub dpdu: Vec<Vec3>,
    /// What building the frames did.
    pub report: TangentReport,
}

/// World length per unit of u and of v, measured from a mesh: the area-weighted mean of
/// |dp/du| and |dp/dv| over its triangles with usable UVs (1, 1 if none).
pub fn measure_uv_extent(mesh: &Mesh) -> Vec2 {
    let (mut su, mut sv, mut area) = (0.0f64, 0.0f64, 0.0f64);
    for t in &mesh.triangles {
        let p = t.map(|i| mesh.positions[i as usize]);
        let uv = t.map(|i| mesh.uvs[i as usize]);
        let a = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length() as f64;
        if let Some((du, dv)) = triangle_derivatives(p, uv) {
            if a > 0.0 {
                su += a * du.length() as f64;
                sv += a * dv.length() as f64;
                area += a;
            }
        }
    }
    if area > 0.0 {
        Vec2::new((su / area) as f32, (sv / area) as f32)
    } else {
        Vec2::ONE
    }
}

impl Surface {
    /// True for a DEM with a georeference (a scale bar and north arrow mean something).
    pub fn georeferenced(&self) -> bool {
        matches!(&self.source, Source::HeightField(hf) if hf.georef.is_some())
    }

    /// The vertical exaggeration of a heightfield's relief (1 for a mesh).
    pub fn exaggeration(&self) -> f32 {
        match &self.source {
            Source::HeightField(hf) => hf.exaggeration,
            Source::Mesh(_) => 1.0,
        }
    }

    /// Axis-aligned bounds (min, max), world units: the heightfield's, without building
    /// its triangle mesh, or the mesh's.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match &self.source {
            Source::HeightField(hf) => hf.bounds(),
            Source::Mesh(_) => self.mesh().bounds(),
        }
    }

    /// Builds a terrain surface from a heightfield, with a mesh whose vertex grid has at
    /// most `max_side` vertices along its longer side (the full grid when it fits).
    pub fn from_heightfield(hf: HeightField, max_side: usize) -> Surface {
        let stride = heightfield::stride_for(hf.width, hf.height, max_side);
        let uv_extent = hf.extent();
        Surface {
            mesh: std::sync::OnceLock::new(),
            mesh_stride: stride,
            source: Source::HeightField(hf),
            uv_extent,
            spot_frame: crate::spots::SpotFrame::at_origin(uv_extent),
            frames: FrameMethod::Analytic,
            dpdu: Vec::new(),
            report: TangentReport::default(),
        }
    }

    /// Builds a surface from a complete mesh (normals, UVs and tangents filled in) shaded
    /// with `frames`. `report` says how its tangents were made.
    pub fn from_mesh(mesh: Mesh, frames: FrameMethod, report: TangentReport) -> Surface {
        let uv_extent = measure_uv_extent(&mesh);
        let (dpdu, report) = if frames == FrameMethod::Mitsuba {
            let (d, r) = mitsuba_dpdu(&mesh);
            (
                d,
                TangentReport {
                    fallbacks: report.fallbacks + r.fallbacks,
                    ..report
                },
            )
        } else {
            (Vec::new(), report)
        };
        let bake = UvBake::new(&mesh);
        Surface {
            mesh: mesh.into(),
            mesh_stride: 1,
            source: Source::Mesh(bake),
            uv_extent,
            spot_frame: crate::spots::SpotFrame::at_origin(uv_extent),
            frames,
            dpdu,
            report,
        }
    }

    /// The surface's triangles: a mesh surface's own, or a heightfield's mesh with one
    /// vertex per [`Surface::mesh_stride`] cells, built here on first use (docs/design.md §7).
    pub fn mesh(&self) -> &Mesh {
        self.mesh.get_or_init(|| match &self.source {
            Source::HeightField(hf) => hf.to_mesh(self.mesh_stride),
            Source::Mesh(_) => unreachable!("a mesh surface is built with its mesh"),
        })
    }

    /// True once the mesh exists (always for mesh surfaces; for a heightfield after the
    /// first [`Surface::mesh`]).
    pub fn has_mesh(&self) -> bool {
        self.mesh.get().is_some()
    }

    /// Uses Mitsuba's per-triangle frames on this surface (terrain included).
    pub fn use_mitsuba_frames(&mut self) {
        let (d, r) = mitsuba_dpdu(self.mesh());
        self.dpdu = d;
        self.report.fallbacks += r.fallbacks;
        self.frames = FrameMethod::Mitsuba;
    }

    /// The shading frame and UV at barycentric position `bary` (weights of the triangle's
    /// three vertices) on triangle `tri`.
    #[inline]
    pub fn frame_at(&self, tri: usize, bary: Vec3) -> (Frame, Vec2) {
        let m = self.mesh();
        let [a, b, c] = m.triangles[tri].map(|i| i as usize);
        let uv = m.uvs[a] * bary.x + m.uvs[b] * bary.y + m.uvs[c] * bary.z;
        let n_interp = (m.normals[a] * bary.x + m.normals[b] * bary.y + m.normals[c] * bary.z).normalize_or(Vec3::Y);
        if self.frames == FrameMethod::Mitsuba {
            let n = match &self.source {
                Source::HeightField(hf) => hf.normal_at_uv(uv).unwrap_or(n_interp),
                Source::Mesh(_) => n_interp,
            };
            let (t, b) = mitsuba_frame(n, self.dpdu[tri]);
            return (Frame { t, b, n }, uv);
        }
        match &self.source {
            Source::HeightField(hf) => {
                let n = hf.normal_at_uv(uv).unwrap_or(n_interp);
                (Frame::for_heightfield_normal(n), uv)
            }
            Source::Mesh(_) => {
                let t4 = m.tangents[a] * bary.x + m.tangents[b] * bary.y + m.tangents[c] * bary.z;
                let w = if m.tangents[a].w < 0.0 { -1.0 } else { 1.0 };
                let t = t4.truncate();
                let t = (t - n_interp * n_interp.dot(t)).normalize_or(n_interp.any_orthonormal_vector());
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
