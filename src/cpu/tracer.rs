//! Closest-hit ray casting against a mesh through an obvhs BVH2.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::bvh2::builder::build_bvh2;
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use obvhs::{Boundable, BvhBuildParams};

use crate::surface::Mesh;

/// A ray's closest hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index into the mesh's triangles.
    pub triangle: usize,
    /// Barycentric weights of the triangle's three vertices.
    pub bary: Vec3,
    /// Distance along the (unit) ray, metres.
    pub t: f32,
}

/// Ratio of the triangles' summed box half-areas to their summed areas past which a mesh
/// counts as made of slivers: 3.9 for bunny.obj, 4.3 for teapot.obj; a fan of long thin
/// triangles around one vertex, whose boxes all reach it, is in the hundreds.
const SLIVER_RATIO: f32 = 16.0;

/// True when the triangles' boxes are much larger than the triangles ([`SLIVER_RATIO`]).
fn sliver_heavy(tris: &[PaddedTriangle]) -> bool {
    let (mut boxes, mut areas) = (0.0f64, 0.0f64);
    for t in tris {
        let t = &t.0;
        boxes += t.aabb().half_area() as f64;
        areas += 0.5 * (t.v1 - t.v0).cross(t.v2 - t.v0).length() as f64;
    }
    boxes > SLIVER_RATIO as f64 * areas
}

/// obvhs' fast build after splitting the boxes of triangles that fit them badly into
/// tighter ones along their longest axis (`split_aabbs_precise`, a split kept only when
/// the halves' area is well under the whole's), so a ray near the shared vertex of a
/// fan meets a few boxes, not thousands. Each piece refers to its triangle.
fn build_split(tris: &[PaddedTriangle]) -> Bvh2 {
    let plain: Vec<Triangle> = tris.iter().map(|t| t.0).collect();
    let mut aabbs: Vec<Aabb> = plain.iter().map(|t| t.aabb()).collect();
    let mut indices: Vec<u32> = (0..plain.len() as u32).collect();
    let avg = aabbs.iter().map(|a| a.half_area() as f64).sum::<f64>() / aabbs.len() as f64;
    // every box at least a tenth of the mean is a candidate; a split is kept when the
    // halves' area times 1.8 is under the whole's; at most 6 rounds (64 pieces)
    obvhs::splits::split_aabbs_precise(&mut aabbs, &mut indices, &plain, 0.1 * avg as f32, 0.0, 1.8, 1.8, 6, 8);
    // pieces meet at their split planes: widened a little, a ray crossing a plane between
    // them cannot slip through the rounding of the slab tests
    // (and as PaddedTriangle pads its box, for rays starting on a face)
    for a in &mut aabbs {
        let scale = a.max.abs().max(a.min.abs()).max_element();
        let pad = 1e-4 * (a.max - a.min).max_element() + 1e-6 * scale + f32::MIN_POSITIVE;
        (a.min, a.max) = (a.min - Vec3A::splat(pad), a.max + Vec3A::splat(pad));
    }
    let p = BvhBuildParams::fast_build();
    let mut bvh = obvhs::ploc::PlocBuilder::with_capacity(aabbs.len()).build(
        p.ploc_search_distance,
        &aabbs,
        indices,
        p.sort_precision,
        p.search_depth_threshold,
    );
    bvh.uses_spatial_splits = true;
    let mut reinsertion = obvhs::bvh2::reinsertion::ReinsertionOptimizer::default();
    reinsertion.run(&mut bvh, p.reinsertion_batch_ratio, None);
    obvhs::bvh2::leaf_collapser::collapse(&mut bvh, p.max_prims_per_leaf.clamp(1, 255), p.collapse_traversal_cost);
    bvh
}

/// A BVH over a mesh's triangles.
pub struct Tracer {
    bvh: Bvh2,
    /// Triangles in BVH order.
    tris: Vec<RtTriangle>,
    /// Mesh triangle index of each BVH-ordered triangle.
    original: Vec<u32>,
}

impl std::fmt::Debug for Tracer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Tracer({} triangles, {} nodes)",
            self.tris.len(),
            self.bvh.nodes.len()
        )
    }
}

impl Tracer {
    /// Builds the BVH (obvhs' fast preset; boxes split first for a mesh of slivers). An
    /// empty mesh gives a tracer that never hits.
    pub fn new(mesh: &Mesh) -> Tracer {
        let padded = padded_triangles(mesh);
        Self::over(&padded, sliver_heavy(&padded))
    }

    /// The tracer of a mesh whose triangles are slivers, their boxes overlapping far more
    /// than the triangles do (a fan of long thin triangles around one vertex), where a ray
    /// may test many of them ([`Tracer::tests_per_ray`]); `None` for any other mesh, whose
    /// BVH is then not built.
    pub fn of_slivers(mesh: &Mesh) -> Option<Tracer> {
        let padded = padded_triangles(mesh);
        sliver_heavy(&padded).then(|| Self::over(&padded, true))
    }

    /// The BVH over `padded`, its boxes split first where they are `slivers`.
    fn over(padded: &[PaddedTriangle], slivers: bool) -> Tracer {
        if padded.is_empty() {
            return Tracer {
                bvh: Bvh2::default(),
                tris: Vec::new(),
                original: Vec::new(),
            };
        }
        let bvh = if slivers {
            build_split(padded)
        } else {
            build_bvh2(padded, BvhBuildParams::fast_build(), &mut Duration::default())
        };
        let rt = bvh
            .primitive_indices
            .iter()
            .map(|&i| RtTriangle::from(&padded[i as usize].0))
            .collect();
        let original = bvh.primitive_indices.clone();
        Tracer {
            bvh,
            tris: rt,
            original,
        }
    }

    /// The mean number of triangles a ray of `rays` (origin, unit direction) is tested
    /// against before its closest hit is known: what one sample costs on this mesh,
    /// measured by tracing them (a few tens for an ordinary mesh, thousands through a
    /// fan of slivers).
    pub fn tests_per_ray(&self, rays: impl IntoIterator<Item = (Vec3, Vec3)>) -> f64 {
        let (mut tests, mut count) = (0u64, 0u64);
        for (origin, dir) in rays {
            count += 1;
            if self.tris.is_empty() {
                continue;
            }
            let ray = Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
            let mut hit = RayHit::none();
            self.bvh.ray_traverse(ray, &mut hit, |r, id| {
                tests += 1;
                intersect(&self.tris[id], r).0
            });
        }
        tests as f64 / count.max(1) as f64
    }

    /// The closest hit of the ray from `origin` along unit `dir`, if any.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        if self.tris.is_empty() {
            return None;
        }
        let ray = Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
        let mut hit = RayHit::none();
        if !self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| intersect(&self.tris[id], r).0)
        {
            return None;
        }
        let id = hit.primitive_id as usize;
        let (_, b1, b2) = intersect(&self.tris[id], &ray);
        let bary = Vec3::new(1.0 - b1 - b2, b1, b2).clamp(Vec3::ZERO, Vec3::ONE);
        Some(Hit {
            triangle: self.original[id] as usize,
            bary: bary / bary.element_sum(),
            t: hit.t,
        })
    }
}

/// The mesh's triangles, in its order, for the BVH.
fn padded_triangles(mesh: &Mesh) -> Vec<PaddedTriangle> {
    mesh.triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| Vec3A::from(mesh.positions[i as usize]));
            PaddedTriangle(Triangle { v0: a, v1: b, v2: c })
        })
        .collect()
}

/// A triangle whose bounding box is padded a little. A ray with a zero direction
/// component that starts exactly on a box face (a top-down orthographic view of a flat
/// DEM row) makes obvhs' slab test compute 0 * (1/eps) = 0 and miss the box; the padding
/// puts such rays strictly inside.
struct PaddedTriangle(Triangle);

impl Boundable for PaddedTriangle {
    fn aabb(&self) -> Aabb {
        let b = self.0.aabb();
        let scale = b.max.abs().max(b.min.abs()).max_element();
        let pad = 1e-5 * (b.max - b.min).max_element() + 1e-6 * scale + f32::MIN_POSITIVE;
        Aabb::new(b.min - Vec3A::splat(pad), b.max + Vec3A::splat(pad))
    }
}

/// Barycentric slack that closes cracks along shared edges.
const EDGE_EPS: f32 = 1e-6;

/// Möller-Trumbore on obvhs' triangle layout, accepting hits within [`EDGE_EPS`] of an
/// edge. obvhs' own test rejects `-0.0` barycentrics, so a ray exactly on a shared edge
/// (common with orthographic views aligned to a DEM grid) can miss both triangles.
/// Returns (t or infinity, b1, b2) with b1, b2 the weights of vertices 1 and 2.
#[inline(always)]
fn intersect(tri: &RtTriangle, ray: &Ray) -> (f32, f32, f32) {
    let c = tri.v0 - ray.origin;
    let r = ray.direction.cross(c);
    let det = tri.ng.dot(ray.direction);
    if det == 0.0 {
        return (f32::INFINITY, 0.0, 0.0);
    }
    let inv = 1.0 / det;
    let b1 = r.dot(tri.e2) * inv;
    let b2 = r.dot(tri.e1) * inv;
    if b1 >= -EDGE_EPS && b2 >= -EDGE_EPS && b1 + b2 <= 1.0 + EDGE_EPS {
        let t = tri.ng.dot(c) * inv;
        if t >= ray.tmin && t <= ray.tmax {
            return (t, b1, b2);
        }
    }
    (f32::INFINITY, b1, b2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Vec2, Vec4};

    #[test]
    fn barycentrics_reconstruct_the_hit_point() {
        let mesh = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 4.0),
                Vec3::new(2.0, 0.0, 0.0),
            ],
            normals: vec![Vec3::Y; 3],
            uvs: vec![Vec2::ZERO; 3],
            tangents: vec![Vec4::X; 3],
            triangles: vec![[0, 1, 2]],
        };
        let tracer = Tracer::new(&mesh);
        let origin = Vec3::new(0.5, 3.0, 1.0);
        let hit = tracer.intersect(origin, Vec3::NEG_Y).expect("hits");
        assert!((hit.t - 3.0).abs() < 1e-5);
        let p = mesh.positions[0] * hit.bary.x + mesh.positions[1] * hit.bary.y + mesh.positions[2] * hit.bary.z;
        assert!((p - Vec3::new(0.5, 0.0, 1.0)).length() < 1e-5, "{p} from {}", hit.bary);
        assert!(tracer.intersect(Vec3::new(5.0, 3.0, 5.0), Vec3::NEG_Y).is_none());
    }

    #[test]
    fn a_fan_of_slivers_gets_split_boxes_and_the_hits_of_every_triangle() {
        // 20 000 slivers around one vertex, the rim waving: every box reaches the centre
        let n = 20_000u32;
        let mut mesh = Mesh::default();
        let mut push = |p: Vec3| {
            mesh.positions.push(p);
            mesh.normals.push(Vec3::Y);
            mesh.uvs.push(Vec2::ZERO);
            mesh.tangents.push(Vec4::X);
        };
        push(Vec3::ZERO);
        for k in 0..n {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            push(Vec3::new(a.cos(), 0.1 * (7.0 * a).sin(), -a.sin()));
        }
        mesh.triangles = (0..n).map(|k| [0, k + 1, (k + 1) % n + 1]).collect();
        let padded = padded_triangles(&mesh);
        assert!(sliver_heavy(&padded), "a fan of slivers");
        let tracer = Tracer::new(&mesh);
        assert!(tracer.tris.len() > mesh.triangles.len(), "boxes were split");
        // rays straight down over the fan and its rim: the closest hit of every triangle
        let all: Vec<RtTriangle> = padded.iter().map(|p| RtTriangle::from(&p.0)).collect();
        // in [-1, 1): twice a unit value, less one (exact: a power-of-two scale)
        let mut unit = crate::test_rng::unit(0x9e37_79b9_7f4a_7c15u64);
        let mut rng = || 2.0 * unit() - 1.0;
        for _ in 0..2000 {
            let origin = Vec3::new(1.1 * rng(), 2.0, 1.1 * rng());
            let dir = Vec3::new(0.2 * rng(), -1.0, 0.2 * rng()).normalize();
            let ray = Ray::new(origin.into(), dir.into(), 0.0, f32::INFINITY);
            let want = all.iter().map(|t| intersect(t, &ray).0).fold(f32::INFINITY, f32::min);
            let got = tracer.intersect(origin, dir).map_or(f32::INFINITY, |h| h.t);
            assert_eq!(got, want, "ray from {origin} along {dir}");
        }
    }

    #[test]
    fn axis_aligned_rays_on_box_faces_hit_flat_triangles() {
        // a flat grid seen straight down with rays exactly on a row of vertices
        let mut mesh = Mesh::default();
        for j in 0..3 {
            for i in 0..3 {
                mesh.positions.push(Vec3::new(i as f32 - 1.0, -1.0, j as f32 - 1.0));
                mesh.normals.push(Vec3::Y);
                mesh.uvs.push(Vec2::ZERO);
                mesh.tangents.push(Vec4::X);
            }
        }
        for j in 0..2u32 {
            for i in 0..2u32 {
                let a = j * 3 + i;
                mesh.triangles.push([a, a + 3, a + 1]);
                mesh.triangles.push([a + 1, a + 3, a + 4]);
            }
        }
        let tracer = Tracer::new(&mesh);
        for k in 0..=20 {
            let x = -1.0 + k as f32 / 10.0;
            assert!(
                tracer.intersect(Vec3::new(x, 5.0, 0.0), Vec3::NEG_Y).is_some(),
                "missed at x = {x}"
            );
            assert!(
                tracer.intersect(Vec3::new(0.0, 5.0, x), Vec3::NEG_Y).is_some(),
                "missed at z = {x}"
            );
        }
    }

    #[test]
    fn rays_on_shared_edges_hit() {
        // two triangles sharing the diagonal (0,0)-(1,1); rays exactly on it and on the
        // outer edges must hit
        let mesh = Mesh {
            positions: vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(1.0, 0.0, 1.0),
            ],
            normals: vec![Vec3::Y; 4],
            uvs: vec![Vec2::ZERO; 4],
            tangents: vec![Vec4::X; 4],
            triangles: vec![[0, 2, 1], [1, 2, 3]],
        };
        let tracer = Tracer::new(&mesh);
        for k in 0..=16 {
            let f = k as f32 / 16.0;
            for p in [Vec3::new(f, 1.0, f), Vec3::new(f, 1.0, 1.0 - f), Vec3::new(f, 1.0, 0.5)] {
                assert!(tracer.intersect(p, Vec3::NEG_Y).is_some(), "missed at {p}");
            }
        }
    }
}
