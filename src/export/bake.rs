//! What both exporters share: the export mesh (a DEM decimated to a vertex budget), drape's
//! shading normals baked into a tangent-space normal map against the receiver's frames,
//! the clip range, and the normal-map encoding (docs/design.md §8, §9, §10).

use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;

use crate::grid::Grid;
use crate::perturb::LayerStack;
use crate::shade::world_shading_normal;
use crate::surface::{locate_uv_texels, Frame, Mesh, Source, Surface};

/// The mesh an export writes: the surface's own mesh, or for a DEM the terrain mesh
/// decimated to a vertex budget (the normal map keeps the full-resolution detail).
#[derive(Clone, Debug)]
pub struct ExportMesh {
    /// The mesh (positions in metres for terrain, +Y up, centred on the grid centre).
    pub mesh: Mesh,
    /// DEM cells per mesh vertex step (1 for meshes and undecimated DEMs).
    pub stride: usize,
}

/// The export mesh of `surface` with at most `max_vertices` vertices for a DEM (a mesh
/// is written whole). Tangents are cleaned to unit xyz orthogonal to the normal, w = +-1.
pub fn export_mesh(surface: &Surface, max_vertices: usize) -> ExportMesh {
    let (mut mesh, stride) = match &surface.source {
        Source::HeightField(hf) => {
            // vertices per axis of `HeightField::to_mesh(s)`: every s-th cell plus the last
            let axis = |n: usize, s: usize| n.div_ceil(s) + usize::from(!(n - 1).is_multiple_of(s));
            let mut s = 1;
            while axis(hf.width, s) * axis(hf.height, s) > max_vertices.max(4) && s < hf.width.max(hf.height) {
                s += 1;
            }
            (hf.to_mesh(s), s)
        }
        Source::Mesh(_) => (surface.mesh().clone(), 1),
    };
    clean_frames(&mut mesh);
    ExportMesh { mesh, stride }
}

/// Unit normals, and tangents made unit and orthogonal to them with w exactly +-1 (what
/// glTF requires); a degenerate tangent is replaced by any vector orthogonal to the normal.
fn clean_frames(mesh: &mut Mesh) {
    for (n, t) in mesh.normals.iter_mut().zip(mesh.tangents.iter_mut()) {
        let nn = n.normalize_or(Vec3::Y);
        let tt = t.truncate();
        let tt = (tt - nn * nn.dot(tt)).normalize_or(nn.any_orthonormal_vector());
        let w = if t.w < 0.0 { -1.0 } else { 1.0 };
        *n = nn;
        *t = tt.extend(w);
    }
}

/// The normal-map size for `surface`: the DEM grid or the finest layer map, whichever is
/// finer, at most `max_side` a side (aspect kept).
pub fn texture_size(surface: &Surface, stack: &LayerStack, max_side: usize) -> (usize, usize) {
    crate::shape::NormalField::grid_size_for(surface, stack, max_side)
}

/// drape's world shading normal at `uv` (the renderer's frames with the composed
/// perturbation): on a DEM from the full-resolution grid, on a mesh from the triangle
/// `located` covers `uv` with. `None` in DEM holes and off a mesh's UV charts.
pub fn shading_normal(surface: &Surface, stack: &LayerStack, uv: Vec2, located: Option<(u32, Vec3)>) -> Option<Vec3> {
    let tn = stack.tangent_normal(uv);
    let frame = match &surface.source {
        Source::HeightField(hf) => Frame::for_heightfield_normal(hf.normal_at_uv(uv)?),
        Source::Mesh(_) => {
            let (tri, bary) = located?;
            surface.frame_at(tri as usize, bary).0
        }
    };
    Some(world_shading_normal(&frame, tn))
}

/// The tangent frame a glTF viewer builds at barycentric `bary` of triangle `tri`:
/// interpolated vertex normal and tangent, normalised, `B = w cross(N, T)` (glTF 2.0 §3.7.2.1),
/// as columns (T, B, N).
pub fn gltf_frame(mesh: &Mesh, tri: u32, bary: Vec3) -> Mat3 {
    let [a, b, c] = mesh.triangles[tri as usize].map(|i| i as usize);
    let n = (mesh.normals[a] * bary.x + mesh.normals[b] * bary.y + mesh.normals[c] * bary.z).normalize_or(Vec3::Y);
    let t4 = mesh.tangents[a] * bary.x + mesh.tangents[b] * bary.y + mesh.tangents[c] * bary.z;
    let t = t4.truncate().normalize_or(n.any_orthonormal_vector());
    let w = if mesh.tangents[a].w < 0.0 { -1.0 } else { 1.0 };
    Mat3::from_cols(t, n.cross(t) * w, n)
}

/// Bakes drape's shading normals into a `w x h` tangent-space normal map relative to the
/// frames `frame(tri, bary)` that the receiving renderer builds on `mesh` (whose UVs lay
/// the texels out): per texel, `normalize(M^-1 n_world)` with M = (T, B, N), so that the
/// receiver's `normalize(M n_ts)` gives drape's normal back. Texels no triangle covers are
/// filled from covered neighbours (so filtering at chart borders stays sensible), then flat.
pub fn bake_normal_map(
    surface: &Surface,
    stack: &LayerStack,
    mesh: &Mesh,
    (w, h): (usize, usize),
    frame: impl Fn(u32, Vec3) -> Mat3 + Sync,
) -> Grid<Vec3> {
    let located = locate_uv_texels(mesh, w, h);
    // the renderer's own triangles for mesh sources (the export mesh is the same mesh)
    let data: Vec<Vec3> = (0..w * h)
        .into_par_iter()
        .map(|k| {
            let loc = located[k];
            let uv = Vec2::new(((k % w) as f32 + 0.5) / w as f32, ((k / w) as f32 + 0.5) / h as f32);
            let (Some((tri, bary)), Some(n)) = (loc, shading_normal(surface, stack, uv, loc)) else {
                return Vec3::NAN;
            };
            let m = frame(tri, bary);
            let ts = m.inverse() * n;
            if ts.is_finite() && ts.z > 0.0 {
                ts.normalize()
            } else {
                // the normal faces away from the receiver's frame: the nearest it can show
                Vec3::new(ts.x, ts.y, 1e-3).normalize_or(Vec3::Z)
            }
        })
        .collect();
    let mut g = Grid {
        width: w,
        height: h,
        data,
    };
    let mut known: Vec<bool> = g.data.iter().map(|v| !v.is_nan()).collect();
    g.fill_gutter(&mut known, 4, |around| {
        let sum: Vec3 = around.iter().sum();
        (sum != Vec3::ZERO).then(|| sum.normalize())
    });
    for v in &mut g.data {
        if v.is_nan() {
            *v = Vec3::Z;
        }
    }
    g
}

/// Near and far clip distances along the view direction that enclose `mesh`'s bounds
/// (5 % margin; near at least 1e-5 of far).
pub fn clip_range(mesh: &Mesh, cam: &crate::camera::Camera) -> (f32, f32) {
    let (nearest, farthest) = cam.depth_extent(mesh.bounds());
    let far = farthest.max(1e-3) * 1.05;
    ((nearest * 0.95).max(far * 1e-5), far)
}

/// Encodes a unit tangent-space normal as 8-bit RGB (`0.5 n + 0.5`, linear; R = X, G = +Y
/// up the image, B = Z — docs/design.md §8).
#[inline]
pub fn encode_normal(n: Vec3) -> [u8; 3] {
    let q = |v: f32| ((v * 0.5 + 0.5).clamp(0.0, 1.0) * 255.0).round() as u8;
    [q(n.x), q(n.y), q(n.z)]
}

/// Decodes [`encode_normal`]'s bytes back to a unit vector.
#[inline]
pub fn decode_normal(c: [u8; 3]) -> Vec3 {
    Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
        .map(|v| v / 255.0 * 2.0 - 1.0)
        .normalize_or(Vec3::Z)
}
