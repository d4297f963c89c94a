//! The built-in scenarios: the paper's three parameter sets (its Table V), flown as
//! published, and our precise mode over the same shapes and vehicle.

use crate::config::{
    BackendChoice, CostConfig, DisturbanceConfig, Lambda, ModelConfig, MppiConfig, ObserverConfig,
    PidConfig, ReferenceConfig, Scenario, Shape,
};
use crate::kernels::reduce::Weighting;

/// A named preset: the paper's three (faithful, for reproduction) and their precise twins.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Preset {
    /// The circle: σ 2.8/0.7/0.7/0.5, c_p 250, exponential time weight.
    Circle,
    /// The figure-8: σ 2.5/0.6/0.6/0.4, c_p 200, exponential time weight.
    #[cfg_attr(feature = "cli", value(name = "figure8"))]
    Figure8,
    /// The tilted circle: σ 2.5/0.6/0.6/0.4, c_p 150, uniform time weight.
    TiltedCircle,
    /// The circle, precise: plain quadratic cost, adaptive λ, smooth noise, K = 4096.
    PreciseCircle,
    /// The figure-8, precise.
    #[cfg_attr(feature = "cli", value(name = "precise-figure8"))]
    PreciseFigure8,
    /// The tilted circle, precise.
    PreciseTiltedCircle,
}

impl Preset {
    /// The paper's three, in its order, as it published them.
    pub const ALL: [Preset; 3] = [Preset::Circle, Preset::Figure8, Preset::TiltedCircle];
    /// Our precise three, in the same order.
    pub const PRECISE: [Preset; 3] = [
        Preset::PreciseCircle,
        Preset::PreciseFigure8,
        Preset::PreciseTiltedCircle,
    ];
    /// Every built-in preset, faithful first.
    pub const EVERY: [Preset; 6] = [
        Preset::Circle,
        Preset::Figure8,
        Preset::TiltedCircle,
        Preset::PreciseCircle,
        Preset::PreciseFigure8,
        Preset::PreciseTiltedCircle,
    ];

    /// The preset called `name` (one of [`Preset::name`]'s), if there is one.
    pub fn named(name: &str) -> Option<Preset> {
        Preset::EVERY.into_iter().find(|p| p.name() == name)
    }

    /// The preset's name: its shape's for the paper's, `precise-` and the shape for ours.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Circle => "circle",
            Preset::Figure8 => "figure8",
            Preset::TiltedCircle => "tilted-circle",
            Preset::PreciseCircle => "precise-circle",
            Preset::PreciseFigure8 => "precise-figure8",
            Preset::PreciseTiltedCircle => "precise-tilted-circle",
        }
    }

    /// The reference shape the preset flies.
    pub fn shape(self) -> Shape {
        self.faithful().paper_shape()
    }

    /// True for the precise presets.
    pub fn is_precise(self) -> bool {
        self != self.faithful()
    }

    /// The paper's preset over the same shape (itself for a paper preset).
    pub fn faithful(self) -> Preset {
        match self {
            Preset::PreciseCircle => Preset::Circle,
            Preset::PreciseFigure8 => Preset::Figure8,
            Preset::PreciseTiltedCircle => Preset::TiltedCircle,
            p => p,
        }
    }

    /// The precise preset over the same shape (itself for a precise preset).
    pub fn precise(self) -> Preset {
        match self {
            Preset::Circle => Preset::PreciseCircle,
            Preset::Figure8 => Preset::PreciseFigure8,
            Preset::TiltedCircle => Preset::PreciseTiltedCircle,
            p => p,
        }
    }

    /// The preset of the same kind (the paper's, or precise) over `shape`: `figure8` for
    /// the circle and a figure-8, `precise-figure8` for `precise-circle`. `None` for a shape
    /// no preset flies (the line).
    pub fn over(self, shape: Shape) -> Option<Preset> {
        let faithful = Preset::ALL.into_iter().find(|p| p.shape() == shape)?;
        Some(if self.is_precise() {
            faithful.precise()
        } else {
            faithful
        })
    }

    fn paper_shape(self) -> Shape {
        match self {
            Preset::Figure8 => Shape::Figure8,
            Preset::TiltedCircle => Shape::TiltedCircle,
            _ => Shape::Circle,
        }
    }

    /// The full scenario, 400 s: the paper's model with this preset's cost and sampling.
    pub fn scenario(self) -> Scenario {
        let paper = self.faithful().paper_scenario();
        if self.is_precise() {
            precise(paper, self.name())
        } else {
            paper
        }
    }

    /// A paper preset as its Table V gives it.
    fn paper_scenario(self) -> Scenario {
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
            Preset::Circle | Preset::PreciseCircle => (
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
            Preset::Figure8 | Preset::PreciseFigure8 => (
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
            Preset::TiltedCircle | Preset::PreciseTiltedCircle => (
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
            backend: BackendChoice::Auto,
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
                // What the three rows share (the stage floor, our aligned time, the
                // obstacle terms) is the configuration's default, which is the circle.
                ..CostConfig::default()
            },
            // K = 500, N = 20, λ = 0.05 normalised, white noise: the default, but for σ.
            mppi: MppiConfig {
                noise_sigma: sigma,
                ..MppiConfig::default()
            },
            pid: PidConfig::default(),
            observer: ObserverConfig::default(),
            reference: ReferenceConfig {
                shape: self.shape(),
                ..ReferenceConfig::default()
            },
            disturbance: DisturbanceConfig::default(),
            obstacles: Vec::new(),
            limits: crate::config::LimitsConfig::default(),
        }
    }
}

/// The precise circles' weight on the thrust's change between horizon steps (per N²;
/// the paper's circle has 0.008).
pub const CIRCLE_THRUST_SMOOTHNESS: f64 = 0.3;

/// Our precise mode over a paper scenario: the same vehicle, shape and tracking weights,
/// without the stage floor and the progressive and heading rewards (which flatten the cost
/// within about 0.4 m of the reference), weighted with the adaptive temperature, explored
/// with smooth noise, recovering from an unusable step instead of keeping a stale
/// nominal, and observing the disturbance the model misses.
fn precise(paper: Scenario, name: &str) -> Scenario {
    let mut s = paper;
    s.name = name.to_string();
    s.cost.stage_floor = 0.0;
    s.cost.progress_thresholds_m.clear();
    s.cost.progress_bonuses.clear();
    s.cost.heading_weight = 0.0;
    s.mppi.samples = 4096;
    s.mppi.lambda = Lambda::Auto;
    s.mppi.weighting = Weighting::Plain;
    s.mppi.ess_target = 0.02;
    s.mppi.ess_min_samples = 32.0;
    s.mppi.noise_correlation = 0.6;
    s.mppi.recovery = true;
    // Two passes per step halve the error at every K (the second samples around the
    // first's average); fifty on the first state let the nominal leave hover before the
    // first command, which took the start's swing from 1.16 m to 0.17 m (docs/precise.md).
    s.mppi.iterations = 2;
    s.mppi.warm_start_iterations = 50;
    // The recovery controller's policy as a helper sample (mppi.recovery_sample) keeps a
    // K of 128 on the figure-8, and over 400 s at K = 500 it keeps six seeds of ten from
    // straying a metre (5-7 recovery steps each without it; docs/measurements/
    // 2026-12-25-newcomer-round-two.md): on for the figure-8. On the circles it changes
    // nothing at K = 500 and up, and under an unmodelled 2-step delay it pulls towards a
    // policy that is not delay-robust (1 of 10 seeds diverged with it, none without): off
    // there (docs/real-world.md). The figure-8 flies no untold 2-step delay either way.
    // The disturbance observer: undisturbed it changes the error by under 0.1 mm; with
    // +20 % mass, 3 m/s of wind and 2 cm of sensor noise it nearly halves it
    // (docs/robustness.md).
    s.observer.enabled = true;
    // Ready for any rate: costs per 0.05 s and a 1 s look-ahead whose steps grow from the
    // control period by 1.15 up to 0.05 s. At 20 Hz that is the 20 equal steps it was, bit
    // for bit; at 100 Hz (`--rate 100`) 26 steps instead of 100. A growth of 1.25 (24
    // steps) let the figure-8 stray 0.7 m at 100 Hz (docs/precise.md).
    s.mppi.rate_independent = true;
    s.mppi.horizon_s = 1.0;
    s.mppi.step_growth = 1.15;
    s.mppi.max_step_s = 0.05;
    // The paper's integral gain needs minutes to learn a 20 % mass error (its ±5 m·s bound
    // caps it at 1 N); five times it cancels one within seconds at no cost undisturbed.
    s.pid.ki = 1.0;
    // Measured per shape (docs/precise.md): the circles need little exploration,
    // and a third of the paper's σ halves the chatter with better tracking; the tighter
    // position weights pull the last centimetres in (the tilted circle, whose paper preset
    // weighs the horizon uniformly, also takes the others' time decay). The figure-8's
    // lobes ask for the thrust limit, which takes more exploration and a sharper average.
    // On the circles the second pass made the thrust chatter (|ΔF| 0.38-0.40 N a step over
    // 400 s); a thrust smoothness weight of 0.3 halves it (0.17-0.22 N) and leaves the
    // error as it was (docs/measurements/2026-12-25-newcomer-round-two.md). On the
    // figure-8, whose lobes need the thrust to swing, the same weight costs 14 % of error.
    match s.reference.shape {
        Shape::Figure8 => {
            s.mppi.noise_sigma = [1.75, 0.42, 0.42, 0.28];
            s.mppi.ess_target = 0.01;
            s.mppi.recovery_sample = true;
        }
        Shape::TiltedCircle => {
            s.mppi.noise_sigma = [0.9, 0.22, 0.22, 0.15];
            s.cost.position_weight = 900.0;
            s.cost.time_decay = 0.05;
            s.cost.smoothness_weight[0] = CIRCLE_THRUST_SMOOTHNESS;
        }
        Shape::Circle | Shape::Line => {
            s.mppi.noise_sigma = [0.9, 0.22, 0.22, 0.15];
            s.cost.position_weight = 400.0;
            s.cost.smoothness_weight[0] = CIRCLE_THRUST_SMOOTHNESS;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The configuration's defaults are the paper's circle, written out there so that config
    /// needs nothing from here; this keeps the two the same.
    #[test]
    fn the_circle_preset_is_the_configuration_default() {
        assert_eq!(Preset::Circle.scenario(), Scenario::default());
        assert_eq!(Preset::Circle.scenario().cost, CostConfig::default());
        assert_eq!(Preset::Circle.scenario().mppi, MppiConfig::default());
    }
}
