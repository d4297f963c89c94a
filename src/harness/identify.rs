//! A vehicle identified from a flight log: the mass (thrust scale), the linear drag per
//! body axis, the body-rate response's time constant and damping, the thrust lag and the
//! command delay, by linear least squares on the model's own equations and, where one step
//! cannot tell, by what predicts the log best over 1 s.
//!
//! The log is a CSV with a header naming at least `t_s`, the state (`px py pz qw qx qy qz
//! vx vy vz wx wy wz`) and the command (`thrust_n rate_cmd_x rate_cmd_y rate_cmd_z`), one
//! row per control step at a uniform step: the state measured at `t_s` and the command
//! sent then, before any delay. Other columns are ignored. `fly --out`'s `flight.csv`,
//! whose rows hold the state after each step and the command applied over it (its `step`
//! and `ref_px` columns tell it), is read with each command moved to the row before.
//!
//! - Body rates: under a held command the model's response over a step h is exactly
//!   ω⁺ = α·ω + β·u with α = e^(−a·h), a = 1/τ + c and β = (1 − α)/(1 + c·τ), fitted over
//!   the three axes with the command sent d steps before.
//! - Translation: the mean acceleration over a step, (v⁺ − v)/h + g·e₃, is fitted as
//!   F·z̄/m − Σⱼ (dⱼ/m)·(b̄ⱼ·v̄)·b̄ⱼ + b, with F the (delayed) thrust command, b̄ⱼ the body
//!   axes (z̄ the thrust's) and v̄ the velocity averaged over the step, dⱼ the drag along
//!   body axis j, and b a steady horizontal acceleration the model does not have (wind's
//!   drag), reported beside the vehicle. Vertically the hover balance sets the thrust
//!   scale, so a thrust bias becomes part of the mass. The drag's least axis becomes
//!   `linear_drag`, the rest `body_drag`; an axis the log hardly moves along takes the
//!   others' mean, and the result says so ([`Identified::assumed`]).
//! - The delay and the rate loop: both fits are made for each d in 0 … [`MAX_DELAY_STEPS`];
//!   beside the fitted rate time constant and damping, a grid of undamped ones is tried,
//!   and the vehicle whose 1 s open-loop predictions from the logged states land closest
//!   wins (a rate loop that is not first order, as RotorPy's ringing crazyflie, fits one
//!   step best with a lag that predicts worse).
//! - Thrust lag: the translation fit is made with the thrust the motors give under each
//!   lag of a grid (none, 2 ms to 0.5 s, then finer about the best), and the lag leaving
//!   the least residual is kept, at each delay.
//!
//! A log that does not excite a parameter is refused naming it.

mod log;
mod sensitivity;

pub use log::*;
pub use sensitivity::*;

use crate::config::{ModelConfig, RateResponse, VehicleConfig};
use crate::state::State;
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};

/// Longest command delay tried (steps).
pub const MAX_DELAY_STEPS: usize = 10;

/// Rate time constants tried beside the fitted one, from 2 ms to 3 s.
const RATE_GRID: usize = 30;

/// Thrust lags tried besides none, from 2 ms to 0.5 s.
const THRUST_GRID: usize = 16;

/// Least RMS velocity (m/s) across the rotors (body x or y) for that axis's drag to be
/// fitted.
const DRAG_EXCITATION_M_S: f64 = 0.05;

/// Least standard deviation (m/s) of the velocity along the thrust (body z) for its drag
/// to be fitted: a steady one is told from the thrust's scale (the mass) only by climbs
/// and descents.
const THRUST_AXIS_EXCITATION_M_S: f64 = 0.5;

/// Least standard deviation of the thrust command, as a share of its mean, for the thrust
/// lag to be chosen.
const THRUST_EXCITATION: f64 = 0.01;

/// Fewest rows a log must have.
pub const MIN_ROWS: usize = 50;

/// What [`identify`] found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Identified {
    /// The identified vehicle: the fitted keys, the others from the base vehicle.
    pub vehicle: VehicleConfig,
    /// The control step of the log (s).
    pub step_s: f64,
    /// The delay in whole steps.
    pub delay_steps: usize,
    /// RMS residual of the body-rate fit (rad/s per step).
    pub rate_residual_rad_s: f64,
    /// RMS residual of the acceleration fit (m/s²).
    pub acceleration_residual_m_s2: f64,
    /// The steady horizontal acceleration the model lacks (m/s², world; z is 0), fitted
    /// beside the vehicle.
    pub steady_acceleration_m_s2: [f64; 3],
    /// Mean position error (m) of 1 s predictions from every logged state under the logged
    /// commands, with the identified vehicle and with the base vehicle.
    pub prediction_error_1s_m: f64,
    /// [`Identified::prediction_error_1s_m`] with the base vehicle.
    pub base_prediction_error_1s_m: f64,
    /// The parameters the log hardly excites, each with what was assumed for it instead.
    pub assumed: Vec<String>,
    /// How much the log tells each fitted parameter ([`sensitivities`]).
    pub sensitivity: Vec<ParameterSensitivity>,
    /// The fitted parameters the log hardly tells, each with a warning saying so.
    pub uncertain: Vec<String>,
}

/// A log that cannot be read or does not determine a parameter.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct IdentifyError(pub String);

fn fail<T>(message: impl Into<String>) -> Result<T, IdentifyError> {
    Err(IdentifyError(message.into()))
}

/// The uniform step of `rows` (s), or why there is none.
fn uniform_step(rows: &[LogRow]) -> Result<f64, IdentifyError> {
    if rows.len() < MIN_ROWS {
        return fail(format!(
            "{} rows; identification needs at least {MIN_ROWS} control steps",
            rows.len()
        ));
    }
    let h = (rows[rows.len() - 1].t - rows[0].t) / (rows.len() - 1) as f64;
    if h <= 0.0 {
        return fail("t_s must increase");
    }
    for (i, w) in rows.windows(2).enumerate() {
        let d = w[1].t - w[0].t;
        if (d - h).abs() > 0.01 * h {
            return fail(format!(
                "row {}, column t_s: the steps must be uniform ({d} s after the row before, \
                 the log's mean step is {h} s)",
                i + 2
            ));
        }
    }
    Ok(h)
}

fn least_squares(a: &DMatrix<f64>, b: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
    let x = a.clone().svd(true, true).solve(b, 1e-12).ok()?;
    let r = a * &x - b;
    Some((x, (r.norm_squared() / b.len() as f64).sqrt()))
}

fn std_dev(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    (values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

/// Identifies the vehicle that flew `rows`, starting from `base` (its name, thrust range
/// and limits are kept; its mass, drag, rate loop and delay are replaced).
pub fn identify(rows: &[LogRow], base: &VehicleConfig) -> Result<Identified, IdentifyError> {
    let h = uniform_step(rows)?;
    let n = rows.len();
    // The base's thrust range is kept: a log whose thrust lies outside it (another vehicle
    // than the base) would be predicted clipped.
    let outside = rows
        .iter()
        .filter(|r| r.command[0] < base.thrust_min_n || r.command[0] > base.thrust_max_n)
        .count();
    if outside * 100 > n {
        return fail(format!(
            "{outside} of {n} thrust commands lie outside the base vehicle's thrust range \
             [{}, {}] N, which the identified vehicle keeps: give a base vehicle with this \
             vehicle's range (`--vehicle FILE`, in Python `vehicle=`)",
            base.thrust_min_n, base.thrust_max_n
        ));
    }
    let rate_spread = (0..3)
        .map(|k| std_dev(rows.iter().map(move |r| r.command[1 + k])))
        .fold(0.0, f64::max);
    if rate_spread < 0.01 {
        return fail(format!(
            "the rate commands hardly change (largest standard deviation {rate_spread:.2e} \
             rad/s): rate_time_constant_s cannot be identified; log a flight that turns"
        ));
    }
    let speed_spread = (0..3)
        .map(|k| std_dev(rows.iter().map(move |r| r.state.v[k])))
        .fold(0.0, f64::max);
    if speed_spread < 0.05 {
        return fail(format!(
            "the velocity hardly changes (largest standard deviation {speed_spread:.2e} m/s): \
             linear_drag cannot be identified; log a flight that moves"
        ));
    }
    // Every delay is fitted; the one whose vehicle predicts the log best over 1 s wins
    // (a rate loop that is not first order, as RotorPy's ringing crazyflie, fits one step
    // best at a delay that predicts worse).
    let mut best: Option<(f64, Identified)> = None;
    let mut last_refusal = None;
    for d in 0..=MAX_DELAY_STEPS.min(n / 4) {
        match fit_with_delay(rows, base, h, d) {
            Ok(found) => {
                let score = found.prediction_error_1s_m;
                if best.as_ref().is_none_or(|(s, _)| score < *s) {
                    best = Some((score, found));
                }
            }
            Err(e) => last_refusal = Some(e),
        }
    }
    match (best, last_refusal) {
        (Some((_, found)), _) => {
            let lag_fitted = !found
                .assumed
                .iter()
                .any(|a| a.starts_with("thrust_time_constant_s"));
            let error = found.prediction_error_1s_m;
            let sensitivity = sensitivities(rows, &found.vehicle, h, error, lag_fitted);
            Ok(Identified {
                base_prediction_error_1s_m: prediction_error(rows, base, h, 1.0),
                uncertain: sensitivity
                    .iter()
                    .filter(|s| !s.told())
                    .map(|s| s.warning(error, h))
                    .collect(),
                sensitivity,
                ..found
            })
        }
        (None, Some(e)) => Err(e),
        (None, None) => fail("no delay could be fitted"),
    }
}

/// The vehicle fitted to `rows` with the commands delayed by `d` steps of `h`.
fn fit_with_delay(
    rows: &[LogRow],
    base: &VehicleConfig,
    h: f64,
    d: usize,
) -> Result<Identified, IdentifyError> {
    let n = rows.len();
    // Body rates: w[i+1] = alpha·w[i] + beta·u[i−d], three axes stacked.
    let m = (d..n - 1).count() * 3;
    let mut a = DMatrix::zeros(m, 2);
    let mut b = DVector::zeros(m);
    let mut row = 0;
    for i in d..n - 1 {
        for k in 0..3 {
            a[(row, 0)] = rows[i].state.w[k];
            a[(row, 1)] = rows[i - d].command[1 + k];
            b[row] = rows[i + 1].state.w[k];
            row += 1;
        }
    }
    let Some((x, rate_residual)) = least_squares(&a, &b) else {
        return fail("the body-rate fit has no solution");
    };
    let (alpha, beta) = (x[0], x[1]);
    if !(alpha > 1e-9 && alpha < 1.0 - 1e-9 && beta > 0.0) {
        return fail(format!(
            "the body rates do not follow the commands as a first-order lag (fitted decay \
             {alpha:.4} and gain {beta:.4} per step): rate_time_constant_s cannot be \
             identified"
        ));
    }
    let decay = -alpha.ln() / h; // a = 1/τ + c
    let gain = beta / (1.0 - alpha); // 1/(1 + c·τ) = 1/(τ·a)
    let tau = 1.0 / (gain * decay);
    let damping = (decay - 1.0 / tau).max(0.0);
    // Translation: (v⁺ − v)/h + g e3 = F z̄ / m − Σⱼ (dⱼ/m)(b̄ⱼ·v̄) b̄ⱼ + b.
    let g = crate::state::G;
    let axes = |q: &Quaternion<f64>| {
        let r = UnitQuaternion::from_quaternion(*q);
        [r * Vector3::x(), r * Vector3::y(), r * Vector3::z()]
    };
    // Per step: the body axes, the velocity and the acceleration with gravity taken off,
    // each averaged over the step.
    struct Step {
        axes: [Vector3<f64>; 3],
        v: Vector3<f64>,
        acc: Vector3<f64>,
    }
    let steps: Vec<Step> = (d..n - 1)
        .map(|i| {
            let (s0, s1) = (&rows[i].state, &rows[i + 1].state);
            let (a0, a1) = (axes(&s0.q), axes(&s1.q));
            Step {
                axes: core::array::from_fn(|j| (a0[j] + a1[j]) * 0.5),
                v: (s0.v + s1.v) * 0.5,
                acc: (s1.v - s0.v) / h + Vector3::new(0.0, 0.0, g),
            }
        })
        .collect();
    // An axis the log hardly moves along cannot be told apart: it takes the others' mean.
    // Across the rotors any motion tells (the axes turn in the world); along the thrust
    // only a changing one, as a steady one looks like a thrust scale.
    let along = |j: usize| steps.iter().map(move |s| s.axes[j].dot(&s.v));
    let rms = |j: usize| (along(j).map(|x| x * x).sum::<f64>() / steps.len() as f64).sqrt();
    let excitation = [rms(0), rms(1), std_dev(along(2))];
    let needed = [
        DRAG_EXCITATION_M_S,
        DRAG_EXCITATION_M_S,
        THRUST_AXIS_EXCITATION_M_S,
    ];
    let excited: Vec<usize> = (0..3).filter(|&j| excitation[j] >= needed[j]).collect();
    if excited.is_empty() {
        return fail(format!(
            "the velocity hardly changes along any body axis (RMS across the rotors \
             {:.2e} m/s): linear_drag cannot be identified; log a flight that moves",
            excitation[0].max(excitation[1])
        ));
    }
    let columns = 1 + excited.len() + 2;
    // The translation fit with the thrust the motors give, under a lag of `lag` s (0: the
    // command itself): over a step from F₀ under the command c it averages
    // c + (F₀ − c)·τ/h·(1 − e^(−h/τ)).
    let fit = |lag: f64| {
        let decay = thrust_decay(lag, h);
        let mean_share = if lag > 0.0 {
            lag / h * (1.0 - decay)
        } else {
            0.0
        };
        let motor = motor_thrust(rows, d, lag, h);
        let mut a = DMatrix::zeros(steps.len() * 3, columns);
        let mut rhs = DVector::zeros(steps.len() * 3);
        let mut row = 0;
        for (i, Step { axes: b, v, acc }) in (d..n - 1).zip(&steps) {
            let command = rows[i - d].command[0];
            let thrust = command + (motor[i] - command) * mean_share;
            for k in 0..3 {
                a[(row, 0)] = thrust * b[2][k];
                for (c, &j) in excited.iter().enumerate() {
                    a[(row, 1 + c)] = -b[j].dot(v) * b[j][k];
                }
                // A steady horizontal acceleration (wind's drag); a vertical one would
                // take the hover balance that fixes the thrust scale, which predictions
                // need.
                if k < 2 {
                    a[(row, columns - 2 + k)] = 1.0;
                }
                rhs[row] = acc[k];
                row += 1;
            }
        }
        least_squares(&a, &rhs)
    };
    // The thrust lag whose fit leaves the least residual: none, a grid from 2 ms to 0.5 s,
    // then finer between the best one's neighbours. Kept from the base vehicle when the
    // thrust command hardly changes.
    let thrust = rows.iter().map(|r| r.command[0]);
    let mean_thrust = thrust.clone().sum::<f64>() / n as f64;
    let thrust_spread = std_dev(thrust) / mean_thrust.abs().max(f64::MIN_POSITIVE);
    let mut assumed = Vec::new();
    let lag = if thrust_spread < THRUST_EXCITATION {
        assumed.push(format!(
            "thrust_time_constant_s: the thrust command hardly changes (standard deviation \
             {:.2} % of its mean); kept from the base vehicle ({} s)",
            100.0 * thrust_spread,
            base.thrust_time_constant_s
        ));
        base.thrust_time_constant_s
    } else {
        let residual = |lag: f64| fit(lag).map_or(f64::INFINITY, |(_, r)| r);
        let ratio = (250.0f64).powf(1.0 / (THRUST_GRID - 1) as f64);
        let mut best = (residual(0.0), 0.0);
        for j in 0..THRUST_GRID {
            let lag = 0.002 * ratio.powi(j as i32);
            let r = residual(lag);
            if r < best.0 {
                best = (r, lag);
            }
        }
        if best.1 > 0.0 {
            let centre = best.1;
            for j in -4..=4 {
                let lag = centre * ratio.powf(j as f64 / 5.0);
                let r = residual(lag);
                if r < best.0 {
                    best = (r, lag);
                }
            }
        }
        best.1
    };
    let Some((x, acceleration_residual)) = fit(lag) else {
        return fail("the acceleration fit has no solution");
    };
    let inv_mass = x[0];
    if !(inv_mass > 0.0 && inv_mass.is_finite()) {
        return fail(format!(
            "the thrust does not explain the acceleration (fitted 1/mass {inv_mass:.4} per kg): \
             mass_kg cannot be identified"
        ));
    }
    let mass = 1.0 / inv_mass;
    let fitted_drag: Vec<f64> = (0..excited.len())
        .map(|c| (x[1 + c] * mass).max(0.0))
        .collect();
    let mean_drag = fitted_drag.iter().sum::<f64>() / fitted_drag.len() as f64;
    let mut drag = [mean_drag; 3];
    for (c, &j) in excited.iter().enumerate() {
        drag[j] = fitted_drag[c];
    }
    for j in (0..3).filter(|j| !excited.contains(j)) {
        let moved = if j == 2 { "standard deviation" } else { "RMS" };
        assumed.push(format!(
            "body_drag[{j}]: the log hardly moves along the body {} axis ({moved} {:.3} m/s, \
             under {} m/s); the other axes' mean drag assumed",
            ["x", "y", "z"][j],
            excitation[j],
            needed[j]
        ));
    }
    let least = drag.iter().copied().fold(f64::INFINITY, f64::min);
    let fitted = VehicleConfig {
        mass_kg: mass,
        linear_drag: least,
        body_drag: drag.map(|d| d - least),
        rate_time_constant_s: tau,
        rate_damping: damping,
        delay_s: to_significant(d as f64 * h, 9),
        thrust_time_constant_s: lag,
        ..base.clone()
    };
    fitted
        .validate()
        .map_err(|e| IdentifyError(format!("the identified vehicle is refused: {e}")))?;
    // The one-step fit is exact for a first-order rate loop; for one that is not (motor
    // lag, ringing) a rate time constant chosen by what it predicts over 1 s serves the
    // controller better: the fit's, or the best of a grid from 2 ms to 3 s, undamped.
    let mut vehicle = fitted.clone();
    let mut score = prediction_error(rows, &fitted, h, 1.0);
    for j in 0..RATE_GRID {
        let tau = 0.002 * (1500.0f64).powf(j as f64 / (RATE_GRID - 1) as f64);
        let candidate = VehicleConfig {
            rate_time_constant_s: tau,
            rate_damping: 0.0,
            ..fitted.clone()
        };
        let e = prediction_error(rows, &candidate, h, 1.0);
        if e < score {
            (vehicle, score) = (candidate, e);
        }
    }
    Ok(Identified {
        prediction_error_1s_m: score,
        base_prediction_error_1s_m: f64::NAN,
        vehicle,
        step_s: to_significant(h, 9),
        delay_steps: d,
        rate_residual_rad_s: rate_residual,
        acceleration_residual_m_s2: acceleration_residual,
        steady_acceleration_m_s2: [x[columns - 2], x[columns - 1], 0.0],
        assumed,
        sensitivity: Vec::new(),
        uncertain: Vec::new(),
    })
}

/// `v` rounded to `digits` significant digits: a log's step measured as
/// (t_last − t_first)/(n − 1) reads 0.049999999999999996 s, and three of them 0.1499…; a
/// log's clock is never that fine, so the step and the delay are reported as 0.05 and 0.15.
pub fn to_significant(v: f64, digits: usize) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    format!("{v:.*e}", digits.saturating_sub(1))
        .parse()
        .unwrap_or(v)
}

/// [`identify`] of the log file at `path`, the result named `name` or after the file
/// (`flight-log.csv` is `flight-log`); every error starts with the file's path.
pub fn identify_file(
    path: &std::path::Path,
    base: &VehicleConfig,
    name: Option<String>,
) -> Result<Identified, IdentifyError> {
    let file = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| IdentifyError(format!("{file}: cannot read: {e}")))?;
    let rows = parse_log(&text).map_err(|e| IdentifyError(format!("{file}: {e}")))?;
    let base = VehicleConfig {
        name: name.unwrap_or_else(|| {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "identified".into())
        }),
        ..base.clone()
    };
    identify(&rows, &base).map_err(|e| IdentifyError(format!("{file}: {e}")))
}

/// How much of a first-order lag of `lag` s is left after a step of `h` s, e^(−h/lag)
/// (0 without a lag: the motors give the command at once).
fn thrust_decay(lag: f64, h: f64) -> f64 {
    if lag > 0.0 {
        (-h / lag).exp()
    } else {
        0.0
    }
}

/// The motors' thrust at the start of each row, nothing measuring it: the thrust commands
/// sent `delay` rows before, through a first-order lag of `lag` s over steps of `h` s (the
/// command itself without one). Before the log the motors are taken at its first command,
/// the first one applied.
fn motor_thrust(rows: &[LogRow], delay: usize, lag: f64, h: f64) -> Vec<f64> {
    let decay = thrust_decay(lag, h);
    let mut motor = Vec::with_capacity(rows.len());
    let mut thrust = rows[0].command[0];
    for i in 0..rows.len() {
        motor.push(thrust);
        let applied = rows[i.saturating_sub(delay)].command[0];
        thrust = applied + (thrust - applied) * decay;
    }
    motor
}

/// Mean position error (m) of open-loop predictions over `horizon_s` from every logged
/// state, under the logged commands delayed by the vehicle's delay, with `vehicle`'s model
/// (rates integrated exactly).
pub fn prediction_error(rows: &[LogRow], vehicle: &VehicleConfig, h: f64, horizon_s: f64) -> f64 {
    let steps = (horizon_s / h).round() as usize;
    let delay = (vehicle.delay_s / h).round() as usize;
    let mut model = ModelConfig {
        dt_s: h,
        rate_response: RateResponse::Exact,
        ..ModelConfig::default()
    };
    vehicle.write_model(&mut model);
    let motor = motor_thrust(rows, delay, model.thrust_time_constant_s, h);
    let (mut sum, mut count) = (0.0, 0usize);
    let mut start = delay;
    while start + steps < rows.len() {
        let mut plant = crate::harness::plant::Plant::new(model.clone(), rows[start].state);
        plant.motor_thrust = motor[start];
        for i in start..start + steps {
            plant.step(rows[i - delay].command);
        }
        sum += (plant.state.p - rows[start + steps].state.p).norm();
        count += 1;
        start += steps.max(1) / 4 + 1;
    }
    if count == 0 {
        f64::NAN
    } else {
        sum / count as f64
    }
}

/// A log of `vehicle`'s model (rates integrated exactly) flying `rows` steps of `step_s`
/// from hover under sinusoidal commands about hover thrust, each applied after the
/// vehicle's delay: an excitation every parameter shows in, for checking identification.
pub fn simulate_log(vehicle: &VehicleConfig, step_s: f64, rows: usize) -> Vec<LogRow> {
    let mut model = ModelConfig {
        dt_s: step_s,
        rate_response: RateResponse::Exact,
        ..ModelConfig::default()
    };
    vehicle.write_model(&mut model);
    let delay = (vehicle.delay_s / step_s).round() as usize;
    let hover = vehicle.mass_kg * crate::state::G;
    let mut plant =
        crate::harness::plant::Plant::new(model, State::hover_at(Vector3::new(0.0, 0.0, 5.0)));
    let mut sent: Vec<[f64; 4]> = Vec::with_capacity(rows);
    let mut log = Vec::with_capacity(rows);
    for i in 0..rows {
        let t = i as f64 * step_s;
        let u = [
            hover * (1.0 + 0.1 * (1.7 * t).sin()),
            0.8 * (2.1 * t).sin(),
            0.6 * (1.3 * t + 0.5).cos(),
            0.3 * (0.7 * t).sin(),
        ];
        log.push(LogRow {
            t,
            state: plant.state,
            command: u,
        });
        sent.push(u);
        let applied = if i >= delay {
            sent[i - delay]
        } else {
            [hover, 0.0, 0.0, 0.0]
        };
        plant.step(applied);
    }
    log
}

#[cfg(test)]
mod tests;
