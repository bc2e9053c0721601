//! Eight f32 lanes in one AVX register ([`F8`]), for the kernels that shade millions of
//! points (the plan kernel's Phong, frames and layer sums). Each operation is the IEEE
//! operation of the scalar code on every lane (add, subtract, multiply, divide, square
//! root, compare, select; no fused multiply-add), so a kernel written with these gives the
//! scalar definition's bits, lane by lane; the tests hold each kernel to that.
//!
//! Why not a crate: `wide` picks its instruction set when the crate is compiled (two SSE
//! halves on a default x86-64 build, whatever the calling function enables), and `pulp`'s
//! AVX level requires FMA and brings a far larger API than these eight operations. The
//! kernels here are chosen at run time ([`Avx::detect`]) and fall back to the generic
//! lane loops ([`crate::shade::lanes`]) everywhere else.

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx, F8, M8, V3};

/// Elsewhere there is no AVX: [`Avx::detect`] is always `None`.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy, Debug)]
pub struct Avx(());

#[cfg(not(target_arch = "x86_64"))]
impl Avx {
    /// Never: this is not an x86-64 CPU.
    pub fn detect() -> Option<Avx> {
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;
    use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Sub};

    /// Proof that the CPU has AVX2: only [`Avx::detect`] makes one, so every [`F8`]
    /// operation (which needs one to start from) runs on a CPU that has the instructions.
    #[derive(Clone, Copy, Debug)]
    pub struct Avx(());

    impl Avx {
        /// `Some` when this CPU has AVX2 (checked at run time).
        #[inline]
        pub fn detect() -> Option<Avx> {
            std::arch::is_x86_feature_detected!("avx2").then_some(Avx(()))
        }

        /// All lanes `x`.
        #[inline(always)]
        pub fn splat(self, x: f32) -> F8 {
            // SAFETY: an Avx exists only where the CPU has AVX2
            F8(unsafe { _mm256_set1_ps(x) })
        }

        /// The eight values of `a`.
        #[inline(always)]
        pub fn load(self, a: &[f32; 8]) -> F8 {
            // SAFETY: AVX2 (above); `a` is eight readable f32s
            F8(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }

        /// Lanes `i[k] as f32` (rounded to nearest, as `as f32`).
        #[inline(always)]
        pub fn from_i32(self, i: &[i32; 8]) -> F8 {
            // SAFETY: AVX2 (above); `i` is eight readable i32s
            F8(unsafe { _mm256_cvtepi32_ps(_mm256_loadu_si256(i.as_ptr().cast())) })
        }

        /// Lanes `data[idx[k]]`, gathered in one instruction.
        ///
        /// # Panics
        /// When an index lies outside `data`.
        #[inline(always)]
        pub fn gather(self, data: &[f32], idx: &[i32; 8]) -> F8 {
            assert!(
                idx.iter().all(|&i| i >= 0 && (i as usize) < data.len()),
                "a gather index outside its data"
            );
            // SAFETY: AVX2 (above); every index is inside `data` (checked just now)
            F8(unsafe { _mm256_i32gather_ps::<4>(data.as_ptr(), _mm256_loadu_si256(idx.as_ptr().cast())) })
        }

        /// Lanes `data[start..start + 8]`.
        ///
        /// # Panics
        /// When those are not all inside `data`.
        #[inline(always)]
        pub fn load_at(self, data: &[f32], start: usize) -> F8 {
            let eight: &[f32; 8] = data[start..start + 8].try_into().expect("eight lanes");
            self.load(eight)
        }

        /// Lanes `a[i]` as a mask (all bits set where true).
        #[inline(always)]
        pub fn mask(self, a: &[bool; 8]) -> M8 {
            let bits = a.map(|b| if b { -1i32 } else { 0 });
            // SAFETY: AVX2 (above); `bits` is eight readable i32s
            M8(unsafe { _mm256_castsi256_ps(_mm256_loadu_si256(bits.as_ptr().cast())) })
        }
    }

    /// Eight f32 lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct F8(__m256);

    /// Eight lane masks (all bits set where true), from comparing [`F8`]s.
    #[derive(Clone, Copy, Debug)]
    pub struct M8(__m256);

    // SAFETY (every `unsafe` block below): an F8 or M8 is only made from an Avx, which
    // exists only where the CPU has AVX2, and the intrinsics touch no memory.
    macro_rules! binary {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl $trait for F8 {
                type Output = F8;
                #[inline(always)]
                fn $method(self, b: F8) -> F8 {
                    F8(unsafe { $intrinsic(self.0, b.0) })
                }
            }
        };
    }
    /// A lane comparison giving a mask.
    macro_rules! compare {
        ($(#[$doc:meta])* $name:ident, $pred:ident) => {
            $(#[$doc])*
            #[inline(always)]
            pub fn $name(self, b: F8) -> M8 {
                M8(unsafe { _mm256_cmp_ps::<$pred>(self.0, b.0) })
            }
        };
    }

    binary!(Add, add, _mm256_add_ps);
    binary!(Sub, sub, _mm256_sub_ps);
    binary!(Mul, mul, _mm256_mul_ps);
    binary!(Div, div, _mm256_div_ps);

    impl Neg for F8 {
        type Output = F8;
        /// The sign flipped, as scalar `-x` (NaN and zeros included).
        #[inline(always)]
        fn neg(self) -> F8 {
            F8(unsafe { _mm256_xor_ps(self.0, _mm256_set1_ps(-0.0)) })
        }
    }

    impl F8 {
        /// The lanes as an array.
        #[inline(always)]
        pub fn to_array(self) -> [f32; 8] {
            let mut a = [0.0f32; 8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }

        /// Square root per lane (IEEE, as `f32::sqrt`).
        #[inline(always)]
        pub fn sqrt(self) -> F8 {
            F8(unsafe { _mm256_sqrt_ps(self.0) })
        }

        /// `self.max(b)` per lane as `f32::max` gives it for the values kernels pass
        /// (`b` is never NaN there; a NaN `self` gives `b`, as `f32::max` does).
        #[inline(always)]
        pub fn max(self, b: F8) -> F8 {
            // maxps returns its second operand when either is NaN
            F8(unsafe { _mm256_max_ps(self.0, b.0) })
        }

        /// `self.min(b)` per lane, NaN rule as [`F8::max`] (`b` when either is NaN).
        #[inline(always)]
        pub fn min(self, b: F8) -> F8 {
            F8(unsafe { _mm256_min_ps(self.0, b.0) })
        }

        /// Each lane truncated toward zero to i32 (as `as i32` for values in i32's range;
        /// NaN and out-of-range lanes give i32::MIN, where `as i32` saturates).
        #[inline(always)]
        pub fn truncate_i32(self) -> [i32; 8] {
            let mut a = [0i32; 8];
            unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), _mm256_cvttps_epi32(self.0)) };
            a
        }

        /// Lane `k` of the result is lane `idx[k]` of `self` (each index taken mod 8).
        #[inline(always)]
        pub fn permute(self, idx: &[i32; 8]) -> F8 {
            F8(unsafe { _mm256_permutevar8x32_ps(self.0, _mm256_loadu_si256(idx.as_ptr().cast())) })
        }

        compare!(
            /// `self < b` per lane (false with NaN).
            lt,
            _CMP_LT_OQ
        );
        compare!(
            /// `self > b` per lane (false with NaN).
            gt,
            _CMP_GT_OQ
        );
        compare!(
            /// `self >= b` per lane (false with NaN).
            ge,
            _CMP_GE_OQ
        );
        compare!(
            /// `self <= b` per lane (false with NaN).
            le,
            _CMP_LE_OQ
        );
        compare!(
            /// `self == b` per lane (false with NaN).
            equals,
            _CMP_EQ_OQ
        );
    }

    impl M8 {
        /// `a` where the mask is set, else `b`, per lane.
        #[inline(always)]
        pub fn select(self, a: F8, b: F8) -> F8 {
            F8(unsafe { _mm256_blendv_ps(b.0, a.0, self.0) })
        }

        /// True when every lane is set.
        #[inline(always)]
        pub fn all(self) -> bool {
            unsafe { _mm256_movemask_ps(self.0) == 0xff }
        }

        /// The lanes as booleans.
        #[inline(always)]
        pub fn to_bools(self) -> [bool; 8] {
            let bits = unsafe { _mm256_movemask_ps(self.0) };
            let mut a = [false; 8];
            for (i, b) in a.iter_mut().enumerate() {
                *b = bits >> i & 1 == 1;
            }
            a
        }

        /// True when any lane is set.
        #[inline(always)]
        pub fn any(self) -> bool {
            unsafe { _mm256_movemask_ps(self.0) != 0 }
        }
    }

    impl BitAnd for M8 {
        type Output = M8;
        #[inline(always)]
        fn bitand(self, b: M8) -> M8 {
            M8(unsafe { _mm256_and_ps(self.0, b.0) })
        }
    }

    impl BitOr for M8 {
        type Output = M8;
        #[inline(always)]
        fn bitor(self, b: M8) -> M8 {
            M8(unsafe { _mm256_or_ps(self.0, b.0) })
        }
    }

    /// Three coordinates of eight vectors, with glam's `Vec3` operations term for term
    /// (so the same roundings as the scalar code on every lane).
    #[derive(Clone, Copy, Debug)]
    pub struct V3 {
        /// x of each lane.
        pub x: F8,
        /// y of each lane.
        pub y: F8,
        /// z of each lane.
        pub z: F8,
    }

    impl V3 {
        /// The vectors `(v[0][l], v[1][l], v[2][l])`.
        #[inline(always)]
        pub fn load(a: Avx, v: &[[f32; 8]; 3]) -> V3 {
            V3 {
                x: a.load(&v[0]),
                y: a.load(&v[1]),
                z: a.load(&v[2]),
            }
        }

        /// The coordinates as three lane arrays.
        #[inline(always)]
        pub fn to_lanes(self) -> [[f32; 8]; 3] {
            [self.x.to_array(), self.y.to_array(), self.z.to_array()]
        }

        /// `self * s`.
        #[inline(always)]
        pub fn scale(self, s: F8) -> V3 {
            V3 {
                x: self.x * s,
                y: self.y * s,
                z: self.z * s,
            }
        }

        /// `(x*bx + y*by) + z*bz`, glam's order.
        #[inline(always)]
        pub fn dot(self, b: V3) -> F8 {
            self.x * b.x + self.y * b.y + self.z * b.z
        }

        /// glam's cross product.
        #[inline(always)]
        pub fn cross(self, b: V3) -> V3 {
            V3 {
                x: self.y * b.z - b.y * self.z,
                y: self.z * b.x - b.z * self.x,
                z: self.x * b.y - b.x * self.y,
            }
        }

        /// `v * (1 / |v|)`, glam's `normalize`.
        #[inline(always)]
        pub fn normalize(self, a: Avx) -> V3 {
            self.scale(a.splat(1.0) / self.dot(self).sqrt())
        }

        /// glam's `normalize_or_zero` (`v * (1 / |v|)` where that reciprocal is finite
        /// and positive, else zero), and the mask of the lanes where it is.
        #[inline(always)]
        pub fn normalize_or_zero(self, a: Avx) -> (V3, M8) {
            let rcp = a.splat(1.0) / self.dot(self).sqrt();
            let ok = rcp.gt(a.splat(0.0)) & rcp.lt(a.splat(f32::INFINITY));
            (V3::select(ok, self.scale(rcp), V3::splat(a, 0.0)), ok)
        }

        /// Every lane `(v, v, v)`.
        #[inline(always)]
        pub fn splat(a: Avx, v: f32) -> V3 {
            V3 {
                x: a.splat(v),
                y: a.splat(v),
                z: a.splat(v),
            }
        }

        /// `p` where `m` is set, else `q`, per lane.
        #[inline(always)]
        pub fn select(m: M8, p: V3, q: V3) -> V3 {
            V3 {
                x: m.select(p.x, q.x),
                y: m.select(p.y, q.y),
                z: m.select(p.z, q.z),
            }
        }
    }

    impl Add for V3 {
        type Output = V3;
        /// Per coordinate.
        #[inline(always)]
        fn add(self, b: V3) -> V3 {
            V3 {
                x: self.x + b.x,
                y: self.y + b.y,
                z: self.z + b.z,
            }
        }
    }

    impl Sub for V3 {
        type Output = V3;
        /// Per coordinate.
        #[inline(always)]
        fn sub(self, b: V3) -> V3 {
            V3 {
                x: self.x - b.x,
                y: self.y - b.y,
                z: self.z - b.z,
            }
        }
    }

    impl Div<F8> for V3 {
        type Output = V3;
        /// Each coordinate divided by `s`.
        #[inline(always)]
        fn div(self, s: F8) -> V3 {
            V3 {
                x: self.x / s,
                y: self.y / s,
                z: self.z / s,
            }
        }
    }

    impl Neg for V3 {
        type Output = V3;
        /// Each coordinate's sign flipped.
        #[inline(always)]
        fn neg(self) -> V3 {
            V3 {
                x: -self.x,
                y: -self.y,
                z: -self.z,
            }
        }
    }
}
