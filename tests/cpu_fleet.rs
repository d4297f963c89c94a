//! The CPU backend's fleet: `run_fleet` over B vehicles gives each vehicle bit for bit what
//! `run_batch` of its batch alone gives, on the lanes and the scalar path, for every
//! weighting, ragged K and B not a power of two.

mod common;
mod cpu_fixture;

use cpu_fixture::{scenarios, stats_bits, update_bits, Vehicle};
use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::{RolloutBackend, RolloutBatch};
use quadmppi::kernels::reduce::WeightStats;

/// Runs the fleet on `fleet` and each vehicle alone on a fresh backend of the same path
/// and thread count, and demands equal bits.
fn check_fleet_equals_batches(path: CpuPath, threads: usize, samples: usize, vehicles: usize) {
    for obstacles in [false, true] {
        for (name, scenario) in scenarios(samples) {
            let fleet: Vec<Vehicle> = (0..vehicles)
                .map(|v| Vehicle::new(&scenario, v, obstacles))
                .collect();
            let mut batches: Vec<RolloutBatch<'_>> =
                fleet.iter().map(|v| v.batch(&scenario)).collect();
            let n = scenario.mppi.horizon;
            // Vehicle 1 (where there is one) is lost: every rollout is non-finite.
            let mut lost = Vec::new();
            if vehicles > 2 {
                let mut s = fleet[1].state;
                s[2] = 1e30;
                lost.push(s);
                batches[1].state = &lost[0];
            }
            let what = format!(
                "{path:?} ×{threads} threads, K = {samples}, B = {vehicles}, {name}, obstacles {obstacles}"
            );
            let mut backend = CpuBackend::with_path(path, threads);
            let mut updates = vec![[f32::NAN; 4]; vehicles * n];
            let mut stats = vec![WeightStats::default(); vehicles];
            backend
                .run_fleet(&batches, &mut updates, &mut stats)
                .unwrap();
            let mut last = vec![0.0f32; samples];
            backend.last_costs(&mut last).unwrap();
            for (v, batch) in batches.iter().enumerate() {
                let mut alone = CpuBackend::with_path(path, threads);
                let mut update = vec![[f32::NAN; 4]; n];
                let s = alone.run_batch(batch, &mut update).unwrap();
                assert_eq!(
                    stats_bits(&stats[v]),
                    stats_bits(&s),
                    "{what}: vehicle {v} statistics {:?} alone {:?}",
                    stats[v],
                    s
                );
                assert_eq!(
                    update_bits(&updates[v * n..(v + 1) * n]),
                    update_bits(&update),
                    "{what}: vehicle {v} update differs from its batch alone"
                );
                if v + 1 == vehicles {
                    let mut costs = vec![0.0f32; samples];
                    alone.last_costs(&mut costs).unwrap();
                    assert_eq!(
                        last.iter().map(|c| c.to_bits()).collect::<Vec<_>>(),
                        costs.iter().map(|c| c.to_bits()).collect::<Vec<_>>(),
                        "{what}: last_costs after the fleet are not the last vehicle's"
                    );
                }
            }
            if vehicles > 2 {
                assert!(stats[1].all_nonfinite(samples), "{what}: {:?}", stats[1]);
                assert!(updates[n..2 * n].iter().flatten().all(|&u| u == 0.0));
                assert!(!stats[0].all_nonfinite(samples));
            }
            // The vehicles really differ.
            if vehicles > 1 {
                assert_ne!(
                    update_bits(&updates[..n]),
                    update_bits(&updates[(vehicles - 1) * n..]),
                    "{what}"
                );
            }
            if obstacles && name == "normalized" {
                let hit: u32 = stats.iter().map(|s| s.nonfinite_samples).sum();
                assert!(hit > 0, "{what}: no rollout collides");
            }
        }
    }
}

#[test]
fn lane_fleet_equals_its_batches_alone() {
    // Two threads: five vehicles fill them (each vehicle one job), three do not (each
    // vehicle's blocks spread too); many threads spread the blocks of seven; one thread
    // runs everything in turn.
    for (k, b, threads) in [(500, 5, 2), (1000, 3, 2), (13, 7, 64), (500, 3, 1)] {
        check_fleet_equals_batches(CpuPath::Lanes, threads, k, b);
    }
}

#[test]
fn scalar_fleet_equals_its_batches_alone() {
    check_fleet_equals_batches(CpuPath::Scalar, 1, 500, 3);
    check_fleet_equals_batches(CpuPath::Scalar, 2, 300, 5);
}

#[test]
fn a_fleet_of_one_and_a_fleet_after_another_size_reuse_the_buffers() {
    // Sizes change between calls: the buffers regrow or shrink and results stay exact.
    let (_, scenario) = scenarios(700).remove(0);
    let fleet: Vec<Vehicle> = (0..6).map(|v| Vehicle::new(&scenario, v, false)).collect();
    let batches: Vec<RolloutBatch<'_>> = fleet.iter().map(|v| v.batch(&scenario)).collect();
    let n = scenario.mppi.horizon;
    let mut backend = CpuBackend::new();
    let mut alone = CpuBackend::new();
    for b in [6usize, 1, 4] {
        let mut updates = vec![[0.0f32; 4]; b * n];
        let mut stats = vec![WeightStats::default(); b];
        backend
            .run_fleet(&batches[..b], &mut updates, &mut stats)
            .unwrap();
        for v in 0..b {
            let mut update = vec![[0.0f32; 4]; n];
            let s = alone.run_batch(&batches[v], &mut update).unwrap();
            assert_eq!(
                stats_bits(&stats[v]),
                stats_bits(&s),
                "B = {b}, vehicle {v}"
            );
            assert_eq!(
                update_bits(&updates[v * n..(v + 1) * n]),
                update_bits(&update),
                "B = {b}, vehicle {v}"
            );
        }
    }
}

#[test]
fn a_fleet_that_does_not_share_its_settings_is_refused() {
    let (_, scenario) = scenarios(500).remove(0);
    let fleet: Vec<Vehicle> = (0..2).map(|v| Vehicle::new(&scenario, v, false)).collect();
    let mut batches: Vec<RolloutBatch<'_>> = fleet.iter().map(|v| v.batch(&scenario)).collect();
    let n = scenario.mppi.horizon;
    let mut backend = CpuBackend::new();
    let mut updates = vec![[0.0f32; 4]; 2 * n];
    let mut stats = vec![WeightStats::default(); 2];
    batches[1].rollout.samples = 400;
    assert!(backend
        .run_fleet(&batches, &mut updates, &mut stats)
        .is_err());
    batches[1].rollout.samples = 500;
    assert!(backend
        .run_fleet(&batches, &mut updates[..n], &mut stats)
        .is_err());
    assert!(backend.run_fleet(&[], &mut [], &mut []).is_err());
    backend
        .run_fleet(&batches, &mut updates, &mut stats)
        .unwrap();
}
