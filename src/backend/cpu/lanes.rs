//! The rollout kernels over several samples at once (one per lane, structure of arrays):
//! generic over the lane type ([`Lanes`]: `wide`'s f32x8 everywhere, sixteen lanes on
//! AVX-512), with eight-lane entry points (`*_x8`) for the backend and tests.
//!
//! A line-for-line vectorisation of `kernels::{rng, dynamics, cost, rollout}` with the same
//! function names: the same operations in the same order, so results equal the scalar
//! twins to rounding (the scalar twins stay the reference; `tests/backend_parity.rs` holds
//! them to 1e-5), and a lane computes the same bits whatever the lane width. Branches
//! become masks and blends; a lane that goes non-finite is caught at the end as in the
//! scalar code.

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
use wide::{f32x8, u32x8};

pub use super::simd::{LaneInts, LaneWords, Lanes};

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

/// Philox4x32-10 on eight counters (the key is shared).
#[inline(always)]
pub fn philox4x32_10_x8(counter: [u32x8; 4], key: [u32; 2]) -> [u32x8; 4] {
    let mut c = counter;
    let mut k = key;
    for round in 0..10 {
        if round > 0 {
            k = [k[0].wrapping_add(PHILOX_W0), k[1].wrapping_add(PHILOX_W1)];
        }
        let (hi0, lo0) = c[0].mul_hi_lo(PHILOX_M0);
        let (hi1, lo1) = c[2].mul_hi_lo(PHILOX_M1);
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
fn philox_samples<U: LaneWords>(c0: U, c1: u32, c2: u32, c3: u32, key: [u32; 2]) -> [U; 4] {
    use crate::kernels::rng::mul_hi_lo;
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

/// Words → uniforms: the top 24 bits, exactly converted (they fit an i32).
#[inline(always)]
fn top24<F: Lanes>(word: F::U) -> F {
    word.shr::<8>().to_ints().round_float()
}

/// `ln_f32` on eight lanes.
#[inline(always)]
pub fn ln<F: Lanes>(x: F) -> F {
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
    ef * F::splat(0.693_145_75) + (series + ef * F::splat(1.428_606_8e-6))
}

/// `sincos_turns` on eight lanes: (sin 2πt, cos 2πt) for t in [−½, ½).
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

/// Eight lanes of four normals: channel-major, `[channel][lane]`.
#[inline(always)]
pub fn normal4_x8(key: [u32; 2], iteration: u64, first_sample: u32, step: u32) -> [f32x8; 4] {
    normal4(key, iteration, first_sample, step)
}

/// Four normals per lane for samples `first_sample ..` (one per lane): channel-major.
#[inline(always)]
pub fn normal4<F: Lanes>(key: [u32; 2], iteration: u64, first_sample: u32, step: u32) -> [F; 4] {
    let w = philox_samples(
        F::U::splat(first_sample) + F::U::iota(),
        step,
        iteration as u32,
        (iteration >> 32) as u32,
        key,
    );
    let scale = F::splat(1.0 / 16_777_216.0);
    let mut out = [F::ZERO; 4];
    for pair in 0..2 {
        let u1 = (top24::<F>(w[2 * pair]) + F::splat(1.0)) * scale;
        let u2 = top24::<F>(w[2 * pair + 1]) * scale;
        let r = (F::splat(-2.0) * ln(u1)).sqrt();
        let (sin, cos) = sincos_turns(u2 - F::splat(0.5));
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
    correlated_noise(rp, first, step, previous)
}

/// [`correlated_noise_x8`] on any lane width.
#[inline(always)]
pub fn correlated_noise<F: Lanes>(
    rp: &RolloutParams,
    first: u32,
    step: u32,
    previous: &[F; 4],
) -> [F; 4] {
    let z = normal4::<F>(rp.seed, rp.iteration(), first, step);
    let fresh: [F; 4] = core::array::from_fn(|c| z[c] * F::splat(rp.sigma[c]));
    if step == 0 {
        if rp.first_step_noise == 1.0 {
            return fresh;
        }
        let s = F::splat(rp.first_step_noise);
        return core::array::from_fn(|c| fresh[c] * s);
    }
    let a = rp.noise_correlation;
    if a == 0.0 {
        return fresh;
    }
    let (a, b) = (F::splat(a), F::splat((1.0 - a * a).sqrt()));
    core::array::from_fn(|c| a * previous[c] + b * fresh[c])
}

/// `if x < lo { lo } else { x }` per lane: NaN stays NaN, as the scalar comparison.
///
/// On x86 this is one `vmaxps lo, x`, which returns its first operand exactly where
/// `lo > x` and its second otherwise (NaN and signed zeros included), the same bits as the
/// compare-and-blend it replaces. Elsewhere the blend itself.
#[inline(always)]
fn raise_to<F: Lanes>(lo: F, x: F) -> F {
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
fn lower_to<F: Lanes>(hi: F, x: F) -> F {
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
fn clamp<F: Lanes>(x: F, lo: F, hi: F) -> F {
    lower_to(hi, raise_to(lo, x))
}

/// `clip_control` on eight lanes.
#[inline(always)]
pub fn clip_control<F: Lanes>(u: &[F; 4], previous_thrust: F, p: &DynamicsParams) -> [F; 4] {
    let mut thrust = u[0];
    if p.max_thrust_rate > 0.0 {
        let step = F::splat(p.max_thrust_rate * p.dt);
        thrust = clamp(thrust, previous_thrust - step, previous_thrust + step);
    }
    let r = F::splat(p.rate_command_limit);
    [
        clamp(thrust, F::splat(p.thrust_min), F::splat(p.thrust_max)),
        clamp(u[1], -r, r),
        clamp(u[2], -r, r),
        clamp(u[3], -r, r),
    ]
}

/// `dynamics` on eight lanes.
#[inline(always)]
pub fn dynamics<F: Lanes>(x: &[F; NX], u: &[F; 4], p: &DynamicsParams) -> [F; NX] {
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let (wx, wy, wz) = (x[W], x[W + 1], x[W + 2]);
    let half = F::splat(0.5);
    let two = F::splat(2.0);
    let thrust_acc = u[0] / F::splat(p.mass);
    let drag = F::splat(p.linear_drag / p.mass);
    let inv_tau = F::splat(1.0 / p.rate_time_constant);
    let damping = F::splat(p.rate_damping);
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
        thrust_acc * (F::splat(1.0) - two * (qx * qx + qy * qy))
            - F::splat(p.gravity)
            - drag * x[V + 2],
        (u[1] - wx) * inv_tau - damping * wx,
        (u[2] - wy) * inv_tau - damping * wy,
        (u[3] - wz) * inv_tau - damping * wz,
    ]
}

#[inline(always)]
fn add_scaled<F: Lanes>(x: &[F; NX], k: &[F; NX], h: F) -> [F; NX] {
    let mut y = [F::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + h * k[i];
    }
    y
}

/// `project_state` on eight lanes.
#[inline(always)]
pub fn project_state<F: Lanes>(x: &mut [F; NX], p: &DynamicsParams) {
    let qn = (x[Q] * x[Q] + x[Q + 1] * x[Q + 1] + x[Q + 2] * x[Q + 2] + x[Q + 3] * x[Q + 3]).sqrt();
    for i in 0..4 {
        x[Q + i] /= qn;
    }
    let max_speed = F::splat(p.max_speed);
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2]).sqrt();
    let fast = speed.cmp_gt(max_speed);
    if fast.any() {
        let s = fast.blend(max_speed / speed, F::splat(1.0));
        for i in 0..3 {
            x[V + i] = fast.blend(x[V + i] * s, x[V + i]);
        }
    }
    let max_rate = F::splat(p.max_rate);
    let rate = (x[W] * x[W] + x[W + 1] * x[W + 1] + x[W + 2] * x[W + 2]).sqrt();
    let spinning = rate.cmp_gt(max_rate);
    if spinning.any() {
        let s = spinning.blend(max_rate / rate, F::splat(1.0));
        for i in 0..3 {
            x[W + i] = spinning.blend(x[W + i] * s, x[W + i]);
        }
    }
}

/// `rk4_step` on eight lanes.
#[inline(always)]
pub fn rk4_step<F: Lanes>(x: &[F; NX], u: &[F; 4], p: &DynamicsParams) -> [F; NX] {
    let h = F::splat(p.dt);
    let half_h = F::splat(0.5 * p.dt);
    let sixth = F::splat(p.dt / 6.0);
    let two = F::splat(2.0);
    // `k1 + 2·k2 + 2·k3 + k4` adds left to right, so it is summed as each slope comes: the
    // same operations in the same order, with one slope less held at a time.
    let k1 = dynamics(x, u, p);
    let k2 = dynamics(&add_scaled(x, &k1, half_h), u, p);
    let mut sum = [F::ZERO; NX];
    for i in 0..NX {
        sum[i] = k1[i] + two * k2[i];
    }
    let k3 = dynamics(&add_scaled(x, &k2, half_h), u, p);
    for i in 0..NX {
        sum[i] += two * k3[i];
    }
    let k4 = dynamics(&add_scaled(x, &k3, h), u, p);
    let mut y = [F::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + sixth * (sum[i] + k4[i]);
    }
    project_state(&mut y, p);
    y
}

/// `stage_cost` on eight lanes; `time_weight` is exp(−decay·step), the same for all lanes.
#[inline(always)]
pub fn stage_cost<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    r: &StateF32,
    step: u32,
    horizon: u32,
    time_weight: f32,
    c: &CostParams,
) -> F {
    let s = F::splat;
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
    let mut control = F::ZERO;
    for i in 0..4 {
        let d = u[i] - s(c.hover[i]);
        control += s(c.control[i]) * d * d;
    }
    let mut cost = (tracking + control) * s(time_weight);
    if step + 1 == horizon {
        cost *= s(c.terminal_multiplier);
    }
    let dist = dp2.sqrt();
    let mut rewarded = F::ZERO; // all-false mask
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
pub fn smoothness_cost<F: Lanes>(u: &[F; 4], u_prev: &[F; 4], c: &CostParams) -> F {
    let mut s = F::ZERO;
    for i in 0..4 {
        let d = u[i] - u_prev[i];
        s += F::splat(c.smoothness[i]) * d * d;
    }
    s
}

/// `obstacle_distance` on eight lanes.
#[inline(always)]
fn obstacle_distance<F: Lanes>(p: [F; 3], t: f32, o: &Obstacle) -> F {
    let s = F::splat;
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
    let inside = radial.cmp_le(F::ZERO) & vertical.cmp_le(F::ZERO);
    let a = radial.max(F::ZERO);
    let b = vertical.max(F::ZERO);
    inside.blend(radial.max(vertical), (a * a + b * b).sqrt())
}

/// `obstacle_cost` on eight lanes: the cost and the lanes that collide (a mask).
#[inline(always)]
pub fn obstacle_cost<F: Lanes>(
    p: [F; 3],
    t: f32,
    obstacles: &[Obstacle],
    c: &CostParams,
) -> (F, F) {
    let s = F::splat;
    let (vehicle_radius, margin, weight) = (s(c.obstacle[0]), s(c.obstacle[1]), s(c.obstacle[2]));
    let mut cost = F::ZERO;
    let mut collided = F::ZERO;
    for o in obstacles.iter().take(c.obstacle_count as usize) {
        let d = obstacle_distance(p, t, o) - vehicle_radius;
        let hit = d.cmp_lt(F::ZERO);
        let near = !hit & d.cmp_lt(margin);
        let x = s(1.0) - d / margin;
        cost += near.blend(weight * x * x, F::ZERO);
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

/// `rollout` for samples `first .. first + 8`: their costs, +∞ where they collide and NaN
/// where otherwise not finite.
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
    record: impl FnMut(usize, &ControlX8),
) -> [f32; LANES] {
    rollout::<f32x8>(
        first, x0, nominal, reference, obstacles, rp, dp, cp, constants, record,
    )
}

/// [`rollout_x8`] on any lane width: samples `first .. first + F::WIDTH`.
#[inline(always)]
pub fn rollout<F: Lanes>(
    first: u32,
    x0: &StateF32,
    nominal: &[ControlF32],
    reference: &[StateF32],
    obstacles: &[Obstacle],
    rp: &RolloutParams,
    dp: &DynamicsParams,
    cp: &CostParams,
    constants: &StepConstants,
    mut record: impl FnMut(usize, &[F; 4]),
) -> F::Array {
    let mut x: [F; NX] = core::array::from_fn(|i| F::splat(x0[i]));
    let mut total = F::ZERO;
    let mut collided = F::ZERO;
    let mut previous = [F::ZERO; 4];
    let mut applied_thrust = F::splat(rp.previous_control[0]);
    let mut du = [F::ZERO; 4];
    for step in 0..rp.horizon {
        let n = nominal[step as usize];
        du = correlated_noise(rp, first, step, &du);
        record(step as usize, &du);
        let raw: [F; 4] = core::array::from_fn(|c| F::splat(n[c]) + du[c]);
        let u = clip_control(&raw, applied_thrust, dp);
        applied_thrust = u[0];
        x = rk4_step(&x, &u, dp);
        let r = &reference[reference_index(step, cp)];
        total += stage_cost(
            &x,
            &u,
            r,
            step,
            rp.horizon,
            constants.time_weight[step as usize],
            cp,
        );
        if step > 0 {
            total += smoothness_cost(&u, &previous, cp);
        } else if rp.first_step_smoothness > 0.0 {
            let applied: [F; 4] = core::array::from_fn(|c| F::splat(rp.previous_control[c]));
            total += F::splat(rp.first_step_smoothness) * smoothness_cost(&u, &applied, cp);
        }
        if cp.obstacle_count > 0 {
            let (c, hit) = obstacle_cost(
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
    // As the scalar twin: +∞ marks a collision, NaN any other non-finite rollout.
    let nonfinite = collided.blend(
        F::splat(crate::kernels::rollout::COLLIDED_COST),
        F::splat(crate::kernels::rollout::NONFINITE_COST),
    );
    finite.blend(total, nonfinite).to_array()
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
