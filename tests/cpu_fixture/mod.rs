//! Shared by the CPU backend's tests: vehicles of a fleet, each with its own state,
//! nominal, reference slice, obstacles, seed, iteration and previous control, and the
//! weightings to check.

#![allow(dead_code)] // Each test binary uses its own subset.

use quadmppi::backend::{BatchPlan, RolloutBatch};
use quadmppi::config::{Lambda, ObstacleConfig, ObstacleKind, Scenario};
use quadmppi::kernels::obstacles::Obstacle;
use quadmppi::kernels::reduce::{WeightStats, Weighting};
use quadmppi::kernels::rng::seed_key;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::{ControlF32, StateF32, NX};
use rand::{Rng, SeedableRng};

/// One vehicle's inputs: its own state, nominal, reference slice, obstacles, seed,
/// iteration and previous control.
pub struct Vehicle {
    pub state: StateF32,
    pub nominal: Vec<ControlF32>,
    pub reference: Vec<StateF32>,
    pub obstacles: Vec<Obstacle>,
    pub seed: u64,
    pub iteration: u64,
    pub previous: ControlF32,
}

impl Vehicle {
    /// Vehicle `v` of a fleet flying `scenario`'s shape at its own point of the path.
    pub fn new(scenario: &Scenario, v: usize, obstacles: bool) -> Self {
        let n = scenario.mppi.horizon;
        let mut rng = rand::rngs::StdRng::seed_from_u64(1000 + v as u64);
        let r = Reference::generate(&scenario.reference, 20.0, scenario.model.dt_s);
        let at = 13 + 29 * v;
        let mut state = r.sample(at).to_f32();
        for i in 0..3 {
            state[i] += rng.random_range(-0.4..0.4);
            state[7 + i] += rng.random_range(-0.6..0.6);
        }
        let mut reference = vec![[0.0; NX]; n + 1];
        r.slice_into(at, &mut reference);
        let hover = scenario.model.hover_thrust_n() as f32;
        let nominal = (0..n)
            .map(|_| {
                [
                    hover + rng.random_range(-1.0..1.0),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.8..0.8),
                ]
            })
            .collect();
        let obstacles = if obstacles {
            // A sphere on the path ahead, a cylinder beside it and a moving sphere, at this
            // vehicle's own places.
            let (a, b, c) = (reference[8 + v % 5], reference[15], reference[5]);
            [
                ObstacleConfig {
                    kind: ObstacleKind::Sphere,
                    position_m: [a[0] as f64, a[1] as f64, a[2] as f64],
                    velocity_m_s: [0.0; 3],
                    radius_m: 0.25 + 0.02 * v as f64,
                    height_m: 0.0,
                },
                ObstacleConfig {
                    kind: ObstacleKind::Cylinder,
                    position_m: [b[0] as f64 + 0.6, b[1] as f64, 0.0],
                    velocity_m_s: [0.0; 3],
                    radius_m: 0.25,
                    height_m: 5.0,
                },
                ObstacleConfig {
                    kind: ObstacleKind::Sphere,
                    position_m: [c[0] as f64 - 1.0, c[1] as f64, c[2] as f64],
                    velocity_m_s: [2.0, 0.0, 0.0],
                    radius_m: 0.2,
                    height_m: 0.0,
                },
            ]
            .iter()
            .map(|o| o.at(0.0))
            .collect()
        } else {
            Vec::new()
        };
        Self {
            state,
            nominal,
            reference,
            obstacles,
            seed: 0x5EED_0000 + 7919 * v as u64,
            iteration: 3 + 11 * v as u64 + ((v as u64 % 2) << 33),
            previous: [hover + 0.1 * v as f32, 0.05, -0.05, 0.0],
        }
    }

    pub fn batch<'a>(&'a self, scenario: &Scenario) -> RolloutBatch<'a> {
        let mut plan = BatchPlan::from_config(&scenario.controller_config());
        plan.rollout.seed = seed_key(self.seed);
        plan.batch(
            &self.state,
            &self.nominal,
            &self.reference,
            &self.obstacles,
            self.iteration,
            self.previous,
        )
    }
}

/// A statistic's fields as bits, so NaN compares equal to NaN.
pub fn stats_bits(s: &WeightStats) -> [u32; 5] {
    [
        s.min_cost.to_bits(),
        s.max_cost.to_bits(),
        s.effective_sample_size.to_bits(),
        s.nonfinite_samples,
        s.temperature.to_bits(),
    ]
}

pub fn update_bits(u: &[ControlF32]) -> Vec<u32> {
    u.iter().flatten().map(|v| v.to_bits()).collect()
}

/// The weightings of the check: the faithful normalized form, plain with a fixed λ, and
/// plain with λ = auto (the precise presets').
pub fn scenarios(samples: usize) -> Vec<(&'static str, Scenario)> {
    let mut normalized = Preset::Circle.scenario();
    normalized.mppi.samples = samples;
    let mut plain = Preset::Figure8.scenario();
    plain.mppi.samples = samples;
    plain.mppi.weighting = Weighting::Plain;
    plain.mppi.lambda = Lambda::Fixed(40.0);
    let mut auto = Preset::PreciseTiltedCircle.scenario();
    auto.mppi.samples = samples;
    assert!(auto.mppi.kernel_temperature().1 > 0.0);
    vec![("normalized", normalized), ("plain", plain), ("auto", auto)]
}
