//! `quadmppi presets`: the presets, or one of them as a scenario file.

use super::*;

#[derive(Args)]
pub(crate) struct PresetsArgs {
    /// Print this preset as TOML (a complete scenario file).
    #[arg(long, value_enum, value_name = "NAME")]
    toml: Option<Preset>,
}

pub(crate) fn run_presets(args: PresetsArgs) -> Result<(), CliError> {
    match args.toml {
        Some(p) => print!(
            "{}",
            quadmppi::harness::scenario_file::to_toml(&p.scenario())
        ),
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
