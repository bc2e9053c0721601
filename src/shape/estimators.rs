//! The two principal-curvature estimators at one texel of a [`NormalField`].

use glam::Vec3;

use super::field::NormalField;
use super::params::Walk;

/// The local geometry at texel (i, j): position, shading normal, position derivatives per
/// texel along i and j (world units), an orthonormal tangent basis (e1 along P_i).
struct Local {
    p: Vec3,
    n: Vec3,
    p_i: Vec3,
    p_j: Vec3,
    e1: Vec3,
    e2: Vec3,
}

/// Position and normal of a texel's two neighbours along one axis (before, after),
/// `None` off the grid or the surface.
type Neighbours = (Option<(Vec3, Vec3)>, Option<(Vec3, Vec3)>);

/// The neighbours `step` texels before and after texel (i, j) along `(di, dj)`: texel
/// lookups for a whole step, bilinear samples otherwise.
#[inline]
fn neighbours(field: &NormalField, i: usize, j: usize, (di, dj): (f32, f32), step: Step) -> Neighbours {
    let (x, y) = (i as f32, j as f32);
    let at = |sign: f32| {
        let (u, v) = (x + sign * di * step.texels, y + sign * dj * step.texels);
        if step.whole {
            field.texel(u as isize, v as isize)
        } else {
            field.sample(u, v)
        }
    };
    (at(-1.0), at(1.0))
}

/// A step in texels and whether it is a whole number of them (decided once).
#[derive(Clone, Copy)]
struct Step {
    texels: f32,
    whole: bool,
}

impl Step {
    fn new(texels: f32) -> Step {
        Step {
            texels,
            whole: texels.fract() == 0.0,
        }
    }
}

/// Difference of `value` across a texel whose own value is `here`, from its neighbours
/// along one axis: central where both exist, one-sided otherwise; derivative per texel.
#[inline]
fn axis_derivative(here: Vec3, (back, fwd): Neighbours, step: f32, value: impl Fn(Vec3, Vec3) -> Vec3) -> Option<Vec3> {
    match (back.map(|(p, n)| value(p, n)), fwd.map(|(p, n)| value(p, n))) {
        (Some(b), Some(f)) => Some((f - b) / (2.0 * step)),
        (None, Some(f)) => Some((f - here) / step),
        (Some(b), None) => Some((here - b) / step),
        (None, None) => None,
    }
}

/// The local geometry at texel (i, j) from its neighbours along i and j.
fn local(
    field: &NormalField,
    i: usize,
    j: usize,
    step: f32,
    along_i: Neighbours,
    along_j: Neighbours,
) -> Option<Local> {
    let k = j * field.width + i;
    if !field.valid(k) {
        return None;
    }
    let p_i = axis_derivative(field.positions[k], along_i, step, |p, _| p)?;
    let p_j = axis_derivative(field.positions[k], along_j, step, |p, _| p)?;
    Local::new(field.positions[k], field.normals[k], p_i, p_j)
}

impl Local {
    /// The geometry at a texel at `p` with shading normal `n` and position derivatives
    /// `p_i`, `p_j`: the tangent basis from the geometric normal turned to `n`'s side;
    /// `None` where the derivatives are parallel.
    #[inline(always)]
    fn new(p: Vec3, n: Vec3, p_i: Vec3, p_j: Vec3) -> Option<Local> {
        let mut ng = p_i.cross(p_j).normalize_or_zero();
        if ng == Vec3::ZERO {
            return None;
        }
        if ng.dot(n) < 0.0 {
            ng = -ng;
        }
        let e1 = (p_i - ng * ng.dot(p_i)).normalize_or_zero();
        if e1 == Vec3::ZERO {
            return None;
        }
        Some(Local {
            p,
            n,
            p_i,
            p_j,
            e1,
            e2: ng.cross(e1),
        })
    }
}

/// [`local`] with its neighbours looked up, and them.
#[inline]
fn local_at(field: &NormalField, i: usize, j: usize, step: f32) -> Option<(Local, Neighbours, Neighbours)> {
    let s = Step::new(step);
    let (along_i, along_j) = (
        neighbours(field, i, j, (1.0, 0.0), s),
        neighbours(field, i, j, (0.0, 1.0), s),
    );
    local(field, i, j, step, along_i, along_j).map(|l| (l, along_i, along_j))
}

/// [`local_at`]'s common case, without the general lookups: a whole step, all four
/// neighbours inside the grid and on the surface, so both derivatives are central. The
/// same operations as [`local`], hence the same values; also the neighbours' indices
/// (before and after along i, then along j). `None` sends the texel down the general path.
#[inline]
fn local_interior(field: &NormalField, i: usize, j: usize, step: f32) -> Option<(Local, [usize; 4])> {
    let (w, h) = (field.width, field.height);
    let s = step as usize;
    if s as f32 != step || s == 0 || i < s || j < s || i + s >= w || j + s >= h {
        return None;
    }
    let k = j * w + i;
    let idx = [k - s, k + s, k - s * w, k + s * w];
    let (ps, ns) = (&field.positions, &field.normals);
    if !field.valid(k) || idx.iter().any(|&q| !field.valid(q)) {
        return None;
    }
    let p_i = (ps[idx[1]] - ps[idx[0]]) / (2.0 * step);
    let p_j = (ps[idx[3]] - ps[idx[2]]) / (2.0 * step);
    let l = Local::new(ps[k], ns[k], p_i, p_j)?;
    Some((l, idx))
}

/// Normal curvature from a walk of `dp` (world) during which the normal changed by `dn`:
/// `(dn . dp) / |dp|^2`, the seed's dot product of the normal difference with the walking
/// direction, per unit distance walked.
#[inline]
fn kappa(dn: Vec3, dp: Vec3) -> Option<f32> {
    let len2 = dp.length_squared();
    (len2 > 0.0).then(|| dn.dot(dp) / len2)
}

/// The seed's walking-direction estimator at texel (i, j): for `directions` unit
/// directions w evenly spread in the tangent plane, walk `step` texels' worth of world
/// length along w and measure the normal's tip per unit length (see [`Walk`] for the two
/// ways to walk). Returns `(k1 = max kappa, k2 = min kappa, h)` with h the world step, or
/// `None` off the surface or when fewer than half the walks stay on it. A forward walk
/// that would leave the surface (grid edge, hole) walks backward instead: a normal
/// curvature is the same along w and -w.
pub fn walking(
    field: &NormalField,
    i: usize,
    j: usize,
    directions: usize,
    step: f32,
    walk: Walk,
) -> Option<(f32, f32, f32)> {
    walking_with(field, i, j, &direction_table(directions, walk), step, walk)
}

/// (cos, sin) of the `directions` walking angles: over 360 degrees for a forward walk,
/// over 180 for a central one (kappa(w) = kappa(-w)).
pub fn direction_table(directions: usize, walk: Walk) -> Vec<(f32, f32)> {
    let turn = match walk {
        Walk::Forward => std::f64::consts::TAU,
        Walk::Central => std::f64::consts::PI,
    };
    (0..directions)
        .map(|d| {
            let (s, c) = (turn * d as f64 / directions as f64).sin_cos();
            (c as f32, s as f32)
        })
        .collect()
}

/// [`walking`] with the direction table computed once ([`direction_table`]).
pub fn walking_with(
    field: &NormalField,
    i: usize,
    j: usize,
    table: &[(f32, f32)],
    step: f32,
    walk: Walk,
) -> Option<(f32, f32, f32)> {
    let l = match local_interior(field, i, j, step) {
        Some((l, _)) => l,
        None => local_at(field, i, j, step)?.0,
    };
    // world length of one step: the geometric mean of the texel's sides
    let h = step * l.p_i.cross(l.p_j).length().sqrt();
    // (a, b) texel offsets with a P_i + b P_j = h w, by the 2 x 2 normal equations
    let (g11, g12, g22) = (l.p_i.dot(l.p_i), l.p_i.dot(l.p_j), l.p_j.dot(l.p_j));
    let det = g11 * g22 - g12 * g12;
    if det.abs() <= f32::EPSILON * g11 * g22 {
        return None;
    }
    let (x, y) = (i as f32, j as f32);
    // w = h (c e1 + s e2) is linear in (c, s), so its texel offsets are too:
    // (a, b) = h (c (a1, b1) + s (a2, b2)) with (a_k, b_k) the offsets of e_k
    let offsets = |e: Vec3| {
        let (r1, r2) = (l.p_i.dot(e), l.p_j.dot(e));
        ((g22 * r1 - g12 * r2) / det * h, (g11 * r2 - g12 * r1) / det * h)
    };
    let ((a1, b1), (a2, b2)) = (offsets(l.e1), offsets(l.e2));
    let (mut k1, mut k2, mut used) = (f32::NEG_INFINITY, f32::INFINITY, 0);
    for &(c, s) in table {
        let (a, b) = (c * a1 + s * a2, c * b1 + s * b2);
        let fwd = field.sample(x + a, y + b);
        let back = || field.sample(x - a, y - b);
        let k = match (walk, fwd) {
            (Walk::Central, Some((pf, nf))) => match back() {
                Some((pb, nb)) => kappa(nf - nb, pf - pb),
                None => kappa(nf - l.n, pf - l.p),
            },
            (_, Some((pf, nf))) => kappa(nf - l.n, pf - l.p),
            (_, None) => back().and_then(|(pb, nb)| kappa(l.n - nb, l.p - pb)),
        };
        if let Some(k) = k {
            k1 = k1.max(k);
            k2 = k2.min(k);
            used += 1;
        }
    }
    (used * 2 >= table.len()).then_some((k1, k2, h))
}

/// The smooth-surface estimator at texel (i, j): the shape operator `S = dN (dP)^-1` in
/// an orthonormal tangent basis, dN and dP by central differences at `step` texels
/// (one-sided at edges), and the eigenvalues of its symmetric part. Returns
/// `(k1, k2, h)` as [`walking`] does.
pub fn shape_operator(field: &NormalField, i: usize, j: usize, step: f32) -> Option<(f32, f32, f32)> {
    let (l, n_i, n_j) = match local_interior(field, i, j, step) {
        Some((l, [b_i, f_i, b_j, f_j])) => {
            let ns = &field.normals;
            let (n_i, n_j) = ((ns[f_i] - ns[b_i]) / (2.0 * step), (ns[f_j] - ns[b_j]) / (2.0 * step));
            (l, n_i, n_j)
        }
        None => {
            let (l, along_i, along_j) = local_at(field, i, j, step)?;
            let n_i = axis_derivative(l.n, along_i, step, |_, n| n)?;
            let n_j = axis_derivative(l.n, along_j, step, |_, n| n)?;
            (l, n_i, n_j)
        }
    };
    // A = [e . P_i, e . P_j] (2 x 2), D likewise for the normal; S = D A^-1
    let (a11, a12, a21, a22) = (l.e1.dot(l.p_i), l.e1.dot(l.p_j), l.e2.dot(l.p_i), l.e2.dot(l.p_j));
    let (d11, d12, d21, d22) = (l.e1.dot(n_i), l.e1.dot(n_j), l.e2.dot(n_i), l.e2.dot(n_j));
    let (det, mean, disc2) = symmetric_part([a11, a12, a21, a22], [d11, d12, d21, d22], 0.5, 0.25);
    if det.abs() <= 1e-30 {
        return None;
    }
    let disc = disc2.sqrt();
    let h = step * l.p_i.cross(l.p_j).length().sqrt();
    Some((mean + disc, mean - disc, h))
}

/// The shape operator `S = D A^-1` of the 2 x 2 matrices `a` (dP) and `d` (dN), row-major,
/// and its symmetric part's eigenvalues as `mean +- sqrt(disc2)`: returns `(det A, mean,
/// disc2)` (a caller refuses a near-zero det; with it the others are not numbers).
/// Generic so that the scalar estimator and its eight lanes (`super::avx`, with `half`
/// and `quarter` as lanes of 0.5 and 0.25) run one sequence of operations: the same bits.
#[inline(always)]
pub(super) fn symmetric_part<T>(a: [T; 4], d: [T; 4], half: T, quarter: T) -> (T, T, T)
where
    T: Copy
        + std::ops::Add<Output = T>
        + std::ops::Sub<Output = T>
        + std::ops::Mul<Output = T>
        + std::ops::Div<Output = T>
        + std::ops::Neg<Output = T>,
{
    let [a11, a12, a21, a22] = a;
    let [d11, d12, d21, d22] = d;
    let det = a11 * a22 - a12 * a21;
    let (i11, i12, i21, i22) = (a22 / det, -a12 / det, -a21 / det, a11 / det);
    let s11 = d11 * i11 + d12 * i21;
    let s12 = d11 * i12 + d12 * i22;
    let s21 = d21 * i11 + d22 * i21;
    let s22 = d21 * i12 + d22 * i22;
    let off = half * (s12 + s21);
    let mean = half * (s11 + s22);
    (det, mean, quarter * (s11 - s22) * (s11 - s22) + off * off)
}
