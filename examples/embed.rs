//! The controller in a loop you own: your plant, your clock, your state estimate.
//!
//! Each period the loop hands the controller the measured state and the time, reads the
//! control (thrust in N, body-rate commands in rad/s) and applies it to its own plant
//! model, here a crude semi-implicit Euler integration of a vehicle 8 % heavier than the
//! controller's model. Run it with `cargo run --release --example embed -- SECONDS`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::{ControllerConfig, ReferenceConfig};
use quadmppi::controller::Controller;
use quadmppi::reference::Reference;
use quadmppi::state::State;

/// The user's plant: not the controller's model (heavier, Euler with 10 substeps).
fn my_plant(mut s: State, u: [f64; 4], dt: f64) -> State {
    let (mass, gravity, drag, tau, damping) = (1.3, 9.81, 0.1, 0.1, 0.15);
    let h = dt / 10.0;
    for _ in 0..10 {
        let attitude = UnitQuaternion::from_quaternion(s.q);
        let thrust = attitude * Vector3::new(0.0, 0.0, u[0]);
        let acceleration = thrust / mass - Vector3::new(0.0, 0.0, gravity) - s.v * (drag / mass);
        s.v += acceleration * h;
        s.p += s.v * h;
        let commanded = Vector3::new(u[1], u[2], u[3]);
        s.w += ((commanded - s.w) / tau - s.w * damping) * h;
        // q̇ = ½ q ⊗ (0, ω), ω in the body frame.
        let dq = s.q * Quaternion::new(0.0, s.w.x, s.w.y, s.w.z) * 0.5;
        s.q = (s.q + dq * h).normalize();
    }
    s
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args().nth(1).map_or(Ok(10.0), |s| s.parse())?;
    // The paper's model, cost, sampling and PID (its circle preset); nothing about flights.
    let mut config = ControllerConfig::default();
    config.mppi.samples = 256;
    let dt = config.model.dt_s;
    // A 4 m circle at 4 m altitude, one loop per 5 s, sampled a horizon past the end.
    let reference = Reference::generate(&ReferenceConfig::default(), seconds + 2.0, dt);
    let backend = create_backend(BackendChoice::Cpu)?;
    let mut controller = Controller::from_config(&config, reference, backend)?;

    let mut state = controller.reference().state_at(0.0);
    let steps = (seconds / dt).round() as usize;
    let mut sum_sq = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let out = controller.step(&state, t)?;
        state = my_plant(state, out.control, dt);
        let error = (state.p - controller.reference().state_at(t + dt).p).norm();
        sum_sq += error * error;
        if i % 20 == 0 {
            println!(
                "t {:5.2} s  thrust {:5.2} N  rates ({:+.2}, {:+.2}, {:+.2}) rad/s  error {error:.3} m",
                t, out.control[0], out.control[1], out.control[2], out.control[3]
            );
        }
    }
    println!(
        "{steps} steps, RMS position error {:.3} m",
        (sum_sq / steps.max(1) as f64).sqrt()
    );
    Ok(())
}
