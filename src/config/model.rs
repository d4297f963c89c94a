//! The quadrotor model, shared by the plant and the rollouts.

use super::*;

/// How the first-order body-rate response is integrated over a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateResponse {
    /// By RK4 with the rest of the state: a step must not exceed the rate time constant.
    /// The paper's, and the default.
    Rk4,
    /// Exactly (the held command's exponential response), the rest of the state by RK4
    /// at the exact rates: any step length, for rate loops faster than the control period.
    Exact,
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
    /// The controller's belief of the delay between a command leaving it and the vehicle
    /// applying it (s), at most [`MAX_MODEL_DELAY_S`]. The controller keeps the commands in
    /// flight, predicts the measured state over them with this model and plans from the
    /// predicted state (`crate::delay`). A delay that is not a multiple of `dt_s` is
    /// predicted exactly: the oldest command in flight over the fraction of a step, then the
    /// others over whole steps, and the reference is sampled from the measurement time plus
    /// the delay. The plant's own delay is `disturbance.delay_steps`. Default 0.
    pub delay_s: f64,
    /// How the body-rate response is integrated (plant and rollouts): `rk4` (default) or
    /// `exact`, which lets a step exceed `rate_time_constant_s`.
    pub rate_response: RateResponse,
    /// Time constant τ_T of the thrust's first-order lag behind its command (s): the
    /// motors spinning up and down. Integrated exactly over a step, so any step length
    /// works; the controller tracks the motors' thrust from its own commands. Default 0:
    /// the thrust is applied at once (the paper's).
    pub thrust_time_constant_s: f64,
    /// Linear drag per body axis (x, y, z; N·s/m), beside `linear_drag`: the acceleration
    /// adds −(1/m)·R·diag(d)·Rᵀ·v. Rotor drag is of this kind: it differs across the
    /// rotors (x, y) and along the thrust (z). Default [0, 0, 0] (the paper's).
    pub body_drag: [f64; 3],
}

/// Thrust to spare that a manoeuvre needs, as a multiple of the hover thrust m·g: 1.5 lets
/// a level turn bank 48° (1.1 g sideways); below it [`ModelConfig::thrust_margin_warning`]
/// warns. The paper's vehicle has 1.6.
pub const MANOEUVRE_THRUST_RATIO: f64 = 1.5;

/// Longest delay the controller can be told (s).
pub const MAX_MODEL_DELAY_S: f64 = 10.0;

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
            delay_s: 0.0,
            rate_response: RateResponse::Rk4,
            thrust_time_constant_s: 0.0,
            body_drag: [0.0; 3],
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
        let hover = self.hover_thrust_n();
        if self.thrust_max_n <= hover {
            return Err(bad(
                "model.thrust_max_n",
                format!(
                    "must exceed the hover thrust m·g = {hover:.3} N (model.mass_kg {} × \
                     {} m/s²), or the vehicle cannot hover (got {})",
                    self.mass_kg, self.gravity_m_s2, self.thrust_max_n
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
        if self.dt_s > self.rate_time_constant_s && self.rate_response == RateResponse::Rk4 {
            return Err(bad(
                "model.dt_s",
                format!(
                    "must be at most model.rate_time_constant_s = {} s, or one RK4 step \
                     overshoots the body-rate response (got {}; model.rate_response = \
                     \"exact\" integrates it at any step)",
                    self.rate_time_constant_s, self.dt_s
                ),
            ));
        }
        non_negative("model.gravity_m_s2", self.gravity_m_s2)?;
        non_negative("model.thrust_time_constant_s", self.thrust_time_constant_s)?;
        for (i, d) in self.body_drag.iter().enumerate() {
            non_negative(&format!("model.body_drag[{i}]"), *d)?;
        }
        non_negative("model.delay_s", self.delay_s)?;
        if self.delay_s > MAX_MODEL_DELAY_S {
            return Err(bad(
                "model.delay_s",
                format!(
                    "must be at most {MAX_MODEL_DELAY_S} s (got {})",
                    self.delay_s
                ),
            ));
        }
        Ok(())
    }

    /// A warning when the vehicle hovers but has little thrust to spare: under
    /// [`MANOEUVRE_THRUST_RATIO`] × m·g a level turn banks at most acos(m·g / F_max) and a
    /// climb or a braking manoeuvre has less still. `None` with enough margin.
    pub fn thrust_margin_warning(&self) -> Option<String> {
        let hover = self.hover_thrust_n();
        let ratio = self.thrust_max_n / hover;
        (hover > 0.0 && ratio < MANOEUVRE_THRUST_RATIO).then(|| {
            format!(
                "model.thrust_max_n: {} N is {ratio:.2} × the hover thrust m·g = {hover:.3} N, \
                 under the {MANOEUVRE_THRUST_RATIO} × a manoeuvre needs: a level turn banks at \
                 most {:.0}° and the vehicle may not hold a fast path",
                self.thrust_max_n,
                (1.0 / ratio).acos().to_degrees()
            )
        })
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
            rate_decay_half: self.rate_decay_half(self.dt_s),
            thrust_decay_half: self.thrust_decay_half(self.dt_s),
            thrust_time_constant: self.thrust_time_constant_s as f32,
            body_drag_x: self.body_drag[0] as f32,
            body_drag_y: self.body_drag[1] as f32,
            body_drag_z: self.body_drag[2] as f32,
            pad0: 0.0,
            pad1: 0.0,
        }
    }

    /// The kernels' `thrust_decay_half` for a step of `h` s: 0 without a thrust lag.
    pub fn thrust_decay_half(&self, h: f64) -> f32 {
        if self.thrust_time_constant_s > 0.0 {
            crate::kernels::dynamics::thrust_decay_half(self.thrust_time_constant_s, h)
        } else {
            0.0
        }
    }

    /// The kernels' `rate_decay_half` for a step of `h` s: 0 under RK4.
    pub fn rate_decay_half(&self, h: f64) -> f32 {
        match self.rate_response {
            RateResponse::Rk4 => 0.0,
            RateResponse::Exact => crate::kernels::dynamics::rate_decay_half(
                self.rate_time_constant_s,
                self.rate_damping,
                h,
            ),
        }
    }
}
