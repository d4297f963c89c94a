//! What a flight leaves behind: the CSV log, the JSON summary, the readable summary.

pub mod atomic;
pub mod csv_log;
pub mod figure_records;
#[cfg(feature = "plots")]
pub mod figures;
#[cfg(feature = "plots")]
pub mod plot;
#[cfg(feature = "plots")]
pub mod stroke;

use crate::harness::sim::FlightSummary;

/// What a table or summary shows for an error "after loop 1" that does not exist: the
/// flight ended before its first reference period did.
pub const UNDER_ONE_LOOP: &str = "n/a (under one loop)";

/// `v` metres with three decimals, or [`UNDER_ONE_LOOP`] when `v` is NaN (no step after
/// the first loop).
pub fn metres_after_loop_1(v: f64) -> String {
    metres_after(v, None)
}

/// What the "after" errors are after: `after loop 1`, or `after 2 s` for a path that does
/// not loop (a summary's `settle_s`).
pub fn after_label(settle_s: Option<f64>) -> String {
    match settle_s {
        Some(t) => format!("after {t} s"),
        None => "after loop 1".to_string(),
    }
}

/// What stands for an "after" error a flight does not have: [`UNDER_ONE_LOOP`], or
/// `n/a (under 2 s)` for a path that does not loop.
pub fn no_error_after(settle_s: Option<f64>) -> String {
    match settle_s {
        Some(t) => format!("n/a (under {t} s)"),
        None => UNDER_ONE_LOOP.to_string(),
    }
}

/// `v` metres with three decimals, or [`no_error_after`]'s words when `v` is NaN.
pub fn metres_after(v: f64, settle_s: Option<f64>) -> String {
    if v.is_nan() {
        no_error_after(settle_s)
    } else {
        format!("{v:.3} m")
    }
}

/// `text` with the minus sign taken off every number that rounded to zero: `-0.000`,
/// `-0.0` and `-0` (a value of −0.0004 printed to three decimals) read as `0.000`, `0.0`,
/// `0`. A number is a run of digits and points after a character that is not part of a
/// word; a minus inside a word or between numbers (`x-0`, `1-0`) stays.
pub fn without_negative_zeros(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    for (i, &c) in chars.iter().enumerate() {
        if c == '-' && (i == 0 || !chars[i - 1].is_alphanumeric()) {
            let number: String = chars[i + 1..]
                .iter()
                .take_while(|d| d.is_ascii_digit() || **d == '.')
                .collect();
            let zero = number.starts_with(|d: char| d.is_ascii_digit())
                && number.chars().all(|d| d == '0' || d == '.');
            let in_word = chars
                .get(i + 1 + number.chars().count())
                .is_some_and(|d| d.is_alphabetic());
            if zero && !in_word {
                continue;
            }
        }
        out.push(c);
    }
    out
}

/// `n word`, with an `s` unless `n` is 1: `1 loop`, `2 loops`, `0 seeds`.
pub fn plural(n: impl Into<u64>, word: &str) -> String {
    let n = n.into();
    if n == 1 {
        format!("{n} {word}")
    } else {
        format!("{n} {word}s")
    }
}

/// A readable multi-line summary of a flight.
///
/// `obstacles` is the number of obstacles the scenario had: with any, the summary shows
/// collisions and the minimum clearance even when both are unremarkable.
pub fn summary_text(s: &FlightSummary, obstacles: usize) -> String {
    // A path that does not loop has a settle window instead of a first loop.
    let after_label = after_label(s.settle_s);
    let loops = match s.settle_s {
        Some(_) => String::new(),
        None => format!(", {}", plural(s.loops_completed, "loop")),
    };
    let after = if s.rms_position_error_after_first_loop_m.is_nan() {
        no_error_after(s.settle_s)
    } else {
        format!(
            "RMS {:.3} m, max {:.3} m",
            s.rms_position_error_after_first_loop_m, s.max_position_error_after_first_loop_m
        )
    };
    let mut t = format!(
        "scenario          {}\n\
         trajectory        {}\n\
         backend           {} ({})\n\
         samples × horizon {} × {}\n\
         flown             {:.2} s of {} s ({}{loops}){}\n\
         position error    RMS {:.3} m, max {:.3} m\n\
         {after_label:<18}{after}\n\
         mean speed        {:.1} km/h\n",
        s.scenario,
        s.trajectory,
        s.backend,
        s.adapter,
        s.samples,
        s.horizon,
        s.flown_s,
        s.duration_s,
        plural(s.steps as u64, "step"),
        if s.diverged {
            "  DIVERGED"
        } else if s.interrupted_at_s.is_some() {
            "  INTERRUPTED"
        } else {
            ""
        },
        s.rms_position_error_m,
        s.max_position_error_m,
        s.mean_speed_kmh,
    );
    if obstacles > 0 {
        t.push_str(&format!(
            "obstacles         {}: {}, min clearance {}\n",
            obstacles,
            plural(s.collisions, "collision"),
            s.min_clearance_m
                .map_or("n/a".to_string(), |c| format!("{c:.3} m")),
        ));
        if let Some(r) = s.rms_position_error_outside_obstacle_zones_m {
            t.push_str(&format!("outside zones     RMS {r:.3} m\n"));
        }
    }
    if let Some(l) = &s.limit_violations {
        t.push_str(&format!(
            "limits            {}; altitude {:.3}–{:.3} m, max tilt {:.1}°\n",
            l.describe(),
            l.lowest_m,
            l.highest_m,
            l.max_tilt_deg,
        ));
    }
    if let (Some(mean), Some(a), Some(e)) = (
        s.mean_disturbance_m_s2,
        s.last_disturbance_m_s2,
        s.last_thrust_efficiency,
    ) {
        t.push_str(&format!(
            "disturbance       mean |a| {mean:.3} m/s², last ({:.3}, {:.3}, {:.3}) m/s², thrust efficiency {e:.3}\n",
            a[0], a[1], a[2]
        ));
    }
    // A rollout gets zero weight when it hits an obstacle (grown by the vehicle radius) or
    // when its cost or state goes non-finite; the two are counted apart.
    let why = if obstacles > 0 {
        format!(
            "{} collided with an obstacle, {} went non-finite",
            s.collided_samples, s.nonfinite_samples
        )
    } else {
        "went non-finite".to_string()
    };
    t.push_str(&format!(
        "control step      median {:.3} ms, p99 {:.3} ms\n\
         effective samples mean {:.1} of {}\n\
         zero-weight       {} of {} rollouts ({why})\n\
         kept nominal      {} (every rollout at zero weight, or the update non-finite)\n\
         temperature       mean λ {:.3} (cost units)\n\
         recovery          {} flown by the recovery controller\n\
         passes            {} in {} ({} warm-started)\n\
         delay             plant {:.3} s, controller told {:.3} s\n\
         smoothness        |Δ rate command| {:.3} rad/s, |Δ thrust| {:.3} N per step\n\
         wall time         {:.2} s\n",
        s.ms_per_step_median,
        s.ms_per_step_p99,
        s.mean_effective_sample_size,
        s.samples,
        s.zero_weight_samples,
        s.steps as u64 * s.samples as u64,
        plural(s.kept_nominal_steps, "step"),
        s.mean_lambda,
        plural(s.recovery_steps, "step"),
        s.passes,
        plural(s.steps as u64, "step"),
        s.warm_start_steps,
        s.plant_delay_s,
        s.model_delay_s,
        s.mean_rate_command_change_rad_s,
        s.mean_thrust_change_n,
        s.wall_time_s,
    ));
    without_negative_zeros(&t)
}

#[cfg(test)]
mod tests {
    use super::without_negative_zeros;

    #[test]
    fn numbers_that_round_to_zero_lose_their_minus() {
        assert_eq!(
            without_negative_zeros("last (-0.000, 0.012, -0.001) m/s², -0.0 s, -0"),
            "last (0.000, 0.012, -0.001) m/s², 0.0 s, 0"
        );
        // Not a number's sign: inside words, between numbers, before a letter.
        assert_eq!(
            without_negative_zeros("x-0 1-0 0.3-19 N -0x -12"),
            "x-0 1-0 0.3-19 N -0x -12"
        );
        assert_eq!(without_negative_zeros("-0.000"), "0.000");
        assert_eq!(without_negative_zeros("a -"), "a -");
    }
}
