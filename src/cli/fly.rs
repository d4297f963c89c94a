//! `quadmppi fly`: one flight, its summary, and with `--out` its log and pictures.

use super::*;
use quadmppi::harness::report::figure_records::{FigureRecords, MAX_FIGURE_RECORDS};

#[derive(Args)]
pub(crate) struct FlyArgs {
    /// A scenario file (TOML) with every parameter of the run; the flags below override it
    /// [default: none, the --trajectory preset]
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The preset to fly (its shape and its cost, noise and PID parameters); with --config,
    /// only the reference shape: the file's settings are kept, and a warning names those
    /// that differ from the preset's [default: circle, or the file's shape]
    #[arg(long, value_enum)]
    trajectory: Option<Preset>,
    /// A CSV file of the path to fly instead of the shape: a header naming t,x,y,z (and
    /// optionally vx,vy,vz and yaw), then one row per point (s, m, m/s, rad); times
    /// increasing, at most 1 s apart [default: none, the scenario's shape]. Headers may
    /// carry a unit (t_s, x_m, vx_m_s, yaw_rad; t_ms, x_mm, x_cm and yaw_deg are
    /// converted) or say time and psi. A file whose times start later than 0 is flown from
    /// t = 0. Without --duration the flight lasts until the file's last time
    #[arg(long, value_name = "FILE.csv")]
    reference: Option<PathBuf>,
    /// A TOML file of `[[obstacles]]` tables (spheres and cylinders, static or moving) that
    /// replaces the scenario's obstacles [default: the scenario's; none for the presets]
    #[arg(long, value_name = "FILE")]
    obstacles: Option<PathBuf>,
    /// Flight length in seconds, at most 1000000 steps (50000 s at the presets' 0.05 s)
    /// [default: the scenario's; 400 for the presets]
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number)]
    duration: Option<f64>,
    /// Rollouts per control step K [default: the scenario's; 500 for the presets]
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Option<u32>,
    /// Horizon N in steps of the control period, replacing a --look-ahead [default: the
    /// scenario's; 20 for the presets]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_HORIZON as i64))]
    horizon: Option<u32>,
    /// Noise seed; the same seed gives a bit-identical flight [default: the scenario's; 0
    /// for the presets]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = seed_number)]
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
    weighting: Option<Weighting>,
    /// Cost each rollout state against the reference one step earlier (the paper code's lag).
    #[arg(long)]
    lagged: bool,
    /// Use the paper code's altitude-error sign (e = z − z_ref) instead of the paper's.
    #[arg(long)]
    code_pid_sign: bool,
    /// Optimisation passes per control step (mppi.iterations), each a batch of K rollouts
    /// around the nominal the last one updated [default: the scenario's; 1 for the presets]
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_ITERATIONS as i64))]
    iterations: Option<u32>,
    /// Passes of the first step and of the first after a recovery
    /// (mppi.warm_start_iterations), so the nominal converges before the first command
    /// [default: the scenario's; 0 for the paper presets]
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u32).range(0..=quadmppi::config::MAX_ITERATIONS as i64))]
    warm_start_iterations: Option<u32>,
    /// Helper samples weighed in beside the K random rollouts, without noise: `nominal`
    /// (the shifted nominal), `recovery` (the recovery controller's policy rolled out over
    /// the horizon), `both` or `none` (mppi.nominal_sample, mppi.recovery_sample)
    /// [default: the scenario's; none for the paper presets]
    #[arg(long, value_enum, value_name = "WHICH")]
    helper_samples: Option<HelperSamples>,
    #[command(flatten)]
    rate: RateArgs,
    #[command(flatten)]
    world: WorldArgs,
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    output: OutputArgs,
}

/// Which helper samples a flight weighs in (`--helper-samples`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum HelperSamples {
    /// No helper.
    None,
    /// The shifted nominal.
    Nominal,
    /// The recovery controller's policy.
    Recovery,
    /// Both.
    Both,
}

impl HelperSamples {
    fn nominal(self) -> bool {
        matches!(self, HelperSamples::Nominal | HelperSamples::Both)
    }

    fn recovery(self) -> bool {
        matches!(self, HelperSamples::Recovery | HelperSamples::Both)
    }
}

/// Flights up to this long (s) always get `flight.gif` with `--out`; longer ones need
/// `--animate`.
pub(crate) const ALWAYS_ANIMATE_S: f64 = 20.0;

/// Flies `scenario` on its backend (along `reference` instead of its shape when given),
/// drawing progress and writing `out` (CSV log, JSON summary, pictures) if asked.
/// `clear`, when given, is the `--out` directory whose earlier run is removed once the
/// controller is ready (see [`clear_earlier_run`]); `out` is created after that. Every file
/// written is appended to `written`.
pub(crate) fn fly_scenario(
    scenario: &Scenario,
    reference: Option<&quadmppi::reference::Reference>,
    out: Option<&Path>,
    clear: Option<&Path>,
    quiet: bool,
    animate: bool,
    written: &mut Vec<PathBuf>,
) -> Result<FlightSummary, CliError> {
    use quadmppi::harness::report::figures;
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    let backend = create_backend(scenario.backend).map_err(|e| usage(format!("--backend: {e}")))?;
    let backend = check_step_budget(scenario, backend, out.is_some())?;
    let mut controller = Controller::new(scenario, backend).map_err(|e| usage(e.to_string()))?;
    if let Some(r) = reference {
        controller.set_reference(r.clone());
    }
    scenario
        .limits
        .check_reference(
            |t| controller.reference().state_at(t),
            scenario.duration_s,
            scenario.model.dt_s,
        )
        .map_err(|e| usage(e.to_string()))?;
    // The plant has no ground; a path below z = 0 is most likely a mistaken altitude.
    if scenario.limits.floor_m.is_none() {
        let ground = quadmppi::config::LimitsConfig {
            floor_m: Some(0.0),
            ..Default::default()
        };
        if let Err(e) = ground.check_reference(
            |t| controller.reference().state_at(t),
            scenario.duration_s,
            scenario.model.dt_s,
        ) {
            let (_, below) = e.reason.split_once(", ").unwrap_or(("", &e.reason));
            eprintln!(
                "note: the reference goes below the ground (z = 0), {below}; flown without a \
                 floor (declare one with --floor or limits.floor_m)"
            );
        }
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
    // What the pictures are drawn from: every step, or every stride-th of a long flight.
    let mut kept = FigureRecords::for_steps(if out.is_some() { steps } else { 0 });
    let stride = kept.stride();
    // Four evenly spaced kept steps for rollouts.png; every frame's step for the animation.
    let stills: Vec<usize> = (1..=4).map(|i| i * steps / 5 / stride * stride).collect();
    let frame_steps = figures::STEPS_PER_FRAME * stride;
    let top_n = |i: usize| {
        let wanted =
            out.is_some() && (stills.contains(&i) || (animate && i.is_multiple_of(frame_steps)));
        wanted.then_some(figures::TOP_ROLLOUTS)
    };
    let bar = progress_bar(steps, quiet, &scenario.name);
    let (summary, snapshots) =
        quadmppi::harness::sim::fly_with_snapshots(scenario, &mut controller, top_n, |r| {
            if let Some(log) = log.as_mut() {
                log.record(r);
                kept.observe(r);
            }
            if r.step % 20 == 0 {
                bar.set_position(r.step as u64);
                bar.set_message(format!("err {:.3} m", r.position_error_m));
            }
        })
        .map_err(control_failure)?;
    bar.finish_and_clear();
    let records = kept.records();
    if let (Some(dir), Some(log)) = (out, log) {
        log.commit().map_err(|e| file_error("flight.csv", &e))?;
        written.push(dir.join("flight.csv"));
        let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomic(&dir.join("summary.json"), json.as_bytes())
            .map_err(|e| file_error("summary.json", &e))?;
        written.push(dir.join("summary.json"));
        if records.is_empty() {
            // Stopped before its first step: nothing to draw.
            return Ok(summary);
        }
        // The pictures draw one loop of the reference and at most MAX_FIGURE_RECORDS
        // steps, so a long flight's shape is sampled no further than that.
        let dt = scenario.model.dt_s;
        let reference = match reference {
            Some(r) => r.clone(),
            None => quadmppi::reference::Reference::generate(
                &scenario.reference,
                scenario.duration_s.min(MAX_FIGURE_RECORDS as f64 * dt),
                dt,
            ),
        };
        figures::tracking(&dir.join("tracking.png"), records).map_err(runtime)?;
        figures::path(
            &dir.join("path.png"),
            records,
            &reference,
            &scenario.obstacles,
        )
        .map_err(runtime)?;
        figures::controls(&dir.join("controls.png"), records, &scenario.model).map_err(runtime)?;
        let still_snaps: Vec<_> = snapshots
            .iter()
            .filter(|(i, _)| stills.contains(i))
            .cloned()
            .collect();
        figures::rollouts(
            &dir.join("rollouts.png"),
            &still_snaps,
            records,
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
                records,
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

impl FlyArgs {
    /// The flags that override one scenario field each (the scenario file, the preset, and
    /// the reference are chosen before, in [`run_fly`]).
    fn overrides(&self) -> Result<ScenarioOverrides, CliError> {
        let limits = self.limits.overrides();
        let rate = self.rate.overrides()?;
        Ok(ScenarioOverrides {
            vehicle: rate.vehicle,
            rate_hz: rate.rate_hz,
            horizon_s: rate.horizon_s,
            step_growth: rate.step_growth,
            max_step_s: rate.max_step_s,
            duration_s: self.duration,
            backend: self.backend,
            samples: self.samples.map(|k| k as usize),
            horizon: self.horizon.map(|n| n as usize),
            seed: self.seed,
            scale_m: self.scale,
            altitude_m: self.altitude,
            period_s: self.period,
            lambda: self.lambda,
            ess_target: self.ess_target,
            noise_correlation: self.noise_correlation,
            weighting: self.weighting,
            time_alignment: self.lagged.then_some(TimeAlignment::Lagged),
            pid_sign: self.code_pid_sign.then_some(PidSign::Code),
            iterations: self.iterations.map(|n| n as usize),
            warm_start_iterations: self.warm_start_iterations.map(|n| n as usize),
            nominal_sample: self.helper_samples.map(HelperSamples::nominal),
            recovery_sample: self.helper_samples.map(HelperSamples::recovery),
            floor_m: limits.floor_m,
            ceiling_m: limits.ceiling_m,
            max_tilt_deg: limits.max_tilt_deg,
            max_speed_m_s: limits.max_speed_m_s,
            obstacle_margin_m: limits.obstacle_margin_m,
            ..self.world.overrides()
        })
    }
}

/// The scenario a run starts from: the `--config` file (its shape replaced by
/// `--trajectory`'s, when given), else the `--trajectory` preset, else the circle; and the
/// preset it is, when it is one (not a file); and the warning for the caller to print.
///
/// A file is a complete scenario, so with `--config`, `--trajectory` sets only the
/// reference shape: the file's model, cost, sampling and PID are kept, and the warning
/// names the tables kept where they differ from the preset's.
pub(crate) fn base_scenario(
    config: Option<&Path>,
    trajectory: Option<Preset>,
) -> Result<(Scenario, BaseSource), CliError> {
    Ok(match config {
        Some(file) => {
            let mut s =
                quadmppi::harness::scenario_file::load(file).map_err(|e| usage(e.to_string()))?;
            let mut warning = None;
            if let Some(t) = trajectory {
                s.reference.shape = t.shape();
                warning = kept_file_settings(&s, t, file);
            }
            (s, BaseSource::File { warning })
        }
        None => {
            let preset = trajectory.unwrap_or(Preset::Circle);
            (preset.scenario(), BaseSource::Preset(preset))
        }
    })
}

/// Where [`base_scenario`] took the scenario from.
pub(crate) enum BaseSource {
    /// A built-in preset.
    Preset(Preset),
    /// A scenario file; `warning` names what it kept over `--trajectory`'s preset.
    File { warning: Option<String> },
}

/// The tables of the scenario file `file` (loaded as `s`) that differ from `preset`'s and
/// are kept over them, as the warning for `--config FILE --trajectory PRESET` words it;
/// `None` when the file flies the preset's settings (the seed aside).
fn kept_file_settings(s: &Scenario, preset: Preset, file: &Path) -> Option<String> {
    let p = preset.scenario();
    let unseeded = |m: &quadmppi::config::MppiConfig| {
        let mut m = m.clone();
        m.seed = 0;
        m
    };
    let kept: Vec<&str> = [
        ("[model]", s.model != p.model),
        ("[cost]", s.cost != p.cost),
        ("[mppi]", unseeded(&s.mppi) != unseeded(&p.mppi)),
        ("[pid]", s.pid != p.pid),
    ]
    .into_iter()
    .filter_map(|(t, differs)| differs.then_some(t))
    .collect();
    let (last, rest) = kept.split_last()?;
    let tables = if rest.is_empty() {
        last.to_string()
    } else {
        format!("{} and {last}", rest.join(", "))
    };
    Some(format!(
        "--trajectory {name} with --config {file} sets only the reference shape ({shape}) and \
         keeps the file's {tables}, not {name}'s; drop --config to fly {name}'s own settings",
        name = preset.name(),
        file = file.display(),
        shape = preset.shape(),
    ))
}

pub(crate) fn run_fly(args: FlyArgs) -> Result<(), CliError> {
    let (mut scenario, source) = base_scenario(args.config.as_deref(), args.trajectory)?;
    if let Some(file) = &args.obstacles {
        scenario.obstacles = quadmppi::harness::scenario_file::load_obstacles(file)
            .map_err(|e| usage(format!("--obstacles: {e}")))?;
    }
    let reference = match &args.reference {
        Some(file) => {
            let r = csv_reference(file, &mut scenario)?;
            if args.duration.is_none() {
                scenario.duration_s = r.end_s();
            }
            Some(r)
        }
        None => None,
    };
    apply_overrides(&args.overrides()?, &mut scenario)?;
    let length_from = match (&args.reference, args.duration) {
        (Some(file), None) => format!(
            "--reference {}: its flight of {} s",
            file.display(),
            scenario.duration_s
        ),
        _ => format!("--duration {} s", scenario.duration_s),
    };
    check_flight_length(&scenario, &length_from)?;
    check_animate(&args.output)?;
    // After the checks, so that bad input gets its one line of error alone.
    scenario.validate().map_err(|e| usage(e.to_string()))?;
    // Before --out is made, so a refused reference leaves nothing behind.
    match &reference {
        Some(r) => scenario.limits.check_reference(
            |t| quadmppi::reference::ReferenceSource::state_at(r, t),
            scenario.duration_s,
            scenario.model.dt_s,
        ),
        None => quadmppi::harness::limits::check_scenario_reference(&scenario),
    }
    .map_err(|e| usage(e.to_string()))?;
    if let BaseSource::File { warning: Some(w) } = &source {
        eprintln!("warning: {w}");
    }
    if let Some(w) = scenario.model.thrust_margin_warning() {
        eprintln!("warning: {w}");
    }
    if let Some(dir) = &args.output.report.out {
        prepare_out_dir(dir)?;
    }
    let mut written = Vec::new();
    let summary = fly_scenario(
        &scenario,
        reference.as_ref(),
        args.output.report.out.as_deref(),
        args.output.report.out.as_deref(),
        args.output.report.quiet,
        args.output.animate,
        &mut written,
    )?;
    if args.output.report.json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print!("{}", summary_text(&summary, scenario.obstacles.len()));
    }
    report_written(&written);
    if let Some(t) = summary.interrupted_at_s {
        return Err(CliError::Interrupted(Some(format!(
            "interrupted at {t:.2} s of {} s{}",
            scenario.duration_s,
            if written.is_empty() {
                ""
            } else {
                "; the files hold what was flown"
            }
        ))));
    }
    if summary.diverged {
        return Err(CliError::Diverged(diverged_line(&summary, &scenario)));
    }
    Ok(())
}

/// The `--reference` CSV path as a flight flies it, from t = 0: a file whose times start
/// later is moved to 0 (said once on stderr). The summary's loops and "after loop 1" errors
/// follow the file: one loop is its first return to its start
/// ([`quadmppi::reference::Reference::loop_period_s`]); a path that never returns gets a
/// settle window instead ([`quadmppi::reference::OPEN_PATH_SETTLE_S`]).
fn csv_reference(
    file: &Path,
    scenario: &mut Scenario,
) -> Result<quadmppi::reference::Reference, CliError> {
    use quadmppi::reference::Reference;
    let mut r = Reference::load_csv(file, scenario.model.dt_s)
        .map_err(|e| usage(format!("--reference: {e}")))?;
    if r.start_s() != 0.0 {
        eprintln!(
            "note: --reference {}: its times start at {} s; flown from t = 0 (shifted by {} s)",
            file.display(),
            r.start_s(),
            -r.start_s()
        );
        r = r.starting_at(0.0);
    }
    match r.loop_period_s() {
        Some(period) => scenario.reference.period_s = period,
        None => scenario.reference.settle_s = Some(quadmppi::reference::OPEN_PATH_SETTLE_S),
    }
    Ok(r)
}

/// The line a diverged flight ends with: when, and the threshold it passed.
pub(crate) fn diverged_line(summary: &FlightSummary, scenario: &Scenario) -> String {
    format!(
        "{} diverged at {:.2} s of {} s: the position error passed divergence_threshold_m = {} m",
        summary.scenario, summary.flown_s, summary.duration_s, scenario.divergence_threshold_m
    )
}
