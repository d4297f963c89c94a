//! The agile presets: the circle at 90 % of the lateral acceleration the thrust allows, and a
//! large figure-8 peaking at 44 km/h, fly without diverging and under documented bounds.

#[macro_use]
mod common;

use quadmppi::backend::RolloutBackend;

/// Most lateral acceleration the thrust can hold at constant altitude (m/s²).
fn lateral_limit(s: &quadmppi::config::Scenario) -> f64 {
    let a = s.model.thrust_max_n / s.model.mass_kg;
    (a * a - s.model.gravity_m_s2 * s.model.gravity_m_s2).sqrt()
}

/// Measured (seeds 0–2, 120 s): RMS 0.43–0.46 m and max 0.77–0.93 m after loop 1, on both
/// presets.
const RMS_BOUND_M: f64 = 0.6;
const MAX_BOUND_M: f64 = 1.2;

#[test]
fn the_agile_presets_are_as_hard_as_documented() {
    let c = common::shipped_scenario("agile-circle");
    let w = std::f64::consts::TAU / c.reference.period_s;
    let needed = c.reference.scale_m * w * w;
    assert!((lateral_limit(&c) - 12.26).abs() < 0.01);
    assert!(
        needed / lateral_limit(&c) >= 0.90,
        "circle needs {needed} of {}",
        lateral_limit(&c)
    );
    let f = common::shipped_scenario("agile-figure8");
    let w = std::f64::consts::TAU / f.reference.period_s;
    let peak_speed_kmh = 2f64.sqrt() * f.reference.scale_m * w * 3.6;
    assert!(
        (peak_speed_kmh - 44.0).abs() < 0.2,
        "figure-8 peak {peak_speed_kmh} km/h"
    );
    assert!(2.0 * f.reference.scale_m * w * w < lateral_limit(&f));
}

fn fly_both(backend: impl Fn() -> Option<Box<dyn RolloutBackend>>) {
    for name in ["agile-circle", "agile-figure8"] {
        let s = common::shipped_scenario(name);
        let Some(b) = backend() else { return };
        let (f, kind) = common::fly_on_backend(&s, b);
        println!(
            "{name} on {kind}: RMS {:.3} m, max {:.3} m after loop 1; mean {:.1} km/h, peak {:.1} km/h; peak acceleration {:.1} m/s²",
            f.rms_position_error_after_first_loop_m,
            f.max_position_error_after_first_loop_m,
            f.mean_speed_kmh,
            f.max_speed_kmh,
            f.max_acceleration_m_s2
        );
        assert!(!f.diverged, "{name}");
        assert_eq!(f.steps, s.steps());
        assert!(
            f.rms_position_error_after_first_loop_m < RMS_BOUND_M,
            "{name}"
        );
        assert!(
            f.max_position_error_after_first_loop_m < MAX_BOUND_M,
            "{name}"
        );
        if name == "agile-figure8" {
            assert!(
                f.max_speed_kmh > 42.0,
                "the figure-8 reaches its 44 km/h peak"
            );
        }
    }
}

backend_tests! {
    fn the_agile_presets_fly_under_their_bounds(make) {
        fly_both(make)
    }
}
