//! Counter-based normal noise: Philox4x32-10 followed by Box–Muller.
//!
//! CPU twin of `shaders/shared/rng.wgsl`. Every normal is a pure function of
//! (seed, iteration, sample, step, channel): the Philox counter is
//! `[sample, step, iteration_lo, iteration_hi]` and its key is the 64-bit seed split into two
//! words, so any backend, thread count or evaluation order draws the same numbers.
//! Written in the shader's style (u32 words, no 64-bit types in the round function's
//! interface) so the two read side by side.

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

/// A uniform in (0, 1] from the top 24 bits of a word (never 0, so `ln` is finite).
#[inline(always)]
pub fn uniform_open_closed(word: u32) -> f32 {
    ((word >> 8) + 1) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform in [0, 1) from the top 24 bits of a word.
#[inline(always)]
pub fn uniform_closed_open(word: u32) -> f32 {
    (word >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Two independent standard normals from two uniform words (Box–Muller).
#[inline(always)]
pub fn box_muller(a: u32, b: u32) -> (f32, f32) {
    let r = (-2.0 * uniform_open_closed(a).ln()).sqrt();
    let theta = core::f32::consts::TAU * uniform_closed_open(b);
    (r * theta.cos(), r * theta.sin())
}

/// The key words of a 64-bit seed.
#[inline(always)]
pub fn seed_key(seed: u64) -> [u32; 2] {
    [seed as u32, (seed >> 32) as u32]
}

/// Four standard normals, one per control channel, for (seed, iteration, sample, step).
#[inline(always)]
pub fn normal4(key: [u32; 2], iteration: u64, sample: u32, step: u32) -> [f32; 4] {
    let w = philox4x32_10(
        [sample, step, iteration as u32, (iteration >> 32) as u32],
        key,
    );
    let (z0, z1) = box_muller(w[0], w[1]);
    let (z2, z3) = box_muller(w[2], w[3]);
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
    fn normals_have_zero_mean_and_unit_variance() {
        let key = seed_key(42);
        let (mut n, mut sum, mut sum_sq, mut sum_4) = (0.0f64, [0.0f64; 4], [0.0f64; 4], 0.0f64);
        for sample in 0..50_000u32 {
            for step in 0..4u32 {
                let z = normal4(key, 7, sample, step);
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
    fn every_coordinate_changes_the_draw() {
        let base = normal4(seed_key(1), 2, 3, 4);
        assert_eq!(base, normal4(seed_key(1), 2, 3, 4));
        assert_ne!(base, normal4(seed_key(2), 2, 3, 4));
        assert_ne!(base, normal4(seed_key(1 << 40), 2, 3, 4));
        assert_ne!(base, normal4(seed_key(1), 3, 3, 4));
        assert_ne!(base, normal4(seed_key(1), 2 + (1 << 33), 3, 4));
        assert_ne!(base, normal4(seed_key(1), 2, 4, 4));
        assert_ne!(base, normal4(seed_key(1), 2, 3, 5));
    }

    #[test]
    fn channels_are_uncorrelated() {
        let key = seed_key(9);
        let mut acc = [[0.0f64; 4]; 4];
        let n = 100_000u32;
        for s in 0..n {
            let z = normal4(key, 0, s, 0);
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
