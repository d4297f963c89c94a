//! How much a log tells each fitted parameter: the 1 s predictions of the identified
//! vehicle against those of the same vehicle with one parameter put 1.5 times larger and
//! smaller. A parameter the predictions hardly notice is one the log cannot tell; the fit
//! still gives it a number, and the result names it as uncertain.

use super::{prediction_error, LogRow};
use crate::config::VehicleConfig;

/// How far a parameter is moved either way to see whether the log notices.
pub const SENSITIVITY_FACTOR: f64 = 1.5;

/// Least growth of the 1 s prediction error, with a parameter [`SENSITIVITY_FACTOR`] off,
/// for the log to tell that parameter: 5 %.
pub const LEAST_SENSITIVITY: f64 = 0.05;

/// One fitted parameter's sensitivity.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ParameterSensitivity {
    /// The vehicle key (`rate_damping`).
    pub parameter: String,
    /// Its identified value.
    pub value: f64,
    /// The values tried either side (a zero, or a value under a millionth of a typical
    /// one, is tried against the typical value instead).
    pub tried: [f64; 2],
    /// The 1 s prediction error (m) with each tried value.
    pub prediction_error_1s_m: [f64; 2],
    /// The smaller of the two over the identified vehicle's, less 1: 0.02 when a
    /// parameter 1.5 times off predicts only 2 % worse.
    pub sensitivity: f64,
}

impl ParameterSensitivity {
    /// True when the log tells the parameter ([`LEAST_SENSITIVITY`] or more).
    pub fn told(&self) -> bool {
        self.sensitivity >= LEAST_SENSITIVITY
    }

    /// The warning for a parameter the log does not tell, whose steps are `h` s.
    pub fn warning(&self, error_1s_m: f64, h: f64) -> String {
        let moved = self.prediction_error_1s_m[0].min(self.prediction_error_1s_m[1]);
        // A lag shorter than a step hides inside it, however the log flies.
        let how = if self.parameter.ends_with("_s") && self.value < h {
            format!(
                "it is under the log's {} s step: log at a higher rate (`quadmppi fly \
                 --rate HZ`)",
                short(h)
            )
        } else {
            "fly a log that excites it (`quadmppi fly --config scenarios/identification.toml \
             --out DIR` writes one)"
                .to_string()
        };
        format!(
            "{}: the log hardly tells it: at {} or {} instead of {} the 1 s predictions are \
             {moved:.4} m off against {error_1s_m:.4} m ({:+.1} %), so the value is the fit's \
             guess; {how}",
            self.parameter,
            short(self.tried[0]),
            short(self.tried[1]),
            short(self.value),
            100.0 * self.sensitivity,
        )
    }
}

fn short(v: f64) -> String {
    format!("{}", super::to_significant(v, 3))
}

/// The sensitivity of the 1 s predictions from `rows` (steps of `h` s) to each fitted
/// parameter of `vehicle`, whose own 1 s prediction error is `error_1s_m`.
/// `thrust_lag_fitted` is false when the thrust lag was kept from the base vehicle.
pub fn sensitivities(
    rows: &[LogRow],
    vehicle: &VehicleConfig,
    h: f64,
    error_1s_m: f64,
    thrust_lag_fitted: bool,
) -> Vec<ParameterSensitivity> {
    type Set = fn(&mut VehicleConfig, f64);
    // Each parameter, its value, where to set it, and the typical value tried for a zero
    // (a damping of half the rate loop's decay, a drag of 0.1/s of the mass, a lag of a
    // step), since a zero 1.5 times larger is still zero.
    let mut parameters: Vec<(&str, f64, Set, f64)> = vec![
        ("mass_kg", vehicle.mass_kg, |v, x| v.mass_kg = x, 0.0),
        (
            "linear_drag",
            vehicle.linear_drag,
            |v, x| v.linear_drag = x,
            0.1 * vehicle.mass_kg,
        ),
        (
            "rate_time_constant_s",
            vehicle.rate_time_constant_s,
            |v, x| v.rate_time_constant_s = x,
            0.0,
        ),
        (
            "rate_damping",
            vehicle.rate_damping,
            |v, x| v.rate_damping = x,
            0.5 / vehicle.rate_time_constant_s,
        ),
    ];
    if thrust_lag_fitted {
        parameters.push((
            "thrust_time_constant_s",
            vehicle.thrust_time_constant_s,
            |v, x| v.thrust_time_constant_s = x,
            h,
        ));
    }
    parameters
        .into_iter()
        .map(|(name, value, set, typical)| {
            // A fit's zero comes out as 1e-15 or so: as good as zero, and as unmovable.
            let tried = if value > 1e-6 * typical {
                [value * SENSITIVITY_FACTOR, value / SENSITIVITY_FACTOR]
            } else {
                [typical, typical / SENSITIVITY_FACTOR]
            };
            let errors = tried.map(|x| {
                let mut moved = vehicle.clone();
                set(&mut moved, x);
                prediction_error(rows, &moved, h, 1.0)
            });
            let worst_told = errors[0].min(errors[1]);
            ParameterSensitivity {
                parameter: name.to_string(),
                value,
                tried,
                prediction_error_1s_m: errors,
                sensitivity: if error_1s_m > 0.0 {
                    worst_told / error_1s_m - 1.0
                } else {
                    f64::INFINITY
                },
            }
        })
        .collect()
}
