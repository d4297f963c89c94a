//! How the simulated world differs from the controller's model.

use super::*;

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
