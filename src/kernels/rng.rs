//! Counter-based normal noise: Philox4x32-10 followed by Box–Muller.
//!
//! CPU twin of `shaders/shared/rng.wgsl`. Every normal is a pure function of
//! (seed, iteration, sample, step, channel): the Philox counter is
//! `[sample, step, iteration_lo, iteration_hi]` and its key is the 64-bit seed split into two
//! words, so any backend, thread count or evaluation order draws the same numbers.
//! Written in the shader's style (u32 words, no 64-bit types in the round function's
//! interface) so the two read side by side, and from the words on once over a lane type
//! ([`Lanes`]: `f32` one sample, wider lanes consecutive samples).

use super::lanes::{LaneInts, LaneWords, Lanes};

const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

/// High and low 32-bit words of the 64-bit product `a · b`.
#[inline(always)]
pub fn mul_hi_lo(a: u32, b: u32) -> (u32, u32) {
    let p = (a as u64) * (b as u64);
    ((p >> 32) as u32, p as u32)
}

/// One Philox4x32 round.
#[inline(always)]
fn philox_round(c: [u32; 4], k: [u32; 2]) -> [u32; 4] {
    let (hi0, lo0) = mul_hi_lo(PHILOX_M0, c[0]);
    let (hi1, lo1) = mul_hi_lo(PHILOX_M1, c[2]);
    [hi1 ^ c[1] ^ k[0], lo1, hi0 ^ c[3] ^ k[1], lo0]
}

/// Philox4x32 with 10 rounds: four independent uniform 32-bit words from a counter and a key.
#[inline(always)]
pub fn philox4x32_10(counter: [u32; 4], key: [u32; 2]) -> [u32; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        }
        c = philox_round(c, k);
    }
    c
}

/// [`philox4x32_10`] for counters that differ only in word 0 (consecutive samples at one
/// step and iteration: `[c0, c1, c2, c3]` with c1..c3 shared), one per lane.
///
/// The first two rounds multiply a shared word, so half of each is one scalar product
/// instead of one per lane; integer operations are exact, so the words are the same.
#[inline(always)]
pub fn philox_samples<U: LaneWords>(c0: U, c1: u32, c2: u32, c3: u32, key: [u32; 2]) -> [U; 4] {
    let splat = U::splat;
    let mut k = key;
    // Round 0: words 1..3 are shared, so word 2's product and words 0 and 1 are scalars.
    let (hi0, lo0) = c0.mul_hi_lo(PHILOX_M0);
    let (hi1, lo1) = mul_hi_lo(PHILOX_M1, c2);
    let (s0, s1) = (hi1 ^ c1 ^ k[0], lo1);
    let (v2, v3) = (hi0 ^ splat(c3 ^ k[1]), lo0);
    // Round 1: now word 0 is shared.
    k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    let (hi0, lo0) = mul_hi_lo(PHILOX_M0, s0);
    let (hi1, lo1) = v2.mul_hi_lo(PHILOX_M1);
    let (v0, v1, v2, s3) = (hi1 ^ splat(s1 ^ k[0]), lo1, v3 ^ splat(hi0 ^ k[1]), lo0);
    // Round 2: word 3 is still shared.
    k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    let (hi0, lo0) = v0.mul_hi_lo(PHILOX_M0);
    let (hi1, lo1) = v2.mul_hi_lo(PHILOX_M1);
    let mut c = [hi1 ^ v1 ^ splat(k[0]), lo1, hi0 ^ splat(s3 ^ k[1]), lo0];
    for _ in 3..10 {
        k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        let (hi0, lo0) = c[0].mul_hi_lo(PHILOX_M0);
        let (hi1, lo1) = c[2].mul_hi_lo(PHILOX_M1);
        c = [hi1 ^ c[1] ^ splat(k[0]), lo1, hi0 ^ c[3] ^ splat(k[1]), lo0];
    }
    c
}

/// The top 24 bits of a word, exactly converted (they fit an i32).
#[inline(always)]
fn top24<F: Lanes>(word: F::U) -> F {
    word.shr::<8>().to_ints().round_float()
}

/// A uniform in (0, 1] from the top 24 bits of a word (never 0, so `ln` is finite).
#[inline(always)]
pub fn uniform_open_closed<F: Lanes>(word: F::U) -> F {
    (top24::<F>(word) + F::splat(1.0)) * F::splat(1.0 / 16_777_216.0)
}

/// A uniform in [0, 1) from the top 24 bits of a word.
#[inline(always)]
pub fn uniform_closed_open<F: Lanes>(word: F::U) -> F {
    top24::<F>(word) * F::splat(1.0 / 16_777_216.0)
}

const LN2_HI: f32 = 0.693_145_75; // 0x3f317200: ln 2 to 16 bits, exact products with e.
const LN2_LO: f32 = 1.428_606_8e-6; // ln 2 − LN2_HI.

/// Natural logarithm of a positive normal f32, to about one ulp.
///
/// Written out (exponent split and an atanh series) instead of calling the platform's
/// `ln`, because shader `log` may be off by 2⁻²¹ in absolute terms near 1, exactly where
/// Box–Muller needs relative accuracy; the WGSL twin runs the same operations.
#[inline(always)]
pub fn ln_f32<F: Lanes>(x: F) -> F {
    let b = x.to_bits();
    let e = (b.shr::<23>() & F::U::splat(0xff)).to_ints();
    let e = e - F::I::splat(127);
    let m = F::from_bits((b & F::U::splat(0x007f_ffff)) | F::U::splat(0x3f80_0000));
    let big = m.cmp_gt(F::splat(core::f32::consts::SQRT_2));
    let m = big.blend(m * F::splat(0.5), m);
    let e = e + (big.to_ints() & F::I::splat(1));
    let one = F::splat(1.0);
    let s = (m - one) / (m + one);
    let s2 = s * s;
    let series = F::splat(2.0)
        * s
        * (one
            + s2 * (F::splat(0.333_333_34)
                + s2 * (F::splat(0.2)
                    + s2 * (F::splat(0.142_857_15) + s2 * F::splat(0.111_111_11)))));
    let ef = e.round_float();
    ef * F::splat(LN2_HI) + (series + ef * F::splat(LN2_LO))
}

/// (sin 2πt, cos 2πt) for t in [−½, ½), by quadrant reduction (exact for these t) and
/// Taylor polynomials on [−π/4, π/4]; the WGSL twin runs the same operations.
#[inline(always)]
pub fn sincos_turns<F: Lanes>(t: F) -> (F, F) {
    let q = (F::splat(4.0) * t + F::splat(0.5)).floor();
    let phi = F::splat(core::f32::consts::TAU) * (t - F::splat(0.25) * q);
    let p2 = phi * phi;
    let one = F::splat(1.0);
    let s = phi
        * (one
            + p2 * (F::splat(-0.166_666_67)
                + p2 * (F::splat(0.008_333_333)
                    + p2 * (F::splat(-0.000_198_412_7) + p2 * F::splat(2.755_731_9e-6)))));
    let c = one
        + p2 * (F::splat(-0.5)
            + p2 * (F::splat(0.041_666_668)
                + p2 * (F::splat(-0.001_388_888_9)
                    + p2 * (F::splat(2.480_158_7e-5) - p2 * F::splat(2.755_732e-7)))));
    // Quadrant (q mod 4): 0 → (s, c), 1 → (c, −s), 2 → (−s, −c), 3 → (−c, s).
    // q is a small whole number (−2 ..= 2), so the plain conversion is exact; `round_int`'s
    // guards for NaN and overflow are not needed.
    let i = F::I::splat;
    let qi = q.fast_round_int() & i(3);
    let odd = (qi & i(1)).cmp_eq_mask(i(1));
    let sin_neg = (qi & i(2)).cmp_eq_mask(i(2));
    let cos_neg = ((qi + i(1)) & i(2)).cmp_eq_mask(i(2));
    let sin = odd.blend(c, s);
    let cos = odd.blend(s, c);
    (sin_neg.blend(-sin, sin), cos_neg.blend(-cos, cos))
}

/// Two independent standard normals from two uniform words (Box–Muller).
#[inline(always)]
pub fn box_muller<F: Lanes>(a: F::U, b: F::U) -> (F, F) {
    let r = (F::splat(-2.0) * ln_f32(uniform_open_closed::<F>(a))).sqrt();
    let (sin, cos) = sincos_turns(uniform_closed_open::<F>(b) - F::splat(0.5));
    (r * cos, r * sin)
}

/// The key words of a 64-bit seed.
#[inline(always)]
pub fn seed_key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Four standard normals, one per control channel, for (seed, iteration, sample, step):
/// samples `first_sample ..` one per lane, channel-major (`[channel][lane]`).
#[inline(always)]
pub fn normal4<F: Lanes>(key: [u32; 2], iteration: u64, first_sample: u32, step: u32) -> [F; 4] {
    let w = philox_samples(
        F::U::splat(first_sample) + F::U::iota(),
        step,
        iteration as u32,
        (iteration >> 32) as u32,
        key,
    );
    let (z0, z1) = box_muller::<F>(w[0], w[1]);
    let (z2, z3) = box_muller::<F>(w[2], w[3]);
    [z0, z1, z2, z3]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer vectors from Random123's `kat_vectors` for philox4x32_10.
    #[test]
    fn philox_matches_random123_known_answers() {
        assert_eq!(
            philox4x32_10([0, 0, 0, 0], [0, 0]),
            [0x6627_e8d5, 0xe169_c58d, 0xbc57_ac4c, 0x9b00_dbd8]
        );
        assert_eq!(
            philox4x32_10([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f_276d, 0x41c8_3b0e, 0xa20b_c7c6, 0x6d54_51fd]
        );
        assert_eq!(
            philox4x32_10(
                [0x243f_6a88, 0x85a3_08d3, 0x1319_8a2e, 0x0370_7344],
                [0xa409_3822, 0x299f_31d0]
            ),
            [0xd16c_fe09, 0x94fd_cceb, 0x5001_e420, 0x2412_6ea1]
        );
    }

    #[test]
    fn sample_counters_draw_the_philox_words() {
        for (c, key) in [
            ([7, 3, 9, 1], [11, 12]),
            ([u32::MAX, 0, u32::MAX, 5], [0, u32::MAX]),
        ] {
            assert_eq!(
                philox_samples::<u32>(c[0], c[1], c[2], c[3], key),
                philox4x32_10(c, key),
                "counter {c:?}"
            );
        }
    }

    #[test]
    fn normals_have_zero_mean_and_unit_variance() {
        let key = seed_key(42);
        let (mut n, mut sum, mut sum_sq, mut sum_4) = (0.0f64, [0.0f64; 4], [0.0f64; 4], 0.0f64);
        for sample in 0..50_000u32 {
            for step in 0..4u32 {
                let z = normal4::<f32>(key, 7, sample, step);
                for c in 0..4 {
                    let v = z[c] as f64;
                    sum[c] += v;
                    sum_sq[c] += v * v;
                    sum_4 += v * v * v * v;
                }
                n += 1.0;
            }
        }
        for c in 0..4 {
            let mean = sum[c] / n;
            let var = sum_sq[c] / n - mean * mean;
            // 200k draws per channel: the standard error of the mean is ~0.0022.
            assert!(mean.abs() < 0.01, "channel {c}: mean {mean}");
            assert!((var - 1.0).abs() < 0.015, "channel {c}: variance {var}");
        }
        let kurtosis = sum_4 / (4.0 * n);
        assert!((kurtosis - 3.0).abs() < 0.06, "fourth moment {kurtosis}");
    }

    #[test]
    fn ln_and_sincos_match_the_platform_functions() {
        let mut worst_ln = 0.0f64;
        for word in (0..=u32::MAX).step_by(4099) {
            let u = uniform_open_closed::<f32>(word);
            let err = (ln_f32::<f32>(u) as f64 - (u as f64).ln()).abs()
                / (u as f64).ln().abs().max(1e-30);
            if u < 1.0 {
                worst_ln = worst_ln.max(err);
            }
        }
        assert!(worst_ln < 4e-7, "ln relative error {worst_ln:e}");
        assert_eq!(ln_f32::<f32>(1.0), 0.0);
        let mut worst_trig = 0.0f64;
        for i in 0..1_000_000 {
            let t = i as f32 / 1_000_000.0 - 0.5;
            let (s, c) = sincos_turns::<f32>(t);
            let a = std::f64::consts::TAU * t as f64;
            worst_trig = worst_trig
                .max((s as f64 - a.sin()).abs())
                .max((c as f64 - a.cos()).abs());
        }
        assert!(worst_trig < 3e-7, "sin/cos absolute error {worst_trig:e}");
    }

    #[test]
    fn every_coordinate_changes_the_draw() {
        let base = normal4::<f32>(seed_key(1), 2, 3, 4);
        assert_eq!(base, normal4::<f32>(seed_key(1), 2, 3, 4));
        assert_ne!(base, normal4::<f32>(seed_key(2), 2, 3, 4));
        assert_ne!(base, normal4::<f32>(seed_key(1 << 40), 2, 3, 4));
        assert_ne!(base, normal4::<f32>(seed_key(1), 3, 3, 4));
        assert_ne!(base, normal4::<f32>(seed_key(1), 2 + (1 << 33), 3, 4));
        assert_ne!(base, normal4::<f32>(seed_key(1), 2, 4, 4));
        assert_ne!(base, normal4::<f32>(seed_key(1), 2, 3, 5));
    }

    #[test]
    fn channels_are_uncorrelated() {
        let key = seed_key(9);
        let mut acc = [[0.0f64; 4]; 4];
        let n = 100_000u32;
        for s in 0..n {
            let z = normal4::<f32>(key, 0, s, 0);
            for a in 0..4 {
                for b in 0..4 {
                    acc[a][b] += (z[a] * z[b]) as f64;
                }
            }
        }
        for (a, row) in acc.iter().enumerate() {
            for (b, v) in row.iter().enumerate() {
                if a != b {
                    let corr = v / n as f64;
                    assert!(corr.abs() < 0.015, "channels {a},{b}: correlation {corr}");
                }
            }
        }
    }
}
