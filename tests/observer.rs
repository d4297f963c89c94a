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
