//! Shared by the benches: one batch from the circle preset, and the backends to time.

#![allow(dead_code)] // Each bench binary uses its own subset.

use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::gpu::{GpuBackend, GpuOptions};
use quadmppi::backend::{BatchPlan, RolloutBackend, RolloutBatch};
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::{ControlF32, StateF32, NX};

/// Inputs of one batch on the circle, 2 s in.
pub struct Inputs {
    pub scenario: quadmppi::config::Scenario,
    pub state: StateF32,
    pub nominal: Vec<ControlF32>,
    pub reference: Vec<StateF32>,
}

impl Inputs {
    pub fn new(horizon: usize) -> Self {
        let mut scenario = Preset::Circle.scenario();
        scenario.mppi.horizon = horizon;
        let r = Reference::generate(&scenario.reference, 10.0, scenario.model.dt_s);
        let mut reference = vec![[0.0; NX]; horizon + 1];
        r.slice_into(40, &mut reference);
        let hover = scenario.model.hover_thrust_n() as f32;
        Self {
            state: r.sample(40).to_f32(),
            nominal: vec![[hover, 0.0, 0.0, 0.0]; horizon],
            reference,
            scenario,
        }
    }

    pub fn batch(&self, samples: usize, iteration: u64) -> RolloutBatch<'_> {
        let mut plan = BatchPlan::from_config(&self.scenario.controller_config());
        plan.rollout.samples = samples as u32;
        plan.rollout.horizon = self.nominal.len() as u32;
        plan.batch(
            &self.state,
            &self.nominal,
            &self.reference,
            &[],
            iteration,
            self.nominal[0],
        )
    }
}

/// The backends to compare, each made once: CPU lanes, CPU scalar, and the GPU when found.
pub fn backends() -> Vec<(String, Box<dyn RolloutBackend>)> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut v: Vec<(String, Box<dyn RolloutBackend>)> = vec![
        (
            "cpu".to_string(),
            Box::new(CpuBackend::with_path(CpuPath::Lanes, threads)),
        ),
        (
            "cpu-scalar".to_string(),
            Box::new(CpuBackend::with_path(CpuPath::Scalar, 1)),
        ),
    ];
    match GpuBackend::new_best(GpuOptions::default()) {
        Ok(g) => v.push(("gpu".to_string(), Box::new(g))),
        Err(e) => eprintln!("!!!!!!!! GPU BENCH SKIPPED: {e}"),
    }
    v
}
