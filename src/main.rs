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
use quadmppi::report::{metres_after_loop_1, plural, summary_text};
use quadmppi::sim::FlightSummary;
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
    #[command(after_help = AFTER_LOOP_1)]
    Fly(Box<FlyArgs>),
    /// Fly the paper's three presets and their precise twins, and compare with its claims.
    #[command(after_help = AFTER_LOOP_1)]
    Reproduce(ReproduceArgs),
    /// List every wgpu adapter and say which one `--backend auto` picks, and why.
    Adapters(AdaptersArgs),
    /// Time full controller steps per backend and sample count.
    Bench(BenchArgs),
    /// Fly one preset at several sample counts: what scale buys in tracking error.
    // sweep refuses --animate with a message, so its help does not offer it.
    #[command(
        after_help = AFTER_LOOP_1,
        mut_arg("out", |a| a.help(SWEEP_OUT_HELP)),
        mut_arg("animate", |a| a.hide(true))
    )]
    Sweep(SweepArgs),
    /// List the presets (the paper's and the precise ones), or print one as a scenario file.
    Presets(PresetsArgs),
    /// Fly one preset over a grid of mass error, wind, sensor noise and delay, several seeds each.
    Robustness(RobustnessArgs),
}

/// The definition of the "after loop 1" errors, shown under `--help`.
const AFTER_LOOP_1: &str =
    "\"After loop 1\": errors measured only over the plant steps after the first \
reference period (one loop: 5 s for the paper presets), once the vehicle has settled onto \
the path. A flight shorter than one loop has none and shows n/a (under one loop).";

/// What `sweep --out DIR` writes.
const SWEEP_OUT_HELP: &str =
    "Write sweep.md (the table), sweep.json (one flight summary per K) and \
sweep.png (RMS and max error after loop 1 against K) into this directory";

#[derive(Args)]
struct RobustnessArgs {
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
    /// Writes robustness.csv and robustness.json into this directory.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON array instead of the table.
    #[arg(long)]
    json: bool,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct PresetsArgs {
    /// Print this preset as TOML (a complete scenario file).
    #[arg(long, value_enum, value_name = "NAME")]
    toml: Option<Preset>,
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
    /// Which backends to time; `all` interleaves them per K so they are compared side by side.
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
    /// Also time the scalar CPU path (the reference twin), to show what the lanes buy.
    #[arg(long)]
    with_scalar: bool,
    /// Print one JSON array instead of the table.
    #[arg(long)]
    json: bool,
    /// Also write the rows as CSV to this file.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Also draw throughput against K (log-log, one line per backend) into this PNG.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args)]
struct SweepArgs {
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
    /// Noise seed of the first flight at each K.
    #[arg(
        long,
        value_name = "N",
        default_value = "0",
        allow_negative_numbers = true
    )]
    seed: u64,
    /// Seeds flown at each K (seed, seed + 1, …); the table gives their median and range.
    #[arg(long, value_name = "N", default_value = "1", value_parser = clap::value_parser!(u32).range(1..=1000))]
    seeds: u32,
    /// Where the rollouts run.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendChoice,
    #[command(flatten)]
    output: OutputArgs,
}

/// A finite number greater than zero.
fn positive_number(s: &str) -> Result<f64, String> {
    number_where(s, |v| v > 0.0, "a positive finite number")
}

/// Parses `s` as a finite number for which `ok` holds; `what` describes the valid range.
fn number_where(s: &str, ok: impl Fn(f64) -> bool, what: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && ok(v) {
        Ok(v)
    } else {
        Err(format!("must be {what} (got {s})"))
    }
}

/// A fraction in (0, 1].
fn fraction(s: &str) -> Result<f64, String> {
    number_where(s, |v| v > 0.0 && v <= 1.0, "a fraction in (0, 1]")
}

/// A correlation in [0, 1).
fn correlation(s: &str) -> Result<f64, String> {
    number_where(s, |v| (0.0..1.0).contains(&v), "a number in [0, 1)")
}

/// A finite number.
fn finite_number(s: &str) -> Result<f64, String> {
    number_where(s, |_| true, "a finite number")
}

#[derive(Args)]
struct OutputArgs {
    /// Write the per-step CSV log, the JSON summary and the pictures into this directory
    /// (reproduce: one folder per preset, and reproduce.json) [default: none, nothing is written]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON document on stdout instead of the readable summary.
    #[arg(long)]
    json: bool,
    /// Hide the progress bar.
    #[arg(long, short)]
    quiet: bool,
    /// With --out, also write flight.gif for flights over 20 s (shorter ones always get
    /// one). Needs --out.
    #[arg(long)]
    animate: bool,
}

#[derive(Args)]
struct FlyArgs {
    /// A scenario file (TOML) with every parameter of the run; the flags below override it
    /// [default: none, the --trajectory preset]
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The paper preset to fly (its shape and its cost, noise and PID parameters); with
    /// --config, only the reference shape [default: circle, or the file's shape]
    #[arg(long, value_enum)]
    trajectory: Option<Preset>,
    /// A CSV file of the path to fly instead of the shape: a header naming t,x,y,z (and
    /// optionally vx,vy,vz and yaw), then one row per point (s, m, m/s, rad); times
    /// increasing, at most 1 s apart [default: none, the scenario's shape]. Without
    /// --duration the flight lasts until the file's last time
    #[arg(long, value_name = "FILE.csv")]
    reference: Option<PathBuf>,
    /// A TOML file of `[[obstacles]]` tables (spheres and cylinders, static or moving) that
    /// replaces the scenario's obstacles [default: the scenario's; none for the presets]
    #[arg(long, value_name = "FILE")]
    obstacles: Option<PathBuf>,
    /// Flight length in seconds [default: the scenario's; 400 for the presets]
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number)]
    duration: Option<f64>,
    /// Rollouts per control step K [default: the scenario's; 500 for the presets]
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Option<u32>,
    /// Horizon N in steps of 0.05 s [default: the scenario's; 20 for the presets]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_HORIZON as i64))]
    horizon: Option<u32>,
    /// Noise seed; the same seed gives a bit-identical flight [default: the scenario's; 0
    /// for the presets]
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    seed: Option<u64>,
    /// Where the rollouts run [default: the scenario's; auto for the presets]
    #[arg(long, value_enum)]
    backend: Option<BackendChoice>,
    /// Reference scale in metres (the circle's radius) [default: the scenario's; 4 for the
    /// presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = positive_number)]
    scale: Option<f64>,
    /// Reference altitude in metres [default: the scenario's; 4 for the presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = finite_number)]
    altitude: Option<f64>,
    /// Reference period in seconds (one loop) [default: the scenario's; 5 for the presets]
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number)]
    period: Option<f64>,
    /// MPPI temperature λ: a positive number, or `auto` to choose it each step for the
    /// effective sample size --ess-target [default: the scenario's; 0.05 for the paper
    /// presets, auto for the precise ones]
    #[arg(long, value_name = "L|auto", allow_negative_numbers = true, value_parser = quadmppi::config::Lambda::parse)]
    lambda: Option<quadmppi::config::Lambda>,
    /// With --lambda auto: the effective sample size to aim for, as a fraction of K (at
    /// least mppi.ess_min_samples) [default: the scenario's; 0.02, 0.01 for
    /// precise-figure8]
    #[arg(long, value_name = "F", allow_negative_numbers = true, value_parser = fraction)]
    ess_target: Option<f64>,
    /// Correlation of the exploration noise between horizon steps, in [0, 1): 0 is white
    /// (the paper's), higher is smoother [default: the scenario's; 0 for the paper presets,
    /// 0.6 for the precise ones]
    #[arg(long, value_name = "A", allow_negative_numbers = true, value_parser = correlation)]
    noise_correlation: Option<f64>,
    /// How costs become weights [default: the scenario's; normalized for the presets]
    #[arg(long, value_enum)]
    weighting: Option<WeightingArg>,
    /// Cost each rollout state against the reference one step earlier (the paper code's lag).
    #[arg(long)]
    lagged: bool,
    /// Use the paper code's altitude-error sign (e = z − z_ref) instead of the paper's.
    #[arg(long)]
    code_pid_sign: bool,
    #[command(flatten)]
    world: WorldArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// A fraction in (−0.9, 10].
fn mass_fraction(s: &str) -> Result<f64, String> {
    number_where(s, |v| v > -0.9 && v <= 10.0, "a fraction in (-0.9, 10]")
}

/// A finite number ≥ 0.
fn non_negative_number(s: &str) -> Result<f64, String> {
    number_where(s, |v| v >= 0.0, "a non-negative finite number")
}

/// How the simulated world differs from the controller's model.
#[derive(Args)]
struct WorldArgs {
    /// Plant mass relative to the model: 0.2 flies a plant 20 % heavier than the controller
    /// believes [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "FRACTION", allow_negative_numbers = true, value_parser = mass_fraction)]
    mass_error: Option<f64>,
    /// Mean wind speed in m/s (blowing towards +x unless the scenario says otherwise)
    /// [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "M_S", allow_negative_numbers = true, value_parser = non_negative_number)]
    wind: Option<f64>,
    /// Gust standard deviation per horizontal axis in m/s (Ornstein–Uhlenbeck, 2 s
    /// correlation) [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "M_S", allow_negative_numbers = true, value_parser = non_negative_number)]
    gust: Option<f64>,
    /// Position measurement noise std in metres (velocity 5×/s, attitude 0.5 rad/m, rates
    /// 2×/s) [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = non_negative_number)]
    sensor_noise: Option<f64>,
    /// Control delay in steps of 0.05 s [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "STEPS", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(0..=quadmppi::config::MAX_DELAY_STEPS as i64))]
    delay: Option<u32>,
}

impl WorldArgs {
    fn apply(&self, d: &mut quadmppi::config::DisturbanceConfig) {
        if let Some(v) = self.mass_error {
            d.mass_error = v;
        }
        if let Some(v) = self.wind {
            d.wind_m_s = v;
        }
        if let Some(v) = self.gust {
            d.gust_m_s = v;
        }
        if let Some(v) = self.sensor_noise {
            d.sensor_noise_m = v;
        }
        if let Some(v) = self.delay {
            d.delay_steps = v as usize;
        }
    }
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

/// A failed control step: a batch the device cannot hold is bad input (2), the rest a failed run (1).
fn control_failure(e: quadmppi::controller::ControlError) -> Failure {
    use quadmppi::backend::BackendError;
    use quadmppi::controller::ControlError;
    match e {
        ControlError::Backend(BackendError::TooLarge(m)) => usage(format!("--samples: {m}")),
        ControlError::Config(c) => usage(c.to_string()),
        ControlError::Interrupted => Failure {
            code: 130,
            message: "interrupted; no output was written".to_string(),
        },
        other => runtime(other.to_string()),
    }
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
            let mut line = clap_error_line(&e.to_string());
            if let Some(tip) = subcommand_tip(&e) {
                line.push_str(&tip);
            }
            eprintln!("{line}");
            return ExitCode::from(2);
        }
    };
    // Ctrl-C stops the flight at its next step; partial output files are then removed.
    let _ = ctrlc::set_handler(quadmppi::sim::interrupt);
    let result = match cli.command {
        Command::Fly(args) => run_fly(*args),
        Command::Reproduce(args) => run_reproduce(args),
        Command::Adapters(args) => run_adapters(args),
        Command::Bench(args) => run_bench(args),
        Command::Sweep(args) => run_sweep(args),
        Command::Presets(args) => run_presets(args),
        Command::Robustness(args) => run_robustness(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// clap's error on one line: its first line (the flag and the problem), then the values it
/// lists and its suggestions ("tip: a similar subcommand exists: 'fly'"), without the usage
/// block, so a mistyped name still gets clap's help.
fn clap_error_line(text: &str) -> String {
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let mut line = lines
        .next()
        .unwrap_or("error: invalid arguments")
        .to_string();
    for extra in lines.take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more")) {
        line.push_str(if extra.starts_with('[') { " " } else { "; " });
        line.push_str(extra);
    }
    line
}

/// A suggestion for a mistyped subcommand that clap's own similarity test misses: it
/// compares letters in place, so a swap of two letters (`fyl`) gets no tip. Any
/// subcommand within two edits, transpositions counted as one, is suggested.
fn subcommand_tip(e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::InvalidSubcommand || e.get(ContextKind::SuggestedSubcommand).is_some()
    {
        return None;
    }
    let Some(ContextValue::String(typed)) = e.get(ContextKind::InvalidSubcommand) else {
        return None;
    };
    let cli = <Cli as clap::CommandFactory>::command();
    let best = cli
        .get_subcommands()
        .map(|c| (edit_distance(typed, c.get_name()), c.get_name().to_string()))
        .filter(|(d, name)| *d <= 2 && *d < name.len().max(typed.len()) / 2 + 1)
        .min()?;
    Some(format!("; tip: a similar subcommand exists: '{}'", best.1))
}

/// Edits (insert, delete, substitute, swap two neighbours) between `a` and `b`: the
/// optimal string alignment distance.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    d[0] = (0..=b.len()).collect();
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = (d[i - 1][j] + 1)
                .min(d[i][j - 1] + 1)
                .min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[a.len()][b.len()]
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

/// Every file a quadmppi command writes into an `--out` directory. A preset's name is also a
/// folder that `reproduce` fills with the first seven.
const OUTPUT_FILES: &[&str] = &[
    "flight.csv",
    "summary.json",
    "tracking.png",
    "path.png",
    "controls.png",
    "rollouts.png",
    "flight.gif",
    "reproduce.json",
    "sweep.json",
    "sweep.md",
    "sweep.png",
    "robustness.csv",
    "robustness.json",
];

/// Removes what an earlier run left in `dir`: the files named in [`OUTPUT_FILES`], also
/// inside the preset folders, and those folders once empty. Without this an old
/// `flight.gif` would survive beside a new run that writes none. Says on stderr which files
/// went; files quadmppi does not write are left alone. Called only once the run's input is
/// known to be good, so bad input never costs the earlier run.
fn clear_earlier_run(dir: &Path) -> Result<(), Failure> {
    let mut removed = Vec::new();
    let mut folders = vec![(dir.to_path_buf(), String::new())];
    folders.extend(
        Preset::EVERY
            .iter()
            .map(|p| (dir.join(p.name()), format!("{}/", p.name()))),
    );
    for (folder, prefix) in &folders {
        for name in OUTPUT_FILES {
            let file = folder.join(name);
            if file.is_file() {
                std::fs::remove_file(&file).map_err(|e| {
                    usage(format!(
                        "--out {}: cannot remove the earlier run's {}: {e}",
                        dir.display(),
                        file.display()
                    ))
                })?;
                removed.push(format!("{prefix}{name}"));
            }
        }
        if !prefix.is_empty() {
            // Fails, and keeps the folder, when it holds anything else.
            let _ = std::fs::remove_dir(folder);
        }
    }
    if !removed.is_empty() {
        eprintln!(
            "removed {} of an earlier run from {}: {}",
            plural(removed.len() as u64, "file"),
            dir.display(),
            removed.join(", ")
        );
    }
    Ok(())
}

/// Lists the files a run wrote on stderr, one line each.
fn report_written(files: &[PathBuf]) {
    for f in files {
        eprintln!("wrote {}", f.display());
    }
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

/// Flights up to this long (s) always get `flight.gif` with `--out`; longer ones need
/// `--animate`.
const ALWAYS_ANIMATE_S: f64 = 20.0;

/// Flies `scenario` on its backend (along `reference` instead of its shape when given),
/// drawing progress and writing `out` (CSV log, JSON summary, pictures) if asked.
/// `clear`, when given, is the `--out` directory whose earlier run is removed once the
/// controller is ready (see [`clear_earlier_run`]); `out` is created after that. Every file
/// written is appended to `written`.
fn fly_scenario(
    scenario: &Scenario,
    reference: Option<&quadmppi::reference::Reference>,
    out: Option<&Path>,
    clear: Option<&Path>,
    quiet: bool,
    animate: bool,
    written: &mut Vec<PathBuf>,
) -> Result<FlightSummary, Failure> {
    use quadmppi::report::figures;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    let backend = create_backend(scenario.backend).map_err(|e| usage(format!("--backend: {e}")))?;
    let mut controller = Controller::new(scenario, backend).map_err(|e| usage(e.to_string()))?;
    if let Some(r) = reference {
        controller.set_reference(r.clone());
    }
    if let Some(dir) = clear {
        clear_earlier_run(dir)?;
    }
    if let Some(dir) = out {
        prepare_out_dir(dir)?;
    }
    let in_dir = |name: &str| out.map(|d| d.join(name));
    let file_error = |name: &str, e: &dyn std::fmt::Display| {
        runtime(format!(
            "{}: {e}",
            in_dir(name).unwrap_or_default().display()
        ))
    };
    let mut log = match in_dir("flight.csv") {
        Some(f) => Some(CsvLog::create(&f).map_err(|e| file_error("flight.csv", &e))?),
        None => None,
    };
    let steps = scenario.steps();
    let animate = out.is_some() && (animate || scenario.duration_s <= ALWAYS_ANIMATE_S);
    // Four evenly spaced steps for rollouts.png; every frame's step for the animation.
    let stills: Vec<usize> = (1..=4).map(|i| i * steps / 5).collect();
    let top_n = |i: usize| {
        let wanted = out.is_some()
            && (stills.contains(&i) || (animate && i % figures::STEPS_PER_FRAME == 0));
        wanted.then_some(figures::TOP_ROLLOUTS)
    };
    let mut records = Vec::with_capacity(if out.is_some() { steps } else { 0 });
    let bar = progress_bar(steps, quiet, &scenario.name);
    let (summary, snapshots) =
        quadmppi::sim::fly_with_snapshots(scenario, &mut controller, top_n, |r| {
            if let Some(log) = log.as_mut() {
                log.record(r);
                records.push(*r);
            }
            if r.step % 20 == 0 {
                bar.set_position(r.step as u64);
                bar.set_message(format!("err {:.3} m", r.position_error_m));
            }
        })
        .map_err(control_failure)?;
    bar.finish_and_clear();
    if let (Some(dir), Some(log)) = (out, log) {
        log.commit().map_err(|e| file_error("flight.csv", &e))?;
        written.push(dir.join("flight.csv"));
        let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomic(&dir.join("summary.json"), json.as_bytes())
            .map_err(|e| file_error("summary.json", &e))?;
        written.push(dir.join("summary.json"));
        let reference = match reference {
            Some(r) => r.clone(),
            None => quadmppi::reference::Reference::generate(
                &scenario.reference,
                scenario.duration_s,
                scenario.model.dt_s,
            ),
        };
        figures::tracking(&dir.join("tracking.png"), &records).map_err(runtime)?;
        figures::path(
            &dir.join("path.png"),
            &records,
            &reference,
            &scenario.obstacles,
        )
        .map_err(runtime)?;
        figures::controls(&dir.join("controls.png"), &records, &scenario.model).map_err(runtime)?;
        let still_snaps: Vec<_> = snapshots
            .iter()
            .filter(|(i, _)| stills.contains(i))
            .cloned()
            .collect();
        figures::rollouts(
            &dir.join("rollouts.png"),
            &still_snaps,
            &records,
            &scenario.obstacles,
        )
        .map_err(runtime)?;
        for name in ["tracking.png", "path.png", "controls.png", "rollouts.png"] {
            written.push(dir.join(name));
        }
        if animate {
            // Encoding takes seconds for a long flight; the bar says it is under way.
            let frames = figures::gif_frames(records.len());
            let bar = progress_bar(frames, quiet, "flight.gif");
            bar.set_style(
                ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} frames ({eta})")
                    .expect("static template")
                    .progress_chars("=> "),
            );
            figures::flight_gif(
                &dir.join("flight.gif"),
                &records,
                &snapshots,
                &reference,
                &scenario.obstacles,
                |done| bar.set_position(done as u64),
            )
            .map_err(runtime)?;
            bar.finish_and_clear();
            written.push(dir.join("flight.gif"));
        }
    }
    Ok(summary)
}

fn run_fly(args: FlyArgs) -> Result<(), Failure> {
    let mut scenario = match &args.config {
        Some(file) => {
            let mut s = quadmppi::scenario_file::load(file).map_err(|e| usage(e.to_string()))?;
            if let Some(t) = args.trajectory {
                s.reference.shape = t.shape();
            }
            s
        }
        None => args.trajectory.unwrap_or(Preset::Circle).scenario(),
    };
    if let Some(file) = &args.obstacles {
        scenario.obstacles = quadmppi::scenario_file::load_obstacles(file)
            .map_err(|e| usage(format!("--obstacles: {e}")))?;
    }
    let reference = match &args.reference {
        Some(file) => {
            let r = quadmppi::reference::Reference::load_csv(file, scenario.model.dt_s)
                .map_err(|e| usage(format!("--reference: {}: {e}", file.display())))?;
            if args.duration.is_none() {
                scenario.duration_s = r.end_s();
            }
            Some(r)
        }
        None => None,
    };
    if let Some(d) = args.duration {
        scenario.duration_s = d;
    }
    if let Some(b) = args.backend {
        scenario.backend = b;
    }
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
    if let Some(f) = args.ess_target {
        scenario.mppi.ess_target = f;
    }
    if let Some(a) = args.noise_correlation {
        scenario.mppi.noise_correlation = a;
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
    args.world.apply(&mut scenario.disturbance);
    check_animate(&args.output)?;
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let mut written = Vec::new();
    let summary = fly_scenario(
        &scenario,
        reference.as_ref(),
        args.output.out.as_deref(),
        args.output.out.as_deref(),
        args.output.quiet,
        args.output.animate,
        &mut written,
    )?;
    if args.output.json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print!("{}", summary_text(&summary, scenario.obstacles.len()));
    }
    report_written(&written);
    Ok(())
}

/// `--animate` writes into `--out`; without it there is nowhere to write, so it is refused
/// rather than silently ignored.
fn check_animate(output: &OutputArgs) -> Result<(), Failure> {
    if output.animate && output.out.is_none() {
        return Err(usage(
            "--animate needs --out DIR: the animation is written there as flight.gif",
        ));
    }
    Ok(())
}

/// The paper's claims, per preset: error below 0.5 m at 10–20 km/h.
const CLAIM_MAX_ERROR_M: f64 = 0.5;
const CLAIM_SPEED_KMH: (f64, f64) = (10.0, 20.0);

fn run_reproduce(args: ReproduceArgs) -> Result<(), Failure> {
    check_animate(&args.output)?;
    if let Some(dir) = &args.output.out {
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
        scenario.mppi.seed = args.seed;
        scenario.backend = args.backend;
        let sub = args.output.out.as_ref().map(|d| d.join(preset.name()));
        // The earlier run goes once the first flight is ready to start.
        let clear = args.output.out.as_deref().filter(|_| i == 0);
        rows.push(fly_scenario(
            &scenario,
            None,
            sub.as_deref(),
            clear,
            args.output.quiet,
            args.output.animate,
            &mut written,
        )?);
    }
    // No verdict without an error after loop 1 to judge (a flight under one loop).
    let meets = |s: &FlightSummary| -> Option<bool> {
        (!s.max_position_error_after_first_loop_m.is_nan()).then(|| {
            !s.diverged
                && s.max_position_error_after_first_loop_m < CLAIM_MAX_ERROR_M
                && (CLAIM_SPEED_KMH.0..=CLAIM_SPEED_KMH.1).contains(&s.mean_speed_kmh)
        })
    };
    if args.output.json {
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
    if let Some(dir) = &args.output.out {
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("reproduce.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.join("reproduce.json").display())))?;
        written.push(dir.join("reproduce.json"));
    }
    report_written(&written);
    Ok(())
}

/// The faithful and precise flights of each shape side by side (`rows` holds them in
/// pairs, faithful first).
fn reproduce_table(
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

/// Checks that `file` can be created (its directory exists and is writable), naming `flag`.
fn check_output_file(flag: &str, file: &Path, extension: Option<&str>) -> Result<(), Failure> {
    if let Some(ext) = extension {
        if file.extension().and_then(|e| e.to_str()) != Some(ext) {
            return Err(usage(format!(
                "{flag} {}: must end in .{ext}",
                file.display()
            )));
        }
    }
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(usage(format!(
            "{flag} {}: directory {} does not exist",
            file.display(),
            dir.display()
        )));
    }
    let probe = dir.join(format!(".quadmppi-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| {
        usage(format!(
            "{flag} {}: directory is not writable: {e}",
            file.display()
        ))
    })?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

fn bench_csv(rows: &[quadmppi::bench::BenchRow]) -> String {
    let mut s = String::from("backend,path,adapter,device_type,samples,horizon,iters,ms_per_iter_median,ms_per_iter_p90,kernel_ms_median,sample_steps_per_s,peak_rss_mib\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},\"{}\",{},{},{},{},{},{},{},{},{}\n",
            r.backend,
            r.path,
            r.adapter.replace('"', "'"),
            r.device_type,
            r.samples,
            r.horizon,
            r.iters,
            r.ms_per_iter_median,
            r.ms_per_iter_p90,
            r.kernel_ms_median.map_or(String::new(), |m| format!("{m}")),
            r.sample_steps_per_s,
            r.peak_rss_mib.map_or(String::new(), |m| format!("{m:.1}"))
        ));
    }
    s
}

fn run_bench(args: BenchArgs) -> Result<(), Failure> {
    use quadmppi::backend::cpu::{CpuBackend, CpuPath};
    use quadmppi::backend::RolloutBackend;
    use quadmppi::bench::time_controller_steps;
    if let Some(f) = &args.csv {
        check_output_file("--csv", f, None)?;
    }
    if let Some(f) = &args.plot {
        check_output_file("--plot", f, Some("png"))?;
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    // Peak memory per row, not the process's maximum so far (see `RssLedger`).
    let mut ledger = quadmppi::bench::RssLedger::start();
    let mut make =
        |f: &mut dyn FnMut() -> Result<Box<dyn RolloutBackend>, Failure>| match &mut ledger {
            Some(l) => l.made(f),
            None => f(),
        };
    // Each backend is made once and reused for every K, as the benches do.
    let mut backends: Vec<(&str, Option<Box<dyn RolloutBackend>>)> = Vec::new();
    if matches!(args.backend, BenchBackend::Cpu | BenchBackend::All) {
        let lanes = make(&mut || Ok(Box::new(CpuBackend::with_path(CpuPath::Lanes, threads))))?;
        backends.push(("lanes", Some(lanes)));
    }
    if args.with_scalar {
        let scalar = make(&mut || Ok(Box::new(CpuBackend::with_path(CpuPath::Scalar, 1))))?;
        backends.push(("scalar", Some(scalar)));
    }
    if matches!(args.backend, BenchBackend::Gpu | BenchBackend::All) {
        let gpu = make(&mut || {
            create_backend(BackendChoice::Gpu).map_err(|e| usage(format!("--backend: {e}")))
        })?;
        backends.push(("wgsl", Some(gpu)));
    }
    let bar = progress_bar(args.samples.len() * backends.len(), args.quiet, "bench");
    bar.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} runs {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    let mut rows = Vec::new();
    for &k in &args.samples {
        for (index, (path, slot)) in backends.iter_mut().enumerate() {
            bar.set_message(format!("{path} K = {k}"));
            let backend = slot.take().expect("each backend comes back after its run");
            if let Some(l) = &mut ledger {
                l.row_starts();
            }
            let (mut row, backend) =
                time_controller_steps(backend, path, k as usize, args.horizon as usize, args.iters)
                    .map_err(control_failure)?;
            row.peak_rss_mib = ledger.as_mut().map(|l| l.row_ended(index));
            *slot = Some(backend);
            rows.push(row);
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let mut written = Vec::new();
    if let Some(f) = &args.csv {
        write_atomic(f, bench_csv(&rows).as_bytes())
            .map_err(|e| runtime(format!("--csv {}: {e}", f.display())))?;
        written.push(f.clone());
    }
    if let Some(f) = &args.plot {
        use quadmppi::report::plot::{line_chart, Axis, Series};
        let mut series: Vec<Series> = Vec::new();
        for r in &rows {
            let label = format!("{} {} ({})", r.backend, r.path, r.adapter);
            match series.iter_mut().find(|s| s.label == label) {
                Some(s) => s.points.push((r.samples as f64, r.sample_steps_per_s)),
                None => series.push(Series {
                    label,
                    points: vec![(r.samples as f64, r.sample_steps_per_s)],
                }),
            }
        }
        line_chart(
            f,
            &format!("Controller step throughput, N = {}", args.horizon),
            "samples K",
            "sample-steps per second",
            Axis::Log,
            Axis::Log,
            &series,
        )
        .map_err(|e| runtime(format!("--plot {e}")))?;
        written.push(f.clone());
    }
    if args.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
        report_written(&written);
        return Ok(());
    }
    println!(
        "| backend | path | adapter | K | N | median ms | p90 ms | kernel ms | sample-steps/s | peak RSS |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {} | {:.3e} | {} |",
            r.backend,
            r.path,
            r.adapter,
            r.samples,
            r.horizon,
            r.ms_per_iter_median,
            r.ms_per_iter_p90,
            r.kernel_ms_median
                .map_or("-".to_string(), |m| format!("{m:.3}")),
            r.sample_steps_per_s,
            r.peak_rss_mib
                .map_or("-".to_string(), |m| format!("{m:.0} MiB"))
        );
    }
    let ratio = |a: &str, b: &str, k: usize| {
        let find = |p: &str| {
            rows.iter()
                .find(|r| r.path == p && r.samples == k)
                .map(|r| r.sample_steps_per_s)
        };
        Some(find(a)? / find(b)?)
    };
    let mut lines = Vec::new();
    for &k in &args.samples {
        let k = k as usize;
        let mut parts = Vec::new();
        if let Some(r) = ratio("lanes", "wgsl", k) {
            parts.push(format!("CPU/GPU {r:.2}×"));
        }
        if let Some(r) = ratio("lanes", "scalar", k) {
            parts.push(format!("lanes/scalar {r:.2}×"));
        }
        if !parts.is_empty() {
            lines.push(format!("K = {k}: {}", parts.join(", ")));
        }
    }
    if !lines.is_empty() {
        println!("\nthroughput ratios: {}", lines.join("; "));
    }
    report_written(&written);
    Ok(())
}

fn run_sweep(args: SweepArgs) -> Result<(), Failure> {
    use quadmppi::bench::Spread;
    use quadmppi::report::plot::{line_chart, Axis, Series};
    if args.output.animate {
        return Err(usage(
            "--animate: sweep writes no animation; for one K use `quadmppi fly --samples K --out DIR --animate`",
        ));
    }
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let mut scenario = args.trajectory.scenario();
    scenario.duration_s = args.duration;
    scenario.mppi.seed = args.seed;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    if let Some(dir) = &args.output.out {
        clear_earlier_run(dir)?;
    }
    let samples: Vec<usize> = args.samples.iter().map(|&k| k as usize).collect();
    let seeds: Vec<u64> = (0..args.seeds as u64)
        .map(|i| args.seed.wrapping_add(i))
        .collect();
    let steps = scenario.steps();
    let flights = samples.len() * seeds.len();
    let bar = progress_bar(steps * flights, args.output.quiet, "sweep");
    let mut backend_error = None;
    let rows = quadmppi::bench::sweep(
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
    let per_k: Vec<(usize, &[quadmppi::bench::SweepRow])> = samples
        .iter()
        .zip(rows.chunks(seeds.len()))
        .map(|(&k, r)| (k, r))
        .collect();
    let spread = |r: &[quadmppi::bench::SweepRow], f: fn(&FlightSummary) -> f64| {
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
    if let Some(dir) = &args.output.out {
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
    if args.output.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.output.out {
        report_written(&["sweep.json", "sweep.md", "sweep.png"].map(|n| dir.join(n)));
    }
    Ok(())
}
fn run_presets(args: PresetsArgs) -> Result<(), Failure> {
    match args.toml {
        Some(p) => print!("{}", quadmppi::scenario_file::to_toml(&p.scenario())),
        None => {
            for p in Preset::EVERY {
                let s = p.scenario();
                println!(
                    "{:22} K = {}, λ = {}, σ = {:?}, α = {}, c_p = {}, heading weight {}, floor {}, time decay {}, {} s",
                    p.name(),
                    s.mppi.samples,
                    s.mppi.lambda,
                    s.mppi.noise_sigma,
                    s.mppi.noise_correlation,
                    s.cost.position_weight,
                    s.cost.heading_weight,
                    s.cost.stage_floor,
                    s.cost.time_decay,
                    s.duration_s
                );
            }
        }
    }
    Ok(())
}

fn run_robustness(args: RobustnessArgs) -> Result<(), Failure> {
    use quadmppi::robustness::{grid, run};
    if let Some(dir) = &args.out {
        prepare_out_dir(dir)?;
    }
    let mut scenario = args.trajectory.scenario();
    scenario.duration_s = args.duration;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    if let Some(dir) = &args.out {
        clear_earlier_run(dir)?;
    }
    let cases = grid(args.axes);
    let seeds = args.seeds as usize;
    let bar = progress_bar(cases.len() * seeds, args.quiet, "robustness");
    bar.set_style(
        ProgressStyle::with_template("{prefix:>14} [{bar:40}] {pos}/{len} flights ({eta})")
            .expect("static template")
            .progress_chars("=> "),
    );
    let mut backend_error = None;
    let rows = run(
        &scenario,
        &cases,
        seeds,
        || create_backend(args.backend).inspect_err(|e| backend_error = Some(e.to_string())),
        |done| bar.set_position(done as u64),
    );
    bar.finish_and_clear();
    let rows = match (rows, backend_error) {
        (_, Some(e)) => return Err(usage(format!("--backend: {e}"))),
        (r, None) => r.map_err(control_failure)?,
    };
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
    if let Some(dir) = &args.out {
        write_atomic(&dir.join("robustness.csv"), csv.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
        let json = serde_json::to_string_pretty(&rows).expect("rows serialise");
        write_atomic(&dir.join("robustness.json"), json.as_bytes())
            .map_err(|e| runtime(format!("{}: {e}", dir.display())))?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&rows).expect("rows serialise"));
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.out {
        report_written(&["robustness.csv", "robustness.json"].map(|n| dir.join(n)));
    }
    Ok(())
}
