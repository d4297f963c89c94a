//! The native CPU backend: the rollout kernels over every sample, eight samples per SIMD
//! lane group (`lanes`), in blocks of [`BLOCK`] samples spread over the cores by rayon's
//! pool (threads made once, so even K = 500 splits across cores cheaply).
//!
//! The reduction is deterministic whatever the thread count: sums are formed per block and
//! combined in block order.

pub mod lanes;

use super::{BackendError, BackendInfo, BackendKind, RolloutBackend, RolloutBatch};
use crate::config::MAX_HORIZON;
use crate::kernels::reduce::{
    cost_range, search_temperature, softmax_weights, temperature_sums, weighted_noise_sum,
    weights_at_temperature, TemperatureRange, TemperatureSums, WeightStats, TEMPERATURE_CANDIDATES,
};
use crate::kernels::rollout::{rollout, RolloutParams};
use crate::state::ControlF32;
use lanes::{correlated_noise_x8, rollout_x8, temperature_sums_x8, StepConstants, LANES};
use rayon::prelude::*;
use wide::f32x8;

/// Samples per block, the unit of parallel work and of the reduction (a multiple of
/// [`LANES`]; small enough that the paper's K = 500 makes two blocks).
pub const BLOCK: usize = 256;

/// Which implementation of the kernels runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CpuPath {
    /// The scalar twins of the WGSL kernels, one sample at a time: the reference.
    Scalar,
    /// Eight samples per f32x8 lane group.
    Lanes,
}

/// Runs rollouts on the CPU; buffers grow with K and are reused across steps.
pub struct CpuBackend {
    info: BackendInfo,
    path: CpuPath,
    threads: usize,
    costs: Vec<f32>,
    weights: Vec<f32>,
    /// Per block and step, `Σ w δu` of the block's samples: `blocks × N` entries.
    block_sums: Vec<[f64; 4]>,
    /// Per block, the adaptive temperature's candidate sums.
    temperature_sums: Vec<TemperatureSums>,
    constants: StepConstants,
}

impl Default for CpuBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuBackend {
    /// The vectorised backend on every core.
    pub fn new() -> Self {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self::with_path(CpuPath::Lanes, threads)
    }

    /// A backend running `path` on up to `threads` threads (1 runs on the caller's thread;
    /// more use rayon's global pool).
    pub fn with_path(path: CpuPath, threads: usize) -> Self {
        Self {
            info: BackendInfo {
                kind: BackendKind::Cpu,
                adapter: cpu_model_name(),
                device_type: "Cpu".to_string(),
            },
            path,
            threads: threads.max(1),
            costs: Vec::new(),
            weights: Vec::new(),
            block_sums: Vec::new(),
            temperature_sums: Vec::new(),
            constants: StepConstants {
                time_weight: Vec::with_capacity(MAX_HORIZON),
            },
        }
    }

    /// The implementation this backend runs.
    pub fn path(&self) -> CpuPath {
        self.path
    }

    fn parallel(&self, samples: usize) -> bool {
        self.threads > 1 && samples > BLOCK
    }
}

/// The CPU's model name from /proc/cpuinfo, or the architecture where that is unavailable.
fn cpu_model_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// Costs of samples `first .. first + costs.len()` with the lane kernels (a ragged tail
/// runs full lanes and keeps only the samples that exist).
fn lane_costs(
    first: usize,
    costs: &mut [f32],
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    for (g, chunk) in costs.chunks_mut(LANES).enumerate() {
        let c = rollout_x8(
            (first + g * LANES) as u32,
            batch.state,
            batch.nominal,
            batch.reference,
            batch.obstacles,
            &batch.rollout,
            &batch.dynamics,
            &batch.cost,
            constants,
        );
        chunk.copy_from_slice(&c[..chunk.len()]);
    }
}

/// `Σ w_k δu_k` per step over one block of samples starting at `first`, with lane noise:
/// f32 lanes within the block (at most 32 terms each), f64 across blocks.
fn lane_block_sum(first: usize, weights: &[f32], rp: &RolloutParams, out: &mut [[f64; 4]]) {
    let n = rp.horizon as usize;
    let mut acc = [[f32x8::ZERO; 4]; MAX_HORIZON];
    for (g, chunk) in weights.chunks(LANES).enumerate() {
        let mut w = [0.0f32; LANES];
        w[..chunk.len()].copy_from_slice(chunk);
        if w.iter().all(|&v| v == 0.0) {
            continue;
        }
        let w = f32x8::from(w);
        let mut du = [f32x8::ZERO; 4];
        for (j, a) in acc.iter_mut().enumerate().take(n) {
            du = correlated_noise_x8(rp, (first + g * LANES) as u32, j as u32, &du);
            for c in 0..4 {
                a[c] += w * du[c];
            }
        }
    }
    for (o, a) in out.iter_mut().zip(&acc).take(n) {
        *o = core::array::from_fn(|c| a[c].to_array().iter().map(|&v| v as f64).sum());
    }
}

impl CpuBackend {
    /// The weights at the temperature whose effective sample size is `ess_target`: the
    /// candidates' sums per block (scalar or lanes, as the path), combined in block order,
    /// so the choice is the same for any thread count.
    fn auto_weights(&mut self, ess_target: f32, parallel: bool) -> WeightStats {
        let range = cost_range(&self.costs);
        let (min, spread) = (range.0, range.1 - range.0);
        let t = search_temperature(spread, ess_target, |r| {
            self.temperature_round(min, spread, r, parallel)
        });
        weights_at_temperature(&self.costs, range, t as f64, &mut self.weights)
    }

    /// One round of the temperature search: every candidate's sums over the costs.
    fn temperature_round(
        &mut self,
        min: f32,
        spread: f32,
        range: TemperatureRange,
        parallel: bool,
    ) -> TemperatureSums {
        let blocks = self.costs.len().div_ceil(BLOCK);
        self.temperature_sums.clear();
        self.temperature_sums
            .resize(blocks, [[0.0; 2]; TEMPERATURE_CANDIDATES]);
        let lanes = self.path == CpuPath::Lanes;
        let costs = &self.costs;
        let sum_block = |(b, sums): (usize, &mut TemperatureSums)| {
            let block = &costs[b * BLOCK..((b + 1) * BLOCK).min(costs.len())];
            if lanes {
                temperature_sums_x8(block, min, spread, range, sums);
            } else {
                temperature_sums(block, min, spread, range, sums);
            }
        };
        if parallel {
            self.temperature_sums
                .par_iter_mut()
                .enumerate()
                .for_each(sum_block);
        } else {
            self.temperature_sums
                .iter_mut()
                .enumerate()
                .for_each(sum_block);
        }
        let mut sums = [[0.0f64; 2]; TEMPERATURE_CANDIDATES];
        for block in &self.temperature_sums {
            for (s, b) in sums.iter_mut().zip(block) {
                s[0] += b[0];
                s[1] += b[1];
            }
        }
        sums
    }
}

impl RolloutBackend for CpuBackend {
    fn info(&self) -> &BackendInfo {
        &self.info
    }

    fn run_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        update: &mut [ControlF32],
    ) -> Result<WeightStats, BackendError> {
        let k = batch.rollout.samples as usize;
        let n = batch.rollout.horizon as usize;
        batch.check_lengths(update.len())?;
        if self.costs.len() != k {
            self.costs.resize(k, 0.0);
            self.weights.resize(k, 0.0);
        }
        let parallel = self.parallel(k);
        match self.path {
            CpuPath::Scalar => {
                for (sample, cost) in self.costs.iter_mut().enumerate() {
                    *cost = rollout(
                        sample as u32,
                        batch.state,
                        batch.nominal,
                        batch.reference,
                        batch.obstacles,
                        &batch.rollout,
                        &batch.dynamics,
                        &batch.cost,
                        |_, _| {},
                    );
                }
            }
            CpuPath::Lanes => {
                self.constants.fill(n, &batch.cost);
                let constants = &self.constants;
                let cost_block = |(b, costs): (usize, &mut [f32])| {
                    lane_costs(b * BLOCK, costs, batch, constants)
                };
                if parallel {
                    self.costs
                        .par_chunks_mut(BLOCK)
                        .enumerate()
                        .for_each(cost_block);
                } else {
                    self.costs
                        .chunks_mut(BLOCK)
                        .enumerate()
                        .for_each(cost_block);
                }
            }
        }
        let stats = if batch.ess_target > 0.0 {
            self.auto_weights(batch.ess_target, parallel)
        } else {
            softmax_weights(
                &self.costs,
                batch.weighting,
                batch.lambda,
                &mut self.weights,
            )
        };
        if stats.all_nonfinite(k) {
            update[..n].fill([0.0; 4]);
            return Ok(stats);
        }
        if self.path == CpuPath::Scalar {
            weighted_noise_sum(&self.weights, &batch.rollout, &mut update[..n]);
            return Ok(stats);
        }
        self.block_sums.resize(k.div_ceil(BLOCK) * n, [0.0; 4]);
        let rp = &batch.rollout;
        let weights = &self.weights;
        let sum_block = |(b, out): (usize, &mut [[f64; 4]])| {
            let end = ((b + 1) * BLOCK).min(k);
            lane_block_sum(b * BLOCK, &weights[b * BLOCK..end], rp, out);
        };
        if parallel {
            self.block_sums
                .par_chunks_mut(n)
                .enumerate()
                .for_each(sum_block);
        } else {
            self.block_sums
                .chunks_mut(n)
                .enumerate()
                .for_each(sum_block);
        }
        for (j, u) in update[..n].iter_mut().enumerate() {
            let mut acc = [0.0f64; 4];
            for block in self.block_sums.chunks(n) {
                for c in 0..4 {
                    acc[c] += block[j][c];
                }
            }
            *u = acc.map(|v| v as f32);
        }
        Ok(stats)
    }

    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        super::check_costs_len(self.costs.len(), out.len())?;
        out.copy_from_slice(&self.costs);
        Ok(())
    }
}
