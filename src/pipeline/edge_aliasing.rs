//! The sampling error a mesh's own discontinuities cause, seen in one view: where the
//! shading normal jumps inside a pixel (a crease, where split vertex normals meet; an
//! occluding contour, where the surface turns away and another part or the background
//! shows behind it), N x N samples estimate how much of the pixel lies on each side with
//! an error that only more samples lower. The bumps' own aliasing is
//! [`super::quality::sampling_error_deg`]; this is the other term (docs/design.md §15).
//!
//! The model: every such edge in view is a straight line across the pixels it crosses,
//! at its own direction on the image (`|cos| + |sin|` pixels per pixel of its length, at
//! uniformly spread offsets). For each line, a pixel's error is the angle between the
//! coverage-weighted mean of the two normals at its exact coverage and at the N x N
//! grid's: lines along a pixel axis, such as a building's or a cube's vertical edges,
//! are what a regular grid gets most wrong. The p99.9 over the surface's pixels is where
//! the edges' share of pixels times their share above an error falls to 0.1 %.

use std::sync::OnceLock;

use glam::{DVec2, Vec3};

use crate::camera::Camera;
use crate::surface::Mesh;

/// Normal jumps under this many degrees across an edge are not counted as creases (the
/// rounding of split normals that are meant to agree).
const CREASE_MIN_DEG: f64 = 2.0;

/// Meshes with more triangles than this are not scanned for edges (the adjacency table
/// takes 16 bytes a half-edge); the term is then reported as not measured.
pub const MAX_SCANNED_TRIANGLES: usize = 4_000_000;

/// Width of the jump-angle classes the edges are gathered in, degrees.
const JUMP_BIN_DEG: f64 = 5.0;
/// Jump classes: 0..180 degrees.
const JUMP_BINS: usize = 36;
/// Direction classes of an edge on the image, one degree each from a pixel axis to the
/// diagonal (the sample grid looks the same under quarter turns and mirrors).
const DIRECTION_BINS: usize = 45;

/// The quantile the budget holds: p99.9.
const TAIL: f64 = 0.001;

/// The discontinuities of a mesh in one view: the share of the surface's pixels that
/// edges of each jump angle and image direction cross.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeCensus {
    /// Share of the surface's pixels crossed by edges of jump class `j` (degrees
    /// `(j + 0.5) * 5`) and direction class `d` (degrees `d..d + 1` from the nearer pixel
    /// axis), at `j * 45 + d`.
    pub shares: Vec<f64>,
}

impl EdgeCensus {
    /// A census with no edges.
    fn empty() -> EdgeCensus {
        EdgeCensus {
            shares: vec![0.0; JUMP_BINS * DIRECTION_BINS],
        }
    }

    /// The share of the surface's pixels any edge crosses.
    pub fn share(&self) -> f64 {
        self.shares.iter().sum()
    }

    /// Adds an edge of `len` pixels on the image at `direction` (radians from the image's
    /// x axis) across which the normal turns by `jump` degrees, as the pixels it crosses
    /// (the census then divides by the surface's pixels).
    fn add(&mut self, len: f64, direction: f64, jump: f64) {
        let quarter = direction.rem_euclid(std::f64::consts::FRAC_PI_2);
        let folded = quarter.min(std::f64::consts::FRAC_PI_2 - quarter).to_degrees();
        let d = (folded as usize).min(DIRECTION_BINS - 1);
        let j = ((jump / JUMP_BIN_DEG) as usize).min(JUMP_BINS - 1);
        // pixels a line crosses per pixel of its length
        let crossed = direction.cos().abs() + direction.sin().abs();
        self.shares[j * DIRECTION_BINS + d] += len * crossed;
    }

    /// The expected p99.9 normal error the edges cause at `n` x `n` samples, degrees
    /// (0 where they cross fewer than 0.1 % of the pixels).
    pub fn error_deg(&self, n: u32) -> f64 {
        if self.share() <= TAIL {
            return 0.0;
        }
        let table = coverage_errors(n.clamp(1, 64));
        let mut tail: Vec<(f64, f64)> = Vec::new();
        for (k, &share) in self.shares.iter().enumerate().filter(|(_, s)| **s > 0.0) {
            let jump = ((k / DIRECTION_BINS) as f64 + 0.5) * JUMP_BIN_DEG;
            let jump = jump.min(179.0).to_radians();
            let lines = &table[k % DIRECTION_BINS];
            let weight = share / lines.len() as f64;
            tail.extend(lines.iter().map(|l| {
                let err = (mean_normal_angle(l.truth, jump) - mean_normal_angle(l.sampled, jump)).abs();
                (err, weight)
            }));
        }
        tail.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut above = 0.0;
        for (err, weight) in tail {
            above += weight;
            if above > TAIL {
                return err.to_degrees();
            }
        }
        0.0
    }
}

/// The direction of `a n1 + (1 - a) n2` for unit normals `jump` radians apart, as its
/// angle from `n2`, radians.
fn mean_normal_angle(a: f64, jump: f64) -> f64 {
    (a * jump.sin()).atan2(1.0 - a + a * jump.cos())
}

/// One line of the quadrature: the share of the pixel on its positive side, exact and as
/// N x N samples see it.
#[derive(Clone, Copy, Debug)]
struct Line {
    truth: f64,
    sampled: f64,
}

/// Directions within a direction class, and offsets, of the quadrature's lines.
const SUB_DIRECTIONS: usize = 4;
const OFFSETS: usize = 64;

/// The share of the unit pixel centred on the origin where `p . normal > offset`: the
/// pixel clipped by the half-plane, its area by the shoelace formula.
fn half_plane_area(normal: DVec2, offset: f64) -> f64 {
    let square = [
        DVec2::new(-0.5, -0.5),
        DVec2::new(0.5, -0.5),
        DVec2::new(0.5, 0.5),
        DVec2::new(-0.5, 0.5),
    ];
    let mut clipped: Vec<DVec2> = Vec::with_capacity(8);
    for k in 0..4 {
        let (p, q) = (square[k], square[(k + 1) % 4]);
        let (sp, sq) = (p.dot(normal) - offset, q.dot(normal) - offset);
        if sp > 0.0 {
            clipped.push(p);
        }
        if (sp > 0.0) != (sq > 0.0) {
            clipped.push(p + (q - p) * (sp / (sp - sq)));
        }
    }
    let n = clipped.len();
    (0..n)
        .map(|k| clipped[k].perp_dot(clipped[(k + 1) % n]))
        .sum::<f64>()
        .abs()
        * 0.5
}

/// The quadrature's lines at `n` x `n` samples for each direction class, computed once
/// for each `n`.
fn coverage_errors(n: u32) -> &'static [Vec<Line>] {
    static TABLES: [OnceLock<Vec<Vec<Line>>>; 64] = [const { OnceLock::new() }; 64];
    TABLES[n as usize - 1].get_or_init(|| {
        let samples: Vec<DVec2> = (0..n * n)
            .map(|k| {
                DVec2::new(
                    ((k % n) as f64 + 0.5) / n as f64 - 0.5,
                    ((k / n) as f64 + 0.5) / n as f64 - 0.5,
                )
            })
            .collect();
        (0..DIRECTION_BINS)
            .map(|d| {
                let mut lines = Vec::with_capacity(SUB_DIRECTIONS * OFFSETS);
                for sub in 0..SUB_DIRECTIONS {
                    let along = (d as f64 + (sub as f64 + 0.5) / SUB_DIRECTIONS as f64).to_radians();
                    let normal = DVec2::new(-along.sin(), along.cos());
                    // a line of this direction crosses the pixel for offsets within its half-width
                    let half = 0.5 * (normal.x.abs() + normal.y.abs());
                    for o in 0..OFFSETS {
                        let offset = -half + (o as f64 + 0.5) * 2.0 * half / OFFSETS as f64;
                        let inside = samples.iter().filter(|p| p.dot(normal) > offset).count();
                        lines.push(Line {
                            truth: half_plane_area(normal, offset),
                            sampled: inside as f64 / samples.len() as f64,
                        });
                    }
                }
                lines
            })
            .collect()
    })
}

/// The mesh's creases, contours and open boundaries in `camera`'s view, gathered by jump
/// angle. Vertices are welded by position, so seams of UVs or normals are found as
/// edges; an edge is a crease where the two faces' normals at a shared corner differ by
/// more than [`CREASE_MIN_DEG`], a contour where one face turns toward the eye and the
/// other away, a boundary where it has one face. `None` past [`MAX_SCANNED_TRIANGLES`]:
/// not measured.
pub fn census(mesh: &Mesh, camera: &Camera) -> Option<EdgeCensus> {
    if mesh.triangles.len() > MAX_SCANNED_TRIANGLES {
        return None;
    }
    let (w, h) = (camera.width as f32, camera.height as f32);
    let pixel = |p: Vec3| camera.to_pixel(p);
    // welded vertex ids by position, to a millionth of the mesh's size (a generated
    // seam's two copies differ in the last bits)
    let (lo, hi) = mesh.bounds();
    let tolerance = f64::from((hi - lo).length()).max(f64::MIN_POSITIVE) * 1e-6;
    let mut ids = std::collections::HashMap::with_capacity(mesh.positions.len());
    let weld: Vec<u32> = mesh
        .positions
        .iter()
        .map(|p| {
            let next = ids.len() as u32;
            let key = (*p - lo).to_array().map(|c| (f64::from(c) / tolerance).round() as i64);
            *ids.entry(key).or_insert(next)
        })
        .collect();
    let mut front = vec![false; mesh.triangles.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = tri.map(|i| mesh.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]);
        front[t] = n.dot(camera.to_eye((p[0] + p[1] + p[2]) / 3.0)) > 0.0;
    }
    let nearest = NearestNormals::of(mesh, camera);
    // half-edges keyed by their welded ends, smaller first
    let mut half: Vec<(u64, u32, u8)> = Vec::with_capacity(3 * mesh.triangles.len());
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for c in 0..3u8 {
            let (a, b) = (weld[tri[c as usize] as usize], weld[tri[(c as usize + 1) % 3] as usize]);
            if a != b {
                half.push(((u64::from(a.min(b)) << 32) | u64::from(a.max(b)), t as u32, c));
            }
        }
    }
    half.sort_unstable();
    let mut census = EdgeCensus::empty();
    let corner_normal = |t: u32, at: u32| {
        let tri = mesh.triangles[t as usize];
        tri.iter()
            .find(|&&i| weld[i as usize] == at)
            .map(|&i| mesh.normals[i as usize])
            .unwrap_or(Vec3::ZERO)
    };
    for group in half.chunk_by(|a, b| a.0 == b.0) {
        let (t0, c0) = (group[0].1, group[0].2 as usize);
        let tri = mesh.triangles[t0 as usize];
        let (pa, pb) = (
            mesh.positions[tri[c0] as usize],
            mesh.positions[tri[(c0 + 1) % 3] as usize],
        );
        let (Some(a), Some(b)) = (pixel(pa), pixel(pb)) else {
            continue;
        };
        let mid = (a + b) * 0.5;
        if !((0.0..w).contains(&mid.x) && (0.0..h).contains(&mid.y)) {
            continue;
        }
        let len = f64::from(a.distance(b));
        let direction = f64::from((b - a).y.atan2((b - a).x));
        let fronts = group.iter().filter(|e| front[e.1 as usize]).count();
        if fronts == 0 {
            continue;
        }
        if group.len() != 2 || fronts == 1 {
            // the near side's normal along the edge against what shows beyond it: the
            // side of the edge where the surface seen lies behind the edge (the near
            // surface bulges toward the eye on its own side). An outer silhouette shows
            // the background, which is coverage, not a normal error.
            let face = group.iter().find(|e| front[e.1 as usize]).map_or(group[0], |e| *e);
            let tri = mesh.triangles[face.1 as usize];
            let corner = |k: usize| tri[(face.2 as usize + k) % 3] as usize;
            let across = (b - a).perp().normalize_or_zero() * nearest.beyond();
            for f in [1.0f32 / 6.0, 0.5, 5.0 / 6.0] {
                let (p0, p1) = (mesh.positions[corner(0)], mesh.positions[corner(1)]);
                let depth = (p0.lerp(p1, f) - camera.eye).dot(camera.forward);
                let at = a + (b - a) * f;
                let behind = [nearest.at(at + across), nearest.at(at - across)]
                    .into_iter()
                    .flatten()
                    .filter(|s| s.1 > depth + nearest.depth_margin)
                    .max_by(|x, y| x.1.total_cmp(&y.1));
                if let Some((behind, _)) = behind {
                    let near = mesh.normals[corner(0)]
                        .lerp(mesh.normals[corner(1)], f)
                        .normalize_or_zero();
                    let jump = f64::from(near.dot(behind).clamp(-1.0, 1.0)).acos().to_degrees();
                    census.add(len / 3.0, direction, jump);
                }
            }
            continue;
        }
        let ends = [(group[0].0 >> 32) as u32, group[0].0 as u32];
        let jump = ends
            .iter()
            .map(|&v| {
                let (n0, n1) = (corner_normal(group[0].1, v), corner_normal(group[1].1, v));
                f64::from(n0.dot(n1).clamp(-1.0, 1.0)).acos().to_degrees()
            })
            .fold(0.0, f64::max);
        if jump > CREASE_MIN_DEG {
            census.add(len, direction, jump);
        }
    }
    let per_pixel = 1.0 / nearest.covered_pixels().max(1.0);
    for s in &mut census.shares {
        *s *= per_pixel;
    }
    Some(census)
}

/// The nearest surface's interpolated normal at each pixel centre of the view (zero where
/// no triangle covers it), on a grid of at most a million cells over the image: a
/// z-buffer, to see what shows beyond a contour.
struct NearestNormals {
    scale: f32,
    width: usize,
    height: usize,
    depth: Vec<f32>,
    normal: Vec<Vec3>,
    /// How much farther than an edge a surface must be to count as behind it: a
    /// thousandth of the mesh's depth range.
    depth_margin: f32,
}

/// Where the horizontal line at `y` crosses triangle `c`: the least and greatest x of
/// its edges there, `None` when it misses.
fn row_span(c: &[glam::Vec2], y: f32) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for k in 0..3 {
        let (a, b) = (c[k], c[(k + 1) % 3]);
        if a.y == b.y {
            if a.y == y {
                lo = lo.min(a.x.min(b.x));
                hi = hi.max(a.x.max(b.x));
            }
        } else if (a.y - y) * (b.y - y) <= 0.0 {
            let x = a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Cells of the [`NearestNormals`] grid at most.
const GRID_CELLS: f64 = 1e6;

impl NearestNormals {
    fn of(mesh: &Mesh, camera: &Camera) -> NearestNormals {
        let pixels = f64::from(camera.width) * f64::from(camera.height);
        let scale = (GRID_CELLS / pixels).sqrt().min(1.0) as f32;
        let width = ((camera.width as f32 * scale).ceil() as usize).max(1);
        let height = ((camera.height as f32 * scale).ceil() as usize).max(1);
        let mut depth = vec![f32::INFINITY; width * height];
        let mut normal = vec![Vec3::ZERO; width * height];
        for tri in &mesh.triangles {
            let p = tri.map(|i| mesh.positions[i as usize]);
            let Some(c) = p
                .iter()
                .map(|&q| camera.to_pixel(q).map(|v| v * scale))
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            let area = (c[1] - c[0]).perp_dot(c[2] - c[0]);
            if !area.is_finite() || area == 0.0 {
                continue;
            }
            let z = p.map(|q| (q - camera.eye).dot(camera.forward));
            let lo = c[0].min(c[1]).min(c[2]).max(glam::Vec2::ZERO);
            let hi = c[0]
                .max(c[1])
                .max(c[2])
                .min(glam::Vec2::new(width as f32, height as f32));
            for y in (lo.y.floor() as usize)..(hi.y.ceil() as usize).min(height) {
                // the row's span between the edges it crosses, widened by a cell for
                // rounding (each cell is still tested): a sliver costs its rows, not its
                // box (a fan of 300 000 slivers took over a minute)
                let Some((xmin, xmax)) = row_span(&c, y as f32 + 0.5) else {
                    continue;
                };
                let xs = (xmin - 1.0).floor().max(lo.x.floor()) as usize;
                let xe = ((xmax + 1.0).ceil().min(hi.x.ceil()) as usize).min(width);
                for x in xs..xe {
                    let q = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    // barycentric weight of corner k: the edge opposite it, k+1 to k+2
                    let w = [0, 1, 2].map(|k| {
                        let (e0, e1) = (c[(k + 1) % 3], c[(k + 2) % 3]);
                        (e1 - e0).perp_dot(q - e0) / area
                    });
                    if w.iter().any(|&v| v < 0.0) {
                        continue;
                    }
                    let d = w[0] * z[0] + w[1] * z[1] + w[2] * z[2];
                    let cell = y * width + x;
                    if d < depth[cell] {
                        depth[cell] = d;
                        let n = (0..3).map(|k| mesh.normals[tri[k] as usize] * w[k]).sum::<Vec3>();
                        normal[cell] = n.normalize_or_zero();
                    }
                }
            }
        }
        let extent = camera.depth_extent(mesh.bounds());
        NearestNormals {
            scale,
            width,
            height,
            depth,
            normal,
            depth_margin: 1e-3 * (extent.1 - extent.0).abs(),
        }
    }

    /// Covered pixels of the image (cells scaled back to pixels).
    fn covered_pixels(&self) -> f64 {
        self.depth.iter().filter(|d| d.is_finite()).count() as f64 / f64::from(self.scale * self.scale)
    }

    /// The nearest surface's normal and depth at image point `p` (pixels), if any
    /// covers it.
    fn at(&self, p: glam::Vec2) -> Option<(Vec3, f32)> {
        let q = p * self.scale;
        if q.x < 0.0 || q.y < 0.0 || q.x as usize >= self.width || q.y as usize >= self.height {
            return None;
        }
        let cell = q.y as usize * self.width + q.x as usize;
        (self.depth[cell].is_finite()).then_some((self.normal[cell], self.depth[cell]))
    }

    /// How far beyond a contour to look for what shows behind it, pixels: past the
    /// pixels the contour crosses, and at least one and a half cells.
    fn beyond(&self) -> f32 {
        2.5f32.max(1.5 / self.scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn more_samples_or_fewer_edges_lower_the_error() {
        let census = |share: f64, jump: f64, direction_deg: f64| {
            let mut c = EdgeCensus::empty();
            c.add(share, direction_deg.to_radians(), jump);
            let crossed = direction_deg.to_radians().cos().abs() + direction_deg.to_radians().sin().abs();
            c.shares.iter_mut().for_each(|s| *s /= crossed);
            c
        };
        let c = census(0.02, 90.0, 20.0);
        let e: Vec<f64> = [1, 2, 4, 8, 16].iter().map(|&n| c.error_deg(n)).collect();
        assert!(e.windows(2).all(|w| w[1] < w[0]), "{e:?}");
        // a centre sample on a 90 degree jump: errors near half the jump at the tail
        assert!(e[0] > 30.0 && e[0] < 90.0, "{e:?}");
        assert!(census(0.02, 7.0, 20.0).error_deg(4) < c.error_deg(4));
        assert!(census(0.002, 90.0, 20.0).error_deg(4) < c.error_deg(4));
        assert_eq!(
            census(0.0009, 170.0, 20.0).error_deg(1),
            0.0,
            "edges under 0.1 % of pixels"
        );
        // a regular grid misjudges edges along its axes most
        assert!(census(0.02, 90.0, 0.5).error_deg(8) > 1.5 * census(0.02, 90.0, 30.0).error_deg(8));
        // a quarter turn or a mirror is the same edge to the grid
        assert_eq!(census(0.02, 90.0, 20.0).shares, census(0.02, 90.0, 110.0).shares);
        assert_eq!(census(0.02, 90.0, 20.0).shares, census(0.02, 90.0, -20.0).shares);
        // the exact coverage: a half, a quarter by the diagonal's corner, nothing
        let diagonal = DVec2::new(1.0, 1.0).normalize();
        assert!((half_plane_area(DVec2::X, 0.0) - 0.5).abs() < 1e-12);
        assert!((half_plane_area(diagonal, 0.0) - 0.5).abs() < 1e-12);
        assert!((half_plane_area(DVec2::X, 0.25) - 0.25).abs() < 1e-12);
        assert_eq!(half_plane_area(DVec2::X, 0.6), 0.0);
        let table = coverage_errors(3);
        assert!(table.iter().flatten().all(|l| (0.0..=1.0).contains(&l.truth)));
    }
}
