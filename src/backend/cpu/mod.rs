//! The native CPU backend: the rollout kernels over every sample, eight samples per SIMD
//! lane group (`lanes`), in blocks of [`BLOCK`] samples spread over the cores by rayon's
//! pool (threads made once, so even K = 500 splits across cores cheaply).
//!
//! The reduction is deterministic whatever the thread count: sums are formed per block and
//! combined in block order.
//!
//! A fleet (`run_fleet`) runs as one parallel job over its vehicles, each vehicle's batch
//! whole (costs, weights, update) on one core with its own buffers, so its noise and
//! weights stay in that core's cache and no stage waits for another vehicle; a fleet too
//! small to fill the cores also spreads each vehicle's blocks. A vehicle's blocks are the
//! blocks `run_batch` forms for it alone, reduced by the same functions in the same order,
//! so its results are bit for bit those of `run_batch` (a single batch is a fleet of one).
//!
//! Where it fits [`NOISE_BUDGET_BYTES`], the lanes keep the noise each rollout drew for the
//! weighted sum instead of generating it a second time.

mod costs;
pub mod lanes;
/// The lane operations, which belong to the kernels; here at the path the backend always had.
pub use crate::kernels::lanes as simd;
#[cfg(target_arch = "x86_64")]
mod simd16;
#[cfg(target_arch = "x86_64")]
mod simd8;

use super::{check_fleet, BackendError, BackendInfo, BackendKind, RolloutBackend, RolloutBatch};
use crate::kernels::reduce::{
    cost_range, search_temperature, softmax_weights, temperature_sums, weighted_noise_sum,
    weights_at_temperature, TemperatureRange, TemperatureSums, WeightStats, TEMPERATURE_CANDIDATES,
};
use crate::kernels::rollout::RolloutParams;
use crate::kernels::schedule::Knot;
use crate::kernels::MAX_HORIZON;
use crate::state::ControlF32;
use costs::*;
pub use costs::{has_avx2_fma, has_avx512, LaneIsa};
use lanes::{correlated_noise_x8, temperature_sums_x8, ControlX8, StepConstants, LANES};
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

/// The memory (bytes) one batch of `samples` × `horizon` holds on `path`, as the
/// backend's buffers are sized for it: the costs and weights (8 bytes a sample), the kept
/// noise (lanes, where it fits [`NOISE_BUDGET_BYTES`]), and each block's temperature and
/// update sums.
pub fn batch_bytes(samples: usize, horizon: usize, path: CpuPath) -> usize {
    let layout = Layout::new(samples, horizon);
    let noise = layout.blocks * BLOCK * horizon * core::mem::size_of::<[f32; 4]>();
    let kept_noise = if path == CpuPath::Lanes && noise <= NOISE_BUDGET_BYTES {
        noise
    } else {
        0
    };
    samples * 2 * core::mem::size_of::<f32>()
        + kept_noise
        + layout.blocks * core::mem::size_of::<TemperatureSums>()
        + layout.blocks * horizon * core::mem::size_of::<[f64; 4]>()
}

/// Which implementation of the kernels runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum CpuPath {
    /// The scalar twins of the WGSL kernels, one sample at a time: the reference.
    Scalar,
    /// Eight samples per f32x8 lane group; each rollout's noise is kept for the weighted
    /// sum when it fits [`NOISE_BUDGET_BYTES`], and the rollouts run on the widest
    /// registers the CPU has, chosen at run time ([`LaneIsa::detect`]): sixteen samples
    /// per register with AVX-512, eight per AVX2 register with AVX2+FMA.
    // `--help` shows `help`, not the doc comment, so no rustdoc link reaches it.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "Eight samples per f32x8 lane group; each rollout's noise is kept for \
the weighted sum when it fits the noise budget (32 MiB), and the rollouts run on the \
widest registers the CPU has, chosen at run time: sixteen samples per register with \
AVX-512, eight per AVX2 register with AVX2+FMA"
        )
    )]
    Lanes,
    /// The lanes as they were before the noise buffer and AVX-512: the weighted sum
    /// regenerates the noise at any K, and the rollouts run eight wide as compiled for the
    /// build's target (AVX2 for the shipped x86-64-v3). Bit for bit the results of
    /// [`CpuPath::Lanes`]; kept to measure against.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The lanes as they were before the noise buffer and AVX-512: the \
weighted sum regenerates the noise at any K, and the rollouts run eight wide as compiled \
for the build's target (AVX2 for the shipped x86-64-v3). Bit for bit the results of \
`lanes`; kept to measure against"
        )
    )]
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
    /// One set of buffers per vehicle of the largest fleet so far (one for `run_batch`).
    vehicles: Vec<VehicleBuffers>,
    constants: StepConstants,
    /// The instructions the lane kernels' rollouts run on.
    isa: LaneIsa,
    /// The vehicle whose costs `last_costs` gives: the last of the last fleet.
    last: usize,
    /// The sample count of the last batch.
    last_samples: usize,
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
    /// more use rayon's global pool). In a browser (wasm32) it is always the caller's
    /// thread: a page's wasm has no threads to spawn, so rayon is never called there.
    pub fn with_path(path: CpuPath, threads: usize) -> Self {
        let threads = if cfg!(target_arch = "wasm32") {
            1
        } else {
            threads.max(1)
        };
        // rayon spawns its pool on first use; started here, the threads' creation and
        // first wake-up are not paid inside the first control step. On one of the pool's
        // own threads the pool already runs.
        if threads > 1 && rayon::current_thread_index().is_none() {
            rayon::broadcast(|_| ());
        }
        Self {
            info: BackendInfo {
                kind: BackendKind::Cpu,
                adapter: cpu_model_name(),
                device_type: "Cpu".to_string(),
            },
            path,
            threads,
            vehicles: Vec::new(),
            constants: StepConstants {
                knots: Vec::with_capacity(MAX_HORIZON),
            },
            isa: if path == CpuPath::Lanes {
                LaneIsa::detect()
            } else {
                LaneIsa::Portable
            },
            last: 0,
            last_samples: 0,
        }
    }

    /// The implementation this backend runs.
    pub fn path(&self) -> CpuPath {
        self.path
    }

    /// The instructions the lanes' rollouts run on: [`LaneIsa::detect`] for
    /// [`CpuPath::Lanes`], [`LaneIsa::Portable`] for the other paths.
    pub fn lane_isa(&self) -> LaneIsa {
        self.isa
    }

    /// The lanes path on `isa`, or on [`LaneIsa::supported`] where the CPU has less: to
    /// compare the choices in one build, or to choose one other than [`LaneIsa::detect`]'s.
    /// The results are the same bits whichever runs.
    pub fn with_lane_isa(mut self, isa: LaneIsa) -> Self {
        if self.path == CpuPath::Lanes {
            self.isa = isa.min(LaneIsa::supported());
        }
        self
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

/// The shape of one vehicle's batch: K samples in blocks, horizon N.
#[derive(Clone, Copy, Debug)]
struct Layout {
    /// Samples K.
    samples: usize,
    /// Horizon N.
    horizon: usize,
    /// Blocks, ⌈K / BLOCK⌉.
    blocks: usize,
}

impl Layout {
    fn new(samples: usize, horizon: usize) -> Self {
        Self {
            samples,
            horizon,
            blocks: samples.div_ceil(BLOCK),
        }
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

/// One vehicle's buffers, reused from step to step (and by vehicle b of the next fleet).
#[derive(Default)]
struct VehicleBuffers {
    /// The K costs of the vehicle's last batch.
    costs: Vec<f32>,
    /// Their weights.
    weights: Vec<f32>,
    /// Per block, step and lane group (`[b][j·GROUPS + g]`), the noise the rollouts drew;
    /// empty when it is regenerated instead (see [`NOISE_BUDGET_BYTES`]).
    noise: Vec<ControlX8>,
    /// Per block, the adaptive temperature's candidate sums.
    temperature_sums: Vec<TemperatureSums>,
    /// Per block and step, `Σ w δu` of the block's samples: `blocks × N`.
    block_sums: Vec<[f64; 4]>,
}

/// What every vehicle of a run shares.
struct Shared<'a> {
    /// The kernels: lanes (true) or the scalar twin.
    lanes: bool,
    /// Whether the lanes keep their noise for the sum.
    keep: bool,
    /// The instructions the lane kernels' rollouts run on.
    isa: LaneIsa,
    /// Whether one vehicle's blocks run on rayon's pool.
    parallel_blocks: bool,
    constants: &'a StepConstants,
}

impl VehicleBuffers {
    /// Sizes the buffers for `layout` (keeping the noise only with `keep`).
    fn fit(&mut self, layout: &Layout, keep: bool) {
        let (k, n, blocks) = (layout.samples, layout.horizon, layout.blocks);
        self.costs.resize(k, 0.0);
        self.weights.resize(k, 0.0);
        if keep {
            self.noise.resize(blocks * GROUPS * n, [f32x8::ZERO; 4]);
        } else {
            self.noise = Vec::new();
        }
        self.temperature_sums
            .resize(blocks, [[0.0; 2]; TEMPERATURE_CANDIDATES]);
        self.block_sums.resize(blocks * n, [0.0; 4]);
    }

    /// One vehicle's batch, as `run_batch` does it: the costs per block, the weights, the
    /// update from per-block sums combined in block order (or the scalar twin's one pass).
    fn run(
        &mut self,
        batch: &RolloutBatch<'_>,
        layout: &Layout,
        shared: &Shared<'_>,
        update: &mut [ControlF32],
    ) -> WeightStats {
        let (k, n) = (layout.samples, layout.horizon);
        let parallel = shared.parallel_blocks;
        let lanes = shared.lanes;
        let per_block = GROUPS * n;

        // Costs, block by block.
        let cost_block = |(b, (costs, noise)): (usize, (&mut [f32], Option<&mut [ControlX8]>))| {
            if lanes {
                lane_costs(b * BLOCK, costs, noise, batch, shared.constants, shared.isa);
            } else {
                scalar_costs(b * BLOCK, costs, batch, shared.constants);
            }
        };
        let costs = &mut self.costs[..];
        match (shared.keep, parallel) {
            (true, true) => costs
                .par_chunks_mut(BLOCK)
                .zip(self.noise.par_chunks_mut(per_block).map(Some))
                .enumerate()
                .for_each(cost_block),
            (true, false) => costs
                .chunks_mut(BLOCK)
                .zip(self.noise.chunks_mut(per_block).map(Some))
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

        // Weights.
        let stats = if batch.ess_target > 0.0 {
            auto_weights(
                &self.costs,
                &mut self.weights,
                &mut self.temperature_sums,
                batch.ess_target,
                lanes,
                parallel,
            )
        } else {
            softmax_weights(
                &self.costs,
                batch.weighting,
                batch.lambda,
                &mut self.weights,
            )
        };
        if stats.all_nonfinite(k) {
            update.fill([0.0; 4]);
            return stats;
        }

        // The update.
        if !lanes {
            weighted_noise_sum(&self.weights, &batch.rollout, &batch.knots, update);
            return stats;
        }
        let (weights, noise) = (&self.weights, &self.noise);
        let keep = shared.keep;
        let sum_block = |(b, out): (usize, &mut [[f64; 4]])| {
            let w = &weights[b * BLOCK..((b + 1) * BLOCK).min(k)];
            if keep {
                lane_block_sum_kept(w, &noise[b * per_block..(b + 1) * per_block], n, out);
            } else {
                lane_block_sum(b * BLOCK, w, &batch.rollout, &batch.knots, out);
            }
        };
        for_each_chunk(parallel, &mut self.block_sums, n, sum_block);
        for (j, u) in update.iter_mut().enumerate() {
            let mut acc = [0.0f64; 4];
            for block in self.block_sums.chunks(n) {
                for c in 0..4 {
                    acc[c] += block[j][c];
                }
            }
            *u = acc.map(|v| v as f32);
        }
        stats
    }
}

impl CpuBackend {
    /// Runs a fleet already checked by [`check_fleet`] (one batch is a fleet of one):
    /// vehicle b's update into `updates[b·N ..][..N]`, its statistics into `stats[b]`.
    ///
    /// Each vehicle runs its whole batch as one job, on its own buffers, so its noise and
    /// weights stay in the cache of the core that made them; a fleet too small to fill the
    /// cores also spreads each vehicle's blocks. On more than one thread the run starts
    /// inside rayon's pool, so its stages fork and join there rather than each waking the
    /// pool from outside.
    fn run_vehicles(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) {
        let work = batches.len() * batches[0].rollout.samples as usize;
        if self.threads > 1 && work > BLOCK && rayon::current_thread_index().is_none() {
            rayon::scope(|_| self.run_vehicles_here(batches, updates, stats));
        } else {
            self.run_vehicles_here(batches, updates, stats);
        }
    }

    fn run_vehicles_here(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) {
        let count = batches.len();
        let first = &batches[0];
        let layout = Layout::new(
            first.rollout.samples as usize,
            first.rollout.horizon as usize,
        );
        let (k, n) = (layout.samples, layout.horizon);
        let parallel = self.threads > 1 && count * k > BLOCK;
        let keep = self.path == CpuPath::Lanes
            && count * layout.blocks * BLOCK * n * core::mem::size_of::<[f32; 4]>()
                <= NOISE_BUDGET_BYTES;
        if self.vehicles.len() < count {
            self.vehicles.resize_with(count, VehicleBuffers::default);
        }
        // Vehicles beyond this fleet keep their buffers (for the next, larger fleet)
        // unless the noise no longer fits.
        for (v, buffers) in self.vehicles.iter_mut().enumerate() {
            if v < count {
                buffers.fit(&layout, keep);
            } else if !keep {
                buffers.noise = Vec::new();
            }
        }
        self.last = count - 1;
        self.last_samples = k;
        self.constants.fill(n, &first.knots);
        let shared = Shared {
            lanes: self.path != CpuPath::Scalar,
            keep,
            isa: self.isa,
            parallel_blocks: parallel && count < 2 * self.threads,
            constants: &self.constants,
        };
        let run = |(((buffers, batch), update), s): (
            ((&mut VehicleBuffers, &RolloutBatch<'_>), &mut [ControlF32]),
            &mut WeightStats,
        )| {
            *s = buffers.run(batch, &layout, &shared, update);
        };
        let vehicles = &mut self.vehicles[..count];
        if parallel && count > 1 {
            vehicles
                .par_iter_mut()
                .zip(batches.par_iter())
                .zip(updates.par_chunks_mut(n))
                .zip(stats.par_iter_mut())
                .for_each(run);
        } else {
            vehicles
                .iter_mut()
                .zip(batches)
                .zip(updates.chunks_mut(n))
                .zip(stats.iter_mut())
                .for_each(run);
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
        crate::backend::run_as_fleet_of_one(batch, update, |b, u, st| {
            self.run_vehicles(b, u, st);
            Ok(())
        })
    }

    /// The whole fleet, each vehicle's batch one job of the pool; see the module docs.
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
        super::check_costs_len(self.last_samples, out.len())?;
        if let Some(v) = self.vehicles.get(self.last) {
            out.copy_from_slice(&v.costs[..self.last_samples]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backends_can_be_made_on_the_pools_own_threads() {
        // Every worker makes backends while the others are busy making theirs; there the
        // pool is already running, so the start-up broadcast is skipped.
        let made: Vec<CpuPath> = (0..64)
            .into_par_iter()
            .map(|_| CpuBackend::with_path(CpuPath::Lanes, 4).path())
            .collect();
        assert_eq!(made.len(), 64);
        assert_eq!(
            CpuBackend::with_path(CpuPath::Lanes, 4).path(),
            CpuPath::Lanes
        );
    }

    #[test]
    fn batch_bytes_is_what_the_buffers_hold() {
        // Below the noise budget (noise kept), above it (regenerated), and a ragged K.
        for (k, n) in [(500, 20), (300_000, 20), (4097, 256)] {
            let layout = Layout::new(k, n);
            let keep = layout.blocks * BLOCK * n * 16 <= NOISE_BUDGET_BYTES;
            let mut b = VehicleBuffers::default();
            b.fit(&layout, keep);
            let held = b.costs.len() * 4
                + b.weights.len() * 4
                + b.noise.len() * core::mem::size_of::<ControlX8>()
                + b.temperature_sums.len() * core::mem::size_of::<TemperatureSums>()
                + b.block_sums.len() * 32;
            assert_eq!(batch_bytes(k, n, CpuPath::Lanes), held, "K = {k}, N = {n}");
        }
        assert_eq!(
            batch_bytes(500, 20, CpuPath::Scalar),
            500 * 8 + 2 * 256 + 2 * 20 * 32
        );
    }
}
