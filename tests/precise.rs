//! The precise presets: 400 s on two seeds each within measured bounds and smoother than
//! the paper's; a K = 500 seed that a fixed temperature loses, held by the adaptive one;
//! the GPU backend within 5 % of the CPU; the end of a flight flown like the rest; and on
//! every backend of the test matrix (`backend_tests!`) a short flight of each precise preset.

#[macro_use]
mod common;

use quadmppi::backend::{create_backend, BackendChoice, RolloutBackend};
use quadmppi::config::{Lambda, ReferenceEnd, Scenario};
use quadmppi::controller::Controller;
use quadmppi::kernels::reduce::Weighting;
use quadmppi::presets::Preset;
use quadmppi::sim::{fly, FlightSummary};

fn fly_on(scenario: &Scenario, backend: Box<dyn RolloutBackend>) -> FlightSummary {
    let mut c = Controller::new(scenario, backend).unwrap();
    fly(scenario, &mut c, |_| {}).unwrap()
}

fn cpu() -> Box<dyn RolloutBackend> {
    create_backend(BackendChoice::Cpu).unwrap()
}

/// The adaptive temperature held the mean effective sample size within 5 % of its target.
fn assert_ess_on_target(s: &Scenario, f: &FlightSummary) {
    let target = s.mppi.ess_target_samples();
    assert!(
        (f.mean_effective_sample_size / target - 1.0).abs() < 0.05,
        "mean ESS {} for a target of {target}",
        f.mean_effective_sample_size
    );
}

/// Bounds from `quadmppi fly --trajectory P --seed S` over seeds 0–19
/// (docs/measurements/2026-12-13-precise.md), with a margin: (RMS after loop 1, max after
/// loop 1, mean |Δω_d|, mean |ΔF|).
/// Measured medians: circle 0.0152 / 0.024 m, 0.129 rad/s, 0.288 N; tilted circle
/// 0.0175 / 0.028 m, 0.131 rad/s, 0.303 N; figure-8 0.0333 / 0.066 m, 0.454 rad/s,
/// 0.697 N (its path alone asks 0.27 rad/s and 0.57 N per step).
fn bounds(p: Preset) -> (f64, f64, f64, f64) {
    match p {
        Preset::PreciseCircle => (0.02, 0.035, 0.16, 0.35),
        Preset::PreciseTiltedCircle => (0.022, 0.04, 0.16, 0.36),
        _ => (0.045, 0.1, 0.5, 0.75),
    }
}

#[test]
fn precise_presets_fly_400_s_on_two_seeds_within_their_bounds() {
    for p in Preset::PRECISE {
        for seed in [0, 1] {
            let mut s = p.scenario();
            s.mppi.seed = seed;
            let f = fly_on(&s, cpu());
            let (rms, max, dw, df) = bounds(p);
            println!(
                "{} seed {seed}: RMS {:.4} m, max {:.4} m, |Δω_d| {:.3} rad/s, |ΔF| {:.3} N, mean λ {:.2}, ESS {:.0}, recovery steps {}",
                p.name(),
                f.rms_position_error_after_first_loop_m,
                f.max_position_error_after_first_loop_m,
                f.mean_rate_command_change_rad_s,
                f.mean_thrust_change_n,
                f.mean_lambda,
                f.mean_effective_sample_size,
                f.recovery_steps
            );
            assert!(!f.diverged, "{} seed {seed} diverged", p.name());
            assert_eq!(f.loops_completed, 80);
            assert!(f.rms_position_error_after_first_loop_m < rms, "{f:?}");
            assert!(f.max_position_error_after_first_loop_m < max, "{f:?}");
            assert!(f.mean_rate_command_change_rad_s < dw, "{f:?}");
            assert!(f.mean_thrust_change_n < df, "{f:?}");
            // The adaptive temperature hit its target: 2 % of K (1 % for the figure-8).
            assert_ess_on_target(&s, &f);
            assert_eq!(f.recovery_steps, 0);
        }
    }
}

#[test]
fn precise_presets_are_smoother_and_tighter_than_the_paper_presets() {
    for p in Preset::ALL {
        let mut faithful = p.scenario();
        faithful.duration_s = 30.0;
        let mut precise = p.precise().scenario();
        precise.duration_s = 30.0;
        let (f, q) = (fly_on(&faithful, cpu()), fly_on(&precise, cpu()));
        println!(
            "{}: RMS {:.3} → {:.4} m, |ΔF| {:.3} → {:.3} N",
            p.name(),
            f.rms_position_error_after_first_loop_m,
            q.rms_position_error_after_first_loop_m,
            f.mean_thrust_change_n,
            q.mean_thrust_change_n
        );
        assert!(
            q.rms_position_error_after_first_loop_m < 0.2 * f.rms_position_error_after_first_loop_m
        );
        assert!(q.mean_thrust_change_n < f.mean_thrust_change_n);
    }
}

#[test]
fn a_k500_seed_that_a_fixed_temperature_loses_is_held_by_the_adaptive_one() {
    // The hand tune of the precise cost with the paper's white noise and a fixed plain
    // λ = 10: at K = 500 its effective sample size falls to a handful of samples and the
    // figure-8 diverges within 5 s on seed 0.
    let mut hand = Preset::Figure8.scenario();
    hand.cost.stage_floor = 0.0;
    hand.cost.progress_thresholds_m.clear();
    hand.cost.progress_bonuses.clear();
    hand.cost.heading_weight = 0.0;
    hand.mppi.weighting = Weighting::Plain;
    hand.mppi.lambda = Lambda::Fixed(10.0);
    hand.mppi.samples = 500;
    hand.duration_s = 30.0;
    let lost = fly_on(&hand, cpu());
    println!(
        "fixed λ = 10: diverged {} at {:.2} s, mean ESS {:.1}",
        lost.diverged, lost.flown_s, lost.mean_effective_sample_size
    );
    assert!(lost.diverged && lost.flown_s < 10.0, "{lost:?}");
    let mut precise = Preset::PreciseFigure8.scenario();
    precise.mppi.samples = 500;
    precise.duration_s = 30.0;
    let held = fly_on(&precise, cpu());
    println!(
        "auto λ: RMS after loop 1 {:.3} m, mean ESS {:.1}",
        held.rms_position_error_after_first_loop_m, held.mean_effective_sample_size
    );
    assert!(!held.diverged);
    assert!(held.rms_position_error_after_first_loop_m < 0.2, "{held:?}");
    assert!(held.mean_effective_sample_size > 30.0);
}

#[test]
fn precise_circle_on_the_gpu_matches_the_cpu_within_five_percent() {
    let Some(gpu) = common::gpu_backend() else {
        return;
    };
    let mut s = Preset::PreciseCircle.scenario();
    s.duration_s = 15.0;
    let on_cpu = fly_on(&s, cpu());
    let on_gpu = fly_on(&s, Box::new(gpu));
    let (a, b) = (
        on_cpu.rms_position_error_after_first_loop_m,
        on_gpu.rms_position_error_after_first_loop_m,
    );
    println!(
        "precise circle 15 s: RMS after loop 1 CPU {a:.4} m, GPU {b:.4} m ({}), mean λ {:.2} / {:.2}",
        on_gpu.adapter, on_cpu.mean_lambda, on_gpu.mean_lambda
    );
    assert!(!on_gpu.diverged);
    assert!((b - a).abs() < 0.05 * a, "CPU {a} vs GPU {b}");
}

/// Largest error in the flight's last second and after loop 1 before it.
fn end_and_rest_max(s: &Scenario) -> (f64, f64) {
    let mut c = Controller::new(s, cpu()).unwrap();
    let (mut end, mut rest) = (0.0f64, 0.0f64);
    let last_second = s.duration_s - 1.0;
    fly(s, &mut c, |r| {
        if r.t > last_second {
            end = end.max(r.position_error_m);
        } else if r.t > s.reference.period_s {
            rest = rest.max(r.position_error_m);
        }
    })
    .unwrap();
    (end, rest)
}

#[test]
fn the_last_second_of_a_flight_is_flown_like_the_rest() {
    let mut s = Preset::Circle.scenario();
    s.duration_s = 30.0;
    let (end, rest) = end_and_rest_max(&s);
    println!("continued reference: last second max {end:.3} m, before it {rest:.3} m");
    assert!(end <= rest, "last second {end} m vs {rest} m before it");
    // The paper code's padding, kept for reproduction, tells the vehicle to stop dead.
    s.reference.after_end = ReferenceEnd::Hold;
    let (end, rest) = end_and_rest_max(&s);
    println!("held reference: last second max {end:.3} m, before it {rest:.3} m");
    assert!(
        end > rest + 0.1,
        "last second {end} m vs {rest} m before it"
    );
}

#[test]
fn a_lost_vehicle_is_flown_back_by_the_recovery_controller() {
    // precise-figure8 at K = 500, seed 19: at 379 s MPPI over-banks at a lobe (75°, then
    // inverted) and the flight diverges at 382 s. With recovery on, the recovery
    // controller takes over once the vehicle is lost (over 1.5 m off or tilted past 80°)
    // and hands back at 1 m and 60°: the flight holds the whole 400 s.
    // (Measured before the disturbance observer; with it, this seed no longer loses the
    // vehicle, so it is off here to keep the lost vehicle this test needs.)
    let mut s = Preset::PreciseFigure8.scenario();
    s.mppi.samples = 500;
    s.mppi.seed = 19;
    s.observer.enabled = false;
    let held = fly_on(&s, cpu());
    println!(
        "recovery on: diverged {}, RMS after loop 1 {:.3} m, max {:.3} m, recovery steps {}",
        held.diverged,
        held.rms_position_error_after_first_loop_m,
        held.max_position_error_after_first_loop_m,
        held.recovery_steps
    );
    assert!(!held.diverged);
    assert!(
        held.recovery_steps > 0 && held.recovery_steps < 200,
        "{held:?}"
    );
    assert!(held.rms_position_error_after_first_loop_m < 0.3, "{held:?}");
    s.mppi.recovery = false;
    let lost = fly_on(&s, cpu());
    println!(
        "recovery off: diverged {} at {:.2} s",
        lost.diverged, lost.flown_s
    );
    assert!(lost.diverged && lost.flown_s > 370.0, "{lost:?}");
}

/// Bounds of the short precise flight (RMS, max after loop 1, mean |ΔF|), from the numbers
/// measured on each backend (seed 0, 15 s, K = 1024) with a margin. Measured, the same on
/// cpu_lanes, cpu_scalar and gpu (lavapipe): circle 0.0266 / 0.0396 m, 0.503 N; tilted
/// circle 0.0272 / 0.0421 m, 0.517 N; figure-8 0.0794 / 0.1356 m, 0.724 N.
fn short_bounds(p: Preset) -> (f64, f64, f64) {
    match p {
        Preset::PreciseCircle => (0.035, 0.055, 0.6),
        Preset::PreciseTiltedCircle => (0.035, 0.06, 0.62),
        _ => (0.1, 0.2, 0.85),
    }
}

backend_tests! {
    fn precise_presets_fly_a_short_flight(make) {
        // 15 s (two loops after the first) at K = 1024: the scalar twins on one thread and a
        // software GPU fly it in seconds; the 400 s flights at K = 4096 above are the CPU's.
        for p in Preset::PRECISE {
            let Some(b) = make() else { return };
            let kind = b.info().kind.name();
            let mut s = p.scenario();
            s.duration_s = 15.0;
            s.mppi.samples = 1024;
            let f = fly_on(&s, b);
            let (rms, max, df) = short_bounds(p);
            println!(
                "{} on {kind}, 15 s at K = 1024: RMS {:.4} m, max {:.4} m after loop 1, |ΔF| {:.3} N, mean ESS {:.1}, wall {:.1} s",
                p.name(),
                f.rms_position_error_after_first_loop_m,
                f.max_position_error_after_first_loop_m,
                f.mean_thrust_change_n,
                f.mean_effective_sample_size,
                f.wall_time_s
            );
            assert!(!f.diverged, "{} diverged", p.name());
            assert_eq!(f.steps, 300, "{}", p.name());
            assert!(f.rms_position_error_after_first_loop_m < rms, "{f:?}");
            assert!(f.max_position_error_after_first_loop_m < max, "{f:?}");
            assert!(f.mean_thrust_change_n < df, "{f:?}");
            assert_ess_on_target(&s, &f);
            assert_eq!(f.nonfinite_samples, 0);
        }
    }
}
