//! A fleet in a loop you own: B vehicles, each with its own path and plant, whose
//! rollouts run as one job per control step on one backend.
//!
//! Every vehicle shares the controller settings (model, cost, sampling, PID) and keeps
//! its own nominal, PID state, seed and reference: here circles side by side, each
//! started at another point of its loop. Run it with
//! `cargo run --release --example fleet -- VEHICLES SECONDS [cpu|gpu|auto]`.

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::{ControllerConfig, ReferenceConfig};
use quadmppi::controller::StepOutput;
use quadmppi::fleet::Fleet;
use quadmppi::harness::sim::Plant;
use quadmppi::reference::{Reference, ReferenceSource};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let vehicles: usize = args.next().map_or(Ok(4), |s| s.parse())?;
    let seconds: f64 = args.next().map_or(Ok(5.0), |s| s.parse())?;
    let backend = match args.next().as_deref() {
        None | Some("cpu") => BackendChoice::Cpu,
        Some("gpu") => BackendChoice::Gpu,
        Some("auto") => BackendChoice::Auto,
        Some(other) => return Err(format!("unknown backend {other:?} (cpu, gpu or auto)").into()),
    };
    let mut config = ControllerConfig::default(); // the paper's circle preset
    config.mppi.samples = 500;
    let dt = config.model.dt_s;
    // Vehicle b: its own seed, its circle 10 m east of the last, started b/B of a loop on.
    let members = (0..vehicles)
        .map(|b| {
            let mut c = config.clone();
            c.mppi.seed = b as u64;
            let path = ReferenceConfig {
                offset_m: [10.0 * b as f64, 0.0],
                phase_s: 5.0 * b as f64 / vehicles as f64,
                ..ReferenceConfig::default()
            };
            let reference = Reference::generate(&path, seconds + 2.0, dt);
            (c, Box::new(reference) as Box<dyn ReferenceSource>)
        })
        .collect();
    let mut fleet = Fleet::from_configs(members, create_backend(backend)?)?;
    // Your vehicles; here the library's f64 plant stands in for each.
    let mut plants: Vec<Plant> = (0..vehicles)
        .map(|b| Plant::new(config.model.clone(), fleet.reference(b).state_at(0.0)))
        .collect();
    let idle = StepOutput {
        control: [0.0; 4],
        pid_thrust: 0.0,
        stats: Default::default(),
    };
    let mut out = vec![idle; vehicles];
    let mut sum_sq = vec![0.0; vehicles];
    let steps = (seconds / dt).round() as usize;
    let started = std::time::Instant::now();
    for i in 0..steps {
        let t = i as f64 * dt;
        let states: Vec<_> = plants.iter().map(|p| p.state).collect();
        fleet.step(&states, t, &mut out)?;
        for (b, plant) in plants.iter_mut().enumerate() {
            plant.step(out[b].control);
            let error = (plant.state.p - fleet.reference(b).state_at(t + dt).p).norm();
            sum_sq[b] += error * error;
        }
    }
    let per_step = started.elapsed().as_secs_f64() * 1e3 / steps as f64;
    println!(
        "{vehicles} vehicles on {} ({}), {steps} steps, {per_step:.2} ms per fleet step",
        fleet.backend_info().kind.name(),
        fleet.backend_info().adapter
    );
    for (b, s) in sum_sq.iter().enumerate() {
        let rms = (s / steps as f64).sqrt();
        println!("vehicle {b}: RMS error {rms:.3} m");
        if rms.is_nan() || rms >= 0.6 {
            return Err(format!("vehicle {b} lost its path (RMS {rms:.3} m)").into());
        }
    }
    Ok(())
}
