//! The rollout kernels over 8 samples at once (f32x8 lanes, structure of arrays).
//!
//! A line-for-line vectorisation of `kernels::{rng, dynamics, cost, rollout}`: the same
//! operations in the same order, so results equal the scalar twins to rounding (the scalar
//! twins stay the reference; `tests/backend_parity.rs` holds them to 1e-5). Branches become
//! masks and blends; a lane that goes non-finite is caught at the end as in the scalar code.

// Index loops and long argument lists mirror the scalar twins line for line.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

use crate::kernels::cost::{reference_index, CostParams};
use crate::kernels::dynamics::DynamicsParams;
use crate::kernels::obstacles::{Obstacle, SPHERE};
use crate::kernels::reduce::{
    candidate_inverse_temperature, TemperatureRange, TemperatureSums, TEMPERATURE_CANDIDATES,
};
use crate::kernels::rollout::RolloutParams;
use crate::state::{ControlF32, StateF32, NX, P, Q, V, W};
use wide::{f32x8, i32x8, u32x8, CmpEq, CmpGt, CmpLe, CmpLt};

/// Samples per lane group.
pub const LANES: usize = 8;

/// Eight states, one per lane, component-major.
pub type StateX8 = [f32x8; NX];
/// Eight controls, one per lane.
pub type ControlX8 = [f32x8; 4];

const PHILOX_M0: u32 = 0xD251_1F53;
const PHILOX_M1: u32 = 0xCD9E_8D57;
const PHILOX_W0: u32 = 0x9E37_79B9;
const PHILOX_W1: u32 = 0xBB67_AE85;

#[inline(always)]
fn bits(x: f32x8) -> u32x8 {
    bytemuck::cast(x)
}

#[inline(always)]
fn from_bits(x: u32x8) -> f32x8 {
    bytemuck::cast(x)
}

/// High and low words of `a · m` per lane.
///
/// On AVX2, two `vpmuludq` and a blend give both halves; `wide`'s `mul_keep_high` shuffles
/// through memory and the low half would cost a slow `vpmulld`.
#[inline(always)]
fn mul_hi_lo_x8(a: u32x8, m: u32) -> (u32x8, u32x8) {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use core::arch::x86_64::*;
        // SAFETY: the avx2 target feature is enabled at compile time (cfg above), and
        // u32x8 and __m256i are both 32 bytes of plain integer data.
        unsafe {
            let av: __m256i = core::mem::transmute::<u32x8, __m256i>(a);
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
        (a.mul_keep_high(mv), a * mv)
    }
}

/// Philox4x32-10 on eight counters (the key is shared).
#[inline(always)]
pub fn philox4x32_10_x8(counter: [u32x8; 4], key: [u32; 2]) -> [u32x8; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        }
        let (hi0, lo0) = mul_hi_lo_x8(c[0], PHILOX_M0);
        let (hi1, lo1) = mul_hi_lo_x8(c[2], PHILOX_M1);
        c = [
            hi1 ^ c[1] ^ u32x8::splat(k[0]),
            lo1,
            hi0 ^ c[3] ^ u32x8::splat(k[1]),
            lo0,
        ];
    }
    c
}

/// [`philox4x32_10_x8`] for counters that differ only in word 0 (eight consecutive
/// samples at one step and iteration: `[c0, c1, c2, c3]` with c1..c3 shared).
///
/// The first two rounds multiply a shared word, so half of each is one scalar product
/// instead of eight; integer operations are exact, so the words are the same.
#[inline(always)]
fn philox_samples_x8(c0: u32x8, c1: u32, c2: u32, c3: u32, key: [u32; 2]) -> [u32x8; 4] {
    use crate::kernels::rng::mul_hi_lo;
    let splat = u32x8::splat;
    let mut k = key;
    // Round 0: words 1..3 are shared, so word 2's product and words 0 and 1 are scalars.
    let (hi0, lo0) = mul_hi_lo_x8(c0, PHILOX_M0);
    let (hi1, lo1) = mul_hi_lo(PHILOX_M1, c2);
    let (s0, s1) = (hi1 ^ c1 ^ k[0], lo1);
    let (v2, v3) = (hi0 ^ splat(c3 ^ k[1]), lo0);
    // Round 1: now word 0 is shared.
    k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    let (hi0, lo0) = mul_hi_lo(PHILOX_M0, s0);
    let (hi1, lo1) = mul_hi_lo_x8(v2, PHILOX_M1);
    let (v0, v1, v2, s3) = (hi1 ^ splat(s1 ^ k[0]), lo1, v3 ^ splat(hi0 ^ k[1]), lo0);
    // Round 2: word 3 is still shared.
    k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
    let (hi0, lo0) = mul_hi_lo_x8(v0, PHILOX_M0);
    let (hi1, lo1) = mul_hi_lo_x8(v2, PHILOX_M1);
    let mut c = [hi1 ^ v1 ^ splat(k[0]), lo1, hi0 ^ splat(s3 ^ k[1]), lo0];
    for _ in 3..10 {
        k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        let (hi0, lo0) = mul_hi_lo_x8(c[0], PHILOX_M0);
        let (hi1, lo1) = mul_hi_lo_x8(c[2], PHILOX_M1);
        c = [hi1 ^ c[1] ^ splat(k[0]), lo1, hi0 ^ c[3] ^ splat(k[1]), lo0];
    }
    c
}

/// Words → uniforms: the top 24 bits, exactly converted (they fit an i32).
#[inline(always)]
fn top24(word: u32x8) -> f32x8 {
    let w: i32x8 = bytemuck::cast(word >> 8);
    w.round_float()
}

/// `ln_f32` on eight lanes.
#[inline(always)]
pub fn ln_x8(x: f32x8) -> f32x8 {
    let b = bits(x);
    let e: i32x8 = bytemuck::cast((b >> 23) & u32x8::splat(0xff));
    let e = e - i32x8::splat(127);
    let m = from_bits((b & u32x8::splat(0x007f_ffff)) | u32x8::splat(0x3f80_0000));
    let big = m.cmp_gt(f32x8::splat(core::f32::consts::SQRT_2));
    let m = big.blend(m * f32x8::splat(0.5), m);
    let e = e + (bytemuck::cast::<f32x8, i32x8>(big) & i32x8::splat(1));
    let one = f32x8::splat(1.0);
    let s = (m - one) / (m + one);
    let s2 = s * s;
    let series = f32x8::splat(2.0)
        * s
        * (one
            + s2 * (f32x8::splat(0.333_333_34)
                + s2 * (f32x8::splat(0.2)
                    + s2 * (f32x8::splat(0.142_857_15) + s2 * f32x8::splat(0.111_111_11)))));
    let ef = e.round_float();
    ef * f32x8::splat(0.693_145_75) + (series + ef * f32x8::splat(1.428_606_8e-6))
}

/// `sincos_turns` on eight lanes: (sin 2πt, cos 2πt) for t in [−½, ½).
#[inline(always)]
pub fn sincos_turns_x8(t: f32x8) -> (f32x8, f32x8) {
    let q = (f32x8::splat(4.0) * t + f32x8::splat(0.5)).floor();
    let phi = f32x8::splat(core::f32::consts::TAU) * (t - f32x8::splat(0.25) * q);
    let p2 = phi * phi;
    let one = f32x8::splat(1.0);
    let s = phi
        * (one
            + p2 * (f32x8::splat(-0.166_666_67)
                + p2 * (f32x8::splat(0.008_333_333)
                    + p2 * (f32x8::splat(-0.000_198_412_7) + p2 * f32x8::splat(2.755_731_9e-6)))));
    let c = one
        + p2 * (f32x8::splat(-0.5)
            + p2 * (f32x8::splat(0.041_666_668)
                + p2 * (f32x8::splat(-0.001_388_888_9)
                    + p2 * (f32x8::splat(2.480_158_7e-5) - p2 * f32x8::splat(2.755_732e-7)))));
    // Quadrant (q mod 4): 0 → (s, c), 1 → (c, −s), 2 → (−s, −c), 3 → (−c, s).
    // q is a small whole number (−2 ..= 2), so the plain conversion is exact; `round_int`'s
    // guards for NaN and overflow are not needed.
    let qi = q.fast_round_int() & i32x8::splat(3);
    let odd: f32x8 = bytemuck::cast((qi & i32x8::splat(1)).cmp_eq(i32x8::splat(1)));
    let sin_neg: f32x8 = bytemuck::cast((qi & i32x8::splat(2)).cmp_eq(i32x8::splat(2)));
    let cos_neg: f32x8 =
        bytemuck::cast(((qi + i32x8::splat(1)) & i32x8::splat(2)).cmp_eq(i32x8::splat(2)));
    let sin = odd.blend(c, s);
    let cos = odd.blend(s, c);
    (sin_neg.blend(-sin, sin), cos_neg.blend(-cos, cos))
}

/// Eight lanes of four normals: channel-major, `[channel][lane]`.
#[inline(always)]
pub fn normal4_x8(key: [u32; 2], iteration: u64, first_sample: u32, step: u32) -> [f32x8; 4] {
    let lane = u32x8::from([0, 1, 2, 3, 4, 5, 6, 7]);
    let w = philox_samples_x8(
        u32x8::splat(first_sample) + lane,
        step,
        iteration as u32,
        (iteration >> 32) as u32,
        key,
    );
    let scale = f32x8::splat(1.0 / 16_777_216.0);
    let mut out = [f32x8::ZERO; 4];
    for pair in 0..2 {
        let u1 = (top24(w[2 * pair]) + f32x8::splat(1.0)) * scale;
        let u2 = top24(w[2 * pair + 1]) * scale;
        let r = (f32x8::splat(-2.0) * ln_x8(u1)).sqrt();
        let (sin, cos) = sincos_turns_x8(u2 - f32x8::splat(0.5));
        out[2 * pair] = r * cos;
        out[2 * pair + 1] = r * sin;
    }
    out
}

/// `kernels::rollout::correlated_noise` for samples `first .. first + 8`: σ-scaled normals,
/// scaled by `rp.first_step_noise` at step 0 and AR(1)-filtered along the horizon by
/// `rp.noise_correlation` after it (`previous` is ignored at step 0).
#[inline(always)]
pub fn correlated_noise_x8(
    rp: &RolloutParams,
    first: u32,
    step: u32,
    previous: &ControlX8,
) -> ControlX8 {
    let z = normal4_x8(rp.seed, rp.iteration(), first, step);
    let fresh: ControlX8 = core::array::from_fn(|c| z[c] * f32x8::splat(rp.sigma[c]));
    if step == 0 {
        if rp.first_step_noise == 1.0 {
            return fresh;
        }
        let s = f32x8::splat(rp.first_step_noise);
        return core::array::from_fn(|c| fresh[c] * s);
    }
    let a = rp.noise_correlation;
    if a == 0.0 {
        return fresh;
    }
    let (a, b) = (f32x8::splat(a), f32x8::splat((1.0 - a * a).sqrt()));
    core::array::from_fn(|c| a * previous[c] + b * fresh[c])
}

/// `if x < lo { lo } else { x }` per lane: NaN stays NaN, as the scalar comparison.
///
/// On x86 this is one `vmaxps lo, x`, which returns its first operand exactly where
/// `lo > x` and its second otherwise (NaN and signed zeros included), the same bits as the
/// compare-and-blend it replaces. Elsewhere the blend itself.
#[inline(always)]
fn raise_to(lo: f32x8, x: f32x8) -> f32x8 {
    #[cfg(target_arch = "x86_64")]
    {
        lo.fast_max(x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.cmp_lt(lo).blend(lo, x)
    }
}

/// `if x > hi { hi } else { x }` per lane (one `vminps hi, x` on x86; see [`raise_to`]).
#[inline(always)]
fn lower_to(hi: f32x8, x: f32x8) -> f32x8 {
    #[cfg(target_arch = "x86_64")]
    {
        hi.fast_min(x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.cmp_gt(hi).blend(hi, x)
    }
}

/// A NaN-preserving clamp, as `f32::clamp`.
#[inline(always)]
fn clamp(x: f32x8, lo: f32x8, hi: f32x8) -> f32x8 {
    lower_to(hi, raise_to(lo, x))
}

/// `clip_control` on eight lanes.
#[inline(always)]
pub fn clip_control_x8(u: &ControlX8, previous_thrust: f32x8, p: &DynamicsParams) -> ControlX8 {
    let mut thrust = u[0];
    if p.max_thrust_rate > 0.0 {
        let step = f32x8::splat(p.max_thrust_rate * p.dt);
        thrust = clamp(thrust, previous_thrust - step, previous_thrust + step);
    }
    let r = f32x8::splat(p.rate_command_limit);
    [
        clamp(
            thrust,
            f32x8::splat(p.thrust_min),
            f32x8::splat(p.thrust_max),
        ),
        clamp(u[1], -r, r),
        clamp(u[2], -r, r),
        clamp(u[3], -r, r),
    ]
}

/// `dynamics` on eight lanes.
#[inline(always)]
pub fn dynamics_x8(x: &StateX8, u: &ControlX8, p: &DynamicsParams) -> StateX8 {
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let (wx, wy, wz) = (x[W], x[W + 1], x[W + 2]);
    let half = f32x8::splat(0.5);
    let two = f32x8::splat(2.0);
    let thrust_acc = u[0] / f32x8::splat(p.mass);
    let drag = f32x8::splat(p.linear_drag / p.mass);
    let inv_tau = f32x8::splat(1.0 / p.rate_time_constant);
    let damping = f32x8::splat(p.rate_damping);
    [
        x[V],
        x[V + 1],
        x[V + 2],
        half * (-qx * wx - qy * wy - qz * wz),
        half * (qw * wx + qy * wz - qz * wy),
        half * (qw * wy + qz * wx - qx * wz),
        half * (qw * wz + qx * wy - qy * wx),
        thrust_acc * two * (qx * qz + qw * qy) - drag * x[V],
        thrust_acc * two * (qy * qz - qw * qx) - drag * x[V + 1],
        thrust_acc * (f32x8::splat(1.0) - two * (qx * qx + qy * qy))
            - f32x8::splat(p.gravity)
            - drag * x[V + 2],
        (u[1] - wx) * inv_tau - damping * wx,
        (u[2] - wy) * inv_tau - damping * wy,
        (u[3] - wz) * inv_tau - damping * wz,
    ]
}

#[inline(always)]
fn add_scaled(x: &StateX8, k: &StateX8, h: f32x8) -> StateX8 {
    let mut y = [f32x8::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + h * k[i];
    }
    y
}

/// `project_state` on eight lanes.
#[inline(always)]
pub fn project_state_x8(x: &mut StateX8, p: &DynamicsParams) {
    let qn = (x[Q] * x[Q] + x[Q + 1] * x[Q + 1] + x[Q + 2] * x[Q + 2] + x[Q + 3] * x[Q + 3]).sqrt();
    for i in 0..4 {
        x[Q + i] /= qn;
    }
    let max_speed = f32x8::splat(p.max_speed);
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2]).sqrt();
    let fast = speed.cmp_gt(max_speed);
    if fast.any() {
        let s = fast.blend(max_speed / speed, f32x8::splat(1.0));
        for i in 0..3 {
            x[V + i] = fast.blend(x[V + i] * s, x[V + i]);
        }
    }
    let max_rate = f32x8::splat(p.max_rate);
    let rate = (x[W] * x[W] + x[W + 1] * x[W + 1] + x[W + 2] * x[W + 2]).sqrt();
    let spinning = rate.cmp_gt(max_rate);
    if spinning.any() {
        let s = spinning.blend(max_rate / rate, f32x8::splat(1.0));
        for i in 0..3 {
            x[W + i] = spinning.blend(x[W + i] * s, x[W + i]);
        }
    }
}

/// `rk4_step` on eight lanes.
#[inline(always)]
pub fn rk4_step_x8(x: &StateX8, u: &ControlX8, p: &DynamicsParams) -> StateX8 {
    let h = f32x8::splat(p.dt);
    let half_h = f32x8::splat(0.5 * p.dt);
    let sixth = f32x8::splat(p.dt / 6.0);
    let two = f32x8::splat(2.0);
    // `k1 + 2·k2 + 2·k3 + k4` adds left to right, so it is summed as each slope comes: the
    // same operations in the same order, with one slope less held at a time.
    let k1 = dynamics_x8(x, u, p);
    let k2 = dynamics_x8(&add_scaled(x, &k1, half_h), u, p);
    let mut sum = [f32x8::ZERO; NX];
    for i in 0..NX {
        sum[i] = k1[i] + two * k2[i];
    }
    let k3 = dynamics_x8(&add_scaled(x, &k2, half_h), u, p);
    for i in 0..NX {
        sum[i] += two * k3[i];
    }
    let k4 = dynamics_x8(&add_scaled(x, &k3, h), u, p);
    let mut y = [f32x8::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + sixth * (sum[i] + k4[i]);
    }
    project_state_x8(&mut y, p);
    y
}

/// `stage_cost` on eight lanes; `time_weight` is exp(−decay·step), the same for all lanes.
#[inline(always)]
pub fn stage_cost_x8(
    x: &StateX8,
    u: &ControlX8,
    r: &StateF32,
    step: u32,
    horizon: u32,
    time_weight: f32,
    c: &CostParams,
) -> f32x8 {
    let s = f32x8::splat;
    let dpx = x[P] - s(r[P]);
    let dpy = x[P + 1] - s(r[P + 1]);
    let dpz = x[P + 2] - s(r[P + 2]);
    let dp2 = dpx * dpx + dpy * dpy + dpz * dpz;
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let (rw, rx, ry, rz) = (s(r[Q]), s(r[Q + 1]), s(r[Q + 2]), s(r[Q + 3]));
    let ew = qw * rw + qx * rx + qy * ry + qz * rz;
    let ex = qw * rx - rw * qx - (qy * rz - qz * ry);
    let ey = qw * ry - rw * qy - (qz * rx - qx * rz);
    let ez = qw * rz - rw * qz - (qx * ry - qy * rx);
    let theta = s(2.0) * (ex * ex + ey * ey + ez * ez).sqrt().atan2(ew.abs());
    let dvx = x[V] - s(r[V]);
    let dvy = x[V + 1] - s(r[V + 1]);
    let dvz = x[V + 2] - s(r[V + 2]);
    let dwx = x[W] - s(r[W]);
    let dwy = x[W + 1] - s(r[W + 1]);
    let dwz = x[W + 2] - s(r[W + 2]);
    let tracking = s(c.tracking[0]) * dp2
        + s(c.tracking[1]) * theta * s(core::f32::consts::FRAC_1_PI)
        + s(c.tracking[2]) * (dvx * dvx + dvy * dvy + dvz * dvz)
        + s(c.tracking[3]) * (dwx * dwx + dwy * dwy + dwz * dwz);
    let mut control = f32x8::ZERO;
    for i in 0..4 {
        let d = u[i] - s(c.hover[i]);
        control += s(c.control[i]) * d * d;
    }
    let mut cost = (tracking + control) * s(time_weight);
    if step + 1 == horizon {
        cost *= s(c.terminal_multiplier);
    }
    let dist = dp2.sqrt();
    let mut rewarded = f32x8::ZERO; // all-false mask
    for i in 0..c.progress_levels as usize {
        let under = dist.cmp_lt(s(c.threshold(i))) & !rewarded;
        cost = under.blend(cost - s(c.bonus(i)), cost);
        rewarded |= under;
    }
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2]).sqrt();
    let ref_speed = (r[V] * r[V] + r[V + 1] * r[V + 1] + r[V + 2] * r[V + 2]).sqrt();
    if ref_speed > c.heading_min_speed {
        let moving = speed.cmp_gt(s(c.heading_min_speed));
        let cos = (x[V] * s(r[V]) + x[V + 1] * s(r[V + 1]) + x[V + 2] * s(r[V + 2]))
            / (speed * s(ref_speed));
        cost = moving.blend(cost - s(c.heading_weight) * s(0.5) * (cos + s(1.0)), cost);
    }
    raise_to(s(c.stage_floor), cost)
}

/// `smoothness_cost` on eight lanes.
#[inline(always)]
pub fn smoothness_cost_x8(u: &ControlX8, u_prev: &ControlX8, c: &CostParams) -> f32x8 {
    let mut s = f32x8::ZERO;
    for i in 0..4 {
        let d = u[i] - u_prev[i];
        s += f32x8::splat(c.smoothness[i]) * d * d;
    }
    s
}

/// `obstacle_distance` on eight lanes.
#[inline(always)]
fn obstacle_distance_x8(p: [f32x8; 3], t: f32, o: &Obstacle) -> f32x8 {
    let s = f32x8::splat;
    let cx = o.position[0] + o.velocity[0] * t;
    let cy = o.position[1] + o.velocity[1] * t;
    let cz = o.position[2] + o.velocity[2] * t;
    let r = s(o.velocity[3]);
    let (dx, dy, dz) = (p[0] - s(cx), p[1] - s(cy), p[2] - s(cz));
    if o.position[3] == SPHERE {
        return (dx * dx + dy * dy + dz * dz).sqrt() - r;
    }
    let radial = (dx * dx + dy * dy).sqrt() - r;
    let vertical = (-dz).max(dz - s(o.size[0]));
    let inside = radial.cmp_le(f32x8::ZERO) & vertical.cmp_le(f32x8::ZERO);
    let a = radial.max(f32x8::ZERO);
    let b = vertical.max(f32x8::ZERO);
    inside.blend(radial.max(vertical), (a * a + b * b).sqrt())
}

/// `obstacle_cost` on eight lanes: the cost and the lanes that collide (a mask).
#[inline(always)]
pub fn obstacle_cost_x8(
    p: [f32x8; 3],
    t: f32,
    obstacles: &[Obstacle],
    c: &CostParams,
) -> (f32x8, f32x8) {
    let s = f32x8::splat;
    let (vehicle_radius, margin, weight) = (s(c.obstacle[0]), s(c.obstacle[1]), s(c.obstacle[2]));
    let mut cost = f32x8::ZERO;
    let mut collided = f32x8::ZERO;
    for o in obstacles.iter().take(c.obstacle_count as usize) {
        let d = obstacle_distance_x8(p, t, o) - vehicle_radius;
        let hit = d.cmp_lt(f32x8::ZERO);
        let near = !hit & d.cmp_lt(margin);
        let x = s(1.0) - d / margin;
        cost += near.blend(weight * x * x, f32x8::ZERO);
        collided |= hit;
    }
    (cost, collided)
}

/// Per-step constants of a batch, computed once per batch instead of once per lane group.
pub struct StepConstants {
    /// exp(−decay·j) per horizon step.
    pub time_weight: Vec<f32>,
}

impl StepConstants {
    /// Fills the constants for `horizon` steps.
    pub fn fill(&mut self, horizon: usize, c: &CostParams) {
        self.time_weight.clear();
        self.time_weight
            .extend((0..horizon).map(|j| (-c.time_decay * j as f32).exp()));
    }
}

/// `rollout` for samples `first .. first + 8`: their costs, `f32::INFINITY` where not finite.
///
/// `record` sees each step's noise δu (before clipping), so a caller can keep it for the
/// weighted sum instead of regenerating it; pass `|_, _| {}` to keep none.
#[inline(always)]
pub fn rollout_x8(
    first: u32,
    x0: &StateF32,
    nominal: &[ControlF32],
    reference: &[StateF32],
    obstacles: &[Obstacle],
    rp: &RolloutParams,
    dp: &DynamicsParams,
    cp: &CostParams,
    constants: &StepConstants,
    mut record: impl FnMut(usize, &ControlX8),
) -> [f32; LANES] {
    let mut x: StateX8 = core::array::from_fn(|i| f32x8::splat(x0[i]));
    let mut total = f32x8::ZERO;
    let mut collided = f32x8::ZERO;
    let mut previous = [f32x8::ZERO; 4];
    let mut applied_thrust = f32x8::splat(rp.previous_control[0]);
    let mut du = [f32x8::ZERO; 4];
    for step in 0..rp.horizon {
        let n = nominal[step as usize];
        du = correlated_noise_x8(rp, first, step, &du);
        record(step as usize, &du);
        let raw: ControlX8 = core::array::from_fn(|c| f32x8::splat(n[c]) + du[c]);
        let u = clip_control_x8(&raw, applied_thrust, dp);
        applied_thrust = u[0];
        x = rk4_step_x8(&x, &u, dp);
        let r = &reference[reference_index(step, cp)];
        total += stage_cost_x8(
            &x,
            &u,
            r,
            step,
            rp.horizon,
            constants.time_weight[step as usize],
            cp,
        );
        if step > 0 {
            total += smoothness_cost_x8(&u, &previous, cp);
        } else if rp.first_step_smoothness > 0.0 {
            let applied: ControlX8 = core::array::from_fn(|c| f32x8::splat(rp.previous_control[c]));
            total += f32x8::splat(rp.first_step_smoothness) * smoothness_cost_x8(&u, &applied, cp);
        }
        if cp.obstacle_count > 0 {
            let (c, hit) = obstacle_cost_x8(
                [x[P], x[P + 1], x[P + 2]],
                (step + 1) as f32 * dp.dt,
                obstacles,
                cp,
            );
            total += c;
            collided |= hit;
        }
        previous = u;
    }
    let mut finite = total.is_finite() & !collided;
    for xi in &x {
        finite &= xi.is_finite();
    }
    finite.blend(total, f32x8::splat(f32::INFINITY)).to_array()
}

/// `kernels::reduce::temperature_sums` eight costs at a time: each candidate's
/// `[Σe, Σe²]` over `costs` (f32 lanes within the call, added to `sums` in f64).
pub fn temperature_sums_x8(
    costs: &[f32],
    min: f32,
    spread: f32,
    range: TemperatureRange,
    sums: &mut TemperatureSums,
) {
    let inv: [f32x8; TEMPERATURE_CANDIDATES] =
        core::array::from_fn(|c| f32x8::splat(candidate_inverse_temperature(spread, range, c)));
    let mut acc = [[f32x8::ZERO; 2]; TEMPERATURE_CANDIDATES];
    let min = f32x8::splat(min);
    for chunk in costs.chunks(LANES) {
        let mut s = [f32::INFINITY; LANES];
        s[..chunk.len()].copy_from_slice(chunk);
        let s = f32x8::from(s);
        let finite = s.is_finite();
        // Non-finite lanes get d = +∞, so e = exp(−∞) = 0.
        let d = finite.blend(s - min, f32x8::splat(f32::INFINITY));
        for (a, &i) in acc.iter_mut().zip(&inv) {
            let e = (-d * i).exp();
            a[0] += e;
            a[1] += e * e;
        }
    }
    for (sum, a) in sums.iter_mut().zip(&acc) {
        for k in 0..2 {
            sum[k] += a[k].to_array().iter().map(|&v| v as f64).sum::<f64>();
        }
    }
}
