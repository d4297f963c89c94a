//! `quadmppi fleet`: B vehicles flown in lockstep over one backend.

use super::fly::BaseSource;
use super::*;
use quadmppi::fleet::Fleet;
use quadmppi::harness::fleet::{fleet_scenarios_from, fly_fleet, FleetSummary};
use quadmppi::harness::report::figures::{fleet_paths, FleetTrack};
use quadmppi::harness::report::{
    after_label, metres_after, no_error_after, without_negative_zeros,
};
use quadmppi::reference::Shape;

/// What `fleet --out DIR` writes.
const OUT_HELP: &str = "Write fleet.json (the summary, each vehicle's included), fleet.csv \
(one row per vehicle) and fleet.png (every path from above) into this directory [default: none]";

#[derive(Args)]
#[command(
    mut_arg("out", |a| a.help(OUT_HELP)),
    mut_arg("json", |a| a.help("Print the summary as one JSON document instead of the table"))
)]
pub(crate) struct FleetArgs {
    /// Vehicles in the fleet B
    #[arg(long, value_name = "B", default_value = "8", allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(1..=MAX_VEHICLES as i64))]
    vehicles: u32,
    /// A scenario file (TOML) every vehicle starts from; the flags below override it
    /// [default: none, the --trajectory preset]
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// The preset every vehicle starts from; with --config, only the reference shape, as
    /// for `fly` [default: circle]
    #[arg(long, value_enum)]
    trajectory: Option<Preset>,
    /// Comma-separated shapes the vehicles fly in turn (vehicle b flies the (b mod n)-th),
    /// each with its own preset's settings (precise-figure8's for figure8 under
    /// --trajectory precise-circle); with --config, every shape keeps the file's
    /// [default: the scenario's shape for every vehicle]
    #[arg(long, value_name = "LIST", value_enum, value_delimiter = ',')]
    shapes: Vec<Shape>,
    /// Distance between neighbouring vehicles' paths (m): the paths are shifted onto a
    /// square grid this far apart, and vehicle b starts b/B of a loop along its path
    #[arg(long, value_name = "M", default_value = "10", allow_negative_numbers = true, value_parser = non_negative_number)]
    spread: f64,
    /// Flight length in seconds [default: the scenario's; 400 for the presets]
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = positive_number)]
    duration: Option<f64>,
    /// Rollouts per vehicle and control step K [default: the scenario's; 500 for the
    /// paper presets]
    #[arg(long, value_name = "K", allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=quadmppi::config::MAX_SAMPLES as i64))]
    samples: Option<u32>,
    /// Vehicle 0's noise seed; vehicle b has seed + b [default: the scenario's; 0 for the
    /// presets]
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = seed_number)]
    seed: Option<u64>,
    /// Where the rollouts run [default: the scenario's; auto for the presets]
    #[arg(long, value_enum)]
    backend: Option<BackendChoice>,
    /// Run each vehicle's rollouts as a separate batch, one after another (the baseline a
    /// fleet's single batched job is measured against; same flights)
    #[arg(long)]
    separate: bool,
    #[command(flatten)]
    output: ReportArgs,
    #[command(flatten)]
    rate: super::RateArgs,
    #[command(flatten)]
    limits: LimitArgs,
    #[command(flatten)]
    observer: super::ObserverArgs,
}

/// The most vehicles `quadmppi fleet` flies at once.
const MAX_VEHICLES: u32 = 4096;

/// Every `step`-th position of a fleet picture's paths: enough for smooth lines, little
/// memory for long flights of many vehicles.
const PICTURE_STRIDE: usize = 2;

/// The most path points fleet.png keeps over all its vehicles (32 bytes each, 128 MiB);
/// a longer flight or a larger fleet keeps every k-th position, k above [`PICTURE_STRIDE`].
const PICTURE_POINTS: usize = 1 << 22;

pub(crate) fn run_fleet(args: FleetArgs) -> Result<(), CliError> {
    let (mut base, source) = super::fly::base_scenario(args.config.as_deref(), args.trajectory)?;
    let overrides = ScenarioOverrides {
        duration_s: args.duration,
        samples: args.samples.map(|k| k as usize),
        seed: args.seed,
        backend: args.backend,
        observer: args.observer.enabled(),
        ..args.limits.overrides()
    };
    let rate = args.rate.overrides()?;
    let overrides = ScenarioOverrides {
        vehicle: rate.vehicle,
        rate_hz: rate.rate_hz,
        horizon_s: rate.horizon_s,
        step_growth: rate.step_growth,
        max_step_s: rate.max_step_s,
        ..overrides
    };
    apply_overrides(&overrides, &mut base)?;
    if args.duration.is_some() {
        check_flight_length(&base, &format!("--duration {} s", base.duration_s))?;
    }
    base.validate().map_err(|e| usage(e.to_string()))?;
    let (bases, warning) = shape_bases(&base, &source, &args, &overrides);
    for s in &bases {
        s.validate().map_err(|e| usage(e.to_string()))?;
    }
    // Each vehicle's own path (spread apart), before --out is made.
    if bases.iter().any(|s| s.limits.any()) {
        let spread = fleet_scenarios_from(&bases, args.vehicles as usize, args.spread);
        for (v, s) in spread.iter().enumerate() {
            quadmppi::harness::limits::check_scenario_reference(s)
                .map_err(|e| usage(format!("vehicle {v}: {e}")))?;
        }
    }
    if let Some(dir) = &args.output.out {
        prepare_out_dir(dir)?;
    }
    let b = args.vehicles as usize;
    let refusal = quadmppi::harness::step_budget::fleet_reference_refusal(
        b,
        base.steps(),
        base.mppi.look_ahead_periods(base.model.dt_s),
        quadmppi::harness::step_budget::available_memory(),
    );
    if let Some(why) = refusal {
        return Err(usage(format!(
            "--vehicles {b} × --duration {} s: {why}",
            base.duration_s
        )));
    }
    let scenarios = fleet_scenarios_from(&bases, b, args.spread);
    let backend = create_backend(base.backend).map_err(|e| usage(format!("--backend: {e}")))?;
    let mut fleet = Fleet::from_scenarios(&scenarios, backend).map_err(fleet_failure)?;
    fleet.set_batched(!args.separate);
    // Once the fleet stands, so that bad input gets its one line of error alone.
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    if let Some(w) = base.model.thrust_margin_warning() {
        eprintln!("warning: {w}");
    }
    if let Some(dir) = &args.output.out {
        clear_earlier_run(dir)?;
    }
    let steps = base.steps();
    let bar = progress_bar(steps, args.output.quiet, "fleet");
    let mut tracks: Vec<FleetTrack> = match args.output.out {
        Some(_) => scenarios
            .iter()
            .map(|s| FleetTrack {
                obstacles: s.obstacles.clone(),
                ..FleetTrack::default()
            })
            .collect(),
        None => Vec::new(),
    };
    let stride = PICTURE_STRIDE.max((b * steps).div_ceil(PICTURE_POINTS));
    let summary = fly_fleet(&scenarios, &mut fleet, |v, r| {
        if let Some(t) = tracks.get_mut(v) {
            if r.step.is_multiple_of(stride) {
                t.flown.push((r.state.p.x, r.state.p.y));
                t.reference.push((r.reference.p.x, r.reference.p.y));
            }
        }
        if v == 0 && r.step % 20 == 0 {
            bar.set_position(r.step as u64);
        }
    })
    .map_err(fleet_failure)?;
    bar.finish_and_clear();
    let mut written = Vec::new();
    if let Some(dir) = &args.output.out {
        let file_error = |name: &str, e: &dyn std::fmt::Display| {
            runtime(format!("{}: {e}", dir.join(name).display()))
        };
        let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
        write_atomic(&dir.join("fleet.json"), json.as_bytes())
            .map_err(|e| file_error("fleet.json", &e))?;
        write_atomic(&dir.join("fleet.csv"), fleet_csv(&summary).as_bytes())
            .map_err(|e| file_error("fleet.csv", &e))?;
        for (t, f) in tracks.iter_mut().zip(&summary.flights) {
            t.diverged = f.diverged;
        }
        let title = format!(
            "{} vehicles, {} s, K = {} each ({})",
            b, base.duration_s, base.mppi.samples, summary.backend
        );
        fleet_paths(&dir.join("fleet.png"), &title, &tracks).map_err(runtime)?;
        written.extend(["fleet.json", "fleet.csv", "fleet.png"].map(|n| dir.join(n)));
    }
    if args.output.json {
        println!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print!("{}", fleet_text(&summary));
    }
    report_written(&written);
    if summary.diverged > 0 {
        let which: Vec<String> = summary
            .flights
            .iter()
            .enumerate()
            .filter(|(_, f)| f.diverged)
            .map(|(b, f)| format!("{b} at {:.2} s", f.flown_s))
            .collect();
        let shown = which.len().min(8);
        return Err(CliError::Diverged(format!(
            "{} of {} diverged: {}{}",
            summary.diverged,
            plural(summary.vehicles as u64, "vehicle"),
            which[..shown].join(", "),
            if which.len() > shown { ", …" } else { "" }
        )));
    }
    Ok(())
}

/// The scenario each shape of `--shapes` starts from (the base alone without `--shapes`),
/// the run's `overrides` applied, and the warning naming what was kept: a preset's shapes
/// fly their own presets' settings (a shape without one, the line, keeps the base
/// preset's), a scenario file's keep the file's.
fn shape_bases(
    base: &Scenario,
    source: &BaseSource,
    args: &FleetArgs,
    overrides: &ScenarioOverrides,
) -> (Vec<Scenario>, Option<String>) {
    let with_shape = |shape: Shape| {
        let mut s = base.clone();
        s.reference.shape = shape;
        s
    };
    let names = |shapes: &[Shape]| {
        let mut seen: Vec<&str> = Vec::new();
        for s in shapes {
            if !seen.contains(&s.name()) {
                seen.push(s.name());
            }
        }
        seen.join(", ")
    };
    match source {
        BaseSource::File { warning } => {
            let others: Vec<Shape> = args
                .shapes
                .iter()
                .copied()
                .filter(|&s| s != base.reference.shape)
                .collect();
            let bases = args.shapes.iter().map(|&s| with_shape(s)).collect();
            if others.is_empty() {
                return (bases_or(base, bases), warning.clone());
            }
            let file = args.config.as_deref().unwrap_or(Path::new("")).display();
            let warning = format!(
                "--shapes {} with --config {file}: every vehicle keeps the file's model, \
                 cost, sampling and PID, not its shape's preset's; drop --config to fly \
                 each shape with its preset's",
                names(&others)
            );
            (bases_or(base, bases), Some(warning))
        }
        BaseSource::Preset(preset) => {
            let mut unpreset = Vec::new();
            let bases = args
                .shapes
                .iter()
                .map(|&shape| match preset.over(shape) {
                    Some(p) => {
                        let mut s = p.scenario();
                        // The base took the same options, so a preset refuses none.
                        match overrides.apply(&mut s) {
                            Ok(()) => s,
                            Err(_) => {
                                unpreset.push(shape);
                                with_shape(shape)
                            }
                        }
                    }
                    None => {
                        unpreset.push(shape);
                        with_shape(shape)
                    }
                })
                .collect();
            let warning = (!unpreset.is_empty()).then(|| {
                format!(
                    "--shapes {}: no preset flies it, so its vehicles keep {}'s settings",
                    names(&unpreset),
                    preset.name()
                )
            });
            (bases_or(base, bases), warning)
        }
    }
}

/// `bases`, or the base alone when there are none (no `--shapes`).
fn bases_or(base: &Scenario, bases: Vec<Scenario>) -> Vec<Scenario> {
    if bases.is_empty() {
        vec![base.clone()]
    } else {
        bases
    }
}

/// One row per vehicle.
fn fleet_csv(s: &FleetSummary) -> String {
    let mut csv = String::from("vehicle,scenario,trajectory,seed,steps,diverged,rms_position_error_m,max_position_error_m,rms_position_error_after_first_loop_m,max_position_error_after_first_loop_m,mean_speed_kmh,recovery_steps,collisions,min_clearance_m,limit_violations\n");
    for (b, f) in s.flights.iter().enumerate() {
        csv.push_str(&format!(
            "{b},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            f.scenario,
            f.trajectory,
            f.seed,
            f.steps,
            f.diverged,
            f.rms_position_error_m,
            f.max_position_error_m,
            f.rms_position_error_after_first_loop_m,
            f.max_position_error_after_first_loop_m,
            f.mean_speed_kmh,
            f.recovery_steps,
            f.collisions,
            f.min_clearance_m.map_or(String::new(), |c| c.to_string()),
            f.limit_violations
                .map_or(String::new(), |l| l.total().to_string())
        ));
    }
    csv
}

/// The settle window of the fleet's path when it does not loop (its flights share one).
fn settle_s(s: &FleetSummary) -> Option<f64> {
    s.flights.first().and_then(|f| f.settle_s)
}

/// The readable summary: the fleet's throughput, its aggregate errors, and a table of
/// vehicles (the first and last few of a large fleet).
fn fleet_text(s: &FleetSummary) -> String {
    let mut t = format!(
        "fleet of {} on {} ({}), K = {} × N = {} each, {}\n",
        plural(s.vehicles as u64, "vehicle"),
        s.backend,
        s.adapter,
        s.samples,
        s.horizon,
        match (s.batched, s.settings_groups) {
            (true, 1) => "one batched job per step".to_string(),
            (true, g) => format!("{g} batched jobs per step, one per settings group"),
            (false, _) => "one batch per vehicle per step (--separate)".to_string(),
        }
    );
    t.push_str(&format!(
        "  step: {:.3} ms median, {:.3} ms p99 over {}; {:.3e} sample-steps/s; wall {:.1} s\n",
        s.ms_per_step_median,
        s.ms_per_step_p99,
        plural(s.steps as u64, "step"),
        s.sample_steps_per_s,
        s.wall_time_s
    ));
    let after_label = after_label(settle_s(s));
    let after = if s.worst_rms_position_error_after_first_loop_m.is_nan() {
        no_error_after(settle_s(s))
    } else {
        format!(
            "{} mean, {} worst",
            metres_after(s.mean_rms_position_error_after_first_loop_m, settle_s(s)),
            metres_after(s.worst_rms_position_error_after_first_loop_m, settle_s(s))
        )
    };
    t.push_str(&format!(
        "  RMS error: {:.3} m mean, {:.3} m worst; max error {:.3} m worst; {after_label}: {after}\n  diverged: {}/{}\n",
        s.mean_rms_position_error_m,
        s.worst_rms_position_error_m,
        s.worst_max_position_error_m,
        s.diverged,
        s.vehicles
    ));
    // Obstacle courses get each vehicle's collisions and clearance, as `fly` reports them.
    let obstacles = s.min_clearance_m.is_some();
    if obstacles {
        t.push_str(&format!(
            "  obstacles: {} on {}/{} vehicles; min clearance {:.3} m\n",
            plural(s.collisions, "collision"),
            s.vehicles_collided,
            s.vehicles,
            s.min_clearance_m.unwrap_or(f64::NAN)
        ));
    }
    if let Some(n) = s.limit_violations {
        let vehicles = s
            .flights
            .iter()
            .filter(|f| f.limit_violations.is_some_and(|l| l.total() > 0))
            .count();
        t.push_str(&format!(
            "  limits: {} past a limit on {vehicles}/{} vehicles\n",
            plural(n, "step"),
            s.vehicles
        ));
    }
    t.push('\n');
    let (head, rule, blank) = if obstacles {
        (" collisions | min clearance |", "---|---|", " | |")
    } else {
        ("", "", "")
    };
    t.push_str(&format!(
        "| vehicle | trajectory | seed | RMS | max | RMS {after_label} | diverged |{head}\n|---|---|---|---|---|---|---|{rule}\n"
    ));
    let shown: Vec<usize> = if s.vehicles <= 16 {
        (0..s.vehicles).collect()
    } else {
        (0..8).chain(s.vehicles - 8..s.vehicles).collect()
    };
    for (i, &b) in shown.iter().enumerate() {
        if i > 0 && b != shown[i - 1] + 1 {
            t.push_str(&format!(
                "| … {} more (fleet.csv has every vehicle) | | | | | | |{blank}\n",
                b - shown[i - 1] - 1
            ));
        }
        let f = &s.flights[b];
        let clearance = if obstacles {
            format!(
                " {} | {} |",
                f.collisions,
                f.min_clearance_m
                    .map_or("n/a".to_string(), |c| format!("{c:.3} m"))
            )
        } else {
            String::new()
        };
        t.push_str(&format!(
            "| {b} | {} | {} | {:.3} m | {:.3} m | {} | {} |{clearance}\n",
            f.trajectory,
            f.seed,
            f.rms_position_error_m,
            f.max_position_error_m,
            metres_after(f.rms_position_error_after_first_loop_m, f.settle_s),
            if f.diverged {
                format!("at {:.1} s", f.flown_s)
            } else {
                "no".to_string()
            }
        ));
    }
    without_negative_zeros(&t)
}
