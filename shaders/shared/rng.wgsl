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
    let hi = p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u);
    // The low word is the wrapping 32-bit product.
    return vec2<u32>(hi, a * b);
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

// ln 2 to 16 bits (0x3f317200) and the rest, as in the Rust twin.
const LN2_HI: f32 = 0.69314575;
const LN2_LO: f32 = 1.4286068e-6;
const SQRT_2: f32 = 1.4142135;

// Natural logarithm of a positive normal f32, to about one ulp: the exponent split and
// atanh series of `ln_f32` in src/kernels/rng.rs. Shader `log` may be off by 2^-21 in
// absolute terms near 1, exactly where Box–Muller needs relative accuracy.
fn ln_f32(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    var e = i32((bits >> 23u) & 0xffu) - 127;
    var m = bitcast<f32>((bits & 0x007fffffu) | 0x3f800000u);
    if (m > SQRT_2) {
        m = m * 0.5;
        e = e + 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = 2.0 * s * (1.0 + s2 * (0.33333334 + s2 * (0.2 + s2 * (0.14285715 + s2 * 0.11111111))));
    let ef = f32(e);
    return ef * LN2_HI + (series + ef * LN2_LO);
}

// (sin 2πt, cos 2πt) for t in [−½, ½): quadrant reduction and Taylor polynomials on
// [−π/4, π/4], as `sincos_turns` in src/kernels/rng.rs.
fn sincos_turns(t: f32) -> vec2<f32> {
    let q = floor(4.0 * t + 0.5);
    let phi = TAU * (t - 0.25 * q);
    let p2 = phi * phi;
    let s = phi * (1.0 + p2 * (-0.16666667 + p2 * (0.008333333 + p2 * (-0.0001984127 + p2 * 2.7557319e-6))));
    let c = 1.0 + p2 * (-0.5 + p2 * (0.041666668 + p2 * (-0.0013888889 + p2 * (2.4801587e-5 - p2 * 2.755732e-7))));
    let quadrant = ((i32(q) % 4) + 4) % 4;
    if (quadrant == 0) {
        return vec2<f32>(s, c);
    } else if (quadrant == 1) {
        return vec2<f32>(c, -s);
    } else if (quadrant == 2) {
        return vec2<f32>(-s, -c);
    }
    return vec2<f32>(-c, s);
}

// Two independent standard normals from two uniform words (Box–Muller).
fn box_muller(a: u32, b: u32) -> vec2<f32> {
    let r = sqrt(-2.0 * ln_f32(uniform_open_closed(a)));
    let sc = sincos_turns(uniform_closed_open(b) - 0.5);
    return vec2<f32>(r * sc.y, r * sc.x);
}

// Four standard normals, one per control channel, for (seed, iteration, sample, step).
// `key` is the seed's (low, high) words, `iteration` the iteration counter's.
fn normal4(key: vec2<u32>, iteration: vec2<u32>, sample: u32, step: u32) -> vec4<f32> {
    let w = philox4x32_10(vec4<u32>(sample, step, iteration.x, iteration.y), key);
    let z01 = box_muller(w[0], w[1]);
    let z23 = box_muller(w[2], w[3]);
    return vec4<f32>(z01.x, z01.y, z23.x, z23.y);
}
