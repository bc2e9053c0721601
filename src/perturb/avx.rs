//! [`super::LayerStack::tangent_normal_lanes_along_row`] for eight points in AVX
//! registers ([`crate::simd`]): the column taps, the two filtered texels each point reads
//! (gathered), the lerp across, the layer sums and the normalisation, the same operations
//! in the same order as the generic lanes (the same bits; `perturb`'s lane test holds
//! both to the scalar sampler). No closures: one would not inherit the caller's AVX, and
//! the intrinsics in it would stay calls.

use crate::simd::{Avx, F8};

/// [`crate::grid::axis_taps`] for eight `u` on a `w`-texel axis: `(i0, i1, fx)`, the
/// same NaN rule (a NaN `u` taps column 0 with a NaN weight).
#[inline(always)]
pub(super) fn column_taps(a: Avx, u: &[f32; 8], w: usize) -> ([i32; 8], [i32; 8], F8) {
    let x = a.load(u) * a.splat(w as f32) - a.splat(0.5);
    // f32::clamp(0, w - 1) keeping NaN: maxps and minps return their second operand
    // when either is NaN
    let x = a.splat((w - 1) as f32).min(a.splat(0.0).max(x));
    // truncation toward zero; a NaN lane taps 0, as `as i32` saturates it to 0
    let mut i0 = x.truncate_i32();
    let number = x.equals(x).to_bools();
    let last = (w - 1) as i32;
    let mut i1 = [0i32; 8];
    for i in 0..8 {
        if !number[i] {
            i0[i] = 0;
        }
        i1[i] = (i0[i] + 1).min(last);
    }
    let fx = x - a.from_i32(&i0);
    (i0, i1, fx)
}

/// The sums a layer's terms go into: `sx`, `sy` and, where asked, the spread `sv`.
pub(super) type Sums<'a> = (&'a mut F8, &'a mut F8, Option<&'a mut F8>);

/// One layer's term added to the sums: each point's `[dx, dy, F, spread]` lerped across
/// from `filtered` (a row of texels, four f32 each) at columns `i0`, `i1` by `fx`
/// ([`super::lerp_down`]), then `sx += (g F) dx`, `sy += (g F) dy` and, where `sv` is
/// asked for, `sv += (g F)² spread` ([`super::compose`]).
#[inline(always)]
pub(super) fn add_layer(a: Avx, filtered: &[f32], (i0, i1, fx): &([i32; 8], [i32; 8], F8), gain: f32, sums: Sums) {
    let (mut left, mut right) = ([0i32; 8], [0i32; 8]);
    for i in 0..8 {
        (left[i], right[i]) = (4 * i0[i], 4 * i1[i]);
    }
    let (keep, fx) = (a.splat(1.0) - *fx, *fx);
    let channels = if sums.2.is_some() { 4 } else { 3 };
    let mut s = [a.splat(0.0); 4];
    for (c, s) in s.iter_mut().enumerate().take(channels) {
        let (mut l, mut r) = (left, right);
        for i in 0..8 {
            (l[i], r[i]) = (l[i] + c as i32, r[i] + c as i32);
        }
        *s = a.gather(filtered, &l) * keep + a.gather(filtered, &r) * fx;
    }
    add_terms(a, gain, &s, sums);
}

/// `sx += g dx`, `sy += g dy` with `g = gain F`, and `sv += (g g) spread` where asked
/// (`s` is `[dx, dy, F, spread]` lerped).
#[inline(always)]
fn add_terms(a: Avx, gain: f32, s: &[F8; 4], (sx, sy, sv): Sums) {
    let g = a.splat(gain) * s[2];
    *sx = *sx + g * s[0];
    *sy = *sy + g * s[1];
    if let Some(sv) = sv {
        *sv = *sv + (g * g) * s[3];
    }
}

/// [`add_layer`] when the eight points' columns span fewer than eight texels (a row
/// magnified onto more pixels than it has texels, the usual case): one load of eight
/// consecutive texels per channel from the row's channel planes (`planes[c][i]`, each
/// padded by eight past its last texel) and a lane permute per tap instead of gathers.
/// `Err(sums)`, and nothing added, when the columns span eight or more.
#[inline(always)]
pub(super) fn add_layer_window<'a>(
    a: Avx,
    planes: &[Vec<f32>; 4],
    (i0, i1, fx): &([i32; 8], [i32; 8], F8),
    gain: f32,
    sums: Sums<'a>,
) -> Result<(), Sums<'a>> {
    let (mut first, mut end) = (i0[0], i1[0]);
    for i in 1..8 {
        (first, end) = (first.min(i0[i]), end.max(i1[i]));
    }
    if end - first >= 8 {
        return Err(sums);
    }
    let (mut left, mut right) = ([0i32; 8], [0i32; 8]);
    for i in 0..8 {
        (left[i], right[i]) = (i0[i] - first, i1[i] - first);
    }
    let (keep, fx) = (a.splat(1.0) - *fx, *fx);
    let channels = if sums.2.is_some() { 4 } else { 3 };
    let mut s = [a.splat(0.0); 4];
    for (s, plane) in s.iter_mut().zip(planes).take(channels) {
        let window = a.load_at(plane, first as usize);
        *s = window.permute(&left) * keep + window.permute(&right) * fx;
    }
    add_terms(a, gain, &s, sums);
    Ok(())
}

/// [`super::normalized`] on AVX: `(sx, sy, 1) * (1 / sqrt((sx sx + sy sy) + 1 1))`.
#[inline(always)]
pub(super) fn normalized(a: Avx, sx: F8, sy: F8) -> [[f32; 8]; 3] {
    let one = a.splat(1.0);
    let rcp = one / ((sx * sx + sy * sy) + one * one).sqrt();
    [(sx * rcp).to_array(), (sy * rcp).to_array(), (one * rcp).to_array()]
}
