//! The disturbance observer in the loop: on the precise circle it halves the error that
//! model mismatch, wind and sensor noise leave, and undisturbed it changes nothing
//! measurable. Bounds from the flights measured on two seeds (docs/robustness.md).

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::Scenario;
use quadmppi::controller::Controller;
use quadmppi::presets::Preset;
use quadmppi::sim::{fly, FlightSummary};

/// The precise circle for 40 s (seven loops after the first) with `seed`, the disturbance
/// set by `disturb`, the observer `on` or off.
fn circle(seed: u64, on: bool, disturb: impl Fn(&mut Scenario)) -> FlightSummary {
    let mut s = Preset::PreciseCircle.scenario();
    s.duration_s = 40.0;
    s.mppi.seed = seed;
    s.observer.enabled = on;
    disturb(&mut s);
    let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let f = fly(&s, &mut c, |_| {}).unwrap();
    println!(
        "seed {seed}, observer {on}: RMS {:.4} m, max {:.4} m after loop 1, recovery steps {}, thrust efficiency {:?}",
        f.rms_position_error_after_first_loop_m,
        f.max_position_error_after_first_loop_m,
        f.recovery_steps,
        f.last_thrust_efficiency
    );
    assert!(!f.diverged);
    f
}

/// +20 % mass and 3 m/s of wind with 1 m/s gusts.
fn heavier_in_wind(s: &mut Scenario) {
    s.disturbance.mass_error = 0.2;
    s.disturbance.wind_m_s = 3.0;
    s.disturbance.gust_m_s = 1.0;
}

#[test]
fn the_observer_nearly_halves_the_error_of_a_heavier_windy_noisy_circle() {
    // Measured: 0.0841 → 0.0479 m (seed 0), 0.0908 → 0.0477 m (seed 1); 14–16 recovery
    // steps at the start without it, none with it.
    let noisy = |s: &mut Scenario| {
        heavier_in_wind(s);
        s.disturbance.sensor_noise_m = 0.02;
    };
    for seed in [0, 1] {
        let off = circle(seed, false, noisy);
        let on = circle(seed, true, noisy);
        let (e_on, e_off) = (
            on.rms_position_error_after_first_loop_m,
            off.rms_position_error_after_first_loop_m,
        );
        assert!(e_on < 0.055, "seed {seed}: {e_on}");
        assert!(e_on < 0.65 * e_off, "seed {seed}: {e_on} against {e_off}");
        assert_eq!(on.recovery_steps, 0, "seed {seed}");
        // A 20 % heavier plant gives 1/1.2 = 0.833 of the model's thrust.
        let e = on.last_thrust_efficiency.unwrap();
        assert!((e - 1.0 / 1.2).abs() < 0.02, "seed {seed}: efficiency {e}");
    }
}

#[test]
fn without_sensor_noise_the_observer_cancels_mass_error_and_wind_to_3_cm() {
    // Measured: 0.0603 → 0.0271 m (seed 0), 0.0769 → 0.0256 m (seed 1).
    for seed in [0, 1] {
        let on = circle(seed, true, heavier_in_wind);
        let e = on.rms_position_error_after_first_loop_m;
        assert!(e < 0.032, "seed {seed}: {e}");
        assert!(
            on.max_position_error_after_first_loop_m < 0.05,
            "seed {seed}"
        );
    }
}

#[test]
fn undisturbed_the_observer_changes_nothing_measurable() {
    // Measured: 0.0172 m (seed 0) and 0.0174 m (seed 1), with and without it.
    for seed in [0, 1] {
        let off = circle(seed, false, |_| {});
        let on = circle(seed, true, |_| {});
        let (e_on, e_off) = (
            on.rms_position_error_after_first_loop_m,
            off.rms_position_error_after_first_loop_m,
        );
        assert!(e_on <= 0.02, "seed {seed}: {e_on}");
        assert!(
            (e_on - e_off).abs() < 5e-4,
            "seed {seed}: {e_on} against {e_off}"
        );
        let a = on.last_disturbance_m_s2.unwrap();
        assert!(a.iter().all(|x| x.abs() < 0.01), "seed {seed}: {a:?}");
        assert!((on.last_thrust_efficiency.unwrap() - 1.0).abs() < 1e-3);
    }
}

/// The observer alone, on the f64 plant: what it learns and how noise and the clamp bound it.
mod estimates {
    use nalgebra::{Quaternion, Vector3};
    use quadmppi::config::ObserverConfig;
    use quadmppi::config::{DisturbanceConfig, ModelConfig};
    use quadmppi::harness::disturbance::{plant_model, World};
    use quadmppi::harness::plant::{plant_derivative, Plant};
    use quadmppi::observer::DisturbanceObserver;
    use quadmppi::state::State;

    /// Flies a tilted plant `steps` steps under a steady thrust in the world of
    /// `disturbance` (mismatch, wind, sensor noise), observing it with time constant `tau`;
    /// returns the observer, the true unmodelled acceleration across the thrust axis at the
    /// end (the plant's model minus the controller's at the true state; steady, as the
    /// attitude is) and the RMS error (m/s²) of the estimate over the last quarter.
    fn observe(
        disturbance: &DisturbanceConfig,
        tau: f64,
        steps: usize,
    ) -> (DisturbanceObserver, [f64; 3], f64) {
        let model = ModelConfig::default();
        let truth = plant_model(&model, disturbance);
        let config = ObserverConfig {
            enabled: true,
            time_constant_s: tau,
            max_accel_m_s2: 5.0,
        };
        let mut observer = DisturbanceObserver::new(&config, model.to_kernel());
        let mut s = State::hover_at(Vector3::new(0.0, 0.0, 4.0));
        s.q = Quaternion::new(0.99, 0.05, -0.05, 0.0).normalize();
        let mut plant = Plant::new(truth.clone(), s);
        let mut world = World::new(disturbance, model.dt_s, 4, [0.0; 4]);
        let mut measured = world.measure(&plant.state).to_f32();
        let mut wind = Vector3::zeros();
        let mut estimates = Vec::new();
        for k in 0..steps {
            let u = [14.5, 0.0, 0.0, 0.0];
            wind = world.wind();
            let applied = plant.step_in_wind(u, &wind).map(|v| v as f32);
            let next = world.measure(&plant.state).to_f32();
            observer.update(&measured, &applied, &next);
            measured = next;
            if k >= 3 * steps / 4 {
                estimates.push(observer.estimate());
            }
        }
        let s = plant.state;
        let u = [plant.applied_thrust, 0.0, 0.0, 0.0];
        let miss = plant_derivative(&s, &u, &truth, &wind).v
            - plant_derivative(&s, &u, &model, &Vector3::zeros()).v;
        let b3 = nalgebra::UnitQuaternion::from_quaternion(s.q) * Vector3::z();
        let across = miss - b3 * miss.dot(&b3);
        let across = [across.x, across.y, across.z];
        let squares: f64 = estimates
            .iter()
            .map(|e| {
                (0..3)
                    .map(|i| (e[i] as f64 - across[i]).powi(2))
                    .sum::<f64>()
            })
            .sum();
        let rms = (squares / estimates.len() as f64).sqrt();
        (observer, across, rms)
    }

    #[test]
    fn a_steady_wind_and_mass_error_are_learnt() {
        let d = DisturbanceConfig {
            mass_error: 0.2,
            wind_m_s: 3.0,
            ..DisturbanceConfig::default()
        };
        let (observer, across, rms) = observe(&d, 1.0, 300);
        assert!(rms < 0.03, "RMS estimate error {rms} m/s²");
        // The wind's drag (0.25 m/s² along x), less its part along the tilting thrust axis.
        let norm = across.iter().map(|a| a * a).sum::<f64>().sqrt();
        assert!(norm > 0.1, "true disturbance across the thrust {across:?}");
        let estimate = observer.estimate();
        for i in 0..3 {
            assert!(
                (estimate[i] as f64 - across[i]).abs() < 0.01,
                "axis {i}: estimate {estimate:?}, truth {across:?}"
            );
        }
        let efficiency = observer.thrust_efficiency();
        assert!(
            (efficiency - 1.0 / 1.2).abs() < 1e-3,
            "thrust efficiency {efficiency}, truth {}",
            1.0 / 1.2
        );
    }

    #[test]
    fn sensor_noise_leaves_a_small_estimate_error() {
        let d = DisturbanceConfig {
            mass_error: 0.2,
            wind_m_s: 3.0,
            sensor_noise_m: 0.02,
            ..DisturbanceConfig::default()
        };
        let (observer, _, rms) = observe(&d, 1.0, 600);
        // The raw samples' noise is √2·0.1/0.05 = 2.8 m/s² per axis, 4.9 m/s² in norm.
        assert!(rms < 0.3, "RMS estimate error {rms} m/s²");
        eprintln!("RMS estimate error under 0.02 m of sensor noise: {rms} m/s²");
        let efficiency = observer.thrust_efficiency();
        assert!(
            (efficiency - 1.0 / 1.2).abs() < 0.02,
            "thrust efficiency {efficiency}"
        );
    }

    #[test]
    fn the_estimate_is_clamped_and_nothing_without_a_disturbance() {
        let model = ModelConfig::default();
        let config = ObserverConfig {
            enabled: true,
            time_constant_s: 0.2,
            max_accel_m_s2: 1.5,
        };
        let strong = DisturbanceConfig {
            wind_m_s: 50.0,
            mass_error: 2.0,
            ..DisturbanceConfig::default()
        };
        let start = State::hover_at(Vector3::new(0.0, 0.0, 9.0));
        let mut observer = DisturbanceObserver::new(&config, model.to_kernel());
        let mut plant = Plant::new(plant_model(&model, &strong), start);
        let mut calm = DisturbanceObserver::new(&config, model.to_kernel());
        let mut still = Plant::new(model.clone(), start);
        let wind = Vector3::new(50.0, 0.0, 0.0);
        for _ in 0..40 {
            let (x0, c0) = (plant.state.to_f32(), still.state.to_f32());
            let u = plant
                .step_in_wind([12.0, 0.0, 0.0, 0.0], &wind)
                .map(|v| v as f32);
            let uc = still.step([12.0, 0.0, 0.0, 0.0]).map(|v| v as f32);
            observer.update(&x0, &u, &plant.state.to_f32());
            calm.update(&c0, &uc, &still.state.to_f32());
        }
        let norm = observer
            .estimate()
            .iter()
            .map(|a| a * a)
            .sum::<f32>()
            .sqrt();
        assert!((norm - 1.5).abs() < 1e-5, "norm {norm}");
        // At most 1.5 m/s² of thrust error at hover: efficiency ≥ 1 − 1.5/9.81.
        let least = 1.0 - 1.5 / 9.81;
        assert!(
            (observer.thrust_efficiency() - least).abs() < 1e-6,
            "efficiency {}, least {least}",
            observer.thrust_efficiency()
        );
        assert!(
            calm.estimate().iter().all(|a| a.abs() < 1e-4),
            "{:?}",
            calm.estimate()
        );
        assert!((calm.thrust_efficiency() - 1.0).abs() < 1e-5);
    }
}
