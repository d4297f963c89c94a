//! The native CPU backend: the rollout kernels over every sample, eight samples per SIMD
//! lane group (`lanes`), in blocks of [`BLOCK`] samples spread over the cores by rayon's
//! pool (threads made once, so even K = 500 splits across cores cheaply).
//!
//! The reduction is deterministic whatever the thread count: sums are formed per block and
//! combined in block order.
//!
//! A fleet (`run_fleet`) runs as one job per stage over every (vehicle × block) pair, or
//! per vehicle where a stage is per vehicle (the weights), instead of one fork-join per
//! vehicle and stage; each vehicle's blocks are the blocks `run_batch` forms for it alone,
//! reduced by the same functions in the same order, so its results are bit for bit those
//! of `run_batch` (a single batch is a fleet of one).

pub mod lanes;

use super::{check_fleet, BackendError, BackendInfo, BackendKind, RolloutBackend, RolloutBatch};
use crate::config::MAX_HORIZON;
use crate::kernels::reduce::{
    cost_range, search_temperature, softmax_weights, temperature_sums, weighted_noise_sum,
    weights_at_temperature, TemperatureRange, TemperatureSums, WeightStats, TEMPERATURE_CANDIDATES,
};
use crate::kernels::rollout::{rollout, RolloutParams};
use crate::state::ControlF32;
use lanes::{
    correlated_noise_x8, rollout_x8, temperature_sums_x8, ControlX8, StepConstants, LANES,
};
use rayon::prelude::*;
use wide::f32x8;

/// Samples per block, the unit of parallel work and of the reduction (a multiple of
/// [`LANES`]; small enough that the paper's K = 500 makes two blocks).
pub const BLOCK: usize = 256;

/// Lane groups per block.
const GROUPS: usize = BLOCK / LANES;

/// The most memory (bytes) the lanes path spends on keeping each rollout's noise for the
/// weighted sum: K·N·4 floats (per vehicle of a fleet) up to this are kept, so the noise is
/// generated once per step instead of twice; above it (K > 104,857 at N = 20) the sum
/// regenerates it from its counters and memory stays O(K). The same f32 values are read
/// as would be regenerated, so the result does not depend on which happens.
pub const NOISE_BUDGET_BYTES: usize = 32 << 20;

/// Which implementation of the kernels runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum CpuPath {
    /// The scalar twins of the WGSL kernels, one sample at a time: the reference.
    Scalar,
    /// Eight samples per f32x8 lane group; each rollout's noise is kept for the weighted
    /// sum when it fits [`NOISE_BUDGET_BYTES`], and the rollouts run compiled for
    /// AVX-512VL where the CPU has it ([`has_avx512`]).
    Lanes,
    /// The lanes as they were before the noise buffer: the weighted sum regenerates the
    /// noise at any K, and the rollouts run as compiled for the build's target (AVX2 for
    /// the shipped x86-64-v3). Bit for bit the results of [`CpuPath::Lanes`]; kept to
    /// measure against.
    LanesRegen,
}

impl CpuPath {
    /// `scalar`, `lanes` or `lanes-regen`.
    pub fn name(self) -> &'static str {
        match self {
            CpuPath::Scalar => "scalar",
            CpuPath::Lanes => "lanes",
            CpuPath::LanesRegen => "lanes-regen",
        }
    }
}

/// Runs rollouts on the CPU; buffers grow with K (and the fleet's size) and are reused
/// across steps.
pub struct CpuBackend {
    info: BackendInfo,
    path: CpuPath,
    threads: usize,
    /// Per vehicle, [`Layout::stride`] costs: its K samples, then padding to whole blocks.
    costs: Vec<f32>,
    /// The weights, laid out as `costs`.
    weights: Vec<f32>,
    /// Per vehicle, block and step, `Σ w δu` of the block's samples: `B × blocks × N`.
    block_sums: Vec<[f64; 4]>,
    /// Per vehicle and block, the adaptive temperature's candidate sums.
    temperature_sums: Vec<TemperatureSums>,
    /// Per vehicle, block, lane group and step, the noise its rollouts drew (empty when
    /// it is regenerated instead, see [`NOISE_BUDGET_BYTES`]).
    noise: Vec<ControlX8>,
    constants: StepConstants,
    /// Whether the lane kernels run compiled for AVX-512VL (see [`has_avx512`]).
    avx512: bool,
    /// Where the last batch's costs (the last vehicle's of a fleet) lie in `costs`.
    last: core::ops::Range<usize>,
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
            noise: Vec::new(),
            constants: StepConstants {
                time_weight: Vec::with_capacity(MAX_HORIZON),
            },
            avx512: path == CpuPath::Lanes && has_avx512(),
            last: 0..0,
        }
    }

    /// The implementation this backend runs.
    pub fn path(&self) -> CpuPath {
        self.path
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

/// How a fleet of B vehicles with K samples and horizon N lies in the backend's buffers.
#[derive(Clone, Copy, Debug)]
struct Layout {
    /// Samples K per vehicle.
    samples: usize,
    /// Horizon N.
    horizon: usize,
    /// Blocks per vehicle, ⌈K / BLOCK⌉.
    blocks: usize,
    /// Entries per vehicle in the per-sample buffers: `blocks × BLOCK`, so that the whole
    /// fleet splits into (vehicle × block) chunks of `BLOCK`.
    stride: usize,
}

impl Layout {
    fn new(samples: usize, horizon: usize) -> Self {
        let blocks = samples.div_ceil(BLOCK);
        Self {
            samples,
            horizon,
            blocks,
            stride: blocks * BLOCK,
        }
    }

    /// The samples of block `b` (the last one may be short).
    fn block_len(&self, b: usize) -> usize {
        (self.samples - b * BLOCK).min(BLOCK)
    }

    /// Vehicle `v`'s entries in a per-sample buffer.
    fn vehicle(&self, v: usize) -> core::ops::Range<usize> {
        v * self.stride..v * self.stride + self.samples
    }
}

/// Calls `f` on each `(index, chunk)` of `data` in chunks of `size`, on rayon's pool when
/// `parallel` (the results cannot differ: each chunk's work is its own).
fn for_each_chunk<T: Send>(
    parallel: bool,
    data: &mut [T],
    size: usize,
    f: impl Fn((usize, &mut [T])) + Send + Sync,
) {
    if parallel {
        data.par_chunks_mut(size).enumerate().for_each(f);
    } else {
        data.chunks_mut(size).enumerate().for_each(f);
    }
}

/// Costs of samples `first .. first + costs.len()` with the lane kernels (a ragged tail
/// runs full lanes and keeps only the samples that exist); with `noise` (one block's),
/// lane group g's noise at step j goes to `noise[j·GROUPS + g]`.
///
/// With `avx512`, the same code compiled for AVX-512VL runs (see [`has_avx512`]).
fn lane_costs(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
    avx512: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if avx512 {
        // SAFETY: `avx512` is only set where `has_avx512` found the features.
        unsafe { lane_costs_avx512(first, costs, noise, batch, constants) };
        return;
    }
    let _ = avx512;
    lane_costs_body(first, costs, noise, batch, constants);
}

/// True where the CPU has AVX-512 F, VL, DQ and BW (x86-64-v4).
///
/// The lanes stay eight wide, but code compiled for these features has 32 vector registers
/// instead of 16 (a rollout step holds four 13-vectors of RK4 slopes, so with 16 it spills
/// to the stack), folds broadcast constants into the arithmetic and keeps masks in mask
/// registers. The arithmetic is the same IEEE operations in the same order, so the results
/// are bit for bit those of the AVX2 build.
pub fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512bw")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`lane_costs_body`] compiled for AVX-512VL.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
fn lane_costs_avx512(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    lane_costs_body(first, costs, noise, batch, constants);
}

/// See [`lane_costs`].
#[inline(always)]
fn lane_costs_body(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    // Generic rather than `dyn`, so the recording (or none) inlines into the rollout.
    #[inline(always)]
    fn run(
        first: usize,
        batch: &RolloutBatch<'_>,
        constants: &StepConstants,
        record: impl FnMut(usize, &ControlX8),
    ) -> [f32; LANES] {
        rollout_x8(
            first as u32,
            batch.state,
            batch.nominal,
            batch.reference,
            batch.obstacles,
            &batch.rollout,
            &batch.dynamics,
            &batch.cost,
            constants,
            record,
        )
    }
    match noise {
        Some(noise) => {
            for (g, chunk) in costs.chunks_mut(LANES).enumerate() {
                let c = run(first + g * LANES, batch, constants, |j, du| {
                    noise[j * GROUPS + g] = *du
                });
                chunk.copy_from_slice(&c[..chunk.len()]);
            }
        }
        None => {
            for (g, chunk) in costs.chunks_mut(LANES).enumerate() {
                let c = run(first + g * LANES, batch, constants, |_, _| {});
                chunk.copy_from_slice(&c[..chunk.len()]);
            }
        }
    }
}

/// Costs of samples `first .. first + costs.len()` with the scalar twin.
fn scalar_costs(first: usize, costs: &mut [f32], batch: &RolloutBatch<'_>) {
    for (i, cost) in costs.iter_mut().enumerate() {
        *cost = rollout(
            (first + i) as u32,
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

/// [`lane_block_sum`] reading the noise the rollouts kept (`noise[j·GROUPS + g]` for lane
/// group g at step j) instead of regenerating it: the same values summed in the same order
/// (each step's accumulators over the groups in turn), so the same bits. Step by step, the
/// four accumulators stay in registers.
fn lane_block_sum_kept(weights: &[f32], noise: &[ControlX8], n: usize, out: &mut [[f64; 4]]) {
    let mut w = [f32x8::ZERO; GROUPS];
    let mut used = [false; GROUPS];
    let groups = weights.len().div_ceil(LANES);
    for (g, chunk) in weights.chunks(LANES).enumerate() {
        let mut lanes = [0.0f32; LANES];
        lanes[..chunk.len()].copy_from_slice(chunk);
        used[g] = lanes.iter().any(|&v| v != 0.0);
        w[g] = f32x8::from(lanes);
    }
    for (j, o) in out.iter_mut().enumerate().take(n) {
        let step = &noise[j * GROUPS..j * GROUPS + groups];
        let mut acc = [f32x8::ZERO; 4];
        for ((du, &w), &used) in step.iter().zip(&w).zip(&used) {
            if used {
                for c in 0..4 {
                    acc[c] += w * du[c];
                }
            }
        }
        *o = core::array::from_fn(|c| acc[c].to_array().iter().map(|&v| v as f64).sum());
    }
}

/// The weights at the temperature whose effective sample size is `ess_target`: the
/// candidates' sums per block (scalar or lanes), combined in block order, so the choice is
/// the same for any thread count. `sums` holds one entry per block.
fn auto_weights(
    costs: &[f32],
    weights: &mut [f32],
    sums: &mut [TemperatureSums],
    ess_target: f32,
    lanes: bool,
    parallel: bool,
) -> WeightStats {
    let range = cost_range(costs);
    let (min, spread) = (range.0, range.1 - range.0);
    let t = search_temperature(spread, ess_target, |r| {
        temperature_round(costs, sums, min, spread, r, lanes, parallel)
    });
    weights_at_temperature(costs, range, t as f64, weights)
}

/// One round of the temperature search: every candidate's sums over the costs, per block
/// into `block_sums` and then in block order.
fn temperature_round(
    costs: &[f32],
    block_sums: &mut [TemperatureSums],
    min: f32,
    spread: f32,
    range: TemperatureRange,
    lanes: bool,
    parallel: bool,
) -> TemperatureSums {
    let sum_block = |(b, sums): (usize, &mut [TemperatureSums])| {
        let block = &costs[b * BLOCK..((b + 1) * BLOCK).min(costs.len())];
        let sums = &mut sums[0];
        *sums = [[0.0; 2]; TEMPERATURE_CANDIDATES];
        if lanes {
            temperature_sums_x8(block, min, spread, range, sums);
        } else {
            temperature_sums(block, min, spread, range, sums);
        }
    };
    for_each_chunk(parallel, block_sums, 1, sum_block);
    let mut sums = [[0.0f64; 2]; TEMPERATURE_CANDIDATES];
    for block in block_sums.iter() {
        for (s, b) in sums.iter_mut().zip(block) {
            s[0] += b[0];
            s[1] += b[1];
        }
    }
    sums
}

/// One vehicle's share of the weighting stage: its index and weights, its blocks'
/// temperature sums and its statistics.
type WeighJob<'a> = (
    ((usize, &'a mut [f32]), &'a mut [TemperatureSums]),
    &'a mut WeightStats,
);

impl CpuBackend {
    /// Runs a fleet already checked by [`check_fleet`] (one batch is a fleet of one):
    /// vehicle b's update into `updates[b·N ..][..N]`, its statistics into `stats[b]`.
    fn run_vehicles(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) {
        let vehicles = batches.len();
        let first = &batches[0];
        let layout = Layout::new(
            first.rollout.samples as usize,
            first.rollout.horizon as usize,
        );
        let (k, n, blocks) = (layout.samples, layout.horizon, layout.blocks);
        let total = vehicles * layout.stride;
        if self.costs.len() != total {
            self.costs.resize(total, 0.0);
            self.weights.resize(total, 0.0);
        }
        self.temperature_sums
            .resize(vehicles * blocks, [[0.0; 2]; TEMPERATURE_CANDIDATES]);
        self.block_sums.resize(vehicles * blocks * n, [0.0; 4]);
        self.last = layout.vehicle(vehicles - 1);
        let parallel = self.threads > 1 && vehicles * k > BLOCK;
        let lanes = self.path != CpuPath::Scalar;
        let keep = self.path == CpuPath::Lanes
            && total * n * core::mem::size_of::<[f32; 4]>() <= NOISE_BUDGET_BYTES;
        let kept = vehicles * blocks * GROUPS * n;
        if keep {
            self.noise.resize(kept, [f32x8::ZERO; 4]);
        } else {
            self.noise = Vec::new();
        }

        // Costs: one job per (vehicle × block).
        self.constants.fill(n, &first.cost);
        let constants = &self.constants;
        let avx512 = self.avx512;
        let cost_block = |(i, (costs, noise)): (usize, (&mut [f32], Option<&mut [ControlX8]>))| {
            let (v, b) = (i / blocks, i % blocks);
            let costs = &mut costs[..layout.block_len(b)];
            if lanes {
                lane_costs(b * BLOCK, costs, noise, &batches[v], constants, avx512);
            } else {
                scalar_costs(b * BLOCK, costs, &batches[v]);
            }
        };
        let costs = &mut self.costs[..total];
        match (keep, parallel) {
            (true, true) => costs
                .par_chunks_mut(BLOCK)
                .zip(self.noise.par_chunks_mut(GROUPS * n).map(Some))
                .enumerate()
                .for_each(cost_block),
            (true, false) => costs
                .chunks_mut(BLOCK)
                .zip(self.noise.chunks_mut(GROUPS * n).map(Some))
                .enumerate()
                .for_each(cost_block),
            (false, true) => costs
                .par_chunks_mut(BLOCK)
                .map(|c| (c, None))
                .enumerate()
                .for_each(cost_block),
            (false, false) => costs
                .chunks_mut(BLOCK)
                .map(|c| (c, None))
                .enumerate()
                .for_each(cost_block),
        }

        // Weights: one job per vehicle; a lone vehicle's temperature search spreads its
        // blocks instead.
        let inner_parallel = parallel && vehicles < self.threads;
        let costs = &self.costs;
        let weigh = |(((v, weights), sums), s): WeighJob<'_>| {
            let batch = &batches[v];
            let costs = &costs[layout.vehicle(v)];
            let weights = &mut weights[..k];
            *s = if batch.ess_target > 0.0 {
                auto_weights(
                    costs,
                    weights,
                    sums,
                    batch.ess_target,
                    lanes,
                    inner_parallel,
                )
            } else {
                softmax_weights(costs, batch.weighting, batch.lambda, weights)
            };
        };
        let weights = &mut self.weights[..total];
        let sums = &mut self.temperature_sums[..];
        if parallel && vehicles > 1 {
            weights
                .par_chunks_mut(layout.stride)
                .enumerate()
                .zip(sums.par_chunks_mut(blocks))
                .zip(stats.par_iter_mut())
                .for_each(weigh);
        } else {
            weights
                .chunks_mut(layout.stride)
                .enumerate()
                .zip(sums.chunks_mut(blocks))
                .zip(stats.iter_mut())
                .for_each(weigh);
        }

        // The update: the scalar twin's one pass per vehicle, or the lanes' block sums over
        // every (vehicle × block), combined per vehicle in block order.
        let stats = &*stats;
        let weights = &self.weights;
        if !lanes {
            let sum = |(v, update): (usize, &mut [ControlF32])| {
                if stats[v].all_nonfinite(k) {
                    update.fill([0.0; 4]);
                } else {
                    weighted_noise_sum(&weights[layout.vehicle(v)], &batches[v].rollout, update);
                }
            };
            for_each_chunk(parallel, updates, n, sum);
            return;
        }
        let noise = &self.noise;
        let sum_block = |(i, out): (usize, &mut [[f64; 4]])| {
            let (v, b) = (i / blocks, i % blocks);
            if stats[v].all_nonfinite(k) {
                return;
            }
            let start = v * layout.stride + b * BLOCK;
            let w = &weights[start..start + layout.block_len(b)];
            if keep {
                lane_block_sum_kept(w, &noise[i * GROUPS * n..(i + 1) * GROUPS * n], n, out);
            } else {
                lane_block_sum(b * BLOCK, w, &batches[v].rollout, out);
            }
        };
        for_each_chunk(parallel, &mut self.block_sums[..], n, sum_block);
        for (v, (update, sums)) in updates
            .chunks_mut(n)
            .zip(self.block_sums.chunks(blocks * n))
            .enumerate()
        {
            if stats[v].all_nonfinite(k) {
                update.fill([0.0; 4]);
                continue;
            }
            for (j, u) in update.iter_mut().enumerate() {
                let mut acc = [0.0f64; 4];
                for block in sums.chunks(n) {
                    for c in 0..4 {
                        acc[c] += block[j][c];
                    }
                }
                *u = acc.map(|v| v as f32);
            }
        }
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
        batch.check_lengths(update.len())?;
        let n = batch.rollout.horizon as usize;
        let mut stats = [WeightStats::default()];
        self.run_vehicles(core::slice::from_ref(batch), &mut update[..n], &mut stats);
        Ok(stats[0])
    }

    /// The whole fleet as one job per stage over (vehicle × block); see the module docs.
    fn run_fleet(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        check_fleet(batches, updates.len(), stats.len())?;
        self.run_vehicles(batches, updates, stats);
        Ok(())
    }

    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        super::check_costs_len(self.last.len(), out.len())?;
        out.copy_from_slice(&self.costs[self.last.clone()]);
        Ok(())
    }
}
