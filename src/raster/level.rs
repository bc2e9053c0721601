//! Reduced-resolution levels of a raster (docs/design.md §7): level L has one cell per
//! `2^L x 2^L` block of full-resolution cells, the mean of the block's valid cells (NaN
//! where the block has none), the rule GDAL's `average` overviews follow. A level keeps
//! the raster's extent: its cells are `width / level_width` full cells wide.

/// Side lengths of the level with `factor` full cells per level cell along each axis.
pub fn size(width: usize, height: usize, factor: usize) -> (usize, usize) {
    let f = factor.max(1);
    (width.div_ceil(f), height.div_ceil(f))
}

/// Reduces `rows` full-resolution rows of `width` cells (`cells`, row-major, holes NaN)
/// into the level rows of `out` (`width.div_ceil(f)` cells each): block means of the
/// valid cells, summed in `f64`. The last block of a row or column may be partial.
pub fn reduce_rows(cells: &[f32], width: usize, rows: usize, f: usize, out: &mut [f32]) {
    let out_w = width.div_ceil(f);
    let mut sum = vec![0.0f64; out_w];
    let mut count = vec![0u32; out_w];
    for (r, out_row) in out.chunks_mut(out_w).enumerate() {
        let first = r * f;
        if first >= rows {
            break;
        }
        sum.fill(0.0);
        count.fill(0);
        for row in cells[first * width..(first + f).min(rows) * width].chunks_exact(width) {
            for ((blk, s), n) in row.chunks(f).zip(sum.iter_mut()).zip(count.iter_mut()) {
                for &v in blk {
                    if !v.is_nan() {
                        *s += v as f64;
                        *n += 1;
                    }
                }
            }
        }
        for ((o, &s), &n) in out_row.iter_mut().zip(&sum).zip(&count) {
            *o = if n > 0 { (s / n as f64) as f32 } else { f32::NAN };
        }
    }
}

/// The level with `factor` cells per level cell of a whole raster in memory: (width,
/// height, cells).
pub fn reduce(values: &[f32], width: usize, height: usize, factor: usize) -> (usize, usize, Vec<f32>) {
    use rayon::prelude::*;
    let f = factor.max(1);
    let (w, h) = size(width, height, f);
    let mut out = vec![f32::NAN; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
        let first = r * f;
        let rows = f.min(height - first);
        reduce_rows(&values[first * width..(first + rows) * width], width, rows, f, row);
    });
    (w, h, out)
}

/// The level a scene asks for (`surface.level`, `--dem-level`): `auto` picks it from the
/// view ([`LevelChoice::Fit`]), a number fixes it (0 full resolution).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DemLevel {
    /// The coarsest level whose cells are no larger than a sample (default).
    #[default]
    Auto,
    /// This level: one cell per `2^L x 2^L` block.
    Level(u32),
}

impl std::str::FromStr for DemLevel {
    type Err = String;
    fn from_str(s: &str) -> Result<DemLevel, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(DemLevel::Auto);
        }
        match s.parse::<u32>() {
            Ok(l) if l <= MAX_LEVEL => Ok(DemLevel::Level(l)),
            _ => Err(format!("expected auto or a level 0..={MAX_LEVEL}, got {s:?}")),
        }
    }
}

/// Coarsest level drape reads (one cell per 65536² block).
pub const MAX_LEVEL: u32 = 16;

/// How a reader picks the level once it knows the raster's size.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LevelChoice {
    /// This level (clamped so at least 2 x 2 cells remain).
    Fixed(u32),
    /// The coarsest level whose cells are no larger than a sample of an image of
    /// `width_px x height_px` pixels (`height_px` 0: from the raster's aspect) that the
    /// whole raster fills, with `samples_per_px` samples per pixel along each axis (the
    /// supersampling, doubled for oblique and perspective views, whose near ground is
    /// seen larger).
    Fit {
        /// Image width, pixels.
        width_px: u32,
        /// Image height, pixels (0: from the raster's aspect).
        height_px: u32,
        /// Samples per pixel along an axis.
        samples_per_px: u32,
    },
    /// The coarsest level whose cells are no larger than a sample of the image on the
    /// raster's own grid decimated by [`grid_factor`] (`within` its argument), with
    /// `samples_per_px` samples per pixel along each axis.
    Grid {
        /// The size the decimated grid must fit (height 0: width only); `None`: the grid
        /// itself, decimated only past [`crate::camera::MAX_IMAGE_SIDE`].
        within: Option<(u32, u32)>,
        /// Samples per pixel along an axis.
        samples_per_px: u32,
    },
}

/// Full-resolution cells per output pixel (along each axis) of an image on the grid of a
/// `cells.0 x cells.1` raster: the smallest integer whose decimated grid (the cells
/// divided by it, rounded up) fits `within` (a height of 0: the width only), and every
/// side within [`crate::camera::MAX_IMAGE_SIDE`].
pub fn grid_factor(cells: (usize, usize), within: Option<(u32, u32)>) -> u32 {
    let side = crate::camera::MAX_IMAGE_SIDE as usize;
    let (w, h) = (cells.0.max(1), cells.1.max(1));
    let fit = |n: usize, m: usize| n.div_ceil(m.max(1));
    let mut f = fit(w, side).max(fit(h, side));
    if let Some((mw, mh)) = within {
        f = f.max(fit(w, mw as usize));
        if mh > 0 {
            f = f.max(fit(h, mh as usize));
        }
    }
    f.clamp(1, u32::MAX as usize) as u32
}

impl Default for LevelChoice {
    fn default() -> Self {
        LevelChoice::Fixed(0)
    }
}

/// The coarsest level whose cells are no larger than a sample, for `per_cell` samples
/// per full-resolution cell along an axis.
fn level_for_samples_per_cell(per_cell: f64) -> u32 {
    if per_cell >= 1.0 {
        0
    } else {
        ((1.0 / per_cell).log2().floor() as u32).min(MAX_LEVEL)
    }
}

impl LevelChoice {
    /// The level for a raster of `width x height` cells.
    pub fn choose(self, width: usize, height: usize) -> u32 {
        let wanted = match self {
            LevelChoice::Fixed(l) => l.min(MAX_LEVEL),
            LevelChoice::Fit {
                width_px,
                height_px,
                samples_per_px,
            } => {
                let (w, h) = (width.max(1) as f64, height.max(1) as f64);
                let iw = width_px.max(1) as f64;
                let ih = if height_px == 0 {
                    (iw * h / w).round().max(1.0)
                } else {
                    height_px as f64
                };
                // samples per cell along the axis that limits the framing
                let per_cell = (iw / w).min(ih / h) * samples_per_px.max(1) as f64;
                level_for_samples_per_cell(per_cell)
            }
            LevelChoice::Grid { within, samples_per_px } => {
                let f = grid_factor((width, height), within);
                level_for_samples_per_cell(samples_per_px.max(1) as f64 / f as f64)
            }
        };
        // keep at least 2 x 2 cells
        let mut l = wanted;
        while l > 0 && (width >> l < 2 || height >> l < 2) {
            l -= 1;
        }
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_factor_is_the_smallest_that_fits() {
        assert_eq!(grid_factor((1201, 1001), None), 1);
        // past the largest image side: the smallest factor that brings it within
        assert_eq!(grid_factor((40000, 100), None), 3);
        // a width only: ceil(1201 / 300) = 5 gives 241 x 201
        assert_eq!(grid_factor((1201, 1001), Some((300, 0))), 5);
        // both sides: the height decides
        assert_eq!(grid_factor((1201, 1001), Some((1000, 100))), 11);
        // larger than the grid: the grid itself
        assert_eq!(grid_factor((70, 53), Some((4000, 4000))), 1);
        // the level for the grid's samples: 4 cells a pixel sampled twice -> level 1
        let l = LevelChoice::Grid {
            within: Some((300, 0)),
            samples_per_px: 2,
        };
        assert_eq!(l.choose(1200, 1000), 1);
    }

    #[test]
    fn block_means_skip_holes_and_keep_partial_edges() {
        // 5 x 3, factor 2 -> 3 x 2
        let n = f32::NAN;
        let v = [
            1.0, 3.0, 5.0, 7.0, 9.0, //
            5.0, 7.0, n, n, 10.0, //
            2.0, 2.0, n, n, 4.0,
        ];
        let (w, h, out) = reduce(&v, 5, 3, 2);
        assert_eq!((w, h), (3, 2));
        assert_eq!(out[0], 4.0);
        assert_eq!(out[1], 6.0);
        assert_eq!(out[2], 9.5);
        assert_eq!(out[3], 2.0);
        assert!(out[4].is_nan());
        assert_eq!(out[5], 4.0);
        let (w1, h1, same) = reduce(&v, 5, 3, 1);
        assert_eq!(LevelChoice::Fixed(3).choose(5, 3), 0, "keeps 2 x 2 cells");
        assert_eq!((w1, h1), (5, 3));
        assert!(same.iter().zip(&v).all(|(a, b)| a == b || (a.is_nan() && b.is_nan())));
    }

    #[test]
    fn fit_picks_the_coarsest_level_no_larger_than_a_sample() {
        let fit = |w, h, ss| LevelChoice::Fit {
            width_px: w,
            height_px: h,
            samples_per_px: ss,
        };
        // 8000 cells over 1024 px: 7.8 cells a pixel -> level 2 (4 cells), not 3 (8)
        assert_eq!(fit(1024, 0, 1).choose(8000, 8000), 2);
        assert_eq!(fit(1024, 0, 2).choose(8000, 8000), 1);
        assert_eq!(fit(8000, 8000, 1).choose(8000, 8000), 0);
        assert_eq!(fit(1920, 1080, 1).choose(32768, 32768), 4);
        assert_eq!(fit(1024, 0, 1).choose(300, 200), 0);
        assert_eq!("auto".parse::<DemLevel>(), Ok(DemLevel::Auto));
        assert_eq!("3".parse::<DemLevel>(), Ok(DemLevel::Level(3)));
        assert!("17".parse::<DemLevel>().is_err() && "x".parse::<DemLevel>().is_err());
    }
}
