//! The vectors the fused row kernel (kernel.rs) is written in: one trait,
//! `Lanes`, for N f32 lanes, with an implementation per instruction set
//! (simd.rs picks one at run time): AVX-512 (16 lanes), AVX2 (8), SSE2 (4)
//! on x86-64, and plain arrays of 4 that the compiler maps to NEON or
//! scalar code elsewhere. Every operation is one IEEE operation rounded
//! once (no fused multiply-add, no approximate reciprocal), so every
//! implementation gives the same bits lane for lane.
//!
//! Safety: the x86 types may only be made inside a function compiled with
//! their target feature and entered after `Level::check` (simd.rs); their
//! constructors are `unsafe` for that reason, and the operations on a
//! value that exists are then sound.

use std::ops::{Add, Div, Mul, Sub};

/// N lanes of f32.
pub trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Lanes per vector.
    const N: usize;
    /// Every lane `x`.
    ///
    /// # Safety
    /// The CPU has the type's instruction set.
    unsafe fn splat(x: f32) -> Self;
    /// N lanes from `p` (any alignment).
    ///
    /// # Safety
    /// As `splat`, and `p .. p + N` readable.
    unsafe fn load(p: *const f32) -> Self;
    /// Writes the lanes to `p .. p + N`.
    ///
    /// # Safety
    /// `p .. p + N` writable.
    unsafe fn store(self, p: *mut f32);
    /// √ of each lane, correctly rounded.
    fn sqrt(self) -> Self;
    /// The larger of each lane and `o`, `o` where the lane is NaN (as
    /// `f32::max(lane, o)` for a non-NaN `o`).
    fn max(self, o: Self) -> Self;
    /// Each lane where `mask`'s lane is all ones, +0 where it is zero.
    fn and(self, mask: Self) -> Self;
    /// `new` where `mask`'s lane is all ones, else `self`.
    fn select(self, new: Self, mask: Self) -> Self;
    /// `[prev[N − 1], self[0], …, self[N − 2]]`: the lanes moved up one,
    /// the last lane of the previous vector coming in.
    fn shift_in(self, prev: Self) -> Self;
    /// Whether every lane is ±0.
    fn all_zero(self) -> bool;
    /// A mask: all ones where the lane is < `o` (false for NaN), else +0.
    fn lt(self, o: Self) -> Self;
    /// `acc[i] += lane i as f64` for each lane.
    ///
    /// # Safety
    /// `acc .. acc + N` readable and writable.
    unsafe fn add_to_f64(self, acc: *mut f64);
}

/// The all-ones bit pattern as an f32, for masks.
pub const ONES: f32 = f32::from_bits(u32::MAX);

/// A mask lane: all ones when `on`, else +0.
pub fn mask(on: bool) -> f32 {
    if on {
        ONES
    } else {
        0.0
    }
}

/// Four lanes as a plain array, for targets without an implementation of
/// their own (the compiler vectorises the element loops).
#[derive(Clone, Copy)]
pub struct Plain4([f32; 4]);

macro_rules! plain_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Plain4 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Plain4(std::array::from_fn(|i| self.0[i] $op o.0[i]))
            }
        }
    };
}
plain_op!(Add, add, +);
plain_op!(Sub, sub, -);
plain_op!(Mul, mul, *);
plain_op!(Div, div, /);

impl Lanes for Plain4 {
    const N: usize = 4;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        Plain4([x; 4])
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        // SAFETY: the caller keeps p .. p + 4 readable.
        Plain4(unsafe { std::ptr::read_unaligned(p as *const [f32; 4]) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        // SAFETY: the caller keeps p .. p + 4 writable.
        unsafe { std::ptr::write_unaligned(p as *mut [f32; 4], self.0) }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Plain4(self.0.map(f32::sqrt))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        Plain4(std::array::from_fn(|i| self.0[i].max(o.0[i])))
    }
    #[inline(always)]
    fn and(self, mask: Self) -> Self {
        Plain4(std::array::from_fn(|i| {
            f32::from_bits(self.0[i].to_bits() & mask.0[i].to_bits())
        }))
    }
    #[inline(always)]
    fn select(self, new: Self, mask: Self) -> Self {
        Plain4(std::array::from_fn(|i| {
            if mask.0[i].to_bits() != 0 {
                new.0[i]
            } else {
                self.0[i]
            }
        }))
    }
    #[inline(always)]
    fn shift_in(self, prev: Self) -> Self {
        Plain4([prev.0[3], self.0[0], self.0[1], self.0[2]])
    }
    #[inline(always)]
    fn all_zero(self) -> bool {
        self.0.iter().all(|&x| x == 0.0)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        Plain4(std::array::from_fn(|i| mask(self.0[i] < o.0[i])))
    }
    #[inline(always)]
    unsafe fn add_to_f64(self, acc: *mut f64) {
        for i in 0..4 {
            // SAFETY: the caller keeps acc .. acc + 4 valid.
            unsafe { *acc.add(i) += self.0[i] as f64 };
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx2, Avx512, Sse2};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    macro_rules! ops {
        ($t:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
            impl Add for $t {
                type Output = Self;
                #[inline(always)]
                fn add(self, o: Self) -> Self {
                    // SAFETY: a value of this type exists only where its
                    // instruction set does (module doc).
                    $t(unsafe { $add(self.0, o.0) })
                }
            }
            impl Sub for $t {
                type Output = Self;
                #[inline(always)]
                fn sub(self, o: Self) -> Self {
                    // SAFETY: as above.
                    $t(unsafe { $sub(self.0, o.0) })
                }
            }
            impl Mul for $t {
                type Output = Self;
                #[inline(always)]
                fn mul(self, o: Self) -> Self {
                    // SAFETY: as above.
                    $t(unsafe { $mul(self.0, o.0) })
                }
            }
            impl Div for $t {
                type Output = Self;
                #[inline(always)]
                fn div(self, o: Self) -> Self {
                    // SAFETY: as above.
                    $t(unsafe { $div(self.0, o.0) })
                }
            }
        };
    }

    /// The `Lanes` operations that differ between the instruction sets only
    /// by the intrinsic's name, in each type's `impl Lanes`.
    macro_rules! named_ops {
        ($t:ident, $set1:ident, $loadu:ident, $storeu:ident, $sqrt:ident, $max:ident, $and:ident) => {
            #[inline(always)]
            unsafe fn splat(x: f32) -> Self {
                $t(unsafe { $set1(x) })
            }
            #[inline(always)]
            unsafe fn load(p: *const f32) -> Self {
                $t(unsafe { $loadu(p) })
            }
            #[inline(always)]
            unsafe fn store(self, p: *mut f32) {
                unsafe { $storeu(p, self.0) }
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                $t(unsafe { $sqrt(self.0) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                // maxps gives its second operand when either is NaN.
                $t(unsafe { $max(self.0, o.0) })
            }
            #[inline(always)]
            fn and(self, mask: Self) -> Self {
                $t(unsafe { $and(self.0, mask.0) })
            }
        };
    }

    /// SSE2, 4 lanes: what every x86-64 CPU has.
    #[derive(Clone, Copy)]
    pub struct Sse2(__m128);
    ops!(Sse2, _mm_add_ps, _mm_sub_ps, _mm_mul_ps, _mm_div_ps);

    // SAFETY (every `unsafe` block in the impls below): a value of the type
    // exists only where its instruction set does (module doc), and the
    // pointer ranges are the caller's to keep valid (trait doc).
    impl Lanes for Sse2 {
        const N: usize = 4;
        named_ops!(
            Sse2,
            _mm_set1_ps,
            _mm_loadu_ps,
            _mm_storeu_ps,
            _mm_sqrt_ps,
            _mm_max_ps,
            _mm_and_ps
        );
        #[inline(always)]
        fn select(self, new: Self, mask: Self) -> Self {
            Sse2(unsafe { _mm_or_ps(_mm_and_ps(mask.0, new.0), _mm_andnot_ps(mask.0, self.0)) })
        }
        #[inline(always)]
        fn shift_in(self, prev: Self) -> Self {
            unsafe {
                // [prev3, prev3, cur0, cur0], then [prev3, cur0, cur1, cur2].
                let t = _mm_shuffle_ps::<0b00_00_11_11>(prev.0, self.0);
                Sse2(_mm_shuffle_ps::<0b10_01_10_00>(t, self.0))
            }
        }
        #[inline(always)]
        fn all_zero(self) -> bool {
            unsafe { _mm_movemask_ps(_mm_cmpeq_ps(self.0, _mm_setzero_ps())) == 0xf }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            Sse2(unsafe { _mm_cmplt_ps(self.0, o.0) })
        }
        #[inline(always)]
        unsafe fn add_to_f64(self, acc: *mut f64) {
            unsafe {
                let lo = _mm_cvtps_pd(self.0);
                let hi = _mm_cvtps_pd(_mm_movehl_ps(self.0, self.0));
                _mm_storeu_pd(acc, _mm_add_pd(_mm_loadu_pd(acc), lo));
                _mm_storeu_pd(acc.add(2), _mm_add_pd(_mm_loadu_pd(acc.add(2)), hi));
            }
        }
    }

    /// AVX2, 8 lanes.
    #[derive(Clone, Copy)]
    pub struct Avx2(__m256);
    ops!(
        Avx2,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps
    );

    // SAFETY: as for Sse2.
    impl Lanes for Avx2 {
        const N: usize = 8;
        named_ops!(
            Avx2,
            _mm256_set1_ps,
            _mm256_loadu_ps,
            _mm256_storeu_ps,
            _mm256_sqrt_ps,
            _mm256_max_ps,
            _mm256_and_ps
        );
        #[inline(always)]
        fn select(self, new: Self, mask: Self) -> Self {
            Avx2(unsafe { _mm256_blendv_ps(self.0, new.0, mask.0) })
        }
        #[inline(always)]
        fn shift_in(self, prev: Self) -> Self {
            unsafe {
                // [prev.hi, cur.lo], then per 128-bit half the 12-byte
                // shift of (cur : that).
                let t = _mm256_permute2f128_ps::<0x21>(prev.0, self.0);
                let r =
                    _mm256_alignr_epi8::<12>(_mm256_castps_si256(self.0), _mm256_castps_si256(t));
                Avx2(_mm256_castsi256_ps(r))
            }
        }
        #[inline(always)]
        fn all_zero(self) -> bool {
            unsafe {
                let eq = _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, _mm256_setzero_ps());
                _mm256_movemask_ps(eq) == 0xff
            }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            Avx2(unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        unsafe fn add_to_f64(self, acc: *mut f64) {
            unsafe {
                let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(self.0));
                let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(self.0));
                _mm256_storeu_pd(acc, _mm256_add_pd(_mm256_loadu_pd(acc), lo));
                _mm256_storeu_pd(acc.add(4), _mm256_add_pd(_mm256_loadu_pd(acc.add(4)), hi));
            }
        }
    }

    /// AVX-512 F/DQ, 16 lanes.
    #[derive(Clone, Copy)]
    pub struct Avx512(__m512);
    ops!(
        Avx512,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps
    );

    // SAFETY: as for Sse2.
    impl Lanes for Avx512 {
        const N: usize = 16;
        named_ops!(
            Avx512,
            _mm512_set1_ps,
            _mm512_loadu_ps,
            _mm512_storeu_ps,
            _mm512_sqrt_ps,
            _mm512_max_ps,
            _mm512_and_ps
        );
        #[inline(always)]
        fn select(self, new: Self, mask: Self) -> Self {
            Avx512(unsafe {
                _mm512_or_ps(
                    _mm512_and_ps(mask.0, new.0),
                    _mm512_andnot_ps(mask.0, self.0),
                )
            })
        }
        #[inline(always)]
        fn shift_in(self, prev: Self) -> Self {
            unsafe {
                // Lanes 15 of prev and 0..14 of cur: the 15-lane shift of
                // (cur : prev).
                let r = _mm512_alignr_epi32::<15>(
                    _mm512_castps_si512(self.0),
                    _mm512_castps_si512(prev.0),
                );
                Avx512(_mm512_castsi512_ps(r))
            }
        }
        #[inline(always)]
        fn all_zero(self) -> bool {
            unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, _mm512_setzero_ps()) == 0xffff }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            unsafe {
                let k = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, o.0);
                Avx512(_mm512_castsi512_ps(_mm512_movm_epi32(k)))
            }
        }
        #[inline(always)]
        unsafe fn add_to_f64(self, acc: *mut f64) {
            unsafe {
                let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(self.0));
                let hi = _mm512_cvtps_pd(_mm512_extractf32x8_ps::<1>(self.0));
                _mm512_storeu_pd(acc, _mm512_add_pd(_mm512_loadu_pd(acc), lo));
                _mm512_storeu_pd(acc.add(8), _mm512_add_pd(_mm512_loadu_pd(acc.add(8)), hi));
            }
        }
    }
}
