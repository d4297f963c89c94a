//! The shipped vehicle files (`vehicles/*.toml`): each is read and checked, the paper's
//! changes no preset, the precise circle carried over to the crazyflie (a 5 ms rate loop,
//! integrated exactly at 100 Hz) and the hummingbird (a 1 s rate loop) flies its own model
//! to measured bounds, and bad vehicle files are refused naming the key.

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::{RateResponse, Scenario, VehicleConfig};
use quadmppi::controller::Controller;
use quadmppi::harness::scenario_file::{load_vehicle, parse_vehicle, vehicle_to_toml};
use quadmppi::presets::Preset;
use quadmppi::sim::fly;
use std::path::PathBuf;

fn vehicle_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("vehicles")
        .join(format!("{name}.toml"))
}

fn vehicle(name: &str) -> VehicleConfig {
    load_vehicle(&vehicle_file(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn every_shipped_vehicle_is_read_and_written_back_the_same() {
    for name in ["paper", "hummingbird", "crazyflie"] {
        let v = vehicle(name);
        assert_eq!(v.name, name);
        let again = parse_vehicle(&vehicle_to_toml(&v), "again").unwrap();
        assert_eq!(again, v, "{name}");
    }
    assert_eq!(vehicle("paper"), VehicleConfig::paper());
}

#[test]
fn the_paper_vehicle_file_changes_no_preset() {
    let paper = vehicle("paper");
    for preset in Preset::ALL {
        let mut s = preset.scenario();
        s.set_vehicle(&paper).unwrap();
        assert_eq!(s, preset.scenario(), "{}", preset.name());
    }
}

/// The precise circle on `vehicle` at `hz`, on a circle of `radius` m flown in `period` s,
/// 12 s, K = 1024, seed 0: (RMS after loop 1, mean |Δω_d| per step).
fn carried_over(vehicle: &VehicleConfig, hz: f64, radius: f64, period: f64) -> (f64, f64) {
    let mut s: Scenario = Preset::PreciseCircle.scenario();
    s.set_vehicle(vehicle).unwrap();
    s.set_rate(hz).unwrap();
    s.reference.scale_m = radius;
    s.reference.period_s = period;
    s.reference.altitude_m = 1.0;
    s.duration_s = 12.0;
    s.mppi.samples = 1024;
    s.mppi.seed = 0;
    s.validate().unwrap();
    let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let f = fly(&s, &mut c, |_| {}).unwrap();
    assert!(!f.diverged, "{}: diverged", vehicle.name);
    assert_eq!(f.recovery_steps, 0, "{}", vehicle.name);
    (
        f.rms_position_error_after_first_loop_m,
        f.mean_rate_command_change_rad_s,
    )
}

/// Bounds from these flights as this test flies them (2026-12-17, measured: crazyflie
/// at 100 Hz RMS 5.6 mm, mean |Δω_d| 0.026 rad/s; hummingbird at 50 Hz 6.7 mm,
/// 0.61 rad/s), with a margin of about 1.5×.
#[test]
fn the_precise_circle_carries_over_to_other_vehicles() {
    let crazyflie = vehicle("crazyflie");
    let mut s = Preset::PreciseCircle.scenario();
    s.set_vehicle(&crazyflie).unwrap();
    assert_eq!(s.model.rate_response, RateResponse::Exact);
    let (rms, dw) = carried_over(&crazyflie, 100.0, 0.5, std::f64::consts::PI);
    println!("crazyflie: RMS after loop 1 {rms:.5} m, mean |dw| {dw:.3} rad/s");
    assert!(rms < 0.0085, "crazyflie RMS {rms}");
    assert!(dw < 0.04, "crazyflie |dw| {dw}");
    let hummingbird = vehicle("hummingbird");
    let (rms, dw) = carried_over(&hummingbird, 50.0, 2.0, 5.0);
    println!("hummingbird: RMS after loop 1 {rms:.5} m, mean |dw| {dw:.3} rad/s");
    assert!(rms < 0.01, "hummingbird RMS {rms}");
    assert!(dw < 0.9, "hummingbird |dw| {dw}");
}

/// The precise circle at 50 Hz, K = 1024, seed 0, flown on a plant of vehicle `truth` by a
/// controller told `told`: RMS after 2 s (m), or None when it diverged.
fn flown_on(truth: &VehicleConfig, told: &VehicleConfig) -> Option<f64> {
    let mut s: Scenario = Preset::PreciseCircle.scenario();
    s.set_vehicle(told).unwrap();
    s.set_rate(50.0).unwrap();
    s.mppi.samples = 1024;
    s.mppi.seed = 0;
    let mut plant_model = s.model.clone();
    truth.write_model(&mut plant_model);
    let dt = s.model.dt_s;
    let reference = quadmppi::reference::Reference::for_flight(
        &s.reference,
        8.0,
        dt,
        s.mppi.look_ahead_periods(dt),
    );
    let mut c = Controller::from_config(
        &s.controller_config(),
        reference,
        create_backend(BackendChoice::Cpu).unwrap(),
    )
    .unwrap();
    let mut plant = quadmppi::harness::sim::Plant::new(plant_model, c.reference().state_at(0.0));
    let (mut sum, mut count) = (0.0, 0);
    for i in 0..(8.0 / dt) as usize {
        let t = i as f64 * dt;
        let out = c.step(&plant.state, t).unwrap();
        plant.step(out.control);
        let e = (plant.state.p - c.reference().state_at(t + dt).p).norm();
        if e > 2.0 {
            return None;
        }
        if t >= 2.0 {
            sum += e * e;
            count += 1;
        }
    }
    Some((sum / count as f64).sqrt())
}

/// Motors lagging by 60 ms (a control step is 20 ms) and rotor drag along the body axes:
/// told both, the controller tracks as on the paper's vehicle; untold, far worse. Measured
/// 2026-12-24 as this test flies it (see the output): paper 6.3 mm; both told 5.2 mm,
/// untold 0.22 m; the lag alone told 5.4 mm, untold 8.6 mm.
#[test]
fn a_thrust_lag_and_body_drag_told_to_the_controller_are_flown_through() {
    let paper = VehicleConfig::paper();
    let lag = VehicleConfig {
        thrust_time_constant_s: 0.06,
        ..paper.clone()
    };
    let both = VehicleConfig {
        body_drag: [0.25, 0.25, 0.05],
        ..lag.clone()
    };
    let baseline = flown_on(&paper, &paper).expect("the paper's vehicle diverged");
    let told = flown_on(&both, &both).expect("told: diverged");
    let lag_told = flown_on(&lag, &lag).expect("the lag told: diverged");
    let lag_untold = flown_on(&lag, &paper);
    let untold = flown_on(&both, &paper);
    println!(
        "RMS after 2 s: paper {baseline:.5} m; lag and drag told {told:.5} m, untold \
         {untold:?}; lag alone told {lag_told:.5} m, untold {lag_untold:?}"
    );
    assert!(told < 1.5 * baseline, "told {told} against {baseline}");
    assert!(
        lag_told < 1.5 * baseline,
        "lag told {lag_told} against {baseline}"
    );
    assert!(
        untold.is_none_or(|u| u > 3.0 * told),
        "untold {untold:?}, told {told}"
    );
    assert!(
        lag_untold.is_none_or(|u| u > 1.3 * lag_told),
        "lag untold {lag_untold:?}, told {lag_told}"
    );
}

#[test]
fn a_bad_vehicle_file_is_refused_naming_the_key_and_line() {
    let cases = [
        (
            "[vehicle]\nname = \"x\"\nmass_kg = 0.5\nthrust_max_n = 10\n",
            "f.toml:1: missing field `rate_time_constant_s`",
        ),
        (
            "[vehicle]\nname = \"x\"\nmass_kg = -1\nthrust_max_n = 10\nrate_time_constant_s = 0.1\n",
            "f.toml:3: vehicle.mass_kg must be a positive finite number (got -1)",
        ),
        (
            "[vehicle]\nname = \"x\"\nmass_kg = 1\nthrust_max_n = 10\nrate_time_constant_s = 0.1\nmotor_lag = 2\n",
            "f.toml:6: [vehicle]: unknown key `motor_lag`; expected one of `name`, `mass_kg`",
        ),
        (
            "[vehicle]\nname = \"x\"\nmass_kg = 1\nthrust_max_n = 10\nrate_time_constant_s = 0.1\nbody_drag = [0.1, -1, 0]\n",
            "vehicle.body_drag[1] must be a non-negative finite number (got -1)",
        ),
        (
            "[vehicle]\nname = \"x\"\nmass_kg = 1\nthrust_max_n = 10\nrate_time_constant_s = 0.1\nthrust_time_constant_s = -0.01\n",
            "f.toml:6: vehicle.thrust_time_constant_s must be a non-negative finite number (got -0.01)",
        ),
        ("mass_kg = 1\n", "f.toml:1: unknown top-level key `mass_kg`; expected `vehicle`"),
        (
            "[vehicle]\nname = \"x\"\nmass_kg = 1.0\nthrust_max_n = 5.0\nrate_time_constant_s = 0.1\n",
            "f.toml:4: vehicle.thrust_max_n must exceed the hover thrust m·g = 9.810 N (vehicle.mass_kg 1 × 9.81 m/s²), or the vehicle cannot hover (got 5)",
        ),
    ];
    for (text, expected) in cases {
        let e = parse_vehicle(text, "f.toml").unwrap_err().to_string();
        assert!(e.contains(expected), "{text:?}: {e:?} lacks {expected:?}");
    }
}
