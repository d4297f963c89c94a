//! Eight lanes in one AVX2 register, for CPUs that have AVX2 and FMA, chosen at run time.
//!
//! `wide`'s `f32x8` picks its implementation when the crate is compiled (by
//! `cfg(target_feature)`), so a crate that depends on quadmppi with default flags gets
//! pairs of SSE registers even on an AVX2 CPU. This type is the AVX2 `f32x8` written with
//! `core::arch` intrinsics, so code built for the x86-64 baseline still runs AVX2 inside
//! `#[target_feature(enable = "avx2,fma")]` functions (see `super::LaneIsa`).
//!
//! Each operation is the one `wide`'s `f32x8` runs: the same IEEE arithmetic (add,
//! multiply, divide, square root, floor, conversions), the same NaN and signed-zero
//! behaviour of max/min and blends (a blend takes each lane's mask sign bit, as
//! `vblendvps`), negation as `0 − x`, and `atan2` operation for operation. Its fused
//! multiply-adds (inside `atan2` only) fuse exactly when `wide`'s do, that is when the
//! build's target has FMA: the scalar twin runs `wide`'s `atan2`, so a lane computes the
//! same bits as the scalar twin of the same build, whatever the build's target.
//!
//! # Safety
//!
//! The types are private to the CPU backend and are only made inside code that runs after
//! [`super::has_avx2_fma`] found the features; every intrinsic below relies on that.

// The trait mirrors `wide`'s method names.
#![allow(clippy::wrong_self_convention)]

use super::simd::{LaneInts, LaneWords, Lanes};
use core::arch::x86_64::*;
use core::ops::{
    Add, AddAssign, BitAnd, BitAndAssign, BitOr, BitOrAssign, BitXor, Div, DivAssign, Mul,
    MulAssign, Neg, Not, Sub,
};

/// Eight f32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct F32x8(pub __m256);

/// Eight u32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct U32x8(pub __m256i);

/// Eight i32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct I32x8(pub __m256i);

/// Runs an expression of AVX2/FMA intrinsics; see the module's safety note.
macro_rules! avx2 {
    ($e:expr) => {
        // SAFETY: these types only exist where the CPU has AVX2 and FMA (module docs).
        unsafe { $e }
    };
}

impl F32x8 {
    /// The lanes as `wide`'s type, which the kept noise is stored as.
    #[inline(always)]
    pub fn to_wide(self) -> wide::f32x8 {
        // SAFETY: __m256 and f32x8 are both 32 bytes of plain f32 data in lane order
        // (f32x8 is one __m256 or two __m128, low lanes first, whatever the target).
        unsafe { core::mem::transmute::<__m256, wide::f32x8>(self.0) }
    }

    /// Lanes from an array.
    #[cfg(test)]
    #[inline(always)]
    pub fn from_array(a: [f32; 8]) -> Self {
        F32x8(avx2!(_mm256_loadu_ps(a.as_ptr())))
    }

    #[inline(always)]
    fn is_inf(self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_EQ_OQ>(
            self.abs().0,
            _mm256_set1_ps(f32::INFINITY)
        )))
    }

    #[inline(always)]
    fn cmp_ge(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_GE_OQ>(self.0, rhs.0)))
    }

    #[inline(always)]
    fn cmp_eq(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, rhs.0)))
    }

    #[inline(always)]
    fn is_nan(self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_UNORD_Q>(self.0, self.0)))
    }

    /// `wide`'s `mul_add`: fused where the build's target has FMA (as `wide`'s is), else a
    /// multiply and an add, so `atan2` keeps the scalar twin's bits in either build.
    #[inline(always)]
    fn mul_add(self, m: Self, a: Self) -> Self {
        #[cfg(target_feature = "fma")]
        {
            F32x8(avx2!(_mm256_fmadd_ps(self.0, m.0, a.0)))
        }
        #[cfg(not(target_feature = "fma"))]
        {
            self * m + a
        }
    }
}

macro_rules! float_binop {
    ($tr:ident, $f:ident, $as:ident, $fa:ident, $intr:ident) => {
        impl $tr for F32x8 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                F32x8(avx2!($intr(self.0, rhs.0)))
            }
        }
        impl $as for F32x8 {
            #[inline(always)]
            fn $fa(&mut self, rhs: Self) {
                *self = $tr::$f(*self, rhs);
            }
        }
    };
}
float_binop!(Add, add, AddAssign, add_assign, _mm256_add_ps);
float_binop!(Mul, mul, MulAssign, mul_assign, _mm256_mul_ps);
float_binop!(Div, div, DivAssign, div_assign, _mm256_div_ps);
float_binop!(BitAnd, bitand, BitAndAssign, bitand_assign, _mm256_and_ps);
float_binop!(BitOr, bitor, BitOrAssign, bitor_assign, _mm256_or_ps);

impl Sub for F32x8 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_sub_ps(self.0, rhs.0)))
    }
}

impl Neg for F32x8 {
    type Output = Self;
    /// `0 − x`, as `wide` negates (so −(+0) is +0).
    #[inline(always)]
    fn neg(self) -> Self {
        F32x8(avx2!(_mm256_sub_ps(_mm256_setzero_ps(), self.0)))
    }
}

impl Not for F32x8 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        F32x8(avx2!(_mm256_castsi256_ps(_mm256_xor_si256(
            _mm256_castps_si256(self.0),
            _mm256_set1_epi32(-1)
        ))))
    }
}

impl Lanes for F32x8 {
    type U = U32x8;
    type I = I32x8;
    type Array = [f32; 8];
    const WIDTH: usize = 8;
    // SAFETY: an all-zero bit pattern is a valid __m256 (plain f32 data).
    const ZERO: Self = F32x8(unsafe { core::mem::transmute::<[f32; 8], __m256>([0.0; 8]) });
    #[inline(always)]
    fn splat(v: f32) -> Self {
        F32x8(avx2!(_mm256_set1_ps(v)))
    }
    #[inline(always)]
    fn cmp_lt(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn cmp_gt(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn cmp_le(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn blend(self, t: Self, f: Self) -> Self {
        F32x8(avx2!(_mm256_blendv_ps(f.0, t.0, self.0)))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F32x8(avx2!(_mm256_sqrt_ps(self.0)))
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // Round toward −∞, no precision exception: `vroundps`'s floor.
        F32x8(avx2!(_mm256_round_ps::<0x09>(self.0)))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F32x8(avx2!(_mm256_castsi256_ps(_mm256_and_si256(
            _mm256_castps_si256(self.0),
            _mm256_set1_epi32(i32::MAX)
        ))))
    }
    /// `wide::f32x8::atan2`, operation for operation.
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        let s = F32x8::splat;
        let y = self;
        let x1 = x.abs();
        let y1 = y.abs();
        let swapxy = y1.cmp_gt(x1);
        let mut x2 = swapxy.blend(y1, x1);
        let mut y2 = swapxy.blend(x1, y1);
        let both_infinite = x.is_inf() & y.is_inf();
        if both_infinite.any() {
            let minus_one = -s(1.0);
            x2 = both_infinite.blend(x2 & minus_one, x2);
            y2 = both_infinite.blend(y2 & minus_one, y2);
        }
        let t = y2 / x2;
        let notsmal = t.cmp_ge(s(core::f32::consts::SQRT_2) - s(1.0));
        let a = notsmal.blend(t - s(1.0), t);
        let b = notsmal.blend(t + s(1.0), s(1.0));
        let offset = notsmal & s(core::f32::consts::FRAC_PI_4);
        let z = a / b;
        let zz = z * z;
        // `polynomial_3!(zz, P0, P1, P2, P3)`.
        let zz2 = zz * zz;
        let mut re = s(8.053_744_6e-2)
            .mul_add(zz, s(-1.387_768_5e-1))
            .mul_add(zz2, s(1.997_771_1e-1).mul_add(zz, s(-3.333_295e-1)));
        re = re.mul_add(zz * z, z) + offset;
        re = swapxy.blend(s(core::f32::consts::FRAC_PI_2) - re, re);
        re = (x | y).cmp_eq(F32x8::ZERO).blend(F32x8::ZERO, re);
        // `sign_bit()` masks are all ones or zeros, so the sign bits themselves blend alike.
        re = x.blend(s(core::f32::consts::PI) - re, re);
        y.blend(-re, re)
    }
    #[inline(always)]
    fn is_finite(self) -> Self {
        // |x| < ∞ is false for NaN (unordered) and for ±∞.
        F32x8(avx2!(_mm256_cmp_ps::<_CMP_LT_OQ>(
            self.abs().0,
            _mm256_set1_ps(f32::INFINITY)
        )))
    }
    #[inline(always)]
    fn any(self) -> bool {
        avx2!(_mm256_movemask_ps(self.0)) != 0
    }
    crate::kernels::lanes::mask_logic_by_bit_ops!(and, or);
    #[inline(always)]
    fn and_not(self, rhs: Self) -> Self {
        // `vandnps` computes !a & b.
        F32x8(avx2!(_mm256_andnot_ps(rhs.0, self.0)))
    }
    #[inline(always)]
    fn fast_max(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_max_ps(self.0, rhs.0)))
    }
    #[inline(always)]
    fn fast_min(self, rhs: Self) -> Self {
        F32x8(avx2!(_mm256_min_ps(self.0, rhs.0)))
    }
    #[inline(always)]
    fn max(self, rhs: Self) -> Self {
        rhs.is_nan().blend(self, self.fast_max(rhs))
    }
    #[inline(always)]
    fn fast_round_int(self) -> I32x8 {
        I32x8(avx2!(_mm256_cvtps_epi32(self.0)))
    }
    #[inline(always)]
    fn to_bits(self) -> U32x8 {
        U32x8(avx2!(_mm256_castps_si256(self.0)))
    }
    #[inline(always)]
    fn from_bits(u: U32x8) -> Self {
        F32x8(avx2!(_mm256_castsi256_ps(u.0)))
    }
    #[inline(always)]
    fn to_ints(self) -> I32x8 {
        I32x8(avx2!(_mm256_castps_si256(self.0)))
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 8] {
        let mut out = [0.0f32; 8];
        avx2!(_mm256_storeu_ps(out.as_mut_ptr(), self.0));
        out
    }
}

macro_rules! int_binop {
    ($t:ident, $tr:ident, $f:ident, $intr:ident) => {
        impl $tr for $t {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                $t(avx2!($intr(self.0, rhs.0)))
            }
        }
    };
}
int_binop!(U32x8, Add, add, _mm256_add_epi32);
int_binop!(U32x8, BitXor, bitxor, _mm256_xor_si256);
int_binop!(U32x8, BitAnd, bitand, _mm256_and_si256);
int_binop!(U32x8, BitOr, bitor, _mm256_or_si256);
int_binop!(I32x8, Add, add, _mm256_add_epi32);
int_binop!(I32x8, Sub, sub, _mm256_sub_epi32);
int_binop!(I32x8, BitAnd, bitand, _mm256_and_si256);

impl LaneWords for U32x8 {
    type F = F32x8;
    type I = I32x8;
    #[inline(always)]
    fn splat(v: u32) -> Self {
        U32x8(avx2!(_mm256_set1_epi32(v as i32)))
    }
    #[inline(always)]
    fn iota() -> Self {
        U32x8(avx2!(_mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)))
    }
    #[inline(always)]
    fn shr<const S: i32>(self) -> Self {
        // A logical shift, as `wide`'s on u32 lanes.
        U32x8(avx2!(_mm256_srl_epi32(self.0, _mm_cvtsi32_si128(S))))
    }
    /// Two `vpmuludq` and a blend give both halves (`vpmulld` for the low half is slow).
    #[inline(always)]
    fn mul_hi_lo(self, m: u32) -> (Self, Self) {
        avx2!({
            let mv = _mm256_set1_epi64x(m as i64);
            let even = _mm256_mul_epu32(self.0, mv);
            let odd = _mm256_mul_epu32(_mm256_srli_epi64::<32>(self.0), mv);
            let hi = _mm256_blend_epi32::<0b1010_1010>(_mm256_srli_epi64::<32>(even), odd);
            let lo = _mm256_blend_epi32::<0b1010_1010>(even, _mm256_slli_epi64::<32>(odd));
            (U32x8(hi), U32x8(lo))
        })
    }
    #[inline(always)]
    fn to_floats(self) -> F32x8 {
        F32x8(avx2!(_mm256_castsi256_ps(self.0)))
    }
    #[inline(always)]
    fn to_ints(self) -> I32x8 {
        I32x8(self.0)
    }
}

impl LaneInts for I32x8 {
    type F = F32x8;
    #[inline(always)]
    fn splat(v: i32) -> Self {
        I32x8(avx2!(_mm256_set1_epi32(v)))
    }
    #[inline(always)]
    fn round_float(self) -> F32x8 {
        F32x8(avx2!(_mm256_cvtepi32_ps(self.0)))
    }
    #[inline(always)]
    fn cmp_eq_mask(self, rhs: Self) -> F32x8 {
        F32x8(avx2!(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
            self.0, rhs.0
        ))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::has_avx2_fma;
    use crate::kernels::rng::{normal4, seed_key};

    /// The bits, every NaN as one: a NaN's payload and quiet bit are not the kernels'
    /// concern (a non-finite cost is replaced whole), and they differ between builds of the
    /// scalar twin itself (`floorf` keeps a signalling NaN, `vroundss` quiets it).
    fn bits(a: &[f32]) -> Vec<u32> {
        a.iter()
            .map(|v| if v.is_nan() { u32::MAX } else { v.to_bits() })
            .collect()
    }

    /// A small deterministic generator (xorshift), so the inputs need no dependency.
    struct Words(u64);
    impl Words {
        fn next(&mut self) -> u32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 32) as u32
        }
        /// Any bit pattern one time in four (NaNs, infinities, subnormals), else a value
        /// of moderate size, where the kernels' arithmetic lives.
        fn float(&mut self) -> f32 {
            let w = self.next();
            if w.is_multiple_of(4) {
                f32::from_bits(self.next())
            } else {
                (self.next() as f32 / u32::MAX as f32 - 0.5) * [1e-3, 1.0, 40.0][w as usize % 3]
            }
        }
    }

    /// Each lane of an eight-lane operation against the scalar twin's (`f32` lanes).
    fn same(
        what: &str,
        inputs: &[[f32; 8]],
        f8: impl Fn(&[F32x8]) -> F32x8,
        f1: impl Fn(&[f32]) -> f32,
    ) {
        let v: Vec<F32x8> = inputs.iter().map(|a| F32x8::from_array(*a)).collect();
        let got = f8(&v).to_array();
        let want: Vec<f32> = (0..8)
            .map(|lane| f1(&inputs.iter().map(|a| a[lane]).collect::<Vec<_>>()))
            .collect();
        assert_eq!(
            bits(&got),
            bits(&want),
            "{what}: {got:?} vs {want:?} on {inputs:?}"
        );
    }

    const SPECIAL: [f32; 8] = [
        0.0,
        -0.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        1.5,
        -2.25,
        1e-39,
    ];

    /// Every lane operation on special values and on random ones.
    #[test]
    fn eight_avx2_lanes_compute_the_scalar_twins_bits() {
        if !has_avx2_fma() {
            eprintln!(
                "!!! no AVX2+FMA on this CPU: the AVX2 lanes are never used here, test SKIPPED"
            );
            return;
        }
        let mut words = Words(0x9E37_79B9_7F4A_7C15);
        let mut sets = vec![[
            SPECIAL,
            [0.0, 3.0, f32::INFINITY, -0.0, 2.0, f32::NAN, -2.25, -1.0],
            [0.7, -0.3, 4.0, 1.0, -5.0, 0.25, 9.0, -0.0],
        ]];
        for _ in 0..2000 {
            sets.push(core::array::from_fn(|_| {
                core::array::from_fn(|_| words.float())
            }));
        }
        for ins in &sets {
            same("add", ins, |v| v[0] + v[1], |v| v[0] + v[1]);
            same("sub", ins, |v| v[0] - v[1], |v| v[0] - v[1]);
            same("mul", ins, |v| v[0] * v[1], |v| v[0] * v[1]);
            same("div", ins, |v| v[0] / v[1], |v| v[0] / v[1]);
            // The lanes negate as 0 − x, as `wide` does, where `f32`'s `-` flips the sign:
            // they differ on the sign of a zero (and of a NaN), which no kernel reads.
            same("neg", ins, |v| -v[0], |v| 0.0 - v[0]);
            same(
                "atan2",
                ins,
                |v| v[0].atan2(v[1]),
                |v| Lanes::atan2(v[0], v[1]),
            );
            same(
                "atan2'",
                ins,
                |v| v[1].atan2(v[2]),
                |v| Lanes::atan2(v[1], v[2]),
            );
            same("max", ins, |v| v[0].max(v[1]), |v| Lanes::max(v[0], v[1]));
            same(
                "fast_max",
                ins,
                |v| v[0].fast_max(v[1]),
                |v| v[0].fast_max(v[1]),
            );
            same(
                "fast_min",
                ins,
                |v| v[1].fast_min(v[0]),
                |v| v[1].fast_min(v[0]),
            );
            same("floor", ins, |v| v[2].floor(), |v| Lanes::floor(v[2]));
            same("sqrt", ins, |v| v[0].sqrt(), |v| Lanes::sqrt(v[0]));
            same("abs", ins, |v| v[0].abs(), |v| Lanes::abs(v[0]));
            same(
                "blend on a compare",
                ins,
                |v| v[0].cmp_lt(v[1]).blend(v[2], v[0]),
                |v| v[0].cmp_lt(v[1]).blend(v[2], v[0]),
            );
            same(
                "masks",
                ins,
                |v| {
                    v[0].is_finite()
                        .and_not(v[1].cmp_le(v[2]))
                        .or(v[0].cmp_gt(v[2]))
                },
                |v| {
                    Lanes::is_finite(v[0])
                        .and_not(v[1].cmp_le(v[2]))
                        .or(v[0].cmp_gt(v[2]))
                },
            );
            // Integer conversions within range (out of range, `fast_round_int` is
            // unguarded by its contract and the twins need not agree).
            same(
                "integers",
                ins,
                |v| {
                    let s = F32x8::splat;
                    let t = v[1].is_finite().blend(v[1], F32x8::ZERO);
                    let t = t.fast_max(s(-1e6)).fast_min(s(1e6)) * s(3.0);
                    let i = t.fast_round_int();
                    let e = (i & I32x8::splat(0xfff)) - I32x8::splat(7) + i;
                    e.round_float() + e.cmp_eq_mask(I32x8::splat(-7)).and(v[0])
                },
                |v| {
                    let t = Lanes::is_finite(v[1]).blend(v[1], 0.0);
                    let t = t.fast_max(-1e6).fast_min(1e6) * 3.0;
                    let i = t.fast_round_int();
                    let e = (i & 0xfff) - 7 + i;
                    e.round_float() + e.cmp_eq_mask(-7).and(v[0])
                },
            );
        }
        // The noise, against the scalar twin, where the counter wraps too.
        let key = seed_key(0xDEAD_BEEF);
        for first in [0u32, 8, 4096, u32::MAX - 7, u32::MAX - 3] {
            for step in [0u32, 7, 19] {
                let z = normal4::<F32x8>(key, 1 << 33, first, step);
                for lane in 0..8u32 {
                    let scalar = normal4::<f32>(key, 1 << 33, first.wrapping_add(lane), step);
                    for ch in 0..4 {
                        assert_eq!(
                            z[ch].to_array()[lane as usize].to_bits(),
                            scalar[ch].to_bits(),
                            "sample {} step {step} channel {ch}",
                            first.wrapping_add(lane)
                        );
                    }
                }
            }
        }
    }
}
