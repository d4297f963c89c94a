//! One MPPI rollout: sample the noise, integrate the horizon, accumulate the cost.
//!
//! CPU twin of `shaders/rollout.wgsl`, whose entry point runs one invocation per sample:
//! written once over a lane type ([`Lanes`]) as [`rollout_samples`], one sample per lane;
//! [`rollout`] is it at `f32`, one sample.

use super::cost::{reference_index, smoothness_cost, weighted_stage_cost, CostParams};
use super::dynamics::{clip_control, rk4_step_lagged, DynamicsParams};
use super::lanes::Lanes;
use super::limits::limit_cost;
use super::obstacles::{obstacle_cost, Obstacle};
use super::rng::normal4;
use super::schedule::Knot;
use crate::state::{ControlF32, StateF32, NX, P};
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
    /// The motors' thrust at the batch's state (N) when the thrust lags its command
    /// (`DynamicsParams::thrust_decay_half` > 0): where each rollout's thrust starts.
    /// The controller tracks it from the commands it sent (unused without a lag).
    pub motor_thrust: f32,
    /// Padding to a 16-byte multiple (two scalars, as WGSL uniforms cannot hold a
    /// tightly packed array).
    pub pad0: f32,
    /// Padding.
    pub pad1: f32,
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

/// The noise δu of samples `first ..` (one per lane) at horizon `step`: σ times
/// counter-based standard normals, channel-major.
#[inline(always)]
pub fn sample_noise<F: Lanes>(rp: &RolloutParams, first: u32, step: u32) -> [F; 4] {
    let z = normal4::<F>(rp.seed, rp.iteration(), first, step);
    core::array::from_fn(|c| z[c] * F::splat(rp.sigma[c]))
}

/// The noise of samples `first ..` at horizon `step` (whose knot is `knot`) given the step
/// before's (`previous`, ignored at step 0): white [`sample_noise`] scaled by
/// `rp.first_step_noise` at step 0 and after it filtered as `α·previous + √(1 − α²)·fresh`
/// with the knot's α (`Knot::noise_carry`). Each value is still a pure function of the
/// counters, replayed in order along the horizon.
#[inline(always)]
pub fn correlated_noise<F: Lanes>(
    rp: &RolloutParams,
    knot: &Knot,
    first: u32,
    step: u32,
    previous: &[F; 4],
) -> [F; 4] {
    let fresh = sample_noise::<F>(rp, first, step);
    if step == 0 {
        if rp.first_step_noise == 1.0 {
            return fresh;
        }
        let s = F::splat(rp.first_step_noise);
        return core::array::from_fn(|c| fresh[c] * s);
    }
    let a = knot.noise_carry;
    if a == 0.0 {
        return fresh;
    }
    let (a, b) = (F::splat(a), F::splat(knot.noise_fresh));
    core::array::from_fn(|c| a * previous[c] + b * fresh[c])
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
/// `nominal` holds N controls, `reference` N + 1 samples (the current one first, then one
/// at each knot's end) and `knots` the N steps; `obstacles` are at the batch's time, the
/// first `cp.obstacle_count` of them in use. `disturbance` (m/s², world frame) is added to
/// the model's v̇ at every step (see `kernels::dynamics::disturbed_dynamics`), as the
/// WGSL's `rollout` adds the batch's; all zeros runs the undisturbed step.
/// `visit` sees every state reached, with its step, so callers can record trajectories
/// without a second integration; pass `|_, _| {}` when they need none.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn rollout(
    sample: u32,
    x0: &StateF32,
    nominal: &[ControlF32],
    reference: &[StateF32],
    obstacles: &[Obstacle],
    knots: &[Knot],
    disturbance: &[f32; 3],
    rp: &RolloutParams,
    dp: &DynamicsParams,
    cp: &CostParams,
    visit: impl FnMut(u32, &StateF32),
) -> f32 {
    rollout_samples::<f32>(
        sample,
        x0,
        nominal,
        reference,
        obstacles,
        disturbance,
        rp,
        dp,
        cp,
        knots,
        |_, _| {},
        visit,
    )
}

/// [`rollout`] for samples `first .. first + F::WIDTH`, one per lane: their costs.
///
/// `knots[j]` is step j's length, time, weights and noise correlation ([`Knot`], packed
/// once per batch). `record` sees
/// each step's noise δu (before clipping), so a caller can keep it for the weighted sum
/// instead of regenerating it, and `visit` each state reached; pass `|_, _| {}` for none.
/// `disturbance` (m/s², world frame) is added to v̇ (as in [`rollout`]); when all
/// three are zero the undisturbed step runs, so the costs are those of no disturbance bit
/// for bit.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn rollout_samples<F: Lanes>(
    first: u32,
    x0: &StateF32,
    nominal: &[ControlF32],
    reference: &[StateF32],
    obstacles: &[Obstacle],
    disturbance: &[f32; 3],
    rp: &RolloutParams,
    dp: &DynamicsParams,
    cp: &CostParams,
    knots: &[Knot],
    mut record: impl FnMut(usize, &[F; 4]),
    mut visit: impl FnMut(u32, &[F; NX]),
) -> F {
    let mut x: [F; NX] = core::array::from_fn(|i| F::splat(x0[i]));
    let mut total = F::ZERO;
    let mut collided = F::ZERO;
    let mut previous = [F::ZERO; 4];
    let mut applied_thrust = F::splat(rp.previous_control[0]);
    let mut motor = F::splat(rp.motor_thrust);
    let mut du = [F::ZERO; 4];
    // The same for every sample of the batch, so one branch for all lanes.
    let disturbed = disturbance.iter().any(|&a| a != 0.0);
    let a: [F; 3] = core::array::from_fn(|i| F::splat(disturbance[i]));
    for step in 0..rp.horizon {
        let knot = &knots[step as usize];
        // The step's own length; a uniform horizon's is `dp.dt` itself, bit for bit.
        let dp = &DynamicsParams {
            dt: knot.step_s,
            rate_decay_half: knot.rate_decay_half,
            thrust_decay_half: knot.thrust_decay_half,
            ..*dp
        };
        let n = nominal[step as usize];
        du = correlated_noise(rp, knot, first, step, &du);
        record(step as usize, &du);
        let raw: [F; 4] = core::array::from_fn(|c| F::splat(n[c]) + du[c]);
        let u = clip_control(&raw, applied_thrust, dp);
        applied_thrust = u[0];
        // Uniform branches: the same model and disturbance for every lane.
        x = rk4_step_lagged(&x, &u, &mut motor, disturbed.then_some(&a), dp);
        visit(step, &x);
        let r = &reference[reference_index(step, cp)];
        let scale = F::splat(knot.stage_scale);
        let stage = weighted_stage_cost(&x, &u, r, step, rp.horizon, knot.time_weight, cp);
        total += stage * scale;
        let smoothness = F::splat(knot.smoothness_scale);
        if step > 0 {
            total += smoothness_cost(&u, &previous, cp) * smoothness;
        } else if rp.first_step_smoothness > 0.0 {
            let applied: [F; 4] = core::array::from_fn(|c| F::splat(rp.previous_control[c]));
            total +=
                F::splat(rp.first_step_smoothness) * smoothness_cost(&u, &applied, cp) * smoothness;
        }
        if cp.obstacle_count > 0 {
            let (c, hit) = obstacle_cost([x[P], x[P + 1], x[P + 2]], knot.end_s, obstacles, cp);
            total += c * scale;
            collided = collided.or(hit);
        }
        if cp.limits.mask != 0 {
            total += limit_cost(&x, &cp.limits) * scale;
        }
        previous = u;
    }
    let mut finite = total.is_finite().and_not(collided);
    for xi in &x {
        finite = finite.and(xi.is_finite());
    }
    // +∞ marks a collision, NaN any other non-finite rollout.
    let nonfinite = collided.blend(F::splat(COLLIDED_COST), F::splat(NONFINITE_COST));
    finite.blend(total, nonfinite)
}
