//! The controller in a world that disagrees with its model: a plant that applies each
//! command late, with the controller told the delay or not, and flights that start with the
//! nominal far from the path (warm starts). Bounds from the measurements of
//! docs/measurements/2026-12-17-real-world.md, with a margin.

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::Scenario;
use quadmppi::controller::Controller;
use quadmppi::harness::plant::Plant;
use quadmppi::presets::Preset;
use quadmppi::sim::{fly, FlightSummary};
use std::collections::VecDeque;

fn fly_cpu(s: &Scenario) -> FlightSummary {
    let backend = create_backend(BackendChoice::Cpu).unwrap();
    let mut c = Controller::new(s, backend).unwrap();
    fly(s, &mut c, |_| {}).unwrap()
}

/// `preset` for `duration_s`, its plant `plant_steps` steps late and its controller told
/// `told_s`, on `seed`.
fn delayed(
    preset: Preset,
    duration_s: f64,
    plant_steps: usize,
    told_s: f64,
    seed: u64,
) -> Scenario {
    let mut s = preset.scenario();
    s.duration_s = duration_s;
    s.disturbance.delay_steps = plant_steps;
    s.model.delay_s = told_s;
    s.mppi.seed = seed;
    s
}

#[test]
fn the_predicted_state_is_where_the_delayed_plant_arrives() {
    // The model is exact (no wind, no mass error), so the state predicted over the commands
    // in flight is, to f32 rounding, the plant's state when the next command takes effect.
    let delay = 3;
    let s = delayed(Preset::PreciseCircle, 4.0, delay, 0.15, 0);
    let backend = create_backend(BackendChoice::Cpu).unwrap();
    let mut c = Controller::new(&s, backend).unwrap();
    let start = c.reference().state_at(0.0);
    let mut plant = Plant::new(s.model.clone(), start);
    let hover = [s.model.hover_thrust_n(), 0.0, 0.0, 0.0];
    let mut queue: VecDeque<[f64; 4]> = std::iter::repeat_n(hover, delay).collect();
    let mut predicted = Vec::new();
    let mut worst = (0.0f64, 0.0f64);
    for i in 0..60 {
        let t = i as f64 * s.model.dt_s;
        let out = c.step(&plant.state, t).unwrap();
        let (x, at) = c.planning_state();
        assert!(
            (at - (t + 0.15)).abs() < 1e-12,
            "planned for {at} s at {t} s"
        );
        predicted.push(x);
        if i >= delay {
            let p = &predicted[i - delay];
            worst.0 = worst.0.max((p.p - plant.state.p).norm());
            worst.1 = worst.1.max((p.v - plant.state.v).norm());
        }
        queue.push_back(out.control);
        plant.step(queue.pop_front().unwrap());
    }
    assert!(
        worst.0 < 2e-5 && worst.1 < 2e-4,
        "prediction off by {:.2e} m, {:.2e} m/s",
        worst.0,
        worst.1
    );
}

#[test]
fn told_of_the_delay_the_precise_circle_holds_its_accuracy() {
    // Measured (seeds 0, 1): RMS after loop 1 0.0132 m for 1 to 4 steps of delay, as without
    // one; before delay compensation 2 steps diverged.
    for (steps, bound) in [(2, 0.02), (4, 0.03)] {
        for seed in [0, 1] {
            let s = delayed(
                Preset::PreciseCircle,
                10.0,
                steps,
                steps as f64 * 0.05,
                seed,
            );
            let f = fly_cpu(&s);
            println!(
                "{steps} steps, seed {seed}: RMS after loop 1 {:.4} m, max {:.3} m, {} recovery steps",
                f.rms_position_error_after_first_loop_m, f.max_position_error_m, f.recovery_steps
            );
            assert!(!f.diverged && f.recovery_steps == 0, "{f:?}");
            assert!(f.rms_position_error_after_first_loop_m < bound, "{f:?}");
        }
    }
}

#[test]
fn told_of_the_delay_the_precise_figure8_holds_its_accuracy() {
    for seed in [0, 1] {
        let s = delayed(Preset::PreciseFigure8, 25.0, 2, 0.1, seed);
        let f = fly_cpu(&s);
        println!(
            "seed {seed}: RMS after loop 1 {:.4} m, max {:.3} m",
            f.rms_position_error_after_first_loop_m, f.max_position_error_m
        );
        assert!(!f.diverged && f.recovery_steps == 0, "{f:?}");
        assert!(f.rms_position_error_after_first_loop_m < 0.05, "{f:?}");
    }
}

#[test]
fn an_untold_delay_of_two_steps_does_not_throw_the_precise_circle_off() {
    for seed in [0, 1] {
        let s = delayed(Preset::PreciseCircle, 20.0, 2, 0.0, seed);
        let f = fly_cpu(&s);
        println!(
            "seed {seed}: RMS after loop 1 {:.4} m, max {:.3} m, {} recovery steps",
            f.rms_position_error_after_first_loop_m, f.max_position_error_m, f.recovery_steps
        );
        // Measured over seeds 0-9: RMS 0.48-0.89 m, none diverged (with the recovery sample,
        // 1 of 10 did): it holds, coarsely. Told of the delay it holds 4-5 mm, and told one
        // step wrong either way 1-2 cm.
        assert!(!f.diverged, "{f:?}");
        assert!(f.max_position_error_m < 3.0, "{f:?}");
    }
}

#[test]
fn a_warm_start_takes_the_swing_out_of_the_start() {
    // Without warm-start passes the nominal starts at hover and the first second swings the
    // vehicle 1.16 m off its path; with them the start costs what banking from level into
    // the turn at 18 km/h costs.
    let mut s = Preset::PreciseCircle.scenario();
    s.duration_s = 3.0;
    let warm = fly_cpu(&s);
    // The preset as it was before warm starts, the second pass and the recovery sample
    // (which alone takes the swing to 0.34 m).
    s.mppi.warm_start_iterations = 0;
    s.mppi.iterations = 1;
    s.mppi.recovery_sample = false;
    let cold = fly_cpu(&s);
    println!(
        "max error warm {:.3} m, cold {:.3} m",
        warm.max_position_error_m, cold.max_position_error_m
    );
    assert_eq!((warm.warm_start_steps, warm.passes), (1, 50 + 2 * 59));
    assert!(warm.max_position_error_m < 0.2, "{warm:?}");
    assert!(cold.max_position_error_m > 1.0, "{cold:?}");
}

#[test]
fn bad_delays_and_pass_counts_are_refused_by_name() {
    let check = |edit: &dyn Fn(&mut Scenario), message: &str| {
        let mut s = Preset::PreciseCircle.scenario();
        edit(&mut s);
        assert_eq!(s.validate().unwrap_err().to_string(), message);
    };
    check(
        &|s| s.model.delay_s = -0.05,
        "model.delay_s must be a non-negative finite number (got -0.05)",
    );
    check(
        &|s| s.model.delay_s = f64::NAN,
        "model.delay_s must be a non-negative finite number (got NaN)",
    );
    check(
        &|s| s.model.delay_s = 12.0,
        "model.delay_s must be at most 10 s (got 12)",
    );
    check(
        &|s| s.mppi.iterations = 0,
        "mppi.iterations must be in 1..=1000 (got 0)",
    );
    check(
        &|s| s.mppi.warm_start_iterations = 1001,
        "mppi.warm_start_iterations must be in 0..=1000 (got 1001)",
    );
}

#[test]
fn the_recovery_sample_keeps_a_small_k_on_the_path() {
    // Measured (K = 128, seed 2, 25 s): the random samples alone lose the figure-8 (1.91 m
    // RMS, 185 recovery steps); with the recovery policy weighed in, 0.119 m and none.
    let mut s = Preset::PreciseFigure8.scenario();
    s.duration_s = 25.0;
    s.mppi.samples = 128;
    s.mppi.seed = 2;
    s.mppi.recovery_sample = true;
    let helped = fly_cpu(&s);
    s.mppi.recovery_sample = false;
    let alone = fly_cpu(&s);
    println!(
        "helped {:.4} m ({} recovery steps), alone {:.4} m ({})",
        helped.rms_position_error_after_first_loop_m,
        helped.recovery_steps,
        alone.rms_position_error_after_first_loop_m,
        alone.recovery_steps
    );
    assert!(
        helped.rms_position_error_after_first_loop_m < 0.16,
        "{helped:?}"
    );
    assert_eq!(helped.recovery_steps, 0, "{helped:?}");
    assert!(
        alone.rms_position_error_after_first_loop_m > 1.0,
        "{alone:?}"
    );
}

#[test]
#[ignore = "two 400 s flights at K = 500: a minute; run with --ignored"]
fn the_precise_figure8_at_k500_holds_400_s_without_the_recovery_controller() {
    // Seed 2 without the recovery sample strayed 1.10 m and took 5 recovery steps
    // (0.086 m RMS); seeds 0-9 with it: 0.0366-0.0381 m, none (docs/measurements).
    for seed in [2, 3] {
        let mut s = Preset::PreciseFigure8.scenario();
        s.mppi.samples = 500;
        s.mppi.seed = seed;
        let f = fly_cpu(&s);
        println!(
            "seed {seed}: RMS {:.4} m, max {:.4} m after loop 1, {} recovery steps",
            f.rms_position_error_after_first_loop_m,
            f.max_position_error_after_first_loop_m,
            f.recovery_steps
        );
        assert_eq!(f.recovery_steps, 0, "{f:?}");
        assert!(f.rms_position_error_after_first_loop_m < 0.05, "{f:?}");
    }
}
