//! A vehicle described once, and a scenario carried over to it.
//!
//! A [`VehicleConfig`] is what a `vehicles/*.toml` file holds: the physical numbers of one
//! quadrotor. [`Scenario::set_vehicle`] puts them in the model and rescales everything the
//! scenario states in the old vehicle's units, so a preset tuned on one vehicle keeps its
//! meaning on another: thrust noise and costs in units of the hover thrust, the altitude
//! PID's gains per kilogram, and the body-rate noise and costs in units of the attitude a
//! rate command turns in its first [`RATE_SCALE_WINDOW_S`].

use super::*;

/// The time over which the body-rate noise's effect is kept when a scenario moves to a
/// vehicle with another rate-loop time constant (s): two steps of the paper's 20 Hz, the
/// correlation time of the precise presets' smooth noise.
pub const RATE_SCALE_WINDOW_S: f64 = 0.1;

/// One quadrotor's physical description (`vehicles/*.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// A name for reports.
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Least collective thrust (N). Default 0.
    #[serde(default)]
    pub thrust_min_n: f64,
    /// Most collective thrust (N).
    pub thrust_max_n: f64,
    /// Time constant of the body-rate response to a rate command (s): the rate loop and
    /// the motors behind it, lumped into one first-order lag.
    pub rate_time_constant_s: f64,
    /// Body-rate damping (1/s) beyond the rate loop's. Default 0.
    #[serde(default)]
    pub rate_damping: f64,
    /// Linear drag (N·s/m): the force against the velocity per m/s, alike on every
    /// axis. Default 0.
    #[serde(default)]
    pub linear_drag: f64,
    /// Linear drag per body axis (x, y, z; N·s/m), added to `linear_drag`: rotor drag,
    /// which differs across the rotors and along the thrust. Default [0, 0, 0].
    #[serde(default)]
    pub body_drag: [f64; 3],
    /// Time constant of the collective thrust's first-order lag behind its command (s):
    /// the motors spinning up and down. Default 0 (at once).
    #[serde(default)]
    pub thrust_time_constant_s: f64,
    /// Limit on each commanded body rate (rad/s). Default 5.
    #[serde(default = "default_rate_command_limit")]
    pub rate_command_limit_rad_s: f64,
    /// Body-rate norm limit (rad/s). Default 8.
    #[serde(default = "default_max_rate")]
    pub max_rate_rad_s: f64,
    /// Delay from a command leaving the controller to the vehicle applying it (s). Default 0.
    #[serde(default)]
    pub delay_s: f64,
}

fn default_rate_command_limit() -> f64 {
    ModelConfig::default().rate_command_limit_rad_s
}

fn default_max_rate() -> f64 {
    ModelConfig::default().max_rate_rad_s
}

impl VehicleConfig {
    /// The paper's vehicle: the model every preset is tuned on.
    pub fn paper() -> Self {
        Self::of_model("paper", &ModelConfig::default())
    }

    /// The vehicle a model describes.
    pub fn of_model(name: &str, m: &ModelConfig) -> Self {
        Self {
            name: name.to_string(),
            mass_kg: m.mass_kg,
            thrust_min_n: m.thrust_min_n,
            thrust_max_n: m.thrust_max_n,
            rate_time_constant_s: m.rate_time_constant_s,
            rate_damping: m.rate_damping,
            linear_drag: m.linear_drag,
            body_drag: m.body_drag,
            thrust_time_constant_s: m.thrust_time_constant_s,
            rate_command_limit_rad_s: m.rate_command_limit_rad_s,
            max_rate_rad_s: m.max_rate_rad_s,
            delay_s: m.delay_s,
        }
    }

    /// Checks every field as the model would; the error names it `vehicle.KEY`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let mut model = ModelConfig::default();
        self.write_model(&mut model);
        // The control period is the scenario's, not the vehicle's: checked with it later.
        model.dt_s = model.dt_s.min(model.rate_time_constant_s);
        model.validate().map_err(|e| ConfigError {
            field: e.field.replacen("model.", "vehicle.", 1),
            reason: e.reason.replace("model.", "vehicle."),
        })
    }

    /// Writes this vehicle's numbers into `m`, leaving its step, gravity and limits.
    pub fn write_model(&self, m: &mut ModelConfig) {
        m.mass_kg = self.mass_kg;
        m.thrust_min_n = self.thrust_min_n;
        m.thrust_max_n = self.thrust_max_n;
        m.rate_time_constant_s = self.rate_time_constant_s;
        m.rate_damping = self.rate_damping;
        m.linear_drag = self.linear_drag;
        m.body_drag = self.body_drag;
        m.thrust_time_constant_s = self.thrust_time_constant_s;
        m.rate_command_limit_rad_s = self.rate_command_limit_rad_s;
        m.max_rate_rad_s = self.max_rate_rad_s;
        m.delay_s = self.delay_s;
    }
}

/// The attitude (rad) a unit body-rate command turns in its first `window` s through a
/// first-order lag of `tau` s with damping `damping`: ∫₀ᵀ ω(t) dt for ω(0) = 0.
fn rate_command_effect(tau: f64, damping: f64, window: f64) -> f64 {
    let a = 1.0 / tau + damping;
    let steady = 1.0 / (tau * a);
    steady * (window - (1.0 - (-a * window).exp()) / a)
}

impl Scenario {
    /// Flies this scenario with `vehicle`: its numbers replace the model's, and what the
    /// scenario states in the old vehicle's units is rescaled to the new one's.
    ///
    /// - Thrust: the thrust noise σ scales with the hover thrust m·g, the thrust's control
    ///   and smoothness weights with its inverse square, the altitude PID's gains and the
    ///   thrust-rate limit with the mass.
    /// - Body rates: the rate commands' noise scales so that it turns the vehicle as far in
    ///   its first [`RATE_SCALE_WINDOW_S`] as before (a slower rate loop needs larger
    ///   commands for the same attitude), their control and smoothness weights with its
    ///   inverse square.
    ///
    /// Costs on the state (position, attitude, velocity, body rates) are physical and stay.
    /// A rate loop faster than the scenario's longest step (control period or horizon
    /// step) is integrated exactly (`model.rate_response = "exact"`), where RK4 would
    /// overshoot it. The vehicle is checked first.
    pub fn set_vehicle(&mut self, vehicle: &VehicleConfig) -> Result<(), ConfigError> {
        vehicle.validate()?;
        let old = self.model.clone();
        vehicle.write_model(&mut self.model);
        let longest = self
            .mppi
            .step_lengths(self.model.dt_s)
            .into_iter()
            .fold(self.model.dt_s, f64::max);
        if vehicle.rate_time_constant_s < longest {
            self.model.rate_response = RateResponse::Exact;
        }
        let new = &self.model;
        let thrust = new.hover_thrust_n() / old.hover_thrust_n();
        let rate = rate_command_effect(
            old.rate_time_constant_s,
            old.rate_damping,
            RATE_SCALE_WINDOW_S,
        ) / rate_command_effect(
            new.rate_time_constant_s,
            new.rate_damping,
            RATE_SCALE_WINDOW_S,
        );
        let mass = new.mass_kg / old.mass_kg;
        let scales = [thrust, rate, rate, rate];
        for (i, scale) in scales.into_iter().enumerate() {
            self.mppi.noise_sigma[i] *= scale;
            self.cost.control_weight[i] /= scale * scale;
            self.cost.smoothness_weight[i] /= scale * scale;
        }
        self.model.max_thrust_rate_n_s *= thrust;
        self.pid.kp *= mass;
        self.pid.ki *= mass;
        self.pid.kd *= mass;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::Preset;

    fn hummingbird() -> VehicleConfig {
        VehicleConfig {
            name: "hummingbird".into(),
            mass_kg: 0.5,
            thrust_min_n: 0.0,
            thrust_max_n: 50.0,
            rate_time_constant_s: 1.0,
            rate_damping: 0.0,
            linear_drag: 0.2,
            body_drag: [0.0; 3],
            thrust_time_constant_s: 0.0,
            rate_command_limit_rad_s: 5.0,
            max_rate_rad_s: 8.0,
            delay_s: 0.0,
        }
    }

    #[test]
    fn the_paper_vehicle_changes_nothing() {
        for preset in Preset::ALL {
            let mut s = preset.scenario();
            s.set_vehicle(&VehicleConfig::paper()).unwrap();
            assert_eq!(s, preset.scenario(), "{}", preset.name());
        }
    }

    #[test]
    fn a_vehicle_rescales_the_thrust_and_rate_units() {
        let base = Preset::PreciseCircle.scenario();
        let mut s = base.clone();
        s.set_vehicle(&hummingbird()).unwrap();
        assert_eq!(s.model.mass_kg, 0.5);
        assert_eq!(s.model.rate_time_constant_s, 1.0);
        assert_eq!(s.model.linear_drag, 0.2);
        let thrust = 0.5 / 1.21;
        assert!((s.mppi.noise_sigma[0] / base.mppi.noise_sigma[0] - thrust).abs() < 1e-12);
        let w = s.cost.control_weight[0] / base.cost.control_weight[0];
        assert!((w * thrust * thrust - 1.0).abs() < 1e-12, "{w}");
        assert!((s.pid.kp / base.pid.kp - thrust).abs() < 1e-12);
        // A rate loop ten times slower (and undamped) turns the vehicle 7.57 times less in
        // 0.1 s.
        let rate = s.mppi.noise_sigma[1] / base.mppi.noise_sigma[1];
        assert!((rate - 7.573).abs() < 1e-3, "{rate}");
        let r = s.cost.smoothness_weight[2] / base.cost.smoothness_weight[2];
        assert!((r * rate * rate - 1.0).abs() < 1e-12, "{r}");
        // Costs on the state are physical.
        assert_eq!(s.cost.position_weight, base.cost.position_weight);
        assert_eq!(s.cost.rate_weight, base.cost.rate_weight);
        // Back to the paper's vehicle is back to the preset, to rounding.
        s.set_vehicle(&VehicleConfig::paper()).unwrap();
        for i in 0..4 {
            let ratio = s.mppi.noise_sigma[i] / base.mppi.noise_sigma[i];
            assert!((ratio - 1.0).abs() < 1e-12, "{i}: {ratio}");
        }
    }

    #[test]
    fn a_rate_loop_faster_than_a_step_is_integrated_exactly() {
        let crazyflie = VehicleConfig {
            name: "crazyflie".into(),
            mass_kg: 0.03,
            thrust_min_n: 0.0,
            thrust_max_n: 0.575,
            rate_time_constant_s: 0.005,
            ..VehicleConfig::paper()
        };
        let mut s = Preset::PreciseCircle.scenario();
        assert_eq!(s.model.rate_response, RateResponse::Rk4);
        s.set_vehicle(&crazyflie).unwrap();
        assert_eq!(s.model.rate_response, RateResponse::Exact);
        s.validate().unwrap();
        s.set_rate(100.0).unwrap();
        s.validate().unwrap();
        let knots = s.mppi.knots(&s.model, &s.cost_params());
        let a = 1.0 / 0.005 + 0.15;
        for k in &knots {
            let expected = (-a * 0.5 * k.step_s as f64).exp();
            let got = k.rate_decay_half as f64;
            assert!((got / expected - 1.0).abs() < 1e-5, "{got} vs {expected}");
        }
        let mut s = Preset::PreciseCircle.scenario();
        s.set_vehicle(&hummingbird()).unwrap();
        assert_eq!(s.model.rate_response, RateResponse::Rk4);
    }

    #[test]
    fn a_bad_vehicle_is_refused_naming_the_key() {
        let mut v = hummingbird();
        v.thrust_max_n = -1.0;
        let e = Preset::PreciseCircle
            .scenario()
            .set_vehicle(&v)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "vehicle.thrust_max_n must be a positive finite number (got -1)"
        );
        let mut v = hummingbird();
        v.thrust_min_n = 60.0;
        let e = v.validate().unwrap_err();
        assert_eq!(
            e.to_string(),
            "vehicle.thrust_max_n must exceed vehicle.thrust_min_n (50 <= 60)"
        );
    }
}
