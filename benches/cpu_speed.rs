//! The CPU paths side by side: one batch at a time on each path in turn, so that drifting
//! machine load hits every path alike, for the faithful circle (normalized weighting) and
//! the precise circle (λ = auto). Prints each path's median sample-steps/s and the ratio to
//! `lanes-regen`, the lanes before the noise buffer.
//!
//! `cargo bench --bench cpu_speed [-- SAMPLES ROUNDS]` (defaults 4096, 60).

mod measure;

use measure::{median, numeric_args};
use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::{BatchPlan, RolloutBackend};
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::NX;
use std::time::Instant;

fn main() {
    let args = numeric_args();
    let samples = args.first().copied().unwrap_or(4096);
    let rounds = args.get(1).copied().unwrap_or(60);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let paths = [CpuPath::Lanes, CpuPath::LanesRegen];
    for preset in [Preset::Circle, Preset::PreciseCircle] {
        let mut scenario = preset.scenario();
        scenario.mppi.samples = samples;
        let n = scenario.mppi.horizon;
        let r = Reference::generate(&scenario.reference, 10.0, scenario.model.dt_s);
        let mut reference = vec![[0.0; NX]; n + 1];
        r.slice_into(40, &mut reference);
        let state = r.sample(40).to_f32();
        let hover = scenario.model.hover_thrust_n() as f32;
        let nominal = vec![[hover, 0.0, 0.0, 0.0]; n];
        let plan = BatchPlan::from_config(&scenario.controller_config());
        let mut backends: Vec<CpuBackend> = paths
            .iter()
            .map(|&p| CpuBackend::with_path(p, threads))
            .collect();
        let mut times = vec![Vec::new(); paths.len()];
        let mut update = vec![[0.0f32; 4]; n];
        for round in 0..rounds + 2 {
            let batch = plan.batch(&state, &nominal, &reference, &[], round as u64, nominal[0]);
            for (b, t) in backends.iter_mut().zip(times.iter_mut()) {
                let t0 = Instant::now();
                b.run_batch(&batch, &mut update).unwrap();
                if round >= 2 {
                    t.push(t0.elapsed().as_secs_f64());
                }
            }
        }
        let rates: Vec<f64> = times
            .iter_mut()
            .map(|t| (samples * n) as f64 / median(t))
            .collect();
        let line: Vec<String> = paths
            .iter()
            .zip(&rates)
            .map(|(p, r)| format!("{} {r:.3e}", p.name()))
            .collect();
        println!(
            "{} K = {samples}, N = {n}: sample-steps/s {}; lanes / lanes-regen {:.2}×",
            preset.name(),
            line.join(", "),
            rates[0] / rates[1]
        );
    }
}
