// Counter-based normal noise: Philox4x32-10 followed by Box–Muller.
//
// WGSL twin of `src/kernels/rng.rs`. Every normal is a pure function of
// (seed, iteration, sample, step, channel): the Philox counter is
// `[sample, step, iteration_lo, iteration_hi]` and its key is the 64-bit seed split into two
// words, so any backend, thread count or evaluation order draws the same numbers.
// WGSL has no 64-bit integers, so the 32×32 → 64-bit product is formed from 16-bit limbs.
//
// Concatenated first; `shaders/shared/dynamics.wgsl` follows.

const PHILOX_M0: u32 = 0xD2511F53u;
const PHILOX_M1: u32 = 0xCD9E8D57u;
const PHILOX_W0: u32 = 0x9E3779B9u;
const PHILOX_W1: u32 = 0xBB67AE85u;

// 2π as Rust's `core::f32::consts::TAU` rounds it.
const TAU: f32 = 6.283185307179586;

// High and low 32-bit words of the 64-bit product `a · b`, as `vec2(hi, lo)`.
fn mul_hi_lo(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xFFFFu;
    let a1 = a >> 16u;
    let b0 = b & 0xFFFFu;
    let b1 = b >> 16u;
    // Each partial product of two 16-bit limbs fits in 32 bits.
    let p00 = a0 * b0;
    let p01 = a0 * b1;
    let p10 = a1 * b0;
    let p11 = a1 * b1;
    // Bits 16..48 of the product; at most 3 · (2^16 − 1), no overflow.
    let mid = (p00 >> 16u) + (p01 & 0xFFFFu) + (p10 & 0xFFFFu);
    let lo = (mid << 16u) | (p00 & 0xFFFFu);
    let hi = p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    return vec2<u32>(hi, lo);
}

// One Philox4x32 round.
fn philox_round(c: vec4<u32>, k: vec2<u32>) -> vec4<u32> {
    let m0 = mul_hi_lo(PHILOX_M0, c[0]);
    let m1 = mul_hi_lo(PHILOX_M1, c[2]);
    // m.x is the high word, m.y the low word.
    return vec4<u32>(m1.x ^ c[1] ^ k[0], m1.y, m0.x ^ c[3] ^ k[1], m0.y);
}

// Philox4x32 with 10 rounds: four independent uniform 32-bit words from a counter and a key.
fn philox4x32_10(counter: vec4<u32>, key: vec2<u32>) -> vec4<u32> {
    var c = counter;
    var k = key;
    for (var round = 0u; round < 10u; round++) {
        if (round > 0u) {
            k = vec2<u32>(k[0] + PHILOX_W0, k[1] + PHILOX_W1);
        }
        c = philox_round(c, k);
    }
    return c;
}

// A uniform in (0, 1] from the top 24 bits of a word (never 0, so `log` is finite).
fn uniform_open_closed(word: u32) -> f32 {
    return f32((word >> 8u) + 1u) * (1.0 / 16777216.0);
}

// A uniform in [0, 1) from the top 24 bits of a word.
fn uniform_closed_open(word: u32) -> f32 {
    return f32(word >> 8u) * (1.0 / 16777216.0);
}

// Two independent standard normals from two uniform words (Box–Muller).
fn box_muller(a: u32, b: u32) -> vec2<f32> {
    let r = sqrt(-2.0 * log(uniform_open_closed(a)));
    let theta = TAU * uniform_closed_open(b);
    return vec2<f32>(r * cos(theta), r * sin(theta));
}

// Four standard normals, one per control channel, for (seed, iteration, sample, step).
// `key` is the seed's (low, high) words, `iteration` the iteration counter's.
fn normal4(key: vec2<u32>, iteration: vec2<u32>, sample: u32, step: u32) -> vec4<f32> {
    let w = philox4x32_10(vec4<u32>(sample, step, iteration.x, iteration.y), key);
    let z01 = box_muller(w[0], w[1]);
    let z23 = box_muller(w[2], w[3]);
    return vec4<f32>(z01.x, z01.y, z23.x, z23.y);
}
