//! Parity of the WGSL kernels with their CPU twins, stage by stage, and the behaviour tests
//! written once and run against every backend.

mod common;

use common::{
    assert_all_close, cylinder, gpu_backend, gpu_block_reduction, perturb, position_of,
    random_nominal, sphere, twin_cost, twin_costs,
};
use quadmppi::backend::cpu::CpuBackend;
use quadmppi::backend::gpu::batch_params;
use quadmppi::backend::{BackendKind, BatchPlan, RolloutBackend, RolloutBatch};
use quadmppi::config::Lambda;
use quadmppi::controller::Controller;
use quadmppi::kernels::cost::stage_cost;
use quadmppi::kernels::dynamics::{clip_control, rk4_step};
use quadmppi::kernels::reduce::{
    auto_softmax_weights, softmax_weights, weighted_noise_sum, Weighting,
};
use quadmppi::kernels::rng::{normal4, seed_key};
use quadmppi::kernels::rollout::rollout;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::sim::fly;
use quadmppi::state::{ControlF32, StateF32, NX};
use rand::{Rng, SeedableRng};

/// A batch from the middle of a circle flight, with a perturbed start state and nominal.
struct Fixture {
    state: StateF32,
    nominal: Vec<ControlF32>,
    reference: Vec<StateF32>,
    scenario: quadmppi::config::Scenario,
    obstacles: Vec<quadmppi::kernels::obstacles::Obstacle>,
}

impl Fixture {
    fn new(preset: Preset, samples: usize, seed: u64) -> Self {
        let mut scenario = preset.scenario();
        scenario.mppi.samples = samples;
        Self::from_scenario(scenario, seed)
    }

    /// The fixture of `scenario`: its reference sampled at the horizon's knots.
    fn from_scenario(scenario: quadmppi::config::Scenario, seed: u64) -> Self {
        let n = scenario.horizon_steps();
        let r = Reference::generate(&scenario.reference, 10.0, 0.05);
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut state = r.sample(37).to_f32();
        perturb(&mut state, &mut rng, 0.3, 0.5);
        let mut reference = vec![[0.0; NX]; n + 1];
        let steps = scenario.mppi.step_lengths(scenario.model.dt_s);
        if steps.iter().all(|h| *h == 0.05) {
            r.slice_into(37, &mut reference);
        } else {
            let mut t = 37.0 * 0.05;
            for (j, x) in reference.iter_mut().enumerate() {
                *x = quadmppi::reference::ReferenceSource::state_at(&r, t).to_f32();
                t += steps.get(j).copied().unwrap_or(0.0);
            }
        }
        let hover = scenario.model.hover_thrust_n() as f32;
        let nominal = random_nominal(&mut rng, n, hover, |_| 0.8);
        Self {
            state,
            nominal,
            reference,
            scenario,
            obstacles: Vec::new(),
        }
    }

    /// Puts a sphere on the reference 0.5 s ahead, a cylinder beside it 0.8 s ahead and a
    /// sphere crossing the path, so some rollouts collide and some pass inside the margin.
    fn with_obstacles(mut self) -> Self {
        let at = |j: usize| position_of(&self.reference[j]);
        let (a, b, c) = (at(10), at(16), at(6));
        self.scenario.obstacles = vec![
            sphere(a, [0.0; 3], 0.3),
            cylinder([b[0] + 0.6, b[1], 0.0], 0.25, 5.0),
            sphere([c[0] - 1.0, c[1], c[2]], [2.0, 0.0, 0.0], 0.2),
        ];
        self.obstacles = self.scenario.obstacles.iter().map(|o| o.at(0.0)).collect();
        self
    }

    /// Declares every limit close around the start state, so many rollouts pass inside the
    /// margins and some break limits: a floor 10 cm below it, a ceiling 40 cm above, a box
    /// whose −y face is 30 cm away, a tilt of 30° and a speed 0.1 m/s under its own.
    fn with_limits(mut self) -> Self {
        let x = self.state.map(|v| v as f64);
        let speed = (x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
        self.scenario.limits = quadmppi::config::LimitsConfig {
            floor_m: Some(x[2] - 0.1),
            ceiling_m: Some(x[2] + 0.4),
            box_min_m: Some([x[0] - 3.0, x[1] - 0.3, 0.0]),
            box_max_m: Some([x[0] + 3.0, x[1] + 3.0, 10.0]),
            max_tilt_deg: Some(30.0),
            max_speed_m_s: Some(speed - 0.1),
            ..Default::default()
        };
        self
    }

    fn batch(&self, iteration: u64) -> RolloutBatch<'_> {
        let mut plan = BatchPlan::from_config(&self.scenario.controller_config());
        plan.rollout.seed = seed_key(self.scenario.mppi.seed ^ 0xABCD_EF01_2345);
        plan.batch(
            &self.state,
            &self.nominal,
            &self.reference,
            &self.obstacles,
            iteration,
            [12.0, 0.0, 0.0, 0.0],
        )
    }
}

fn random_state(rng: &mut impl Rng) -> StateF32 {
    let mut x = [0.0f32; NX];
    for v in x.iter_mut() {
        *v = rng.random_range(-3.0..3.0);
    }
    let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
    for v in &mut x[3..7] {
        *v /= n;
    }
    x
}

#[test]
fn noise_matches_element_by_element() {
    let Some(mut gpu) = gpu_backend() else { return };
    let f = Fixture::new(Preset::Circle, 1000, 1);
    let batch = f.batch((1u64 << 33) + 5);
    let p = batch_params(&batch, 0);
    let got = gpu.probe_noise(&p).unwrap();
    let (k, n) = (1000usize, 20usize);
    let mut expected = Vec::with_capacity(k * n * 4);
    for s in 0..k {
        for j in 0..n {
            expected.extend_from_slice(&normal4(
                batch.rollout.seed,
                batch.rollout.iteration(),
                s as u32,
                j as u32,
            ));
        }
    }
    let worst = assert_all_close("noise", &got, &expected, 1e-6, 1.0);
    println!(
        "noise: worst relative difference {worst:e} over {} normals",
        got.len()
    );
}

#[test]
fn one_rk4_step_matches_from_random_states() {
    let Some(mut gpu) = gpu_backend() else { return };
    let f = Fixture::new(Preset::Circle, 1, 2);
    let p = batch_params(&f.batch(0), 0);
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let pairs: Vec<(StateF32, ControlF32)> = (0..2000)
        .map(|_| {
            (
                random_state(&mut rng),
                [
                    rng.random_range(-2.0..22.0),
                    rng.random_range(-6.0..6.0),
                    rng.random_range(-6.0..6.0),
                    rng.random_range(-6.0..6.0),
                ],
            )
        })
        .collect();
    let got = gpu.probe_rk4(&p, &pairs).unwrap();
    let expected: Vec<f32> = pairs
        .iter()
        .flat_map(|(x, u)| {
            rk4_step(
                x,
                &clip_control(u, p.rollout.previous_control[0], &p.dynamics),
                &p.dynamics,
            )
        })
        .collect();
    let worst = assert_all_close("rk4 state", &got, &expected, 1e-5, 1.0);
    println!("rk4: worst relative difference {worst:e}");
}

#[test]
fn stage_cost_matches_on_random_cases() {
    let Some(mut gpu) = gpu_backend() else { return };
    for preset in Preset::ALL {
        let f = Fixture::new(preset, 1, 4);
        let p = batch_params(&f.batch(0), 0);
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let cases: Vec<_> = (0..1000)
            .map(|i| {
                let r = random_state(&mut rng);
                let mut x = r;
                let spread = [0.05f32, 0.3, 1.0, 3.0][i % 4];
                for v in x.iter_mut() {
                    *v += rng.random_range(-spread..spread);
                }
                let n = (x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]).sqrt();
                for v in &mut x[3..7] {
                    *v /= n;
                }
                let u: ControlF32 = [
                    rng.random_range(0.3..19.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                ];
                (x, u, r, (i % 20) as u32, 20u32)
            })
            .collect();
        let got = gpu.probe_stage_cost(&p, &cases).unwrap();
        let expected: Vec<f32> = cases
            .iter()
            .map(|(x, u, r, j, n)| stage_cost(x, u, r, *j, *n, &p.cost))
            .collect();
        // Bonuses up to 100 are subtracted from the tracking cost, so the tolerance is relative
        // to max(|cost|, 100): a cost of 0.7 may be what is left of 100.7 − 100.
        let worst = assert_all_close(
            &format!("{} stage cost", preset.name()),
            &got,
            &expected,
            1e-5,
            100.0,
        );
        println!(
            "{} stage cost: worst relative difference {worst:e}",
            preset.name()
        );
    }
}

/// Every sample's cost against the scalar kernel, and the update against the CPU reduction
/// of the backend's own costs; then the update against the CPU backend's.
fn check_batch(backend: &mut dyn RolloutBackend, weighting: Weighting, obstacles: bool) {
    check_batch_with(backend, weighting, obstacles, |_| {});
}

/// [`check_batch`] after `tune` has changed the fixture's MPPI settings.
fn check_batch_with(
    backend: &mut dyn RolloutBackend,
    weighting: Weighting,
    obstacles: bool,
    tune: impl Fn(&mut quadmppi::config::MppiConfig),
) {
    check_disturbed_batch_with(backend, weighting, obstacles, tune, [0.0; 3]);
}

/// [`check_batch_with`] with the rollouts under the disturbance acceleration `disturbance`
/// (m/s², world frame).
fn check_disturbed_batch_with(
    backend: &mut dyn RolloutBackend,
    weighting: Weighting,
    obstacles: bool,
    tune: impl Fn(&mut quadmppi::config::MppiConfig),
    disturbance: [f32; 3],
) {
    let mut f = Fixture::new(Preset::Figure8, 3000, 6);
    if obstacles {
        f = f.with_obstacles();
    }
    f.scenario.mppi.weighting = weighting;
    if weighting == Weighting::Plain {
        f.scenario.mppi.lambda = Lambda::Fixed(40.0);
    }
    tune(&mut f.scenario.mppi);
    check_fixture(backend, &f, disturbance);
}

/// The batch of `f`'s step 9 on `backend`, its rollouts under the disturbance acceleration
/// `disturbance`, against the scalar twin: costs, reduction, update, and the CPU backend's
/// update.
fn check_fixture(backend: &mut dyn RolloutBackend, f: &Fixture, disturbance: [f32; 3]) {
    let weighting = f.scenario.mppi.weighting;
    // A motor thrust below the hover thrust, which only a lagging thrust reads.
    let batch = f
        .batch(9)
        .with_disturbance(disturbance)
        .with_motor_thrust(9.0);
    let n = batch.rollout.horizon as usize;
    let k = batch.rollout.samples as usize;
    let mut update = vec![[0.0f32; 4]; n];
    let stats = backend.run_batch(&batch, &mut update).unwrap();
    let mut costs = vec![0.0f32; k];
    backend.last_costs(&mut costs).unwrap();
    let expected = twin_costs(&batch);
    let name = backend.info().kind.name();
    let worst = assert_all_close(&format!("{name} costs"), &costs, &expected, 1e-5, 1.0);
    println!("{name} {weighting:?}: costs worst relative difference {worst:e}");
    // The reduction alone: the CPU softmax and noise sum over this backend's costs.
    let mut w = vec![0.0f32; k];
    let cpu_stats = if batch.ess_target > 0.0 {
        auto_softmax_weights(&costs, batch.ess_target, &mut w)
    } else {
        softmax_weights(&costs, batch.weighting, batch.lambda, &mut w)
    };
    let worst = assert_all_close(
        &format!("{name} temperature"),
        &[stats.temperature],
        &[cpu_stats.temperature],
        2e-4,
        1e-30,
    );
    println!(
        "{name} {weighting:?}: temperature {} (scalar twin {}), relative difference {worst:e}",
        stats.temperature, cpu_stats.temperature
    );
    let mut cpu_update = vec![[0.0f32; 4]; n];
    weighted_noise_sum(&w, &batch.rollout, &batch.knots, &mut cpu_update);
    assert_all_close(
        &format!("{name} min cost"),
        &[stats.min_cost],
        &[cpu_stats.min_cost],
        1e-6,
        1.0,
    );
    assert_all_close(
        &format!("{name} max cost"),
        &[stats.max_cost],
        &[cpu_stats.max_cost],
        1e-6,
        1.0,
    );
    assert_all_close(
        &format!("{name} ESS"),
        &[stats.effective_sample_size],
        &[cpu_stats.effective_sample_size],
        1e-3,
        1.0,
    );
    // The weight sum the helper samples are weighed in against (crate::helpers).
    assert_all_close(
        &format!("{name} weight sum"),
        &[stats.weight_sum],
        &[cpu_stats.weight_sum],
        1e-3,
        1.0,
    );
    assert!(
        stats.weight_sum >= 1.0,
        "{name}: weight sum {}",
        stats.weight_sum
    );
    assert_eq!(stats.nonfinite_samples, cpu_stats.nonfinite_samples);
    let flat = |u: &[ControlF32]| u.iter().flatten().copied().collect::<Vec<f32>>();
    let worst = assert_all_close(
        &format!("{name} update Δu"),
        &flat(&update),
        &flat(&cpu_update),
        1e-4,
        0.05,
    );
    println!(
        "{name} {weighting:?}: update worst relative difference {worst:e}, ESS {}",
        stats.effective_sample_size
    );
    // The reduction as the GPU runs it: its block records' Rust twin over its own costs at
    // its temperature, with the tolerances above.
    if backend.info().kind == BackendKind::Gpu {
        let (block_stats, block_update) =
            gpu_block_reduction(&costs, &batch, stats.temperature as f64);
        assert_all_close(
            &format!("{name} block records min/max cost"),
            &[stats.min_cost, stats.max_cost],
            &[block_stats.min_cost, block_stats.max_cost],
            1e-6,
            1.0,
        );
        assert_all_close(
            &format!("{name} block records ESS"),
            &[stats.effective_sample_size],
            &[block_stats.effective_sample_size],
            1e-3,
            1.0,
        );
        assert_eq!(stats.nonfinite_samples, block_stats.nonfinite_samples);
        assert_eq!(stats.collided_samples, block_stats.collided_samples);
        let worst = assert_all_close(
            &format!("{name} block records update Δu"),
            &flat(&update),
            &flat(&block_update),
            1e-4,
            0.05,
        );
        println!(
            "{name} {weighting:?}: update vs block records worst relative difference {worst:e}"
        );
    }
    // Against the CPU backend end to end.
    let mut cpu = CpuBackend::new();
    let mut reference_update = vec![[0.0f32; 4]; n];
    cpu.run_batch(&batch, &mut reference_update).unwrap();
    assert_all_close(
        &format!("{name} vs cpu update Δu"),
        &flat(&update),
        &flat(&reference_update),
        1e-3,
        0.05,
    );
}

#[test]
fn batch_costs_and_update_match_on_every_backend() {
    for weighting in [Weighting::Normalized, Weighting::Plain] {
        check_batch(&mut CpuBackend::new(), weighting, false);
        if let Some(mut gpu) = gpu_backend() {
            check_batch(&mut gpu, weighting, false);
            // The shared-memory reductions too, where the default uses subgroups.
            if gpu.uses_subgroups() {
                check_batch(&mut plain_gpu(), weighting, false);
            }
        }
    }
}

/// A growing schedule (the precise figure-8 at 100 Hz: 26 steps from 0.01 s to 0.05 s,
/// rate-independent weights, noise correlated by each step's spacing): every backend
/// against the scalar twin.
#[test]
fn a_growing_schedule_matches_on_every_backend() {
    let mut s = Preset::PreciseFigure8.scenario();
    s.mppi.samples = 3000;
    s.set_rate(100.0).unwrap();
    let f = Fixture::from_scenario(s, 6);
    let knots = f.batch(0).knots;
    assert_eq!(knots.len(), 26);
    assert_eq!((knots[0].step_s, knots[24].step_s), (0.01, 0.05));
    assert!((knots[25].end_s - 1.0).abs() < 1e-6, "{:?}", knots[25]);
    assert!(knots[0].noise_carry > 0.9 && knots[25].noise_carry < 0.61);
    let scalar = quadmppi::backend::cpu::CpuPath::Scalar;
    check_fixture(&mut CpuBackend::new(), &f, [0.0; 3]);
    check_fixture(&mut CpuBackend::with_path(scalar, 1), &f, [0.0; 3]);
    if let Some(mut gpu) = gpu_backend() {
        check_fixture(&mut gpu, &f, [0.3, 0.0, -0.5]);
        if gpu.uses_subgroups() {
            check_fixture(&mut plain_gpu(), &f, [0.0; 3]);
        }
    }
}

#[test]
fn exactly_integrated_rates_match_on_every_backend() {
    // A 5 ms rate loop under steps of 10 to 50 ms: the body rates integrated exactly.
    let mut s = Preset::PreciseCircle.scenario();
    s.mppi.samples = 3000;
    s.set_vehicle(&quadmppi::config::VehicleConfig {
        name: "fast rate loop".into(),
        rate_time_constant_s: 0.005,
        ..quadmppi::config::VehicleConfig::paper()
    })
    .unwrap();
    s.set_rate(100.0).unwrap();
    assert_eq!(s.model.rate_response, quadmppi::config::RateResponse::Exact);
    let f = Fixture::from_scenario(s, 6);
    let knots = f.batch(0).knots;
    assert!(knots
        .iter()
        .all(|k| k.rate_decay_half > 0.0 && k.rate_decay_half < 0.5));
    let scalar = quadmppi::backend::cpu::CpuPath::Scalar;
    check_fixture(&mut CpuBackend::new(), &f, [0.0; 3]);
    check_fixture(&mut CpuBackend::with_path(scalar, 1), &f, [0.0; 3]);
    if let Some(mut gpu) = gpu_backend() {
        check_fixture(&mut gpu, &f, [0.3, 0.0, -0.5]);
    }
}

#[test]
fn a_lagging_thrust_and_body_drag_match_on_every_backend() {
    // Motors of 30 ms and rotor drag per body axis at 50 Hz: each rollout carries its
    // motors' thrust from the batch's (9 N, below hover) along the horizon.
    let mut s = Preset::PreciseCircle.scenario();
    s.mppi.samples = 3000;
    s.set_vehicle(&quadmppi::config::VehicleConfig {
        name: "lagging motors".into(),
        thrust_time_constant_s: 0.03,
        body_drag: [0.2, 0.25, 0.05],
        ..quadmppi::config::VehicleConfig::paper()
    })
    .unwrap();
    s.set_rate(50.0).unwrap();
    let f = Fixture::from_scenario(s, 6);
    let batch = f.batch(9).with_motor_thrust(9.0);
    assert!(batch
        .knots
        .iter()
        .all(|k| k.thrust_decay_half > 0.0 && k.thrust_decay_half < 1.0));
    assert!(batch.dynamics.has_body_drag());
    // The lag and the drag reach the costs: without them every sample's cost moves.
    let cost = |knots: &[quadmppi::kernels::schedule::Knot], dynamics| {
        rollout(
            0,
            batch.state,
            batch.nominal,
            batch.reference,
            batch.obstacles,
            knots,
            &[0.0; 3],
            &batch.rollout,
            &dynamics,
            &batch.cost,
            |_, _| {},
        )
    };
    let at_once: Vec<_> = batch
        .knots
        .iter()
        .map(|k| quadmppi::kernels::schedule::Knot {
            thrust_decay_half: 0.0,
            ..*k
        })
        .collect();
    let plain = quadmppi::kernels::dynamics::DynamicsParams {
        thrust_decay_half: 0.0,
        body_drag_x: 0.0,
        body_drag_y: 0.0,
        body_drag_z: 0.0,
        ..batch.dynamics
    };
    let (with, without) = (cost(&batch.knots, batch.dynamics), cost(&at_once, plain));
    assert!(
        (with - without).abs() > 1e-3 * without.abs(),
        "{with} vs {without}"
    );
    let scalar = quadmppi::backend::cpu::CpuPath::Scalar;
    check_fixture(&mut CpuBackend::new(), &f, [0.0; 3]);
    check_fixture(&mut CpuBackend::with_path(scalar, 1), &f, [0.0; 3]);
    if let Some(mut gpu) = gpu_backend() {
        check_fixture(&mut gpu, &f, [0.0; 3]);
        check_fixture(&mut gpu, &f, [0.3, 0.0, -0.5]);
    }
}

#[test]
fn disturbed_costs_and_update_match_on_every_backend() {
    // About a 3 m/s wind's drag and a 20 % mass error together: enough to move every
    // rollout's cost well past the tolerances.
    let disturbance = [0.9f32, -0.6, -1.8];
    let none = |_: &mut quadmppi::config::MppiConfig| {};
    for weighting in [Weighting::Normalized, Weighting::Plain] {
        check_disturbed_batch_with(&mut CpuBackend::new(), weighting, false, none, disturbance);
        check_disturbed_batch_with(
            &mut CpuBackend::with_path(quadmppi::backend::cpu::CpuPath::Scalar, 1),
            weighting,
            false,
            none,
            disturbance,
        );
        if let Some(mut gpu) = gpu_backend() {
            check_disturbed_batch_with(&mut gpu, weighting, false, none, disturbance);
        }
    }
    // The disturbance does reach the costs: every sample's cost moves.
    let f = Fixture::new(Preset::Figure8, 3000, 6);
    let batch = f.batch(9);
    for s in 0..64 {
        let cost = |a: &[f32; 3]| twin_cost(&batch, s, a);
        let (calm, disturbed) = (cost(&[0.0; 3]), cost(&disturbance));
        assert!(
            (disturbed - calm).abs() > 1e-3 * calm.abs(),
            "sample {s}: cost {calm} undisturbed, {disturbed} disturbed"
        );
    }
}

/// The GPU backend with the subgroup reductions turned off.
fn plain_gpu() -> quadmppi::backend::gpu::GpuBackend {
    let gpu = quadmppi::backend::gpu::GpuBackend::new_best(quadmppi::backend::gpu::GpuOptions {
        subgroups: false,
        ..Default::default()
    })
    .unwrap();
    assert!(!gpu.uses_subgroups());
    gpu
}

#[test]
fn smooth_noise_costs_and_update_match_on_every_backend() {
    let smooth = |m: &mut quadmppi::config::MppiConfig| m.noise_correlation = 0.8;
    check_batch_with(&mut CpuBackend::new(), Weighting::Plain, false, smooth);
    check_batch_with(
        &mut CpuBackend::with_path(quadmppi::backend::cpu::CpuPath::Scalar, 1),
        Weighting::Plain,
        false,
        smooth,
    );
    if let Some(mut gpu) = gpu_backend() {
        check_batch_with(&mut gpu, Weighting::Plain, false, smooth);
    }
}

#[test]
fn auto_temperature_matches_on_every_backend_and_hits_its_target() {
    for target in [0.02, 0.2] {
        let auto = |m: &mut quadmppi::config::MppiConfig| {
            m.lambda = Lambda::Auto;
            m.ess_target = target;
            m.noise_correlation = 0.6;
        };
        let mut backends: Vec<Box<dyn RolloutBackend>> = vec![
            Box::new(CpuBackend::new()),
            Box::new(CpuBackend::with_path(
                quadmppi::backend::cpu::CpuPath::Scalar,
                1,
            )),
        ];
        if let Some(gpu) = gpu_backend() {
            let subgroups = gpu.uses_subgroups();
            backends.push(Box::new(gpu));
            if subgroups {
                backends.push(Box::new(plain_gpu()));
            }
        }
        for b in backends.iter_mut() {
            check_batch_with(b.as_mut(), Weighting::Plain, false, auto);
            // The ESS the backend reports is within 5 % of what was asked for.
            let mut f = Fixture::new(Preset::Figure8, 3000, 6);
            auto(&mut f.scenario.mppi);
            let batch = f.batch(9);
            let mut update = vec![[0.0f32; 4]; 20];
            let stats = b.run_batch(&batch, &mut update).unwrap();
            let ratio = stats.effective_sample_size as f64 / (target * 3000.0);
            println!(
                "{}: ESS {} for a target of {}",
                b.info().kind.name(),
                stats.effective_sample_size,
                target * 3000.0
            );
            assert!(
                (0.95..1.05).contains(&ratio),
                "{}: ESS {} for a target of {}",
                b.info().kind.name(),
                stats.effective_sample_size,
                target * 3000.0
            );
        }
    }
}

#[test]
fn smooth_noise_is_correlated_along_the_horizon_and_keeps_sigma() {
    // Lag-1 correlation of the filtered noise over many samples ≈ α, and its spread ≈ σ,
    // on the scalar twin, the lanes and the device (which agree to rounding).
    let f = {
        let mut f = Fixture::new(Preset::Circle, 8192, 1);
        f.scenario.mppi.noise_correlation = 0.75;
        f
    };
    let batch = f.batch(4);
    let (rp, knots) = (batch.rollout, &batch.knots);
    let (mut c01, mut v0, mut v1, mut n) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for k in 0..8192u32 {
        let mut du = [0.0f32; 4];
        let mut prev = [0.0f32; 4];
        for j in 0..20u32 {
            du = quadmppi::kernels::rollout::correlated_noise(&rp, &knots[j as usize], k, j, &du);
            if j >= 10 {
                for c in 0..4 {
                    let (a, b) = (
                        prev[c] as f64 / rp.sigma[c] as f64,
                        du[c] as f64 / rp.sigma[c] as f64,
                    );
                    c01 += a * b;
                    v0 += a * a;
                    v1 += b * b;
                    n += 1.0;
                }
            }
            prev = du;
        }
    }
    let corr = c01 / (v0 * v1).sqrt();
    let sd = (v1 / n).sqrt();
    println!("lag-1 correlation {corr:.4}, standard deviation / σ {sd:.4}");
    assert!((corr - 0.75).abs() < 0.01, "lag-1 correlation {corr}");
    assert!((sd - 1.0).abs() < 0.01, "standard deviation / σ {sd}");
}

#[test]
fn obstacle_costs_match_on_every_backend() {
    // Lanes and WGSL against the scalar twin, with rollouts that collide and that pass
    // inside the margin.
    check_batch(&mut CpuBackend::new(), Weighting::Normalized, true);
    check_batch(
        &mut CpuBackend::with_path(quadmppi::backend::cpu::CpuPath::Scalar, 1),
        Weighting::Normalized,
        true,
    );
    if let Some(mut gpu) = gpu_backend() {
        check_batch(&mut gpu, Weighting::Normalized, true);
        if gpu.uses_subgroups() {
            check_batch(&mut plain_gpu(), Weighting::Normalized, true);
        }
    }
    // The obstacles are really in play: some rollouts collide, the rest pay the margin.
    let f = Fixture::new(Preset::Figure8, 3000, 6).with_obstacles();
    let batch = f.batch(9);
    let mut b = CpuBackend::new();
    let mut update = vec![[0.0f32; 4]; 20];
    let stats = b.run_batch(&batch, &mut update).unwrap();
    let free = Fixture::new(Preset::Figure8, 3000, 6);
    let stats_free = CpuBackend::new()
        .run_batch(&free.batch(9), &mut update)
        .unwrap();
    println!(
        "obstacles: {} of 3000 rollouts collide; min cost {} (free {})",
        stats.nonfinite_samples, stats.min_cost, stats_free.min_cost
    );
    assert!(
        stats.nonfinite_samples > 0 && stats.nonfinite_samples < 3000,
        "{}",
        stats.nonfinite_samples
    );
    assert_eq!(stats_free.nonfinite_samples, 0);
    assert!(stats.min_cost > stats_free.min_cost);
}

#[test]
fn limit_costs_match_on_every_backend() {
    // Lanes, the scalar path and WGSL against the scalar twin, with every limit declared
    // and rollouts inside the margins and past the limits.
    let mut f = Fixture::new(Preset::Figure8, 3000, 6).with_limits();
    check_fixture(&mut CpuBackend::new(), &f, [0.0; 3]);
    check_fixture(
        &mut CpuBackend::with_path(quadmppi::backend::cpu::CpuPath::Scalar, 1),
        &f,
        [0.0; 3],
    );
    if let Some(mut gpu) = gpu_backend() {
        check_fixture(&mut gpu, &f, [0.0; 3]);
    }
    f.scenario.mppi.weighting = Weighting::Plain;
    f.scenario.mppi.lambda = Lambda::Fixed(40.0);
    check_fixture(&mut CpuBackend::new(), &f, [0.0; 3]);
    if let Some(mut gpu) = gpu_backend() {
        check_fixture(&mut gpu, &f, [0.0; 3]);
    }
    // The limits are really in play: every rollout pays for them, none is dropped.
    let free = Fixture::new(Preset::Figure8, 3000, 6);
    let costs = |f: &Fixture| {
        let mut b = CpuBackend::new();
        let mut update = vec![[0.0f32; 4]; 20];
        let stats = b.run_batch(&f.batch(9), &mut update).unwrap();
        let mut costs = vec![0.0f32; 3000];
        b.last_costs(&mut costs).unwrap();
        (stats, costs)
    };
    let (stats, limited) = costs(&f);
    let (_, free) = costs(&free);
    let dearer = limited.iter().zip(&free).filter(|(l, f)| l > f).count();
    println!(
        "limits: {dearer} of 3000 rollouts cost more; min cost {}",
        stats.min_cost
    );
    assert_eq!(stats.nonfinite_samples, 0);
    assert_eq!(dearer, 3000);
}

/// A 60 s circle on `backend`: (RMS, max) position error.
fn circle_60s(backend: Box<dyn RolloutBackend>) -> (f64, f64) {
    let mut scenario = Preset::Circle.scenario();
    scenario.duration_s = 60.0;
    let mut controller = Controller::new(&scenario, backend).unwrap();
    let s = fly(&scenario, &mut controller, |_| {}).unwrap();
    assert!(!s.diverged);
    println!(
        "{} ({}): RMS {:.4} m, max {:.4} m, median step {:.2} ms",
        s.backend, s.adapter, s.rms_position_error_m, s.max_position_error_m, s.ms_per_step_median
    );
    (s.rms_position_error_m, s.max_position_error_m)
}

#[test]
fn closed_loop_on_the_gpu_matches_the_cpu_within_five_percent() {
    let Some(gpu) = gpu_backend() else { return };
    let (cpu_rms, cpu_max) = circle_60s(Box::new(CpuBackend::new()));
    let (gpu_rms, gpu_max) = circle_60s(Box::new(gpu));
    assert!(
        (gpu_rms / cpu_rms - 1.0).abs() < 0.05,
        "RMS gpu {gpu_rms} vs cpu {cpu_rms}"
    );
    assert!(
        (gpu_max / cpu_max - 1.0).abs() < 0.05,
        "max gpu {gpu_max} vs cpu {cpu_max}"
    );
}

#[test]
fn all_non_finite_rollouts_are_counted_on_every_backend() {
    let mut backends: Vec<Box<dyn RolloutBackend>> = vec![Box::new(CpuBackend::new())];
    if let Some(gpu) = gpu_backend() {
        backends.push(Box::new(gpu));
    }
    for mut b in backends {
        let mut f = Fixture::new(Preset::Circle, 300, 8);
        f.state[2] = 1e30;
        let batch = f.batch(0);
        let mut update = vec![[1.0f32; 4]; 20];
        let stats = b.run_batch(&batch, &mut update).unwrap();
        assert_eq!(stats.nonfinite_samples, 300, "{}", b.info().kind.name());
        assert!(stats.all_nonfinite(300));
        assert!(update.iter().flatten().all(|&v| v == 0.0));
    }
}

#[test]
fn lane_noise_is_bit_identical_to_the_scalar_twin() {
    use quadmppi::backend::cpu::lanes::normal4_x8;
    let key = seed_key(77);
    for first in [0u32, 8, 1000, u32::MAX - 7] {
        for step in [0u32, 5, 19] {
            let z = normal4_x8(key, 12345, first, step);
            for lane in 0..8u32 {
                let scalar = normal4::<f32>(key, 12345, first.wrapping_add(lane), step);
                for c in 0..4 {
                    assert_eq!(
                        z[c].to_array()[lane as usize].to_bits(),
                        scalar[c].to_bits(),
                        "sample {} step {step} channel {c}",
                        first.wrapping_add(lane)
                    );
                }
            }
        }
    }
}

#[test]
fn lanes_match_the_scalar_path_for_any_k_and_thread_count() {
    use quadmppi::backend::cpu::CpuPath;
    for &k in &[1usize, 7, 13, 1000, 9001, 20000] {
        let mut f = Fixture::new(Preset::TiltedCircle, k, 10 + k as u64);
        f.scenario.model.max_thrust_rate_n_s = if k % 2 == 1 { 50.0 } else { 0.0 };
        let batch = f.batch(4);
        let run = |path: CpuPath, threads: usize| {
            let mut b = CpuBackend::with_path(path, threads);
            let mut update = vec![[0.0f32; 4]; 20];
            let stats = b.run_batch(&batch, &mut update).unwrap();
            let mut costs = vec![0.0f32; k];
            b.last_costs(&mut costs).unwrap();
            (
                costs,
                update.into_iter().flatten().collect::<Vec<f32>>(),
                stats,
            )
        };
        let (scalar_costs, scalar_update, scalar_stats) = run(CpuPath::Scalar, 1);
        let (lane_costs, lane_update, lane_stats) = run(CpuPath::Lanes, 1);
        let worst = assert_all_close(
            &format!("K={k} lane costs"),
            &lane_costs,
            &scalar_costs,
            1e-5,
            1.0,
        );
        assert_all_close(
            &format!("K={k} lane update"),
            &lane_update,
            &scalar_update,
            1e-4,
            0.05,
        );
        assert_eq!(lane_stats.nonfinite_samples, scalar_stats.nonfinite_samples);
        println!("K={k}: lanes vs scalar costs worst relative difference {worst:e}");
        // Blocks are summed in order, so the thread count cannot change a single bit.
        let (threaded_costs, threaded_update, _) = run(CpuPath::Lanes, 3);
        assert_eq!(
            threaded_costs, lane_costs,
            "K={k}: costs depend on the thread count"
        );
        assert_eq!(
            threaded_update, lane_update,
            "K={k}: update depends on the thread count"
        );
    }
}

/// The first step of a forest flight at several points along the line: every backend
/// counts the rollouts that hit a trunk, and those that went non-finite, alike.
#[test]
fn every_backend_counts_collided_and_nonfinite_rollouts_apart_alike() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/obstacles-forest.toml");
    let s = quadmppi::scenario_file::load(&path).unwrap();
    let counts = |mut backend: Box<dyn RolloutBackend>| {
        let mut seen = Vec::new();
        for t in [1.0, 3.0, 5.0, 7.0] {
            let mut c = Controller::new(&s, backend).unwrap();
            let start = c.reference().state_at(t);
            let st = c.step(&start, t).unwrap().stats;
            seen.push((st.collided_samples, st.nonfinite_samples));
            backend = c.into_backend();
        }
        // So far from the path that every rollout's cost overflows f32: all non-finite.
        let mut c = Controller::new(&s, backend).unwrap();
        let mut lost = c.reference().state_at(0.0);
        lost.p.x = 1e19;
        let st = c.step(&lost, 0.0).unwrap().stats;
        seen.push((st.collided_samples, st.nonfinite_samples));
        seen
    };
    let scalar = counts(Box::new(CpuBackend::with_path(
        quadmppi::backend::cpu::CpuPath::Scalar,
        1,
    )));
    println!("(collided, non-finite) per step: {scalar:?}");
    assert!(
        scalar[..4].iter().all(|&(hit, _)| hit > 0),
        "the forest's trunks stop some rollouts at every point: {scalar:?}"
    );
    assert_eq!(scalar[4], (0, 500), "far off, every rollout is non-finite");
    assert_eq!(counts(Box::new(CpuBackend::new())), scalar, "CPU lanes");
    if let Some(gpu) = gpu_backend() {
        assert_eq!(counts(Box::new(gpu)), scalar, "GPU");
    }
}
