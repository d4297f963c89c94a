//! `quadmppi robustness`: the disturbance grids.

use super::*;

#[derive(Args)]
#[command(
    mut_arg("out", |a| a.help("Writes robustness.csv and robustness.json into this directory")),
    mut_arg("json", |a| a.help("Print one JSON array instead of the table"))
)]
pub(crate) struct RobustnessArgs {
    /// The paper preset to fly.
    #[arg(long, value_enum, default_value = "circle")]
    trajectory: Preset,
    /// Flight length in seconds per run.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number, default_value = "30")]
    duration: f64,
    /// Seeds per disturbance setting.
    #[arg(long, value_name = "N", default_value = "2", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(1..=1000))]
    seeds: u32,
    /// Only the undisturbed case and each factor alone (9 settings) instead of all 81.
    #[arg(long)]
    axes: bool,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    #[command(flatten)]
    output: ReportArgs,
    /// Fly the flights one after another, each with its own controller, instead of the
    /// whole grid as one fleet (same results, bit for bit on the CPU; slower)
    #[arg(long)]
    one_by_one: bool,
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    observer: super::ObserverArgs,
}

pub(crate) fn run_robustness(args: RobustnessArgs) -> Result<(), CliError> {
    use quadmppi::harness::robustness::{grid, run, run_one_by_one};
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let mut scenario = args.trajectory.scenario();
    scenario.duration_s = args.duration;
    apply_overrides(&args.limits.overrides(), &mut scenario)?;
    if let Some(on) = args.observer.enabled() {
        scenario.observer.enabled = on;
    }
    check_flight_length(&scenario, &format!("--duration {} s", args.duration))?;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    quadmppi::harness::limits::check_scenario_reference(&scenario)
        .map_err(|e| usage(e.to_string()))?;
    if let Some(dir) = &args.output.out {
        clear_earlier_run(dir)?;
    }
    let cases = grid(args.axes);
    let seeds = args.seeds as usize;
    let flights = cases.len() * seeds;
    let (total, unit) = if args.one_by_one {
        (flights, "flights")
    } else {
        (scenario.steps(), "fleet steps")
    };
    let bar = progress_bar(total, args.output.quiet, "robustness");
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{prefix:>14}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{eta}})"
        ))
        .expect("static template")
        .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    let rows = if args.one_by_one {
        let mut backend_error = None;
        let rows = run_one_by_one(
            &scenario,
            &cases,
            seeds,
            || create_backend(args.backend).inspect_err(|e| backend_error = Some(e.to_string())),
            |done, _| bar.set_position(done as u64),
        );
        match (rows, backend_error) {
            (_, Some(e)) => return Err(usage(format!("--backend: {e}"))),
            (r, None) => r.map_err(control_failure)?,
        }
    } else {
        let backend = create_backend(args.backend).map_err(|e| usage(format!("--backend: {e}")))?;
        run(&scenario, &cases, seeds, backend, |done, _| {
            bar.set_position(done as u64)
        })
        .map_err(fleet_failure)?
    };
    bar.finish_and_clear();
    if !args.output.quiet {
        eprintln!(
            "flew {flights} flights of {} s in {:.1} s ({})",
            args.duration,
            started.elapsed().as_secs_f64(),
            if args.one_by_one {
                "one after another".to_string()
            } else {
                format!("as one fleet of {flights} vehicles")
            }
        );
    }
    let mut csv = String::from("mass_error,wind_m_s,gust_m_s,sensor_noise_m,delay_steps,seeds,rms_position_error_after_first_loop_m,max_position_error_after_first_loop_m,diverged,mean_speed_kmh\n");
    let mut table = format!(
        "{} s of {}, {} per setting\n\n| mass | wind (gust) | sensor noise | delay | RMS after loop 1 | max after loop 1 | diverged | mean speed |\n|---|---|---|---|---|---|---|---|\n",
        args.duration,
        args.trajectory.name(),
        plural(seeds as u64, "seed")
    );
    for r in &rows {
        let c = &r.case;
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            c.mass_error,
            c.wind_m_s,
            c.gust_m_s,
            c.sensor_noise_m,
            c.delay_steps,
            r.seeds,
            r.rms_position_error_after_first_loop_m,
            r.max_position_error_after_first_loop_m,
            r.diverged,
            r.mean_speed_kmh
        ));
        table.push_str(&format!(
            "| {:+.0} % | {:.0} ({:.0}) m/s | {:.0} cm | {} | {} | {} | {}/{} | {:.1} km/h |\n",
            c.mass_error * 100.0,
            c.wind_m_s,
            c.gust_m_s,
            c.sensor_noise_m * 100.0,
            c.delay_steps,
            metres_after_loop_1(r.rms_position_error_after_first_loop_m),
            metres_after_loop_1(r.max_position_error_after_first_loop_m),
            r.diverged,
            r.seeds,
            r.mean_speed_kmh
        ));
    }
    if let Some(dir) = &args.output.out {
        write_atomic(&dir.join("robustness.csv"), csv.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("robustness.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
    }
    if scenario.limits.any() {
        let past: u64 = rows.iter().filter_map(|r| r.limit_violations).sum();
        let settings = rows.iter().filter(|r| r.limit_violations > Some(0)).count();
        table.push_str(&format!(
            "\nlimits: {} past a limit, in {settings} of {} settings\n",
            plural(past, "step"),
            rows.len()
        ));
    }
    if args.output.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.output.out {
        report_written(&["robustness.csv", "robustness.json"].map(|n| dir.join(n)));
    }
    Ok(())
}
