//! The `quadmppi` command line: parses flags, maps them onto the config structs, prints.

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::{PidSign, Scenario, TimeAlignment};
use quadmppi::controller::Controller;
use quadmppi::kernels::reduce::Weighting;
use quadmppi::presets::Preset;
use quadmppi::report::atomic::write_atomic;
use quadmppi::report::csv_log::CsvLog;
use quadmppi::report::summary_text;
use quadmppi::sim::{fly, FlightSummary};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// MPPI control of quadrotors: fly the paper's trajectories, reproduce its results.
#[derive(Parser)]
#[command(name = "quadmppi", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly one trajectory and report its tracking error.
    Fly(FlyArgs),
    /// Fly the paper's three presets and compare with its claims.
    Reproduce(ReproduceArgs),
    /// List every wgpu adapter and say which one `--backend auto` picks, and why.
    Adapters(AdaptersArgs),
    /// Time full controller steps per backend and sample count.
    Bench(BenchArgs),
}

#[derive(Args)]
struct AdaptersArgs {
    /// Print one JSON object instead of the readable list.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BenchBackend {
    Cpu,
    Gpu,
    All,
}

#[derive(Args)]
struct BenchArgs {
    /// Which backends to time; `all` interleaves them so they are compared side by side.
    #[arg(long, value_enum, default_value = "all")]
    backend: BenchBackend,
    /// Comma-separated sample counts K.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_value = "500,4096,65536",
          value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Vec<u32>,
    /// Horizon N.
    #[arg(long, value_name = "N", default_value = "20", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_HORIZON as i64))]
    horizon: u32,
    /// Timed controller steps per backend and K (after two warm-up steps).
    #[arg(long, value_name = "N", default_value = "20", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(1..))]
    iters: u32,
    /// Print one JSON array instead of the table.
    #[arg(long)]
    json: bool,
}

/// A finite number greater than zero.
fn positive_number(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive finite number (got {s})"))
    }
}

/// A finite number.
fn finite_number(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("must be a finite number (got {s})"))
    }
}

#[derive(Args)]
struct OutputArgs {
    /// Write the per-step CSV log and the JSON summary into this directory.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON document on stdout instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct FlyArgs {
    /// The paper preset to fly (its shape and its cost, noise and PID parameters).
    #[arg(long, value_enum, default_value = "circle")]
    trajectory: Preset,
    /// Flight length in seconds.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number, default_value = "400")]
    duration: f64,
    /// Rollouts per control step K.
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Option<u32>,
    /// Horizon N in steps of 0.05 s.
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_HORIZON as i64))]
    horizon: Option<u32>,
    /// Noise seed; the same seed gives a bit-identical flight.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    seed: Option<u64>,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    /// Reference scale in metres (the circle's radius).
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = positive_number)]
    scale: Option<f64>,
    /// Reference altitude in metres.
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = finite_number)]
    altitude: Option<f64>,
    /// Reference period in seconds (one loop).
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number)]
    period: Option<f64>,
    /// MPPI temperature λ.
    #[arg(long, value_name = "L", allow_negative_numbers = true, value_parser = positive_number)]
    lambda: Option<f64>,
    /// How costs become weights.
    #[arg(long, value_enum)]
    weighting: Option<WeightingArg>,
    /// Cost each rollout state against the reference one step earlier (the paper code's lag).
    #[arg(long)]
    lagged: bool,
    /// Use the paper code's altitude-error sign (e = z − z_ref) instead of the paper's.
    #[arg(long)]
    code_pid_sign: bool,
    #[command(flatten)]
    output: OutputArgs,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum WeightingArg {
    Normalized,
    Plain,
}

#[derive(Args)]
struct ReproduceArgs {
    /// Flight length in seconds for each preset.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number, default_value = "400")]
    duration: f64,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    /// Noise seed.
    #[arg(
        long,
        value_name = "N",
        default_value = "0",
        allow_negative_numbers = true
    )]
    seed: u64,
    #[command(flatten)]
    output: OutputArgs,
}

/// A failure, with the exit code it maps to: 2 for bad input, 1 for a failed run.
struct Failure {
    code: u8,
    message: String,
}

fn usage(message: impl Into<String>) -> Failure {
    Failure {
        code: 2,
        message: message.into(),
    }
}

fn runtime(message: impl Into<String>) -> Failure {
    Failure {
        code: 1,
        message: message.into(),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) {
                print!("{e}");
                return ExitCode::SUCCESS;
            }
            if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                eprint!("{e}");
                return ExitCode::from(2);
            }
            // One line: clap's first line names the flag and the problem.
            let text = e.to_string();
            let first = text
                .lines()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("error: invalid arguments");
            eprintln!("{first}");
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Fly(args) => run_fly(args),
        Command::Reproduce(args) => run_reproduce(args),
        Command::Adapters(args) => run_adapters(args),
        Command::Bench(args) => run_bench(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// Creates `dir` and proves it writable, before any flying.
fn prepare_out_dir(dir: &Path) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| {
        usage(format!(
            "--out {}: cannot create directory: {e}",
            dir.display()
        ))
    })?;
    let probe = dir.join(format!(".quadmppi-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        usage(format!(
            "--out {}: directory is not writable: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn progress_bar(steps: usize, quiet: bool, label: &str) -> ProgressBar {
    let bar = ProgressBar::new(steps as u64);
    if quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    } else {
        bar.set_draw_target(ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} steps {msg} ({eta})")
                .expect("static template")
                .progress_chars("=> "),
        );
    }
    bar.set_prefix(label.to_string());
    bar
}

/// Flies `scenario`, drawing progress and writing `out` (CSV log + JSON summary) if asked.
fn fly_scenario(
    scenario: &Scenario,
    backend: BackendChoice,
    out: Option<&Path>,
    quiet: bool,
) -> Result<FlightSummary, Failure> {
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    let backend = create_backend(backend).map_err(|e| usage(format!("--backend: {e}")))?;
    let mut controller = Controller::new(scenario, backend).map_err(|e| usage(e.to_string()))?;
    let mut log = match out {
        Some(dir) => Some(
            CsvLog::create(&dir.join("flight.csv"))
                .map_err(|e| runtime(format!("{}: {e}", dir.join("flight.csv").display())))?,
        ),
        None => None,
    };
    let bar = progress_bar(scenario.steps(), quiet, &scenario.name);
    let summary = fly(scenario, &mut controller, |r| {
        if let Some(log) = log.as_mut() {
            log.record(r);
        }
        if r.step % 20 == 0 {
            bar.set_position(r.step as u64);
            bar.set_message(format!("err {:.3} m", r.position_error_m));
        }
    })
    .map_err(|e| runtime(e.to_string()))?;
    bar.finish_and_clear();
    if let (Some(dir), Some(log)) = (out, log) {
        log.commit()
            .map_err(|e| runtime(format!("{}: {e}", dir.join("flight.csv").display())))?;
        let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomic(&dir.join("summary.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.join("summary.json").display())))?;
    }
    Ok(summary)
}

fn run_fly(args: FlyArgs) -> Result<(), Failure> {
    let mut scenario = args.trajectory.scenario();
    scenario.duration_s = args.duration;
    if let Some(k) = args.samples {
        scenario.mppi.samples = k as usize;
    }
    if let Some(n) = args.horizon {
        scenario.mppi.horizon = n as usize;
    }
    if let Some(seed) = args.seed {
        scenario.mppi.seed = seed;
    }
    if let Some(s) = args.scale {
        scenario.reference.scale_m = s;
    }
    if let Some(h) = args.altitude {
        scenario.reference.altitude_m = h;
    }
    if let Some(t) = args.period {
        scenario.reference.period_s = t;
    }
    if let Some(l) = args.lambda {
        scenario.mppi.lambda = l;
    }
    if let Some(w) = args.weighting {
        scenario.mppi.weighting = match w {
            WeightingArg::Normalized => Weighting::Normalized,
            WeightingArg::Plain => Weighting::Plain,
        };
    }
    if args.lagged {
        scenario.cost.time_alignment = TimeAlignment::Lagged;
    }
    if args.code_pid_sign {
        scenario.pid.sign = PidSign::Code;
    }
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let summary = fly_scenario(
        &scenario,
        args.backend,
        args.output.out.as_deref(),
        args.output.quiet,
    )?;
    if args.output.json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print!("{}", summary_text(&summary));
    }
    Ok(())
}

/// The paper's claims, per preset: error below 0.5 m at 10–20 km/h.
const CLAIM_MAX_ERROR_M: f64 = 0.5;
const CLAIM_SPEED_KMH: (f64, f64) = (10.0, 20.0);

fn run_reproduce(args: ReproduceArgs) -> Result<(), Failure> {
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let mut rows = Vec::new();
    for preset in Preset::ALL {
        let mut scenario = preset.scenario();
        scenario.duration_s = args.duration;
        scenario.mppi.seed = args.seed;
        let sub = args.output.out.as_ref().map(|d| d.join(preset.name()));
        if let Some(dir) = &sub {
            prepare_out_dir(dir)?;
        }
        rows.push(fly_scenario(
            &scenario,
            args.backend,
            sub.as_deref(),
            args.output.quiet,
        )?);
    }
    let meets = |s: &FlightSummary| {
        !s.diverged
            && s.max_position_error_after_first_loop_m < CLAIM_MAX_ERROR_M
            && (CLAIM_SPEED_KMH.0..=CLAIM_SPEED_KMH.1).contains(&s.mean_speed_kmh)
    };
    if args.output.json {
        let v: Vec<serde_json::Value> = rows
            .iter()
            .map(|s| {
                let mut j = serde_json::to_value(s).expect("summary serialises");
                j["meets_paper_claim"] = serde_json::Value::Bool(meets(s));
                j
            })
            .collect();
        println!("{}", serde_json::to_string(&v).expect("rows serialise"));
    } else {
        print!("{}", reproduce_table(&rows, meets));
    }
    if let Some(dir) = &args.output.out {
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("reproduce.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.join("reproduce.json").display())))?;
    }
    Ok(())
}

fn reproduce_table(rows: &[FlightSummary], meets: impl Fn(&FlightSummary) -> bool) -> String {
    let mut t = String::new();
    t.push_str(&format!(
        "{} s per preset, K = {}, N = {}, backend {} ({})\n\n",
        rows[0].duration_s, rows[0].samples, rows[0].horizon, rows[0].backend, rows[0].adapter
    ));
    t.push_str("| preset | RMS error after loop 1 | max error after loop 1 | mean speed | diverged | paper claim (< 0.5 m, 10–20 km/h) |\n");
    t.push_str("|---|---|---|---|---|---|\n");
    for s in rows {
        t.push_str(&format!(
            "| {} | {:.3} m | {:.3} m | {:.1} km/h | {} | {} |\n",
            s.trajectory,
            s.rms_position_error_after_first_loop_m,
            s.max_position_error_after_first_loop_m,
            s.mean_speed_kmh,
            if s.diverged { "yes" } else { "no" },
            if meets(s) { "met" } else { "not met" }
        ));
    }
    t.push_str(&format!(
        "\nmedian control step: {}\n",
        rows.iter()
            .map(|s| format!("{} {:.3} ms", s.trajectory, s.ms_per_step_median))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    t
}

fn run_adapters(args: AdaptersArgs) -> Result<(), Failure> {
    use quadmppi::backend::gpu::adapters::{enumerate, explain_choice, instance, AdapterReport};
    let found = enumerate(&instance());
    let reports: Vec<AdapterReport> = found.iter().map(AdapterReport::of).collect();
    let (auto, auto_why) = explain_choice(&found, true);
    let (gpu, gpu_why) = explain_choice(&found, false);
    let auto_text = match auto {
        Some(i) => format!("gpu on adapter {i}: {auto_why}"),
        None => format!("cpu: {auto_why}"),
    };
    let gpu_text = match gpu {
        Some(i) => format!("adapter {i}: {gpu_why}"),
        None => format!("none: {gpu_why}"),
    };
    if args.json {
        let v = serde_json::json!({
            "adapters": reports,
            "auto": { "backend": if auto.is_some() { "gpu" } else { "cpu" }, "adapter_index": auto, "reason": auto_why },
            "gpu": { "adapter_index": gpu, "reason": gpu_why },
        });
        println!("{v}");
        return Ok(());
    }
    if reports.is_empty() {
        println!("no wgpu adapters found");
    }
    for (i, r) in reports.iter().enumerate() {
        println!(
            "[{i}] {} — {} {}, driver {} ({})\n    max_storage_buffer_binding_size {} B, max_buffer_size {} B, \
             max_compute_workgroups_per_dimension {}, max_compute_invocations_per_workgroup {}, timestamp_query {}",
            r.name,
            r.backend,
            r.device_type,
            if r.driver.is_empty() { "-" } else { &r.driver },
            r.driver_info,
            r.max_storage_buffer_binding_size,
            r.max_buffer_size,
            r.max_compute_workgroups_per_dimension,
            r.max_compute_invocations_per_workgroup,
            r.timestamp_query
        );
    }
    println!("--backend auto picks {auto_text}");
    println!("--backend gpu picks {gpu_text}");
    Ok(())
}

/// One row of `quadmppi bench`.
#[derive(serde::Serialize)]
struct BenchRow {
    backend: String,
    adapter: String,
    device_type: String,
    samples: usize,
    horizon: usize,
    iters: u32,
    ms_per_iter_median: f64,
    ms_per_iter_p90: f64,
    sample_steps_per_s: f64,
}

fn bench_one(
    choice: BackendChoice,
    samples: usize,
    horizon: usize,
    iters: u32,
) -> Result<BenchRow, Failure> {
    use quadmppi::reference::Reference;
    use quadmppi::sim::quantile;
    let mut scenario = Preset::Circle.scenario();
    scenario.mppi.samples = samples;
    scenario.mppi.horizon = horizon;
    scenario.duration_s = (iters as f64 + 2.0) * scenario.model.dt_s;
    let backend = create_backend(choice).map_err(|e| usage(format!("--backend: {e}")))?;
    let mut controller = Controller::new(&scenario, backend).map_err(|e| usage(e.to_string()))?;
    let reference = Reference::generate(
        &scenario.reference,
        scenario.duration_s,
        scenario.model.dt_s,
    );
    let mut times = Vec::with_capacity(iters as usize);
    for i in 0..iters as usize + 2 {
        let state = *reference.sample(i);
        let t0 = std::time::Instant::now();
        controller
            .step(&state, &reference, i)
            .map_err(|e| runtime(e.to_string()))?;
        if i >= 2 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let info = controller.backend_info().clone();
    let median = quantile(&mut times, 0.5);
    Ok(BenchRow {
        backend: info.kind.name().to_string(),
        adapter: info.adapter,
        device_type: info.device_type,
        samples,
        horizon,
        iters,
        ms_per_iter_median: median,
        ms_per_iter_p90: quantile(&mut times, 0.9),
        sample_steps_per_s: (samples * horizon) as f64 / (median * 1e-3),
    })
}

fn run_bench(args: BenchArgs) -> Result<(), Failure> {
    let backends: &[BackendChoice] = match args.backend {
        BenchBackend::Cpu => &[BackendChoice::Cpu],
        BenchBackend::Gpu => &[BackendChoice::Gpu],
        BenchBackend::All => &[BackendChoice::Cpu, BackendChoice::Gpu],
    };
    let mut rows = Vec::new();
    for &k in &args.samples {
        for &b in backends {
            rows.push(bench_one(b, k as usize, args.horizon as usize, args.iters)?);
        }
    }
    if args.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
        return Ok(());
    }
    println!("| backend | adapter | K | N | median ms | p90 ms | sample-steps/s |");
    println!("|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {:.3} | {:.3} | {:.3e} |",
            r.backend,
            r.adapter,
            r.samples,
            r.horizon,
            r.ms_per_iter_median,
            r.ms_per_iter_p90,
            r.sample_steps_per_s
        );
    }
    Ok(())
}
