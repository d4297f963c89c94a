//! Helper samples: sequences from outside the noise distribution, rolled out without noise
//! and weighed in beside the K random rollouts of a batch, so the weighting can choose a
//! sane sequence when the random samples are poor.
//!
//! Two helpers exist (`mppi.nominal_sample`, `mppi.recovery_sample`): the shifted nominal
//! itself, and the recovery controller's policy rolled out over the horizon by the model.
//! Each is costed on the host by the scalar rollout kernel (one rollout of N steps, the
//! cost the backends give a sample), then weighed at the batch's temperature into the
//! backend's weighted update. The backends are untouched, so the helpers act alike on
//! every backend; without helpers nothing here runs.

use crate::backend::RolloutBatch;
use crate::config::ModelConfig;
use crate::kernels::dynamics::{clip_control, rk4_step_disturbed, DynamicsParams};
use crate::kernels::reduce::WeightStats;
use crate::kernels::rollout::{rollout, RolloutParams};
use crate::kernels::schedule::Knot;
use crate::state::{ControlF32, State, StateF32};

/// The recovery controller's commands along the horizon: from `x0`, each step's command is
/// [`crate::recovery::recovery_control`] at the model's predicted state against the
/// reference sample of that step, clipped as a rollout clips, and the state advanced by the
/// model's RK4 step over the step's knot. `previous_thrust` bounds the first thrust change
/// (thrust-rate limit).
#[allow(clippy::too_many_arguments)]
pub fn recovery_policy(
    x0: &StateF32,
    reference: &[StateF32],
    knots: &[Knot],
    previous_thrust: f32,
    disturbance: &[f32; 3],
    model: &ModelConfig,
    dp: &DynamicsParams,
    out: &mut [ControlF32],
) {
    let pushed = nalgebra::Vector3::new(
        disturbance[0] as f64,
        disturbance[1] as f64,
        disturbance[2] as f64,
    );
    let mut x = *x0;
    let mut applied = previous_thrust;
    for (j, u) in out.iter_mut().enumerate() {
        let dp = &DynamicsParams {
            dt: knots[j].step_s,
            rate_decay_half: knots[j].rate_decay_half,
            ..*dp
        };
        let dt = dp.dt as f64;
        let (target, ahead) = (
            State::from_f32(&reference[j]),
            State::from_f32(&reference[(j + 1).min(reference.len() - 1)]),
        );
        // The observed disturbance pushes as well: command what is left.
        let accel = (ahead.v - target.v) / dt - pushed;
        let r = crate::recovery::recovery_control(&State::from_f32(&x), &target, &accel, model);
        *u = clip_control(&r.map(|v| v as f32), applied, dp);
        applied = u[0];
        x = rk4_step_disturbed(&x, u, disturbance, dp);
    }
}

/// The cost of flying `sequence` (N controls) without noise from `batch`'s state, against
/// its reference, obstacles and disturbance: the scalar rollout kernel's, so a helper is
/// costed exactly as a sample whose noise is `sequence − nominal`.
pub fn sequence_cost(batch: &RolloutBatch<'_>, sequence: &[ControlF32]) -> f32 {
    let noiseless = RolloutParams {
        sigma: [0.0; 4],
        ..batch.rollout
    };
    rollout(
        0,
        batch.state,
        sequence,
        batch.reference,
        batch.obstacles,
        &batch.knots,
        &batch.disturbance_m_s2,
        &noiseless,
        &batch.dynamics,
        &batch.cost,
        |_, _| {},
    )
}

/// Weighs helper sequences (each with its cost) into a batch's weighted update, at the
/// batch's temperature: `update` (`Σ_k w_k δu_k` with `w` normalised over the K samples)
/// becomes the normalised average over the K samples and the helpers, whose noise is their
/// sequence minus `nominal`; `stats` gets the new smallest cost, weight sum and effective
/// sample size. When no sample was finite, the best finite helper is taken whole. Helpers
/// with a non-finite cost weigh nothing. Returns true when any helper was finite.
pub fn weigh_in(
    helpers: &[(&[ControlF32], f32)],
    nominal: &[ControlF32],
    stats: &mut WeightStats,
    update: &mut [ControlF32],
) -> bool {
    let finite: Vec<&(&[ControlF32], f32)> =
        helpers.iter().filter(|(_, s)| s.is_finite()).collect();
    let Some(best) = finite.iter().map(|(_, s)| *s).reduce(f32::min) else {
        return false;
    };
    let samples_weigh = stats.weight_sum > 0.0 && stats.temperature.is_finite();
    let delta = |seq: &[ControlF32], j: usize, c: usize| (seq[j][c] - nominal[j][c]) as f64;
    if !samples_weigh {
        let (seq, _) = finite
            .iter()
            .find(|(_, s)| *s == best)
            .expect("the best is one of them");
        for (j, u) in update.iter_mut().enumerate() {
            *u = core::array::from_fn(|c| delta(seq, j, c) as f32);
        }
        stats.min_cost = best;
        stats.max_cost = best;
        stats.weight_sum = 1.0;
        stats.effective_sample_size = 1.0;
        return true;
    }
    let t = stats.temperature as f64;
    let m = (stats.min_cost.min(best)) as f64;
    // The samples' weights were relative to their own smallest cost; rescale them to m.
    let scale = (-(stats.min_cost as f64 - m) / t).exp();
    let samples_sum = stats.weight_sum as f64 * scale;
    // ESS = (Σe)² / Σe², so the samples' Σe² is (Σe)² / ESS.
    let samples_sq = if stats.effective_sample_size > 0.0 {
        samples_sum * samples_sum / stats.effective_sample_size as f64
    } else {
        0.0
    };
    let weights: Vec<f64> = finite
        .iter()
        .map(|(_, s)| (-(*s as f64 - m) / t).exp())
        .collect();
    let total = samples_sum + weights.iter().sum::<f64>();
    let total_sq = samples_sq + weights.iter().map(|e| e * e).sum::<f64>();
    for (j, u) in update.iter_mut().enumerate() {
        *u = core::array::from_fn(|c| {
            let helpers: f64 = finite
                .iter()
                .zip(&weights)
                .map(|((seq, _), e)| e * delta(seq, j, c))
                .sum();
            ((samples_sum * u[c] as f64 + helpers) / total) as f32
        });
    }
    stats.min_cost = m as f32;
    stats.weight_sum = total as f32;
    stats.effective_sample_size = (total * total / total_sq) as f32;
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(min: f32, temperature: f32, sum: f32, ess: f32) -> WeightStats {
        WeightStats {
            min_cost: min,
            max_cost: min + 100.0,
            effective_sample_size: ess,
            nonfinite_samples: 0,
            collided_samples: 0,
            temperature,
            weight_sum: sum,
        }
    }

    #[test]
    fn a_helper_weighs_in_at_the_batch_temperature() {
        let nominal = vec![[10.0f32, 0.0, 0.0, 0.0]; 2];
        let helper = vec![[12.0f32, 1.0, 0.0, 0.0]; 2];
        // The samples: Σe = 4 relative to S_min = 10, their average noise +1 N.
        let mut s = stats(10.0, 2.0, 4.0, 3.0);
        let mut update = vec![[1.0f32, 0.0, 0.0, 0.0]; 2];
        // The helper costs 10 + 2·ln 2 → e = exp(−ln 2) = 0.5 relative to S_min.
        let cost = 10.0 + 2.0 * 2f32.ln();
        assert!(weigh_in(&[(&helper, cost)], &nominal, &mut s, &mut update));
        let expected = (4.0 * 1.0 + 0.5 * 2.0) / 4.5;
        assert!((update[0][0] - expected).abs() < 1e-6, "{update:?}");
        assert!((update[1][1] - 0.5 / 4.5).abs() < 1e-6, "{update:?}");
        assert!((s.weight_sum - 4.5).abs() < 1e-5 && s.min_cost == 10.0);
        // Σe² of the samples was 16/3; with the helper's 0.25 the ESS is 4.5² / (16/3 + 1/4).
        let ess = 4.5f32 * 4.5 / (16.0 / 3.0 + 0.25);
        assert!((s.effective_sample_size - ess).abs() < 1e-4, "{s:?}");
    }

    #[test]
    fn a_better_helper_rescales_the_samples() {
        let nominal = vec![[10.0f32, 0.0, 0.0, 0.0]];
        let helper = vec![[11.0f32, 0.0, 0.0, 0.0]];
        let mut s = stats(10.0, 1.0, 1.0, 1.0);
        let mut update = vec![[0.0f32; 4]];
        // The helper is 50 cost units better: the samples' weight is e^−50 of its own.
        assert!(weigh_in(&[(&helper, -40.0)], &nominal, &mut s, &mut update));
        assert!((update[0][0] - 1.0).abs() < 1e-6 && s.min_cost == -40.0);
    }

    #[test]
    fn with_no_finite_sample_the_best_helper_is_taken_whole() {
        let nominal = vec![[10.0f32, 0.0, 0.0, 0.0]];
        let (a, b) = (
            vec![[9.0f32, 0.1, 0.0, 0.0]],
            vec![[13.0f32, 0.0, 0.0, 0.0]],
        );
        let mut s = WeightStats {
            nonfinite_samples: 64,
            min_cost: f32::NAN,
            temperature: f32::NAN,
            ..WeightStats::default()
        };
        let mut update = vec![[0.0f32; 4]];
        assert!(weigh_in(
            &[(&a, 7.0), (&b, 5.0)],
            &nominal,
            &mut s,
            &mut update
        ));
        assert_eq!(update[0], [3.0, 0.0, 0.0, 0.0]);
        let mut none = update.clone();
        assert!(!weigh_in(&[(&a, f32::NAN)], &nominal, &mut s, &mut none));
        assert_eq!(none, update);
    }

    #[test]
    fn the_recovery_policy_flies_back_to_the_reference() {
        let model = ModelConfig::default();
        let dp = model.to_kernel();
        let reference = vec![State::hover_at(nalgebra::Vector3::new(0.0, 0.0, 4.0)).to_f32(); 41];
        let start = State::hover_at(nalgebra::Vector3::new(1.0, 0.0, 3.5)).to_f32();
        let mut u = vec![[0.0f32; 4]; 40];
        recovery_policy(
            &start,
            &reference,
            &Knot::uniform(40, dp.dt, 0.0),
            11.87,
            &[0.0; 3],
            &model,
            &dp,
            &mut u,
        );
        let mut x = start;
        for c in &u {
            x = crate::kernels::dynamics::rk4_step(&x, c, &dp);
        }
        let off = |x: &StateF32| ((x[0]).powi(2) + x[1].powi(2) + (x[2] - 4.0).powi(2)).sqrt();
        assert!(
            off(&x) < 0.3 * off(&start),
            "{} m from {}",
            off(&x),
            off(&start)
        );
    }
}
