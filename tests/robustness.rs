//! A real world: model mismatch, wind with gusts, sensor noise, delay; a one-hour soak;
//! bad disturbance flags. The disturbed flights that repeat exactly do so on every backend
//! of the test matrix (`backend_tests!`).

#[macro_use]
mod common;

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::controller::Controller;
use quadmppi::presets::Preset;
use quadmppi::sim::fly;
use std::process::Command;

/// RMS error after loop 1 the disturbed circle must stay under (m). The undisturbed
/// faithful circle flies 0.38 m (docs/measurements/), so the goal of 0.3 m is not met; this
/// bound allows the measured 0.41–0.43 m plus a margin.
const DISTURBED_RMS_BOUND_M: f64 = 0.5;

#[test]
fn heavier_windy_noisy_circle_stays_on_track() {
    let mut s = Preset::Circle.scenario();
    s.duration_s = 120.0;
    s.disturbance.mass_error = 0.2;
    s.disturbance.wind_m_s = 3.0;
    s.disturbance.gust_m_s = 1.0;
    s.disturbance.sensor_noise_m = 0.02;
    let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let f = fly(&s, &mut c, |_| {}).unwrap();
    println!(
        "+20 % mass, 3 m/s wind with 1 m/s gusts, 2 cm noise, 120 s: RMS {:.3} m, max {:.3} m after loop 1, {:.1} km/h",
        f.rms_position_error_after_first_loop_m, f.max_position_error_after_first_loop_m, f.mean_speed_kmh
    );
    assert!(!f.diverged);
    assert!(
        f.rms_position_error_after_first_loop_m < DISTURBED_RMS_BOUND_M,
        "RMS {}",
        f.rms_position_error_after_first_loop_m
    );
    assert_eq!(f.plant_nonfinite_steps, 0);
    assert_eq!(f.nonfinite_samples, 0);
}

/// One hour (72,000 steps) on the circle: no NaN, and no drift: the last ten minutes' RMS
/// error is within 10 % of the first ten minutes' after loop 1. About 25 s on the CI machine.
#[test]
fn one_hour_soak_has_no_drift() {
    let mut s = Preset::Circle.scenario();
    s.duration_s = 3600.0;
    let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let (mut first, mut last) = ((0.0f64, 0usize), (0.0f64, 0usize));
    let mut nonfinite = 0usize;
    let f = fly(&s, &mut c, |r| {
        if !r.state.is_finite() || r.control.iter().any(|u| !u.is_finite()) {
            nonfinite += 1;
        }
        let e2 = r.position_error_m * r.position_error_m;
        if r.t > 5.0 && r.t <= 605.0 {
            first = (first.0 + e2, first.1 + 1);
        }
        if r.t > 3000.0 {
            last = (last.0 + e2, last.1 + 1);
        }
    })
    .unwrap();
    let (rms_first, rms_last) = (
        (first.0 / first.1 as f64).sqrt(),
        (last.0 / last.1 as f64).sqrt(),
    );
    println!("soak: {} steps, first 10 min RMS {rms_first:.4} m, last 10 min {rms_last:.4} m, max {:.3} m", f.steps, f.max_position_error_after_first_loop_m);
    assert_eq!(f.steps, 72_000);
    assert!(!f.diverged);
    assert_eq!(nonfinite, 0);
    assert!(
        (rms_last / rms_first - 1.0).abs() < 0.10,
        "drift: first {rms_first}, last {rms_last}"
    );
}

#[test]
fn bad_disturbance_flags_exit_2_naming_the_flag() {
    let cases: &[(&[&str], &str)] = &[
        (&["fly", "--mass-error", "-1"], "error: invalid value '-1' for '--mass-error <FRACTION>': must be a fraction in (-0.9, 10] (got -1)"),
        (&["fly", "--mass-error", "nan"], "error: invalid value 'nan' for '--mass-error <FRACTION>': must be a fraction in (-0.9, 10] (got nan)"),
        (&["fly", "--wind", "-3"], "error: invalid value '-3' for '--wind <M_S>': must be a non-negative finite number (got -3)"),
        (&["fly", "--gust", "inf"], "error: invalid value 'inf' for '--gust <M_S>': must be a non-negative finite number (got inf)"),
        (&["fly", "--sensor-noise", "x"], "error: invalid value 'x' for '--sensor-noise <M>': 'x' is not a number"),
        (&["fly", "--delay", "101"], "error: invalid value '101' for '--delay <STEPS>': 101 is not in 0..=100"),
        (&["fly", "--delay", "-1"], "error: invalid value '-1' for '--delay <STEPS>'"),
        (&["robustness", "--seeds", "0"], "error: invalid value '0' for '--seeds <N>': 0 is not in 1..=1000"),
        (&["robustness", "--duration", "0"], "error: invalid value '0' for '--duration <S>': must be a positive finite number (got 0)"),
    ];
    for (args, expected) in cases {
        let out = Command::new(env!("CARGO_BIN_EXE_quadmppi"))
            .args(*args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.starts_with(expected),
            "{args:?}: {stderr:?} does not start with {expected:?}"
        );
        assert!(!stderr.contains("panicked"));
    }
}

/// The grid flown as one fleet gives the rows of the flights flown one by one: bit for
/// bit on the CPU, within float rounding on the GPU (whose fleet reduction may order its
/// sums differently from a single vehicle's).
#[test]
fn the_grid_as_one_fleet_matches_the_flights_one_by_one() {
    use quadmppi::harness::robustness::{grid, run, run_one_by_one};
    let mut scenario = Preset::Circle.scenario();
    scenario.duration_s = 6.0;
    let cases = grid(true);
    let cpu = || create_backend(BackendChoice::Cpu);
    let one_by_one = run_one_by_one(&scenario, &cases, 2, cpu, |_, _| {}).unwrap();
    let fleet = run(&scenario, &cases, 2, cpu().unwrap(), |_, _| {}).unwrap();
    assert_eq!(fleet.len(), 9);
    let json = |rows: &[quadmppi::harness::robustness::Row]| serde_json::to_string(rows).unwrap();
    assert_eq!(json(&fleet), json(&one_by_one));
    // The disturbances still act: the 6 m/s wind flies worse than the calm case.
    assert!(
        fleet[4].rms_position_error_after_first_loop_m
            > fleet[0].rms_position_error_after_first_loop_m,
        "{:?}",
        fleet
    );
    let Some(gpu) = common::gpu_backend() else {
        return;
    };
    let on_gpu = run(&scenario, &cases, 2, Box::new(gpu), |_, _| {}).unwrap();
    for (g, c) in on_gpu.iter().zip(&fleet) {
        let (a, e) = (
            g.rms_position_error_after_first_loop_m,
            c.rms_position_error_after_first_loop_m,
        );
        assert!(
            (a - e).abs() <= 0.05 * e,
            "{:?}: GPU {a} against CPU {e}",
            g.case
        );
        assert_eq!(g.diverged, c.diverged);
    }
}

backend_tests! {
    fn disturbances_change_the_flight_and_repeat_exactly(make) {
        if make().is_none() {
            return;
        }
        let run = |mass: f64, seed: u64| {
            let mut s = Preset::Circle.scenario();
            s.duration_s = 10.0;
            s.mppi.seed = seed;
            s.disturbance.mass_error = mass;
            s.disturbance.gust_m_s = 1.0;
            s.disturbance.sensor_noise_m = 0.01;
            s.disturbance.delay_steps = 1;
            let mut c = Controller::new(&s, make().unwrap()).unwrap();
            fly(&s, &mut c, |_| {}).unwrap().rms_position_error_m
        };
        assert_eq!(
            run(0.1, 4).to_bits(),
            run(0.1, 4).to_bits(),
            "same seed, same disturbed flight"
        );
        assert_ne!(run(0.1, 4), run(0.1, 5));
        assert_ne!(run(0.1, 4), run(-0.1, 4));
    }
}
