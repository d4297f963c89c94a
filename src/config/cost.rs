//! The MPPI cost.

use super::*;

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
            limits: crate::kernels::limits::LimitParams::default(),
        }
    }
}
