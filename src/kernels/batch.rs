//! The packed parameters and buffer layouts of one batch, or of a fleet's batches side by
//! side, as the WGSL kernels read them.
//!
//! Twin of `shaders/shared/batch.wgsl` (its bindings, offsets and `BatchParams`) and of
//! the block records of `shaders/shared/block.wgsl`. Each vehicle of a fleet has its own
//! region of every buffer, one after another: [`input_len`] floats of inputs, K costs,
//! [`partials_len`] floats of partials and [`result_len`] floats of result.

use super::cost::CostParams;
use super::dynamics::DynamicsParams;
use super::reduce::Weighting;
use super::rollout::RolloutParams;
use super::schedule::Knot;
use super::MAX_HORIZON;
use bytemuck::{Pod, Zeroable};

/// Weighting parameters of the reduction.
///
/// Keep in sync with `struct ReduceParams` in `shaders/shared/batch.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ReduceParams {
    /// 0 for [`Weighting::Normalized`], 1 for [`Weighting::Plain`].
    pub weighting: u32,
    /// Temperature λ.
    pub lambda: f32,
    /// Workgroups G per vehicle of the per-sample passes, `ceil(K / workgroup size)`;
    /// places the partials' regions.
    pub groups: u32,
    /// With `lambda = "auto"`, the effective sample size (samples) the temperature search
    /// aims for; 0 for a fixed λ.
    pub ess_target: f32,
    /// Workgroups per vehicle of the weighted noise pass, `ceil(K / (NOISE_SAMPLES · its
    /// workgroup size))` (≤ `groups`).
    pub noise_groups: u32,
    /// Chunks of [`TEMPERATURE_CHUNK`] samples per vehicle of the temperature search,
    /// `ceil(K / TEMPERATURE_CHUNK)`.
    pub temperature_chunks: u32,
    /// Padding to a 16-byte multiple.
    pub pad0: u32,
    /// Padding.
    pub pad1: u32,
}

const _: () = assert!(core::mem::size_of::<ReduceParams>() == 32);

impl ReduceParams {
    /// The packed weighting mode.
    pub fn weighting_code(w: Weighting) -> u32 {
        match w {
            Weighting::Normalized => 0,
            Weighting::Plain => 1,
        }
    }
}

/// Everything one batch reads, in the uniform buffer at binding 0.
///
/// Keep in sync with `struct BatchParams` in `shaders/shared/batch.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct BatchParams {
    /// Sampling.
    pub rollout: RolloutParams,
    /// The model.
    pub dynamics: DynamicsParams,
    /// The cost.
    pub cost: CostParams,
    /// The weighting.
    pub reduce: ReduceParams,
    /// The horizon's knots (the first N in use): one schedule for every vehicle of a
    /// fleet, so it is uploaded once, not per vehicle.
    pub knots: [Knot; MAX_HORIZON],
}

const _: () = assert!(core::mem::size_of::<BatchParams>() == 448 + 48 * MAX_HORIZON);
const _: () = assert!(core::mem::offset_of!(BatchParams, knots) == 448);
const _: () = assert!(core::mem::offset_of!(BatchParams, dynamics) == 80);
const _: () = assert!(core::mem::offset_of!(BatchParams, cost) == 160);
const _: () = assert!(core::mem::offset_of!(BatchParams, reduce) == 416);

/// Offset (floats) of the start state in the inputs buffer.
pub const INPUT_STATE_OFFSET: usize = 0;
/// Offset (floats) of the disturbance acceleration (3 floats, m/s², world frame) in the
/// inputs buffer, after the 13-float state.
pub const INPUT_DISTURBANCE_OFFSET: usize = 13;
/// Offset (floats) of the nominal controls in the inputs buffer.
pub const INPUT_NOMINAL_OFFSET: usize = 16;

/// Offset (floats) of the reference samples in the inputs buffer for horizon `n`.
pub fn input_reference_offset(n: usize) -> usize {
    INPUT_NOMINAL_OFFSET + 4 * n
}

/// Offset (floats) of the obstacles in the inputs buffer for horizon `n`.
pub fn input_obstacle_offset(n: usize) -> usize {
    input_reference_offset(n) + 13 * (n + 1)
}

/// Floats per vehicle of the inputs buffer for horizon `n` and `obstacles` obstacles.
pub fn input_len(n: usize, obstacles: usize) -> usize {
    input_obstacle_offset(n) + super::obstacles::OBSTACLE_FLOATS * obstacles
}

/// Offset (floats) of the update in the result buffer.
pub const RESULT_UPDATE_OFFSET: usize = 8;

/// Floats per vehicle in the result buffer for horizon `n`, and per block record in the
/// partials buffer: min, max, non-finite count (f32 and u32 bits), Σw, Σw², the
/// temperature (two floats), then the 4N update (or weighted noise) sums.
pub fn result_len(n: usize) -> usize {
    RESULT_UPDATE_OFFSET + 4 * n
}

/// Samples per invocation of the weighted noise pass of the two-pass weightings
/// (`noise_main`), which therefore runs `ceil(K / (NOISE_SAMPLES · workgroup size))`
/// workgroups per vehicle.
///
/// Keep in sync with `NOISE_SAMPLES` in `shaders/shared/block.wgsl`.
pub const NOISE_SAMPLES: usize = 4;

/// Samples per workgroup of the adaptive temperature's partial pass.
///
/// Keep in sync with `TEMPERATURE_CHUNK` in `shaders/shared/batch.wgsl`.
pub const TEMPERATURE_CHUNK: usize = 2048;

/// Offset (floats) of the adaptive temperature's partial sums in a vehicle's partials.
pub fn partial_temperature_offset(groups: usize, n: usize) -> usize {
    groups * result_len(n)
}

/// Floats per vehicle of the partials buffer for `groups` workgroups per vehicle, horizon
/// `n` and `samples` samples: one block record per workgroup, then two sums per
/// temperature candidate per [`TEMPERATURE_CHUNK`] samples.
pub fn partials_len(groups: usize, n: usize, samples: usize) -> usize {
    partial_temperature_offset(groups, n)
        + 2 * super::reduce::TEMPERATURE_CANDIDATES * samples.div_ceil(TEMPERATURE_CHUNK)
}

/// Where the chosen temperature lies in a vehicle's result.
pub const RESULT_TEMPERATURE_OFFSET: usize = 6;
