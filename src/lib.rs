//! # quadmppi
//!
//! Model Predictive Path Integral (MPPI) control of quadrotors, after "Model Predictive
//! Path Integral Control for Agile Unmanned Aerial Vehicles" (MPPI + altitude PID), with
//! the rollouts written once as WGSL compute kernels and once as their CPU twins.
//!
//! ## Frames, units, layout
//! - World frame: x, y horizontal, z up; gravity (0, 0, −9.81) m/s².
//! - State (13, [`state`]): position p (m, world), attitude q (w, x, y, z; body → world),
//!   velocity v (m/s, world), body rates ω (rad/s, body).
//! - Control (4): total thrust F (N, along body +z), desired body rates ω_d (rad/s).
//! - Time step 0.05 s (20 Hz) for the controller, the rollouts and the plant.
//!
//! ## Pieces
//! - [`config`]: plain, documented, validated configuration; [`presets`]: the paper's three.
//! - [`reference`]: circle, figure-8, tilted circle.
//! - [`kernels`]: the rollout math (noise, dynamics, cost, rollout, reduction), the CPU
//!   twins of the WGSL shaders.
//! - [`backend`]: where a batch of rollouts runs; [`controller`]: MPPI + [`pid`].
//! - [`sim`]: the f64 plant and the closed loop; [`report`]: logs and summaries.
//!
//! ## Example
//! ```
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
//! ```

pub mod backend;
pub mod bench;
pub mod config;
pub mod controller;
pub mod disturbance;
pub mod kernels;
pub mod pid;
pub mod presets;
pub mod recovery;
pub mod reference;
pub mod report;
pub mod robustness;
pub mod scenario_file;
pub mod sim;
pub mod state;

/// Compiles and runs the examples in README.md as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
