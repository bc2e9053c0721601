//! What a render produces, shared by both renderers: the [`Image`], what it holds per
//! pixel ([`Aov`]), the [`RenderOptions`], where a pixel's samples lie
//! ([`sample_position`]) and the one supersample resolve ([`SampleSum`]) —
//! docs/design.md §7.

use glam::{Vec2, Vec3, Vec4};

crate::named_enum! {
    /// What the renderer writes per pixel (`output.aov`, `--aov`).
    pub enum Aov ("aov", default Shading) {
        /// Linear Phong radiance.
        Shading = "shading",
        /// World-space unit shading normal (EXR: raw x, y, z; PNG: 0.5 n + 0.5).
        Normal = "normal",
    }
}

/// A rendered image: linear RGBA, premultiplied by coverage (alpha 0 = background).
#[derive(Clone, Debug)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major pixels, row 0 at the top.
    pub pixels: Vec<Vec4>,
}

/// Options of one render.
#[derive(Clone, Copy, Debug)]
pub struct RenderOptions {
    /// Sub-pixel samples per axis (1 = pixel centres only); with `refine`, the samples
    /// of pixels the surface covers only in part.
    pub supersample: u32,
    /// What to write.
    pub aov: Aov,
    /// Samples decided per pixel by a measured error ([`Refine`]) instead of `supersample`
    /// everywhere, where the renderer can (the plan kernel); `None`: `supersample`².
    pub refine: Option<Refine>,
}

/// Per-pixel refinement from a measured error (docs/design.md §15): every pixel is shaded
/// at its centre and its four corners (corners shared with its neighbours: two samples a
/// pixel); a third of the angle between the centre's normal and the corners' mean
/// estimates the error of the centre alone (the midpoint rule errs `h² Δn / 24`, the
/// corners `h² Δn / 8`). A pixel whose estimate is within `tolerance_deg` is resolved as
/// `(2 centre + corners) / 3`, which cancels that error; any other pixel is shaded again
/// at `n x n` stratified samples, `n` the fewest whose estimated error `E / n²` is within
/// half the tolerance (at most `max_samples`); pixels the surface covers in part take
/// `supersample` x `supersample`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refine {
    /// The p99.9 normal error a pixel may keep from its sampling, degrees.
    pub tolerance_deg: f32,
    /// Most samples a refined pixel takes per axis.
    pub max_samples: u32,
}

impl Refine {
    /// Samples per axis for a pixel whose centre's estimated error is `estimate_deg`: the
    /// fewest `n` (2 at least) with `estimate / n²` within half the tolerance.
    pub fn samples_for(&self, estimate_deg: f32) -> u32 {
        let most = self.max_samples.max(2);
        let n = (2.0 * estimate_deg / self.tolerance_deg.max(1e-6)).sqrt().ceil();
        if n.is_nan() {
            return most;
        }
        (n.clamp(2.0, most as f32)) as u32
    }
}

crate::named_enum! {
    /// How the CPU renders a DEM (`--dem-renderer`).
    pub enum DemRenderer ("DEM renderer", default Auto) {
        /// The heightfield itself: the plan kernel for plan views, the heightfield tracer
        /// for every other view.
        Auto = "auto",
        /// The heightfield tracer for every view, plan views included (to compare).
        Tracer = "tracer",
        /// The terrain mesh through the BVH ray caster (to time and compare).
        Triangles = "triangles",
    }
}

/// Image-plane position (pixels, origin at the top-left corner) of sample `(sx, sy)` of
/// pixel `(x, y)` with `ss x ss` stratified samples: the centre of that sub-pixel cell.
#[inline]
pub fn sample_position(x: u32, y: u32, sx: u32, sy: u32, ss: u32) -> Vec2 {
    Vec2::new(
        x as f32 + (sx as f32 + 0.5) / ss as f32,
        y as f32 + (sy as f32 + 0.5) / ss as f32,
    )
}

/// The running sum of one pixel's samples; [`SampleSum::resolve`] turns it into the pixel.
#[derive(Clone, Copy, Debug, Default)]
pub struct SampleSum {
    sum: Vec3,
    hits: u32,
}

impl SampleSum {
    /// Adds one sample that hit the surface: its radiance or its unit normal.
    #[inline]
    pub fn add(&mut self, value: Vec3) {
        self.sum += value;
        self.hits += 1;
    }

    /// The pixel from `ss x ss` samples: radiance is the sum over hits divided by the
    /// sample count (premultiplied), alpha the covered fraction; normals are the
    /// normalised sum over hits (zero where nothing was hit).
    #[inline]
    pub fn resolve(self, ss: u32, aov: Aov) -> Vec4 {
        let n = (ss * ss) as f32;
        match aov {
            Aov::Shading => (self.sum / n).extend(self.hits as f32 / n),
            Aov::Normal if self.hits > 0 => self.sum.normalize_or_zero().extend(self.hits as f32 / n),
            Aov::Normal => Vec4::ZERO,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_stratified_cell_centres() {
        assert_eq!(sample_position(3, 5, 0, 0, 1), Vec2::new(3.5, 5.5));
        assert_eq!(sample_position(0, 0, 1, 0, 2), Vec2::new(0.75, 0.25));
    }

    #[test]
    fn refinement_takes_the_fewest_samples_within_half_the_tolerance() {
        let r = Refine {
            tolerance_deg: 0.2,
            max_samples: 6,
        };
        // E / n^2 <= 0.1: 0.3 deg needs 2 (0.075), 0.5 deg 3 (0.056), 1.7 deg 5 (0.068)
        assert_eq!([0.0, 0.3, 0.5, 1.7].map(|e| r.samples_for(e)), [2, 2, 3, 5]);
        assert_eq!(r.samples_for(50.0), 6, "capped");
        assert_eq!(r.samples_for(f32::INFINITY), 6);
        assert_eq!(r.samples_for(f32::NAN), 6, "an estimate that failed refines the most");
    }

    #[test]
    fn resolve_counts_coverage_and_normalises_normals() {
        let mut s = SampleSum::default();
        s.add(Vec3::splat(1.0));
        s.add(Vec3::splat(0.5));
        assert_eq!(s.resolve(2, Aov::Shading), Vec4::new(0.375, 0.375, 0.375, 0.5));
        let mut n = SampleSum::default();
        n.add(Vec3::X);
        n.add(Vec3::Y);
        let r = n.resolve(2, Aov::Normal);
        assert!((r.truncate().length() - 1.0).abs() < 1e-6 && r.w == 0.5);
        assert_eq!(SampleSum::default().resolve(3, Aov::Normal), Vec4::ZERO);
    }
}
