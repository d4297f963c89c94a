//! Flying a fleet: B scenarios in lockstep over one [`Fleet`], each vehicle with its own
//! plant, disturbed world and totals; and the fleets `quadmppi fleet` builds.

use crate::config::Scenario;
use crate::controller::ControlError;
use crate::controller::{StepOutput, StepStats};
use crate::fleet::{Fleet, FleetError};
use crate::harness::sim::{interrupted, Flight, FlightSummary, StepRecord};
use crate::reference::Shape;
use serde::Serialize;
use std::time::Instant;

/// How a fleet's flight went: the fleet's step times and each vehicle's own summary.
#[derive(Clone, Debug, Serialize)]
pub struct FleetSummary {
    /// Vehicles flown.
    pub vehicles: usize,
    /// `cpu` or `gpu`.
    pub backend: String,
    /// The adapter (or CPU) the rollouts ran on.
    pub adapter: String,
    /// True when each step ran the whole fleet as one job; false for the one-by-one
    /// baseline (`--separate`).
    pub batched: bool,
    /// Settings groups: vehicles sharing the cost and sampling settings run as one job, so
    /// a batched step runs this many (1 when all share them).
    pub settings_groups: usize,
    /// Rollouts per vehicle and step K.
    pub samples: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Fleet steps taken (the longest flight's plant steps).
    pub steps: usize,
    /// Median wall time of one fleet step, every active vehicle's rollouts, weighting and
    /// PID together (ms).
    pub ms_per_step_median: f64,
    /// 99th percentile of the same (ms).
    pub ms_per_step_p99: f64,
    /// Sample-steps per second of the fleet: active vehicles × K × N over each step's wall
    /// time, summed over the steps and divided by their total time.
    pub sample_steps_per_s: f64,
    /// Wall time of the whole fleet flight (s), plants included.
    pub wall_time_s: f64,
    /// Vehicles whose flight diverged.
    pub diverged: usize,
    /// Mean over vehicles of the RMS position error (m).
    pub mean_rms_position_error_m: f64,
    /// Largest RMS position error of any vehicle (m).
    pub worst_rms_position_error_m: f64,
    /// Largest position error of any vehicle (m).
    pub worst_max_position_error_m: f64,
    /// Mean over vehicles of the RMS error after loop 1 (m; NaN when a flight is under
    /// one loop).
    pub mean_rms_position_error_after_first_loop_m: f64,
    /// Largest RMS error after loop 1 of any vehicle (m; NaN when every flight is under
    /// one loop).
    pub worst_rms_position_error_after_first_loop_m: f64,
    /// Plant steps inside an obstacle (grown by the vehicle radius), over every vehicle.
    pub collisions: u64,
    /// Vehicles that collided at least once.
    pub vehicles_collided: usize,
    /// Least clearance of any vehicle to its obstacles (m, its radius included); absent
    /// without obstacles.
    pub min_clearance_m: Option<f64>,
    /// Plant steps past a declared limit (`[limits]`), over every vehicle; absent when no
    /// vehicle declares one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit_violations: Option<u64>,
    /// Each vehicle's flight, in fleet order. Its `ms_per_step_*` are the fleet's step
    /// times, which all vehicles share, and its `wall_time_s` the fleet's.
    pub flights: Vec<FlightSummary>,
}

/// Flies `scenarios[b]` as vehicle b of `fleet` (built by [`Fleet::from_scenarios`] from
/// the same scenarios), all in lockstep, calling `observe(b, record)` after each vehicle's
/// plant step. A vehicle stops at the end of its own duration or when it diverges; the
/// others fly on. Vehicle b's flight equals [`crate::harness::sim::fly`] of `scenarios[b]`
/// alone, but for the wall times.
pub fn fly_fleet(
    scenarios: &[Scenario],
    fleet: &mut Fleet,
    mut observe: impl FnMut(usize, &StepRecord),
) -> Result<FleetSummary, FleetError> {
    let b = scenarios.len();
    if b != fleet.len() {
        return Err(FleetError {
            vehicle: None,
            error: Box::new(ControlError::Config(crate::config::ConfigError {
                field: format!("{b} scenarios"),
                reason: format!("were given for a fleet of {}", fleet.len()),
            })),
        });
    }
    for (v, s) in scenarios.iter().enumerate() {
        s.limits
            .check_reference(
                |t| fleet.reference(v).state_at(t),
                s.duration_s,
                s.model.dt_s,
            )
            .map_err(|e| FleetError {
                vehicle: Some(v),
                error: Box::new(ControlError::Config(e)),
            })?;
    }
    let dt = fleet.dt_s();
    let mut flights: Vec<Flight> = scenarios
        .iter()
        .enumerate()
        .map(|(v, s)| Flight::new(s, fleet.reference(v).state_at(0.0)))
        .collect();
    for (v, f) in flights.iter().enumerate() {
        fleet.set_active(v, f.steps > 0);
    }
    let idle = StepOutput {
        control: [0.0; 4],
        pid_thrust: 0.0,
        stats: StepStats::default(),
    };
    let mut measured = vec![crate::state::State::hover_at(nalgebra::Vector3::zeros()); b];
    let mut out = vec![idle; b];
    let mut step_ms = crate::harness::step_times::StepTimes::new();
    let (mut sample_steps, mut busy_s) = (0.0f64, 0.0f64);
    let per_vehicle = (scenarios[0].mppi.samples * scenarios[0].horizon_steps()) as f64;
    let started = Instant::now();
    let longest = flights.iter().map(|f| f.steps).max().unwrap_or(0);
    for i in 0..longest {
        if interrupted() {
            return Err(FleetError {
                vehicle: None,
                error: Box::new(ControlError::Interrupted),
            });
        }
        let active: Vec<usize> = (0..b).filter(|&v| fleet.is_active(v)).collect();
        if active.is_empty() {
            break;
        }
        let t0 = Instant::now();
        for &v in &active {
            measured[v] = flights[v].measure();
        }
        fleet.step(&measured, i as f64 * dt, &mut out)?;
        let elapsed = t0.elapsed().as_secs_f64();
        let ms = elapsed * 1e3;
        step_ms.push(ms);
        sample_steps += active.len() as f64 * per_vehicle;
        busy_s += elapsed;
        for &v in &active {
            let record = flights[v].advance(i, &out[v], ms, fleet.reference(v));
            observe(v, &record);
            if flights[v].diverged || i + 1 >= flights[v].steps {
                fleet.set_active(v, false);
            }
        }
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let info = fleet.backend_info().clone();
    let summaries: Vec<FlightSummary> = flights
        .into_iter()
        .enumerate()
        .map(|(v, f)| f.finish(fleet.reference(v).name(), &info, wall_time_s))
        .collect();
    let mean = |f: fn(&FlightSummary) -> f64| summaries.iter().map(f).sum::<f64>() / b as f64;
    // The worst of the values there are: NaN (no flight has one) rather than −∞.
    let worst = |f: fn(&FlightSummary) -> f64| {
        summaries
            .iter()
            .map(f)
            .filter(|v| !v.is_nan())
            .reduce(f64::max)
            .unwrap_or(f64::NAN)
    };
    Ok(FleetSummary {
        vehicles: b,
        backend: info.kind.name().to_string(),
        adapter: info.adapter.clone(),
        batched: fleet.is_batched(),
        settings_groups: fleet.group_count(),
        samples: scenarios[0].mppi.samples,
        horizon: scenarios[0].horizon_steps(),
        steps: step_ms.count() as usize,
        ms_per_step_median: step_ms.quantile(0.5),
        ms_per_step_p99: step_ms.quantile(0.99),
        sample_steps_per_s: if busy_s > 0.0 {
            sample_steps / busy_s
        } else {
            f64::NAN
        },
        wall_time_s,
        diverged: summaries.iter().filter(|s| s.diverged).count(),
        mean_rms_position_error_m: mean(|s| s.rms_position_error_m),
        worst_rms_position_error_m: worst(|s| s.rms_position_error_m),
        worst_max_position_error_m: worst(|s| s.max_position_error_m),
        mean_rms_position_error_after_first_loop_m: mean(|s| {
            s.rms_position_error_after_first_loop_m
        }),
        worst_rms_position_error_after_first_loop_m: worst(|s| {
            s.rms_position_error_after_first_loop_m
        }),
        collisions: summaries.iter().map(|s| s.collisions).sum(),
        vehicles_collided: summaries.iter().filter(|s| s.collisions > 0).count(),
        min_clearance_m: summaries
            .iter()
            .filter_map(|s| s.min_clearance_m)
            .reduce(f64::min),
        limit_violations: summaries
            .iter()
            .filter_map(|s| s.limit_violations.map(|l| l.total()))
            .reduce(|a, b| a + b),
        flights: summaries,
    })
}

/// The scenarios of a fleet of `vehicles` built from `base`: vehicle b flies shape
/// `shapes[b % len]` (the base's shape when `shapes` is empty) with the base's settings;
/// otherwise as [`fleet_scenarios_from`]. Names are `<base>#b`.
pub fn fleet_scenarios(
    base: &Scenario,
    vehicles: usize,
    spread_m: f64,
    shapes: &[Shape],
) -> Vec<Scenario> {
    let bases: Vec<Scenario> = shapes
        .iter()
        .map(|&shape| {
            let mut s = base.clone();
            s.reference.shape = shape;
            s
        })
        .collect();
    if bases.is_empty() {
        fleet_scenarios_from(std::slice::from_ref(base), vehicles, spread_m)
    } else {
        fleet_scenarios_from(&bases, vehicles, spread_m)
    }
}

/// The scenarios of a fleet of `vehicles`, vehicle b built from `bases[b % len]` (each shape
/// with its own preset's settings, say): seed `base + b`, its path and its obstacles shifted
/// together onto a square grid `spread_m` apart (row-major, centred on the base path), so
/// every vehicle flies its base's course beside the others, and started further along its
/// path ([`start_phase_s`]), so the fleet spreads out along the paths as well as across
/// them. Names are `<base>#b`.
///
/// # Panics
/// When `bases` is empty.
pub fn fleet_scenarios_from(bases: &[Scenario], vehicles: usize, spread_m: f64) -> Vec<Scenario> {
    assert!(
        !bases.is_empty(),
        "a fleet needs at least one base scenario"
    );
    let columns = (vehicles as f64).sqrt().ceil().max(1.0) as usize;
    let rows = vehicles.div_ceil(columns);
    let centre = |count: usize, i: usize| (i as f64 - (count as f64 - 1.0) / 2.0) * spread_m;
    (0..vehicles)
        .map(|b| {
            let base = &bases[b % bases.len()];
            let mut s = base.clone();
            s.name = format!("{}#{b}", base.name);
            s.mppi.seed = base.mppi.seed.wrapping_add(b as u64);
            let shift = [centre(columns, b % columns), centre(rows, b / columns)];
            s.reference.offset_m = [
                base.reference.offset_m[0] + shift[0],
                base.reference.offset_m[1] + shift[1],
            ];
            for o in &mut s.obstacles {
                o.position_m[0] += shift[0];
                o.position_m[1] += shift[1];
            }
            s.reference.phase_s = base.reference.phase_s
                + start_phase_s(base.reference.shape, base.reference.period_s, b, vehicles);
            s
        })
        .collect()
}

/// How far along its path (a fraction of a loop) vehicle `b` of a fleet of `vehicles`
/// starts: `b / vehicles` on a circle or tilted circle, whose points are all alike; on a
/// figure-8, the centre crossing nearest that (0 or ½), its only straight points; 0 on a
/// line, which is flown once.
///
/// A figure-8 started on a lobe begins at full speed, level, where the path asks for up to
/// 51° of tilt: the vehicle falls over 1.5 m behind, and the precise presets' recovery
/// (`mppi.recovery`) then holds it in a cycle about 2.3 m off the path.
///
/// Returned as the phase (s) on a path of `period_s`; on the circles it is
/// `period_s · b / vehicles`, rounded as fleets always were, so a vehicle flies exactly as
/// a controller given that phase alone.
pub fn start_phase_s(shape: Shape, period_s: f64, b: usize, vehicles: usize) -> f64 {
    let vehicles = vehicles.max(1) as f64;
    match shape {
        Shape::Circle | Shape::TiltedCircle => period_s * b as f64 / vehicles,
        Shape::Figure8 => {
            let along = b as f64 / vehicles;
            period_s * ((2.0 * along + 0.5).floor() as u64 % 2) as f64 * 0.5
        }
        Shape::Line => 0.0,
    }
}
