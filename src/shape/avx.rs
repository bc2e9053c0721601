//! The two estimators for eight neighbouring texels of a row in AVX registers
//! ([`crate::simd`]): the scalar estimators' operations in the same order on every lane
//! (no fused multiply-add), so the same bits (tests below). A lane the fast path cannot
//! take (a neighbour off the surface or the grid, a degenerate frame) is reported, and the
//! caller runs the scalar estimator for it: the result is always the scalar one.

use glam::Vec3;

use super::estimators::symmetric_part;
use super::field::NormalField;
use super::params::Walk;
use crate::simd::{Avx, F8, M8, V3};

/// `v[k[l]]` in lane l.
#[inline(always)]
fn gather(a: Avx, v: &[Vec3], k: &[usize; 8]) -> V3 {
    let mut lanes = [[0.0f32; 8]; 3];
    for l in 0..8 {
        let q = v[k[l]];
        (lanes[0][l], lanes[1][l], lanes[2][l]) = (q.x, q.y, q.z);
    }
    V3::load(a, &lanes)
}

/// `v[k0 + l]` in lane l.
#[inline(always)]
fn run(a: Avx, v: &[Vec3], k0: usize) -> V3 {
    gather(a, v, &std::array::from_fn(|l| k0 + l))
}

/// Lanes where `v.x` is not NaN (on the surface, for a field's normals).
#[inline(always)]
fn valid(v: V3) -> M8 {
    v.x.equals(v.x)
}

/// The local geometry of eight texels (the scalar `Local`), and the lanes where it exists.
struct Local8 {
    p: V3,
    n: V3,
    p_i: V3,
    p_j: V3,
    e1: V3,
    e2: V3,
    /// `|P_i x P_j|`, world area per texel² over step².
    area: F8,
    /// The neighbours' normals: before and after along i, then along j.
    nb: [V3; 4],
    ok: M8,
}

/// The local geometry of texels `k0 .. k0 + 8` from their neighbours `s` texels away,
/// when all of them and their neighbours lie on the surface (the caller keeps them inside
/// the grid), else `None`.
#[inline(always)]
fn local8(a: Avx, field: &NormalField, k0: usize, s: usize, step: f32) -> Option<Local8> {
    let (ps, ns, w) = (&field.positions, &field.normals, field.width);
    let n = run(a, ns, k0);
    let nb = [
        run(a, ns, k0 - s),
        run(a, ns, k0 + s),
        run(a, ns, k0 - s * w),
        run(a, ns, k0 + s * w),
    ];
    if !(valid(n) & valid(nb[0]) & valid(nb[1]) & valid(nb[2]) & valid(nb[3])).all() {
        return None;
    }
    let two_step = a.splat(2.0 * step);
    let p_i = (run(a, ps, k0 + s) - run(a, ps, k0 - s)) / two_step;
    let p_j = (run(a, ps, k0 + s * w) - run(a, ps, k0 - s * w)) / two_step;
    let c = p_i.cross(p_j);
    let area = c.dot(c).sqrt();
    let (ng, ok_ng) = c.normalize_or_zero(a);
    let flip = ng.dot(n).lt(a.splat(0.0));
    let ng = V3::select(flip, -ng, ng);
    let (e1, ok_e1) = (p_i - ng.scale(ng.dot(p_i))).normalize_or_zero(a);
    Some(Local8 {
        p: run(a, ps, k0),
        n,
        p_i,
        p_j,
        e1,
        e2: ng.cross(e1),
        area,
        nb,
        ok: ok_ng & ok_e1,
    })
}

/// Per lane `(k1, k2, h)` of the scalar estimator, and whether the lane has it (`false`:
/// run the scalar estimator there).
pub type Lanes = ([f32; 8], [f32; 8], [f32; 8], [bool; 8]);

/// [`super::estimators::shape_operator`] for texels `k0 .. k0 + 8` of a row, each at least
/// `step` (a whole number of texels) inside the grid.
#[inline(always)]
pub fn shape_operator8(a: Avx, field: &NormalField, k0: usize, step: f32) -> Option<Lanes> {
    let l = local8(a, field, k0, step as usize, step)?;
    let two_step = a.splat(2.0 * step);
    let n_i = (l.nb[1] - l.nb[0]) / two_step;
    let n_j = (l.nb[3] - l.nb[2]) / two_step;
    let (a11, a12, a21, a22) = (l.e1.dot(l.p_i), l.e1.dot(l.p_j), l.e2.dot(l.p_i), l.e2.dot(l.p_j));
    let (d11, d12, d21, d22) = (l.e1.dot(n_i), l.e1.dot(n_j), l.e2.dot(n_i), l.e2.dot(n_j));
    let (det, mean, disc2) = symmetric_part([a11, a12, a21, a22], [d11, d12, d21, d22], a.splat(0.5), a.splat(0.25));
    let ok = l.ok & (det.gt(a.splat(1e-30)) | det.lt(a.splat(-1e-30)));
    let disc = disc2.sqrt();
    let h = a.splat(step) * l.area.sqrt();
    Some((
        (mean + disc).to_array(),
        (mean - disc).to_array(),
        h.to_array(),
        ok.to_bools(),
    ))
}

/// The bilinear sample of [`NormalField::sample`] at eight points, and the lanes where
/// its common case holds (inside the grid, four corners on the surface).
#[inline(always)]
fn sample8(a: Avx, field: &NormalField, x: F8, y: F8) -> (V3, V3, M8) {
    let (w, h) = (field.width, field.height);
    let zero = a.splat(0.0);
    let inside = x.ge(zero) & y.ge(zero) & x.le(a.splat((w - 1) as f32)) & y.le(a.splat((h - 1) as f32));
    let (xi, yi) = (x.truncate_i32(), y.truncate_i32());
    let (mut i0, mut j0, mut k00) = ([0i32; 8], [0i32; 8], [0usize; 8]);
    for l in 0..8 {
        // outside lanes are clamped into the grid and discarded
        i0[l] = xi[l].clamp(0, w as i32 - 2);
        j0[l] = yi[l].clamp(0, h as i32 - 2);
        k00[l] = j0[l] as usize * w + i0[l] as usize;
    }
    let fx = x - a.from_i32(&i0);
    let fy = y - a.from_i32(&j0);
    let (k01, k10, k11) = (k00.map(|k| k + 1), k00.map(|k| k + w), k00.map(|k| k + w + 1));
    let (ps, ns) = (&field.positions, &field.normals);
    let (n00, n01, n10, n11) = (
        gather(a, ns, &k00),
        gather(a, ns, &k01),
        gather(a, ns, &k10),
        gather(a, ns, &k11),
    );
    let ok = inside & valid(n00) & valid(n01) & valid(n10) & valid(n11);
    let one = a.splat(1.0);
    let (gx, gy) = (one - fx, one - fy);
    let (w00, w01, w10, w11) = (gx * gy, fx * gy, gx * fy, fx * fy);
    let p = gather(a, ps, &k00).scale(w00)
        + gather(a, ps, &k01).scale(w01)
        + gather(a, ps, &k10).scale(w10)
        + gather(a, ps, &k11).scale(w11);
    let n = n00.scale(w00) + n01.scale(w01) + n10.scale(w10) + n11.scale(w11);
    (p, n.normalize_or_zero(a).0, ok)
}

/// `(dn . dp) / |dp|^2` and the lanes where it is a number with `|dp| > 0`.
#[inline(always)]
fn kappa8(a: Avx, dn: V3, dp: V3) -> (F8, M8) {
    let len2 = dp.dot(dp);
    let k = dn.dot(dp) / len2;
    (k, len2.gt(a.splat(0.0)) & k.equals(k))
}

/// [`super::estimators::walking_with`] for texels `k0 .. k0 + 8` of row `j` (the first
/// in column `i`), each at least `step` (a whole number of texels) inside the grid.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn walking8(
    a: Avx,
    field: &NormalField,
    i: usize,
    j: usize,
    table: &[(f32, f32)],
    step: f32,
    walk: Walk,
) -> Option<Lanes> {
    let k0 = j * field.width + i;
    let l = local8(a, field, k0, step as usize, step)?;
    let h = a.splat(step) * l.area.sqrt();
    let (g11, g12, g22) = (l.p_i.dot(l.p_i), l.p_i.dot(l.p_j), l.p_j.dot(l.p_j));
    let det = g11 * g22 - g12 * g12;
    let tol = a.splat(f32::EPSILON) * g11 * g22;
    let mut ok = l.ok & (det.gt(tol) | det.lt(-tol));
    // a function, not a closure: closures do not inherit the caller's AVX2
    #[inline(always)]
    fn offsets(e: V3, p_i: V3, p_j: V3, g: (F8, F8, F8), det: F8, h: F8) -> (F8, F8) {
        let (g11, g12, g22) = g;
        let (r1, r2) = (p_i.dot(e), p_j.dot(e));
        ((g22 * r1 - g12 * r2) / det * h, (g11 * r2 - g12 * r1) / det * h)
    }
    let g = (g11, g12, g22);
    let (a1, b1) = offsets(l.e1, l.p_i, l.p_j, g, det, h);
    let (a2, b2) = offsets(l.e2, l.p_i, l.p_j, g, det, h);
    let mut lane = [0i32; 8];
    for (q, v) in lane.iter_mut().enumerate() {
        *v = (i + q) as i32;
    }
    let (x, y) = (a.from_i32(&lane), a.splat(j as f32));
    let (mut k1, mut k2) = (a.splat(f32::NEG_INFINITY), a.splat(f32::INFINITY));
    for &(c, s) in table {
        let (c, s) = (a.splat(c), a.splat(s));
        let (da, db) = (c * a1 + s * a2, c * b1 + s * b2);
        let (pf, nf, ok_f) = sample8(a, field, x + da, y + db);
        let (k, ok_k) = match walk {
            Walk::Forward => kappa8(a, nf - l.n, pf - l.p),
            Walk::Central => {
                let (pb, nb, ok_b) = sample8(a, field, x - da, y - db);
                ok = ok & ok_b;
                kappa8(a, nf - nb, pf - pb)
            }
        };
        ok = ok & ok_f & ok_k;
        k1 = k1.max(k);
        k2 = k2.min(k);
    }
    Some((k1.to_array(), k2.to_array(), h.to_array(), ok.to_bools()))
}
