//! DEM rasters as terrain: metres, east +X, north -Z, elevation +Y (docs/design.md §2).

use glam::{Vec2, Vec3, Vec4};

use super::mesh::Mesh;
use rayon::prelude::*;

use crate::grid::footprint;
use crate::raster::{GeoRef, Raster};

/// The file a DEM came from, as its CRS needs it.
#[derive(Clone, Debug, Default)]
pub struct DemFile {
    /// The DEM's file, named in messages about its CRS.
    pub path: std::path::PathBuf,
    /// The WKT of its `.prj` sidecar, when it has one.
    pub prj: Option<String>,
    /// The whole file's full-resolution cells (columns, rows), whatever level and window
    /// this heightfield holds.
    pub cells: (usize, usize),
    /// The whole file's full-resolution georeference, when it has one.
    pub georef: Option<crate::raster::GeoRef>,
    /// A full-resolution cell's size (east-west, north-south), metres, as the loader
    /// measured it (0 until a loader sets it).
    pub cell_m: (f64, f64),
}

/// A DEM on a regular grid of cell centres. Holes (nodata) are NaN.
#[derive(Clone, Debug)]
pub struct HeightField {
    /// Columns.
    pub width: usize,
    /// Rows (row 0 north).
    pub height: usize,
    /// True elevations, metres (before exaggeration), NaN in holes.
    pub elevation: Vec<f32>,
    /// Cell size east-west, metres.
    pub dx: f32,
    /// Cell size north-south, metres.
    pub dy: f32,
    /// Vertical exaggeration applied to geometry and shading normals (not to derived data).
    pub exaggeration: f32,
    /// The raster's georeference, if any.
    pub georef: Option<GeoRef>,
    /// The raster's CRS keys (GeoTIFF and SRTM sources), for georeferenced outputs.
    pub geokeys: Option<crate::raster::GeoKeys>,
    /// The file it was read from and its `.prj`, for its CRS (boxed: most heightfields
    /// are moved around more often than this is read).
    pub file: Option<Box<DemFile>>,
    /// Per-cell true-elevation gradient (dz/dX, dz/dZ), NaN in holes: computed on first
    /// use ([`HeightField::gradients`]) by whatever needs every cell's (data fields, the
    /// tracer's shading, the GPU); the plan kernel computes the rows it needs instead.
    gradients: std::sync::OnceLock<Vec<[f32; 2]>>,
    /// Lowest and highest valid elevation, metres (`None` without a valid cell).
    z_range: Option<(f32, f32)>,
    /// Number of valid cells.
    valid_cells: usize,
}

/// Vertex stride that keeps the longer side of the vertex grid at or under `max_side`.
pub fn stride_for(width: usize, height: usize, max_side: usize) -> usize {
    let long = width.max(height).saturating_sub(1).max(1);
    long.div_ceil(max_side.saturating_sub(1).max(1)).max(1)
}

/// Lowest and highest finite value of `row` and how many are finite, in lanes the
/// compiler vectorises (min and max do not depend on the order).
fn finite_range(row: &[f32]) -> (f32, f32, usize) {
    const L: usize = 8;
    let (mut lo, mut hi, mut n) = ([f32::INFINITY; L], [f32::NEG_INFINITY; L], [0u32; L]);
    let chunks = row.chunks_exact(L);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..L {
            // non-finite values become NaN, which min and max pass over
            let ok = c[k].is_finite();
            let z = if ok { c[k] } else { f32::NAN };
            lo[k] = lo[k].min(z);
            hi[k] = hi[k].max(z);
            n[k] += ok as u32;
        }
    }
    let mut out = (f32::INFINITY, f32::NEG_INFINITY, 0usize);
    for k in 0..L {
        out = (out.0.min(lo[k]), out.1.max(hi[k]), out.2 + n[k] as usize);
    }
    for &z in rest.iter().filter(|z| z.is_finite()) {
        out = (out.0.min(z), out.1.max(z), out.2 + 1);
    }
    out
}

impl HeightField {
    /// A heightfield of `width x height` cells of `dx x dy` metres (row 0 north), its
    /// elevation range and valid cells counted (the gradients wait for their first use).
    pub fn new(
        width: usize,
        height: usize,
        elevation: Vec<f32>,
        dx: f32,
        dy: f32,
        exaggeration: f32,
        georef: Option<GeoRef>,
    ) -> HeightField {
        let (lo, hi, valid) = elevation.par_chunks(width.max(1)).map(finite_range).reduce(
            || (f32::INFINITY, f32::NEG_INFINITY, 0),
            |a, b| (a.0.min(b.0), a.1.max(b.1), a.2 + b.2),
        );
        HeightField {
            width,
            height,
            elevation,
            dx,
            dy,
            exaggeration,
            georef,
            geokeys: None,
            file: None,
            gradients: std::sync::OnceLock::new(),
            z_range: (valid > 0).then_some((lo, hi)),
            valid_cells: valid,
        }
    }

    /// Every cell's true-elevation gradient (dz/dX, dz/dZ), NaN in holes, row-major:
    /// computed on the first call (in parallel by rows), then kept.
    pub fn gradients(&self) -> &[[f32; 2]] {
        self.gradients.get_or_init(|| {
            // zeroed (calloc: no serial fill); every cell is written by `gradient_row`
            let mut g = vec![[0.0f32; 2]; self.width * self.height];
            g.par_chunks_mut(self.width.max(1))
                .enumerate()
                .for_each(|(j, row)| self.gradient_row(j, row));
            g
        })
    }

    /// Computes every cell's gradient now ([`HeightField::gradients`]) when something is
    /// about to read the bilinear gradient at `points` points (four cells each) and that
    /// is at least as many cells as the DEM has; fewer reads compute each cell's where it
    /// is read ([`HeightField::gradient`]), and the grid is never built.
    pub fn prepare_gradients_for(&self, points: usize) {
        if points.saturating_mul(4) >= self.width * self.height {
            let _ = self.gradients();
        }
    }

    /// The gradients when [`HeightField::gradients`] has computed them already.
    pub fn gradients_if_computed(&self) -> Option<&[[f32; 2]]> {
        self.gradients.get().map(|g| &g[..])
    }

    /// A heightfield from a raster with cell size `(dx, dy)` in metres.
    pub fn from_raster(r: Raster, dx: f64, dy: f64, exaggeration: f64) -> HeightField {
        let mut hf = HeightField::new(
            r.width,
            r.height,
            r.values,
            dx as f32,
            dy as f32,
            exaggeration as f32,
            r.georef,
        );
        hf.geokeys = r.geokeys;
        hf.file = Some(Box::new(DemFile {
            path: std::path::PathBuf::new(),
            prj: r.prj,
            cells: r.file_size,
            georef: r.file_georef,
            cell_m: (0.0, 0.0),
        }));
        hf
    }

    /// World size of the raster's cell-edge extent (metres east-west, north-south): the
    /// world length per unit of u and v.
    pub fn extent(&self) -> Vec2 {
        Vec2::new(self.width as f32 * self.dx, self.height as f32 * self.dy)
    }

    /// World bounds (min, max) of the valid cell centres, metres (the elevation range is
    /// computed once, by [`HeightField::new`]).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (lo, hi) = self.z_range.unwrap_or((f32::INFINITY, f32::NEG_INFINITY));
        let a = self.position(0, 0);
        let b = self.position(self.width - 1, self.height - 1);
        let e = self.exaggeration;
        (Vec3::new(a.x, lo * e, a.z), Vec3::new(b.x, hi * e, b.z))
    }

    /// Lowest and highest valid elevation, metres (before exaggeration).
    pub fn z_range(&self) -> Option<(f32, f32)> {
        self.z_range
    }

    /// Number of valid (finite) cells.
    pub fn valid_cells(&self) -> usize {
        self.valid_cells
    }

    /// Row `j` of [`HeightField::gradients`] into `out` (NaN in holes), computed: interior
    /// cells with four valid neighbours take the central differences directly, the rest go
    /// through the general rule.
    pub fn gradient_row(&self, j: usize, out: &mut [[f32; 2]]) {
        let w = self.width;
        let z = &self.elevation[j * w..(j + 1) * w];
        let up = (j > 0).then(|| &self.elevation[(j - 1) * w..j * w]);
        let down = (j + 1 < self.height).then(|| &self.elevation[(j + 1) * w..(j + 2) * w]);
        let (dx2, dy2) = (2.0 * self.dx, 2.0 * self.dy);
        for i in 0..w {
            let z0 = z[i];
            if !z0.is_finite() {
                out[i] = [f32::NAN; 2];
                continue;
            }
            if let (Some(u), Some(d), true) = (up, down, i > 0 && i + 1 < w) {
                let (l, r, a, b) = (z[i - 1], z[i + 1], u[i], d[i]);
                if l.is_finite() && r.is_finite() && a.is_finite() && b.is_finite() {
                    out[i] = [(r - l) / dx2, (b - a) / dy2];
                    continue;
                }
            }
            out[i] = self.compute_gradient(i, j).map_or([f32::NAN; 2], |v| v.to_array());
        }
    }

    /// Elevation of cell (i, j), metres (NaN in holes).
    #[inline]
    pub fn z(&self, i: usize, j: usize) -> f32 {
        self.elevation[j * self.width + i]
    }

    /// World position of cell (i, j)'s centre, with the grid centred on the origin.
    #[inline]
    pub fn position(&self, i: usize, j: usize) -> Vec3 {
        Vec3::new(
            (i as f32 + 0.5) * self.dx - 0.5 * self.width as f32 * self.dx,
            self.z(i, j) * self.exaggeration,
            (j as f32 + 0.5) * self.dy - 0.5 * self.height as f32 * self.dy,
        )
    }

    /// True-elevation gradient at cell (i, j): (dz/dX east, dz/dZ south), by central
    /// differences, one-sided next to holes and edges, zero along an axis with no valid
    /// neighbour. `None` in a hole. Read from [`HeightField::gradients`] when something
    /// has computed them, else computed here (the same value), so reading a few cells'
    /// gradients (data maps at their own resolution, a tracer's hits, mesh vertices)
    /// never builds the grid of every cell's.
    #[inline]
    pub fn gradient(&self, i: usize, j: usize) -> Option<Vec2> {
        match self.gradients_if_computed() {
            Some(g) => {
                let g = g[j * self.width + i];
                (!g[0].is_nan()).then(|| Vec2::from(g))
            }
            None => self.compute_gradient(i, j),
        }
    }

    fn compute_gradient(&self, i: usize, j: usize) -> Option<Vec2> {
        let z0 = self.z(i, j);
        if !z0.is_finite() {
            return None;
        }
        let diff = |lo: Option<f32>, hi: Option<f32>, step: f32| -> f32 {
            match (lo.filter(|v| v.is_finite()), hi.filter(|v| v.is_finite())) {
                (Some(a), Some(b)) => (b - a) / (2.0 * step),
                (Some(a), None) => (z0 - a) / step,
                (None, Some(b)) => (b - z0) / step,
                (None, None) => 0.0,
            }
        };
        let left = (i > 0).then(|| self.z(i - 1, j));
        let right = (i + 1 < self.width).then(|| self.z(i + 1, j));
        let up = (j > 0).then(|| self.z(i, j - 1));
        let down = (j + 1 < self.height).then(|| self.z(i, j + 1));
        Some(Vec2::new(diff(left, right, self.dx), diff(up, down, self.dy)))
    }

    /// Unit geometric normal at cell (i, j) (exaggeration applied); `None` in a hole.
    pub fn normal(&self, i: usize, j: usize) -> Option<Vec3> {
        self.gradient(i, j).map(|g| self.normal_from_gradient(g))
    }

    #[inline]
    fn normal_from_gradient(&self, g: Vec2) -> Vec3 {
        let e = self.exaggeration;
        Vec3::new(-e * g.x, 1.0, -e * g.y).normalize()
    }

    /// Bilinear gradient at UV `uv` from the valid cells around it (their weights
    /// renormalised where some are holes).
    pub fn gradient_at_uv(&self, uv: Vec2) -> Option<Vec2> {
        let fp = footprint(self.width, self.height, uv);
        let g = fp.index.map(|idx| self.gradient(idx % self.width, idx / self.width));
        crate::grid::valid_corner_mean(g.map(Option::unwrap_or_default), g.map(|g| g.is_some()), fp.weight)
    }

    /// Unit shading normal at `uv`, from the full-resolution grid (bilinear gradients).
    #[inline]
    pub fn normal_at_uv(&self, uv: Vec2) -> Option<Vec3> {
        self.gradient_at_uv(uv).map(|g| self.normal_from_gradient(g))
    }

    /// Bilinear true elevation at `uv` from valid cells (NaN where all four are holes).
    pub fn elevation_at_uv(&self, uv: Vec2) -> f32 {
        crate::grid::sample_valid(self.width, self.height, &self.elevation, uv)
    }

    /// True when some 2 x 2 block of cells has at least three valid corners: the terrain
    /// has at least one triangle.
    pub fn has_triangle(&self) -> bool {
        let ok = |i: usize, j: usize| self.z(i, j).is_finite() as u8;
        (0..self.height.saturating_sub(1)).into_par_iter().any(|j| {
            (0..self.width.saturating_sub(1)).any(|i| ok(i, j) + ok(i + 1, j) + ok(i, j + 1) + ok(i + 1, j + 1) >= 3)
        })
    }

    /// The terrain mesh with one vertex per `stride` cells (plus the last row and column):
    /// vertices at cell centres, UV per docs/design.md §2, normals from the full grid, analytic
    /// tangents. Triangles touching a hole are dropped (a quad with three valid corners
    /// keeps one triangle).
    pub fn to_mesh(&self, stride: usize) -> Mesh {
        let stride = stride.max(1);
        let axis = |n: usize| -> Vec<usize> {
            let mut v: Vec<usize> = (0..n).step_by(stride).collect();
            if *v.last().unwrap() != n - 1 {
                v.push(n - 1);
            }
            v
        };
        let xs = axis(self.width);
        let ys = axis(self.height);
        let mut mesh = Mesh::default();
        let mut index = vec![u32::MAX; xs.len() * ys.len()];
        for (jj, &j) in ys.iter().enumerate() {
            for (ii, &i) in xs.iter().enumerate() {
                if let Some(n) = self.normal(i, j) {
                    index[jj * xs.len() + ii] = mesh.positions.len() as u32;
                    mesh.positions.push(self.position(i, j));
                    mesh.normals.push(n);
                    mesh.uvs.push(Vec2::new(
                        (i as f32 + 0.5) / self.width as f32,
                        (j as f32 + 0.5) / self.height as f32,
                    ));
                    let t = super::Frame::for_heightfield_normal(n).t;
                    mesh.tangents.push(Vec4::new(t.x, t.y, t.z, 1.0));
                }
            }
        }
        let nx = xs.len();
        for jj in 0..ys.len() - 1 {
            for ii in 0..nx - 1 {
                let a = index[jj * nx + ii];
                let b = index[jj * nx + ii + 1];
                let c = index[(jj + 1) * nx + ii];
                let d = index[(jj + 1) * nx + ii + 1];
                let valid = |v: u32| v != u32::MAX;
                match (valid(a), valid(b), valid(c), valid(d)) {
                    (true, true, true, true) => {
                        mesh.triangles.push([a, c, b]);
                        mesh.triangles.push([b, c, d]);
                    }
                    (false, true, true, true) => mesh.triangles.push([b, c, d]),
                    (true, false, true, true) => mesh.triangles.push([a, c, d]),
                    (true, true, false, true) => mesh.triangles.push([a, d, b]),
                    (true, true, true, false) => mesh.triangles.push([a, c, b]),
                    _ => {}
                }
            }
        }
        mesh
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> HeightField {
        let mut e = Vec::new();
        for j in 0..h {
            for i in 0..w {
                e.push(f(i, j));
            }
        }
        HeightField::new(w, h, e, 2.0, 3.0, 1.0, None)
    }

    #[test]
    fn flat_grid_faces_up_with_north_bitangent() {
        let hf = plane(4, 3, |_, _| 5.0);
        let mesh = hf.to_mesh(1);
        assert_eq!(mesh.positions.len(), 12);
        assert_eq!(mesh.triangles.len(), 2 * 3 * 2);
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            let n = (b - a).cross(c - a).normalize();
            assert!((n - Vec3::Y).length() < 1e-6, "winding gives {n}");
        }
        let f = super::super::Frame::for_heightfield_normal(Vec3::Y);
        assert_eq!(f.t, Vec3::X);
        assert_eq!(f.b, Vec3::NEG_Z); // north, up the image
                                      // row 0 is north (smallest z), column 0 west
        assert!(mesh.positions[0].z < mesh.positions[4].z);
        assert!(mesh.positions[0].x < mesh.positions[1].x);
        assert_eq!(mesh.uvs[0], Vec2::new(0.125, 1.0 / 6.0));
    }

    #[test]
    fn slope_normal_tilts_away_from_uphill() {
        // rises 1 m per 2 m cell to the east: dz/dX = 0.5
        let hf = plane(5, 5, |i, _| i as f32);
        let g = hf.gradient(2, 2).unwrap();
        assert!((g - Vec2::new(0.5, 0.0)).length() < 1e-6);
        let n = hf.normal(2, 2).unwrap();
        assert!(n.x < 0.0 && n.y > 0.0);
        let f = super::super::Frame::for_heightfield_normal(n);
        assert!(f.t.dot(n).abs() < 1e-6 && f.b.dot(n).abs() < 1e-6);
        assert!(f.t.y > 0.0, "T climbs with the terrain");
    }

    #[test]
    fn holes_drop_triangles_and_strides_keep_edges() {
        let hf = plane(6, 6, |i, j| if i == 2 && j == 2 { f32::NAN } else { 1.0 });
        let full = hf.to_mesh(1);
        assert_eq!(full.positions.len(), 35);
        // the 4 quads around the hole keep one triangle each instead of two
        assert_eq!(full.triangles.len(), 2 * 25 - 4);
        let coarse = hf.to_mesh(2);
        // columns 0, 2, 4, 5 and rows likewise
        assert_eq!(coarse.positions.len(), 16 - 1);
        assert_eq!(stride_for(8000, 8000, 1024), 8);
        assert_eq!(stride_for(403, 344, 1024), 1);
    }
}
