//! `quadmppi identify`: a vehicle file fitted to a flight log.

use super::{runtime, usage, CliError};
use clap::Args;
use quadmppi::config::VehicleConfig;
use quadmppi::harness::identify::{identify_file, Identified};
use quadmppi::harness::report::atomic::write_atomic;
use quadmppi::harness::report::{plural, without_negative_zeros};
use quadmppi::harness::scenario_file::{load_vehicle, vehicle_to_toml};
use std::path::PathBuf;

/// Fit a vehicle (mass, drag, rate loop, delay) to a flight log and print its vehicle file.
#[derive(Args)]
pub(crate) struct IdentifyArgs {
    /// The log: a CSV whose header names t_s, px py pz qw qx qy qz vx vy vz wx wy wz,
    /// thrust_n and rate_cmd_x rate_cmd_y rate_cmd_z, one row per control step (the state
    /// measured and the command sent then; `fly --out`'s flight.csv is one)
    log: PathBuf,
    /// The vehicle file whose name, thrust range and limits the result keeps [default:
    /// the paper's vehicle]
    #[arg(long, value_name = "FILE")]
    vehicle: Option<PathBuf>,
    /// The identified vehicle's name [default: the log's file name]
    #[arg(long)]
    name: Option<String>,
    /// Write the vehicle file here (it appears whole or not at all) instead of stdout
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Print the fit as one JSON document (the vehicle, residuals, prediction errors)
    #[arg(long)]
    json: bool,
}

/// The vehicle file, its fit in comments above the table.
fn vehicle_text(found: &Identified, log: &str) -> String {
    let v = &found.vehicle;
    let [bx, by, _] = found.steady_acceleration_m_s2;
    let text = format!(
        "# Identified by `quadmppi identify` from {log} ({step} s steps).\n\
         # Body-rate fit: RMS residual {rr:.3e} rad/s per step; delay {d} ({ds} s).\n\
         # Acceleration fit: RMS residual {ar:.3e} m/s^2; a steady horizontal acceleration\n\
         # the model lacks of ({bx:.3}, {by:.3}) m/s^2 (wind's drag).\n\
         # 1 s open-loop prediction from every logged state: {pe:.4} m mean position error\n\
         # ({be:.4} m with the base vehicle).\n\
         # Kept from the base vehicle: thrust range and command limits.\n{assumed}{uncertain}{toml}",
        step = found.step_s,
        rr = found.rate_residual_rad_s,
        d = plural(found.delay_steps as u64, "step"),
        ds = v.delay_s,
        ar = found.acceleration_residual_m_s2,
        pe = found.prediction_error_1s_m,
        be = found.base_prediction_error_1s_m,
        assumed = found
            .assumed
            .iter()
            .map(|a| format!("# Assumed, {a}.\n"))
            .collect::<String>(),
        uncertain = found
            .uncertain
            .iter()
            .map(|u| format!("# Uncertain, {u}.\n"))
            .collect::<String>(),
        toml = vehicle_to_toml(v),
    );
    without_negative_zeros(&text)
}

pub(crate) fn run_identify(args: IdentifyArgs) -> Result<(), CliError> {
    let base = match &args.vehicle {
        Some(path) => load_vehicle(path).map_err(|e| usage(format!("--vehicle: {e}")))?,
        None => VehicleConfig::paper(),
    };
    let file = args.log.display().to_string();
    let found =
        identify_file(&args.log, &base, args.name.clone()).map_err(|e| usage(e.to_string()))?;
    for u in &found.uncertain {
        eprintln!("warning: {u}");
    }
    let out = if args.json {
        serde_json::to_string_pretty(&found).expect("the fit serialises") + "\n"
    } else {
        vehicle_text(&found, &file)
    };
    match &args.out {
        Some(path) => {
            write_atomic(path, out.as_bytes())
                .map_err(|e| runtime(format!("--out {}: {e}", path.display())))?;
            super::report_written(std::slice::from_ref(path));
        }
        None => print!("{out}"),
    }
    Ok(())
}
