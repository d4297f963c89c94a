//! The disturbance observer: an estimate of the acceleration the model misses (wind, mass
//! and drag error), from what each step's measured state shows against the model's
//! prediction, for the rollouts to add to their dynamics.
//!
//! At every step after the first it predicts the velocity from the previous measured state
//! and the control applied over the interval with the rollouts' own model
//! (`kernels::dynamics::rk4_step_disturbed`, under the estimate so far), so
//! `estimate + (v_measured − v_predicted)/dt` is one raw, unbiased but noisy sample of the
//! unmodelled acceleration. Measured velocities carry sensor noise, which that difference
//! divided by dt turns into a white noise of √2·σ_v/dt (2.8 m/s² at the CLI's
//! `--sensor-noise 0.02`); the samples are therefore low-passed by two first-order stages
//! of half the time constant each (a critically damped second-order filter), whose
//! response falls off as 1/ω² where the differenced noise rises as ω, so the noise left
//! shrinks far faster with the time constant than one stage's would. The estimate is
//! clamped to a largest norm, so a wild measurement cannot throw the rollouts far.

use crate::config::ObserverConfig;
use crate::kernels::dynamics::{rk4_step_lagged, DynamicsParams};
use crate::state::{ControlF32, StateF32, V};

/// The disturbance observer of one vehicle (see the module documentation).
#[derive(Clone, Debug)]
pub struct DisturbanceObserver {
    dynamics: DynamicsParams,
    /// Gain of each filter stage per step, `1 − exp(−dt / (τ/2))`.
    gain: f64,
    max_norm: f64,
    /// The first stage's outputs: the acceleration across the thrust axis (m/s², world
    /// frame) and the thrust efficiency.
    stage1: [f64; 4],
    /// The second stage's: the estimate across the thrust axis (m/s², world frame,
    /// clamped) and the thrust efficiency (clamped).
    estimate: [f64; 4],
}

impl DisturbanceObserver {
    /// An observer with `config`'s filter and clamp predicting with `dynamics` (the
    /// rollouts' model; its `dt` is the control period), its estimate zero and its thrust
    /// efficiency 1.
    pub fn new(config: &ObserverConfig, dynamics: DynamicsParams) -> Self {
        let stage_tau = 0.5 * config.time_constant_s;
        Self {
            gain: 1.0 - (-(dynamics.dt as f64) / stage_tau).exp(),
            max_norm: config.max_accel_m_s2,
            dynamics,
            stage1: [0.0, 0.0, 0.0, 1.0],
            estimate: [0.0, 0.0, 0.0, 1.0],
        }
    }

    /// The current estimate of the unmodelled acceleration across the thrust axis (m/s²,
    /// world frame), as the rollouts read it.
    pub fn estimate(&self) -> [f32; 3] {
        [
            self.estimate[0] as f32,
            self.estimate[1] as f32,
            self.estimate[2] as f32,
        ]
    }

    /// The thrust the plant gives per newton the model expects, as estimated: below 1 for
    /// a plant heavier than the model. The controller divides its thrust command by it.
    pub fn thrust_efficiency(&self) -> f64 {
        self.estimate[3]
    }

    /// Learns from one control period: the state measured at its start, the control
    /// applied to the plant over it (clipped, as the plant applies it) and the state
    /// measured at its end. A non-finite sample is skipped. Without a thrust lag in the
    /// model; with one, [`DisturbanceObserver::update_lagged`].
    pub fn update(&mut self, previous: &StateF32, applied: &ControlF32, current: &StateF32) {
        let motor = applied[0] * self.thrust_efficiency() as f32;
        self.update_lagged(previous, applied, motor, current);
    }

    /// [`DisturbanceObserver::update`] when the model's thrust lags its command
    /// (`model.thrust_time_constant_s`): `motor_thrust` is the motors' thrust (N, the
    /// model's) at the period's start, from which the prediction's thrust follows the
    /// command. Without a lag in the model it is not read.
    pub fn update_lagged(
        &mut self,
        previous: &StateF32,
        applied: &ControlF32,
        motor_thrust: f32,
        current: &StateF32,
    ) {
        let a = self.estimate();
        // The model at the thrust the plant gave as estimated, so the velocity's miss is
        // what the estimate still lacks.
        let efficiency = self.thrust_efficiency() as f32;
        let modelled = [applied[0] * efficiency, applied[1], applied[2], applied[3]];
        let mut motor = motor_thrust;
        let predicted = rk4_step_lagged(previous, &modelled, &mut motor, Some(&a), &self.dynamics);
        let dt = self.dynamics.dt as f64;
        let miss: [f64; 3] =
            core::array::from_fn(|i| (current[V + i] as f64 - predicted[V + i] as f64) / dt);
        let thrust_accel = applied[0] as f64 / self.dynamics.mass as f64;
        if miss.iter().any(|r| !r.is_finite()) || thrust_accel.is_nan() || thrust_accel <= 0.0 {
            return;
        }
        // Along the thrust axis the miss is a thrust error (mass error, mostly), which
        // scales with the thrust; across it, an acceleration (wind drag, mostly).
        let b3 = body_z(previous);
        let along = miss[0] * b3[0] + miss[1] * b3[1] + miss[2] * b3[2];
        let raw = [
            self.estimate[0] + miss[0] - along * b3[0],
            self.estimate[1] + miss[1] - along * b3[1],
            self.estimate[2] + miss[2] - along * b3[2],
            self.estimate[3] + along / thrust_accel,
        ];
        for ((first, second), raw) in self.stage1.iter_mut().zip(&mut self.estimate).zip(raw) {
            *first += self.gain * (raw - *first);
            *second += self.gain * (*first - *second);
        }
        let norm = (0..3)
            .map(|i| self.estimate[i] * self.estimate[i])
            .sum::<f64>()
            .sqrt();
        if norm > self.max_norm {
            let s = self.max_norm / norm;
            for i in 0..3 {
                self.estimate[i] *= s;
                self.stage1[i] *= s;
            }
        }
        // The same bound on the thrust error at hover: |1 − efficiency|·g ≤ the largest norm.
        let spread = (self.max_norm / self.dynamics.gravity as f64).min(0.9);
        self.estimate[3] = self.estimate[3].clamp(1.0 - spread, 1.0 + spread);
        self.stage1[3] = self.stage1[3].clamp(1.0 - spread, 1.0 + spread);
    }
}

/// The body z axis (the thrust's direction) of `x` in the world frame.
fn body_z(x: &StateF32) -> [f64; 3] {
    let q = [x[3] as f64, x[4] as f64, x[5] as f64, x[6] as f64];
    let (w, i, j, k) = (q[0], q[1], q[2], q[3]);
    [
        2.0 * (i * k + w * j),
        2.0 * (j * k - w * i),
        1.0 - 2.0 * (i * i + j * j),
    ]
}
