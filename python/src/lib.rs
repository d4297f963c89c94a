//! `quadmppi._quadmppi`, the native module behind the `quadmppi` Python package: the
//! controller (`Controller`), many of them at once (`Fleet`), the harness's flights and
//! benchmarks (`fly`, `bench`), the adapters and the presets. The package's `__init__.py`
//! re-exports it; `_quadmppi.pyi` types it.
//!
//! Every long call (a step, a flight, a benchmark, building a GPU backend) releases the
//! GIL. Bad input is refused with a `ValueError` or `TypeError` before anything runs,
//! worded as the CLI words the same mistake.

mod controller;
mod convert;
mod fleet;
mod scenario;

use controller::{backend_error, control_error};
use convert::{to_py, type_error, value_error};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyInt;
use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::RolloutBackend;
use quadmppi::config::MAX_SAMPLES;
use quadmppi::overrides::ScenarioOverrides;
use quadmppi::presets::Preset;
use scenario::{int_arg, overrides, scenario_source};
use std::path::PathBuf;

/// Flies a scenario with the library's f64 plant and returns its summary: the same dict as
/// `quadmppi fly --json` prints.
#[pyfunction]
#[pyo3(signature = (preset=None, *, config=None, toml=None, duration=None, backend=None, seed=None, samples=None, horizon=None, observer=None, rate=None, vehicle=None))]
#[allow(clippy::too_many_arguments)] // The Python signature: one keyword per option.
fn fly<'py>(
    py: Python<'py>,
    preset: Option<&Bound<'py, PyAny>>,
    config: Option<&Bound<'py, PyAny>>,
    toml: Option<PathBuf>,
    duration: Option<&Bound<'py, PyAny>>,
    backend: Option<&Bound<'py, PyAny>>,
    seed: Option<&Bound<'py, PyAny>>,
    samples: Option<&Bound<'py, PyAny>>,
    horizon: Option<&Bound<'py, PyAny>>,
    observer: Option<bool>,
    rate: Option<&Bound<'py, PyAny>>,
    vehicle: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut scenario = scenario_source(preset, config, toml)?;
    let given = ScenarioOverrides {
        observer,
        ..overrides(backend, samples, horizon, seed, duration, rate, vehicle)?
    };
    given
        .apply(&mut scenario)
        .map_err(|e| value_error(e.to_string()))?;
    if let Some(d) = given.duration_s {
        if let Some(why) = quadmppi::config::flight_too_long(d, scenario.model.dt_s) {
            return Err(value_error(format!("duration {d} s {why}")));
        }
    }
    let backend = controller::flight_backend(py, &scenario)?;
    let summary = py.detach(|| {
        let mut controller = quadmppi::controller::Controller::new(&scenario, backend)?;
        quadmppi::harness::sim::fly(&scenario, &mut controller, |_| {})
    });
    to_py(py, &summary.map_err(control_error)?)
}

/// The `samples` argument of `bench`: one int or a sequence of them.
fn sample_list(obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    let max = MAX_SAMPLES as u64;
    if obj.is_instance_of::<PyInt>() {
        return Ok(vec![int_arg(obj, "samples", 1, max)? as usize]);
    }
    let items = obj.try_iter().map_err(|_| {
        type_error(format!(
            "samples must be an int or a list of ints (got {})",
            convert::type_name(obj)
        ))
    })?;
    let mut out = Vec::new();
    for item in items {
        out.push(int_arg(&item?, "samples", 1, max)? as usize);
    }
    if out.is_empty() {
        return Err(value_error("samples must name at least one K (got [])"));
    }
    Ok(out)
}

/// Times full controller steps per backend and K (with `vehicles` > 1 a fleet's, batched and
/// separate): the same rows as `quadmppi bench --json`.
#[pyfunction(name = "bench")]
#[pyo3(
    signature = (backend="all", samples=None, horizon=None, iters=None, with_scalar=false, vehicles=None),
    text_signature = "(backend='all', samples=None, horizon=20, iters=20, with_scalar=False, vehicles=1)"
)]
fn bench_steps<'py>(
    py: Python<'py>,
    backend: &str,
    samples: Option<&Bound<'py, PyAny>>,
    horizon: Option<&Bound<'py, PyAny>>,
    iters: Option<&Bound<'py, PyAny>>,
    with_scalar: bool,
    vehicles: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    // `auto`: whichever a flight would take, a hardware GPU or else the CPU (decided below).
    let (cpu, gpu, auto) = match backend {
        "auto" => (false, false, true),
        "cpu" => (true, false, false),
        "gpu" => (false, true, false),
        "all" => (true, true, false),
        other => {
            return Err(scenario::invalid_choice(
                "backend",
                other,
                &["auto", "cpu", "gpu", "all"],
            ))
        }
    };
    let ks = match samples {
        Some(s) => sample_list(s)?,
        None => vec![500, 4096, 65536],
    };
    let horizon = match horizon {
        Some(n) => int_arg(n, "horizon", 1, quadmppi::config::MAX_HORIZON as u64)? as usize,
        None => 20,
    };
    let iters = match iters {
        Some(n) => int_arg(n, "iters", 1, u32::MAX as u64)? as u32,
        None => 20,
    };
    let vehicles = match vehicles {
        Some(b) => int_arg(b, "vehicles", 1, fleet::MAX_VEHICLES)? as usize,
        None => 1,
    };
    // A fleet is timed batched and then as separate batches, side by side.
    let modes: &[bool] = if vehicles > 1 {
        &[true, false]
    } else {
        &[true]
    };
    // As `quadmppi bench` does (src/cli/bench.rs): each backend made once and reused for
    // every K, peak memory per row from the RSS ledger.
    let rows = py.detach(|| -> PyResult<Vec<quadmppi::harness::bench::BenchRow>> {
        use quadmppi::harness::bench::{time_controller_steps, time_fleet_steps, RssLedger};
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut ledger = RssLedger::start();
        let mut make = |f: &mut dyn FnMut() -> PyResult<Box<dyn RolloutBackend>>| match &mut ledger
        {
            Some(l) => l.made(f),
            None => f(),
        };
        let mut backends: Vec<(&str, Option<Box<dyn RolloutBackend>>)> = Vec::new();
        let mut cpu = cpu;
        if auto {
            let b = make(&mut || {
                quadmppi::backend::create_backend(quadmppi::backend::BackendChoice::Auto)
                    .map_err(backend_error)
            })?;
            if b.info().kind == quadmppi::backend::BackendKind::Gpu {
                backends.push(("wgsl", Some(b)));
            } else {
                cpu = true;
            }
        }
        if cpu {
            let lanes = make(&mut || Ok(Box::new(CpuBackend::with_path(CpuPath::Lanes, threads))))?;
            backends.push(("lanes", Some(lanes)));
        }
        if with_scalar {
            let scalar = make(&mut || Ok(Box::new(CpuBackend::with_path(CpuPath::Scalar, 1))))?;
            backends.push(("scalar", Some(scalar)));
        }
        if gpu {
            let g = make(&mut || {
                quadmppi::backend::create_backend(quadmppi::backend::BackendChoice::Gpu)
                    .map_err(backend_error)
            })?;
            backends.push(("wgsl", Some(g)));
        }
        let mut rows = Vec::new();
        for &k in &ks {
            for (index, (path, slot)) in backends.iter_mut().enumerate() {
                for &batched in modes {
                    let b = slot.take().expect("each backend comes back after its run");
                    if let Some(l) = &mut ledger {
                        l.row_starts();
                    }
                    let (mut row, b) = if vehicles > 1 {
                        time_fleet_steps(b, path, k, horizon, iters, vehicles, batched)
                            .map_err(fleet::fleet_error)?
                    } else {
                        time_controller_steps(b, path, k, horizon, iters).map_err(control_error)?
                    };
                    row.peak_rss_mib = ledger.as_mut().map(|l| l.row_ended(index));
                    *slot = Some(b);
                    rows.push(row);
                }
            }
        }
        Ok(rows)
    })?;
    to_py(py, &rows)
}

/// Every wgpu adapter found and what `backend="auto"` and `"gpu"` pick: the same dict as
/// `quadmppi adapters --json`.
#[pyfunction]
fn adapters(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    use quadmppi::backend::gpu::adapters::{enumerate, explain_choice, instance, AdapterReport};
    let value = py.detach(|| {
        let found = enumerate(&instance());
        let reports: Vec<AdapterReport> = found.iter().map(AdapterReport::of).collect();
        let (auto, auto_why) = explain_choice(&found, true);
        let (gpu, gpu_why) = explain_choice(&found, false);
        serde_json::json!({
            "adapters": reports,
            "auto": { "backend": if auto.is_some() { "gpu" } else { "cpu" }, "adapter_index": auto, "reason": auto_why },
            "gpu": { "adapter_index": gpu, "reason": gpu_why },
        })
    });
    convert::json_to_py(py, &value)
}

/// The built-in presets' names, the paper's three first.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    Preset::EVERY.iter().map(|p| p.name()).collect()
}

/// A preset as a config dict: every key of its scenario file (`quadmppi presets --toml`),
/// ready to edit and pass as `config=`.
#[pyfunction]
fn preset_config<'py>(py: Python<'py>, name: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let preset = scenario::preset_arg(name)?;
    let text = quadmppi::harness::scenario_file::to_toml(&preset.scenario());
    let table: toml::Value = toml::from_str(&text)
        .map_err(|e| PyRuntimeError::new_err(format!("preset as TOML: {e}")))?;
    convert::toml_to_py(py, &table)
}

/// A vehicle as a dict with a vehicle file's `[vehicle]` keys: read from the vehicle file
/// at `path` (`vehicles/*.toml`), or given as a dict and checked, ready to edit and pass as
/// `vehicle=`.
#[pyfunction]
fn vehicle<'py>(py: Python<'py>, path: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let v = scenario::vehicle_arg(path)?;
    let text = quadmppi::harness::scenario_file::vehicle_to_toml(&v);
    let table: toml::Table = toml::from_str(&text)
        .map_err(|e| PyRuntimeError::new_err(format!("vehicle as TOML: {e}")))?;
    convert::toml_to_py(py, &table["vehicle"])
}

/// A vehicle fitted to a flight log, as `quadmppi identify --json` prints it: the vehicle
/// (a dict to pass as `vehicle=`), the delay in steps, the fits' residuals and the 1 s
/// prediction errors with it and with the base vehicle.
#[pyfunction]
#[pyo3(signature = (log, *, vehicle=None, name=None))]
fn identify<'py>(
    py: Python<'py>,
    log: PathBuf,
    vehicle: Option<&Bound<'py, PyAny>>,
    name: Option<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let base = match vehicle {
        Some(v) => scenario::vehicle_arg(v)?,
        None => quadmppi::config::VehicleConfig::paper(),
    };
    let found = py
        .detach(|| quadmppi::harness::identify::identify_file(&log, &base, name))
        .map_err(|e| convert::value_error(e.to_string()))?;
    controller::emit_warnings(py, &found.uncertain)?;
    convert::to_py(py, &found)
}

#[pymodule]
fn _quadmppi(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("NX", quadmppi::state::NX)?;
    m.add("NU", quadmppi::state::NU)?;
    m.add(
        "STATE_FIELDS",
        pyo3::types::PyTuple::new(m.py(), convert::STATE_FIELDS)?,
    )?;
    m.add(
        "CONTROL_FIELDS",
        pyo3::types::PyTuple::new(m.py(), ["thrust_n", "wx", "wy", "wz"])?,
    )?;
    m.add("MAX_SAMPLES", MAX_SAMPLES)?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyStepStats>()?;
    m.add_function(wrap_pyfunction!(fly, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle, m)?)?;
    m.add_function(wrap_pyfunction!(identify, m)?)?;
    m.add_function(wrap_pyfunction!(bench_steps, m)?)?;
    m.add_function(wrap_pyfunction!(adapters, m)?)?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(preset_config, m)?)?;
    m.add_class::<fleet::PyFleet>()?;
    m.add("MAX_VEHICLES", fleet::MAX_VEHICLES)?;
    Ok(())
}
