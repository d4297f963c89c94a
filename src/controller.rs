//! The MPPI controller with the altitude PID: one call per control step.
//!
//! Build it from a [`ControllerConfig`] (model, cost, MPPI, PID), a reference it samples on
//! demand ([`ReferenceSource`]) and a rollout backend; then call [`Controller::step`] once
//! per `model.dt_s` with the measured state and the time, and apply the control it returns.
//! Obstacles can be replaced between steps ([`Controller::set_obstacles`]).

use crate::backend::{BackendInfo, BatchPlan, RolloutBackend, RolloutBatch};
use crate::config::{ConfigError, ControllerConfig, ObstacleConfig, Scenario};
use crate::kernels::dynamics::{clip_control, lagged_thrust};
use crate::kernels::reduce::WeightStats;
use crate::kernels::rollout::RolloutParams;
use crate::pid::AltitudePid;
use crate::reference::{Reference, ReferenceSource};
use crate::state::{ControlF32, State, StateF32};

mod horizon;
mod snapshot;
mod step;

use horizon::HorizonTimes;

use snapshot::SavedBatch;
pub use snapshot::{BatchSnapshot, RolloutTrace};
pub use step::{ControlError, StepOutput, StepStats};

/// MPPI over a rollout backend plus the altitude PID.
pub struct Controller {
    backend: Box<dyn RolloutBackend>,
    vehicle: VehicleControl,
    update: Vec<ControlF32>,
}

/// Everything one vehicle's controller keeps between steps, without the backend: the
/// nominal sequence, the PID, the reference, the obstacles and the sampling counters. A
/// [`Controller`] owns one and a backend; a [`crate::fleet::Fleet`] owns many and shares
/// one backend among them.
pub(crate) struct VehicleControl {
    /// What the configuration fixes about each batch, packed once.
    plan: BatchPlan,
    recovery: bool,
    /// True while the vehicle is lost and the recovery controller flies it (decided by
    /// each step's `prepare`).
    recovering: bool,
    /// `recovering` as the last finished step left it: the lost test's hysteresis.
    recovering_last_step: bool,
    model: crate::config::ModelConfig,
    samples: usize,
    /// Horizon steps N.
    horizon: usize,
    /// When each horizon step starts and ends, for the reference and the shift.
    times: HorizonTimes,
    /// Control steps taken.
    iteration: u64,
    /// Batches run (the noise counter): one per control step unless `mppi.iterations` or
    /// a warm start runs more.
    passes: u64,
    /// `mppi.iterations` and `mppi.warm_start_iterations`.
    mppi: crate::config::MppiConfig,
    /// True when the next step starts the nominal afresh (the first step, or the first
    /// after a recovery) and runs the warm-start passes.
    warm_start: bool,
    /// The commands sent that the vehicle has not applied yet (`model.delay_s`).
    delay: crate::delay::CommandDelay,
    /// The state the step in progress plans from (the measured one predicted over the
    /// commands in flight), and its time.
    planning: State,
    planning_t: f64,
    /// The step's time, refused unless it advances.
    clock: step::StepClock,
    nominal: Vec<ControlF32>,
    /// The nominal being shifted along an unequal schedule.
    shifted: Vec<ControlF32>,
    /// The recovery controller's sequence over the horizon (`mppi.recovery_sample`).
    recovery_sequence: Vec<ControlF32>,
    /// A pass's update with the helper samples weighed in.
    mixed_update: Vec<ControlF32>,
    reference_slice: Vec<StateF32>,
    /// The control applied at the last step.
    previous_control: ControlF32,
    /// The motors' thrust (N, the model's) at the measurement, from the commands applied
    /// through `model.thrust_time_constant_s` (the hover thrust, unused, without a lag).
    motor_thrust: f32,
    /// The motors' thrust at the state the step in progress plans from: `motor_thrust`
    /// carried over the commands in flight.
    planning_motor_thrust: f32,
    pid: AltitudePid,
    /// What the controller tracks, sampled each step over the horizon.
    reference: Box<dyn ReferenceSource>,
    /// The obstacles, each with the time (s) its `position_m` was seen at, and now.
    obstacle_configs: Vec<(ObstacleConfig, f64)>,
    obstacles: Vec<crate::kernels::obstacles::Obstacle>,
    dt: f64,
    /// The measured state of the step in progress, as the kernels read it.
    measured_f32: StateF32,
    /// The measured state of the step in progress, as measured (the observer's input).
    measured_now: StateF32,
    /// The last batch's inputs, kept only while recording is on.
    last_batch: Option<SavedBatch>,
    record: bool,
    /// The disturbance observer, with `observer.enabled`.
    observer: Option<crate::observer::DisturbanceObserver>,
    /// The last finished step's measured state (as the kernels read it), for the observer.
    last_measured: Option<StateF32>,
}

impl VehicleControl {
    /// The state of a controller for `config` tracking `reference`, its nominal at hover
    /// and no obstacles. The configuration is validated first.
    pub(crate) fn from_config(
        config: &ControllerConfig,
        reference: Box<dyn ReferenceSource>,
    ) -> Result<Self, ControlError> {
        config.validate()?;
        let m = &config.mppi;
        let hover = config.model.hover_thrust_n() as f32;
        let horizon = HorizonTimes::new(m, config.model.dt_s);
        let n = horizon.steps();
        Ok(Self {
            plan: BatchPlan::from_config(config),
            recovery: m.recovery,
            recovering: false,
            recovering_last_step: false,
            model: config.model.clone(),
            samples: m.samples,
            horizon: n,
            times: horizon,
            iteration: 0,
            passes: 0,
            mppi: m.clone(),
            warm_start: true,
            delay: crate::delay::CommandDelay::new(
                config.model.delay_s,
                config.model.dt_s,
                [hover, 0.0, 0.0, 0.0],
            ),
            planning: State::hover_at(nalgebra::Vector3::zeros()),
            planning_t: 0.0,
            clock: Default::default(),
            nominal: vec![[hover, 0.0, 0.0, 0.0]; n],
            shifted: Vec::with_capacity(n),
            recovery_sequence: vec![[hover, 0.0, 0.0, 0.0]; n],
            mixed_update: Vec::with_capacity(n),
            reference_slice: vec![[0.0; crate::state::NX]; n + 1],
            previous_control: [hover, 0.0, 0.0, 0.0],
            motor_thrust: hover,
            planning_motor_thrust: hover,
            pid: AltitudePid::new(config.pid.clone(), config.model.dt_s),
            reference,
            last_batch: None,
            obstacle_configs: Vec::new(),
            obstacles: Vec::new(),
            dt: config.model.dt_s,
            measured_f32: [0.0; crate::state::NX],
            record: false,
            observer: config.observer.enabled.then(|| {
                crate::observer::DisturbanceObserver::new(
                    &config.observer,
                    config.model.to_kernel(),
                )
            }),
            last_measured: None,
            measured_now: [0.0; crate::state::NX],
        })
    }

    /// The state for `scenario`: its reference for the whole flight and its obstacles.
    pub(crate) fn for_scenario(scenario: &Scenario) -> Result<Self, ControlError> {
        scenario.validate()?;
        let reference = Reference::for_flight(
            &scenario.reference,
            scenario.duration_s,
            scenario.model.dt_s,
            scenario.mppi.look_ahead_periods(scenario.model.dt_s),
        );
        let mut v = Self::from_config(&scenario.controller_config(), Box::new(reference))?;
        v.set_obstacles(&scenario.obstacles, 0.0)?;
        Ok(v)
    }

    pub(crate) fn set_reference(&mut self, reference: Box<dyn ReferenceSource>) {
        self.reference = reference;
    }

    pub(crate) fn reference(&self) -> &dyn ReferenceSource {
        self.reference.as_ref()
    }

    pub(crate) fn set_obstacles(
        &mut self,
        obstacles: &[ObstacleConfig],
        seen_at_s: f64,
    ) -> Result<(), ConfigError> {
        crate::config::validate_obstacles(obstacles)?;
        if !seen_at_s.is_finite() {
            return Err(ConfigError {
                field: "seen_at_s".to_string(),
                reason: format!("must be finite (got {seen_at_s})"),
            });
        }
        self.obstacle_configs = obstacles.iter().map(|o| (o.clone(), seen_at_s)).collect();
        self.obstacles = obstacles.iter().map(|o| o.at(0.0)).collect();
        Ok(())
    }

    pub(crate) fn obstacles(&self) -> &[crate::kernels::obstacles::Obstacle] {
        &self.obstacles
    }

    pub(crate) fn dt_s(&self) -> f64 {
        self.dt
    }

    pub(crate) fn horizon(&self) -> usize {
        self.horizon
    }

    pub(crate) fn nominal(&self) -> &[ControlF32] {
        &self.nominal
    }

    pub(crate) fn iteration(&self) -> u64 {
        self.iteration
    }

    /// The packed sampling parameters of the next batch.
    pub(crate) fn rollout_params(&self) -> RolloutParams {
        RolloutParams {
            motor_thrust: self.planning_motor_thrust,
            ..self
                .plan
                .rollout
                .at_step(self.passes, self.previous_control)
        }
    }

    /// The commands sent that the vehicle has not applied yet, oldest first.
    pub(crate) fn commands_in_flight(&self) -> &crate::delay::CommandDelay {
        &self.delay
    }

    /// Checks the inputs of a step and samples what its batch reads: the state predicted
    /// over the commands in flight ([`crate::delay`]), and the reference over the horizon
    /// and the obstacles' positions from the time that state is at (`t_s` plus the
    /// delay). Decides whether the vehicle is lost.
    pub(crate) fn prepare(&mut self, measured: &State, t_s: f64) -> Result<(), ControlError> {
        if !measured.is_finite() {
            return Err(ControlError::NonFiniteState(*measured));
        }
        let measured = measured.with_unit_quaternion()?;
        if !t_s.is_finite() {
            return Err(ControlError::NonFiniteTime(t_s));
        }
        self.clock.start(t_s)?;
        let now = measured.to_f32();
        let applied = self.applied_control_for_observer();
        // The model's thrust over the last period, the plant's command times the thrust
        // efficiency it was divided by.
        let commanded = applied[0] * self.thrust_efficiency() as f32;
        if let (Some(o), Some(last)) = (&mut self.observer, &self.last_measured) {
            o.update_lagged(last, &applied, self.motor_thrust, &now);
        }
        let lag = self.plan.dynamics.thrust_decay_half;
        if lag > 0.0 {
            self.motor_thrust = lagged_thrust(self.motor_thrust, commanded, lag * lag);
        }
        self.measured_now = now;
        if self.delay.is_none() {
            self.measured_f32 = now;
            self.planning = measured;
            self.planning_t = t_s;
            self.planning_motor_thrust = self.motor_thrust;
        } else {
            (self.measured_f32, self.planning_motor_thrust) = self.delay.predict(
                &now,
                &self.plan.dynamics,
                &self.disturbance_estimate(),
                self.thrust_efficiency() as f32,
                self.motor_thrust,
            );
            self.planning = State::from_f32(&self.measured_f32);
            self.planning_t = t_s + self.delay.delay_s();
        }
        let t = self.planning_t;
        self.times
            .sample_reference(self.reference.as_ref(), t, &mut self.reference_slice);
        for (o, (c, seen)) in self.obstacles.iter_mut().zip(&self.obstacle_configs) {
            *o = c.at(t - seen);
        }
        // A vehicle far off its path or nearly inverted is flown back by the recovery
        // controller: there, a few hundred rollouts can keep choosing worse.
        let target = self.reference.state_at(t);
        self.recovering = self.recovery
            && crate::recovery::is_lost(&self.planning, &target, self.recovering_last_step);
        Ok(())
    }

    /// The batches the step [`VehicleControl::prepare`] began runs: the warm-start passes
    /// on the first step and after a recovery, one while the recovery controller flies
    /// (its batch only tells whether the update is usable), `mppi.iterations` otherwise.
    pub(crate) fn passes_this_step(&self) -> usize {
        if self.recovering {
            1
        } else {
            self.mppi.passes(self.warm_start)
        }
    }

    /// The batch of the step [`VehicleControl::prepare`] began, for its next pass.
    pub(crate) fn batch(&self) -> RolloutBatch<'_> {
        self.plan
            .batch(
                &self.measured_f32,
                &self.nominal,
                &self.reference_slice,
                &self.obstacles,
                self.passes,
                self.previous_control,
            )
            .with_disturbance(self.disturbance_estimate())
            .with_motor_thrust(self.planning_motor_thrust)
    }

    /// The disturbance observer's estimate (m/s², world frame); zero without one.
    pub(crate) fn disturbance_estimate(&self) -> [f32; 3] {
        self.observer.as_ref().map_or([0.0; 3], |o| o.estimate())
    }

    /// The observer's estimate of the plant's thrust per newton of the model's; 1 without
    /// an observer.
    pub(crate) fn thrust_efficiency(&self) -> f64 {
        self.observer
            .as_ref()
            .map_or(1.0, |o| o.thrust_efficiency())
    }

    /// The command `u` the model asks for, as the plant should get it: with the observer,
    /// its thrust divided by the observed thrust efficiency, so that the plant's thrust is
    /// the model's (a heavier plant gets more).
    fn for_the_plant(&self, u: ControlF32) -> ControlF32 {
        match &self.observer {
            Some(o) => [
                (u[0] as f64 / o.thrust_efficiency()) as f32,
                u[1],
                u[2],
                u[3],
            ],
            None => u,
        }
    }

    /// The control the plant flew over the last control period, which the observer
    /// compares the measured motion against: the command returned `model.delay_s` before
    /// it (the last one without a delay).
    fn applied_control_for_observer(&self) -> ControlF32 {
        self.delay.applied_last_step()
    }

    /// True when a pass's update cannot be used: every rollout non-finite or colliding, or
    /// a non-finite update.
    fn unusable(&self, weights: &WeightStats, update: &[ControlF32]) -> bool {
        weights.all_nonfinite(self.samples) || update.iter().flatten().any(|v| !v.is_finite())
    }

    /// Adds a pass's update to the nominal, when it is usable, after weighing in the
    /// helper samples (`mppi.nominal_sample`, `mppi.recovery_sample`; [`crate::helpers`]).
    /// Returns whether it was unusable and the statistics with the helpers counted.
    fn apply_update(
        &mut self,
        weights: &WeightStats,
        update: &[ControlF32],
    ) -> (bool, WeightStats) {
        let mut weights = *weights;
        let mut unusable = self.unusable(&weights, update);
        let update = if self.mppi.nominal_sample || self.mppi.recovery_sample {
            let helped = self.weigh_in_helpers(&mut weights, update);
            unusable =
                !helped && unusable || self.mixed_update.iter().flatten().any(|v| !v.is_finite());
            &self.mixed_update
        } else {
            update
        };
        if !unusable {
            for (u, du) in self.nominal.iter_mut().zip(update) {
                for c in 0..4 {
                    u[c] += du[c];
                }
            }
        }
        (unusable, weights)
    }

    /// The pass's update with the helper samples weighed in, into `mixed_update`; true
    /// when any helper had a finite cost.
    fn weigh_in_helpers(&mut self, weights: &mut WeightStats, update: &[ControlF32]) -> bool {
        // Out of `self` while the pass's batch borrows it, and back after.
        let mut mixed = std::mem::take(&mut self.mixed_update);
        let mut recovery = std::mem::take(&mut self.recovery_sequence);
        mixed.clear();
        mixed.extend_from_slice(update);
        let batch = self.batch();
        let mut helpers: Vec<(&[ControlF32], f32)> = Vec::with_capacity(2);
        if self.mppi.nominal_sample {
            helpers.push((
                batch.nominal,
                crate::helpers::sequence_cost(&batch, batch.nominal),
            ));
        }
        if self.mppi.recovery_sample {
            crate::helpers::recovery_policy(
                batch.state,
                batch.reference,
                &batch.knots,
                self.previous_control[0],
                &batch.disturbance_m_s2,
                &self.model,
                &batch.dynamics,
                &mut recovery,
            );
            helpers.push((&recovery, crate::helpers::sequence_cost(&batch, &recovery)));
        }
        let helped = crate::helpers::weigh_in(&helpers, batch.nominal, weights, &mut mixed);
        drop(helpers);
        self.mixed_update = mixed;
        self.recovery_sequence = recovery;
        helped
    }

    /// Ends a pass of the step [`VehicleControl::prepare`] began that is not its last:
    /// the nominal takes the update and the next pass samples around it.
    pub(crate) fn absorb(&mut self, weights: &WeightStats, update: &[ControlF32]) {
        let _ = self.apply_update(weights, update);
        self.passes += 1;
    }

    /// Ends the step [`VehicleControl::prepare`] began, from its last pass's weighting
    /// statistics and `update` (`Σ_k w_k δu_k` per horizon step): the nominal's update or
    /// the recovery, the PID, the clip and the shift. `passes` is how many ran.
    pub(crate) fn finish(
        &mut self,
        weights: &WeightStats,
        update: &[ControlF32],
        passes: usize,
    ) -> StepOutput {
        self.save_batch();
        self.clock.finish();
        let (t_s, measured) = (self.planning_t, self.planning);
        let target = self.reference.state_at(t_s);
        let (unusable, weights) = self.apply_update(weights, update);
        let weights = &weights;
        let recovered = (unusable || self.recovering) && self.recovery;
        let kept = unusable && !self.recovery;
        let pid_thrust = self.pid.update(target.p.z, measured.p.z);
        let mut u = if recovered {
            let ahead = self.reference.state_at(t_s + self.dt);
            let mut accel = (ahead.v - target.v) / self.dt;
            // The observed disturbance pushes as well: command what is left.
            let [ax, ay, az] = self.disturbance_estimate().map(|a| a as f64);
            accel -= nalgebra::Vector3::new(ax, ay, az);
            let r = crate::recovery::recovery_control(&measured, &target, &accel, &self.model);
            let r = [r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32];
            // Restart the nominal from the recovery command, so the next step samples
            // around a sane control instead of the one that failed.
            self.nominal.fill(r);
            clip_control(
                &self.for_the_plant(r),
                self.previous_control[0],
                &self.plan.dynamics,
            )
        } else {
            let mut u0 = self.nominal[0];
            u0[0] += pid_thrust as f32;
            clip_control(
                &self.for_the_plant(u0),
                self.previous_control[0],
                &self.plan.dynamics,
            )
        };
        let safe_action = u.iter().any(|v| !v.is_finite());
        if safe_action {
            u = [self.plan.cost.hover[0], 0.0, 0.0, 0.0];
        }
        self.previous_control = u;
        self.delay.send(u);
        self.warm_start = recovered;
        self.recovering_last_step = self.recovering;
        if self.observer.is_some() {
            self.last_measured = Some(self.measured_now);
        }
        self.times.shift(&mut self.nominal, &mut self.shifted);
        self.iteration += 1;
        self.passes += 1;
        StepOutput {
            control: [u[0] as f64, u[1] as f64, u[2] as f64, u[3] as f64],
            pid_thrust,
            stats: StepStats {
                min_cost: weights.min_cost,
                effective_sample_size: weights.effective_sample_size,
                nonfinite_samples: weights.nonfinite_samples - weights.collided_samples,
                collided_samples: weights.collided_samples,
                kept_previous_nominal: kept,
                recovered,
                temperature: weights.temperature,
                safe_action,
                passes: passes as u32,
                disturbance_m_s2: self.disturbance_estimate(),
                thrust_efficiency: self.thrust_efficiency() as f32,
            },
        }
    }
}

impl Controller {
    /// A controller for `config` tracking `reference`, its rollouts on `backend`, its
    /// nominal sequence at hover and no obstacles. The configuration is validated first;
    /// the error names the bad field.
    pub fn from_config(
        config: &ControllerConfig,
        reference: impl ReferenceSource + 'static,
        backend: Box<dyn RolloutBackend>,
    ) -> Result<Self, ControlError> {
        let vehicle = VehicleControl::from_config(config, Box::new(reference))?;
        Ok(Self::with_vehicle(vehicle, backend))
    }

    fn with_vehicle(vehicle: VehicleControl, backend: Box<dyn RolloutBackend>) -> Self {
        Self {
            update: vec![[0.0; 4]; vehicle.horizon],
            vehicle,
            backend,
        }
    }

    /// The harness's constructor: a controller for `scenario` on `backend`, tracking the
    /// scenario's reference for its whole flight ([`Reference::for_flight`]) with the
    /// scenario's obstacles. Validates the whole scenario.
    pub fn new(
        scenario: &Scenario,
        backend: Box<dyn RolloutBackend>,
    ) -> Result<Self, ControlError> {
        let vehicle = VehicleControl::for_scenario(scenario)?;
        Ok(Self::with_vehicle(vehicle, backend))
    }

    /// Replaces the reference the controller tracks (from the next step on).
    pub fn set_reference(&mut self, reference: impl ReferenceSource + 'static) {
        self.vehicle.set_reference(Box::new(reference));
    }

    /// The reference the controller tracks.
    pub fn reference(&self) -> &dyn ReferenceSource {
        self.vehicle.reference()
    }

    /// Replaces the obstacles the rollouts avoid, from the next step on: a sensor's latest
    /// view between two steps. Each obstacle's `position_m` is where it was at `seen_at_s`
    /// (s, the clock of [`Controller::step`]); it moves on at `velocity_m_s`. Validated
    /// as in a scenario file (at most 64, finite positions and velocities, positive
    /// radius, a cylinder's positive height); on an error the previous obstacles stay.
    pub fn set_obstacles(
        &mut self,
        obstacles: &[ObstacleConfig],
        seen_at_s: f64,
    ) -> Result<(), ConfigError> {
        self.vehicle.set_obstacles(obstacles, seen_at_s)
    }

    /// The obstacles the rollouts avoid, as the kernels read them at the last step.
    pub fn obstacles(&self) -> &[crate::kernels::obstacles::Obstacle] {
        self.vehicle.obstacles()
    }

    /// The control period (s): call [`Controller::step`] this often.
    pub fn dt_s(&self) -> f64 {
        self.vehicle.dt_s()
    }

    /// The disturbance observer's current estimate of the unmodelled acceleration (m/s²,
    /// world frame), which the next step's rollouts add to their dynamics; zero with
    /// `observer.enabled` off.
    pub fn disturbance_estimate(&self) -> [f32; 3] {
        self.vehicle.disturbance_estimate()
    }

    /// The disturbance observer's current estimate of the thrust the plant gives per
    /// newton the model expects, by which the thrust command is divided; 1 with
    /// `observer.enabled` off.
    pub fn thrust_efficiency(&self) -> f64 {
        self.vehicle.thrust_efficiency()
    }

    /// Hands the backend back (its device and buffers stay built for reuse).
    pub fn into_backend(self) -> Box<dyn RolloutBackend> {
        self.backend
    }

    /// Device time of the last step's rollouts and reduction (ms), where the backend
    /// measures it (timestamp queries on the GPU).
    pub fn last_kernel_ms(&self) -> Option<f64> {
        self.backend.last_kernel_ms()
    }

    /// Device time of each compute pass of the last step (stage name, ms), where the
    /// backend measures it (timestamp queries on the GPU); `None` elsewhere.
    pub fn last_pass_ms(&self) -> Option<Vec<(&'static str, f64)>> {
        self.backend.last_pass_ms()
    }

    /// What the rollouts run on.
    pub fn backend_info(&self) -> &BackendInfo {
        self.backend.info()
    }

    /// The nominal control sequence (N steps).
    pub fn nominal(&self) -> &[ControlF32] {
        self.vehicle.nominal()
    }

    /// Control steps taken so far.
    pub fn iteration(&self) -> u64 {
        self.vehicle.iteration()
    }

    /// One control step from the `measured` state at time `t_s` (s, the reference's clock).
    ///
    /// The state must be finite and its quaternion's norm within
    /// [`crate::state::QUATERNION_NORM_TOLERANCE`] of 1 (it is normalised); otherwise the
    /// error says which, and no step is taken.
    ///
    /// Predicts the state over the commands in flight (with `model.delay_s` > 0; the
    /// measured state itself otherwise), asks the reference for the horizon from the time
    /// that state is at, `t, t + dt, …`, runs K rollouts and updates the nominal with the
    /// weighted noise (as many times as the step's passes: `mppi.iterations`, or
    /// `mppi.warm_start_iterations` on the first step and after a recovery), adds the
    /// altitude PID to the first control's thrust, clips, and shifts the nominal by one
    /// step: call it once per [`Controller::dt_s`]. On a backend error in a later pass the
    /// nominal keeps the earlier passes' updates.
    pub fn step(&mut self, measured: &State, t_s: f64) -> Result<StepOutput, ControlError> {
        self.vehicle.prepare(measured, t_s)?;
        let passes = self.vehicle.passes_this_step();
        for _ in 1..passes {
            let weights = self
                .backend
                .run_batch(&self.vehicle.batch(), &mut self.update)?;
            self.vehicle.absorb(&weights, &self.update);
        }
        let weights = self
            .backend
            .run_batch(&self.vehicle.batch(), &mut self.update)?;
        Ok(self.vehicle.finish(&weights, &self.update, passes))
    }

    /// [`Self::step`] awaiting the backend instead of blocking on it: what a browser needs,
    /// whose GPU returns results only while the page's event loop runs. The same command,
    /// bit for bit; on the CPU backend it never waits.
    pub async fn step_async(
        &mut self,
        measured: &State,
        t_s: f64,
    ) -> Result<StepOutput, ControlError> {
        self.vehicle.prepare(measured, t_s)?;
        let passes = self.vehicle.passes_this_step();
        for _ in 1..passes {
            let batch = self.vehicle.batch();
            let weights = self
                .backend
                .run_batch_async(&batch, &mut self.update)
                .await?;
            self.vehicle.absorb(&weights, &self.update);
        }
        let batch = self.vehicle.batch();
        let weights = self
            .backend
            .run_batch_async(&batch, &mut self.update)
            .await?;
        Ok(self.vehicle.finish(&weights, &self.update, passes))
    }

    /// The state the last step planned from and the time it is at: the measured state
    /// predicted over the commands in flight, `model.delay_s` after the measurement (the
    /// measured state and its time without a delay).
    pub fn planning_state(&self) -> (State, f64) {
        (self.vehicle.planning, self.vehicle.planning_t)
    }

    /// The commands sent that the vehicle has not applied yet (`model.delay_s`), oldest
    /// first; empty without a delay.
    pub fn commands_in_flight(&self) -> Vec<ControlF32> {
        self.vehicle
            .commands_in_flight()
            .in_flight()
            .copied()
            .collect()
    }

    /// The packed sampling parameters of the next batch.
    pub fn rollout_params(&self) -> RolloutParams {
        self.vehicle.rollout_params()
    }
}
