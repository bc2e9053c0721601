//! A plan view's image on its DEM's own grid (`drape render --dem DEM -o OUT.tif`): the
//! DEM's width, height, origin, cell size and CRS, as `gdaldem` writes, or an integer
//! decimation of that grid for a smaller `--size`; the orthographic camera whose pixels
//! are that grid's, and which of its pixels lie over nodata.

use glam::Vec3;

use crate::camera::{Camera, Projection};
use crate::image::Image;
use crate::surface::HeightField;

/// A plan view's image on its DEM's own grid: pixel (i, j) is the block of `factor x
/// factor` full-resolution cells from cell (i factor, j factor), the last column and
/// row running past the DEM's edge where `factor` does not divide its cells.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemGrid {
    /// Full-resolution cells per pixel along each axis (1: the DEM's grid itself).
    pub factor: u32,
    /// Pixels (columns, rows): the DEM's cells over `factor`, rounded up.
    pub size: (u32, u32),
    /// The DEM's full-resolution cells (its window's, with `--window`).
    pub cells: (usize, usize),
    /// Geotransform of the pixels' corners in the DEM's CRS units (GDAL's six numbers):
    /// the DEM's origin and `factor` times its cell size, exactly.
    pub transform: [f64; 6],
}

impl DemGrid {
    /// The grid of `hf` (read at any level from `cells` full-resolution cells) that
    /// fits `within` ([`grid_factor`](crate::raster::level::grid_factor)); `None`
    /// without a georeference.
    pub fn of(hf: &HeightField, cells: (usize, usize), within: Option<(u32, u32)>) -> Option<DemGrid> {
        let g = hf.georef?;
        let factor = crate::raster::level::grid_factor(cells, within);
        let f = factor as usize;
        // the full-resolution cell: the file's (a level's cells are the same extent
        // over fewer cells)
        let (dx, dy) = match hf.file.as_ref().and_then(|d| d.georef) {
            Some(full) => (full.dx, full.dy),
            None => (
                g.dx * hf.width as f64 / cells.0 as f64,
                g.dy * hf.height as f64 / cells.1 as f64,
            ),
        };
        let unit = hf.geokeys.as_ref().map_or(1.0, |k| k.unit_m);
        Some(DemGrid {
            factor,
            size: (cells.0.div_ceil(f) as u32, cells.1.div_ceil(f) as u32),
            cells,
            transform: [
                g.west / unit,
                factor as f64 * dx / unit,
                0.0,
                g.north / unit,
                0.0,
                -(factor as f64 * dy / unit),
            ],
        })
    }

    /// The orthographic camera, straight down and north up, whose pixels are this grid's
    /// on `hf` (world x east, z south, the grid's north-west corner at the extent's):
    /// pixels as wide and tall as `factor` cells, so not square on a geographic DEM.
    pub fn camera(&self, hf: &HeightField) -> Camera {
        let (w0, h0) = (self.cells.0 as f64, self.cells.1 as f64);
        let extent = (hf.width as f64 * hf.dx as f64, hf.height as f64 * hf.dy as f64);
        let f = self.factor as f64;
        let pixel = (f * extent.0 / w0, f * extent.1 / h0);
        let (w, h) = (self.size.0 as f64, self.size.1 as f64);
        let centre = (-0.5 * extent.0 + 0.5 * w * pixel.0, -0.5 * extent.1 + 0.5 * h * pixel.1);
        let (lo, hi) = hf.bounds();
        let above = hi.y + (hi - lo).length() + 1.0;
        Camera::look_at(
            Vec3::new(centre.0 as f32, above, centre.1 as f32),
            Vec3::new(centre.0 as f32, lo.y.min(hi.y), centre.1 as f32),
            Vec3::NEG_Z,
            Projection::Orthographic {
                height: (h * pixel.1) as f32,
                pixel_aspect: (pixel.0 / pixel.1) as f32,
            },
            self.size.0,
            self.size.1,
        )
    }

    /// True when the DEM cell under pixel `(px, py)`'s centre (of `hf`, the level read)
    /// is nodata: that pixel is written transparent, as `gdaldem` writes nodata there,
    /// though the terrain's triangles around a lone hole reach into its pixel.
    pub fn hole_at(&self, hf: &HeightField, px: u32, py: u32) -> bool {
        let f = self.factor as f64;
        let at = |p: u32, cells: usize, side: usize| -> usize {
            let c = (p as f64 + 0.5) * f * side as f64 / cells as f64;
            (c as usize).min(side.saturating_sub(1))
        };
        let (i, j) = (at(px, self.cells.0, hf.width), at(py, self.cells.1, hf.height));
        !hf.elevation.get(j * hf.width + i).is_some_and(|z| z.is_finite())
    }

    /// Clears to transparent (all bytes 0) the 8-bit RGBA pixels over nodata cells in
    /// `rows`, whole image rows from row `first`.
    pub fn clear_holes_rgba8(&self, hf: &HeightField, first: u32, rows: &mut [u8]) {
        let w = self.size.0 as usize;
        for (r, row) in rows.chunks_mut(w * 4).enumerate() {
            for (x, px) in row.chunks_mut(4).enumerate() {
                if self.hole_at(hf, x as u32, first + r as u32) {
                    px.fill(0);
                }
            }
        }
    }

    /// [`DemGrid::clear_holes_rgba8`] for a rendered image (coverage 0, values 0).
    pub fn clear_holes(&self, hf: &HeightField, image: &mut Image) {
        let w = image.width as usize;
        for (k, p) in image.pixels.iter_mut().enumerate() {
            if self.hole_at(hf, (k % w) as u32, (k / w) as u32) {
                *p = glam::Vec4::ZERO;
            }
        }
    }

    /// What the output is, for the line a render prints: "the DEM's grid", or "the
    /// DEM's grid decimated by 3 (a pixel per 3 x 3 of its 1201 x 1001 cells)".
    pub fn describe(&self) -> String {
        match self.factor {
            1 => "the DEM's grid".to_string(),
            f => format!(
                "the DEM's grid decimated by {f} (a pixel per {f} x {f} of its {} x {} cells)",
                self.cells.0, self.cells.1
            ),
        }
    }
}
