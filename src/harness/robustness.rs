//! `quadmppi robustness`: one scenario flown over a grid of disturbances and seeds, the
//! whole grid as one fleet (or one flight after another, the baseline).

use crate::backend::{BackendError, RolloutBackend};
use crate::config::{DisturbanceConfig, Scenario};
use crate::controller::{ControlError, Controller};
use crate::fleet::{Fleet, FleetError};
use crate::harness::fleet::fly_fleet;
use crate::harness::sim::{fly, FlightSummary};
use serde::Serialize;

/// Mass errors of the grid (fraction).
pub const MASS_ERRORS: [f64; 3] = [-0.2, 0.0, 0.2];
/// Mean winds of the grid (m/s); each comes with gusts of a third of it.
pub const WINDS: [f64; 3] = [0.0, 3.0, 6.0];
/// Sensor noise levels of the grid (m).
pub const SENSOR_NOISE: [f64; 3] = [0.0, 0.02, 0.05];
/// Control delays of the grid (steps).
pub const DELAYS: [usize; 3] = [0, 1, 2];

/// One disturbance setting of the grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Case {
    /// Plant mass relative to the model.
    pub mass_error: f64,
    /// Mean wind (m/s).
    pub wind_m_s: f64,
    /// Gust standard deviation (m/s).
    pub gust_m_s: f64,
    /// Position sensor noise (m).
    pub sensor_noise_m: f64,
    /// Control delay (steps).
    pub delay_steps: usize,
}

impl Case {
    fn apply(&self, d: &mut DisturbanceConfig) {
        d.mass_error = self.mass_error;
        d.wind_m_s = self.wind_m_s;
        d.gust_m_s = self.gust_m_s;
        d.sensor_noise_m = self.sensor_noise_m;
        d.delay_steps = self.delay_steps;
    }
}

/// The full 3⁴ grid, or with `axes_only` the undisturbed case and each factor alone.
pub fn grid(axes_only: bool) -> Vec<Case> {
    let case = |m: f64, w: f64, s: f64, d: usize| Case {
        mass_error: m,
        wind_m_s: w,
        gust_m_s: w / 3.0,
        sensor_noise_m: s,
        delay_steps: d,
    };
    if axes_only {
        let mut v = vec![case(0.0, 0.0, 0.0, 0)];
        v.extend(
            MASS_ERRORS
                .iter()
                .filter(|&&m| m != 0.0)
                .map(|&m| case(m, 0.0, 0.0, 0)),
        );
        v.extend(
            WINDS
                .iter()
                .filter(|&&w| w != 0.0)
                .map(|&w| case(0.0, w, 0.0, 0)),
        );
        v.extend(
            SENSOR_NOISE
                .iter()
                .filter(|&&s| s != 0.0)
                .map(|&s| case(0.0, 0.0, s, 0)),
        );
        v.extend(
            DELAYS
                .iter()
                .filter(|&&d| d != 0)
                .map(|&d| case(0.0, 0.0, 0.0, d)),
        );
        return v;
    }
    let mut v = Vec::with_capacity(81);
    for &m in &MASS_ERRORS {
        for &w in &WINDS {
            for &s in &SENSOR_NOISE {
                for &d in &DELAYS {
                    v.push(case(m, w, s, d));
                }
            }
        }
    }
    v
}

/// One case over all seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    /// The disturbance.
    #[serde(flatten)]
    pub case: Case,
    /// Seeds flown.
    pub seeds: usize,
    /// Mean over seeds of the RMS position error after loop 1 (m).
    pub rms_position_error_after_first_loop_m: f64,
    /// Largest position error after loop 1 over all seeds (m).
    pub max_position_error_after_first_loop_m: f64,
    /// Seeds whose flight diverged.
    pub diverged: usize,
    /// Mean speed over seeds (km/h).
    pub mean_speed_kmh: f64,
    /// Plant steps past a declared limit, summed over seeds; absent when none is declared.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limit_violations: Option<u64>,
}

/// The scenario of every case and seed, case-major: `scenario` with the case's
/// disturbance and the seed `scenario.mppi.seed + seed` for seed in `0..seeds`.
pub fn flights(scenario: &Scenario, cases: &[Case], seeds: usize) -> Vec<Scenario> {
    cases
        .iter()
        .flat_map(|case| {
            (0..seeds).map(move |seed| {
                let mut s = scenario.clone();
                case.apply(&mut s.disturbance);
                s.mppi.seed = scenario.mppi.seed.wrapping_add(seed as u64);
                s
            })
        })
        .collect()
}

/// The grid's rows from its flights' summaries (in [`flights`]' order).
pub fn rows(cases: &[Case], seeds: usize, flown: &[FlightSummary]) -> Vec<Row> {
    cases
        .iter()
        .zip(flown.chunks(seeds))
        .map(|(case, runs)| {
            let (mut rms, mut max, mut diverged, mut speed) = (0.0, 0.0f64, 0, 0.0);
            for (seed, f) in runs.iter().enumerate() {
                rms += f.rms_position_error_after_first_loop_m / seeds as f64;
                // NaN (a flight under one loop) must stay NaN, not read as 0 m.
                max = if seed == 0 {
                    f.max_position_error_after_first_loop_m
                } else {
                    max.max(f.max_position_error_after_first_loop_m)
                };
                diverged += usize::from(f.diverged);
                speed += f.mean_speed_kmh / seeds as f64;
            }
            Row {
                case: *case,
                seeds,
                rms_position_error_after_first_loop_m: rms,
                max_position_error_after_first_loop_m: max,
                diverged,
                mean_speed_kmh: speed,
                limit_violations: runs
                    .iter()
                    .filter_map(|f| f.limit_violations.map(|l| l.total()))
                    .reduce(|a, b| a + b),
            }
        })
        .collect()
}

/// Flies `scenario` for every case and seed `0..seeds` (offset by the scenario's seed),
/// all of them as one [`Fleet`] on `backend`: one batched job of every flight's rollouts
/// per control step. `progress(done, total)` follows the fleet's steps.
pub fn run(
    scenario: &Scenario,
    cases: &[Case],
    seeds: usize,
    backend: Box<dyn RolloutBackend>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Row>, FleetError> {
    let scenarios = flights(scenario, cases, seeds);
    let mut fleet = Fleet::from_scenarios(&scenarios, backend)?;
    let total = scenario.steps();
    let summary = fly_fleet(&scenarios, &mut fleet, |b, r| {
        if b == 0 || r.step + 1 == total {
            progress(r.step + 1, total);
        }
    })?;
    Ok(rows(cases, seeds, &summary.flights))
}

/// [`run`] one flight after another, each with its own controller on a backend from
/// `make_backend`: the results are the same (bit for bit on the CPU); the baseline that
/// `quadmppi robustness --one-by-one` times. `progress(done, total)` counts flights.
pub fn run_one_by_one(
    scenario: &Scenario,
    cases: &[Case],
    seeds: usize,
    mut make_backend: impl FnMut() -> Result<Box<dyn RolloutBackend>, BackendError>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<Row>, ControlError> {
    let scenarios = flights(scenario, cases, seeds);
    let mut flown = Vec::with_capacity(scenarios.len());
    for (i, s) in scenarios.iter().enumerate() {
        let mut controller = Controller::new(s, make_backend()?)?;
        flown.push(fly(s, &mut controller, |_| {})?);
        progress(i + 1, scenarios.len());
    }
    Ok(rows(cases, seeds, &flown))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grids_have_the_documented_sizes() {
        assert_eq!(grid(false).len(), 81);
        let axes = grid(true);
        assert_eq!(axes.len(), 9);
        assert_eq!(
            axes[0],
            Case {
                mass_error: 0.0,
                wind_m_s: 0.0,
                gust_m_s: 0.0,
                sensor_noise_m: 0.0,
                delay_steps: 0
            }
        );
        assert!(grid(false).iter().any(|c| c.mass_error == 0.2
            && c.wind_m_s == 6.0
            && c.gust_m_s == 2.0
            && c.delay_steps == 2));
    }
}
