//! Where a data raster's cells lie on a DEM: each surface UV carried to the raster's UV,
//! through the two georeferences and, when their CRSs differ, a reprojection
//! (docs/design.md §17).
//!
//! The reprojection has a cheaper and a more exact variant, measured against each other
//! in `tests/reproject.rs`: [`WarpMethod::Exact`] projects every texel; the default
//! [`WarpMethod::Lattice`] projects the nodes of a lattice over the surface and
//! interpolates between them bilinearly, refining the lattice until its error at every
//! lattice cell's centre is within [`LATTICE_TOLERANCE_CELLS`] of the raster's cells (as
//! gdalwarp's approximate transformer does with its error threshold).

use glam::{DVec2, Vec2};
use rayon::prelude::*;

use super::crs::CrsTransform;
use super::GeoRef;

crate::named_enum! {
    /// How a raster's cells are interpolated (`resample`).
    pub enum Resample ("resampling", default Bilinear) {
        /// Bilinear between the four nearest cells with data (continuous data).
        Bilinear = "bilinear",
        /// The nearest cell (categorical data: classes are never blended).
        Nearest = "nearest",
    }
}

crate::named_enum! {
    /// How surface points are carried into another CRS (`warp`).
    pub enum WarpMethod ("warp method", default Lattice) {
        /// Exact at a lattice's nodes, bilinear between them (the default).
        Lattice = "lattice",
        /// Exact at every texel.
        Exact = "exact",
    }
}

/// Largest position error the lattice may make, in raster cells.
pub const LATTICE_TOLERANCE_CELLS: f64 = 0.01;

/// Coarsest lattice tried (cells per side) and finest allowed.
const LATTICE_SIDES: (usize, usize) = (8, 1024);

/// One side of a placement: a raster's georeference and size, and the factor from its
/// georeference's units to its CRS's own (1, or 1/0.3048 for a foot CRS whose GeoTIFF
/// georeference drape holds in metres).
#[derive(Clone, Copy, Debug)]
pub struct Side {
    /// The georeference.
    pub georef: GeoRef,
    /// Columns and rows.
    pub size: (usize, usize),
    /// CRS units per georeference unit.
    pub to_native: f64,
}

impl Side {
    /// CRS coordinates (native units) of fractional UV `uv`.
    fn crs_at(&self, uv: DVec2) -> (f64, f64) {
        let (x, y) = self.georef.uv_to_crs(uv.x, uv.y, self.size.0, self.size.1);
        (x * self.to_native, y * self.to_native)
    }

    /// Fractional UV of CRS point `(x, y)` (native units).
    fn uv_at(&self, x: f64, y: f64) -> DVec2 {
        let (u, v) = self
            .georef
            .crs_to_uv(x / self.to_native, y / self.to_native, self.size.0, self.size.1);
        DVec2::new(u, v)
    }
}

/// Surface UV to raster UV through a reprojection, exact at every point.
#[derive(Clone, Debug)]
pub struct ExactWarp {
    /// The surface's side.
    pub surface: Side,
    /// The raster's side.
    pub raster: Side,
    /// Surface CRS to raster CRS.
    pub transform: CrsTransform,
}

impl ExactWarp {
    /// The raster UV of surface UV `uv`, `None` outside the projection's domain.
    pub fn raster_uv(&self, uv: DVec2) -> Option<DVec2> {
        let (x, y) = self.surface.crs_at(uv);
        let (x, y) = self.transform.apply(x, y)?;
        Some(self.raster.uv_at(x, y))
    }
}

/// Exact raster UVs at the nodes of a regular lattice over the surface's UV square.
#[derive(Clone, Debug)]
pub struct WarpLattice {
    /// Lattice cells per side.
    pub side: usize,
    /// (side + 1)^2 raster UVs, row-major, NaN outside the projection's domain.
    nodes: Vec<DVec2>,
    /// The largest error measured at the lattice cells' centres, raster cells.
    pub max_error_cells: f64,
}

impl WarpLattice {
    /// The finest lattice needed for `exact`: sides doubled from 8 until the error at
    /// every cell's centre is within [`LATTICE_TOLERANCE_CELLS`] (or 1024 cells).
    pub fn build(exact: &ExactWarp) -> WarpLattice {
        let cells = DVec2::new(exact.raster.size.0 as f64, exact.raster.size.1 as f64);
        let mut side = LATTICE_SIDES.0;
        loop {
            let n = side + 1;
            let nodes: Vec<DVec2> = (0..n * n)
                .into_par_iter()
                .map(|k| {
                    let uv = DVec2::new((k % n) as f64, (k / n) as f64) / side as f64;
                    exact.raster_uv(uv).unwrap_or(DVec2::NAN)
                })
                .collect();
            let mut lattice = WarpLattice {
                side,
                nodes,
                max_error_cells: 0.0,
            };
            let err = (0..side * side)
                .into_par_iter()
                .map(|k| {
                    let uv = (DVec2::new((k % side) as f64, (k / side) as f64) + 0.5) / side as f64;
                    match (exact.raster_uv(uv), lattice.raster_uv(uv)) {
                        (Some(a), Some(b)) => ((a - b) * cells).abs().max_element(),
                        (None, None) => 0.0,
                        _ => f64::INFINITY,
                    }
                })
                .reduce(|| 0.0, f64::max);
            lattice.max_error_cells = err;
            if err <= LATTICE_TOLERANCE_CELLS || side >= LATTICE_SIDES.1 {
                return lattice;
            }
            side *= 2;
        }
    }

    /// The raster UV of surface UV `uv`, interpolated; `None` where a node has none.
    pub fn raster_uv(&self, uv: DVec2) -> Option<DVec2> {
        let s = self.side as f64;
        let p = (uv * s).clamp(DVec2::ZERO, DVec2::splat(s));
        let (i, j) = ((p.x as usize).min(self.side - 1), (p.y as usize).min(self.side - 1));
        let (fx, fy) = (p.x - i as f64, p.y - j as f64);
        let n = self.side + 1;
        let at = |a: usize, b: usize| self.nodes[b * n + a];
        let v = at(i, j) * ((1.0 - fx) * (1.0 - fy))
            + at(i + 1, j) * (fx * (1.0 - fy))
            + at(i, j + 1) * ((1.0 - fx) * fy)
            + at(i + 1, j + 1) * (fx * fy);
        v.is_finite().then_some(v)
    }
}

/// How surface UV becomes raster UV.
#[derive(Clone, Debug)]
pub enum Placement {
    /// The raster stretched over the surface's UV square (meshes; rasters without a
    /// georeference).
    Uv,
    /// The same CRS: raster UV = offset + scale * surface UV.
    Affine {
        /// Raster UV of surface UV (0, 0).
        offset: DVec2,
        /// Raster UV per surface UV.
        scale: DVec2,
    },
    /// Another CRS, interpolated on a lattice.
    Lattice(Box<WarpLattice>),
    /// Another CRS, exact at every point.
    Exact(Box<ExactWarp>),
}

impl Placement {
    /// The affine placement between two georeferences in one CRS.
    pub fn affine(surface: &Side, raster: &Side) -> Placement {
        let o = raster.uv_at_same_units(surface, DVec2::ZERO);
        let one = raster.uv_at_same_units(surface, DVec2::ONE);
        Placement::Affine {
            offset: o,
            scale: one - o,
        }
    }

    /// The raster UV of surface UV `uv` (NaN where there is none).
    #[inline]
    pub fn raster_uv(&self, uv: Vec2) -> Vec2 {
        let uvd = uv.as_dvec2();
        let r = match self {
            Placement::Uv => return uv,
            Placement::Affine { offset, scale } => Some(*offset + *scale * uvd),
            Placement::Lattice(l) => l.raster_uv(uvd),
            Placement::Exact(e) => e.raster_uv(uvd),
        };
        r.map_or(Vec2::NAN, |r| r.as_vec2())
    }

    /// The fraction of `n x n` surface points that land on the raster's extent.
    pub fn overlap(&self, n: usize) -> f64 {
        let inside = (0..n * n)
            .into_par_iter()
            .filter(|k| {
                let uv = (Vec2::new((k % n) as f32, (k / n) as f32) + 0.5) / n as f32;
                let r = self.raster_uv(uv);
                (0.0..=1.0).contains(&r.x) && (0.0..=1.0).contains(&r.y)
            })
            .count();
        inside as f64 / (n * n) as f64
    }

    /// A line for `-v` saying how the raster is placed.
    pub fn describe(&self) -> String {
        match self {
            Placement::Uv => "stretched over the surface's UV".into(),
            Placement::Affine { .. } => "placed by georeference (one CRS)".into(),
            Placement::Lattice(l) => format!(
                "reprojected on a {0} x {0} lattice, at most {1:.4} cells off the exact transform",
                l.side, l.max_error_cells
            ),
            Placement::Exact(_) => "reprojected exactly at every texel".into(),
        }
    }
}

impl Side {
    /// Raster UV of surface UV `uv` when both sides' georeferences are in one CRS.
    fn uv_at_same_units(&self, surface: &Side, uv: DVec2) -> DVec2 {
        let (x, y) = surface.crs_at(uv);
        self.uv_at(x, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::crs::Crs;

    fn side(west: f64, north: f64, d: f64, n: usize, geographic: bool) -> Side {
        Side {
            georef: GeoRef {
                west,
                north,
                dx: d,
                dy: d,
                geographic,
                ground_scale: 1.0,
            },
            size: (n, n),
            to_native: 1.0,
        }
    }

    #[test]
    fn lattice_stays_within_its_tolerance_of_the_exact_transform() {
        // a 30 km UTM square at 45 N over a geographic raster of 0.001 degree cells
        let surface = side(470_000.0, 5_000_000.0, 30.0, 1000, false);
        let raster = side(14.5, 45.2, 0.001, 600, true);
        let exact = ExactWarp {
            surface,
            raster,
            transform: CrsTransform::new(&Crs::from_epsg(32633).unwrap(), &Crs::from_epsg(4326).unwrap()),
        };
        let lattice = WarpLattice::build(&exact);
        assert!(
            lattice.max_error_cells <= LATTICE_TOLERANCE_CELLS,
            "{}",
            lattice.max_error_cells
        );
        let mut worst = 0.0f64;
        for k in 0..997 {
            let uv = DVec2::new((k as f64 * 0.618).fract(), (k as f64 * 0.377).fract());
            let d = (exact.raster_uv(uv).unwrap() - lattice.raster_uv(uv).unwrap()) * 600.0;
            worst = worst.max(d.abs().max_element());
        }
        // between the centres the error is of the same order (bilinear error is largest
        // at a cell's centre for a smooth map)
        assert!(worst <= 2.0 * LATTICE_TOLERANCE_CELLS, "{worst}");
    }

    #[test]
    fn affine_placement_maps_corners() {
        let s = side(0.0, 100.0, 1.0, 100, false);
        let r = side(50.0, 100.0, 2.0, 50, false);
        let p = Placement::affine(&s, &r);
        let a = p.raster_uv(Vec2::new(0.5, 0.0));
        assert!((a - Vec2::new(0.0, 0.0)).length() < 1e-6, "{a}");
        assert!((p.overlap(10) - 0.5).abs() < 1e-9);
    }
}
