//! A fleet in one submission on the GPU: vehicle b of `run_fleet` equals its batch through
//! `run_batch` alone, and the CPU backend, for every weighting, ragged K and fleets that are
//! not powers of two; the subgroup and shared-memory reductions agree; a fleet too large
//! for the device is refused with the limit named.

mod common;

use common::{
    assert_all_close, assert_cost_buffer_refused, cylinder, gpu_backend, gpu_block_reduction,
    perturb, position_of, random_nominal, sphere, twin_costs,
};
use quadmppi::backend::cpu::CpuBackend;
use quadmppi::backend::gpu::{GpuBackend, GpuOptions};
use quadmppi::backend::{BackendError, BatchPlan, RolloutBackend, RolloutBatch};
use quadmppi::config::{Lambda, Scenario};
use quadmppi::kernels::obstacles::Obstacle;
use quadmppi::kernels::reduce::{WeightStats, Weighting};
use quadmppi::kernels::rng::seed_key;
use quadmppi::kernels::rollout::RolloutParams;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::{ControlF32, StateF32, NX};
use rand::{Rng, SeedableRng};

/// How the fleet's costs become weights.
#[derive(Clone, Copy, Debug)]
enum Mode {
    Normalized,
    PlainFixed,
    Auto,
}

const MODES: [Mode; 3] = [Mode::Normalized, Mode::PlainFixed, Mode::Auto];

/// What one vehicle owns: its state, nominal, reference slice, obstacles and sampling.
struct Vehicle {
    state: StateF32,
    nominal: Vec<ControlF32>,
    reference: Vec<StateF32>,
    obstacles: Vec<Obstacle>,
    rollout: RolloutParams,
}

/// A fleet of `vehicles` flying different shapes at different times, with their own seeds,
/// iterations, previous controls and (when `obstacles`) three obstacles each, sharing K,
/// the horizon, the model, the cost and the weighting. With obstacles, some of vehicle 0's
/// rollouts collide, and in the fleet of three every one of vehicle 2's: a vehicle with
/// no update beside vehicles with one.
struct Fleet {
    scenario: Scenario,
    vehicles: Vec<Vehicle>,
}

impl Fleet {
    fn new(mode: Mode, samples: usize, vehicles: usize, obstacles: bool) -> Self {
        let mut scenario = Preset::Figure8.scenario();
        scenario.mppi.samples = samples;
        match mode {
            Mode::Normalized => {
                scenario.mppi.weighting = Weighting::Normalized;
                scenario.mppi.lambda = Lambda::Fixed(0.05);
            }
            Mode::PlainFixed => {
                scenario.mppi.weighting = Weighting::Plain;
                scenario.mppi.lambda = Lambda::Fixed(400.0);
            }
            Mode::Auto => {
                scenario.mppi.weighting = Weighting::Plain;
                scenario.mppi.lambda = Lambda::Auto;
                scenario.mppi.ess_target = 0.05;
                scenario.mppi.noise_correlation = 0.6;
            }
        }
        let n = scenario.mppi.horizon;
        let shapes = [Preset::Circle, Preset::Figure8, Preset::TiltedCircle];
        let mut rng = rand::rngs::StdRng::seed_from_u64(17 + vehicles as u64);
        let hover = scenario.model.hover_thrust_n() as f32;
        let mut list = Vec::new();
        let mut configs = Vec::new();
        for v in 0..vehicles {
            let shape = shapes[v % shapes.len()].scenario().reference;
            let r = Reference::generate(&shape, 12.0, 0.05);
            let at = 11 + 23 * v;
            let mut reference = vec![[0.0; NX]; n + 1];
            r.slice_into(at, &mut reference);
            let mut state = r.sample(at).to_f32();
            perturb(&mut state, &mut rng, 0.3, 0.5);
            let nominal = random_nominal(&mut rng, n, hover, |rng| rng.random_range(-0.8..0.8));
            let ahead = |j: usize| position_of(&reference[j]);
            let (a, b) = (ahead(8 + v % 5), ahead(14));
            let vehicle_obstacles = vec![
                sphere(
                    [a[0], a[1] + 0.25, a[2]],
                    [0.0; 3],
                    0.2 + 0.05 * (v % 3) as f64,
                ),
                cylinder([b[0] + 0.6, b[1], 0.0], 0.25, 5.0),
                sphere(
                    [a[0] - 1.0, a[1] + 0.3, a[2]],
                    [1.5, -0.5 * v as f64, 0.0],
                    0.2,
                ),
            ];
            let obstacles = if obstacles {
                vehicle_obstacles.iter().map(|o| o.at(0.0)).collect()
            } else {
                Vec::new()
            };
            configs.push(vehicle_obstacles);
            let previous = [
                hover + rng.random_range(-1.0..1.0),
                0.1 * v as f32,
                0.0,
                0.0,
            ];
            let rollout = RolloutParams {
                seed: seed_key(1000 + 7 * v as u64),
                ..RolloutParams::from_config(
                    &scenario.mppi,
                    &scenario.cost,
                    scenario.model.dt_s,
                    3 + 5 * v as u64 + ((v as u64) << 33),
                    previous,
                )
            };
            list.push(Vehicle {
                state,
                nominal,
                reference,
                obstacles,
                rollout,
            });
        }
        if obstacles {
            // The shared cost counts the obstacles; every vehicle has as many.
            scenario.obstacles = configs.swap_remove(0);
        }
        Self {
            scenario,
            vehicles: list,
        }
    }

    fn batches(&self) -> Vec<RolloutBatch<'_>> {
        let plan = BatchPlan::from_config(&self.scenario.controller_config());
        self.vehicles
            .iter()
            .map(|v| {
                // Each vehicle's own seed stream, iteration and previous control.
                let batch = plan.batch(
                    &v.state,
                    &v.nominal,
                    &v.reference,
                    &v.obstacles,
                    0,
                    [0.0; 4],
                );
                RolloutBatch {
                    rollout: v.rollout,
                    ..batch
                }
            })
            .collect()
    }

    fn horizon(&self) -> usize {
        self.scenario.mppi.horizon
    }
}

/// The fleet's updates and statistics through `run_fleet`.
fn run_fleet(
    backend: &mut dyn RolloutBackend,
    fleet: &Fleet,
) -> (Vec<ControlF32>, Vec<WeightStats>) {
    let batches = fleet.batches();
    let mut updates = vec![[f32::NAN; 4]; batches.len() * fleet.horizon()];
    let mut stats = vec![WeightStats::default(); batches.len()];
    backend
        .run_fleet(&batches, &mut updates, &mut stats)
        .unwrap();
    (updates, stats)
}

fn flat(u: &[ControlF32]) -> Vec<f32> {
    u.iter().flatten().copied().collect()
}

/// [`assert_all_close`] where NaN (a vehicle whose every rollout was non-finite) must
/// meet NaN.
fn assert_close(what: &str, actual: &[f32], expected: &[f32], rel: f64, floor: f64) -> f64 {
    for (i, (a, e)) in actual.iter().zip(expected).enumerate() {
        assert_eq!(
            a.is_nan(),
            e.is_nan(),
            "{what}[{i}]: actual {a}, expected {e}"
        );
    }
    let keep = |v: &[f32]| -> Vec<f32> {
        v.iter()
            .zip(expected)
            .filter(|(_, e)| !e.is_nan())
            .map(|(a, _)| *a)
            .collect()
    };
    assert_all_close(what, &keep(actual), &keep(expected), rel, floor)
}

/// Vehicle `v`'s statistics against `expected`, at relative `rel` (costs against a floor
/// of 1, the ESS and temperature relative), the non-finite count exactly.
fn assert_stats_close(what: &str, got: &WeightStats, expected: &WeightStats, rel: f64) {
    assert_eq!(
        got.nonfinite_samples, expected.nonfinite_samples,
        "{what}: non-finite samples"
    );
    assert_close(
        &format!("{what} min/max cost"),
        &[got.min_cost, got.max_cost],
        &[expected.min_cost, expected.max_cost],
        rel,
        1.0,
    );
    assert_close(
        &format!("{what} ESS"),
        &[got.effective_sample_size],
        &[expected.effective_sample_size],
        rel,
        1e-30,
    );
    assert_close(
        &format!("{what} temperature"),
        &[got.temperature],
        &[expected.temperature],
        rel,
        1e-30,
    );
}

/// Each vehicle of the fleet on `gpu` against its batch alone on the same backend.
fn check_against_single_batches(gpu: &mut GpuBackend, fleet: &Fleet, what: &str) {
    let (updates, stats) = run_fleet(gpu, fleet);
    let k = fleet.scenario.mppi.samples;
    let mut fleet_costs = vec![0.0f32; k * fleet.vehicles.len()];
    gpu.last_costs(&mut fleet_costs).unwrap();
    let n = fleet.horizon();
    let mut worst = 0.0f64;
    for (v, batch) in fleet.batches().iter().enumerate() {
        let mut update = vec![[0.0f32; 4]; n];
        let alone = gpu.run_batch(batch, &mut update).unwrap();
        let name = format!("{what} vehicle {v}");
        worst = worst.max(assert_all_close(
            &format!("{name} update"),
            &flat(&updates[v * n..(v + 1) * n]),
            &flat(&update),
            1e-5,
            1e-30,
        ));
        assert_stats_close(&name, &stats[v], &alone, 1e-5);
        let mut costs = vec![0.0f32; k];
        gpu.last_costs(&mut costs).unwrap();
        assert_all_close(
            &format!("{name} costs"),
            &fleet_costs[v * k..(v + 1) * k],
            &costs,
            1e-5,
            1.0,
        );
        // The reduction as the GPU runs it: the block records' Rust twin over this
        // vehicle's costs at its temperature, with tests/backend_parity.rs's tolerances.
        let (blocks, block_update) = gpu_block_reduction(
            &fleet_costs[v * k..(v + 1) * k],
            batch,
            stats[v].temperature as f64,
        );
        let (g, b) = (&stats[v], &blocks);
        assert_eq!(g.nonfinite_samples, b.nonfinite_samples, "{name} blocks");
        assert_eq!(g.collided_samples, b.collided_samples, "{name} blocks");
        assert_close(
            &format!("{name} block records min/max cost"),
            &[g.min_cost, g.max_cost],
            &[b.min_cost, b.max_cost],
            1e-6,
            1.0,
        );
        assert_close(
            &format!("{name} block records ESS"),
            &[g.effective_sample_size],
            &[b.effective_sample_size],
            1e-3,
            1.0,
        );
        assert_close(
            &format!("{name} block records update"),
            &flat(&updates[v * n..(v + 1) * n]),
            &flat(&block_update),
            1e-4,
            0.05,
        );
    }
    println!(
        "{what}: worst relative difference of the fleet's updates from single batches {worst:e}"
    );
}

#[test]
fn each_vehicle_of_a_fleet_matches_its_batch_alone() {
    let Some(mut gpu) = gpu_backend() else { return };
    for mode in MODES {
        for (samples, vehicles, obstacles) in [(500, 3, true), (500, 5, false), (1283, 3, false)] {
            let fleet = Fleet::new(mode, samples, vehicles, obstacles);
            let what = format!("{mode:?} K = {samples} B = {vehicles} obstacles {obstacles}");
            check_against_single_batches(&mut gpu, &fleet, &what);
        }
    }
}

#[test]
fn a_fleet_of_one_is_run_batch_bit_for_bit() {
    let Some(mut gpu) = gpu_backend() else { return };
    for mode in MODES {
        let fleet = Fleet::new(mode, 500, 1, true);
        let (updates, stats) = run_fleet(&mut gpu, &fleet);
        let mut update = vec![[0.0f32; 4]; fleet.horizon()];
        let alone = gpu.run_batch(&fleet.batches()[0], &mut update).unwrap();
        let bits = |u: &[ControlF32]| flat(u).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&updates), bits(&update), "{mode:?} update");
        assert_eq!(
            format!("{:?}", stats[0]),
            format!("{alone:?}"),
            "{mode:?} statistics"
        );
    }
}

#[test]
fn a_gpu_fleet_matches_the_cpu_backend() {
    let Some(mut gpu) = gpu_backend() else { return };
    for mode in MODES {
        for (samples, vehicles, obstacles) in [(500, 3, true), (3000, 5, false)] {
            let fleet = Fleet::new(mode, samples, vehicles, obstacles);
            let (gpu_updates, gpu_stats) = run_fleet(&mut gpu, &fleet);
            let (cpu_updates, cpu_stats) = run_fleet(&mut CpuBackend::new(), &fleet);
            let n = fleet.horizon();
            let what = format!("{mode:?} K = {samples} B = {vehicles}");
            for v in 0..vehicles {
                // The tolerances of tests/backend_parity.rs: the update against the CPU
                // backend end to end, costs at 1e-5, the temperature at 2e-4.
                let worst = assert_all_close(
                    &format!("{what} vehicle {v} update vs cpu"),
                    &flat(&gpu_updates[v * n..(v + 1) * n]),
                    &flat(&cpu_updates[v * n..(v + 1) * n]),
                    1e-3,
                    0.05,
                );
                let (g, c) = (&gpu_stats[v], &cpu_stats[v]);
                assert_eq!(
                    g.nonfinite_samples, c.nonfinite_samples,
                    "{what} vehicle {v}"
                );
                assert_close(
                    &format!("{what} vehicle {v} min/max cost vs cpu"),
                    &[g.min_cost, g.max_cost],
                    &[c.min_cost, c.max_cost],
                    1e-5,
                    1.0,
                );
                assert_close(
                    &format!("{what} vehicle {v} temperature vs cpu"),
                    &[g.temperature],
                    &[c.temperature],
                    2e-4,
                    1e-30,
                );
                assert_close(
                    &format!("{what} vehicle {v} ESS vs cpu"),
                    &[g.effective_sample_size],
                    &[c.effective_sample_size],
                    1e-3,
                    1.0,
                );
                println!(
                    "{what} vehicle {v}: update vs cpu worst {worst:e}, ESS {} (cpu {}), {} non-finite",
                    g.effective_sample_size, c.effective_sample_size, g.nonfinite_samples
                );
            }
        }
    }
}

#[test]
fn subgroup_and_shared_memory_reductions_agree() {
    let Some(mut default) = gpu_backend() else {
        return;
    };
    let mut plain = GpuBackend::new_best(GpuOptions {
        subgroups: false,
        ..GpuOptions::default()
    })
    .unwrap();
    assert!(!plain.uses_subgroups());
    println!(
        "{}: subgroups {} by default",
        default.info().adapter,
        if default.uses_subgroups() {
            "in use"
        } else {
            "not available"
        }
    );
    for mode in MODES {
        let fleet = Fleet::new(mode, 1283, 3, true);
        let (a, sa) = run_fleet(&mut default, &fleet);
        let (b, sb) = run_fleet(&mut plain, &fleet);
        let what = format!("{mode:?}");
        // Only the order of the f32 sums differs: the tolerance of the device's update
        // against the CPU reduction of its own costs.
        let worst = assert_all_close(
            &format!("{what} update, subgroups vs shared memory"),
            &flat(&a),
            &flat(&b),
            1e-4,
            0.05,
        );
        for (v, (x, y)) in sa.iter().zip(&sb).enumerate() {
            // Minimum and maximum do not depend on the order of the reduction.
            assert_eq!(
                x.min_cost.to_bits(),
                y.min_cost.to_bits(),
                "{what} vehicle {v}"
            );
            assert_eq!(
                x.max_cost.to_bits(),
                y.max_cost.to_bits(),
                "{what} vehicle {v}"
            );
            assert_stats_close(&format!("{what} vehicle {v}"), x, y, 1e-4);
        }
        println!("{what}: subgroups vs shared memory, update worst {worst:e}");
        // And the shared-memory path on its own against single batches.
        check_against_single_batches(&mut plain, &fleet, &format!("{what} shared memory"));
    }
}

#[test]
fn each_weighting_takes_three_four_or_eight_passes() {
    let Some(mut gpu) = gpu_backend() else { return };
    for (mode, expected) in [
        (Mode::PlainFixed, &["rollout", "noise", "combine"][..]),
        (
            Mode::Normalized,
            &["rollout", "range", "noise", "combine"][..],
        ),
        (
            Mode::Auto,
            &[
                "rollout",
                "range",
                "temperature_round1",
                "temperature_bracket",
                "temperature_round2",
                "temperature_pick",
                "noise",
                "combine",
            ][..],
        ),
    ] {
        let fleet = Fleet::new(mode, 500, 2, false);
        run_fleet(&mut gpu, &fleet);
        match gpu.last_pass_ms() {
            Some(passes) => {
                let names: Vec<&str> = passes.iter().map(|p| p.0).collect();
                assert_eq!(names, expected, "{mode:?}");
                assert!(
                    passes.iter().all(|p| p.1 >= 0.0 && p.1 < 60_000.0),
                    "{passes:?}"
                );
                let total: f64 = passes.iter().map(|p| p.1).sum();
                let kernel = gpu.last_kernel_ms().unwrap();
                assert!(
                    kernel >= 0.99 * total,
                    "passes {total} ms, kernel {kernel} ms"
                );
                println!("{mode:?}: {passes:?}");
            }
            None => assert!(!gpu.adapter_report().timestamp_query),
        }
    }
}

#[test]
fn a_fleet_beyond_the_device_is_refused_naming_the_limit() {
    let Some(mut gpu) = gpu_backend() else { return };
    let fleet = Fleet::new(Mode::Normalized, 64, 3, false);
    let limit = gpu
        .adapter_report()
        .max_storage_buffer_binding_size
        .min(gpu.adapter_report().max_buffer_size);
    // Three vehicles whose costs alone overflow one binding, though one would fit.
    let k = (limit / 4 / 3 + 1) as usize;
    let mut batches = fleet.batches();
    for b in batches.iter_mut() {
        b.rollout.samples = k as u32;
    }
    let n = fleet.horizon();
    let mut updates = vec![[0.0f32; 4]; 3 * n];
    let mut stats = vec![WeightStats::default(); 3];
    let err = gpu
        .run_fleet(&batches, &mut updates, &mut stats)
        .unwrap_err();
    let samples = format!("3 vehicles × K = {k} samples");
    assert_cost_buffer_refused(err, &samples, 3 * k * 4, limit, &gpu.info().adapter);
    // More vehicles than one dispatch dimension holds.
    let max_dim = gpu.adapter_report().max_compute_workgroups_per_dimension as usize;
    let one = &fleet.batches()[0];
    let many = vec![
        RolloutBatch {
            rollout: RolloutParams {
                samples: 1,
                ..one.rollout
            },
            ..one.clone()
        };
        max_dim + 1
    ];
    let mut updates = vec![[0.0f32; 4]; many.len() * n];
    let mut stats = vec![WeightStats::default(); many.len()];
    let err = gpu
        .run_fleet(&many, &mut updates, &mut stats)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("need {} workgroups in z", max_dim + 1))
            && err.contains("max_compute_workgroups_per_dimension"),
        "{err}"
    );
    // Vehicles that differ in what a fleet shares are refused before any work.
    let mut mixed = fleet.batches();
    mixed[1].lambda *= 2.0;
    let mut updates = vec![[0.0f32; 4]; 3 * n];
    let mut stats = vec![WeightStats::default(); 3];
    assert!(matches!(
        gpu.run_fleet(&mixed, &mut updates, &mut stats),
        Err(BackendError::InvalidInput { field: "fleet", .. })
    ));
    // The backend is still usable afterwards.
    let (updates, _) = run_fleet(&mut gpu, &fleet);
    assert!(updates.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn bench_rows_carry_each_passs_median_device_time() {
    let Some(gpu) = gpu_backend() else { return };
    let timestamps = gpu.adapter_report().timestamp_query;
    let (row, backend) =
        quadmppi::harness::bench::time_controller_steps(Box::new(gpu), "wgsl", 300, 20, 3).unwrap();
    match &row.pass_ms_median {
        Some(passes) => {
            assert!(timestamps);
            // The circle preset weights normalised: four passes.
            let names: Vec<&str> = passes.keys().map(String::as_str).collect();
            assert_eq!(names, ["combine", "noise", "range", "rollout"]);
            assert!(passes.values().all(|&ms| (0.0..60_000.0).contains(&ms)));
            println!("{passes:?}, kernel {:?} ms", row.kernel_ms_median);
        }
        None => assert!(!timestamps),
    }
    // The backend comes back from the log, still usable.
    let (row, _) =
        quadmppi::harness::bench::time_controller_steps(backend, "wgsl", 200, 20, 1).unwrap();
    assert_eq!(row.samples, 200);
    assert_eq!(row.pass_ms_median.is_some(), timestamps);
}

/// Two copies of one vehicle under different disturbance accelerations, on `backend`: each
/// vehicle's update in the fleet is its batch's alone, whose costs are the scalar twin's
/// under its own disturbance, and the two vehicles' costs and updates differ.
fn check_vehicles_keep_their_disturbances(backend: &mut dyn RolloutBackend, name: &str) {
    let fleet = Fleet::new(Mode::PlainFixed, 500, 1, false);
    let one = fleet.batches()[0].clone();
    let disturbances = [[0.0f32, 0.0, 0.0], [1.2, -0.5, -2.0]];
    let batches: Vec<RolloutBatch<'_>> = disturbances
        .iter()
        .map(|&a| one.clone().with_disturbance(a))
        .collect();
    let n = fleet.horizon();
    let k = fleet.scenario.mppi.samples;
    let mut updates = vec![[f32::NAN; 4]; 2 * n];
    let mut stats = vec![WeightStats::default(); 2];
    backend
        .run_fleet(&batches, &mut updates, &mut stats)
        .unwrap();
    let mut costs = vec![0.0f32; 2 * k];
    for (v, batch) in batches.iter().enumerate() {
        let mut update = vec![[0.0f32; 4]; n];
        backend.run_batch(batch, &mut update).unwrap();
        backend.last_costs(&mut costs[v * k..(v + 1) * k]).unwrap();
        assert_close(
            &format!("{name} vehicle {v} update"),
            &flat(&updates[v * n..(v + 1) * n]),
            &flat(&update),
            1e-5,
            1e-30,
        );
        assert_all_close(
            &format!("{name} vehicle {v} costs"),
            &costs[v * k..(v + 1) * k],
            &twin_costs(batch),
            1e-5,
            1.0,
        );
    }
    let moved = (0..k)
        .filter(|&s| (costs[s] - costs[k + s]).abs() > 1e-3 * costs[s].abs())
        .count();
    assert_eq!(
        moved, k,
        "{name}: the disturbance moves every sample's cost"
    );
    let du = |v: usize| flat(&updates[v * n..(v + 1) * n]);
    assert_ne!(du(0), du(1), "{name}: the two vehicles' updates differ");
}

#[test]
fn each_vehicle_of_a_fleet_keeps_its_own_disturbance() {
    check_vehicles_keep_their_disturbances(&mut CpuBackend::new(), "cpu");
    if let Some(mut gpu) = gpu_backend() {
        check_vehicles_keep_their_disturbances(&mut gpu, "gpu");
    }
}
