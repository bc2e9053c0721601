//! Regular grids over the UV square, sampled bilinearly at texel centres.
//!
//! Texel (i, j) of a `width x height` grid has its centre at
//! `uv = ((i + 0.5) / width, (j + 0.5) / height)` (docs/design.md §2); row 0 is v = 0, the
//! top of the image. Sampling clamps to the edge texels.

use glam::Vec2;

/// A row-major grid of values covering UV [0,1]².
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    /// Texels per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `width * height` texels, row 0 first.
    pub data: Vec<T>,
}

impl<T: Copy> Grid<T> {
    /// Fills the texels `known` marks false from their known 8-neighbours (`combine` of
    /// their values; `None` leaves the texel unknown), ring by ring, at most `passes`
    /// rings: the gutter a texture needs past its charts so that bilinear sampling at a
    /// chart's edge does not blend in texels that belong to nothing.
    pub fn fill_gutter(&mut self, known: &mut [bool], passes: usize, combine: impl Fn(&[T]) -> Option<T>) {
        let (w, h) = (self.width, self.height);
        let mut around: Vec<T> = Vec::with_capacity(8);
        for _ in 0..passes {
            let was = known.to_vec();
            let mut changed = false;
            for j in 0..h {
                for i in 0..w {
                    if was[j * w + i] {
                        continue;
                    }
                    around.clear();
                    for (di, dj) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                        let (x, y) = (i as isize + di, j as isize + dj);
                        if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && was[y as usize * w + x as usize]
                        {
                            around.push(self.data[y as usize * w + x as usize]);
                        }
                    }
                    if let Some(v) = combine(&around) {
                        self.data[j * w + i] = v;
                        known[j * w + i] = true;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
    }
}

/// Bilinear weights and the four texel indices around a UV position.
#[derive(Clone, Copy, Debug)]
pub struct Footprint {
    /// Indices of texels (i0,j0), (i1,j0), (i0,j1), (i1,j1) into `data`.
    pub index: [usize; 4],
    /// Matching bilinear weights, summing to 1.
    pub weight: [f32; 4],
}

/// The bilinear mean of a cell's four corner `values` (`weight` their bilinear weights)
/// over the corners marked `ok`, weights renormalised; four valid corners are summed
/// without dividing (their weights sum to 1 within an ulp), so a hole-free lookup is the
/// plain bilinear sum; `None` when no weight is left. The one rule of the CPU's
/// heightfield gradient lookups ([`crate::surface::HeightField::gradient_at_uv`], the
/// plan kernel, map tiles); data lookups ([`Footprint::valid_mean`]) and the GPU's
/// `hf_gradient_at_uv` divide always, within an ulp of it.
#[inline(always)]
pub fn valid_corner_mean<T>(values: [T; 4], ok: [bool; 4], weight: [f32; 4]) -> Option<T>
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<f32, Output = T> + std::ops::Div<f32, Output = T>,
{
    let mut sum = T::default();
    if ok == [true; 4] {
        for c in 0..4 {
            sum = sum + values[c] * weight[c];
        }
        return Some(sum);
    }
    let mut wsum = 0.0;
    for c in 0..4 {
        if ok[c] {
            sum = sum + values[c] * weight[c];
            wsum += weight[c];
        }
    }
    (wsum > 0.0).then(|| sum / wsum)
}

impl Footprint {
    /// The bilinear mean of `value(index)` over the texels with a finite value, weights
    /// renormalised; NaN where none of the four has one (drape's lookup of data with holes).
    #[inline(always)]
    pub fn valid_mean(&self, value: impl Fn(usize) -> f32) -> f32 {
        let (mut sum, mut wsum) = (0.0, 0.0);
        for k in 0..4 {
            let v = value(self.index[k]);
            if v.is_finite() {
                sum += v * self.weight[k];
                wsum += self.weight[k];
            }
        }
        if wsum > 0.0 {
            sum / wsum
        } else {
            f32::NAN
        }
    }
}

impl<T: Copy> Grid<T> {
    /// A grid filled with `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Grid {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// A grid whose texel (i, j) is `f(i, j)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                data.push(f(i, j));
            }
        }
        Grid { width, height, data }
    }

    /// Texel (i, j).
    #[inline]
    pub fn at(&self, i: usize, j: usize) -> T {
        self.data[j * self.width + i]
    }

    /// UV of texel (i, j)'s centre.
    #[inline]
    pub fn texel_uv(&self, i: usize, j: usize) -> Vec2 {
        Vec2::new(
            (i as f32 + 0.5) / self.width as f32,
            (j as f32 + 0.5) / self.height as f32,
        )
    }

    /// The four texels and bilinear weights that reconstruct the value at `uv`
    /// (clamp-to-edge addressing).
    #[inline]
    pub fn footprint(&self, uv: Vec2) -> Footprint {
        footprint(self.width, self.height, uv)
    }
}

/// One axis of the bilinear footprint: for coordinate `t` (0..1) on `n` texel-centred
/// texels (clamp to edge), the texels `(i0, i1)` either side and the weight `f` of `i1`.
#[inline(always)]
pub fn axis_taps(t: f32, n: usize) -> (usize, usize, f32) {
    let x = (t * n as f32 - 0.5).clamp(0.0, (n - 1) as f32);
    // clamped to 0..n-1 < 2^31 (NaN becomes 0): truncation is floor, without a libm call
    let i0 = x as i32 as usize;
    (i0, (i0 + 1).min(n - 1), x - i0 as f32)
}

/// Bilinear footprint of `uv` on a `width x height` texel-centred grid (clamp to edge).
#[inline(always)]
pub fn footprint(width: usize, height: usize, uv: Vec2) -> Footprint {
    let (i0, i1, fx) = axis_taps(uv.x, width);
    let (j0, j1, fy) = axis_taps(uv.y, height);
    Footprint {
        index: [j0 * width + i0, j0 * width + i1, j1 * width + i0, j1 * width + i1],
        weight: [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy],
    }
}

impl Grid<f32> {
    /// Bilinear sample at `uv`.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> f32 {
        let fp = self.footprint(uv);
        (0..4).map(|k| self.data[fp.index[k]] * fp.weight[k]).sum()
    }

    /// Bilinear sample at `uv` that ignores NaN texels (their weight is redistributed);
    /// NaN only where all four texels are NaN.
    #[inline(always)]
    pub fn sample_valid(&self, uv: Vec2) -> f32 {
        sample_valid(self.width, self.height, &self.data, uv)
    }

    /// The cell `uv` (0..1 over the cell edges) falls in: no blending, for classes.
    #[inline]
    pub fn sample_nearest(&self, uv: Vec2) -> f32 {
        let i = ((uv.x * self.width as f32) as usize).min(self.width.saturating_sub(1));
        let j = ((uv.y * self.height as f32) as usize).min(self.height.saturating_sub(1));
        self.data[j * self.width + i]
    }
}

/// [`Grid::sample_valid`] on a bare row-major `width x height` slice (inlined always:
/// a kernel compiled for AVX2 calls it per sample).
#[inline(always)]
pub fn sample_valid(width: usize, height: usize, data: &[f32], uv: Vec2) -> f32 {
    footprint(width, height, uv).valid_mean(|i| data[i])
}

impl Grid<[f32; 2]> {
    /// Bilinear sample of both components at `uv`.
    #[inline]
    pub fn sample2(&self, uv: Vec2) -> Vec2 {
        let fp = self.footprint(uv);
        let mut out = Vec2::ZERO;
        for k in 0..4 {
            let v = self.data[fp.index[k]];
            out += Vec2::new(v[0], v[1]) * fp.weight[k];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texel_centres_reproduce_texels() {
        let g = Grid::from_fn(5, 3, |i, j| (i * 10 + j) as f32);
        for j in 0..3 {
            for i in 0..5 {
                assert_eq!(g.sample(g.texel_uv(i, j)), g.at(i, j));
            }
        }
        // halfway between two texel centres
        let mid = (g.texel_uv(1, 1) + g.texel_uv(2, 1)) * 0.5;
        assert!((g.sample(mid) - 16.0).abs() < 1e-5);
        // clamped outside
        assert_eq!(g.sample(Vec2::new(-1.0, -1.0)), 0.0);
    }

    #[test]
    fn nan_texels_are_skipped() {
        let mut g = Grid::filled(2, 2, 1.0f32);
        g.data[0] = f32::NAN;
        assert_eq!(g.sample_valid(Vec2::splat(0.5)), 1.0);
        let g = Grid::filled(2, 2, f32::NAN);
        assert!(g.sample_valid(Vec2::splat(0.5)).is_nan());
    }
}
