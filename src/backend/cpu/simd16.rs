//! Sixteen lanes in one AVX-512 register, for CPUs that have AVX-512 F, VL, DQ and BW.
//!
//! Each operation is the one `wide`'s `f32x8` runs on AVX2, on sixteen lanes: the same
//! IEEE arithmetic (add, multiply, divide, square root, fused multiply-add, floor,
//! conversions), the same NaN and signed-zero behaviour of max/min and blends (a blend
//! takes each lane's mask sign bit, as `vblendvps`), and negation as `0 − x`, as `wide`
//! has it. So a lane computes the same bits in either width.
//!
//! # Safety
//!
//! The types are private to the CPU backend and are only made inside code that runs after
//! [`super::has_avx512`] found the features; every intrinsic below relies on that.

// The trait mirrors `wide`'s method names.
#![allow(clippy::wrong_self_convention)]

use super::simd::{LaneInts, LaneWords, Lanes};
use core::arch::x86_64::*;
use core::ops::{
    Add, AddAssign, BitAnd, BitAndAssign, BitOr, BitOrAssign, BitXor, Div, DivAssign, Mul,
    MulAssign, Neg, Not, Sub,
};

/// Sixteen f32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct F32x16(pub __m512);

/// Sixteen u32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct U32x16(pub __m512i);

/// Sixteen i32 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct I32x16(pub __m512i);

/// Runs `f`, which uses AVX-512 intrinsics; see the module's safety note.
macro_rules! avx512 {
    ($e:expr) => {
        // SAFETY: these types only exist where the CPU has AVX-512 F/VL/DQ/BW (module docs).
        unsafe { $e }
    };
}

impl F32x16 {
    /// The mask of lanes whose sign bit is set (how `vblendvps` reads a mask).
    #[inline(always)]
    fn sign_mask(self) -> __mmask16 {
        avx512!(_mm512_movepi32_mask(_mm512_castps_si512(self.0)))
    }

    /// A float mask (all bits set) from a mask register.
    #[inline(always)]
    fn from_mask(k: __mmask16) -> Self {
        F32x16(avx512!(_mm512_castsi512_ps(_mm512_movm_epi32(k))))
    }

    /// The low and high eight lanes.
    #[inline(always)]
    pub fn halves(self) -> [wide::f32x8; 2] {
        let lo = avx512!(_mm512_castps512_ps256(self.0));
        let hi = avx512!(_mm512_extractf32x8_ps::<1>(self.0));
        // SAFETY: __m256 and f32x8 are both 32 bytes of plain f32 data.
        unsafe {
            [
                core::mem::transmute::<__m256, wide::f32x8>(lo),
                core::mem::transmute::<__m256, wide::f32x8>(hi),
            ]
        }
    }

    #[inline(always)]
    fn is_inf(self) -> Self {
        // Positive or negative infinity.
        F32x16::from_mask(avx512!(_mm512_fpclass_ps_mask::<0x18>(self.0)))
    }

    #[inline(always)]
    fn cmp_ge(self, rhs: Self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_GE_OQ>(self.0, rhs.0)))
    }

    #[inline(always)]
    fn cmp_eq(self, rhs: Self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, rhs.0)))
    }

    #[inline(always)]
    fn is_nan(self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_UNORD_Q>(self.0, self.0)))
    }

    /// `wide`'s `mul_add`: fused where the build's target has FMA (as `wide`'s is), else a
    /// multiply and an add, so `atan2` keeps the scalar twin's bits in a baseline build too.
    #[inline(always)]
    fn mul_add(self, m: Self, a: Self) -> Self {
        #[cfg(target_feature = "fma")]
        {
            F32x16(avx512!(_mm512_fmadd_ps(self.0, m.0, a.0)))
        }
        #[cfg(not(target_feature = "fma"))]
        {
            self * m + a
        }
    }
}

macro_rules! float_binop {
    ($tr:ident, $f:ident, $as:ident, $fa:ident, $intr:ident) => {
        impl $tr for F32x16 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                F32x16(avx512!($intr(self.0, rhs.0)))
            }
        }
        impl $as for F32x16 {
            #[inline(always)]
            fn $fa(&mut self, rhs: Self) {
                *self = $tr::$f(*self, rhs);
            }
        }
    };
}
float_binop!(Add, add, AddAssign, add_assign, _mm512_add_ps);
float_binop!(Mul, mul, MulAssign, mul_assign, _mm512_mul_ps);
float_binop!(Div, div, DivAssign, div_assign, _mm512_div_ps);
float_binop!(BitAnd, bitand, BitAndAssign, bitand_assign, _mm512_and_ps);
float_binop!(BitOr, bitor, BitOrAssign, bitor_assign, _mm512_or_ps);

impl Sub for F32x16 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, rhs: Self) -> Self {
        F32x16(avx512!(_mm512_sub_ps(self.0, rhs.0)))
    }
}

impl Neg for F32x16 {
    type Output = Self;
    /// `0 − x`, as `wide` negates (so −(+0) is +0).
    #[inline(always)]
    fn neg(self) -> Self {
        F32x16(avx512!(_mm512_sub_ps(_mm512_setzero_ps(), self.0)))
    }
}

impl Not for F32x16 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        F32x16(avx512!(_mm512_castsi512_ps(_mm512_xor_si512(
            _mm512_castps_si512(self.0),
            _mm512_set1_epi32(-1)
        ))))
    }
}

impl Lanes for F32x16 {
    type U = U32x16;
    type I = I32x16;
    type Array = [f32; 16];
    const WIDTH: usize = 16;
    // SAFETY: an all-zero bit pattern is a valid __m512 (plain f32 data).
    const ZERO: Self = F32x16(unsafe { core::mem::transmute::<[f32; 16], __m512>([0.0; 16]) });
    #[inline(always)]
    fn splat(v: f32) -> Self {
        F32x16(avx512!(_mm512_set1_ps(v)))
    }
    #[inline(always)]
    fn cmp_lt(self, rhs: Self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn cmp_gt(self, rhs: Self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn cmp_le(self, rhs: Self) -> Self {
        F32x16::from_mask(avx512!(_mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, rhs.0)))
    }
    #[inline(always)]
    fn blend(self, t: Self, f: Self) -> Self {
        F32x16(avx512!(_mm512_mask_blend_ps(self.sign_mask(), f.0, t.0)))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F32x16(avx512!(_mm512_sqrt_ps(self.0)))
    }
    #[inline(always)]
    fn floor(self) -> Self {
        // Round toward −∞, no precision exception: `vroundps`'s floor.
        F32x16(avx512!(_mm512_roundscale_ps::<0x09>(self.0)))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F32x16(avx512!(_mm512_castsi512_ps(_mm512_and_si512(
            _mm512_castps_si512(self.0),
            _mm512_set1_epi32(i32::MAX)
        ))))
    }
    /// `wide::f32x8::atan2`, operation for operation.
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        let s = F32x16::splat;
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
        re = (x | y).cmp_eq(F32x16::ZERO).blend(F32x16::ZERO, re);
        // `sign_bit()` masks are all ones or zeros, so the sign bits themselves blend alike.
        re = x.blend(s(core::f32::consts::PI) - re, re);
        y.blend(-re, re)
    }
    #[inline(always)]
    fn is_finite(self) -> Self {
        // Neither NaN (quiet, signalling) nor ±infinity.
        !F32x16::from_mask(avx512!(_mm512_fpclass_ps_mask::<0x99>(self.0)))
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.sign_mask() != 0
    }
    crate::kernels::lanes::mask_logic_by_bit_ops!(and, or, and_not);
    #[inline(always)]
    fn fast_max(self, rhs: Self) -> Self {
        F32x16(avx512!(_mm512_max_ps(self.0, rhs.0)))
    }
    #[inline(always)]
    fn fast_min(self, rhs: Self) -> Self {
        F32x16(avx512!(_mm512_min_ps(self.0, rhs.0)))
    }
    #[inline(always)]
    fn max(self, rhs: Self) -> Self {
        rhs.is_nan().blend(self, self.fast_max(rhs))
    }
    #[inline(always)]
    fn fast_round_int(self) -> I32x16 {
        I32x16(avx512!(_mm512_cvtps_epi32(self.0)))
    }
    #[inline(always)]
    fn to_bits(self) -> U32x16 {
        U32x16(avx512!(_mm512_castps_si512(self.0)))
    }
    #[inline(always)]
    fn from_bits(u: U32x16) -> Self {
        F32x16(avx512!(_mm512_castsi512_ps(u.0)))
    }
    #[inline(always)]
    fn to_ints(self) -> I32x16 {
        I32x16(avx512!(_mm512_castps_si512(self.0)))
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 16] {
        let mut out = [0.0f32; 16];
        avx512!(_mm512_storeu_ps(out.as_mut_ptr(), self.0));
        out
    }
}

macro_rules! int_binop {
    ($t:ident, $tr:ident, $f:ident, $intr:ident) => {
        impl $tr for $t {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                $t(avx512!($intr(self.0, rhs.0)))
            }
        }
    };
}
int_binop!(U32x16, Add, add, _mm512_add_epi32);
int_binop!(U32x16, BitXor, bitxor, _mm512_xor_si512);
int_binop!(U32x16, BitAnd, bitand, _mm512_and_si512);
int_binop!(U32x16, BitOr, bitor, _mm512_or_si512);
int_binop!(I32x16, Add, add, _mm512_add_epi32);
int_binop!(I32x16, Sub, sub, _mm512_sub_epi32);
int_binop!(I32x16, BitAnd, bitand, _mm512_and_si512);

impl LaneWords for U32x16 {
    type F = F32x16;
    type I = I32x16;
    #[inline(always)]
    fn splat(v: u32) -> Self {
        U32x16(avx512!(_mm512_set1_epi32(v as i32)))
    }
    #[inline(always)]
    fn iota() -> Self {
        U32x16(avx512!(_mm512_setr_epi32(
            0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15
        )))
    }
    #[inline(always)]
    fn shr<const S: i32>(self) -> Self {
        // A logical shift, as `wide`'s on u32 lanes.
        U32x16(avx512!(_mm512_srl_epi32(self.0, _mm_cvtsi32_si128(S))))
    }
    /// Two `vpmuludq` and a blend, as the eight-lane version.
    #[inline(always)]
    fn mul_hi_lo(self, m: u32) -> (Self, Self) {
        avx512!({
            let mv = _mm512_set1_epi64(m as i64);
            let even = _mm512_mul_epu32(self.0, mv);
            let odd = _mm512_mul_epu32(_mm512_srli_epi64::<32>(self.0), mv);
            let hi = _mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64::<32>(even), odd);
            let lo = _mm512_mask_blend_epi32(0xAAAA, even, _mm512_slli_epi64::<32>(odd));
            (U32x16(hi), U32x16(lo))
        })
    }
    #[inline(always)]
    fn to_floats(self) -> F32x16 {
        F32x16(avx512!(_mm512_castsi512_ps(self.0)))
    }
    #[inline(always)]
    fn to_ints(self) -> I32x16 {
        I32x16(self.0)
    }
}

impl LaneInts for I32x16 {
    type F = F32x16;
    #[inline(always)]
    fn splat(v: i32) -> Self {
        I32x16(avx512!(_mm512_set1_epi32(v)))
    }
    #[inline(always)]
    fn round_float(self) -> F32x16 {
        F32x16(avx512!(_mm512_cvtepi32_ps(self.0)))
    }
    #[inline(always)]
    fn cmp_eq_mask(self, rhs: Self) -> F32x16 {
        F32x16::from_mask(avx512!(_mm512_cmpeq_epi32_mask(self.0, rhs.0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::has_avx512;
    use crate::kernels::rng::{normal4, seed_key};
    use wide::f32x8;

    /// Sixteen lanes from two eight-lane halves.
    fn join(lo: [f32; 8], hi: [f32; 8]) -> F32x16 {
        let mut a = [0.0f32; 16];
        a[..8].copy_from_slice(&lo);
        a[8..].copy_from_slice(&hi);
        F32x16(avx512!(_mm512_loadu_ps(a.as_ptr())))
    }

    fn bits(a: &[f32]) -> Vec<u32> {
        a.iter().map(|v| v.to_bits()).collect()
    }

    /// Each half of a sixteen-lane operation against `wide`'s eight-lane one, bit for bit.
    fn same(
        what: &str,
        inputs: &[[f32; 8]],
        f16: impl Fn(&[F32x16]) -> F32x16,
        f8: impl Fn(&[f32x8]) -> f32x8,
    ) {
        // Sixteen lanes hold the inputs twice over, the second half rotated by one lane.
        let rotated: Vec<[f32; 8]> = inputs
            .iter()
            .map(|a| core::array::from_fn(|i| a[(i + 1) % 8]))
            .collect();
        let wide16: Vec<F32x16> = inputs
            .iter()
            .zip(&rotated)
            .map(|(a, b)| join(*a, *b))
            .collect();
        let lo: Vec<f32x8> = inputs.iter().map(|a| f32x8::from(*a)).collect();
        let hi: Vec<f32x8> = rotated.iter().map(|a| f32x8::from(*a)).collect();
        let got = f16(&wide16).to_array();
        let want: Vec<f32> = f8(&lo)
            .to_array()
            .into_iter()
            .chain(f8(&hi).to_array())
            .collect();
        assert_eq!(bits(&got), bits(&want), "{what}: {got:?} vs {want:?}");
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

    #[test]
    fn sixteen_lanes_compute_the_eight_lane_bits() {
        if !has_avx512() {
            eprintln!("no AVX-512 on this CPU: sixteen-lane kernels unused, test skipped");
            return;
        }
        let a = SPECIAL;
        let b: [f32; 8] = [0.0, 3.0, f32::INFINITY, -0.0, 2.0, f32::NAN, -2.25, -1.0];
        let c: [f32; 8] = [0.7, -0.3, 4.0, 1.0, -5.0, 0.25, 9.0, -0.0];
        let ins = [a, b, c];
        same("atan2", &ins, |v| v[0].atan2(v[1]), |v| v[0].atan2(v[1]));
        same(
            "atan2 swapped",
            &ins,
            |v| v[1].atan2(v[0]),
            |v| v[1].atan2(v[0]),
        );
        same(
            "atan2 finite",
            &ins,
            |v| v[2].atan2(v[1]),
            |v| v[2].atan2(v[1]),
        );
        same("neg", &ins, |v| -v[0], |v| -v[0]);
        same("max", &ins, |v| v[0].max(v[1]), |v| v[0].max(v[1]));
        same(
            "fast_max",
            &ins,
            |v| v[0].fast_max(v[1]),
            |v| v[0].fast_max(v[1]),
        );
        same(
            "fast_min",
            &ins,
            |v| v[1].fast_min(v[0]),
            |v| v[1].fast_min(v[0]),
        );
        same("floor", &ins, |v| v[2].floor(), |v| v[2].floor());
        same("sqrt", &ins, |v| v[0].sqrt(), |v| v[0].sqrt());
        same("abs", &ins, |v| v[0].abs(), |v| v[0].abs());
        same(
            "blend on a compare",
            &ins,
            |v| v[0].cmp_lt(v[1]).blend(v[2], v[0]),
            |v| v[0].cmp_lt(v[1]).blend(v[2], v[0]),
        );
        same(
            "masks",
            &ins,
            |v| (v[0].is_finite() & !v[1].cmp_le(v[2])) | v[0].cmp_gt(v[2]),
            |v| (v[0].is_finite() & !v[1].cmp_le(v[2])) | v[0].cmp_gt(v[2]),
        );
        // The noise, against the scalar twin, where the counter wraps too.
        let key = seed_key(0xDEAD_BEEF);
        for first in [0u32, 16, 4096, u32::MAX - 15, u32::MAX - 7] {
            for step in [0u32, 7, 19] {
                let z = crate::kernels::rng::normal4::<F32x16>(key, 1 << 33, first, step);
                for lane in 0..16u32 {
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
