use super::*;

/// The vehicle the simulated logs fly (each test adds what it looks for): 0.8 kg with up to
/// 30 N of thrust, an undamped 40 ms rate loop and a linear drag of 0.3.
fn truth() -> VehicleConfig {
    VehicleConfig {
        name: "truth".into(),
        mass_kg: 0.8,
        thrust_max_n: 30.0,
        rate_time_constant_s: 0.04,
        rate_damping: 0.0,
        linear_drag: 0.3,
        ..VehicleConfig::paper()
    }
}

#[test]
fn the_model_s_own_flight_is_identified() {
    let truth = VehicleConfig {
        thrust_min_n: 0.0,
        delay_s: 0.04,
        ..truth()
    };
    let rows = simulate_log(&truth, 0.02, 1500);
    let parsed = parse_log(&log_to_csv(&rows)).unwrap();
    assert_eq!(parsed.len(), rows.len());
    for (a, b) in parsed.iter().zip(&rows) {
        assert_eq!(
            (a.t, a.command, a.state.p, a.state.v),
            (b.t, b.command, b.state.p, b.state.v)
        );
    }
    let found = identify(&rows, &VehicleConfig::paper()).unwrap();
    let v = &found.vehicle;
    assert_eq!(found.delay_steps, 2);
    assert!((v.mass_kg / 0.8 - 1.0).abs() < 0.01, "{v:?}");
    assert!((v.rate_time_constant_s / 0.04 - 1.0).abs() < 0.01, "{v:?}");
    assert!((v.linear_drag / 0.3 - 1.0).abs() < 0.05, "{v:?}");
    assert!(found.prediction_error_1s_m < 0.01, "{found:?}");
    assert!(found.base_prediction_error_1s_m > 10.0 * found.prediction_error_1s_m);
}

#[test]
fn a_thrust_lag_and_drag_along_the_thrust_are_identified_when_the_log_shows_them() {
    // Motors of 50 ms; the simulated log's 10 % thrust swings climb and descend enough
    // to tell drag along the thrust from the mass: all three axes are fitted.
    let truth = VehicleConfig {
        thrust_time_constant_s: 0.05,
        ..truth()
    };
    let rows = simulate_log(&truth, 0.02, 1500);
    let found = identify(&rows, &VehicleConfig::paper()).unwrap();
    let v = &found.vehicle;
    assert!(
        (v.thrust_time_constant_s / 0.05 - 1.0).abs() < 0.25,
        "{v:?}"
    );
    assert!((v.mass_kg / 0.8 - 1.0).abs() < 0.02, "{v:?}");
    assert!(found.assumed.is_empty(), "{:?}", found.assumed);
    assert!((v.linear_drag / 0.3 - 1.0).abs() < 0.05, "{v:?}");
    assert!(v.body_drag.iter().all(|d| *d < 0.015), "{v:?}");
    // Told nothing of the lag, the same log predicts worse.
    let at_once = VehicleConfig {
        thrust_time_constant_s: 0.0,
        ..v.clone()
    };
    assert!(prediction_error(&rows, &at_once, 0.02, 1.0) > 2.0 * found.prediction_error_1s_m);
}

#[test]
fn a_log_that_excites_nothing_is_refused_naming_the_parameter() {
    let hover = VehicleConfig::paper();
    let rows: Vec<LogRow> = (0..100)
        .map(|i| LogRow {
            t: i as f64 * 0.05,
            state: State::hover_at(Vector3::new(0.0, 0.0, 1.0)),
            command: [hover.mass_kg * crate::state::G, 0.0, 0.0, 0.0],
        })
        .collect();
    let e = identify(&rows, &hover).unwrap_err().to_string();
    assert!(e.starts_with("the rate commands hardly change"), "{e}");
    assert!(
        e.contains("rate_time_constant_s cannot be identified"),
        "{e}"
    );
    let e = identify(&rows[..10], &hover).unwrap_err().to_string();
    assert_eq!(e, "10 rows; identification needs at least 50 control steps");
    let light: Vec<LogRow> = rows
        .iter()
        .map(|r| LogRow {
            command: [0.29, 0.0, 0.0, 0.0],
            ..r.clone()
        })
        .collect();
    assert_eq!(
        identify(&light, &hover).unwrap_err().to_string(),
        "100 of 100 thrust commands lie outside the base vehicle's thrust range [0.3, 19] \
         N, which the identified vehicle keeps: give a base vehicle with this vehicle's \
         range (`--vehicle FILE`, in Python `vehicle=`)"
    );
}

#[test]
fn a_bad_log_names_the_row_and_column() {
    let header = LOG_COLUMNS.join(",");
    let row = "0,0,0,1,1,0,0,0,0,0,0,0,0,0,11.87,0,0,0";
    assert_eq!(
        parse_log("t_s,px\n0,0\n").unwrap_err().to_string(),
        format!("no column `py` (a log needs {})", LOG_COLUMNS.join(", "))
    );
    let bad = row.replace("11.87", "nan");
    assert_eq!(
        parse_log(&format!("{header}\n{row}\n{bad}\n"))
            .unwrap_err()
            .to_string(),
        "row 2, column thrust_n: not a finite number (\"nan\")"
    );
    let rows = parse_log(&format!("{header}\n{row}\n")).unwrap();
    assert_eq!(rows[0].command[0], 11.87);
}

/// `rows` as a sensor would give them: positions off by up to `noise_m`, velocities by
/// `noise_m` per step, a deterministic pattern of no period the fit could learn.
fn measured(rows: &[LogRow], noise_m: f64, h: f64) -> Vec<LogRow> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let wobble = |k: f64| ((i as f64 * 12.9898 + k * 78.233).sin() * 43758.5453).fract();
            let mut s = r.state;
            for k in 0..3 {
                s.p[k] += noise_m * wobble(k as f64);
                s.v[k] += noise_m / h * 0.1 * wobble(3.0 + k as f64);
            }
            LogRow {
                state: s,
                ..r.clone()
            }
        })
        .collect()
}

#[test]
fn a_parameter_the_log_cannot_tell_is_named_uncertain() {
    // A light damping under a fast rate loop (c·τ = 0.002) barely moves a 1 s prediction,
    // and a sensor's centimetre hides what it moves: the fit gives it a number, and says
    // that the log cannot tell it. The mass, the drag and the rate loop stay told.
    let truth = VehicleConfig {
        rate_damping: 0.05,
        ..truth()
    };
    let h = 0.02;
    let clean = simulate_log(&truth, h, 1500);
    let told = |found: &Identified, name: &str| {
        found
            .sensitivity
            .iter()
            .find(|s| s.parameter == name)
            .unwrap_or_else(|| panic!("{name} is measured"))
            .told()
    };
    let found = identify(&clean, &VehicleConfig::paper()).unwrap();
    assert!(found.uncertain.is_empty(), "{:?}", found.uncertain);
    assert!(told(&found, "rate_damping"));
    let noisy = identify(&measured(&clean, 0.01, h), &VehicleConfig::paper()).unwrap();
    for name in ["mass_kg", "linear_drag", "rate_time_constant_s"] {
        assert!(told(&noisy, name), "{name}: {:?}", noisy.sensitivity);
    }
    assert!(!told(&noisy, "rate_damping"));
    let warning = noisy
        .uncertain
        .iter()
        .find(|w| w.starts_with("rate_damping: "))
        .expect("named");
    assert!(
        warning.starts_with("rate_damping: the log hardly tells it: at 0.075 or 0.0333 instead of 0.05 the 1 s predictions are "),
        "{warning}"
    );
    assert!(
        warning.ends_with("so the value is the fit's guess; fly a log that excites it (`quadmppi fly --config scenarios/identification.toml --out DIR` writes one)"),
        "{warning}"
    );
}
