//! The packed parameters and input layout of one batch, as the WGSL kernels read them.
//!
//! Twin of `shaders/shared/batch.wgsl` (its bindings, offsets and `BatchParams`).

use super::cost::CostParams;
use super::dynamics::DynamicsParams;
use super::reduce::Weighting;
use super::rollout::RolloutParams;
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
    /// Workgroups G dispatched by the per-sample passes; places the partials' regions.
    pub groups: u32,
    /// With `lambda = "auto"`, the effective sample size (samples) the temperature search
    /// aims for; 0 for a fixed λ.
    pub ess_target: f32,
}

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
}

const _: () = assert!(core::mem::size_of::<BatchParams>() == 320);
const _: () = assert!(core::mem::offset_of!(BatchParams, dynamics) == 80);
const _: () = assert!(core::mem::offset_of!(BatchParams, cost) == 128);
const _: () = assert!(core::mem::offset_of!(BatchParams, reduce) == 304);

/// Offset (floats) of the start state in the inputs buffer.
pub const INPUT_STATE_OFFSET: usize = 0;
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

/// Length (floats) of the inputs buffer for horizon `n` and `obstacles` obstacles.
pub fn input_len(n: usize, obstacles: usize) -> usize {
    input_obstacle_offset(n) + super::obstacles::OBSTACLE_FLOATS * obstacles
}

/// Offset (floats) of the update in the result buffer.
pub const RESULT_UPDATE_OFFSET: usize = 8;

/// Samples per workgroup of the adaptive temperature's partial pass.
///
/// Keep in sync with `TEMPERATURE_CHUNK` in `shaders/reduce.wgsl`.
pub const TEMPERATURE_CHUNK: usize = 2048;

/// Offset (floats) of the adaptive temperature's partial sums in the partials buffer.
pub fn partial_temperature_offset(groups: usize, n: usize) -> usize {
    groups * (6 + 4 * n)
}

/// Length (floats) of the partials buffer for `groups` workgroups, horizon `n` and
/// `samples` samples: min/max/count, weight sums, noise sums, then two sums per
/// temperature candidate per [`TEMPERATURE_CHUNK`] samples.
pub fn partials_len(groups: usize, n: usize, samples: usize) -> usize {
    partial_temperature_offset(groups, n)
        + 2 * super::reduce::TEMPERATURE_CANDIDATES * samples.div_ceil(TEMPERATURE_CHUNK)
}

/// Where the chosen temperature lies in the result buffer.
pub const RESULT_TEMPERATURE_OFFSET: usize = 6;
