//! `quadmppi.Fleet`: B controllers over one backend, stepped in lockstep
//! (`quadmppi::fleet::Fleet`), their rollouts one job per step; the GIL released while
//! they run.

use crate::controller::{reference_from_arrays, scenario_backend, with_lock, Failure, PyStepStats};
use crate::convert::{finite_time, state_to_array, states_from_py, value_error};
use crate::scenario::{int_arg, invalid_choice, overrides, scenario_source};
use numpy::PyArray2;
use pyo3::exceptions::{PyIndexError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyString};
use quadmppi::controller::{StepOutput, StepStats};
use quadmppi::fleet::{Fleet, FleetError};
use quadmppi::reference::Shape;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

/// The most vehicles a fleet takes, as `quadmppi fleet --vehicles` allows.
pub const MAX_VEHICLES: u64 = 4096;

/// A fleet's failure as the CLI words it: `vehicle 2: ` and the controller's message.
pub fn fleet_error(e: FleetError) -> PyErr {
    let prefix = e
        .vehicle
        .map(|v| format!("vehicle {v}: "))
        .unwrap_or_default();
    Failure::of(*e.error).prefixed(&prefix).into()
}

/// The `shapes` argument: names of reference shapes.
fn shapes_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Shape>> {
    const SHAPES: [Shape; 4] = [
        Shape::Circle,
        Shape::Figure8,
        Shape::TiltedCircle,
        Shape::Line,
    ];
    if obj.is_instance_of::<PyString>() {
        return Err(crate::convert::type_error(
            "shapes must be a list of shape names (got str)",
        ));
    }
    let mut out = Vec::new();
    for item in obj.try_iter()? {
        let item = item?;
        let name = item
            .cast::<PyString>()
            .map_err(|_| {
                crate::convert::type_error(format!(
                    "shapes must be a list of shape names (got a {} in it)",
                    crate::convert::type_name(&item)
                ))
            })?
            .to_cow()?
            .into_owned();
        match SHAPES.iter().find(|s| s.name() == name) {
            Some(s) => out.push(*s),
            None => {
                let names: Vec<&str> = SHAPES.iter().map(|s| s.name()).collect();
                return Err(invalid_choice("shapes", &name, &names));
            }
        }
    }
    Ok(out)
}

/// The `spread` argument: a non-negative finite number of metres.
fn spread_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(crate::convert::type_error(
            "spread must be a number (got bool)",
        ));
    }
    let v: f64 = obj.extract().map_err(|_| {
        crate::convert::type_error(format!(
            "spread must be a number (got {})",
            crate::convert::type_name(obj)
        ))
    })?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        let text = crate::convert::py_str(obj);
        Err(value_error(format!(
            "invalid value '{text}' for spread: must be a non-negative finite number (got {text})"
        )))
    }
}

struct Inner {
    fleet: Fleet,
    outputs: Vec<StepOutput>,
    stats: Option<Vec<PyStepStats>>,
}

/// B controllers over one backend, stepped in lockstep: every vehicle's rollouts run as one
/// job per step (one submission on the GPU, vehicle × block work on the CPU).
///
/// Built as `quadmppi fleet` builds its vehicles: from one scenario (`preset`, `config` or
/// `toml`, as for `Controller`), vehicle b has seed `seed + b`, its path shifted onto a
/// square grid `spread` metres apart and started b/B of a loop further along it, and flies
/// `shapes[b % len(shapes)]` when shapes are given. The vehicles share the model, cost and
/// sampling; each has its own state, nominal, PID, reference, obstacles and noise.
///
/// Thread safety as for `Controller`: one lock, the GIL released during a step.
#[pyclass(module = "quadmppi", name = "Fleet", frozen)]
pub struct PyFleet {
    inner: Mutex<Inner>,
    /// Vehicles in the fleet B.
    #[pyo3(get)]
    vehicles: usize,
    /// Each vehicle's scenario name (`<base>#b`).
    #[pyo3(get)]
    scenarios: Vec<String>,
    /// `cpu` or `gpu`.
    #[pyo3(get)]
    backend: String,
    /// The adapter (or CPU) the rollouts run on.
    #[pyo3(get)]
    adapter: String,
    /// The control period (s).
    #[pyo3(get)]
    dt: f64,
    /// Rollouts per vehicle and step K.
    #[pyo3(get)]
    samples: usize,
    /// Horizon N (steps of `dt`).
    #[pyo3(get)]
    horizon: usize,
}

impl PyFleet {
    fn with_inner<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Inner) -> PyResult<T> + Send,
    ) -> PyResult<T> {
        with_lock(py, &self.inner, "fleet", f)
    }

    fn vehicle(&self, b: i64) -> PyResult<usize> {
        if b < 0 || b as usize >= self.vehicles {
            return Err(PyIndexError::new_err(format!(
                "vehicle {b} is not in this fleet of {} (0..{})",
                self.vehicles, self.vehicles
            )));
        }
        Ok(b as usize)
    }
}

#[pymethods]
impl PyFleet {
    #[new]
    #[pyo3(signature = (preset=None, *, config=None, toml=None, vehicles=None, spread=None, shapes=None, backend=None, samples=None, seed=None, horizon=None, rate=None, vehicle=None))]
    #[allow(clippy::too_many_arguments)] // The Python signature: one keyword per option.
    fn new(
        py: Python<'_>,
        preset: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyAny>>,
        toml: Option<PathBuf>,
        vehicles: Option<&Bound<'_, PyAny>>,
        spread: Option<&Bound<'_, PyAny>>,
        shapes: Option<&Bound<'_, PyAny>>,
        backend: Option<&Bound<'_, PyAny>>,
        samples: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        horizon: Option<&Bound<'_, PyAny>>,
        rate: Option<&Bound<'_, PyAny>>,
        vehicle: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut base = scenario_source(preset, config, toml)?;
        overrides(backend, samples, horizon, seed, None, rate, vehicle)?
            .apply(&mut base)
            .map_err(|e| value_error(e.to_string()))?;
        let b = match vehicles {
            Some(v) => int_arg(v, "vehicles", 1, MAX_VEHICLES)? as usize,
            None => 8,
        };
        let spread = spread.map(spread_arg).transpose()?.unwrap_or(10.0);
        let shapes = shapes.map(shapes_arg).transpose()?.unwrap_or_default();
        base.validate().map_err(|e| value_error(e.to_string()))?;
        let scenarios = quadmppi::harness::fleet::fleet_scenarios(&base, b, spread, &shapes);
        let backend = scenario_backend(py, &base)?;
        let fleet = Fleet::from_scenarios(&scenarios, backend).map_err(fleet_error)?;
        let info = fleet.backend_info().clone();
        let idle = StepOutput {
            control: [0.0; 4],
            pid_thrust: 0.0,
            stats: StepStats::default(),
        };
        Ok(Self {
            vehicles: b,
            scenarios: scenarios.iter().map(|s| s.name.clone()).collect(),
            backend: info.kind.name().to_string(),
            adapter: info.adapter,
            dt: fleet.dt_s(),
            samples: base.mppi.samples,
            horizon: base.horizon_steps(),
            inner: Mutex::new(Inner {
                fleet,
                outputs: vec![idle; b],
                stats: None,
            }),
        })
    }

    /// One control step of every active vehicle from the measured `states` (B, 13) at time
    /// `t` (s); returns the controls (B, 4): thrust (N), body-rate commands (rad/s). An
    /// inactive vehicle's row repeats its last control (zeros before its first step).
    ///
    /// Every input is checked before any rollout runs: on an error no vehicle has stepped.
    /// Raises ValueError for states not of shape (B, 13), a non-finite component
    /// (`states[2, 3] (q.w) must be finite (got nan)`), a quaternion whose norm is not
    /// within 0.1 of 1 (`states[2, 3:7] (q): quaternion norm 0 is not near 1 (allowed
    /// 0.9–1.1)`; a near-unit one is normalised) or a non-finite `t`.
    fn step<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let measured = states_from_py(states, self.vehicles)?;
        let controls = self.with_inner(py, |inner| {
            let started = Instant::now();
            inner
                .fleet
                .step(&measured, t, &mut inner.outputs)
                .map_err(fleet_error)?;
            let ms = started.elapsed().as_secs_f64() * 1e3;
            inner.stats = Some(
                inner
                    .outputs
                    .iter()
                    .map(|o| PyStepStats::of(o, ms))
                    .collect(),
            );
            Ok(inner
                .outputs
                .iter()
                .map(|o| o.control.to_vec())
                .collect::<Vec<_>>())
        })?;
        PyArray2::from_vec2(py, &controls).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// How the last step went for each vehicle (a list of B `StepStats`; `step_ms` is the
    /// whole fleet's step), or None before the first.
    #[getter]
    fn stats(&self, py: Python<'_>) -> PyResult<Option<Vec<PyStepStats>>> {
        self.with_inner(py, |inner| Ok(inner.stats.clone()))
    }

    /// The reference states (B, 13) of every vehicle at time `t` (s).
    fn reference_states<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = finite_time(t)?;
        let rows = self.with_inner(py, |inner| {
            Ok((0..self.vehicles)
                .map(|b| state_to_array(&inner.fleet.reference(b).state_at(t)).to_vec())
                .collect::<Vec<_>>())
        })?;
        PyArray2::from_vec2(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Vehicle `b` tracks the path through `positions` (N, 3) at `times` (N,) from the next
    /// step on, as `Controller.set_reference`.
    #[pyo3(signature = (b, times, positions, yaw=None, velocities=None))]
    fn set_reference(
        &self,
        py: Python<'_>,
        b: i64,
        times: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        yaw: Option<&Bound<'_, PyAny>>,
        velocities: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let b = self.vehicle(b)?;
        let reference = reference_from_arrays(times, positions, yaw, velocities, self.dt)?;
        self.with_inner(py, |inner| {
            inner.fleet.set_reference(b, reference);
            Ok(())
        })
    }

    /// Replaces vehicle `b`'s obstacles from the next step on, as `Controller.set_obstacles`;
    /// every vehicle keeps as many obstacles as the others (the cost that counts them is
    /// shared).
    #[pyo3(signature = (b, obstacles, seen_at_s=0.0))]
    fn set_obstacles(
        &self,
        py: Python<'_>,
        b: i64,
        obstacles: &Bound<'_, PyAny>,
        seen_at_s: f64,
    ) -> PyResult<()> {
        let b = self.vehicle(b)?;
        let parsed = crate::scenario::obstacles_from_list(obstacles)?;
        self.with_inner(py, |inner| {
            inner
                .fleet
                .set_obstacles(b, &parsed, seen_at_s)
                .map_err(fleet_error)
        })
    }

    /// Takes vehicle `b` out of the steps (its rollouts are not run, its row of controls
    /// stays as it was) or back in.
    fn set_active(&self, py: Python<'_>, b: i64, on: bool) -> PyResult<()> {
        let b = self.vehicle(b)?;
        self.with_inner(py, |inner| {
            inner.fleet.set_active(b, on);
            Ok(())
        })
    }

    /// True when vehicle `b` takes part in the steps.
    fn is_active(&self, py: Python<'_>, b: i64) -> PyResult<bool> {
        let b = self.vehicle(b)?;
        self.with_inner(py, |inner| Ok(inner.fleet.is_active(b)))
    }

    /// True when each step runs the whole fleet as one job (the default); False runs the
    /// vehicles' batches one after another (the same controls, the baseline of
    /// `quadmppi bench --vehicles`).
    #[getter]
    fn batched(&self, py: Python<'_>) -> PyResult<bool> {
        self.with_inner(py, |inner| Ok(inner.fleet.is_batched()))
    }

    #[setter]
    fn set_batched(&self, py: Python<'_>, on: bool) -> PyResult<()> {
        self.with_inner(py, |inner| {
            inner.fleet.set_batched(on);
            Ok(())
        })
    }

    fn __len__(&self) -> usize {
        self.vehicles
    }

    fn __repr__(&self) -> String {
        format!(
            "Fleet(vehicles={}, backend='{}', samples={}, horizon={}, dt={})",
            self.vehicles, self.backend, self.samples, self.horizon, self.dt
        )
    }
}
