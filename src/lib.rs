//! # quadmppi
//!
//! Model Predictive Path Integral (MPPI) control of quadrotors, after "Model Predictive
//! Path Integral Control for Agile Unmanned Aerial Vehicles" (MPPI + altitude PID), with
//! the rollouts written once as WGSL compute kernels and once as their CPU twins.
//!
//! ## Embedding the controller
//! A [`config::ControllerConfig`] (model, cost, sampling, PID), a reference sampled on
//! demand ([`reference::ReferenceSource`]: the built-in shapes, your own points or CSV
//! file, or a type of your own) and a rollout backend make a [`controller::Controller`].
//! The loop is yours: each period `model.dt_s`, hand it the measured state and the time,
//! and apply the control it returns to your vehicle.
//! ```
//! # #[cfg(feature = "harness")]
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use quadmppi::backend::{create_backend, BackendChoice};
//! use quadmppi::config::{ControllerConfig, ReferenceConfig};
//! use quadmppi::controller::Controller;
//! use quadmppi::reference::{Reference, ReferenceSource};
//! use quadmppi::harness::sim::Plant;
//!
//! let mut config = ControllerConfig::default(); // the paper's circle preset
//! config.mppi.samples = 64;
//! let dt = config.model.dt_s;
//! let reference = Reference::generate(&ReferenceConfig::default(), 3.0, dt);
//! let backend = create_backend(BackendChoice::Cpu)?;
//! let mut controller = Controller::from_config(&config, reference, backend)?;
//! // Your vehicle; here the library's f64 plant stands in for it.
//! let mut plant = Plant::new(config.model.clone(), controller.reference().state_at(0.0));
//! for i in 0..40 {
//!     let out = controller.step(&plant.state, i as f64 * dt)?;
//!     plant.step(out.control); // thrust (N), body-rate commands (rad/s)
//! }
//! let error = (plant.state.p - controller.reference().state_at(2.0).p).norm();
//! assert!(error < 1.0, "{error}");
//! # Ok(())
//! # }
//! # #[cfg(not(feature = "harness"))]
//! # fn main() {}
//! ```
//! Obstacles seen between steps go in with [`controller::Controller::set_obstacles`].
//! Many vehicles at once go in a [`fleet::Fleet`]: one backend, every vehicle's rollouts
//! one job per step, each vehicle flying as it would alone.
//! The examples `embed`, `custom_reference`, `gpu_batch` and `fleet` show each piece at
//! length.
//!
//! ## Cargo features
//! `gpu` (the wgpu backend, `backend::gpu`), `harness` (the plant, closed loop,
//! disturbances, scenario files, bench and robustness: `harness`), `plots` (figures and the
//! animation) and `cli` (the `quadmppi` binary) are on by default. Without them
//! (`default-features = false`) the crate is the CPU-only controller and nothing else,
//! with no rand, toml, clap, indicatif, ctrlc, plotters or wgpu among its dependencies.
//!
//! ## Frames, units, layout
//! - World frame: x, y horizontal, z up; gravity (0, 0, −9.81) m/s².
//! - State (13, [`state`]): position p (m, world), attitude q (w, x, y, z; body → world),
//!   velocity v (m/s, world), body rates ω (rad/s, body).
//! - Control (4): total thrust F (N, along body +z), desired body rates ω_d (rad/s).
//! - Time step `model.dt_s`, 0.05 s (20 Hz) by default, for the controller, the rollouts
//!   and the plant; up to the body-rate time constant (0.1 s by default).
//!
//! ## Pieces
//! - [`config`]: plain, documented, validated configuration; [`presets`]: the paper's three.
//! - [`reference`](mod@reference): circle, figure-8, tilted circle, line, and a user's own path.
//! - [`kernels`]: the rollout math (noise, dynamics, cost, rollout, reduction), the CPU
//!   twins of the WGSL shaders.
//! - [`backend`]: where a batch of rollouts runs; [`controller`]: MPPI + [`pid`];
//!   [`fleet`]: many controllers over one backend.
//! - [`harness`]: what flies and measures it: [`harness::sim`] (the f64 plant and the
//!   closed loop), disturbances, scenario files, bench, robustness, and [`harness::report`]
//!   (logs, summaries, figures).
//!
//! ## Flying a scenario with the harness
//! ```
//! # #[cfg(feature = "harness")] {
//! use quadmppi::{backend, controller::Controller, presets::Preset, sim};
//!
//! let mut scenario = Preset::Circle.scenario();
//! scenario.duration_s = 2.0;
//! scenario.mppi.samples = 64;
//! let backend = backend::create_backend(backend::BackendChoice::Cpu).unwrap();
//! let mut controller = Controller::new(&scenario, backend).unwrap();
//! let summary = sim::fly(&scenario, &mut controller, |_| {}).unwrap();
//! assert!(!summary.diverged);
//! assert_eq!(summary.steps, 40);
//! # }
//! ```

#![warn(missing_docs)]

// The controller a user embeds: configuration, reference, kernels, backends, MPPI + PID.
pub mod backend;
pub mod config;
pub mod controller;
pub mod delay;
pub mod fleet;
pub mod helpers;
pub mod kernels;
pub mod observer;
pub mod overrides;
pub mod pid;
pub mod presets;
pub mod recovery;
pub mod reference;
pub mod state;

// The harness that flies, measures and draws it.
#[cfg(feature = "harness")]
pub mod harness;

/// The linear-algebra crate [`state::State`] is made of (`Vector3`, `Quaternion`), so an
/// embedder builds states with the very version the crate uses.
pub use nalgebra;

/// The harness's modules at their earlier paths (`quadmppi::harness::sim`, …), so code written
/// before the split keeps compiling.
#[cfg(feature = "harness")]
pub use harness::{bench, disturbance, report, robustness, scenario_file, sim};

/// Compiles and runs the examples in README.md as doctests.
#[doc = include_str!("../README.md")]
#[cfg(all(doctest, feature = "harness"))]
pub struct ReadmeDoctests;

/// Compiles and runs the Rust examples of docs/embedding.md as doctests.
#[doc = include_str!("../docs/embedding.md")]
#[cfg(all(doctest, feature = "harness"))]
pub struct EmbeddingDoctests;

/// Compiles and runs the Rust examples of docs/fleets.md as doctests.
#[doc = include_str!("../docs/fleets.md")]
#[cfg(all(doctest, feature = "harness"))]
pub struct FleetsDoctests;
