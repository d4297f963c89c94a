//! A fleet of B vehicles on the CPU backend: `run_fleet` against the same B batches run one
//! by one through `run_batch`, timed in alternation so that drifting machine load hits both
//! alike. Prints the median time of each, the throughput in sample-steps/s and the ratio.
//!
//! `cargo bench --bench fleet [-- VEHICLES SAMPLES ROUNDS]` (defaults 64, 500, 40).

mod measure;

use measure::{median, numeric_args};
use quadmppi::backend::cpu::CpuBackend;
use quadmppi::backend::{BatchPlan, RolloutBackend, RolloutBatch};
use quadmppi::config::Scenario;
use quadmppi::kernels::reduce::WeightStats;
use quadmppi::kernels::rng::seed_key;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::{ControlF32, StateF32, NX};
use std::time::Instant;

/// One vehicle's inputs, at its own point of the path.
struct Vehicle {
    state: StateF32,
    nominal: Vec<ControlF32>,
    reference: Vec<StateF32>,
}

fn vehicles(scenario: &Scenario, count: usize) -> Vec<Vehicle> {
    let n = scenario.mppi.horizon;
    let r = Reference::generate(&scenario.reference, 40.0, scenario.model.dt_s);
    let hover = scenario.model.hover_thrust_n() as f32;
    (0..count)
        .map(|v| {
            let at = 7 * v;
            let mut reference = vec![[0.0; NX]; n + 1];
            r.slice_into(at, &mut reference);
            let mut state = r.sample(at).to_f32();
            state[0] += 0.01 * (v % 10) as f32;
            Vehicle {
                state,
                nominal: vec![[hover, 0.0, 0.0, 0.0]; n],
                reference,
            }
        })
        .collect()
}

fn batches<'a>(scenario: &Scenario, fleet: &'a [Vehicle], iteration: u64) -> Vec<RolloutBatch<'a>> {
    let mut plan = BatchPlan::from_config(&scenario.controller_config());
    fleet
        .iter()
        .enumerate()
        .map(|(v, x)| {
            plan.rollout.seed = seed_key(v as u64);
            plan.batch(
                &x.state,
                &x.nominal,
                &x.reference,
                &[],
                iteration,
                x.nominal[0],
            )
        })
        .collect()
}

/// CPU time of the whole process so far (s), where /proc reports it: what the threads ran,
/// spinning included, whatever else the machine runs.
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = &s[s.rfind(')')? + 2..];
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

fn main() {
    let args = numeric_args();
    let count = args.first().copied().unwrap_or(64);
    let samples = args.get(1).copied().unwrap_or(500);
    let rounds = args.get(2).copied().unwrap_or(40);
    for preset in [Preset::Circle, Preset::PreciseCircle] {
        let mut scenario = preset.scenario();
        scenario.mppi.samples = samples;
        let n = scenario.mppi.horizon;
        let fleet = vehicles(&scenario, count);
        let mut one_by_one = CpuBackend::new();
        let mut together = CpuBackend::new();
        let mut updates = vec![[0.0f32; 4]; count * n];
        let mut stats = vec![WeightStats::default(); count];
        let (mut t_batch, mut t_fleet) = (Vec::new(), Vec::new());
        let (mut cpu_batch, mut cpu_fleet) = (0.0, 0.0);
        for round in 0..rounds + 2 {
            let b = batches(&scenario, &fleet, round as u64);
            let (t0, c0) = (Instant::now(), cpu_s());
            for (batch, (u, s)) in b.iter().zip(updates.chunks_mut(n).zip(stats.iter_mut())) {
                *s = one_by_one.run_batch(batch, u).unwrap();
            }
            let batch_s = t0.elapsed().as_secs_f64();
            let (t0, c1) = (Instant::now(), cpu_s());
            together.run_fleet(&b, &mut updates, &mut stats).unwrap();
            let fleet_s = t0.elapsed().as_secs_f64();
            let c2 = cpu_s();
            // Two warm-up rounds.
            if round >= 2 {
                t_batch.push(batch_s);
                t_fleet.push(fleet_s);
                cpu_batch += c1 - c0;
                cpu_fleet += c2 - c1;
            }
        }
        let ratios: Vec<f64> = t_batch.iter().zip(&t_fleet).map(|(b, f)| b / f).collect();
        let (b, f) = (median(&mut t_batch), median(&mut t_fleet));
        let steps = (count * samples * n) as f64;
        println!(
            "{}: B = {count}, K = {samples}, N = {n}: one by one {:.3} ms ({:.3e} sample-steps/s), fleet {:.3} ms ({:.3e} sample-steps/s); fleet / one by one {:.2}× (median of per-round ratios {:.2}×); CPU time per round one by one {:.2} ms, fleet {:.2} ms",
            preset.name(),
            b * 1e3,
            steps / b,
            f * 1e3,
            steps / f,
            b / f,
            median(&mut ratios.clone()),
            cpu_batch / rounds as f64 * 1e3,
            cpu_fleet / rounds as f64 * 1e3
        );
    }
}
