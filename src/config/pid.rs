//! The altitude PID.

use super::*;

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
