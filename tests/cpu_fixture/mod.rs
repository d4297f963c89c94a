//! Shared by the CPU backend's tests: vehicles of a fleet, each with its own state,
//! nominal, reference slice, obstacles, seed, iteration and previous control, and the
//! weightings to check. The crates that use it declare `mod common;` too, for the
//! obstacle helpers.

#![allow(dead_code)] // Each test binary uses its own subset.

use crate::common::{cylinder, perturb, position_of, random_nominal, sphere};
use quadmppi::backend::{BatchPlan, RolloutBatch};
use quadmppi::config::{Lambda, Scenario};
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
        perturb(&mut state, &mut rng, 0.4, 0.6);
        let mut reference = vec![[0.0; NX]; n + 1];
        r.slice_into(at, &mut reference);
        let hover = scenario.model.hover_thrust_n() as f32;
        let nominal = random_nominal(&mut rng, n, hover, |rng| rng.random_range(-0.8..0.8));
        let obstacles = if obstacles {
            // A sphere on the path ahead, a cylinder beside it and a moving sphere, at this
            // vehicle's own places.
            let at = |j: usize| position_of(&reference[j]);
            let (a, b, c) = (at(8 + v % 5), at(15), at(5));
            [
                sphere(a, [0.0; 3], 0.25 + 0.02 * v as f64),
                cylinder([b[0] + 0.6, b[1], 0.0], 0.25, 5.0),
                sphere([c[0] - 1.0, c[1], c[2]], [2.0, 0.0, 0.0], 0.2),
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
