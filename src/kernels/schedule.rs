//! The horizon's steps as the kernels read them: one [`Knot`] per step, so a step's
//! length, the time its state is reached, its cost weights and its noise correlation can
//! differ along the horizon (a fine first step at the control period, coarser ones later).
//!
//! Twin of `struct Knot` in `shaders/shared/batch.wgsl`, whose batch parameters hold the
//! knots once for every vehicle of a fleet. The host packs them from the configuration
//! (`crate::config::MppiConfig::knots`); the kernels only read them.

use bytemuck::{Pod, Zeroable};

/// One horizon step: what the rollouts integrate and cost there.
///
/// Keep in sync with `struct Knot` in `shaders/shared/batch.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Knot {
    /// The step's length h (s): the RK4 step and the thrust-rate limit's interval.
    pub step_s: f32,
    /// The time at the end of the step (s from the batch's state): when the state it
    /// reaches is costed, and where obstacles are.
    pub end_s: f32,
    /// The weight of the step's tracking and control cost (the time decay).
    pub time_weight: f32,
    /// Multiplier of the step's whole stage, obstacle and limit cost: 1 for costs per
    /// step, the step's share of the weights' time unit for rate-independent costs.
    pub stage_scale: f32,
    /// Weight α of the previous step's noise in this step's (0: white).
    pub noise_carry: f32,
    /// Weight √(1 − α²) of the fresh normals, so the noise keeps its standard deviation.
    pub noise_fresh: f32,
    /// Multiplier of the smoothness cost between this step's control and the previous one:
    /// 1 per step, the weights' time unit over the controls' spacing for
    /// rate-independent costs (a penalty on the rate of change).
    pub smoothness_scale: f32,
    /// The body rates' decay over half the step, e^(−a·h/2), when they are integrated
    /// exactly (`DynamicsParams::rate_decay_half`); 0 under RK4.
    pub rate_decay_half: f32,
    /// The thrust lag's decay over half the step, e^(−h/(2·τ_T))
    /// (`DynamicsParams::thrust_decay_half`); 0 when the thrust follows at once.
    pub thrust_decay_half: f32,
    /// Padding to a 16-byte multiple.
    pub pad0: f32,
    /// Padding.
    pub pad1: f32,
    /// Padding.
    pub pad2: f32,
}

const _: () = assert!(core::mem::size_of::<Knot>() == 48);

impl Knot {
    /// Step `j` of a uniform horizon of steps `dt` (s) costed per step: weight
    /// `time_weight` on its tracking and control cost, its noise correlated by `alpha` with
    /// the step before's. What the kernels computed for every step before knots existed.
    pub fn per_step(j: usize, dt: f32, time_weight: f32, alpha: f32) -> Self {
        Self {
            step_s: dt,
            end_s: (j + 1) as f32 * dt,
            time_weight,
            stage_scale: 1.0,
            noise_carry: alpha,
            noise_fresh: (1.0 - alpha * alpha).sqrt(),
            smoothness_scale: 1.0,
            rate_decay_half: 0.0,
            thrust_decay_half: 0.0,
            pad0: 0.0,
            pad1: 0.0,
            pad2: 0.0,
        }
    }

    /// [`Knot::per_step`] for each of `n` steps, every time weight 1: a horizon whose
    /// costs do not decay, for tests and probes.
    pub fn uniform(n: usize, dt: f32, alpha: f32) -> Vec<Self> {
        (0..n).map(|j| Self::per_step(j, dt, 1.0, alpha)).collect()
    }
}
