//! The closed loop: the plant ([`super::plant`]), the controller, the reference, and the flight's record.

use crate::config::Scenario;
use crate::controller::{ControlError, Controller, StepOutput, StepStats};
use crate::reference::ReferenceSource;
use crate::state::State;
use nalgebra::Vector3;
use serde::Serialize;
use std::time::Instant;

/// The plant, at the path it has always had here.
pub use super::plant::{plant_derivative, Plant};
/// The nearest-rank quantile, at the path it has always had here.
pub use super::step_times::quantile;

mod metrics;
pub use metrics::FlightMetrics;

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Asks every running flight to stop at its next step: [`fly_with_snapshots`] then returns
/// what was flown (its summary's `interrupted_at_s` set), [`fly`] and the fleets
/// [`ControlError::Interrupted`]. Safe to call from a signal handler; the CLI calls it on
/// Ctrl-C and writes what was flown so far.
pub fn interrupt() {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// True once [`interrupt`] has been called.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// One plant step of a flight, as observers see it.
#[derive(Clone, Copy, Debug)]
pub struct StepRecord {
    /// Step index (0-based); the record describes the time after the step.
    pub step: usize,
    /// Time after the step (s).
    pub t: f64,
    /// The plant's state after the step.
    pub state: State,
    /// The reference at time `t`.
    pub reference: State,
    /// The control applied during the step.
    pub control: [f64; 4],
    /// Position error |p − p_ref| at `t` (m).
    pub position_error_m: f64,
    /// The controller's statistics for the step.
    pub stats: StepStats,
    /// Wall time of the control step (rollouts, weighting, PID), milliseconds.
    pub control_ms: f64,
}

/// How a flight went.
#[derive(Clone, Debug, Serialize)]
pub struct FlightSummary {
    /// The reference actually flown: its shape (`circle`, `figure8`, `tilted-circle`,
    /// `line`), a reference file's name, or a user reference's name.
    pub trajectory: String,
    /// The scenario's name (a preset's name, a file's `name`, or the file's stem).
    pub scenario: String,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// The adapter (or CPU) the rollouts ran on.
    pub adapter: String,
    /// Rollouts per step K.
    pub samples: usize,
    /// Horizon N.
    pub horizon: usize,
    /// The control period `model.dt_s` (s).
    pub control_period_s: f64,
    /// How far the horizon looks ahead (s): N steps of the period, or `mppi.horizon_s`.
    pub look_ahead_s: f64,
    /// Requested flight length (s).
    pub duration_s: f64,
    /// Plant steps flown (fewer than requested when the flight diverged).
    pub steps: usize,
    /// Simulated time flown (s).
    pub flown_s: f64,
    /// RMS position error over the flight (m).
    pub rms_position_error_m: f64,
    /// Largest position error over the flight (m).
    pub max_position_error_m: f64,
    /// RMS position error from the end of the first loop on (m); for a path that does not
    /// loop, from `settle_s` on.
    pub rms_position_error_after_first_loop_m: f64,
    /// Largest position error from the end of the first loop on (m), or from `settle_s` on.
    pub max_position_error_after_first_loop_m: f64,
    /// Mean speed |v| (km/h).
    pub mean_speed_kmh: f64,
    /// Highest speed |v| (km/h).
    pub max_speed_kmh: f64,
    /// Largest acceleration |Δv|/dt between plant steps (m/s²), gravity not included.
    pub max_acceleration_m_s2: f64,
    /// Whole reference loops flown: ⌊flown time / period⌋ (0 for a path that does not loop).
    pub loops_completed: u64,
    /// For a path that does not loop (`reference.settle_s`): the time (s) from which the
    /// "after first loop" errors count instead of one period; absent for a looping path.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settle_s: Option<f64>,
    /// True when the error exceeded the divergence threshold and the flight was stopped.
    pub diverged: bool,
    /// When [`interrupt`] stopped the flight: the simulated time reached (s); absent (not
    /// serialised) for a flight that ran to its end or diverged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted_at_s: Option<f64>,
    /// Median wall time of a control step (ms).
    pub ms_per_step_median: f64,
    /// 99th percentile wall time of a control step (ms).
    pub ms_per_step_p99: f64,
    /// Wall time of the whole flight (s).
    pub wall_time_s: f64,
    /// Mean effective sample size over the steps.
    pub mean_effective_sample_size: f64,
    /// Rollouts that went non-finite (cost or state NaN or infinite) without colliding, over
    /// the flight.
    pub nonfinite_samples: u64,
    /// Rollouts that collided with an obstacle, over the flight.
    pub collided_samples: u64,
    /// Rollouts at zero weight for either reason: `nonfinite_samples + collided_samples`,
    /// what `nonfinite_samples` counted before the two were told apart.
    pub zero_weight_samples: u64,
    /// Steps where every rollout was non-finite and the nominal was kept.
    pub kept_nominal_steps: u64,
    /// Steps where the safe action (hover thrust, zero rates) replaced a non-finite control.
    pub safe_action_steps: u64,
    /// Steps whose update was unusable and the recovery controller flew instead
    /// (`mppi.recovery`).
    pub recovery_steps: u64,
    /// Mean temperature λ the weights used (cost units; under `lambda = "auto"` the chosen
    /// one, for `normalized` weighting λ·(S_max − S_min)); over steps with a finite one.
    pub mean_lambda: f64,
    /// Mean change of the body-rate command between consecutive steps, |Δω_d| (rad/s per
    /// step): how much the controller chatters.
    pub mean_rate_command_change_rad_s: f64,
    /// Mean change of the thrust command between consecutive steps, |ΔF| (N per step).
    pub mean_thrust_change_n: f64,
    /// Plant steps that went non-finite and kept the previous state.
    pub plant_nonfinite_steps: u64,
    /// Plant steps inside any obstacle grown by the vehicle radius.
    pub collisions: u64,
    /// Least clearance between the vehicle (its radius included) and any obstacle (m);
    /// absent without obstacles.
    pub min_clearance_m: Option<f64>,
    /// RMS position error over the steps whose reference point is clear of every obstacle
    /// zone (obstacle + vehicle radius + margin + 0.5 m), the first loop included; absent
    /// without obstacles or when no step is clear.
    pub rms_position_error_outside_obstacle_zones_m: Option<f64>,
    /// Plant steps past each declared limit (`[limits]`); absent when none is declared.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit_violations: Option<crate::harness::limits::LimitViolations>,
    /// Noise seed.
    pub seed: u64,
    /// `aligned` or `lagged`.
    pub time_alignment: crate::config::TimeAlignment,
    /// `normalized` or `plain`.
    pub weighting: crate::kernels::reduce::Weighting,
    /// `paper` or `code`.
    pub pid_sign: crate::config::PidSign,
    /// Optimisation passes (batches of K rollouts) run in the whole flight.
    pub passes: u64,
    /// Steps that ran the warm-start passes (the first, and the first after each recovery).
    pub warm_start_steps: u64,
    /// The plant's delay between a command and its application (s).
    pub plant_delay_s: f64,
    /// The delay the controller was told (`model.delay_s`, s).
    pub model_delay_s: f64,
    /// With `observer.enabled`: the mean norm of the disturbance observer's estimate
    /// across the thrust axis over the flight (m/s²); absent (not serialised) without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_disturbance_m_s2: Option<f64>,
    /// With `observer.enabled`: the observer's last estimate across the thrust axis (m/s²,
    /// world frame); absent without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_disturbance_m_s2: Option<[f64; 3]>,
    /// With `observer.enabled`: the observer's last thrust efficiency (the plant's thrust
    /// per newton of the model's); absent without it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_thrust_efficiency: Option<f64>,
}

/// Flies `scenario` with `controller`, calling `observe` after every plant step.
///
/// The plant starts on, and the errors are measured against, the controller's reference
/// ([`Controller::reference`]): the scenario's shape for [`Controller::new`], or whatever
/// path was given to [`Controller::set_reference`].
///
/// Stops early, with `diverged` set, when the position error exceeds the scenario's
/// divergence threshold; fails with [`ControlError::Interrupted`] once [`interrupt`] was
/// called.
pub fn fly(
    scenario: &Scenario,
    controller: &mut Controller,
    observe: impl FnMut(&StepRecord),
) -> Result<FlightSummary, ControlError> {
    let (summary, _) = fly_with_snapshots(scenario, controller, |_| None, observe)?;
    match summary.interrupted_at_s {
        Some(_) => Err(ControlError::Interrupted),
        None => Ok(summary),
    }
}

/// [`fly`], also replaying the best rollouts at the steps where `top_n(step)` asks for
/// some (`Some(n)`), for pictures. Steps that ask for none cost nothing extra.
///
/// Once [`interrupt`] was called it stops before the next step and returns what was
/// flown, its summary's `interrupted_at_s` set, so the caller can keep it.
pub fn fly_with_snapshots(
    scenario: &Scenario,
    controller: &mut Controller,
    top_n: impl Fn(usize) -> Option<usize>,
    mut observe: impl FnMut(&StepRecord),
) -> Result<
    (
        FlightSummary,
        Vec<(usize, crate::controller::BatchSnapshot)>,
    ),
    ControlError,
> {
    let mut snapshots = Vec::new();
    scenario.validate()?;
    scenario.limits.check_reference(
        |t| controller.reference().state_at(t),
        scenario.duration_s,
        scenario.model.dt_s,
    )?;
    let mut flight = Flight::new(scenario, controller.reference().state_at(0.0));
    let started = Instant::now();
    let mut interrupted_at_s = None;
    for i in 0..flight.steps {
        if interrupted() {
            interrupted_at_s = Some(i as f64 * flight.dt);
            break;
        }
        let wanted = top_n(i);
        controller.record_batches(wanted.is_some());
        let t0 = Instant::now();
        let measured = flight.measure();
        let out = controller.step(&measured, i as f64 * flight.dt)?;
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if let Some(n) = wanted {
            if let Some(snap) = controller.snapshot(n)? {
                snapshots.push((i, snap));
            }
        }
        let record = flight.advance(i, &out, ms, controller.reference());
        observe(&record);
        if flight.diverged {
            break;
        }
    }
    let mut summary = flight.finish(
        controller.reference().name(),
        controller.backend_info(),
        started.elapsed().as_secs_f64(),
    );
    summary.interrupted_at_s = interrupted_at_s;
    controller.record_batches(false);
    Ok((summary, snapshots))
}

/// One vehicle's flight in progress: its disturbed world, its plant and its running
/// totals; [`fly`] runs one, [`crate::harness::fleet::fly_fleet`] many in lockstep, and a
/// host with a loop of its own (a browser's animation frames) steps one itself:
/// [`Flight::measure`], the controller's step, [`Flight::advance`], then
/// [`Flight::finish`]: the same summary as [`fly`]'s for the same steps.
pub struct Flight {
    world: crate::harness::disturbance::World,
    plant: Plant,
    metrics: FlightMetrics,
    /// The velocity before the step in progress (m/s).
    v_before: Vector3<f64>,
    threshold_m: f64,
    /// The control period (s).
    pub dt: f64,
    /// Plant steps the scenario asks for.
    pub steps: usize,
    /// True once the error passed the divergence threshold; the flight then stops.
    pub diverged: bool,
}

impl Flight {
    /// A flight of `scenario` whose plant starts at `start` (the reference at t = 0).
    pub fn new(scenario: &Scenario, start: State) -> Self {
        let dt = scenario.model.dt_s;
        let hover = [scenario.model.hover_thrust_n(), 0.0, 0.0, 0.0];
        Self {
            world: crate::harness::disturbance::World::new(
                &scenario.disturbance,
                dt,
                scenario.mppi.seed,
                hover,
            ),
            plant: Plant::new(
                crate::harness::disturbance::plant_model(&scenario.model, &scenario.disturbance),
                start,
            ),
            metrics: FlightMetrics::new(scenario),
            v_before: Vector3::zeros(),
            threshold_m: scenario.divergence_threshold_m,
            dt,
            steps: scenario.steps(),
            diverged: false,
        }
    }

    /// The state the controller measures before the next step (with sensor noise).
    pub fn measure(&mut self) -> State {
        self.v_before = self.plant.state.v;
        self.world.measure(&self.plant.state)
    }

    /// Applies step `i`'s control (after any delay, in the wind) and records the step;
    /// `control_ms` is the wall time of the control step.
    pub fn advance(
        &mut self,
        i: usize,
        out: &StepOutput,
        control_ms: f64,
        reference: &dyn ReferenceSource,
    ) -> StepRecord {
        let command = self.world.delay(out.control);
        let wind = self.world.wind();
        let applied = self.plant.step_in_wind(command, &wind);
        let t = (i + 1) as f64 * self.dt;
        let r = reference.state_at(t);
        let record = StepRecord {
            step: i,
            t,
            state: self.plant.state,
            reference: r,
            control: applied,
            position_error_m: (self.plant.state.p - r.p).norm(),
            stats: out.stats,
            control_ms,
        };
        self.metrics.observe(&record, out.control, self.v_before);
        let err = record.position_error_m;
        self.diverged = !err.is_finite() || err > self.threshold_m;
        record
    }

    /// The flight's summary; `wall_time_s` is the host's own measure of its length.
    pub fn finish(
        self,
        trajectory: String,
        info: &crate::backend::BackendInfo,
        wall_time_s: f64,
    ) -> FlightSummary {
        self.metrics.finish(
            trajectory,
            info,
            self.plant.nonfinite_steps,
            self.diverged,
            wall_time_s,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ModelConfig;
    use crate::kernels::dynamics::{clip_control, rk4_step};
    use nalgebra::Quaternion;

    /// Asserts that the rollouts' f32 state `x32` is the plant's `state` to `tolerance`
    /// (relative, plus as much absolute) in every component.
    fn assert_agrees_with_plant(x32: &crate::state::StateF32, state: &State, tolerance: f32) {
        let ours = state.to_f32();
        for i in 0..crate::state::NX {
            let d = (x32[i] - ours[i]).abs();
            assert!(
                d < tolerance * (1.0 + ours[i].abs()),
                "index {i}: f32 {} f64 {} diff {d}",
                x32[i],
                ours[i]
            );
        }
    }

    /// A state tilted, moving and turning on every axis.
    fn moving_state() -> State {
        let mut s = State::hover_at(Vector3::new(1.0, -2.0, 4.0));
        s.q = Quaternion::new(0.9, 0.1, -0.2, 0.3).normalize();
        s.v = Vector3::new(3.0, -1.0, 0.5);
        s.w = Vector3::new(0.4, -0.3, 1.1);
        s
    }

    /// The largest velocity component by which `x32` misses the plant's `state` (m/s).
    fn velocity_miss(x32: &crate::state::StateF32, state: &State) -> f32 {
        let ours = state.to_f32();
        (0..3)
            .map(|i| (x32[7 + i] - ours[7 + i]).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn f32_rollout_step_agrees_with_the_f64_plant() {
        let model = ModelConfig::default();
        let dp = model.to_kernel();
        let s = moving_state();
        let u = [13.0, 1.5, -2.0, 0.7];
        let mut plant = Plant::new(model, s);
        plant.step(u);
        let x32 = rk4_step(
            &s.to_f32(),
            &clip_control(&[13.0, 1.5, -2.0, 0.7], 0.0, &dp),
            &dp,
        );
        assert_agrees_with_plant(&x32, &plant.state, 2e-6);
    }

    #[test]
    fn a_lagging_thrust_and_body_drag_agree_between_rollout_and_plant() {
        // Motors of 40 ms and rotor drag along the body axes, over ten steps from a thrust
        // 4 N below the command: the f32 rollout step (thrust carried between steps) and the
        // f64 plant fly the same flight, and without the lag both would differ by far more.
        let model = ModelConfig {
            thrust_time_constant_s: 0.04,
            body_drag: [0.3, 0.2, 0.05],
            ..ModelConfig::default()
        };
        let dp = model.to_kernel();
        assert!(dp.thrust_decay_half > 0.5 && dp.thrust_decay_half < 1.0);
        let s = moving_state();
        let u = [13.0, 1.5, -2.0, 0.7];
        let mut plant = Plant::new(model.clone(), s);
        plant.motor_thrust = 9.0;
        let mut motor = 9.0f32;
        let mut x32 = s.to_f32();
        let mut at_once = s.to_f32();
        let uc = clip_control(&u.map(|v| v as f32), 0.0, &dp);
        for _ in 0..10 {
            plant.step(u);
            x32 = crate::kernels::dynamics::rk4_step_lagged(&x32, &uc, &mut motor, None, &dp);
            at_once = rk4_step(&at_once, &uc, &dp);
        }
        assert!((motor as f64 - plant.motor_thrust).abs() < 1e-5);
        let expected = 13.0 - 4.0 * (-10.0f64 * 0.05 / 0.04).exp();
        assert!(
            (plant.motor_thrust - expected).abs() < 1e-9,
            "{}",
            plant.motor_thrust
        );
        assert_agrees_with_plant(&x32, &plant.state, 1e-5);
        let missed = velocity_miss(&at_once, &plant.state);
        assert!(missed > 0.05, "the lag moves the velocity by only {missed}");
    }

    #[test]
    fn a_disturbance_acceleration_in_the_rollouts_is_the_plants_constant_wind() {
        // Drag acts on the air-relative velocity, so a steady wind w adds exactly the
        // constant acceleration (c_v/m)·w: the rollouts' disturbance input.
        let model = ModelConfig::default();
        let dp = model.to_kernel();
        let wind = Vector3::new(3.0, -2.0, 0.5);
        let a = wind * (model.linear_drag / model.mass_kg);
        let a32 = [a.x as f32, a.y as f32, a.z as f32];
        let s = moving_state();
        let u = [13.0, 1.5, -2.0, 0.7];
        let mut plant = Plant::new(model.clone(), s);
        let mut x32 = s.to_f32();
        let mut calm = s.to_f32();
        for _ in 0..20 {
            plant.step_in_wind(u, &wind);
            let uc = clip_control(&[13.0, 1.5, -2.0, 0.7], 0.0, &dp);
            x32 = crate::kernels::dynamics::rk4_step_disturbed(&x32, &uc, &a32, &dp);
            calm = rk4_step(&calm, &uc, &dp);
        }
        assert_agrees_with_plant(&x32, &plant.state, 2e-5);
        // Without the disturbance input the prediction misses the wind by far more.
        let missed = velocity_miss(&calm, &plant.state);
        assert!(
            missed > 0.1,
            "the wind moved the velocity by only {missed} m/s"
        );
    }

    #[test]
    fn quantile_is_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(&mut v, 0.5), 50.0);
        assert_eq!(quantile(&mut v, 0.99), 99.0);
        assert_eq!(quantile(&mut v, 1.0), 100.0);
    }

    #[test]
    fn rk4_error_shrinks_sixteenfold_when_dt_halves() {
        // Over a fixed 1 s, RK4's global error is O(dt⁴); compare against a fine solution.
        let start = {
            let mut s = State::hover_at(Vector3::new(0.0, 0.0, 4.0));
            s.v = Vector3::new(2.0, 0.0, 0.0);
            s.w = Vector3::new(0.0, 0.5, 0.0);
            s
        };
        let u = [14.0, 2.0, -1.5, 1.0];
        let run = |dt: f64| {
            let model = ModelConfig {
                dt_s: dt,
                ..ModelConfig::default()
            };
            let mut plant = Plant::new(model, start);
            for _ in 0..(1.0 / dt).round() as usize {
                plant.step(u);
            }
            let s = plant.state;
            [
                s.p.x, s.p.y, s.p.z, s.q.w, s.q.i, s.q.j, s.q.k, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y,
                s.w.z,
            ]
        };
        let fine = run(0.05 / 64.0);
        let err = |x: [f64; 13]| {
            x.iter()
                .zip(&fine)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        let (e1, e2) = (err(run(0.05)), err(run(0.025)));
        let ratio = e1 / e2;
        assert!(
            (13.0..19.0).contains(&ratio),
            "error ratio {ratio} (e1 {e1:e}, e2 {e2:e})"
        );
    }
}
