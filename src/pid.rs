//! The altitude PID whose output is added to the MPPI thrust.

use crate::config::{PidConfig, PidSign};

/// A PID on altitude with a clamped integral (anti-windup).
#[derive(Clone, Debug)]
pub struct AltitudePid {
    config: PidConfig,
    dt: f64,
    integral: f64,
    previous_error: Option<f64>,
}

impl AltitudePid {
    /// A fresh PID stepping every `dt` seconds.
    pub fn new(config: PidConfig, dt: f64) -> Self {
        Self {
            config,
            dt,
            integral: 0.0,
            previous_error: None,
        }
    }

    /// The accumulated integral ∫e dt (m·s), within ±`integral_limit`.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The thrust correction (N) for altitude `z` against `z_ref` (m).
    ///
    /// With the paper's sign, e = z_ref − z: a vehicle below its reference gets more thrust.
    /// The derivative is zero on the first call.
    pub fn update(&mut self, z_ref: f64, z: f64) -> f64 {
        let e = match self.config.sign {
            PidSign::Paper => z_ref - z,
            PidSign::Code => z - z_ref,
        };
        let limit = self.config.integral_limit;
        self.integral = (self.integral + e * self.dt).clamp(-limit, limit);
        let derivative = self.previous_error.map_or(0.0, |p| (e - p) / self.dt);
        self.previous_error = Some(e);
        self.config.kp * e + self.config.ki * self.integral + self.config.kd * derivative
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_the_reference_asks_for_more_thrust() {
        let mut pid = AltitudePid::new(PidConfig::default(), 0.05);
        let u = pid.update(4.0, 3.5);
        // Kp·0.5 + Ki·0.025, no derivative on the first call.
        assert!((u - (0.4 + 0.2 * 0.025)).abs() < 1e-12, "{u}");
        let u2 = pid.update(4.0, 3.6);
        let expected = 0.8 * 0.4 + 0.2 * (0.025 + 0.02) + 0.1 * (0.4 - 0.5) / 0.05;
        assert!((u2 - expected).abs() < 1e-12, "{u2} vs {expected}");
        let mut above = AltitudePid::new(PidConfig::default(), 0.05);
        assert!(above.update(4.0, 4.5) < 0.0);
    }

    #[test]
    fn the_code_sign_inverts_the_correction() {
        let cfg = PidConfig {
            sign: PidSign::Code,
            ..PidConfig::default()
        };
        let mut pid = AltitudePid::new(cfg, 0.05);
        assert!(pid.update(4.0, 3.5) < 0.0);
    }

    #[test]
    fn integral_is_clamped() {
        let mut pid = AltitudePid::new(PidConfig::default(), 0.05);
        for _ in 0..10_000 {
            pid.update(10.0, 0.0);
        }
        assert_eq!(pid.integral(), 5.0);
        // Windup is bounded: one step the other way moves it off the clamp at once.
        pid.update(0.0, 10.0);
        assert!((pid.integral() - (5.0 - 0.5)).abs() < 1e-12);
        for _ in 0..10_000 {
            pid.update(0.0, 10.0);
        }
        assert_eq!(pid.integral(), -5.0);
    }
}
