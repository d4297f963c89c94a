//! From rollout costs to the control update: min-subtracted softmax weights, their
//! statistics, and the weighted sum of the (regenerated) noise.
//!
//! CPU twin of `shaders/reduce.wgsl`. The noise is regenerated from its counters instead
//! of stored, so memory stays O(K).

use super::rollout::{correlated_noise, RolloutParams};
use super::schedule::Knot;
use crate::state::ControlF32;

/// How costs become weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Weighting {
    /// The paper code's form: `exp(−(S − S_min) / (λ·(S_max − S_min) + ε))`, a temperature
    /// scaled by the batch's cost spread.
    Normalized,
    /// The paper's formula: `exp(−(S − S_min) / λ)`.
    Plain,
}

/// Guards the normalised temperature against a zero spread.
pub const TEMPERATURE_EPSILON: f64 = 1e-10;

/// What the weighting saw in one batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct WeightStats {
    /// Smallest finite cost (NaN when none is finite).
    pub min_cost: f32,
    /// Largest finite cost (NaN when none is finite).
    pub max_cost: f32,
    /// Effective sample size `1 / Σ w²` (0 when no sample is finite).
    pub effective_sample_size: f32,
    /// Samples whose cost was not finite, for either reason: they collided with an obstacle
    /// (`collided_samples` of them) or went non-finite. They get zero weight.
    pub nonfinite_samples: u32,
    /// Of `nonfinite_samples`, those that collided with an obstacle (cost
    /// [`super::rollout::COLLIDED_COST`]).
    pub collided_samples: u32,
    /// The temperature the weights used, in cost units: λ for `plain`, λ·(S_max − S_min) + ε
    /// for `normalized`, the chosen one under `lambda = "auto"` (NaN when none is finite).
    pub temperature: f32,
    /// `Σ_k exp(−(S_k − S_min) / T)` over the finite costs (≥ 1; 0 when none is): what the
    /// weights were normalised by, so `crate::helpers` can weigh more samples in.
    pub weight_sum: f32,
}

impl WeightStats {
    /// The statistics of a batch with no sample to weigh: no finite cost, so NaN costs and
    /// temperature and an effective sample size and weight sum of 0.
    pub fn nothing_to_weigh(nonfinite_samples: u32, collided_samples: u32) -> Self {
        Self {
            min_cost: f32::NAN,
            max_cost: f32::NAN,
            effective_sample_size: 0.0,
            nonfinite_samples,
            collided_samples,
            temperature: f32::NAN,
            weight_sum: 0.0,
        }
    }

    /// True when every sample was non-finite, so no update can be formed.
    pub fn all_nonfinite(&self, samples: usize) -> bool {
        self.nonfinite_samples as usize == samples
    }
}

/// Candidate temperatures the adaptive λ evaluates per round (two rounds per batch, each
/// one pass over the costs).
pub const TEMPERATURE_CANDIDATES: usize = 16;
/// The first round's candidates run from 10^LO to 10^HI times the batch's cost spread,
/// evenly in log; the second round spans the pair that brackets the target.
pub const TEMPERATURE_LOG10_LO: f32 = -6.0;
/// See [`TEMPERATURE_LOG10_LO`]: at 10× the spread the weights are nearly uniform.
pub const TEMPERATURE_LOG10_HI: f32 = 1.0;

/// Per candidate c, `[Σ_k e_k, Σ_k e_k²]` with `e_k = exp(−(S_k − S_min)/T_c)`.
pub type TemperatureSums = [[f64; 2]; TEMPERATURE_CANDIDATES];

/// A round's candidate range: log10 of the first and last temperature over the spread.
pub type TemperatureRange = [f32; 2];

/// The first round's range.
pub const FIRST_TEMPERATURE_RANGE: TemperatureRange = [TEMPERATURE_LOG10_LO, TEMPERATURE_LOG10_HI];

/// The log10 of candidate `c`'s temperature relative to the cost spread.
#[inline(always)]
pub fn candidate_log10(range: TemperatureRange, c: usize) -> f32 {
    range[0] + (range[1] - range[0]) * c as f32 / (TEMPERATURE_CANDIDATES - 1) as f32
}

/// 1 / T_c for a batch whose finite costs span `spread` (> 0).
#[inline(always)]
pub fn candidate_inverse_temperature(spread: f32, range: TemperatureRange, c: usize) -> f32 {
    1.0 / (spread * (candidate_log10(range, c) * core::f32::consts::LN_10).exp())
}

/// The first candidate whose effective sample size `(Σe)²/Σe²` reaches `target` (the ESS
/// grows with T), or `TEMPERATURE_CANDIDATES` when none does.
fn first_reaching(sums: &TemperatureSums, target: f32) -> usize {
    (0..TEMPERATURE_CANDIDATES)
        .find(|&c| candidate_ess(sums, c) >= target)
        .unwrap_or(TEMPERATURE_CANDIDATES)
}

fn candidate_ess(sums: &TemperatureSums, c: usize) -> f32 {
    effective_sample_size(sums[c][0], sums[c][1])
}

/// After the first round: the range of the candidate pair that brackets `target` (a
/// single point at either end when no pair does).
pub fn bracket_temperature(
    sums: &TemperatureSums,
    range: TemperatureRange,
    target: f32,
) -> TemperatureRange {
    match first_reaching(sums, target) {
        0 => [range[0], range[0]],
        TEMPERATURE_CANDIDATES => [range[1], range[1]],
        c => [candidate_log10(range, c - 1), candidate_log10(range, c)],
    }
}

/// After the second round: the temperature (cost units) with an effective sample size of
/// `target`, log T interpolated against log ESS between the bracketing candidates. A zero
/// spread (all finite costs equal) makes every temperature give uniform weights; it
/// returns 1.
pub fn pick_temperature(
    sums: &TemperatureSums,
    range: TemperatureRange,
    spread: f32,
    target: f32,
) -> f32 {
    if !(spread > 0.0 && spread.is_finite()) {
        return 1.0;
    }
    let log_t = |c: usize| candidate_log10(range, c) * core::f32::consts::LN_10 + spread.ln();
    let c = first_reaching(sums, target);
    if c == 0 {
        return log_t(0).exp();
    }
    if c == TEMPERATURE_CANDIDATES {
        return log_t(TEMPERATURE_CANDIDATES - 1).exp();
    }
    let (lo, hi) = (candidate_ess(sums, c - 1).ln(), candidate_ess(sums, c).ln());
    let f = if hi > lo {
        ((target.ln() - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    (log_t(c - 1) + f * (log_t(c) - log_t(c - 1))).exp()
}

/// How many of `costs` mark a collision ([`super::rollout::is_collided_cost`]).
pub fn collided_count(costs: &[f32]) -> u32 {
    costs
        .iter()
        .filter(|&&s| super::rollout::is_collided_cost(s))
        .count() as u32
}

/// The smallest and largest finite cost and the count of non-finite ones.
pub fn cost_range(costs: &[f32]) -> (f32, f32, u32) {
    let (mut min, mut max, mut nonfinite) = (f32::INFINITY, f32::NEG_INFINITY, 0u32);
    for &s in costs {
        if s.is_finite() {
            min = min.min(s);
            max = max.max(s);
        } else {
            nonfinite += 1;
        }
    }
    (min, max, nonfinite)
}

/// Adds `costs`' terms to each candidate's sums of the round over `range` (`min` and
/// `spread` of the whole batch); non-finite costs add nothing. The exponentials are f32,
/// as on the device.
pub fn temperature_sums(
    costs: &[f32],
    min: f32,
    spread: f32,
    range: TemperatureRange,
    sums: &mut TemperatureSums,
) {
    let inv: [f32; TEMPERATURE_CANDIDATES] =
        core::array::from_fn(|c| candidate_inverse_temperature(spread, range, c));
    for &s in costs {
        if !s.is_finite() {
            continue;
        }
        let d = s - min;
        for (sum, &i) in sums.iter_mut().zip(&inv) {
            let e = (-d * i).exp() as f64;
            sum[0] += e;
            sum[1] += e * e;
        }
    }
}

/// The effective sample size (Σw)²/Σw² of weights with sum `sum_w` and sum of squares
/// `sum_w2` (samples; 0 when no weight is left). The one formula of both backends: the CPU
/// passes its normalised weights' Σw = 1, the GPU its reduction's unnormalised sums.
pub fn effective_sample_size(sum_w: f64, sum_w2: f64) -> f32 {
    if sum_w2 > 0.0 {
        (sum_w * sum_w / sum_w2) as f32
    } else {
        0.0
    }
}

/// The two-round search: `round(range)` gives every candidate's sums over the costs for a
/// range; the first round brackets `ess_target`, the second picks within the bracket. The
/// one driver of the search for the scalar twin and the lanes.
pub fn search_temperature(
    spread: f32,
    ess_target: f32,
    mut round: impl FnMut(TemperatureRange) -> TemperatureSums,
) -> f32 {
    let bracket = bracket_temperature(
        &round(FIRST_TEMPERATURE_RANGE),
        FIRST_TEMPERATURE_RANGE,
        ess_target,
    );
    pick_temperature(&round(bracket), bracket, spread, ess_target)
}

/// Fills `weights` (normalised to sum 1) from `costs`; non-finite costs get weight 0.
pub fn softmax_weights(
    costs: &[f32],
    mode: Weighting,
    lambda: f32,
    weights: &mut [f32],
) -> WeightStats {
    let (min, max, nonfinite) = cost_range(costs);
    let temperature = fixed_temperature(mode, lambda, min, max);
    weights_at_temperature(costs, (min, max, nonfinite), temperature, weights)
}

/// The temperature of a fixed λ over costs from `min` to `max` (the smallest and largest
/// finite): λ·(max − min) + ε when normalised, λ when plain. The one place the host forms
/// it; `weight_temperature` in `shaders/reduce.wgsl` is its twin.
pub fn fixed_temperature(mode: Weighting, lambda: f32, min: f32, max: f32) -> f64 {
    match mode {
        Weighting::Normalized => lambda as f64 * (max as f64 - min as f64) + TEMPERATURE_EPSILON,
        Weighting::Plain => lambda as f64,
    }
}

/// [`softmax_weights`] with the temperature chosen for an effective sample size of
/// `ess_target` samples (`lambda = "auto"`), the scalar twin of the device's search.
pub fn auto_softmax_weights(costs: &[f32], ess_target: f32, weights: &mut [f32]) -> WeightStats {
    let range = cost_range(costs);
    let spread = range.1 - range.0;
    let t = search_temperature(spread, ess_target, |r| {
        let mut sums = [[0.0f64; 2]; TEMPERATURE_CANDIDATES];
        temperature_sums(costs, range.0, spread, r, &mut sums);
        sums
    });
    weights_at_temperature(costs, range, t as f64, weights)
}

/// Min-subtracted softmax at `temperature` (cost units) over costs whose finite range and
/// non-finite count are `range`.
pub fn weights_at_temperature(
    costs: &[f32],
    range: (f32, f32, u32),
    temperature: f64,
    weights: &mut [f32],
) -> WeightStats {
    debug_assert_eq!(costs.len(), weights.len());
    let (min, max, nonfinite) = range;
    let collided = if nonfinite > 0 {
        collided_count(costs)
    } else {
        0
    };
    if nonfinite as usize == costs.len() {
        weights.fill(0.0);
        return WeightStats::nothing_to_weigh(nonfinite, collided);
    }
    let inv_t = 1.0 / temperature;
    let mut sum = 0.0f64;
    for (w, &s) in weights.iter_mut().zip(costs) {
        let e = if s.is_finite() {
            (-(s as f64 - min as f64) * inv_t).exp()
        } else {
            0.0
        };
        *w = e as f32;
        sum += e;
    }
    // The minimum's own term is exp(0) = 1, so sum ≥ 1.
    let inv_sum = 1.0 / sum;
    let mut sum_sq = 0.0f64;
    for w in weights.iter_mut() {
        let v = *w as f64 * inv_sum;
        *w = v as f32;
        sum_sq += v * v;
    }
    WeightStats {
        min_cost: min,
        max_cost: max,
        // The weights are normalised: Σw = 1.
        effective_sample_size: effective_sample_size(1.0, sum_sq),
        nonfinite_samples: nonfinite,
        collided_samples: collided,
        temperature: temperature as f32,
        weight_sum: sum as f32,
    }
}

/// `update[j] = Σ_k w_k δu_{k,j}`, regenerating each sample's noise from its counters.
pub fn weighted_noise_sum(
    weights: &[f32],
    rp: &RolloutParams,
    knots: &[Knot],
    update: &mut [ControlF32],
) {
    let mut acc = [[0.0f64; 4]; crate::kernels::MAX_HORIZON];
    let horizon = rp.horizon as usize;
    for (k, &w) in weights.iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        let mut du = [0.0f32; 4];
        for (j, a) in acc.iter_mut().enumerate().take(horizon) {
            du = correlated_noise(rp, &knots[j], k as u32, j as u32, &du);
            for c in 0..4 {
                a[c] += w as f64 * du[c] as f64;
            }
        }
    }
    for (u, a) in update.iter_mut().zip(acc.iter()).take(horizon) {
        *u = [a[0] as f32, a[1] as f32, a[2] as f32, a[3] as f32];
    }
}

/// One workgroup's ("block's") share of the reduction: the twin of a block record in
/// `shaders/shared/block.wgsl`. Its weights `e = exp(−(S − m_b) / T)` are relative to the
/// reference cost `m_b`, so blocks reduced before the batch's minimum is known combine
/// exactly (in real arithmetic) by [`combine_blocks`].
#[derive(Clone, Debug, PartialEq)]
pub struct BlockRecord {
    /// `m_b`: the block's smallest finite cost (the device's plain weighting with a fixed
    /// λ) or the batch's (the weightings that need the range first); +∞ when none is
    /// finite.
    pub reference_cost: f32,
    /// The block's largest finite cost (−∞ when none is finite).
    pub max_cost: f32,
    /// Non-finite costs in the block, collided ones included.
    pub nonfinite: u32,
    /// Of those, the costs that mark a collision.
    pub collided: u32,
    /// Σe and Σe² over the block.
    pub sum_e: [f64; 2],
    /// Σ e·δu_j per horizon step j.
    pub noise: Vec<[f64; 4]>,
}

/// The block of `costs` (samples `first`, `first + 1`, …) at `temperature`, its weights
/// relative to `reference_cost` or, when that is `None`, to the block's own smallest
/// finite cost (the device's plain weighting with a fixed λ, whose noise pass need not wait
/// for the batch's minimum). The noise is regenerated from its counters.
pub fn reduce_block(
    costs: &[f32],
    first: u32,
    reference_cost: Option<f32>,
    temperature: f64,
    rp: &RolloutParams,
    knots: &[Knot],
) -> BlockRecord {
    let (min, max, nonfinite) = cost_range(costs);
    let m = reference_cost.unwrap_or(min);
    let horizon = rp.horizon as usize;
    let mut block = BlockRecord {
        reference_cost: m,
        max_cost: max,
        nonfinite,
        collided: collided_count(costs),
        sum_e: [0.0; 2],
        noise: vec![[0.0; 4]; horizon],
    };
    for (i, &s) in costs.iter().enumerate() {
        if !s.is_finite() {
            continue;
        }
        let e = (-(s as f64 - m as f64) / temperature).exp();
        block.sum_e[0] += e;
        block.sum_e[1] += e * e;
        let mut du = [0.0f32; 4];
        for (j, acc) in block.noise.iter_mut().enumerate() {
            du = correlated_noise(rp, &knots[j], first + i as u32, j as u32, &du);
            for c in 0..4 {
                acc[c] += e * du[c] as f64;
            }
        }
    }
    block
}

/// Combines `blocks` (in sample order) at `temperature` into the batch's statistics and
/// `update[j] = Σ_k w_k δu_{k,j}` with normalised weights: each block is rescaled by
/// `f_b = exp(−(m_b − m) / T)` to the batch's smallest cost `m` (1 when the block was
/// already relative to it). A block without weight adds nothing. The twin of `combine_main`
/// in `shaders/reduce.wgsl`.
pub fn combine_blocks(
    blocks: &[BlockRecord],
    temperature: f64,
    update: &mut [ControlF32],
) -> WeightStats {
    let min = blocks
        .iter()
        .map(|b| b.reference_cost)
        .fold(f32::INFINITY, f32::min);
    let max = blocks
        .iter()
        .map(|b| b.max_cost)
        .fold(f32::NEG_INFINITY, f32::max);
    let nonfinite: u32 = blocks.iter().map(|b| b.nonfinite).sum();
    let collided: u32 = blocks.iter().map(|b| b.collided).sum();
    let mut sum = [0.0f64; 2];
    let mut acc = vec![[0.0f64; 4]; update.len()];
    for b in blocks.iter().filter(|b| b.sum_e[0] > 0.0) {
        let f = (-(b.reference_cost as f64 - min as f64) / temperature).exp();
        sum[0] += f * b.sum_e[0];
        sum[1] += f * f * b.sum_e[1];
        for (a, n) in acc.iter_mut().zip(&b.noise) {
            for c in 0..4 {
                a[c] += f * n[c];
            }
        }
    }
    if sum[0] <= 0.0 {
        update.fill([0.0; 4]);
        return WeightStats::nothing_to_weigh(nonfinite, collided);
    }
    for (u, a) in update.iter_mut().zip(&acc) {
        *u = a.map(|v| (v / sum[0]) as f32);
    }
    WeightStats {
        min_cost: min,
        max_cost: max,
        effective_sample_size: effective_sample_size(sum[0], sum[1]),
        nonfinite_samples: nonfinite,
        collided_samples: collided,
        temperature: temperature as f32,
        weight_sum: sum[0] as f32,
    }
}

#[cfg(test)]
mod tests;
