//! The reduction's tests: weights, temperatures and block records against the two-pass
//! twins.

use super::*;

/// Rollout parameters drawing the noise of `samples` samples over `horizon` steps from
/// `seed` at `iteration`, every other field zero (white noise of σ = 0, no first-step
/// smoothness, previous control or motor thrust): each test sets the σ, first-step noise
/// and correlation whose noise it sums.
fn noise_params(samples: u32, horizon: u32, seed: [u32; 2], iteration: [u32; 2]) -> RolloutParams {
    RolloutParams {
        samples,
        horizon,
        seed,
        iteration,
        ..bytemuck::Zeroable::zeroed()
    }
}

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
    // +∞ marks a collision, NaN any other non-finite rollout.
    assert_eq!(stats.collided_samples, 1);
    assert!(!stats.all_nonfinite(4));
    let stats = softmax_weights(&[f32::NAN; 3], Weighting::Plain, 0.05, &mut w[..3]);
    assert!(stats.all_nonfinite(3));
    assert_eq!(stats.collided_samples, 0);
    let block = reduce_block(&costs, 0, None, 1.0, &bytemuck::Zeroable::zeroed(), &[]);
    assert_eq!((block.nonfinite, block.collided), (2, 1));
    assert_eq!(&w[..3], &[0.0; 3]);
}

/// Costs shaped like a rollout batch's: a hard floor near the best sample and a long
/// right tail, over several magnitudes of spread.
fn synthetic_costs(k: usize, scale: f32, seed: u32) -> Vec<f32> {
    (0..k)
        .map(|i| {
            let u = ((i as u32).wrapping_mul(2_654_435_761) ^ seed) as f32 / u32::MAX as f32;
            let z = crate::kernels::rng::normal4::<f32>([seed, 1], 0, i as u32, 0)[0];
            scale * (1.0 + 3.0 * u * u + 0.5 * z.abs())
        })
        .collect()
}

#[test]
fn auto_temperature_hits_its_effective_sample_size() {
    for (k, scale) in [(500usize, 1.0f32), (4096, 30.0), (65_536, 2000.0)] {
        for target in [32.0f32, 0.02 * k as f32, 0.1 * k as f32, 0.5 * k as f32] {
            let target = target.max(32.0);
            let costs = synthetic_costs(k, scale, 7);
            let mut w = vec![0.0f32; k];
            let stats = auto_softmax_weights(&costs, target, &mut w);
            let ratio = stats.effective_sample_size / target;
            assert!(
                (0.99..1.01).contains(&ratio),
                "K {k}, spread ×{scale}: ESS {} for target {target}",
                stats.effective_sample_size
            );
            assert!(stats.temperature > 0.0 && stats.temperature.is_finite());
        }
    }
    // Equal costs: uniform weights whatever the target.
    let mut w = vec![0.0f32; 100];
    let stats = auto_softmax_weights(&[5.0; 100], 10.0, &mut w);
    assert!((stats.effective_sample_size - 100.0).abs() < 1e-3);
    // A target of K gets the nearly uniform end of the candidates.
    let costs = synthetic_costs(1000, 1.0, 3);
    let mut w = vec![0.0f32; 1000];
    let stats = auto_softmax_weights(&costs, 1000.0, &mut w);
    assert!(stats.effective_sample_size > 950.0, "{stats:?}");
}

#[test]
fn auto_temperature_ignores_nonfinite_costs() {
    let mut costs = synthetic_costs(4096, 10.0, 11);
    for c in costs.iter_mut().step_by(3) {
        *c = f32::INFINITY;
    }
    let mut w = vec![0.0f32; costs.len()];
    let stats = auto_softmax_weights(&costs, 100.0, &mut w);
    assert_eq!(stats.nonfinite_samples, 1366);
    assert!(
        (stats.effective_sample_size / 100.0 - 1.0).abs() < 0.01,
        "{stats:?}"
    );
    assert!(w.iter().step_by(3).all(|&v| v == 0.0));
}

#[test]
fn a_single_weight_reproduces_that_samples_noise() {
    let rp = RolloutParams {
        sigma: [1.0, 0.5, 0.5, 0.25],
        first_step_noise: 1.0,
        ..noise_params(3, 5, [7, 0], [2, 0])
    };
    let mut update = [[0.0f32; 4]; 5];
    weighted_noise_sum(
        &[0.0, 1.0, 0.0],
        &rp,
        &Knot::uniform(5, 0.05, rp.noise_correlation),
        &mut update,
    );
    for (j, u) in update.iter().enumerate() {
        assert_eq!(*u, crate::kernels::rollout::sample_noise(&rp, 1, j as u32));
    }
    // Smooth noise: the same sample's filtered sequence.
    let rp = RolloutParams {
        noise_correlation: 0.7,
        ..rp
    };
    weighted_noise_sum(
        &[0.0, 1.0, 0.0],
        &rp,
        &Knot::uniform(5, 0.05, rp.noise_correlation),
        &mut update,
    );
    let mut du = [0.0f32; 4];
    for (j, u) in update.iter().enumerate() {
        du = correlated_noise(&rp, &Knot::per_step(j, 0.05, 1.0, 0.7), 1, j as u32, &du);
        assert_eq!(*u, du);
    }
}

/// The blocks of `costs` (256 samples each) relative to their own minimum (`own`) or
/// to the batch's, against the two-pass softmax and noise sum.
fn check_blocks(costs: &[f32], mode: Weighting, lambda: f32, own: bool) {
    let rp = RolloutParams {
        noise_correlation: 0.5,
        sigma: [1.0, 0.5, 0.5, 0.25],
        first_step_noise: 0.5,
        ..noise_params(costs.len() as u32, 7, [3, 1], [9, 0])
    };
    let mut w = vec![0.0f32; costs.len()];
    let two_pass = softmax_weights(costs, mode, lambda, &mut w);
    let mut expected = [[0.0f32; 4]; 7];
    let knots = Knot::uniform(7, 0.05, rp.noise_correlation);
    weighted_noise_sum(&w, &rp, &knots, &mut expected);
    let t = two_pass.temperature as f64;
    let (min, _, _) = cost_range(costs);
    let blocks: Vec<BlockRecord> = costs
        .chunks(256)
        .enumerate()
        .map(|(b, c)| reduce_block(c, 256 * b as u32, (!own).then_some(min), t, &rp, &knots))
        .collect();
    let mut update = [[0.0f32; 4]; 7];
    let stats = combine_blocks(&blocks, t, &mut update);
    assert_eq!(stats.min_cost, two_pass.min_cost);
    assert_eq!(stats.max_cost, two_pass.max_cost);
    assert_eq!(stats.nonfinite_samples, two_pass.nonfinite_samples);
    let ess = (stats.effective_sample_size / two_pass.effective_sample_size - 1.0).abs();
    assert!(ess < 1e-5, "ESS {stats:?} vs {two_pass:?}");
    for (j, (u, e)) in update.iter().zip(&expected).enumerate() {
        for c in 0..4 {
            let d = (u[c] - e[c]).abs() as f64;
            assert!(
                d <= 1e-5 * (e[c].abs() as f64).max(1e-3),
                "step {j} channel {c}: blocks {} vs two passes {}",
                u[c],
                e[c]
            );
        }
    }
}

#[test]
fn blocks_rescaled_to_the_minimum_match_two_passes() {
    // Ragged K, some non-finite costs, one block with none finite, the minimum late.
    let mut costs = synthetic_costs(1300, 50.0, 21);
    for c in costs.iter_mut().step_by(7) {
        *c = f32::INFINITY;
    }
    costs[256..512].fill(f32::INFINITY);
    costs[1290] = -3.0;
    for lambda in [0.5f32, 5.0, 40.0] {
        check_blocks(&costs, Weighting::Plain, lambda, true);
    }
    // The two-pass device path: every block relative to the batch's minimum.
    check_blocks(&costs, Weighting::Normalized, 0.05, false);
    check_blocks(&costs, Weighting::Plain, 5.0, false);
}

#[test]
fn blocks_with_no_finite_cost_give_no_update() {
    let costs = vec![f32::INFINITY; 600];
    let rp = RolloutParams {
        sigma: [1.0; 4],
        first_step_noise: 1.0,
        ..noise_params(600, 3, [1, 0], [0, 0])
    };
    let blocks: Vec<BlockRecord> = costs
        .chunks(256)
        .enumerate()
        .map(|(b, c)| {
            reduce_block(
                c,
                256 * b as u32,
                None,
                1.0,
                &rp,
                &Knot::uniform(3, 0.05, 0.0),
            )
        })
        .collect();
    let mut update = [[1.0f32; 4]; 3];
    let stats = combine_blocks(&blocks, 1.0, &mut update);
    assert!(stats.all_nonfinite(600));
    assert_eq!(update, [[0.0; 4]; 3]);
}
