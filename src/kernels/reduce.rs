//! From rollout costs to the control update: min-subtracted softmax weights, their
//! statistics, and the weighted sum of the (regenerated) noise.
//!
//! CPU twin of `shaders/reduce.wgsl`. The noise is regenerated from its counters instead
//! of stored, so memory stays O(K).

use super::rollout::{sample_noise, RolloutParams};
use crate::state::ControlF32;

/// How costs become weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
    /// Samples whose cost was not finite; they get zero weight.
    pub nonfinite_samples: u32,
}

impl WeightStats {
    /// True when every sample was non-finite, so no update can be formed.
    pub fn all_nonfinite(&self, samples: usize) -> bool {
        self.nonfinite_samples as usize == samples
    }
}

/// Fills `weights` (normalised to sum 1) from `costs`; non-finite costs get weight 0.
pub fn softmax_weights(
    costs: &[f32],
    mode: Weighting,
    lambda: f32,
    weights: &mut [f32],
) -> WeightStats {
    debug_assert_eq!(costs.len(), weights.len());
    let (mut min, mut max, mut nonfinite) = (f32::INFINITY, f32::NEG_INFINITY, 0u32);
    for &s in costs {
        if s.is_finite() {
            min = min.min(s);
            max = max.max(s);
        } else {
            nonfinite += 1;
        }
    }
    if nonfinite as usize == costs.len() {
        weights.fill(0.0);
        return WeightStats {
            min_cost: f32::NAN,
            max_cost: f32::NAN,
            effective_sample_size: 0.0,
            nonfinite_samples: nonfinite,
        };
    }
    let temperature = match mode {
        Weighting::Normalized => lambda as f64 * (max as f64 - min as f64) + TEMPERATURE_EPSILON,
        Weighting::Plain => lambda as f64,
    };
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
        effective_sample_size: (1.0 / sum_sq) as f32,
        nonfinite_samples: nonfinite,
    }
}

/// `update[j] = Σ_k w_k δu_{k,j}`, regenerating each sample's noise from its counters.
pub fn weighted_noise_sum(weights: &[f32], rp: &RolloutParams, update: &mut [ControlF32]) {
    let mut acc = [[0.0f64; 4]; crate::config::MAX_HORIZON];
    let horizon = rp.horizon as usize;
    for (k, &w) in weights.iter().enumerate() {
        if w == 0.0 {
            continue;
        }
        for (j, a) in acc.iter_mut().enumerate().take(horizon) {
            let du = sample_noise(rp, k as u32, j as u32);
            for c in 0..4 {
                a[c] += w as f64 * du[c] as f64;
            }
        }
    }
    for (u, a) in update.iter_mut().zip(acc.iter()).take(horizon) {
        *u = [a[0] as f32, a[1] as f32, a[2] as f32, a[3] as f32];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_costs_give_uniform_weights() {
        for mode in [Weighting::Normalized, Weighting::Plain] {
            let costs = vec![3.5f32; 400];
            let mut w = vec![0.0f32; 400];
            let stats = softmax_weights(&costs, mode, 0.05, &mut w);
            assert!(
                w.iter().all(|&v| (v - 1.0 / 400.0).abs() < 1e-9),
                "{mode:?}"
            );
            assert!((stats.effective_sample_size - 400.0).abs() < 1e-2);
        }
    }

    #[test]
    fn weights_sum_to_one_and_favour_low_cost() {
        let costs: Vec<f32> = (0..1000)
            .map(|i| 100.0 + ((i * 7919) % 1000) as f32)
            .collect();
        for mode in [Weighting::Normalized, Weighting::Plain] {
            let mut w = vec![0.0f32; costs.len()];
            let stats = softmax_weights(&costs, mode, 0.05, &mut w);
            let sum: f64 = w.iter().map(|&v| v as f64).sum();
            assert!((sum - 1.0).abs() < 1e-5, "{mode:?}: sum {sum}");
            let best = costs
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .unwrap()
                .0;
            assert!(w.iter().all(|&v| v <= w[best]), "{mode:?}");
            assert_eq!(stats.min_cost, 100.0);
            assert_eq!(stats.max_cost, 1099.0);
        }
        // Normalised: exp(−(S − S_min)/(0.05·999)); the cost-101 sample weighs exp(−1/49.95).
        let mut w = vec![0.0f32; costs.len()];
        softmax_weights(&costs, Weighting::Normalized, 0.05, &mut w);
        let i100 = costs.iter().position(|&c| c == 100.0).unwrap();
        let i101 = costs.iter().position(|&c| c == 101.0).unwrap();
        let ratio = w[i101] / w[i100];
        assert!(
            (ratio - (-1.0f32 / 49.95).exp()).abs() < 1e-6,
            "ratio {ratio}"
        );
    }

    #[test]
    fn nonfinite_costs_get_zero_weight_and_are_counted() {
        let costs = [1.0, f32::INFINITY, 2.0, f32::NAN];
        let mut w = [9.0f32; 4];
        let stats = softmax_weights(&costs, Weighting::Normalized, 0.05, &mut w);
        assert_eq!(w[1], 0.0);
        assert_eq!(w[3], 0.0);
        assert_eq!(stats.nonfinite_samples, 2);
        assert!(!stats.all_nonfinite(4));
        let stats = softmax_weights(&[f32::NAN; 3], Weighting::Plain, 0.05, &mut w[..3]);
        assert!(stats.all_nonfinite(3));
        assert_eq!(&w[..3], &[0.0; 3]);
    }

    #[test]
    fn a_single_weight_reproduces_that_samples_noise() {
        let rp = RolloutParams {
            samples: 3,
            horizon: 5,
            seed: [7, 0],
            iteration: [2, 0],
            previous_thrust: 0.0,
            pad: 0.0,
            sigma: [1.0, 0.5, 0.5, 0.25],
        };
        let mut update = [[0.0f32; 4]; 5];
        weighted_noise_sum(&[0.0, 1.0, 0.0], &rp, &mut update);
        for (j, u) in update.iter().enumerate() {
            assert_eq!(*u, sample_noise(&rp, 1, j as u32));
        }
    }
}
