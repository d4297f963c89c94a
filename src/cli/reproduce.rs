//! `quadmppi reproduce`: the paper's three presets, faithful and precise, side by side.

use super::*;

#[derive(Args)]
pub(crate) struct ReproduceArgs {
    /// Flight length in seconds for each preset.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number, default_value = "400")]
    duration: f64,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    #[command(flatten)]
    noise: SeedArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// The paper's claims, per preset: error below 0.5 m at 10–20 km/h.
pub(crate) const CLAIM_MAX_ERROR_M: f64 = 0.5;
pub(crate) const CLAIM_SPEED_KMH: (f64, f64) = (10.0, 20.0);

pub(crate) fn run_reproduce(args: ReproduceArgs) -> Result<(), CliError> {
    check_animate(&args.output)?;
    for preset in Preset::EVERY {
        let mut length = preset.scenario();
        length.duration_s = args.duration;
        check_flight_length(&length, &format!("--duration {} s", args.duration))?;
    }
    if let Some(dir) = &args.output.report.out {
        prepare_out_dir(dir)?;
    }
    // Faithful then precise for each shape, so the two modes sit side by side.
    let mut rows = Vec::new();
    let mut written = Vec::new();
    for (i, preset) in Preset::ALL
        .iter()
        .flat_map(|p| [*p, p.precise()])
        .enumerate()
    {
        let mut scenario = preset.scenario();
        scenario.duration_s = args.duration;
        scenario.mppi.seed = args.noise.seed;
        scenario.backend = args.backend;
        let sub = args
            .output
            .report
            .out
            .as_ref()
            .map(|d| d.join(preset.name()));
        // The earlier run goes once the first flight is ready to start.
        let clear = args.output.report.out.as_deref().filter(|_| i == 0);
        let summary = fly_scenario(
            &scenario,
            None,
            sub.as_deref(),
            clear,
            args.output.report.quiet,
            args.output.animate,
            &mut written,
        )?;
        let stopped = summary.interrupted_at_s.is_some();
        rows.push(summary);
        if stopped {
            break;
        }
    }
    // No verdict without an error after loop 1 to judge (a flight under one loop).
    let meets = |s: &FlightSummary| -> Option<bool> {
        (!s.max_position_error_after_first_loop_m.is_nan()).then(|| {
            !s.diverged
                && s.max_position_error_after_first_loop_m < CLAIM_MAX_ERROR_M
                && (CLAIM_SPEED_KMH.0..=CLAIM_SPEED_KMH.1).contains(&s.mean_speed_kmh)
        })
    };
    if args.output.report.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|s| {
                let mut j = serde_json::to_value(s).expect("summary serialises");
                j["meets_paper_claim"] = meets(s).map_or(serde_json::Value::Null, Into::into);
                j
            })
            .collect();
        println!("{}", serde_json::to_string(&v).expect("rows serialise"));
    } else {
        print!("{}", reproduce_table(&rows, meets));
    }
    if let Some(dir) = &args.output.report.out {
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("reproduce.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.join("reproduce.json").display())))?;
        written.push(dir.join("reproduce.json"));
    }
    report_written(&written);
    if let Some(last) = rows.last().filter(|s| s.interrupted_at_s.is_some()) {
        return Err(CliError::Interrupted(Some(format!(
            "interrupted at {:.2} s of {} ({} of {} flights flown){}",
            last.flown_s,
            last.scenario,
            rows.len(),
            2 * Preset::ALL.len(),
            if written.is_empty() {
                ""
            } else {
                "; the files hold what was flown"
            }
        ))));
    }
    let diverged: Vec<String> = rows
        .iter()
        .filter(|s| s.diverged)
        .map(|s| format!("{} at {:.2} s", s.scenario, s.flown_s))
        .collect();
    if !diverged.is_empty() {
        return Err(CliError::Diverged(format!(
            "{} of {} diverged: {}",
            diverged.len(),
            plural(rows.len() as u64, "flight"),
            diverged.join(", ")
        )));
    }
    Ok(())
}

/// The faithful and precise flights of each shape side by side (`rows` holds them in
/// pairs, faithful first).
pub(crate) fn reproduce_table(
    rows: &[FlightSummary],
    meets: impl Fn(&FlightSummary) -> Option<bool>,
) -> String {
    let mut t = String::new();
    t.push_str(&format!(
        "{} s per preset, seed {}, N = {}, backend {} ({}); faithful K = {}, precise K = {}\n\n",
        rows[0].duration_s,
        rows[0].seed,
        rows[0].horizon,
        rows[0].backend,
        rows[0].adapter,
        rows[0].samples,
        rows.get(1).map_or(0, |r| r.samples)
    ));
    t.push_str("| shape | faithful RMS after loop 1 | faithful max | paper claim (< 0.5 m, 10–20 km/h) | precise RMS after loop 1 | precise max | precise \u{394}ω_d / \u{394}F per step | mean speed | diverged (faithful / precise) |\n");
    t.push_str("|---|---|---|---|---|---|---|---|---|\n");
    for pair in rows.chunks(2) {
        let (f, p) = (&pair[0], pair.get(1).unwrap_or(&pair[0]));
        let verdict = match meets(f) {
            Some(true) => "met",
            Some(false) => "not met",
            None => "—",
        };
        let yes = |d: bool| if d { "yes" } else { "no" };
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} rad/s / {:.3} N | {:.1} km/h | {} / {} |\n",
            f.trajectory,
            metres_after_loop_1(f.rms_position_error_after_first_loop_m),
            metres_after_loop_1(f.max_position_error_after_first_loop_m),
            verdict,
            metres_after_loop_1(p.rms_position_error_after_first_loop_m),
            metres_after_loop_1(p.max_position_error_after_first_loop_m),
            p.mean_rate_command_change_rad_s,
            p.mean_thrust_change_n,
            f.mean_speed_kmh,
            yes(f.diverged),
            yes(p.diverged),
        ));
    }
    t.push_str(&format!(
        "\nmedian control step: {}\n",
        rows.iter()
            .map(|s| format!("{} {:.3} ms", s.scenario, s.ms_per_step_median))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    t
}
