//! Property tests: no scenario text and no combination of values makes quadmppi panic; a
//! valid scenario flies with finite controls.

use proptest::prelude::*;
use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::controller::Controller;
use quadmppi::presets::Preset;
use quadmppi::scenario_file::{parse, to_toml};
use quadmppi::sim::fly;

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6f64..1e6,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(-0.0),
        Just(1e300),
    ]
}

/// Mostly values a user might plausibly give, sometimes anything.
fn mostly(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![6 => lo..hi, 1 => any_f64()]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = parse(&text, "fuzz.toml");
    }

    #[test]
    fn mutated_preset_files_never_panic(cut in 0usize..3000, insert in "[ -~]{0,12}") {
        let mut text = to_toml(&Preset::Figure8.scenario());
        let at = cut.min(text.len());
        let at = (0..=at).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
        text.insert_str(at, &insert);
        if let Err(e) = parse(&text, "mutated.toml") {
            prop_assert!(!e.message.is_empty());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_values_are_refused_or_fly_with_finite_controls(
        samples in 0usize..80,
        horizon in 0usize..40,
        lambda in mostly(0.001, 100.0),
        sigma in proptest::array::uniform4(mostly(0.0, 20.0)),
        mass in mostly(0.05, 20.0),
        thrust_max in mostly(1.0, 200.0),
        dt in mostly(0.005, 0.2),
        mass_error in mostly(-0.5, 2.0),
        delay in 0usize..4,
        scale in mostly(0.1, 50.0),
    ) {
        let mut s = Preset::Circle.scenario();
        s.duration_s = 0.5;
        s.mppi.samples = samples;
        s.mppi.horizon = horizon;
        s.mppi.lambda = quadmppi::config::Lambda::Fixed(lambda);
        s.mppi.noise_sigma = sigma;
        s.model.mass_kg = mass;
        s.model.thrust_max_n = thrust_max;
        s.model.dt_s = dt;
        s.disturbance.mass_error = mass_error;
        s.disturbance.delay_steps = delay;
        s.reference.scale_m = scale;
        if s.validate().is_err() {
            prop_assert!(Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).is_err());
            return Ok(());
        }
        // Valid but perhaps absurd (a 1e300 N thrust limit, a 1e5 s step): keep it short.
        if s.steps() > 200 {
            return Ok(());
        }
        let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
        let mut finite = true;
        let summary = fly(&s, &mut c, |r| finite &= r.control.iter().all(|u| u.is_finite())).unwrap();
        prop_assert!(finite, "a non-finite control was applied");
        prop_assert!(summary.steps >= 1);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Declared limits of any value: refused with a message, or flown (past them or not)
    /// with finite controls; a flight that is refused for its reference never starts.
    #[test]
    fn random_limits_are_refused_or_fly_with_finite_controls(
        floor in mostly(-2.0, 5.0),
        ceiling in mostly(3.0, 10.0),
        tilt in mostly(1.0, 179.0),
        speed in mostly(0.5, 10.0),
        margin in mostly(0.01, 2.0),
        weight in mostly(0.0, 1e5),
    ) {
        let mut s = Preset::Circle.scenario();
        s.duration_s = 0.5;
        s.mppi.samples = 64;
        s.limits = quadmppi::config::LimitsConfig {
            floor_m: Some(floor),
            ceiling_m: Some(ceiling),
            max_tilt_deg: Some(tilt),
            max_speed_m_s: Some(speed),
            margin_m: margin,
            weight,
            ..Default::default()
        };
        if let Err(e) = s.validate() {
            prop_assert!(e.field.starts_with("limits."), "{e}");
            return Ok(());
        }
        let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
        let mut finite = true;
        match fly(&s, &mut c, |r| finite &= r.control.iter().all(|u| u.is_finite())) {
            Ok(summary) => {
                prop_assert!(finite, "a non-finite control was applied");
                prop_assert!(summary.limit_violations.is_some());
            }
            Err(e) => prop_assert!(e.to_string().starts_with("limits."), "{e}"),
        }
    }
}
