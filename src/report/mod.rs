//! What a flight leaves behind: the CSV log, the JSON summary, the readable summary.

pub mod atomic;
pub mod csv_log;
pub mod figures;
pub mod plot;

use crate::sim::FlightSummary;

/// A readable multi-line summary of a flight.
pub fn summary_text(s: &FlightSummary) -> String {
    format!(
        "trajectory        {}\n\
         backend           {} ({})\n\
         samples × horizon {} × {}\n\
         flown             {:.2} s of {} s ({} steps, {} loops){}\n\
         position error    RMS {:.3} m, max {:.3} m\n\
         after loop 1      RMS {:.3} m, max {:.3} m\n\
         mean speed        {:.1} km/h\n\
         control step      median {:.3} ms, p99 {:.3} ms\n\
         effective samples mean {:.1}; non-finite rollouts {}; kept-nominal steps {}\n\
         temperature       mean λ {:.4}; recovery steps {}\n\
         smoothness        |Δ rate command| {:.3} rad/s, |Δ thrust| {:.3} N per step\n\
         wall time         {:.2} s\n",
        s.trajectory,
        s.backend,
        s.adapter,
        s.samples,
        s.horizon,
        s.flown_s,
        s.duration_s,
        s.steps,
        s.loops_completed,
        if s.diverged { "  DIVERGED" } else { "" },
        s.rms_position_error_m,
        s.max_position_error_m,
        s.rms_position_error_after_first_loop_m,
        s.max_position_error_after_first_loop_m,
        s.mean_speed_kmh,
        s.ms_per_step_median,
        s.ms_per_step_p99,
        s.mean_effective_sample_size,
        s.nonfinite_samples,
        s.kept_nominal_steps,
        s.mean_lambda,
        s.recovery_steps,
        s.mean_rate_command_change_rad_s,
        s.mean_thrust_change_n,
        s.wall_time_s,
    )
}
