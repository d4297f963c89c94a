//! The paper's three parameter sets (its Table V), as complete scenarios.

use crate::config::{
    CostConfig, ModelConfig, MppiConfig, PidConfig, ReferenceConfig, Scenario, TimeAlignment,
};
use crate::kernels::reduce::Weighting;
use crate::reference::Shape;

/// A named paper preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// The circle: σ 2.8/0.7/0.7/0.5, c_p 250, exponential time weight.
    Circle,
    /// The figure-8: σ 2.5/0.6/0.6/0.4, c_p 200, exponential time weight.
    #[value(name = "figure8")]
    Figure8,
    /// The tilted circle: σ 2.5/0.6/0.6/0.4, c_p 150, uniform time weight.
    TiltedCircle,
}

impl Preset {
    /// All three, in the paper's order.
    pub const ALL: [Preset; 3] = [Preset::Circle, Preset::Figure8, Preset::TiltedCircle];

    /// The preset's name, which is also its shape's.
    pub fn name(self) -> &'static str {
        self.shape().name()
    }

    /// The reference shape the preset flies.
    pub fn shape(self) -> Shape {
        match self {
            Preset::Circle => Shape::Circle,
            Preset::Figure8 => Shape::Figure8,
            Preset::TiltedCircle => Shape::TiltedCircle,
        }
    }

    /// The full scenario: the paper's model, this preset's cost and noise, 400 s.
    pub fn scenario(self) -> Scenario {
        #[allow(clippy::type_complexity)] // One row of Table V, kept in the table's order.
        let (sigma, tracking, control, smooth, terminal, thresholds, bonuses, heading, decay): (
            [f64; 4],
            [f64; 4],
            [f64; 4],
            [f64; 4],
            f64,
            &[f64],
            &[f64],
            f64,
            f64,
        ) = match self {
            Preset::Circle => (
                [2.8, 0.7, 0.7, 0.5],
                [250.0, 10.0, 25.0, 4.0],
                [0.003, 0.04, 0.04, 0.08],
                [0.008, 0.08, 0.08, 0.15],
                2.0,
                &[0.2, 0.5, 1.0, 1.5, 2.0],
                &[100.0, 50.0, 25.0, 10.0, 5.0],
                15.0,
                0.05,
            ),
            Preset::Figure8 => (
                [2.5, 0.6, 0.6, 0.4],
                [200.0, 8.0, 30.0, 3.0],
                [0.002, 0.03, 0.03, 0.06],
                [0.006, 0.06, 0.06, 0.12],
                1.8,
                &[0.2, 0.5, 1.0, 1.5, 2.0],
                &[80.0, 40.0, 20.0, 10.0, 5.0],
                20.0,
                0.05,
            ),
            Preset::TiltedCircle => (
                [2.5, 0.6, 0.6, 0.4],
                [150.0, 15.0, 30.0, 5.0],
                [0.005, 0.05, 0.05, 0.10],
                [0.010, 0.10, 0.10, 0.20],
                1.5,
                &[0.1, 0.3, 0.5, 1.0, 1.5],
                &[50.0, 25.0, 15.0, 8.0, 4.0],
                10.0,
                0.0,
            ),
        };
        Scenario {
            name: self.name().to_string(),
            duration_s: 400.0,
            divergence_threshold_m: 5.0,
            backend: crate::backend::BackendChoice::Auto,
            model: ModelConfig::default(),
            cost: CostConfig {
                position_weight: tracking[0],
                attitude_weight: tracking[1],
                velocity_weight: tracking[2],
                rate_weight: tracking[3],
                control_weight: control,
                smoothness_weight: smooth,
                terminal_multiplier: terminal,
                progress_thresholds_m: thresholds.to_vec(),
                progress_bonuses: bonuses.to_vec(),
                heading_weight: heading,
                time_decay: decay,
                stage_floor: 0.1,
                heading_min_speed_m_s: 0.1,
                time_alignment: TimeAlignment::Aligned,
                vehicle_radius_m: 0.25,
                obstacle_margin_m: 0.5,
                obstacle_weight: 1000.0,
            },
            mppi: MppiConfig {
                samples: 500,
                horizon: 20,
                lambda: 0.05,
                weighting: Weighting::Normalized,
                noise_sigma: sigma,
                seed: 0,
            },
            pid: PidConfig::default(),
            reference: ReferenceConfig {
                shape: self.shape(),
                ..ReferenceConfig::default()
            },
            disturbance: crate::config::DisturbanceConfig::default(),
            obstacles: Vec::new(),
        }
    }
}
