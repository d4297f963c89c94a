//! A flight's totals, step by step, and the summary they make.

use super::{FlightSummary, StepRecord};
use crate::config::Scenario;
use nalgebra::Vector3;

/// A flight's running totals, fed one plant step at a time ([`FlightMetrics::observe`])
/// and turned into its [`FlightSummary`] at the end ([`FlightMetrics::finish`]). A user's
/// own loop can keep one to report its flights as [`fly`](super::fly) does.
#[derive(Clone, Debug)]
pub struct FlightMetrics {
    scenario: Scenario,
    zone: f64,
    control_ms: crate::harness::step_times::StepTimes,
    n: usize,
    sum_sq: f64,
    max_err: f64,
    sum_sq_late: f64,
    max_late: f64,
    n_late: usize,
    speed_sum: f64,
    ess_sum: f64,
    max_speed: f64,
    max_accel: f64,
    nonfinite_samples: u64,
    collided_samples: u64,
    kept_nominal_steps: u64,
    safe_action_steps: u64,
    recovery_steps: u64,
    passes: u64,
    warm_start_steps: u64,
    lambda_sum: f64,
    lambda_n: usize,
    rate_change_sum: f64,
    thrust_change_sum: f64,
    previous_command: Option<[f64; 4]>,
    collisions: u64,
    min_clearance: f64,
    clear_sq: f64,
    clear_n: usize,
    limits: Option<crate::harness::limits::LimitViolations>,
    disturbance_norm_sum: f64,
    last_disturbance: [f64; 3],
    last_thrust_efficiency: f64,
}

impl FlightMetrics {
    /// Empty totals for a flight of `scenario` (its period, obstacles and cost's radii).
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            scenario: scenario.clone(),
            zone: scenario.cost.vehicle_radius_m + scenario.cost.obstacle_margin_m + 0.5,
            control_ms: crate::harness::step_times::StepTimes::new(),
            n: 0,
            sum_sq: 0.0,
            max_err: 0.0,
            sum_sq_late: 0.0,
            max_late: 0.0,
            n_late: 0,
            speed_sum: 0.0,
            ess_sum: 0.0,
            max_speed: 0.0,
            max_accel: 0.0,
            nonfinite_samples: 0,
            collided_samples: 0,
            kept_nominal_steps: 0,
            safe_action_steps: 0,
            recovery_steps: 0,
            passes: 0,
            warm_start_steps: 0,
            lambda_sum: 0.0,
            lambda_n: 0,
            rate_change_sum: 0.0,
            thrust_change_sum: 0.0,
            previous_command: None,
            collisions: 0,
            min_clearance: f64::INFINITY,
            clear_sq: 0.0,
            clear_n: 0,
            limits: scenario
                .limits
                .any()
                .then(crate::harness::limits::LimitViolations::default),
            disturbance_norm_sum: 0.0,
            last_disturbance: [0.0; 3],
            last_thrust_efficiency: 1.0,
        }
    }

    /// Adds one plant step: `r` as [`fly`](super::fly) reports it, `command` the controller's output
    /// (before any delay, for the chatter measures) and `v_before` the velocity before the
    /// step (m/s, for the acceleration).
    pub fn observe(&mut self, r: &StepRecord, command: [f64; 4], v_before: Vector3<f64>) {
        let s = &self.scenario;
        let dt = s.model.dt_s;
        let (t, err) = (r.t, r.position_error_m);
        self.control_ms.push(r.control_ms);
        self.sum_sq += err * err;
        self.max_err = self.max_err.max(err);
        self.n += 1;
        // The first loop ends at t = T (or the settle window of a path that does not
        // loop); a small tolerance keeps t = T itself in it.
        if t > s
            .reference
            .open_path_settle_s()
            .unwrap_or(s.reference.period_s)
            + 1e-9
        {
            self.sum_sq_late += err * err;
            self.max_late = self.max_late.max(err);
            self.n_late += 1;
        }
        if !s.obstacles.is_empty() {
            let (p, q) = (r.state.p, r.reference.p);
            let (pv, rv) = (
                [p.x as f32, p.y as f32, p.z as f32],
                [q.x as f32, q.y as f32, q.z as f32],
            );
            let (mut vehicle, mut reference_clear) = (f64::INFINITY, true);
            for o in &s.obstacles {
                let k = o.at(t);
                vehicle = vehicle.min(
                    crate::kernels::obstacles::obstacle_distance(pv, 0.0, &k) as f64
                        - s.cost.vehicle_radius_m,
                );
                reference_clear &=
                    crate::kernels::obstacles::obstacle_distance(rv, 0.0, &k) as f64 > self.zone;
            }
            self.collisions += u64::from(vehicle < 0.0);
            self.min_clearance = self.min_clearance.min(vehicle);
            if reference_clear {
                self.clear_sq += err * err;
                self.clear_n += 1;
            }
        }
        if let Some(l) = &mut self.limits {
            l.observe(&s.limits, &r.state);
        }
        let v = r.state.v;
        self.speed_sum += v.norm();
        self.max_speed = self.max_speed.max(v.norm());
        self.max_accel = self.max_accel.max((v - v_before).norm() / dt);
        let st = &r.stats;
        self.ess_sum += st.effective_sample_size as f64;
        self.nonfinite_samples += st.nonfinite_samples as u64;
        self.collided_samples += st.collided_samples as u64;
        self.kept_nominal_steps += u64::from(st.kept_previous_nominal);
        self.safe_action_steps += u64::from(st.safe_action);
        self.recovery_steps += u64::from(st.recovered);
        self.passes += st.passes as u64;
        self.warm_start_steps += u64::from(st.passes as usize > s.mppi.iterations);
        let a = st.disturbance_m_s2.map(f64::from);
        self.disturbance_norm_sum += (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        self.last_disturbance = a;
        self.last_thrust_efficiency = st.thrust_efficiency as f64;
        if st.temperature.is_finite() {
            self.lambda_sum += st.temperature as f64;
            self.lambda_n += 1;
        }
        if let Some(p) = self.previous_command {
            let u = &command;
            self.thrust_change_sum += (u[0] - p[0]).abs();
            self.rate_change_sum +=
                ((u[1] - p[1]).powi(2) + (u[2] - p[2]).powi(2) + (u[3] - p[3]).powi(2)).sqrt();
        }
        self.previous_command = Some(command);
    }

    /// The summary of the steps observed: `trajectory` names the reference flown, `info`
    /// the backend, `plant_nonfinite_steps` counts the plant's non-finite steps.
    pub fn finish(
        mut self,
        trajectory: String,
        info: &crate::backend::BackendInfo,
        plant_nonfinite_steps: u64,
        diverged: bool,
        wall_time_s: f64,
    ) -> FlightSummary {
        let s = &self.scenario;
        let n = self.n;
        let rms = |s: f64, n: usize| {
            if n > 0 {
                (s / n as f64).sqrt()
            } else {
                f64::NAN
            }
        };
        let flown = n as f64 * s.model.dt_s;
        let min_clearance = self.min_clearance;
        FlightSummary {
            trajectory,
            scenario: s.name.clone(),
            backend: info.kind.name().to_string(),
            adapter: info.adapter.clone(),
            samples: s.mppi.samples,
            horizon: s.horizon_steps(),
            control_period_s: s.model.dt_s,
            look_ahead_s: s.mppi.step_lengths(s.model.dt_s).iter().sum(),
            duration_s: s.duration_s,
            steps: n,
            flown_s: flown,
            rms_position_error_m: rms(self.sum_sq, n),
            max_position_error_m: self.max_err,
            rms_position_error_after_first_loop_m: rms(self.sum_sq_late, self.n_late),
            max_position_error_after_first_loop_m: if self.n_late > 0 {
                self.max_late
            } else {
                f64::NAN
            },
            max_speed_kmh: self.max_speed * 3.6,
            max_acceleration_m_s2: self.max_accel,
            mean_speed_kmh: if n > 0 {
                self.speed_sum / n as f64 * 3.6
            } else {
                0.0
            },
            loops_completed: match s.reference.open_path_settle_s() {
                Some(_) => 0,
                None => ((flown + 1e-9) / s.reference.period_s).floor() as u64,
            },
            settle_s: s.reference.open_path_settle_s(),
            diverged,
            interrupted_at_s: None,
            ms_per_step_median: self.control_ms.quantile(0.5),
            ms_per_step_p99: self.control_ms.quantile(0.99),
            wall_time_s,
            mean_effective_sample_size: if n > 0 { self.ess_sum / n as f64 } else { 0.0 },
            nonfinite_samples: self.nonfinite_samples,
            collided_samples: self.collided_samples,
            zero_weight_samples: self.nonfinite_samples + self.collided_samples,
            kept_nominal_steps: self.kept_nominal_steps,
            safe_action_steps: self.safe_action_steps,
            recovery_steps: self.recovery_steps,
            mean_lambda: if self.lambda_n > 0 {
                self.lambda_sum / self.lambda_n as f64
            } else {
                f64::NAN
            },
            mean_rate_command_change_rad_s: if n > 1 {
                self.rate_change_sum / (n - 1) as f64
            } else {
                0.0
            },
            mean_thrust_change_n: if n > 1 {
                self.thrust_change_sum / (n - 1) as f64
            } else {
                0.0
            },
            plant_nonfinite_steps,
            collisions: self.collisions,
            min_clearance_m: min_clearance.is_finite().then_some(min_clearance),
            rms_position_error_outside_obstacle_zones_m: (self.clear_n > 0)
                .then(|| (self.clear_sq / self.clear_n as f64).sqrt()),
            limit_violations: self.limits,
            seed: s.mppi.seed,
            time_alignment: s.cost.time_alignment,
            weighting: s.mppi.weighting,
            pid_sign: s.pid.sign,
            passes: self.passes,
            warm_start_steps: self.warm_start_steps,
            plant_delay_s: s.disturbance.delay_steps as f64 * s.model.dt_s,
            model_delay_s: s.model.delay_s,
            mean_disturbance_m_s2: (s.observer.enabled && n > 0)
                .then(|| self.disturbance_norm_sum / n as f64),
            last_disturbance_m_s2: s.observer.enabled.then_some(self.last_disturbance),
            last_thrust_efficiency: s.observer.enabled.then_some(self.last_thrust_efficiency),
        }
    }
}
