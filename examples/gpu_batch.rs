//! One batch of rollouts through the backend trait, on the GPU (WGSL) and on the CPU: the
//! same inputs give the same update. This is the layer below the controller, for users
//! who want the rollouts and weighting without the MPPI loop around them.
//! Run it with `cargo run --release --example gpu_batch -- SAMPLES`.

use quadmppi::backend::cpu::CpuBackend;
use quadmppi::backend::gpu::{GpuBackend, GpuOptions};
use quadmppi::backend::{BatchPlan, RolloutBackend};
use quadmppi::config::ControllerConfig;
use quadmppi::reference::{Reference, ReferenceSource};
use quadmppi::state::{ControlF32, NX};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let samples: usize = match std::env::args().nth(1) {
        Some(s) => s.parse()?,
        None => 1024,
    };
    let mut config = ControllerConfig::default();
    config.mppi.samples = samples;
    let n = config.mppi.horizon;
    let hover = config.model.hover_thrust_n() as f32;
    // Inputs: the circle 2 s in, the vehicle on it, the nominal at hover.
    let reference = Reference::generate(&Default::default(), 10.0, config.model.dt_s);
    let mut slice = vec![[0.0f32; NX]; n + 1];
    reference.horizon_into(2.0, config.model.dt_s, &mut slice);
    let state = reference.state_at(2.0).to_f32();
    let nominal: Vec<ControlF32> = vec![[hover, 0.0, 0.0, 0.0]; n];
    // What the configuration fixes about every batch, then this step's inputs.
    let plan = BatchPlan::from_config(&config);
    let batch = plan.batch(&state, &nominal, &slice, &[], 0, nominal[0]);

    let mut backends: Vec<Box<dyn RolloutBackend>> = vec![Box::new(CpuBackend::new())];
    match GpuBackend::new_best(GpuOptions::default()) {
        Ok(g) => backends.push(Box::new(g)),
        Err(e) if std::env::var("CI").is_ok() => return Err(e.into()),
        Err(e) => eprintln!("no GPU backend ({e}); the CPU only"),
    }
    let mut updates = Vec::new();
    for backend in &mut backends {
        let mut update = vec![[0.0f32; 4]; n];
        let stats = backend.run_batch(&batch, &mut update)?;
        let info = backend.info();
        println!(
            "{} ({}): K = {samples}, min cost {:.2}, ESS {:.1}, first update [{:+.4}, {:+.4}, {:+.4}, {:+.4}]",
            info.kind.name(),
            info.adapter,
            stats.min_cost,
            stats.effective_sample_size,
            update[0][0],
            update[0][1],
            update[0][2],
            update[0][3]
        );
        updates.push(update);
    }
    if let [cpu, gpu] = &updates[..] {
        let worst = cpu
            .iter()
            .flatten()
            .zip(gpu.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        println!("largest CPU-GPU difference in the update: {worst:e}");
    }
    Ok(())
}
