//! One MPPI rollout: sample the noise, integrate the horizon, accumulate the cost.
//!
//! CPU twin of `shaders/rollout.wgsl`, whose entry point runs one invocation per sample.

use super::cost::{reference_index, smoothness_cost, stage_cost, CostParams};
use super::dynamics::{clip_control, rk4_step, DynamicsParams};
use super::obstacles::{obstacle_cost, Obstacle};
use super::rng::normal4;
use crate::state::{ControlF32, StateF32};
use bytemuck::{Pod, Zeroable};

/// Per-batch sampling parameters as the kernels read them.
///
/// Keep in sync with `struct RolloutParams` in `shaders/shared/batch.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct RolloutParams {
    /// Number of samples K.
    pub samples: u32,
    /// Horizon length N.
    pub horizon: u32,
    /// Low and high words of the noise seed.
    pub seed: [u32; 2],
    /// Low and high words of the iteration counter (one per control step).
    pub iteration: [u32; 2],
    /// Multiplier of the first step's smoothness cost against `previous_control`: 0 leaves
    /// the first control free (the paper's), 1 costs its change from the applied one like
    /// any other step's.
    pub first_step_smoothness: f32,
    /// Correlation α ∈ [0, 1) of the noise between consecutive horizon steps: each step's
    /// noise is `α·previous + √(1 − α²)·fresh`, an AR(1) low-pass filter of the counter
    /// normals that keeps the per-step standard deviation at σ. 0 is white noise (the
    /// paper's).
    pub noise_correlation: f32,
    /// Noise standard deviation per channel (thrust N, body rates rad/s).
    pub sigma: [f32; 4],
    /// The control applied at the previous plant step: its thrust bounds the thrust-rate
    /// limit, and the first step's smoothness is costed against it.
    pub previous_control: [f32; 4],
    /// Scale of the noise at the first horizon step (1: σ as at every step, the paper's).
    /// Below 1 the applied control explores less, so a step's fresh noise average moves it
    /// less, while later steps (reached by the shift one control step on) explore fully.
    pub first_step_noise: f32,
    /// Padding to a 16-byte multiple (three scalars, as WGSL uniforms cannot hold a
    /// tightly packed array).
    pub pad0: f32,
    /// Padding.
    pub pad1: f32,
    /// Padding.
    pub pad2: f32,
}

const _: () = assert!(core::mem::size_of::<RolloutParams>() == 80);

impl RolloutParams {
    /// These parameters for control step `iteration`, after `previous_control` was applied.
    pub fn at_step(self, iteration: u64, previous_control: ControlF32) -> Self {
        Self {
            iteration: [iteration as u32, (iteration >> 32) as u32],
            previous_control,
            ..self
        }
    }

    /// The iteration counter as one number.
    #[inline(always)]
    pub fn iteration(&self) -> u64 {
        self.iteration[0] as u64 | (self.iteration[1] as u64) << 32
    }
}

/// The noise δu of `sample` at horizon `step`: σ times counter-based standard normals.
#[inline(always)]
pub fn sample_noise(rp: &RolloutParams, sample: u32, step: u32) -> ControlF32 {
    let z = normal4(rp.seed, rp.iteration(), sample, step);
    [
        z[0] * rp.sigma[0],
        z[1] * rp.sigma[1],
        z[2] * rp.sigma[2],
        z[3] * rp.sigma[3],
    ]
}

/// The noise of `sample` at horizon `step` given the step before's (`previous`, ignored at
/// step 0): white [`sample_noise`] scaled by `rp.first_step_noise` at step 0 and filtered
/// by `rp.noise_correlation` after it (see there). Each
/// value is still a pure function of the counters, replayed in order along the horizon.
#[inline(always)]
pub fn correlated_noise(
    rp: &RolloutParams,
    sample: u32,
    step: u32,
    previous: &ControlF32,
) -> ControlF32 {
    let fresh = sample_noise(rp, sample, step);
    if step == 0 {
        if rp.first_step_noise == 1.0 {
            return fresh;
        }
        let s = rp.first_step_noise;
        return [fresh[0] * s, fresh[1] * s, fresh[2] * s, fresh[3] * s];
    }
    let a = rp.noise_correlation;
    if a == 0.0 {
        return fresh;
    }
    let b = (1.0 - a * a).sqrt();
    [
        a * previous[0] + b * fresh[0],
        a * previous[1] + b * fresh[1],
        a * previous[2] + b * fresh[2],
        a * previous[3] + b * fresh[3],
    ]
}

/// The cost of a rollout that collides with an obstacle: +∞ (zero weight).
pub const COLLIDED_COST: f32 = f32::INFINITY;
/// The cost of a rollout whose cost or final state is not finite (and that did not collide):
/// NaN (zero weight), so the reduction counts the two apart ([`is_collided_cost`]).
pub const NONFINITE_COST: f32 = f32::NAN;

/// True when `cost` is [`COLLIDED_COST`], the mark of a rollout that hit an obstacle.
#[inline(always)]
pub fn is_collided_cost(cost: f32) -> bool {
    cost.to_bits() == COLLIDED_COST.to_bits()
}

/// The total cost of one rollout; [`COLLIDED_COST`] (+∞) when it collides with an
/// obstacle, else [`NONFINITE_COST`] (NaN) when any part of it is not finite.
///
/// `nominal` holds N controls and `reference` N + 1 samples (the current one first);
/// `obstacles` are at the batch's time, the first `cp.obstacle_count` of them in use.
/// `visit` sees every state reached, with its step, so callers can record trajectories
/// without a second integration; pass `|_, _| {}` when they need none.
#[inline(always)]
pub fn rollout(
    sample: u32,
    x0: &StateF32,
    nominal: &[ControlF32],
    reference: &[StateF32],
    obstacles: &[Obstacle],
    rp: &RolloutParams,
    dp: &DynamicsParams,
    cp: &CostParams,
    mut visit: impl FnMut(u32, &StateF32),
) -> f32 {
    let mut x = *x0;
    let mut total = 0.0f32;
    let mut collided = false;
    let mut previous = [0.0f32; 4];
    let mut applied_thrust = rp.previous_control[0];
    let mut du = [0.0f32; 4];
    for step in 0..rp.horizon {
        let n = nominal[step as usize];
        du = correlated_noise(rp, sample, step, &du);
        let raw = [n[0] + du[0], n[1] + du[1], n[2] + du[2], n[3] + du[3]];
        let u = clip_control(&raw, applied_thrust, dp);
        applied_thrust = u[0];
        x = rk4_step(&x, &u, dp);
        visit(step, &x);
        total += stage_cost(
            &x,
            &u,
            &reference[reference_index(step, cp)],
            step,
            rp.horizon,
            cp,
        );
        if step > 0 {
            total += smoothness_cost(&u, &previous, cp);
        } else if rp.first_step_smoothness > 0.0 {
            total += rp.first_step_smoothness * smoothness_cost(&u, &rp.previous_control, cp);
        }
        if cp.obstacle_count > 0 {
            let (c, hit) =
                obstacle_cost([x[0], x[1], x[2]], (step + 1) as f32 * dp.dt, obstacles, cp);
            total += c;
            collided |= hit;
        }
        previous = u;
    }
    if collided {
        COLLIDED_COST
    } else if total.is_finite() && x.iter().all(|v| v.is_finite()) {
        total
    } else {
        NONFINITE_COST
    }
}
