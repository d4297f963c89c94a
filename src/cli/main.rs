//! The `quadmppi` command line: parses flags, maps them onto the config structs, prints.
mod adapters;
mod bench;
mod closed_pipe;
mod fleet;
mod fly;
mod identify;
mod presets;
mod rate;
mod reproduce;
mod robustness;
mod sweep;

use adapters::{run_adapters, AdaptersArgs};
use bench::{run_bench, BenchArgs};
use fleet::{run_fleet, FleetArgs};
use fly::{fly_scenario, run_fly, FlyArgs};
use identify::{run_identify, IdentifyArgs};
use presets::{run_presets, PresetsArgs};
use rate::{apply_overrides, RateArgs};
use reproduce::{run_reproduce, ReproduceArgs};
use robustness::{run_robustness, RobustnessArgs};
use sweep::{run_sweep, SweepArgs};

use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::config::{PidSign, Scenario, TimeAlignment};
use quadmppi::controller::Controller;
use quadmppi::harness::report::atomic::write_atomic;
use quadmppi::harness::report::csv_log::CsvLog;
use quadmppi::harness::report::{metres_after_loop_1, plural, summary_text};
use quadmppi::harness::scenario_file::edit_distance;
use quadmppi::harness::sim::FlightSummary;
use quadmppi::kernels::reduce::Weighting;
use quadmppi::overrides::ScenarioOverrides;
use quadmppi::presets::Preset;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// MPPI control of quadrotors: fly the paper's trajectories, reproduce its results.
#[derive(Parser)]
#[command(name = "quadmppi", version, about, after_help = EXIT_CODES)]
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
        mut_arg("seed", |a| a.help("Noise seed of the first flight at each K")),
        mut_arg("out", |a| a.help(SWEEP_OUT_HELP)),
        mut_arg("animate", |a| a.hide(true))
    )]
    Sweep(SweepArgs),
    /// List the presets (the paper's and the precise ones), or print one as a scenario file.
    Presets(PresetsArgs),
    /// Fly one preset over a grid of mass error, wind, sensor noise and delay, several seeds each.
    Robustness(RobustnessArgs),
    /// Fly B vehicles in lockstep, each on its own path, their rollouts one job per step.
    #[command(after_help = AFTER_LOOP_1)]
    Fleet(FleetArgs),
    /// Fit a vehicle (mass, drag, rate loop, delay) to a flight log and print its vehicle file.
    Identify(IdentifyArgs),
}

/// The exit codes, shown under `quadmppi --help` ([`CliError::exit_code`]).
const EXIT_CODES: &str = "Exit codes: 0 done; 1 the run failed (a device error, an \
unwritable file); 2 bad input, nothing flown; 3 flown and written, but a flight diverged \
(fly, reproduce, fleet); 130 stopped by Ctrl-C (fly and reproduce write what was flown).";

/// The definition of the "after loop 1" errors, shown under `--help`.
const AFTER_LOOP_1: &str =
    "\"After loop 1\": errors measured only over the plant steps after the first \
reference period (one loop: 5 s for the paper presets; for a --reference CSV path, until it \
first comes back to its start), once the vehicle has settled onto the path. The line, and a \
CSV path that never comes back, have no loops and show \"after 2 s\" instead. A flight \
shorter than one loop has none and shows n/a (under one loop).";

/// What `sweep --out DIR` writes.
const SWEEP_OUT_HELP: &str =
    "Write sweep.md (the table), sweep.json (one flight summary per K) and \
sweep.png (RMS and max error after loop 1 against K) into this directory";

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

/// A noise seed: a whole number in 0..=2^64 − 1, the range said when `s` is not one.
fn seed_number(s: &str) -> Result<u64, String> {
    s.parse()
        .map_err(|_| format!("{s} is not an integer in 0..={}", u64::MAX))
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

/// Where a command's results go: `--out DIR`, `--json`, `--quiet`, worded for fly and
/// reproduce (a command that writes other things rewords them with `mut_arg`).
#[derive(Args)]
struct ReportArgs {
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
}

/// The results of commands that fly whole flights: [`ReportArgs`] and `--animate`.
#[derive(Args)]
struct OutputArgs {
    #[command(flatten)]
    report: ReportArgs,
    /// With --out, also write flight.gif for flights over 20 s (shorter ones always get
    /// one). Needs --out.
    #[arg(long)]
    animate: bool,
}

/// `--seed N`, the noise seed of a command's first flight (0 unless given).
#[derive(Args)]
struct SeedArgs {
    /// Noise seed.
    #[arg(
        long,
        value_name = "N",
        default_value = "0",
        allow_negative_numbers = true,
        value_parser = seed_number
    )]
    seed: u64,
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
    /// Control delay in steps of the control period (0.05 s for the presets) [default: the
    /// scenario's; 0 for the presets]
    #[arg(long, value_name = "STEPS", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(0..=quadmppi::config::MAX_DELAY_STEPS as i64))]
    delay: Option<u32>,
    /// The delay the controller is told, in seconds (model.delay_s): it predicts the
    /// measured state over the commands still in flight and plans from there. Separate from
    /// --delay, the plant's, so a mismatch can be flown; need not be a multiple of the
    /// control step [default: the scenario's; 0 for the presets]
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = model_delay)]
    model_delay: Option<f64>,
    #[command(flatten)]
    observer: ObserverArgs,
}

/// A delay in seconds, in [0, MAX_MODEL_DELAY_S].
fn model_delay(s: &str) -> Result<f64, String> {
    let most = quadmppi::config::MAX_MODEL_DELAY_S;
    number_where(
        s,
        |v| (0.0..=most).contains(&v),
        &format!("a delay in seconds in [0, {most}]"),
    )
}

/// Whether the controller observes the disturbance.
#[derive(Args)]
pub(crate) struct ObserverArgs {
    /// Estimate the unmodelled acceleration (wind, mass and drag error) from each step's
    /// measured state and add it to the rollouts' dynamics (observer.enabled)
    /// [default: the scenario's]
    #[arg(long, conflicts_with = "no_observer")]
    observer: bool,
    /// Turn the disturbance observer off (observer.enabled = false)
    #[arg(long)]
    no_observer: bool,
}

impl ObserverArgs {
    /// `observer.enabled` as the flags set it; `None` when neither is given.
    pub(crate) fn enabled(&self) -> Option<bool> {
        if self.observer {
            Some(true)
        } else if self.no_observer {
            Some(false)
        } else {
            None
        }
    }
}

impl WorldArgs {
    /// The flags given, each onto its `scenario.disturbance` field.
    fn overrides(&self) -> ScenarioOverrides {
        ScenarioOverrides {
            mass_error: self.mass_error,
            wind_m_s: self.wind,
            gust_m_s: self.gust,
            sensor_noise_m: self.sensor_noise,
            delay_steps: self.delay.map(|d| d as usize),
            model_delay_s: self.model_delay,
            observer: self.observer.enabled(),
            ..ScenarioOverrides::default()
        }
    }
}

/// Declared limits and the obstacle safety margin, each onto its `[limits]` or `[cost]` key.
#[derive(Args)]
struct LimitArgs {
    /// Declare a floor: the least altitude in m (limits.floor_m) [default: the scenario's;
    /// none for the presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = finite_number)]
    floor: Option<f64>,
    /// Declare a ceiling: the greatest altitude in m (limits.ceiling_m) [default: the
    /// scenario's; none for the presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = finite_number)]
    ceiling: Option<f64>,
    /// Declare a maximum tilt from the vertical in degrees, in (0, 180)
    /// (limits.max_tilt_deg) [default: the scenario's; none for the presets]
    #[arg(long, value_name = "DEG", allow_negative_numbers = true, value_parser = positive_number)]
    max_tilt: Option<f64>,
    /// Declare a maximum speed in m/s (limits.max_speed_m_s) [default: the scenario's; none
    /// for the presets]
    #[arg(long, value_name = "M_S", allow_negative_numbers = true, value_parser = positive_number)]
    max_speed: Option<f64>,
    /// Safety margin around obstacles in m, inside which the clearance penalty grows
    /// (cost.obstacle_margin_m) [default: the scenario's; 0.5 for the presets]
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = positive_number)]
    obstacle_margin: Option<f64>,
}

impl LimitArgs {
    /// The flags given, each onto its field.
    fn overrides(&self) -> ScenarioOverrides {
        ScenarioOverrides {
            floor_m: self.floor,
            ceiling_m: self.ceiling,
            max_tilt_deg: self.max_tilt,
            max_speed_m_s: self.max_speed,
            obstacle_margin_m: self.obstacle_margin,
            ..ScenarioOverrides::default()
        }
    }
}

/// How a command failed; each maps to one exit code and one line on stderr.
#[derive(Debug)]
pub(crate) enum CliError {
    /// Bad input (a flag, a file, a value out of range): exit code 2.
    Usage(String),
    /// The run itself failed (a device error, an unwritable file mid-run): exit code 1.
    Runtime(String),
    /// Stopped by Ctrl-C: exit code 130. The line says when and what was kept; without
    /// one, nothing was.
    Interrupted(Option<String>),
    /// Flew, and wrote its output, but a flight diverged: exit code 3.
    Diverged(String),
}

impl CliError {
    /// The process exit code: 1 a failed run, 2 bad input, 3 a diverged flight, 130
    /// interrupted.
    pub(crate) fn exit_code(&self) -> u8 {
        match self {
            CliError::Usage(_) => 2,
            CliError::Runtime(_) => 1,
            CliError::Diverged(_) => 3,
            CliError::Interrupted(_) => 130,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m)
            | CliError::Runtime(m)
            | CliError::Diverged(m)
            | CliError::Interrupted(Some(m)) => f.write_str(m),
            CliError::Interrupted(None) => f.write_str("interrupted; no output was written"),
        }
    }
}

/// Refuses, before anything is sized by it, a flight of more than
/// [`quadmppi::config::MAX_FLIGHT_STEPS`] steps; `length` names where its length came from
/// and what it is (`--duration 1000000000 s`).
fn check_flight_length(scenario: &Scenario, length: &str) -> Result<(), CliError> {
    match quadmppi::config::flight_too_long(scenario.duration_s, scenario.model.dt_s) {
        Some(why) => Err(usage(format!("{length} {why}"))),
        None => Ok(()),
    }
}

/// Before a flight on the CPU backend: refuses a step over the machine's free memory and
/// warns (one line on stderr) when a step will likely not fit the control period
/// ([`quadmppi::harness::step_budget`]); `pictures` when snapshots will be taken. Hands
/// the backend back.
fn check_step_budget(
    scenario: &Scenario,
    backend: Box<dyn quadmppi::backend::RolloutBackend>,
    pictures: bool,
) -> Result<Box<dyn quadmppi::backend::RolloutBackend>, CliError> {
    use quadmppi::harness::step_budget::{
        available_memory, calibrate_cpu_step, cpu_step_bytes, memory_refusal,
    };
    if backend.info().kind != quadmppi::backend::BackendKind::Cpu {
        return Ok(backend);
    }
    let (k, n) = (scenario.mppi.samples, scenario.horizon_steps());
    let bytes = cpu_step_bytes(k, n, pictures);
    if let Some(why) = memory_refusal(k, n, bytes, available_memory()) {
        return Err(usage(format!("--samples: {why}")));
    }
    let (estimate, backend) = calibrate_cpu_step(backend, k, n).map_err(control_failure)?;
    if let Some(w) = estimate.and_then(|e| e.warning(k, n, scenario.model.dt_s)) {
        eprintln!("warning: --samples: {w}");
    }
    Ok(backend)
}

/// A failed control step: a batch the device cannot hold is bad input (2), the rest a failed run (1).
fn control_failure(e: quadmppi::controller::ControlError) -> CliError {
    use quadmppi::backend::BackendError;
    use quadmppi::controller::ControlError;
    match e {
        ControlError::Backend(BackendError::TooLarge { what, reason, .. }) => {
            usage(format!("{}: {reason}", flag_for_key(what)))
        }
        ControlError::Config(c) => usage(c.to_string()),
        ControlError::Interrupted => CliError::Interrupted(None),
        other => runtime(other.to_string()),
    }
}

/// The command-line flag that sets configuration key `key`, or the key itself where no
/// flag does (a scenario file's `obstacles`).
fn flag_for_key(key: &str) -> &str {
    match key {
        "mppi.samples" => "--samples",
        "mppi.horizon" => "--horizon",
        "vehicles" => "--vehicles",
        other => other,
    }
}

/// A fleet's failure as [`control_failure`] words it, prefixed with the vehicle to blame.
fn fleet_failure(e: quadmppi::fleet::FleetError) -> CliError {
    let prefix = e
        .vehicle
        .map(|v| format!("vehicle {v}: "))
        .unwrap_or_default();
    match control_failure(*e.error) {
        CliError::Usage(m) => usage(format!("{prefix}{m}")),
        CliError::Runtime(m) => runtime(format!("{prefix}{m}")),
        other => other,
    }
}

/// Bad input: [`CliError::Usage`].
fn usage(message: impl Into<String>) -> CliError {
    CliError::Usage(message.into())
}

/// A failed run: [`CliError::Runtime`].
fn runtime(message: impl Into<String>) -> CliError {
    CliError::Runtime(message.into())
}

fn main() -> ExitCode {
    closed_pipe::end_quietly_on_closed_pipe();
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
    // Ctrl-C stops the flight at its next step; `fly` and `reproduce` then write what was
    // flown, the other commands remove their partial output files.
    let _ = ctrlc::set_handler(quadmppi::harness::sim::interrupt);
    let result = match cli.command {
        Command::Fly(args) => run_fly(*args),
        Command::Reproduce(args) => run_reproduce(args),
        Command::Adapters(args) => run_adapters(args),
        Command::Bench(args) => run_bench(args),
        Command::Sweep(args) => run_sweep(args),
        Command::Presets(args) => run_presets(args),
        Command::Robustness(args) => run_robustness(args),
        Command::Fleet(args) => run_fleet(args),
        Command::Identify(args) => run_identify(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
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

/// Creates `dir` and proves it writable, before any flying.
fn prepare_out_dir(dir: &Path) -> Result<(), CliError> {
    // A file where the directory (or one above it) should be: say so, not the OS's words.
    if let Some(file) = dir.ancestors().find(|a| a.is_file()) {
        return Err(usage(if file == dir {
            format!(
                "--out {}: is an existing file, not a directory",
                dir.display()
            )
        } else {
            format!(
                "--out {}: {} is an existing file, not a directory",
                dir.display(),
                file.display()
            )
        }));
    }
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
    "fleet.json",
    "fleet.csv",
    "fleet.png",
    "robustness.json",
];

/// Removes what an earlier run left in `dir`: the files named in [`OUTPUT_FILES`], also
/// inside the preset folders, and those folders once empty. Without this an old
/// `flight.gif` would survive beside a new run that writes none. Says on stderr which files
/// went; files quadmppi does not write are left alone. Called only once the run's input is
/// known to be good, so bad input never costs the earlier run.
fn clear_earlier_run(dir: &Path) -> Result<(), CliError> {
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

/// `--animate` writes into `--out`; without it there is nowhere to write, so it is refused
/// rather than silently ignored.
fn check_animate(output: &OutputArgs) -> Result<(), CliError> {
    if output.animate && output.report.out.is_none() {
        return Err(usage(
            "--animate needs --out DIR: the animation is written there as flight.gif",
        ));
    }
    Ok(())
}

/// Checks that `file` can be created (its directory exists and is writable), naming `flag`.
fn check_output_file(flag: &str, file: &Path, extension: Option<&str>) -> Result<(), CliError> {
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
