//! The disturbance observer: whether the controller estimates what its model misses.

use super::*;

/// The disturbance observer (`crate::observer`): from each step's measured state against
/// the model's prediction, an estimate of the unmodelled acceleration (wind, mass and drag
/// error) that the rollouts then add to their dynamics. Off by default (the paper's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Estimate the disturbance and feed it to the rollouts (and, with `mppi.recovery`, to
    /// the recovery controller). Default false.
    pub enabled: bool,
    /// Time constant of the estimate's low-pass filter (s): longer rejects more sensor
    /// noise, shorter follows a changing disturbance sooner. At least one control period.
    /// Default 1.
    pub time_constant_s: f64,
    /// Largest estimate norm (m/s²); the estimate is scaled down to it. Default 5.
    pub max_accel_m_s2: f64,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            time_constant_s: 1.0,
            max_accel_m_s2: 5.0,
        }
    }
}

impl ObserverConfig {
    /// Checks every field against the control period `dt_s`; the error names the first bad
    /// one.
    pub fn validate(&self, dt_s: f64) -> Result<(), ConfigError> {
        let tau = self.time_constant_s;
        if !(tau.is_finite() && tau >= dt_s) {
            return Err(bad(
                "observer.time_constant_s",
                format!("must be a finite number of at least model.dt_s = {dt_s} s (got {tau})"),
            ));
        }
        positive("observer.max_accel_m_s2", self.max_accel_m_s2)?;
        let a = self.max_accel_m_s2;
        if a > MAX_KERNEL_VALUE {
            return Err(bad(
                "observer.max_accel_m_s2",
                format!("must be at most {MAX_KERNEL_VALUE} (got {a})"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_observer_settings_are_refused_naming_the_key() {
        let mut s = Scenario::default();
        s.observer.time_constant_s = 0.01;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "observer.time_constant_s must be a finite number of at least model.dt_s = 0.05 s (got 0.01)"
        );
        s.observer.time_constant_s = f64::NAN;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "observer.time_constant_s must be a finite number of at least model.dt_s = 0.05 s (got NaN)"
        );
        s.observer.time_constant_s = 0.05;
        s.validate().unwrap();
        s.observer.max_accel_m_s2 = 0.0;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "observer.max_accel_m_s2 must be a positive finite number (got 0)"
        );
        s.observer.max_accel_m_s2 = 1e7;
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "observer.max_accel_m_s2 must be at most 1000000 (got 10000000)"
        );
        // The controller's part checks it too.
        assert_eq!(
            s.controller_config().validate().unwrap_err().field,
            "observer.max_accel_m_s2"
        );
    }
}
