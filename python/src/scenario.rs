//! What a flight or a controller is built from: a preset, a config dict (a scenario file's
//! tables as a dict, parsed by the scenario-file parser) or a TOML file, and the keyword
//! arguments that override one field each, as the CLI's flags do.
//!
//! Messages follow the CLI's: a keyword argument's bad value reads as clap reports the flag
//! (`invalid value 'tpu' for backend [possible values: auto, cpu, gpu]`), a config dict's
//! or a file's as the scenario-file parser reports it.

use crate::convert::{dict_to_toml, py_str, type_error, type_name, value_error};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyString};
use quadmppi::backend::BackendChoice;
use quadmppi::config::{Scenario, VehicleConfig, MAX_HORIZON, MAX_SAMPLES};
use quadmppi::harness::scenario_file;
use quadmppi::overrides::ScenarioOverrides;
use quadmppi::presets::Preset;
use std::path::PathBuf;

/// clap's message for a value outside a list: `invalid value 'x' for NAME [possible values:
/// a, b]`, with its tip for the most similar value (Jaro similarity over 0.7, the last of
/// equals, as clap picks it).
pub fn invalid_choice(name: &str, value: &str, possible: &[&str]) -> PyErr {
    let mut message = format!(
        "invalid value '{value}' for {name} [possible values: {}]",
        possible.join(", ")
    );
    let mut best: Option<(f64, &str)> = None;
    for p in possible {
        let confidence = strsim::jaro(value, p);
        if confidence > 0.7 && best.is_none_or(|(c, _)| confidence >= c) {
            best = Some((confidence, p));
        }
    }
    if let Some((_, close)) = best {
        message.push_str(&format!("; tip: a similar value exists: '{close}'"));
    }
    value_error(message)
}

/// A `str` argument, or a TypeError naming it.
fn str_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<String> {
    match obj.cast::<PyString>() {
        Ok(s) => Ok(s.to_cow()?.into_owned()),
        Err(_) => Err(type_error(format!(
            "{name} must be a str (got {})",
            type_name(obj)
        ))),
    }
}

/// The preset called `name` (`circle`, `precise-circle`, …).
pub fn preset_named(name: &str) -> PyResult<Preset> {
    Preset::named(name).ok_or_else(|| {
        let names: Vec<&str> = Preset::EVERY.iter().map(|p| p.name()).collect();
        invalid_choice("preset", name, &names)
    })
}

/// The `preset` argument: a preset's name.
pub fn preset_arg(obj: &Bound<'_, PyAny>) -> PyResult<Preset> {
    if obj.is_instance_of::<PyDict>() {
        return Err(type_error(
            "preset must be a preset's name (a str); pass a dict as config=",
        ));
    }
    preset_named(&str_arg(obj, "preset")?)
}

/// The `backend` argument: `auto`, `cpu` or `gpu`.
pub fn backend_arg(obj: &Bound<'_, PyAny>) -> PyResult<BackendChoice> {
    match str_arg(obj, "backend")?.as_str() {
        "auto" => Ok(BackendChoice::Auto),
        "cpu" => Ok(BackendChoice::Cpu),
        "gpu" => Ok(BackendChoice::Gpu),
        other => Err(invalid_choice("backend", other, &["auto", "cpu", "gpu"])),
    }
}

/// A whole-number argument in `lo..=hi`, refused as clap refuses a flag's value:
/// `invalid value '0' for samples: 0 is not in 1..=67108864`.
pub fn int_arg(obj: &Bound<'_, PyAny>, name: &str, lo: u64, hi: u64) -> PyResult<u64> {
    if obj.is_instance_of::<PyBool>() || !obj.is_instance_of::<PyInt>() {
        return Err(type_error(format!(
            "{name} must be an int (got {})",
            type_name(obj)
        )));
    }
    let text = py_str(obj);
    match obj.extract::<i128>() {
        Ok(v) if v >= lo as i128 && v <= hi as i128 => Ok(v as u64),
        _ => Err(value_error(format!(
            "invalid value '{text}' for {name}: {text} is not in {lo}..={hi}"
        ))),
    }
}

/// The `seed` argument, a u64; refused as the CLI refuses `--seed`, naming the range.
pub fn seed_arg(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    if obj.is_instance_of::<PyBool>() || !obj.is_instance_of::<PyInt>() {
        return Err(type_error(format!(
            "seed must be an int (got {})",
            type_name(obj)
        )));
    }
    let text = py_str(obj);
    text.parse::<u64>().map_err(|_| {
        value_error(format!(
            "invalid value '{text}' for seed: {text} is not an integer in 0..={}",
            u64::MAX
        ))
    })
}

/// A positive finite number argument: `invalid value '-5' for duration: must be a positive
/// finite number (got -5)`.
pub fn positive_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(type_error(format!("{name} must be a number (got bool)")));
    }
    let Ok(v) = obj.extract::<f64>() else {
        return Err(type_error(format!(
            "{name} must be a number (got {})",
            type_name(obj)
        )));
    };
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        let text = py_str(obj);
        Err(value_error(format!(
            "invalid value '{text}' for {name}: must be a positive finite number (got {text})"
        )))
    }
}

/// The scenario of a config dict: its tables written as a scenario file and parsed by the
/// scenario-file parser, so a dict and a file are refused with the same words. Without a
/// top-level `name` the scenario is called `config` (a file is named after itself).
pub fn scenario_from_dict(config: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    let Ok(dict) = config.cast::<PyDict>() else {
        return Err(type_error(format!(
            "config must be a dict with a scenario file's keys (got {})",
            type_name(config)
        )));
    };
    let table = dict_to_toml(dict, "")?;
    let named = table.contains_key("name");
    let text = toml::to_string(&table)
        .map_err(|e| value_error(format!("config: cannot be written as TOML: {e}")))?;
    let mut scenario = scenario_file::parse(&text, "config")
        .map_err(|e| value_error(format!("config: {}", e.message)))?;
    if !named {
        scenario.name = "config".to_string();
    }
    Ok(scenario)
}

/// The obstacles of a list of dicts with a scenario file's `[[obstacles]]` keys, parsed and
/// validated as a scenario file's are.
pub fn obstacles_from_list(
    obstacles: &Bound<'_, PyAny>,
) -> PyResult<Vec<quadmppi::config::ObstacleConfig>> {
    let py = obstacles.py();
    if obstacles.is_instance_of::<PyDict>() || obstacles.is_instance_of::<PyString>() {
        return Err(type_error(format!(
            "obstacles must be a list of dicts (got {})",
            type_name(obstacles)
        )));
    }
    let list = pyo3::types::PyList::empty(py);
    for item in obstacles.try_iter().map_err(|_| {
        type_error(format!(
            "obstacles must be a list of dicts (got {})",
            type_name(obstacles)
        ))
    })? {
        let item = item?;
        if !item.is_instance_of::<PyDict>() {
            return Err(type_error(format!(
                "obstacles[{}] must be a dict with the keys of a scenario file's [[obstacles]] table (got {})",
                list.len(),
                type_name(&item)
            )));
        }
        list.append(item)?;
    }
    let wrapper = PyDict::new(py);
    wrapper.set_item("obstacles", list)?;
    let table = dict_to_toml(&wrapper, "")?;
    let text = toml::to_string(&table)
        .map_err(|e| value_error(format!("obstacles: cannot be written as TOML: {e}")))?;
    let scenario = scenario_file::parse(&text, "obstacles")
        .map_err(|e| value_error(format!("obstacles: {}", e.message)))?;
    Ok(scenario.obstacles)
}

/// The scenario named by one of `preset`, `config` or `toml` (none: the `circle` preset, as
/// for `quadmppi fly`).
pub fn scenario_source(
    preset: Option<&Bound<'_, PyAny>>,
    config: Option<&Bound<'_, PyAny>>,
    toml_path: Option<PathBuf>,
) -> PyResult<Scenario> {
    let given: Vec<&str> = [
        preset.map(|_| "preset"),
        config.map(|_| "config"),
        toml_path.as_ref().map(|_| "toml"),
    ]
    .into_iter()
    .flatten()
    .collect();
    if given.len() > 1 {
        return Err(value_error(format!(
            "give one of preset, config or toml (got {})",
            given.join(" and ")
        )));
    }
    if let Some(p) = preset {
        return Ok(preset_arg(p)?.scenario());
    }
    if let Some(c) = config {
        return scenario_from_dict(c);
    }
    if let Some(path) = toml_path {
        return scenario_file::load(&path).map_err(|e| value_error(e.to_string()));
    }
    Ok(Preset::Circle.scenario())
}

/// A vehicle from `vehicle=`: a dict with a vehicle file's `[vehicle]` keys, or a vehicle
/// file's path, parsed and checked as `quadmppi fly --vehicle` parses a file (the same
/// message, prefixed `vehicle:`).
pub fn vehicle_arg(obj: &Bound<'_, PyAny>) -> PyResult<VehicleConfig> {
    if let Ok(dict) = obj.cast::<PyDict>() {
        let wrapper = PyDict::new(obj.py());
        wrapper.set_item("vehicle", dict)?;
        let table = dict_to_toml(&wrapper, "")?;
        let text = toml::to_string(&table)
            .map_err(|e| value_error(format!("vehicle: cannot be written as TOML: {e}")))?;
        return scenario_file::parse_vehicle(&text, "vehicle")
            .map_err(|e| value_error(format!("vehicle: {}", e.message)));
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        type_error(format!(
            "vehicle must be a dict with a vehicle file's keys or a vehicle file's path (got {})",
            type_name(obj)
        ))
    })?;
    scenario_file::load_vehicle(&path).map_err(|e| value_error(format!("vehicle: {e}")))
}

/// The keyword arguments that override one scenario field each (as `fly`'s flags do):
/// those given (None for those left out), each checked as the CLI checks its flag.
pub fn overrides(
    backend: Option<&Bound<'_, PyAny>>,
    samples: Option<&Bound<'_, PyAny>>,
    horizon: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    duration: Option<&Bound<'_, PyAny>>,
    rate: Option<&Bound<'_, PyAny>>,
    vehicle: Option<&Bound<'_, PyAny>>,
) -> PyResult<ScenarioOverrides> {
    Ok(ScenarioOverrides {
        vehicle: vehicle.map(vehicle_arg).transpose()?,
        rate_hz: rate.map(|r| positive_arg(r, "rate")).transpose()?,
        backend: backend.map(backend_arg).transpose()?,
        samples: samples
            .map(|s| int_arg(s, "samples", 1, MAX_SAMPLES as u64).map(|k| k as usize))
            .transpose()?,
        horizon: horizon
            .map(|n| int_arg(n, "horizon", 1, MAX_HORIZON as u64).map(|n| n as usize))
            .transpose()?,
        seed: seed.map(seed_arg).transpose()?,
        duration_s: duration.map(|d| positive_arg(d, "duration")).transpose()?,
        ..ScenarioOverrides::default()
    })
}
