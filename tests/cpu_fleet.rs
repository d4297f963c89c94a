//! The CPU backend's fleet: `run_fleet` over B vehicles gives each vehicle bit for bit what
//! `run_batch` of its batch alone gives, on the lanes and the scalar path, for every
//! weighting, ragged K and B not a power of two.

use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::{RolloutBackend, RolloutBatch};
use quadmppi::config::{Lambda, ObstacleConfig, ObstacleKind, Scenario};
use quadmppi::kernels::obstacles::Obstacle;
use quadmppi::kernels::reduce::{WeightStats, Weighting};
use quadmppi::kernels::rng::seed_key;
use quadmppi::kernels::rollout::RolloutParams;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::{ControlF32, StateF32, NX};
use rand::{Rng, SeedableRng};

/// One vehicle's inputs: its own state, nominal, reference slice, obstacles, seed,
/// iteration and previous control.
struct Vehicle {
    state: StateF32,
    nominal: Vec<ControlF32>,
    reference: Vec<StateF32>,
    obstacles: Vec<Obstacle>,
    seed: u64,
    iteration: u64,
    previous: ControlF32,
}

impl Vehicle {
    /// Vehicle `v` of a fleet flying `scenario`'s shape at its own point of the path.
    fn new(scenario: &Scenario, v: usize, obstacles: bool) -> Self {
        let n = scenario.mppi.horizon;
        let mut rng = rand::rngs::StdRng::seed_from_u64(1000 + v as u64);
        let r = Reference::generate(&scenario.reference, 20.0, scenario.model.dt_s);
        let at = 13 + 29 * v;
        let mut state = r.sample(at).to_f32();
        for i in 0..3 {
            state[i] += rng.random_range(-0.4..0.4);
            state[7 + i] += rng.random_range(-0.6..0.6);
        }
        let mut reference = vec![[0.0; NX]; n + 1];
        r.slice_into(at, &mut reference);
        let hover = scenario.model.hover_thrust_n() as f32;
        let nominal = (0..n)
            .map(|_| {
                [
                    hover + rng.random_range(-1.0..1.0),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.8..0.8),
                ]
            })
            .collect();
        let obstacles = if obstacles {
            // A sphere on the path ahead, a cylinder beside it and a moving sphere, at this
            // vehicle's own places.
            let (a, b, c) = (reference[8 + v % 5], reference[15], reference[5]);
            [
                ObstacleConfig {
                    kind: ObstacleKind::Sphere,
                    position_m: [a[0] as f64, a[1] as f64, a[2] as f64],
                    velocity_m_s: [0.0; 3],
                    radius_m: 0.25 + 0.02 * v as f64,
                    height_m: 0.0,
                },
                ObstacleConfig {
                    kind: ObstacleKind::Cylinder,
                    position_m: [b[0] as f64 + 0.6, b[1] as f64, 0.0],
                    velocity_m_s: [0.0; 3],
                    radius_m: 0.25,
                    height_m: 5.0,
                },
                ObstacleConfig {
                    kind: ObstacleKind::Sphere,
                    position_m: [c[0] as f64 - 1.0, c[1] as f64, c[2] as f64],
                    velocity_m_s: [2.0, 0.0, 0.0],
                    radius_m: 0.2,
                    height_m: 0.0,
                },
            ]
            .iter()
            .map(|o| o.at(0.0))
            .collect()
        } else {
            Vec::new()
        };
        Self {
            state,
            nominal,
            reference,
            obstacles,
            seed: 0x5EED_0000 + 7919 * v as u64,
            iteration: 3 + 11 * v as u64 + ((v as u64 % 2) << 33),
            previous: [hover + 0.1 * v as f32, 0.05, -0.05, 0.0],
        }
    }

    fn batch<'a>(&'a self, scenario: &Scenario) -> RolloutBatch<'a> {
        let m = &scenario.mppi;
        let mut cost = scenario.cost_params();
        cost.obstacle_count = self.obstacles.len() as u32;
        RolloutBatch {
            state: &self.state,
            nominal: &self.nominal,
            reference: &self.reference,
            obstacles: &self.obstacles,
            rollout: RolloutParams {
                seed: seed_key(self.seed),
                ..RolloutParams::from_config(m, &scenario.cost, self.iteration, self.previous)
            },
            dynamics: scenario.model.to_kernel(),
            cost,
            weighting: m.weighting,
            lambda: m.kernel_temperature().0,
            ess_target: m.kernel_temperature().1,
        }
    }
}

/// A statistic's fields as bits, so NaN compares equal to NaN.
fn stats_bits(s: &WeightStats) -> [u32; 5] {
    [
        s.min_cost.to_bits(),
        s.max_cost.to_bits(),
        s.effective_sample_size.to_bits(),
        s.nonfinite_samples,
        s.temperature.to_bits(),
    ]
}

fn update_bits(u: &[ControlF32]) -> Vec<u32> {
    u.iter().flatten().map(|v| v.to_bits()).collect()
}

/// The weightings of the check: the faithful normalized form, plain with a fixed λ, and
/// plain with λ = auto (the precise presets').
fn scenarios(samples: usize) -> Vec<(&'static str, Scenario)> {
    let mut normalized = Preset::Circle.scenario();
    normalized.mppi.samples = samples;
    let mut plain = Preset::Figure8.scenario();
    plain.mppi.samples = samples;
    plain.mppi.weighting = Weighting::Plain;
    plain.mppi.lambda = Lambda::Fixed(40.0);
    let mut auto = Preset::PreciseTiltedCircle.scenario();
    auto.mppi.samples = samples;
    assert!(auto.mppi.kernel_temperature().1 > 0.0);
    vec![("normalized", normalized), ("plain", plain), ("auto", auto)]
}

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

fn threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .max(2)
}

#[test]
fn lane_fleet_equals_its_batches_alone() {
    for (k, b) in [(500, 5), (1000, 3), (13, 7)] {
        check_fleet_equals_batches(CpuPath::Lanes, threads(), k, b);
    }
    check_fleet_equals_batches(CpuPath::Lanes, 1, 500, 3);
}

#[test]
fn scalar_fleet_equals_its_batches_alone() {
    check_fleet_equals_batches(CpuPath::Scalar, 1, 500, 3);
    check_fleet_equals_batches(CpuPath::Scalar, threads(), 300, 5);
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
