//! Your own path: computed points, written to and read back from a CSV file, and a
//! reference type of your own sampled on demand.
//!
//! The points are a climbing spiral given as positions only (no velocity, no yaw): the
//! velocity comes from central differences, the yaw from the velocity, and the attitude
//! and body rates as for the built-in shapes. Run it with
//! `cargo run --release --example custom_reference -- SECONDS`.

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::ControllerConfig;
use quadmppi::controller::Controller;
use quadmppi::harness::sim::Plant;
use quadmppi::reference::{PathPoint, Reference, ReferenceSource};
use quadmppi::state::State;

/// A spiral of 3 m radius climbing 0.2 m/s from 3 m, one turn per 8 s, every 0.1 s.
fn spiral(seconds: f64) -> Vec<PathPoint> {
    let n = (seconds / 0.1).round() as usize;
    (0..=n)
        .map(|i| {
            let t = i as f64 * 0.1;
            let a = std::f64::consts::TAU * t / 8.0;
            PathPoint {
                t_s: t,
                position_m: [3.0 * a.cos(), 3.0 * a.sin(), 3.0 + 0.2 * t],
                velocity_m_s: None,
                yaw_rad: None,
            }
        })
        .collect()
}

/// Flies `controller` on the library's f64 plant for `seconds`; returns the RMS error (m).
fn fly(controller: &mut Controller, seconds: f64) -> Result<f64, Box<dyn std::error::Error>> {
    let dt = controller.dt_s();
    let mut plant = Plant::new(
        ControllerConfig::default().model,
        controller.reference().state_at(0.0),
    );
    let steps = (seconds / dt).round() as usize;
    let mut sum_sq = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let out = controller.step(&plant.state, t)?;
        plant.step(out.control);
        sum_sq += (plant.state.p - controller.reference().state_at(t + dt).p).norm_squared();
    }
    Ok((sum_sq / steps.max(1) as f64).sqrt())
}

/// A reference of your own: hold a point, level, nose along +x.
struct HoldAt([f64; 3]);

impl ReferenceSource for HoldAt {
    fn state_at(&self, _t: f64) -> State {
        State::hover_at(nalgebra::Vector3::from(self.0))
    }

    fn name(&self) -> String {
        "hold".to_string()
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args().nth(1).map_or(Ok(10.0), |s| s.parse())?;
    let mut config = ControllerConfig::default();
    config.mppi.samples = 256;
    let dt = config.model.dt_s;
    let points = spiral(seconds + 2.0);

    // The same points through a CSV file, the format `quadmppi fly --reference` reads.
    let csv = std::env::temp_dir().join(format!("quadmppi-spiral-{}.csv", std::process::id()));
    let mut text = String::from("t,x,y,z\n");
    for p in &points {
        let [x, y, z] = p.position_m;
        text += &format!("{},{x},{y},{z}\n", p.t_s);
    }
    std::fs::write(&csv, text)?;
    let from_file = Reference::load_csv(&csv, dt)?;
    std::fs::remove_file(&csv)?;
    let from_points = Reference::from_samples(&points, dt)?;
    println!(
        "{}: {} samples every {dt} s, {} s to {} s",
        from_file.name(),
        from_file.len(),
        from_file.start_s(),
        from_file.end_s()
    );

    let cpu = || create_backend(BackendChoice::Cpu);
    let mut controller = Controller::from_config(&config, from_points, cpu()?)?;
    println!(
        "spiral from points: RMS {:.3} m",
        fly(&mut controller, seconds)?
    );
    let mut controller = Controller::from_config(&config, from_file, cpu()?)?;
    println!(
        "spiral from the CSV: RMS {:.3} m",
        fly(&mut controller, seconds)?
    );
    // The same controller can be pointed at another reference between steps.
    controller.set_reference(HoldAt([0.0, 0.0, 2.0]));
    let mut hold = Controller::from_config(&config, HoldAt([0.0, 0.0, 2.0]), cpu()?)?;
    println!(
        "hold at (0, 0, 2) m: RMS {:.3} m",
        fly(&mut hold, seconds.min(3.0))?
    );
    Ok(())
}
