//! Run configuration as plain data: every field public, documented with its meaning, unit
//! and default, and checked by `validate()`, which names the offending field.
//!
//! Defaults are the paper's model and its circle preset; `crate::presets` builds the others
//! from them and checks that its circle is these defaults.

use crate::kernels::cost::{CostParams, MAX_PROGRESS_LEVELS};
use crate::kernels::dynamics::DynamicsParams;
use crate::kernels::reduce::Weighting;
use crate::kernels::rollout::RolloutParams;
use crate::state::ControlF32;
use serde::{Deserialize, Serialize};

/// Largest magnitude accepted for values the f32 kernels use (σ, λ): well inside f32's
/// range, so squares and sums stay finite.
pub const MAX_KERNEL_VALUE: f64 = 1e6;

/// Longest horizon a controller accepts (steps): the kernels' fixed-size buffers.
pub use crate::kernels::MAX_HORIZON;
/// Most samples a controller accepts (the CPU backend's memory is 8 bytes per sample).
pub const MAX_SAMPLES: usize = 1 << 26;

/// Most plant steps one flight takes: 50,000 s (13.9 h) at the paper's 0.05 s. A
/// flight's memory grows with its length only through its reference, which is tabled for
/// the whole flight (156 bytes a step, so at most 156 MB); the log streams to its file
/// and what the figures and the summary keep is bounded.
pub const MAX_FLIGHT_STEPS: usize = 1_000_000;

/// `x` (a whole number) as digits, or in exponent form when it has more than 15.
fn whole(x: f64) -> String {
    if x < 1e15 {
        format!("{x:.0}")
    } else {
        format!("{x:e}")
    }
}

/// Why a flight of `duration_s` seconds at a control period of `dt_s` cannot be flown
/// (more than [`MAX_FLIGHT_STEPS`]), worded to follow the duration's name and value:
/// `is 20000000000 steps at dt 0.05 s; at most 1000000 steps (50000 s) can be flown`.
/// `None` when it can. Callers check this before anything is sized by the flight.
pub fn flight_too_long(duration_s: f64, dt_s: f64) -> Option<String> {
    let steps = (duration_s / dt_s).round();
    (steps > MAX_FLIGHT_STEPS as f64).then(|| {
        format!(
            "is {} steps at dt {dt_s} s; at most {MAX_FLIGHT_STEPS} steps ({} s) can be flown",
            whole(steps),
            MAX_FLIGHT_STEPS as f64 * dt_s
        )
    })
}

/// A configuration value that is out of range; names the field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field} {reason}")]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `mppi.samples`.
    pub field: String,
    /// What is wrong with it, including the value given.
    pub reason: String,
}

fn bad(field: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError {
        field: field.to_string(),
        reason: reason.into(),
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(
            field,
            format!("must be a positive finite number (got {v})"),
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(
            field,
            format!("must be a non-negative finite number (got {v})"),
        ))
    }
}

fn finite(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(bad(field, format!("must be finite (got {v})")))
    }
}

/// The shape of a reference path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// (s cos ω₀t, s sin ω₀t, h).
    Circle,
    /// (s sin ω₀t, ½ s sin 2ω₀t, h).
    #[cfg_attr(feature = "cli", value(name = "figure8"))]
    Figure8,
    /// (s cos ω₀t, s sin ω₀t, h + 0.3 s sin ω₀t).
    TiltedCircle,
    /// A straight line from (−s, 0, h) to (s, 0, h) flown once in one period, then held at
    /// its end (for obstacle courses between two waypoints).
    Line,
}

impl Shape {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Circle => "circle",
            Shape::Figure8 => "figure8",
            Shape::TiltedCircle => "tilted-circle",
            Shape::Line => "line",
        }
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which backend to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware GPU when there is one, else the native CPU backend.
    Auto,
    /// The native CPU backend.
    Cpu,
    /// The WGSL backend on the best adapter of any type.
    Gpu,
}

/// The quadrotor model, shared by the plant and the rollouts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Mass (kg). Default 1.21.
    pub mass_kg: f64,
    /// Linear drag coefficient c_v (N·s/m); the drag acceleration is −(c_v/m)·v. Default 0.1.
    pub linear_drag: f64,
    /// Time constant τ_ω of the first-order body-rate response (s). Default 0.1.
    pub rate_time_constant_s: f64,
    /// Body-rate damping c_ω (1/s). Default 0.15.
    pub rate_damping: f64,
    /// Least thrust (N). Default 0.3.
    pub thrust_min_n: f64,
    /// Most thrust (N). Default 19.0.
    pub thrust_max_n: f64,
    /// Limit on each commanded body rate (rad/s). Default 5.0.
    pub rate_command_limit_rad_s: f64,
    /// Speed norm limit (m/s), applied after each step. Default 30.
    pub max_speed_m_s: f64,
    /// Body-rate norm limit (rad/s), applied after each step. Default 8.
    pub max_rate_rad_s: f64,
    /// Thrust-rate limit (N/s); 0 turns it off. Default 0 (the paper declares 50 N/s but
    /// its code leaves it off).
    pub max_thrust_rate_n_s: f64,
    /// Control and integration step (s). Default 0.05 (20 Hz).
    pub dt_s: f64,
    /// Gravity's magnitude (m/s²). Default 9.81.
    pub gravity_m_s2: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            mass_kg: 1.21,
            linear_drag: 0.1,
            rate_time_constant_s: 0.1,
            rate_damping: 0.15,
            thrust_min_n: 0.3,
            thrust_max_n: 19.0,
            rate_command_limit_rad_s: 5.0,
            max_speed_m_s: 30.0,
            max_rate_rad_s: 8.0,
            max_thrust_rate_n_s: 0.0,
            dt_s: 0.05,
            gravity_m_s2: crate::state::G,
        }
    }
}

impl ModelConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("model.mass_kg", self.mass_kg)?;
        non_negative("model.linear_drag", self.linear_drag)?;
        positive("model.rate_time_constant_s", self.rate_time_constant_s)?;
        non_negative("model.rate_damping", self.rate_damping)?;
        non_negative("model.thrust_min_n", self.thrust_min_n)?;
        positive("model.thrust_max_n", self.thrust_max_n)?;
        if self.thrust_max_n <= self.thrust_min_n {
            return Err(bad(
                "model.thrust_max_n",
                format!(
                    "must exceed model.thrust_min_n ({} <= {})",
                    self.thrust_max_n, self.thrust_min_n
                ),
            ));
        }
        positive(
            "model.rate_command_limit_rad_s",
            self.rate_command_limit_rad_s,
        )?;
        positive("model.max_speed_m_s", self.max_speed_m_s)?;
        positive("model.max_rate_rad_s", self.max_rate_rad_s)?;
        non_negative("model.max_thrust_rate_n_s", self.max_thrust_rate_n_s)?;
        positive("model.dt_s", self.dt_s)?;
        if self.dt_s > self.rate_time_constant_s {
            return Err(bad(
                "model.dt_s",
                format!(
                    "must be at most model.rate_time_constant_s = {} s, or one RK4 step \
                     overshoots the body-rate response (got {})",
                    self.rate_time_constant_s, self.dt_s
                ),
            ));
        }
        non_negative("model.gravity_m_s2", self.gravity_m_s2)?;
        Ok(())
    }

    /// The hover thrust m·g (N).
    pub fn hover_thrust_n(&self) -> f64 {
        self.mass_kg * self.gravity_m_s2
    }

    /// The model as the f32 kernels read it.
    pub fn to_kernel(&self) -> DynamicsParams {
        DynamicsParams {
            mass: self.mass_kg as f32,
            linear_drag: self.linear_drag as f32,
            rate_time_constant: self.rate_time_constant_s as f32,
            rate_damping: self.rate_damping as f32,
            thrust_min: self.thrust_min_n as f32,
            thrust_max: self.thrust_max_n as f32,
            rate_command_limit: self.rate_command_limit_rad_s as f32,
            max_speed: self.max_speed_m_s as f32,
            max_rate: self.max_rate_rad_s as f32,
            max_thrust_rate: self.max_thrust_rate_n_s as f32,
            dt: self.dt_s as f32,
            gravity: self.gravity_m_s2 as f32,
        }
    }
}

/// Which reference sample a rollout state is costed against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeAlignment {
    /// The state reached after step j (time t + (j+1)·dt) against the reference at the same
    /// time. Ours, and the default.
    Aligned,
    /// The paper code's pairing: that state against the reference at t + j·dt, a one-step
    /// lag that makes the vehicle trail the reference.
    Lagged,
}

/// The MPPI cost (see `kernels::cost`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostConfig {
    /// Position weight c_p (per m²). Circle: 250.
    pub position_weight: f64,
    /// Attitude weight c_q, on the rotation angle divided by π. Circle: 10.
    pub attitude_weight: f64,
    /// Velocity weight c_v (per (m/s)²). Circle: 25.
    pub velocity_weight: f64,
    /// Body-rate weight c_ω (per (rad/s)²). Circle: 4.
    pub rate_weight: f64,
    /// Diagonal of R on `u − u_hover` (thrust, ωx, ωy, ωz). Circle: .003 .04 .04 .08.
    pub control_weight: [f64; 4],
    /// Diagonal of R_Δ on the control change between steps. Circle: .008 .08 .08 .15.
    pub smoothness_weight: [f64; 4],
    /// Multiplier on the last step's tracking and control cost. Circle: 2.
    pub terminal_multiplier: f64,
    /// Multiplier of R_Δ on the first control's change from the control applied last: 0
    /// leaves the first control free (the paper's, default), so each step's fresh noise
    /// average reaches the plant unfiltered; 1 costs that change like any later step's.
    pub first_step_smoothness: f64,
    /// Progressive-reward thresholds (m), tightest first, at most 8. Circle: .2 .5 1 1.5 2.
    pub progress_thresholds_m: Vec<f64>,
    /// Bonus subtracted for the first threshold the position error is under. Circle:
    /// 100 50 25 10 5.
    pub progress_bonuses: Vec<f64>,
    /// Heading-reward weight. Circle: 15.
    pub heading_weight: f64,
    /// Time-weight decay: step j's tracking and control cost is weighted exp(−decay·j).
    /// Circle and Figure-8: 0.05; Tilted circle: 0 (uniform).
    pub time_decay: f64,
    /// Least value of a stage cost. Default 0.1.
    pub stage_floor: f64,
    /// Least speed (m/s) of vehicle and reference for the heading reward. Default 0.1.
    pub heading_min_speed_m_s: f64,
    /// Which reference sample each state is compared with. Default `aligned`.
    pub time_alignment: TimeAlignment,
    /// The vehicle's radius for obstacle clearance (m): arms of 0.15 m plus props. Default 0.25.
    pub vehicle_radius_m: f64,
    /// Safety margin around obstacles (m) inside which the clearance penalty grows. Default 0.5.
    pub obstacle_margin_m: f64,
    /// Weight of the clearance penalty `w·(1 − d/margin)²` per step. Default 1000.
    pub obstacle_weight: f64,
}

/// The paper's circle preset (its Table V); `crate::presets` holds the other rows, and a test
/// there checks that `Preset::Circle` is exactly these defaults.
impl Default for CostConfig {
    fn default() -> Self {
        Self {
            position_weight: 250.0,
            attitude_weight: 10.0,
            velocity_weight: 25.0,
            rate_weight: 4.0,
            control_weight: [0.003, 0.04, 0.04, 0.08],
            smoothness_weight: [0.008, 0.08, 0.08, 0.15],
            terminal_multiplier: 2.0,
            first_step_smoothness: 0.0,
            progress_thresholds_m: vec![0.2, 0.5, 1.0, 1.5, 2.0],
            progress_bonuses: vec![100.0, 50.0, 25.0, 10.0, 5.0],
            heading_weight: 15.0,
            time_decay: 0.05,
            stage_floor: 0.1,
            heading_min_speed_m_s: 0.1,
            time_alignment: TimeAlignment::Aligned,
            vehicle_radius_m: 0.25,
            obstacle_margin_m: 0.5,
            obstacle_weight: 1000.0,
        }
    }
}

impl CostConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        non_negative("cost.position_weight", self.position_weight)?;
        non_negative("cost.attitude_weight", self.attitude_weight)?;
        non_negative("cost.velocity_weight", self.velocity_weight)?;
        non_negative("cost.rate_weight", self.rate_weight)?;
        for (i, v) in self.control_weight.iter().enumerate() {
            non_negative(&format!("cost.control_weight[{i}]"), *v)?;
        }
        for (i, v) in self.smoothness_weight.iter().enumerate() {
            non_negative(&format!("cost.smoothness_weight[{i}]"), *v)?;
        }
        non_negative("cost.terminal_multiplier", self.terminal_multiplier)?;
        non_negative("cost.first_step_smoothness", self.first_step_smoothness)?;
        if self.progress_thresholds_m.len() > MAX_PROGRESS_LEVELS {
            return Err(bad(
                "cost.progress_thresholds_m",
                format!(
                    "holds at most {MAX_PROGRESS_LEVELS} levels (got {})",
                    self.progress_thresholds_m.len()
                ),
            ));
        }
        if self.progress_bonuses.len() != self.progress_thresholds_m.len() {
            return Err(bad(
                "cost.progress_bonuses",
                format!(
                    "must have one bonus per threshold ({} bonuses, {} thresholds)",
                    self.progress_bonuses.len(),
                    self.progress_thresholds_m.len()
                ),
            ));
        }
        for (i, v) in self.progress_thresholds_m.iter().enumerate() {
            positive(&format!("cost.progress_thresholds_m[{i}]"), *v)?;
        }
        for (i, v) in self.progress_bonuses.iter().enumerate() {
            finite(&format!("cost.progress_bonuses[{i}]"), *v)?;
        }
        finite("cost.heading_weight", self.heading_weight)?;
        non_negative("cost.time_decay", self.time_decay)?;
        finite("cost.stage_floor", self.stage_floor)?;
        non_negative("cost.heading_min_speed_m_s", self.heading_min_speed_m_s)?;
        non_negative("cost.vehicle_radius_m", self.vehicle_radius_m)?;
        positive("cost.obstacle_margin_m", self.obstacle_margin_m)?;
        non_negative("cost.obstacle_weight", self.obstacle_weight)?;
        Ok(())
    }

    /// The cost as the f32 kernels read it, with `hover_thrust` (N) as u_hover's thrust.
    pub fn to_kernel(&self, hover_thrust: f64) -> CostParams {
        let mut thresholds = [[0.0f32; 4]; 2];
        let mut bonuses = [[0.0f32; 4]; 2];
        for (i, (t, b)) in self
            .progress_thresholds_m
            .iter()
            .zip(&self.progress_bonuses)
            .enumerate()
        {
            thresholds[i / 4][i % 4] = *t as f32;
            bonuses[i / 4][i % 4] = *b as f32;
        }
        let f4 = |a: &[f64; 4]| [a[0] as f32, a[1] as f32, a[2] as f32, a[3] as f32];
        CostParams {
            tracking: [
                self.position_weight as f32,
                self.attitude_weight as f32,
                self.velocity_weight as f32,
                self.rate_weight as f32,
            ],
            control: f4(&self.control_weight),
            smoothness: f4(&self.smoothness_weight),
            hover: [hover_thrust as f32, 0.0, 0.0, 0.0],
            progress_thresholds: thresholds,
            progress_bonuses: bonuses,
            progress_levels: self.progress_thresholds_m.len() as u32,
            lagged: u32::from(self.time_alignment == TimeAlignment::Lagged),
            terminal_multiplier: self.terminal_multiplier as f32,
            heading_weight: self.heading_weight as f32,
            time_decay: self.time_decay as f32,
            stage_floor: self.stage_floor as f32,
            heading_min_speed: self.heading_min_speed_m_s as f32,
            obstacle_count: 0,
            obstacle: [
                self.vehicle_radius_m as f32,
                self.obstacle_margin_m as f32,
                self.obstacle_weight as f32,
                0.0,
            ],
        }
    }
}

/// The temperature λ of the weighting: fixed, or found each step from that step's costs.
///
/// In TOML and on the command line a number is a fixed λ and `"auto"` the adaptive one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lambda {
    /// A fixed λ (dimensionless for `normalized` weighting, cost units for `plain`).
    Fixed(f64),
    /// Each step, the plain temperature (cost units) whose weights have an effective
    /// sample size of [`MppiConfig::ess_target_samples`]; the weighting mode is then moot.
    Auto,
}

impl Lambda {
    /// Parses `auto` or a positive finite number (the CLI's and the TOML string form).
    pub fn parse(s: &str) -> Result<Self, String> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(Lambda::Auto);
        }
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(Lambda::Fixed(v)),
            Ok(v) => Err(format!(
                "must be a positive finite number or \"auto\" (got {v})"
            )),
            Err(_) => Err(format!(
                "must be a positive number or \"auto\" (got \"{s}\")"
            )),
        }
    }
}

impl std::fmt::Display for Lambda {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lambda::Fixed(v) => write!(f, "{v}"),
            Lambda::Auto => f.write_str("auto"),
        }
    }
}

impl Serialize for Lambda {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Lambda::Fixed(v) => s.serialize_f64(*v),
            Lambda::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Lambda {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Lambda;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a positive number or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Lambda, E> {
                if v == "auto" {
                    Ok(Lambda::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Sampling and weighting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MppiConfig {
    /// Number of rollouts K per control step. Default 500.
    pub samples: usize,
    /// Horizon N (steps of `model.dt_s`). Default 20 (1 s).
    pub horizon: usize,
    /// Temperature λ: a number (dimensionless for `normalized`, cost units for `plain`) or
    /// `"auto"`. Default 0.05.
    pub lambda: Lambda,
    /// With `lambda = "auto"`: the effective sample size to aim for, as a fraction of K.
    /// Default 0.02.
    pub ess_target: f64,
    /// With `lambda = "auto"`: the least effective sample size aimed for (samples), so a
    /// small K still averages enough rollouts. Default 32.
    pub ess_min_samples: f64,
    /// How costs become weights. Default `normalized` (the paper's code).
    pub weighting: Weighting,
    /// Noise standard deviation per channel: thrust (N), body rates (rad/s). Circle:
    /// 2.8 0.7 0.7 0.5.
    pub noise_sigma: [f64; 4],
    /// Correlation α ∈ [0, 1) of the noise between consecutive horizon steps: smooth
    /// exploration, `α·previous + √(1 − α²)·fresh` per step (σ is kept). Default 0 (white,
    /// the paper's).
    pub noise_correlation: f64,
    /// Scale of the noise at the first horizon step, in (0, 1]: below 1 the applied control
    /// explores less (less chatter) while later steps explore fully. Default 1 (the paper's).
    pub first_step_noise: f64,
    /// What a step does when its update is unusable (every rollout non-finite or colliding,
    /// or a non-finite update): `false` keeps the previous nominal (the paper's safety net);
    /// `true` hands the plant the recovery controller's command (a level-attitude PD on the
    /// reference) and restarts the nominal from it. With `true` the recovery controller also
    /// flies while the vehicle is lost (over 1 m off the reference or tilted over 80°) until
    /// it is back within 0.5 m and 30° (`crate::recovery`). Default false.
    pub recovery: bool,
    /// Noise seed; the same seed gives a bit-identical run. Default 0.
    pub seed: u64,
}

/// The paper's circle preset (its Table V and Section IV).
impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            samples: 500,
            horizon: 20,
            lambda: Lambda::Fixed(0.05),
            ess_target: 0.02,
            ess_min_samples: 32.0,
            weighting: Weighting::Normalized,
            noise_sigma: [2.8, 0.7, 0.7, 0.5],
            noise_correlation: 0.0,
            first_step_noise: 1.0,
            recovery: false,
            seed: 0,
        }
    }
}

impl MppiConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return Err(bad(
                "mppi.samples",
                format!("must be in 1..={MAX_SAMPLES} (got {})", self.samples),
            ));
        }
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(bad(
                "mppi.horizon",
                format!("must be in 1..={MAX_HORIZON} (got {})", self.horizon),
            ));
        }
        if let Lambda::Fixed(lambda) = self.lambda {
            positive("mppi.lambda", lambda)?;
            if lambda > MAX_KERNEL_VALUE {
                return Err(bad(
                    "mppi.lambda",
                    format!("must be at most {MAX_KERNEL_VALUE:e} (got {lambda})"),
                ));
            }
        }
        let t = self.ess_target;
        if !(t.is_finite() && t > 0.0 && t <= 1.0) {
            return Err(bad(
                "mppi.ess_target",
                format!("must be a fraction of K in (0, 1] (got {t})"),
            ));
        }
        let f = self.ess_min_samples;
        if !(f.is_finite() && f >= 1.0) {
            return Err(bad(
                "mppi.ess_min_samples",
                format!("must be a finite number of samples, at least 1 (got {f})"),
            ));
        }
        let f = self.first_step_noise;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(bad(
                "mppi.first_step_noise",
                format!("must be in (0, 1] (got {f})"),
            ));
        }
        let a = self.noise_correlation;
        if !(a.is_finite() && (0.0..1.0).contains(&a)) {
            return Err(bad(
                "mppi.noise_correlation",
                format!("must be in [0, 1) (got {a})"),
            ));
        }
        for (i, v) in self.noise_sigma.iter().enumerate() {
            let field = format!("mppi.noise_sigma[{i}]");
            non_negative(&field, *v)?;
            if *v > MAX_KERNEL_VALUE {
                return Err(bad(
                    &field,
                    format!("must be at most {MAX_KERNEL_VALUE:e} (got {v})"),
                ));
            }
        }
        Ok(())
    }

    /// The effective sample size `lambda = "auto"` aims for: `ess_target · K`, at least
    /// `ess_min_samples`, at most K (samples).
    pub fn ess_target_samples(&self) -> f64 {
        (self.ess_target * self.samples as f64)
            .max(self.ess_min_samples)
            .min(self.samples as f64)
    }

    /// The (λ, ESS target) pair the kernels read: a fixed λ with target 0, or λ 0 with the
    /// target in samples under `auto`.
    pub fn kernel_temperature(&self) -> (f32, f32) {
        match self.lambda {
            Lambda::Fixed(l) => (l as f32, 0.0),
            Lambda::Auto => (0.0, self.ess_target_samples() as f32),
        }
    }
}

/// Sign convention of the altitude error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PidSign {
    /// e = z_ref − z, as the paper writes it. Default.
    Paper,
    /// e = z − z_ref, what the paper's code computes through a double negation.
    Code,
}

/// The altitude PID added to the MPPI thrust.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Proportional gain (N/m). Default 0.8.
    pub kp: f64,
    /// Integral gain (N/(m·s)). Default 0.2.
    pub ki: f64,
    /// Derivative gain (N·s/m). Default 0.1.
    pub kd: f64,
    /// Bound on |∫e dt| (m·s). Default 5.
    pub integral_limit: f64,
    /// Error sign. Default `paper`.
    pub sign: PidSign,
}

impl Default for PidConfig {
    fn default() -> Self {
        Self {
            kp: 0.8,
            ki: 0.2,
            kd: 0.1,
            integral_limit: 5.0,
            sign: PidSign::Paper,
        }
    }
}

impl PidConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("pid.kp", self.kp)?;
        finite("pid.ki", self.ki)?;
        finite("pid.kd", self.kd)?;
        non_negative("pid.integral_limit", self.integral_limit)?;
        Ok(())
    }
}

/// The reference path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// The path's shape. Default `circle`.
    pub shape: Shape,
    /// Scale s (m): the circle's radius, the figure-8's half width. Default 4.
    pub scale_m: f64,
    /// Altitude h (m) of the path's centre. Default 4.
    pub altitude_m: f64,
    /// Period T (s) of one loop. Default 5.
    pub period_s: f64,
    /// What the horizon sees past the flight's end. Default `continue`.
    pub after_end: ReferenceEnd,
    /// Horizontal shift (m, world x and y) of the whole path, so vehicles of a fleet fly
    /// side by side. Default [0, 0].
    pub offset_m: [f64; 2],
    /// How far along the path (s) the flight starts: the path is sampled at t + phase_s.
    /// Default 0.
    pub phase_s: f64,
    /// For a path that does not loop (a CSV path that never comes back to its start): the
    /// seconds from which the summary's "after" errors count, instead of one period, and
    /// no loops are counted. Default none: the path loops every `period_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settle_s: Option<f64>,
}

/// What the controller's horizon sees past the end of a flight.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceEnd {
    /// The shape goes on (a periodic shape keeps looping; a line holds its end at rest),
    /// so the last second is flown like any other. Default.
    Continue,
    /// The paper code's padding: the final sample repeated, so in the last second the
    /// vehicle is told to stop dead where the flight ends. For exact reproduction only.
    Hold,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            shape: Shape::Circle,
            scale_m: 4.0,
            altitude_m: 4.0,
            period_s: 5.0,
            after_end: ReferenceEnd::Continue,
            offset_m: [0.0, 0.0],
            phase_s: 0.0,
            settle_s: None,
        }
    }
}

impl ReferenceConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("reference.scale_m", self.scale_m)?;
        finite("reference.altitude_m", self.altitude_m)?;
        positive("reference.period_s", self.period_s)?;
        finite("reference.offset_m[0]", self.offset_m[0])?;
        finite("reference.offset_m[1]", self.offset_m[1])?;
        finite("reference.phase_s", self.phase_s)?;
        if let Some(t) = self.settle_s {
            positive("reference.settle_s", t)?;
        }
        Ok(())
    }
}

/// The shape of an obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObstacleKind {
    /// A ball around `position_m`.
    Sphere,
    /// A vertical cylinder standing on `position_m` (its base centre), `height_m` tall.
    Cylinder,
}

/// One obstacle, static or moving at constant velocity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Sphere or cylinder.
    pub kind: ObstacleKind,
    /// Centre (sphere) or base centre (cylinder) at t = 0 (m, world).
    pub position_m: [f64; 3],
    /// Velocity (m/s, world). Default still.
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    /// Radius (m).
    pub radius_m: f64,
    /// Height of a cylinder (m); ignored for spheres. Default 0.
    #[serde(default)]
    pub height_m: f64,
}

impl ObstacleConfig {
    /// The obstacle at time `t` (s), as the kernels read it.
    pub fn at(&self, t: f64) -> crate::kernels::obstacles::Obstacle {
        use crate::kernels::obstacles::{Obstacle, CYLINDER, SPHERE};
        let p = |i: usize| (self.position_m[i] + self.velocity_m_s[i] * t) as f32;
        let v = |i: usize| self.velocity_m_s[i] as f32;
        let kind = match self.kind {
            ObstacleKind::Sphere => SPHERE,
            ObstacleKind::Cylinder => CYLINDER,
        };
        Obstacle {
            position: [p(0), p(1), p(2), kind],
            velocity: [v(0), v(1), v(2), self.radius_m as f32],
            size: [self.height_m as f32, 0.0, 0.0, 0.0],
        }
    }

    fn validate(&self, i: usize) -> Result<(), ConfigError> {
        for k in 0..3 {
            finite(
                &format!("obstacles[{i}].position_m[{k}]"),
                self.position_m[k],
            )?;
            finite(
                &format!("obstacles[{i}].velocity_m_s[{k}]"),
                self.velocity_m_s[k],
            )?;
        }
        positive(&format!("obstacles[{i}].radius_m"), self.radius_m)?;
        if self.kind == ObstacleKind::Cylinder {
            positive(&format!("obstacles[{i}].height_m"), self.height_m)?;
        }
        Ok(())
    }
}

/// How the simulated world differs from the controller's model. All zero (the default) is
/// the paper's setting: the plant is the model, with no wind, noise or delay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// Plant mass relative to the model: 0.2 makes the plant 20 % heavier. Default 0.
    pub mass_error: f64,
    /// Plant drag relative to the model: 0.5 gives 50 % more drag. Default 0.
    pub drag_error: f64,
    /// Mean wind speed (m/s), horizontal. Default 0.
    pub wind_m_s: f64,
    /// Direction the wind blows towards, degrees from +x towards +y. Default 0.
    pub wind_direction_deg: f64,
    /// Gust standard deviation per horizontal axis (m/s), an Ornstein–Uhlenbeck process.
    /// Default 0.
    pub gust_m_s: f64,
    /// Correlation time of the gusts (s). Default 2.
    pub gust_time_constant_s: f64,
    /// Standard deviation of the measured position (m). Velocity noise is 5× this per
    /// second (m/s), attitude noise 0.5 rad per metre of it (a small random rotation: 1.4°
    /// at 5 cm), body-rate noise 2× this (rad/s). Default 0.
    pub sensor_noise_m: f64,
    /// Steps between a control's computation and its application. Default 0.
    pub delay_steps: usize,
}

impl Default for DisturbanceConfig {
    fn default() -> Self {
        Self {
            mass_error: 0.0,
            drag_error: 0.0,
            wind_m_s: 0.0,
            wind_direction_deg: 0.0,
            gust_m_s: 0.0,
            gust_time_constant_s: 2.0,
            sensor_noise_m: 0.0,
            delay_steps: 0,
        }
    }
}

/// Longest control delay accepted (steps).
pub const MAX_DELAY_STEPS: usize = 100;

impl DisturbanceConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let f = &self.mass_error;
        if !(f.is_finite() && *f > -0.9 && *f <= 10.0) {
            return Err(bad(
                "disturbance.mass_error",
                format!("must be in (-0.9, 10] (got {f})"),
            ));
        }
        let d = &self.drag_error;
        if !(d.is_finite() && *d >= -1.0 && *d <= 100.0) {
            return Err(bad(
                "disturbance.drag_error",
                format!("must be in [-1, 100] (got {d})"),
            ));
        }
        non_negative("disturbance.wind_m_s", self.wind_m_s)?;
        finite("disturbance.wind_direction_deg", self.wind_direction_deg)?;
        non_negative("disturbance.gust_m_s", self.gust_m_s)?;
        positive(
            "disturbance.gust_time_constant_s",
            self.gust_time_constant_s,
        )?;
        non_negative("disturbance.sensor_noise_m", self.sensor_noise_m)?;
        if self.delay_steps > MAX_DELAY_STEPS {
            return Err(bad(
                "disturbance.delay_steps",
                format!(
                    "must be at most {MAX_DELAY_STEPS} (got {})",
                    self.delay_steps
                ),
            ));
        }
        Ok(())
    }

    /// True when the world is the model: no mismatch, wind, noise or delay.
    pub fn is_none(&self) -> bool {
        *self
            == Self {
                gust_time_constant_s: self.gust_time_constant_s,
                wind_direction_deg: self.wind_direction_deg,
                ..Self::default()
            }
    }
}

/// Checks a set of obstacles as a scenario file's are checked: at most
/// [`crate::kernels::obstacles::MAX_OBSTACLES`], each valid; the error names the first bad
/// field (`obstacles[2].radius_m`).
pub fn validate_obstacles(obstacles: &[ObstacleConfig]) -> Result<(), ConfigError> {
    if obstacles.len() > crate::kernels::obstacles::MAX_OBSTACLES {
        return Err(bad(
            "obstacles",
            format!(
                "holds at most {} obstacles (got {})",
                crate::kernels::obstacles::MAX_OBSTACLES,
                obstacles.len()
            ),
        ));
    }
    for (i, o) in obstacles.iter().enumerate() {
        o.validate(i)?;
    }
    Ok(())
}

/// What a controller needs and nothing about a flight: the model it predicts with, the
/// cost it minimises, the sampling and the altitude PID. A [`Scenario`] adds the flight
/// (duration, reference shape, disturbance, obstacles, backend) around it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// The vehicle model the rollouts integrate; `model.dt_s` is the control period.
    pub model: ModelConfig,
    /// The MPPI cost.
    pub cost: CostConfig,
    /// Sampling and weighting.
    pub mppi: MppiConfig,
    /// Altitude PID.
    pub pid: PidConfig,
}

impl ControllerConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.model.validate()?;
        self.cost.validate()?;
        self.mppi.validate()?;
        self.pid.validate()
    }
}

/// Everything one flight needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A name for reports. Default `circle`.
    pub name: String,
    /// Flight length (s); the reference runs for `duration_s / reference.period_s` loops.
    /// Default 400.
    pub duration_s: f64,
    /// A flight whose position error exceeds this (m) is stopped and reported diverged.
    /// Default 5.
    pub divergence_threshold_m: f64,
    /// Where the rollouts run: `auto`, `cpu` or `gpu`. Default `auto`.
    pub backend: BackendChoice,
    /// The vehicle model (plant and rollouts).
    pub model: ModelConfig,
    /// The MPPI cost.
    pub cost: CostConfig,
    /// Sampling and weighting.
    pub mppi: MppiConfig,
    /// Altitude PID.
    pub pid: PidConfig,
    /// The reference path.
    pub reference: ReferenceConfig,
    /// How the simulated world differs from the model (none by default).
    pub disturbance: DisturbanceConfig,
    /// Obstacles, at most 64 (none by default); `[[obstacles]]` tables in TOML.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleConfig>,
}

/// The paper's circle preset, 400 s.
impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "circle".to_string(),
            duration_s: 400.0,
            divergence_threshold_m: 5.0,
            backend: BackendChoice::Auto,
            model: ModelConfig::default(),
            cost: CostConfig::default(),
            mppi: MppiConfig::default(),
            pid: PidConfig::default(),
            reference: ReferenceConfig::default(),
            disturbance: DisturbanceConfig::default(),
            obstacles: Vec::new(),
        }
    }
}

impl Scenario {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("duration_s", self.duration_s)?;
        positive("divergence_threshold_m", self.divergence_threshold_m)?;
        self.model.validate()?;
        self.cost.validate()?;
        self.mppi.validate()?;
        self.pid.validate()?;
        self.reference.validate()?;
        self.disturbance.validate()?;
        validate_obstacles(&self.obstacles)?;
        if self.steps() == 0 {
            return Err(bad(
                "duration_s",
                format!(
                    "must last at least one step of model.dt_s = {} s (got {})",
                    self.model.dt_s, self.duration_s
                ),
            ));
        }
        if let Some(why) = flight_too_long(self.duration_s, self.model.dt_s) {
            return Err(bad("duration_s", format!("= {} s {why}", self.duration_s)));
        }
        Ok(())
    }

    /// Number of plant steps the flight takes.
    pub fn steps(&self) -> usize {
        (self.duration_s / self.model.dt_s).round() as usize
    }

    /// The controller's part of the scenario.
    pub fn controller_config(&self) -> ControllerConfig {
        ControllerConfig {
            model: self.model.clone(),
            cost: self.cost.clone(),
            mppi: self.mppi.clone(),
            pid: self.pid.clone(),
        }
    }

    /// The cost as the kernels read it, counting this scenario's obstacles.
    pub fn cost_params(&self) -> CostParams {
        CostParams {
            obstacle_count: self.obstacles.len() as u32,
            ..self.cost.to_kernel(self.model.hover_thrust_n())
        }
    }
}

/// The kernels' sampling parameters are packed from the configuration here, so the kernels
/// import nothing from it.
impl RolloutParams {
    /// The sampling parameters `mppi` and `cost` give for control step `iteration`, after
    /// `previous_control` was applied: the one place they are packed.
    pub fn from_config(
        mppi: &MppiConfig,
        cost: &CostConfig,
        iteration: u64,
        previous_control: ControlF32,
    ) -> Self {
        Self {
            samples: mppi.samples as u32,
            horizon: mppi.horizon as u32,
            seed: crate::kernels::rng::seed_key(mppi.seed),
            iteration: [0, 0],
            first_step_smoothness: cost.first_step_smoothness as f32,
            noise_correlation: mppi.noise_correlation as f32,
            sigma: mppi.noise_sigma.map(|s| s as f32),
            previous_control: [0.0; 4],
            first_step_noise: mppi.first_step_noise as f32,
            pad0: 0.0,
            pad1: 0.0,
            pad2: 0.0,
        }
        .at_step(iteration, previous_control)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flight_longer_than_the_step_limit_is_refused_naming_it() {
        let mut s = Scenario {
            duration_s: 1e9,
            ..Scenario::default()
        };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "duration_s = 1000000000 s is 20000000000 steps at dt 0.05 s; at most 1000000 \
             steps (50000 s) can be flown"
        );
        s.duration_s = MAX_FLIGHT_STEPS as f64 * 0.05;
        s.validate().unwrap();
        s.model.dt_s = 0.01;
        assert_eq!(
            flight_too_long(s.duration_s, s.model.dt_s).as_deref(),
            Some("is 5000000 steps at dt 0.01 s; at most 1000000 steps (10000 s) can be flown")
        );
    }

    #[test]
    fn up_to_64_obstacles_are_accepted() {
        let o = ObstacleConfig {
            kind: ObstacleKind::Sphere,
            position_m: [0.0, 0.0, 9.0],
            velocity_m_s: [0.0; 3],
            radius_m: 0.1,
            height_m: 0.0,
        };
        let mut s = Scenario {
            obstacles: vec![o.clone(); 64],
            ..Scenario::default()
        };
        s.validate().unwrap();
        s.obstacles.push(o);
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "obstacles holds at most 64 obstacles (got 65)"
        );
        s.obstacles.truncate(1);
        s.obstacles[0].kind = ObstacleKind::Cylinder;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "obstacles[0].height_m must be a positive finite number (got 0)"
        );
    }

    #[test]
    fn defaults_are_valid() {
        Scenario::default().validate().unwrap();
    }

    #[test]
    fn validation_names_the_field() {
        let mut s = Scenario::default();
        s.mppi.samples = 0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "mppi.samples must be in 1..=67108864 (got 0)"
        );
        let s = Scenario {
            duration_s: f64::NAN,
            ..Scenario::default()
        };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "duration_s must be a positive finite number (got NaN)"
        );
        let mut s = Scenario::default();
        s.mppi.lambda = Lambda::Fixed(-1.0);
        assert_eq!(s.validate().unwrap_err().field, "mppi.lambda");
        let mut s = Scenario::default();
        s.cost.progress_bonuses.pop();
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "cost.progress_bonuses must have one bonus per threshold (4 bonuses, 5 thresholds)"
        );
        let mut s = Scenario::default();
        s.model.thrust_max_n = 0.2;
        assert_eq!(s.validate().unwrap_err().field, "model.thrust_max_n");
        let mut s = Scenario::default();
        s.mppi.noise_sigma[2] = f64::INFINITY;
        assert_eq!(s.validate().unwrap_err().field, "mppi.noise_sigma[2]");
    }
}
