//! `quadmppi sweep`: tracking error against the number of samples.

use super::*;

#[derive(Args)]
pub(crate) struct SweepArgs {
    /// The paper preset to fly.
    #[arg(long, value_enum, default_value = "circle")]
    trajectory: Preset,
    /// Comma-separated sample counts K.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "500,2000,8000,32000,131072",
          value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Vec<u32>,
    /// Flight length in seconds per K.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number, default_value = "60")]
    duration: f64,
    #[command(flatten)]
    noise: SeedArgs,
    /// Seeds flown at each K (seed, seed + 1, …); the table gives their median and range.
    #[arg(long, value_name = "N", default_value = "1", value_parser = clap::value_parser!(u32).range(1..=1000))]
    seeds: u32,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    #[command(flatten)]
    output: OutputArgs,
}

pub(crate) fn run_sweep(args: SweepArgs) -> Result<(), CliError> {
    use quadmppi::harness::bench::Spread;
    use quadmppi::harness::report::plot::{line_chart, Axis, Series};
    if args.output.animate {
        return Err(usage(
            "--animate: sweep writes no animation; for one K use `quadmppi fly --samples K --out DIR --animate`",
        ));
    }
    if let Some(dir) = &args.output.report.out {
        prepare_out_dir(dir)?;
    }
    let mut scenario = args.trajectory.scenario();
    scenario.duration_s = args.duration;
    check_flight_length(&scenario, &format!("--duration {} s", args.duration))?;
    scenario.mppi.seed = args.noise.seed;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    if let Some(dir) = &args.output.report.out {
        clear_earlier_run(dir)?;
    }
    let samples: Vec<usize> = args.samples.iter().map(|&k| k as usize).collect();
    let seeds: Vec<u64> = (0..args.seeds as u64)
        .map(|i| args.noise.seed.wrapping_add(i))
        .collect();
    let steps = scenario.steps();
    let flights = samples.len() * seeds.len();
    let bar = progress_bar(steps * flights, args.output.report.quiet, "sweep");
    let mut backend_error = None;
    let rows = quadmppi::harness::bench::sweep(
        &scenario,
        &samples,
        &seeds,
        || create_backend(args.backend).inspect_err(|e| backend_error = Some(e.to_string())),
        |i, r| {
            if r.step % 20 == 0 {
                bar.set_position((i * steps + r.step) as u64);
                bar.set_message(format!("K = {}", samples[i / seeds.len()]));
            }
        },
    );
    bar.finish_and_clear();
    let rows = match (rows, backend_error) {
        (_, Some(e)) => return Err(usage(format!("--backend: {e}"))),
        (r, None) => r.map_err(control_failure)?,
    };
    let per_k: Vec<(usize, &[quadmppi::harness::bench::SweepRow])> = samples
        .iter()
        .zip(rows.chunks(seeds.len()))
        .map(|(&k, r)| (k, r))
        .collect();
    let spread = |r: &[quadmppi::harness::bench::SweepRow], f: fn(&FlightSummary) -> f64| {
        Spread::of(r.iter().map(|x| f(&x.flight)))
    };
    let range = |s: Spread| {
        if seeds.len() == 1 || s.median.is_nan() {
            metres_after_loop_1(s.median)
        } else {
            format!("{:.3} m ({:.3}–{:.3})", s.median, s.min, s.max)
        }
    };
    let mut table = format!(
        "{} s of {}, {} ({}..={}), backend {} ({}); median (range) over the seeds\n\n| K | RMS after loop 1 | max after loop 1 | mean ESS | mean λ | median step | diverged |\n|---|---|---|---|---|---|---|\n",
        args.duration,
        args.trajectory.name(),
        plural(seeds.len() as u64, "seed"),
        seeds[0],
        seeds[seeds.len() - 1],
        rows[0].flight.backend,
        rows[0].flight.adapter
    );
    for (k, r) in &per_k {
        table.push_str(&format!(
            "| {} | {} | {} | {:.0} | {:.3} | {:.2} ms | {}/{} |\n",
            k,
            range(spread(r, |f| f.rms_position_error_after_first_loop_m)),
            range(spread(r, |f| f.max_position_error_after_first_loop_m)),
            spread(r, |f| f.mean_effective_sample_size).median,
            spread(r, |f| f.mean_lambda).median,
            spread(r, |f| f.ms_per_step_median).median,
            r.iter().filter(|x| x.flight.diverged).count(),
            r.len()
        ));
    }
    if let Some(dir) = &args.output.report.out {
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("sweep.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
        write_atomic(&dir.join("sweep.md"), table.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
        let pick = |f: fn(&FlightSummary) -> f64, which: fn(Spread) -> f64| {
            per_k
                .iter()
                .map(|(k, r)| (*k as f64, which(spread(r, f))))
                .collect::<Vec<_>>()
        };
        let rms = |f: &FlightSummary| f.rms_position_error_after_first_loop_m;
        let max = |f: &FlightSummary| f.max_position_error_after_first_loop_m;
        let mut series = vec![
            Series {
                label: "RMS error after loop 1 (median)".into(),
                points: pick(rms, |s| s.median),
            },
            Series {
                label: "max error after loop 1 (median)".into(),
                points: pick(max, |s| s.median),
            },
        ];
        if seeds.len() > 1 {
            series.push(Series {
                label: "RMS error after loop 1 (worst seed)".into(),
                points: pick(rms, |s| s.max),
            });
        }
        line_chart(
            &dir.join("sweep.png"),
            &format!("{}: tracking error against samples", args.trajectory.name()),
            "samples K",
            "position error (m)",
            Axis::Log,
            Axis::Linear,
            &series,
        )
        .map_err(runtime)?;
    }
    if args.output.report.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.output.report.out {
        report_written(&["sweep.json", "sweep.md", "sweep.png"].map(|n| dir.join(n)));
    }
    Ok(())
}
