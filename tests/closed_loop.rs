//! Closed-loop behaviour: the paper's three presets for the full 400 s on the CPU backend,
//! and on every backend of the test matrix (`backend_tests!`) a short flight of each,
//! determinism, and the refusal of a non-finite state.
//!
//! The bounds below are what the faithful system (paper Table V parameters, with the two
//! fixes of docs/paper-system.md: aligned time and the paper's PID sign) achieves with seed 0,
//! plus a margin; docs/measurements/ gives the measured numbers. The paper's own claim, a max error
//! below 0.5 m, is checked by the ignored `paper_claim_*` test: this system meets it on the
//! circle and the tilted circle but not on the figure-8, whose lobes exceed the thrust
//! limit (measured max after loop 1: circle 0.48 m, figure-8 1.12 m, tilted circle
//! 0.35 m). The max is a tail statistic and moves with the noise stream, hence the margins.
//! Past the flight's end the reference continues its shape (the one change to the paper
//! presets, docs/paper-system.md), so the last second is no longer the circle's max.

#[macro_use]
mod common;

use quadmppi::backend::{create_backend, BackendChoice, RolloutBackend};
use quadmppi::controller::{ControlError, Controller};
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::sim::{fly, FlightSummary, StepRecord};
use quadmppi::state::State;

fn fly_preset(preset: Preset, duration_s: f64) -> FlightSummary {
    let mut scenario = preset.scenario();
    scenario.duration_s = duration_s;
    let mut controller =
        Controller::new(&scenario, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let s = fly(&scenario, &mut controller, |_| {}).unwrap();
    println!(
        "{}: {} s, RMS {:.3} m, max {:.3} m; after loop 1 RMS {:.3} m, max {:.3} m; {:.2} km/h; median step {:.3} ms; wall {:.1} s",
        s.trajectory,
        s.flown_s,
        s.rms_position_error_m,
        s.max_position_error_m,
        s.rms_position_error_after_first_loop_m,
        s.max_position_error_after_first_loop_m,
        s.mean_speed_kmh,
        s.ms_per_step_median,
        s.wall_time_s
    );
    s
}

/// No divergence, RMS and max after loop 1 under their bounds, nothing non-finite.
fn assert_tracks(s: &FlightSummary, rms_bound: f64, max_bound: f64) {
    assert!(
        !s.diverged,
        "{} diverged after {} s",
        s.trajectory, s.flown_s
    );
    assert!(
        s.rms_position_error_after_first_loop_m < rms_bound,
        "{}: RMS after loop 1 {:.3} m ≥ {rms_bound} m",
        s.trajectory,
        s.rms_position_error_after_first_loop_m
    );
    assert!(
        s.max_position_error_after_first_loop_m < max_bound,
        "{}: max after loop 1 {:.3} m ≥ {max_bound} m",
        s.trajectory,
        s.max_position_error_after_first_loop_m
    );
    assert_eq!(s.nonfinite_samples, 0);
    assert_eq!(s.plant_nonfinite_steps, 0);
}

fn assert_flight(s: &FlightSummary, rms_bound: f64, max_bound: f64) {
    assert_tracks(s, rms_bound, max_bound);
    assert_eq!(s.steps, 8000, "{}: full 400 s", s.trajectory);
    assert_eq!(s.loops_completed, 80);
    assert!(
        (10.0..=20.0).contains(&s.mean_speed_kmh),
        "{}: mean speed {:.2} km/h outside the paper's 10–20 km/h",
        s.trajectory,
        s.mean_speed_kmh
    );
}

#[test]
fn circle_flies_400_s() {
    // Measured: RMS 0.383 m, max 0.482 m after loop 1, 17.2 km/h (seeds 1–4: 0.37–0.39 m,
    // 0.48–0.49 m). With the seed code's stop-dead padding the max was 0.696 m.
    assert_flight(&fly_preset(Preset::Circle, 400.0), 0.45, 0.6);
}

#[test]
fn figure8_flies_400_s() {
    // Measured: RMS 0.499 m, max 1.119 m after loop 1, 15.4 km/h. With seed 3 this preset
    // diverges (docs/measurements/); seed 0 is the one pinned here. The lobes ask for
    // 13.4 m/s² of lateral acceleration where the thrust limit allows 12.3.
    assert_flight(&fly_preset(Preset::Figure8, 400.0), 0.6, 1.6);
}

#[test]
fn tilted_circle_flies_400_s() {
    // Measured: RMS 0.258 m, max 0.345 m after loop 1, 17.8 km/h (seeds 1–4: 0.25–0.26 m,
    // 0.35–0.38 m; meets the paper's claim).
    assert_flight(&fly_preset(Preset::TiltedCircle, 400.0), 0.32, 0.45);
}

#[test]
#[ignore = "the paper's claim (max error < 0.5 m on all shapes) is not met by the faithful figure-8 (1.12 m at its thrust-limited lobes); see docs/reproducing.md"]
fn paper_claim_max_error_below_half_a_metre() {
    for preset in Preset::ALL {
        let s = fly_preset(preset, 400.0);
        assert!(
            s.max_position_error_after_first_loop_m < 0.5,
            "{}",
            s.trajectory
        );
    }
}

fn records(seed: u64, backend: Box<dyn RolloutBackend>) -> Vec<(f64, [f32; 13], [f64; 4])> {
    let mut scenario = Preset::Figure8.scenario();
    scenario.duration_s = 3.0;
    scenario.mppi.samples = 200;
    scenario.mppi.seed = seed;
    let mut controller = Controller::new(&scenario, backend).unwrap();
    let mut out = Vec::new();
    fly(&scenario, &mut controller, |r: &StepRecord| {
        out.push((r.position_error_m, r.state.to_f32(), r.control))
    })
    .unwrap();
    out
}

/// Flies `preset` (the paper's K = 500) for `SHORT_S` seconds on `backend`.
fn fly_short(preset: Preset, backend: Box<dyn RolloutBackend>) -> FlightSummary {
    let mut scenario = preset.scenario();
    scenario.duration_s = SHORT_S;
    let (s, kind) = common::fly_on_backend(&scenario, backend);
    println!(
        "{} on {kind}, {SHORT_S} s: after loop 1 RMS {:.3} m, max {:.3} m; {:.2} km/h; wall {:.1} s",
        s.trajectory,
        s.rms_position_error_after_first_loop_m,
        s.max_position_error_after_first_loop_m,
        s.mean_speed_kmh,
        s.wall_time_s
    );
    s
}

/// The short flight every backend flies: long enough for three loops after the first,
/// short enough for the scalar twins on one thread and a software GPU.
const SHORT_S: f64 = 20.0;

/// Bounds of the short flight (RMS, max after loop 1), from the measured numbers on each
/// backend (seed 0) with a margin; see `the_paper_presets_fly_a_short_flight`.
fn short_bounds(preset: Preset) -> (f64, f64) {
    match preset {
        Preset::Circle => (SHORT_CIRCLE.0, SHORT_CIRCLE.1),
        Preset::Figure8 => (SHORT_FIGURE8.0, SHORT_FIGURE8.1),
        _ => (SHORT_TILTED.0, SHORT_TILTED.1),
    }
}
// Measured (seed 0), the same to the millimetre on cpu_lanes, cpu_scalar and gpu
// (lavapipe): circle RMS 0.378 m, max 0.443 m; figure-8 RMS 0.446–0.449 m, max
// 0.776–0.790 m; tilted circle RMS 0.236 m, max 0.269 m.
const SHORT_CIRCLE: (f64, f64) = (0.45, 0.55);
const SHORT_FIGURE8: (f64, f64) = (0.55, 1.0);
const SHORT_TILTED: (f64, f64) = (0.3, 0.35);

backend_tests! {
    fn the_paper_presets_fly_a_short_flight(make) {
        for preset in Preset::ALL {
            let Some(b) = make() else { return };
            let s = fly_short(preset, b);
            let (rms, max) = short_bounds(preset);
            assert_tracks(&s, rms, max);
            assert_eq!(s.steps, 400, "{}: full {SHORT_S} s", s.trajectory);
            assert_eq!(s.loops_completed, 4, "{}", s.trajectory);
        }
    }

    fn same_seed_gives_a_bit_identical_flight(make) {
        let (Some(b1), Some(b2), Some(b3)) = (make(), make(), make()) else { return };
        let a = records(11, b1);
        let b = records(11, b2);
        assert_eq!(a.len(), 60);
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert!(
                x.0.to_bits() == y.0.to_bits() && x.1 == y.1 && x.2 == y.2,
                "step {i} differs"
            );
        }
        let c = records(12, b3);
        assert_ne!(
            a.last().unwrap().2,
            c.last().unwrap().2,
            "another seed flies differently"
        );
    }

    fn a_non_finite_measured_state_is_refused(make) {
        let Some(b) = make() else { return };
        let scenario = Preset::Circle.scenario();
        let mut controller = Controller::new(&scenario, b).unwrap();
        let reference = Reference::generate(&scenario.reference, 1.0, 0.05);
        let mut state: State = *reference.sample(0);
        state.v.y = f64::NAN;
        match controller.step(&state, 0.0) {
            Err(ControlError::NonFiniteState(_)) => {}
            other => panic!("expected NonFiniteState, got {other:?}"),
        }
        assert_eq!(controller.iteration(), 0, "a refused step changes nothing");
    }

    fn all_non_finite_rollouts_keep_the_nominal(make) {
        // A position that overflows f32 makes every rollout non-finite; the nominal must
        // stay at hover.
        let Some(b) = make() else { return };
        let mut scenario = Preset::Circle.scenario();
        scenario.mppi.samples = 16;
        let mut controller = Controller::new(&scenario, b).unwrap();
        let reference = Reference::generate(&scenario.reference, 1.0, 0.05);
        let mut state: State = *reference.sample(0);
        state.p.z = 1e30; // Overflows to infinity in f32.
        let before = controller.nominal().to_vec();
        let out = controller.step(&state, 0.0).unwrap();
        assert!(out.stats.kept_previous_nominal);
        assert_eq!(out.stats.nonfinite_samples, 16);
        assert!(
            out.control.iter().all(|c| c.is_finite()),
            "control {:?}",
            out.control
        );
        // Shifted by one step, but not updated.
        assert_eq!(&controller.nominal()[..19], &before[1..]);
    }
}
