//! The lane operations the rollout kernels use, as a trait, so that one generic kernel
//! (`crate::kernels`) runs one sample (`f32`: the scalar twin), eight lanes (`wide`'s
//! `f32x8`, any x86-64-v3 or other target) or sixteen (`simd16`, AVX-512 only, private to
//! the CPU backend).
//!
//! Every method is the same IEEE operation on every lane whatever the width (a lane of a
//! sixteen-wide run computes the same bits as the eight-wide run of that sample); masks are
//! float vectors with all bits set where true, as in `wide`.

// The trait mirrors `wide`'s method names, so the kernels read as they did on f32x8.
#![allow(clippy::wrong_self_convention)]

use core::ops::{Add, AddAssign, BitAnd, BitOr, BitXor, Div, DivAssign, Mul, MulAssign, Neg, Sub};
use wide::{f32x8, i32x8, u32x8, CmpEq, CmpGt, CmpLe, CmpLt};

/// Float lanes.
pub trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + MulAssign
    + DivAssign
{
    /// The same lanes as 32-bit words.
    type U: LaneWords<F = Self, I = Self::I>;
    /// The same lanes as signed integers.
    type I: LaneInts<F = Self>;
    /// The lanes as an array.
    type Array: AsRef<[f32]>;
    /// Lanes per vector.
    const WIDTH: usize;
    /// All lanes 0.
    const ZERO: Self;
    /// `v` in every lane.
    fn splat(v: f32) -> Self;
    /// `self < rhs` per lane (a mask).
    fn cmp_lt(self, rhs: Self) -> Self;
    /// `self > rhs` per lane.
    fn cmp_gt(self, rhs: Self) -> Self;
    /// `self <= rhs` per lane.
    fn cmp_le(self, rhs: Self) -> Self;
    /// `t` where the mask `self` is set, else `f`.
    fn blend(self, t: Self, f: Self) -> Self;
    /// Square root (correctly rounded).
    fn sqrt(self) -> Self;
    /// Round toward −∞.
    fn floor(self) -> Self;
    /// Clears the sign bit.
    fn abs(self) -> Self;
    /// `wide`'s `f32x8::atan2` (Agner Fog's vector class library), operation for operation.
    fn atan2(self, x: Self) -> Self;
    /// Where neither infinite nor NaN (a mask).
    fn is_finite(self) -> Self;
    /// Whether any lane of the mask is set.
    fn any(self) -> bool;
    /// Both masks (`self & rhs`).
    fn and(self, rhs: Self) -> Self;
    /// Either mask (`self | rhs`).
    fn or(self, rhs: Self) -> Self;
    /// `self` and not `rhs` (`self & !rhs`).
    fn and_not(self, rhs: Self) -> Self;
    /// `vmaxps self, rhs`: `self > rhs ? self : rhs`.
    fn fast_max(self, rhs: Self) -> Self;
    /// `vminps self, rhs`: `self < rhs ? self : rhs`.
    fn fast_min(self, rhs: Self) -> Self;
    /// `wide`'s `max`: the larger, `self` where `rhs` is NaN.
    fn max(self, rhs: Self) -> Self;
    /// Conversion to integers at the current rounding (nearest), no range guards.
    fn fast_round_int(self) -> Self::I;
    /// The bits as words.
    fn to_bits(self) -> Self::U;
    /// Words as bits.
    fn from_bits(u: Self::U) -> Self;
    /// The bits as signed integers.
    fn to_ints(self) -> Self::I;
    /// The lanes.
    fn to_array(self) -> Self::Array;
}

/// 32-bit word lanes (Philox's counters).
pub trait LaneWords:
    Copy + Add<Output = Self> + BitXor<Output = Self> + BitAnd<Output = Self> + BitOr<Output = Self>
{
    /// The float lanes of this width.
    type F;
    /// The integer lanes of this width.
    type I;
    /// `v` in every lane.
    fn splat(v: u32) -> Self;
    /// 0, 1, 2, … per lane.
    fn iota() -> Self;
    /// Logical shift right by `S`.
    fn shr<const S: i32>(self) -> Self;
    /// High and low words of `self · m` per lane.
    fn mul_hi_lo(self, m: u32) -> (Self, Self);
    /// The bits as floats.
    fn to_floats(self) -> Self::F;
    /// The bits as signed integers.
    fn to_ints(self) -> Self::I;
}

/// Signed 32-bit integer lanes.
pub trait LaneInts: Copy + Add<Output = Self> + Sub<Output = Self> + BitAnd<Output = Self> {
    /// The float lanes of this width.
    type F;
    /// `v` in every lane.
    fn splat(v: i32) -> Self;
    /// Exact conversion to floats (the values fit 24 bits).
    fn round_float(self) -> Self::F;
    /// `self == rhs` per lane, as a float mask.
    fn cmp_eq_mask(self, rhs: Self) -> Self::F;
}

/// [`Lanes`]' mask logic as the vector type's own bit operators, for types whose masks
/// are their bits: `and`, `or` and (when named) `and_not`.
macro_rules! mask_logic_by_bit_ops {
    (and, or) => {
        #[inline(always)]
        fn and(self, rhs: Self) -> Self {
            self & rhs
        }
        #[inline(always)]
        fn or(self, rhs: Self) -> Self {
            self | rhs
        }
    };
    (and, or, and_not) => {
        $crate::kernels::lanes::mask_logic_by_bit_ops!(and, or);
        #[inline(always)]
        fn and_not(self, rhs: Self) -> Self {
            self & !rhs
        }
    };
}
pub(crate) use mask_logic_by_bit_ops;

impl Lanes for f32x8 {
    type U = u32x8;
    type I = i32x8;
    type Array = [f32; 8];
    const WIDTH: usize = 8;
    const ZERO: Self = f32x8::ZERO;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        f32x8::splat(v)
    }
    #[inline(always)]
    fn cmp_lt(self, rhs: Self) -> Self {
        CmpLt::cmp_lt(self, rhs)
    }
    #[inline(always)]
    fn cmp_gt(self, rhs: Self) -> Self {
        CmpGt::cmp_gt(self, rhs)
    }
    #[inline(always)]
    fn cmp_le(self, rhs: Self) -> Self {
        CmpLe::cmp_le(self, rhs)
    }
    #[inline(always)]
    fn blend(self, t: Self, f: Self) -> Self {
        f32x8::blend(self, t, f)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32x8::sqrt(self)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        f32x8::floor(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32x8::abs(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f32x8::atan2(self, x)
    }
    #[inline(always)]
    fn is_finite(self) -> Self {
        f32x8::is_finite(self)
    }
    #[inline(always)]
    fn any(self) -> bool {
        f32x8::any(self)
    }
    mask_logic_by_bit_ops!(and, or, and_not);
    #[inline(always)]
    fn fast_max(self, rhs: Self) -> Self {
        f32x8::fast_max(self, rhs)
    }
    #[inline(always)]
    fn fast_min(self, rhs: Self) -> Self {
        f32x8::fast_min(self, rhs)
    }
    #[inline(always)]
    fn max(self, rhs: Self) -> Self {
        f32x8::max(self, rhs)
    }
    #[inline(always)]
    fn fast_round_int(self) -> i32x8 {
        f32x8::fast_round_int(self)
    }
    #[inline(always)]
    fn to_bits(self) -> u32x8 {
        bytemuck::cast(self)
    }
    #[inline(always)]
    fn from_bits(u: u32x8) -> Self {
        bytemuck::cast(u)
    }
    #[inline(always)]
    fn to_ints(self) -> i32x8 {
        bytemuck::cast(self)
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 8] {
        f32x8::to_array(self)
    }
}

impl LaneWords for u32x8 {
    type F = f32x8;
    type I = i32x8;
    #[inline(always)]
    fn splat(v: u32) -> Self {
        u32x8::splat(v)
    }
    #[inline(always)]
    fn iota() -> Self {
        u32x8::from([0, 1, 2, 3, 4, 5, 6, 7])
    }
    #[inline(always)]
    fn shr<const S: i32>(self) -> Self {
        self >> S
    }
    /// On AVX2, two `vpmuludq` and a blend give both halves; `wide`'s `mul_keep_high`
    /// shuffles through memory and the low half would cost a slow `vpmulld`.
    #[inline(always)]
    fn mul_hi_lo(self, m: u32) -> (Self, Self) {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
        {
            use core::arch::x86_64::*;
            // SAFETY: the avx2 target feature is enabled at compile time (cfg above), and
            // u32x8 and __m256i are both 32 bytes of plain integer data.
            unsafe {
                let av: __m256i = core::mem::transmute::<u32x8, __m256i>(self);
                let mv = _mm256_set1_epi64x(m as i64);
                let even = _mm256_mul_epu32(av, mv);
                let odd = _mm256_mul_epu32(_mm256_srli_epi64::<32>(av), mv);
                let hi = _mm256_blend_epi32::<0b1010_1010>(_mm256_srli_epi64::<32>(even), odd);
                let lo = _mm256_blend_epi32::<0b1010_1010>(even, _mm256_slli_epi64::<32>(odd));
                (
                    core::mem::transmute::<__m256i, u32x8>(hi),
                    core::mem::transmute::<__m256i, u32x8>(lo),
                )
            }
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
        {
            let mv = u32x8::splat(m);
            (self.mul_keep_high(mv), self * mv)
        }
    }
    #[inline(always)]
    fn to_floats(self) -> f32x8 {
        bytemuck::cast(self)
    }
    #[inline(always)]
    fn to_ints(self) -> i32x8 {
        bytemuck::cast(self)
    }
}

impl LaneInts for i32x8 {
    type F = f32x8;
    #[inline(always)]
    fn splat(v: i32) -> Self {
        i32x8::splat(v)
    }
    #[inline(always)]
    fn round_float(self) -> f32x8 {
        i32x8::round_float(self)
    }
    #[inline(always)]
    fn cmp_eq_mask(self, rhs: Self) -> f32x8 {
        bytemuck::cast(CmpEq::cmp_eq(self, rhs))
    }
}

/// A mask lane of one sample: all bits set where true, as a vector lane's.
#[inline(always)]
fn mask1(b: bool) -> f32 {
    f32::from_bits(if b { u32::MAX } else { 0 })
}

/// One sample: the scalar twin. Every method is the IEEE operation a vector lane does
/// (`atan2` runs `wide`'s own on one lane), so a sample's bits do not depend on the width.
impl Lanes for f32 {
    type U = u32;
    type I = i32;
    type Array = [f32; 1];
    const WIDTH: usize = 1;
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn splat(v: f32) -> Self {
        v
    }
    #[inline(always)]
    fn cmp_lt(self, rhs: Self) -> Self {
        mask1(self < rhs)
    }
    #[inline(always)]
    fn cmp_gt(self, rhs: Self) -> Self {
        mask1(self > rhs)
    }
    #[inline(always)]
    fn cmp_le(self, rhs: Self) -> Self {
        mask1(self <= rhs)
    }
    /// As `vblendvps`: the mask's sign bit picks.
    #[inline(always)]
    fn blend(self, t: Self, f: Self) -> Self {
        if self.is_sign_negative() {
            t
        } else {
            f
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        f32::floor(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f32x8::atan2(f32x8::splat(self), f32x8::splat(x)).to_array()[0]
    }
    #[inline(always)]
    fn is_finite(self) -> Self {
        mask1(f32::is_finite(self))
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.is_sign_negative()
    }
    #[inline(always)]
    fn and(self, rhs: Self) -> Self {
        f32::from_bits(self.to_bits() & rhs.to_bits())
    }
    #[inline(always)]
    fn or(self, rhs: Self) -> Self {
        f32::from_bits(self.to_bits() | rhs.to_bits())
    }
    #[inline(always)]
    fn and_not(self, rhs: Self) -> Self {
        f32::from_bits(self.to_bits() & !rhs.to_bits())
    }
    #[inline(always)]
    fn fast_max(self, rhs: Self) -> Self {
        if self > rhs {
            self
        } else {
            rhs
        }
    }
    #[inline(always)]
    fn fast_min(self, rhs: Self) -> Self {
        if self < rhs {
            self
        } else {
            rhs
        }
    }
    #[inline(always)]
    fn max(self, rhs: Self) -> Self {
        if rhs.is_nan() {
            self
        } else {
            self.fast_max(rhs)
        }
    }
    #[inline(always)]
    fn fast_round_int(self) -> i32 {
        self.round_ties_even() as i32
    }
    #[inline(always)]
    fn to_bits(self) -> u32 {
        f32::to_bits(self)
    }
    #[inline(always)]
    fn from_bits(u: u32) -> Self {
        f32::from_bits(u)
    }
    #[inline(always)]
    fn to_ints(self) -> i32 {
        f32::to_bits(self) as i32
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 1] {
        [self]
    }
}

impl LaneWords for u32 {
    type F = f32;
    type I = i32;
    #[inline(always)]
    fn splat(v: u32) -> Self {
        v
    }
    #[inline(always)]
    fn iota() -> Self {
        0
    }
    #[inline(always)]
    fn shr<const S: i32>(self) -> Self {
        self >> S
    }
    #[inline(always)]
    fn mul_hi_lo(self, m: u32) -> (Self, Self) {
        let p = (self as u64) * (m as u64);
        ((p >> 32) as u32, p as u32)
    }
    #[inline(always)]
    fn to_floats(self) -> f32 {
        f32::from_bits(self)
    }
    #[inline(always)]
    fn to_ints(self) -> i32 {
        self as i32
    }
}

impl LaneInts for i32 {
    type F = f32;
    #[inline(always)]
    fn splat(v: i32) -> Self {
        v
    }
    #[inline(always)]
    fn round_float(self) -> f32 {
        self as f32
    }
    #[inline(always)]
    fn cmp_eq_mask(self, rhs: Self) -> f32 {
        mask1(self == rhs)
    }
}
