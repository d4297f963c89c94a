//! `quadmppi.Controller`: the embeddable controller, one `step(state, t)` per control period,
//! with the GIL released while it runs.

use crate::convert::{
    finite_time, float_array, float_values, shape_text, state_from_py, state_to_array, type_error,
    value_error,
};
use crate::scenario::{overrides, scenario_source};
use numpy::{PyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use quadmppi::backend::{BackendChoice, BackendError, RolloutBackend};
use quadmppi::controller::{ControlError, Controller, StepOutput};
use quadmppi::reference::{PathPoint, Reference};
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

/// The backend the scenario asks for (`backend`), built without the GIL; `auto`'s fallback
/// warnings are issued as Python `RuntimeWarning`s. `gpu` is checked against K and N here,
/// so a K the adapter cannot hold is refused before the first step.
pub fn scenario_backend(
    py: Python<'_>,
    scenario: &quadmppi::config::Scenario,
) -> PyResult<Box<dyn RolloutBackend>> {
    let (samples, horizon) = (scenario.mppi.samples, scenario.horizon_steps());
    let (backend, warnings) = py.detach(|| {
        let mut warnings = Vec::new();
        let backend = match scenario.backend {
            BackendChoice::Gpu => quadmppi::backend::gpu::GpuBackend::new_best(Default::default())
                .and_then(|b| {
                    b.check_capacity(quadmppi::backend::gpu::FleetShape {
                        vehicles: 1,
                        samples,
                        horizon,
                        obstacles: 0,
                    })?;
                    Ok(Box::new(b) as Box<dyn RolloutBackend>)
                }),
            other => quadmppi::backend::select_backend(other, |w| warnings.push(w.to_string())),
        };
        (backend, warnings)
    });
    emit_warnings(py, &warnings)?;
    backend.map_err(backend_error)
}

/// The backend a single vehicle flies `scenario` on (`Controller`, `fly`), after the checks
/// the CLI makes before a flight: the scenario validated, then [`scenario_backend`] and
/// [`check_step_budget`].
pub fn flight_backend(
    py: Python<'_>,
    scenario: &quadmppi::config::Scenario,
) -> PyResult<Box<dyn RolloutBackend>> {
    scenario
        .validate()
        .map_err(|e| value_error(e.to_string()))?;
    if let Some(w) = scenario.model.thrust_margin_warning() {
        emit_warnings(py, &[w])?;
    }
    check_step_budget(py, scenario_backend(py, scenario)?, scenario)
}

/// Before flying on the CPU backend, as the CLI does: a step over the machine's free
/// memory is a `ValueError` (`samples: …`), one likely slower than the control period a
/// `RuntimeWarning` ([`quadmppi::harness::step_budget`]; the calibration runs without the
/// GIL). Hands the backend back.
fn check_step_budget(
    py: Python<'_>,
    backend: Box<dyn RolloutBackend>,
    scenario: &quadmppi::config::Scenario,
) -> PyResult<Box<dyn RolloutBackend>> {
    use quadmppi::harness::step_budget::{
        available_memory, calibrate_cpu_step, cpu_step_bytes, memory_refusal,
    };
    if backend.info().kind != quadmppi::backend::BackendKind::Cpu {
        return Ok(backend);
    }
    let (k, n) = (scenario.mppi.samples, scenario.horizon_steps());
    if let Some(why) = memory_refusal(k, n, cpu_step_bytes(k, n, false), available_memory()) {
        return Err(value_error(format!("samples: {why}")));
    }
    let (estimate, backend) = py
        .detach(|| calibrate_cpu_step(backend, k, n))
        .map_err(control_error)?;
    if let Some(w) = estimate.and_then(|e| e.warning(k, n, scenario.model.dt_s)) {
        emit_warnings(py, &[format!("samples: {w}")])?;
    }
    Ok(backend)
}

/// Issues each of `warnings` as a Python `RuntimeWarning`.
pub fn emit_warnings(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    for w in warnings {
        let message = std::ffi::CString::new(w.replace('\0', " ")).expect("no NUL left");
        PyErr::warn(
            py,
            &py.get_type::<pyo3::exceptions::PyRuntimeWarning>(),
            &message,
            1,
        )?;
    }
    Ok(())
}

/// A backend that could not be built, as the CLI words it (`--backend: …`).
pub fn backend_error(e: BackendError) -> PyErr {
    match e {
        BackendError::Device(m) => PyRuntimeError::new_err(format!("backend: GPU error: {m}")),
        BackendError::TooLarge { what, reason, .. } => {
            value_error(format!("{}: {reason}", keyword_for_key(what)))
        }
        other => value_error(format!("backend: {other}")),
    }
}

/// The keyword argument that sets configuration key `key` (`samples=` for `mppi.samples`),
/// or the key itself where none does.
fn keyword_for_key(key: &str) -> &str {
    match key {
        "mppi.samples" => "samples",
        "mppi.horizon" => "horizon",
        other => other,
    }
}

/// What kind of Python exception a failure becomes.
pub enum Failure {
    /// Bad input: `ValueError`.
    Input(String),
    /// The device or the run failed: `RuntimeError`.
    Run(String),
    /// Stopped: `KeyboardInterrupt`.
    Interrupted,
}

impl Failure {
    /// A failed step or flight, as the CLI words it: bad input (a batch the device cannot
    /// hold, an invalid value) is [`Failure::Input`], a device failure [`Failure::Run`].
    pub fn of(e: ControlError) -> Self {
        match e {
            ControlError::Backend(BackendError::TooLarge { what, reason, .. }) => {
                Failure::Input(format!("{}: {reason}", keyword_for_key(what)))
            }
            ControlError::Backend(BackendError::InvalidInput { field, reason }) => {
                Failure::Input(format!("{field}: {reason}"))
            }
            ControlError::Backend(other) => Failure::Run(other.to_string()),
            ControlError::Interrupted => Failure::Interrupted,
            other => Failure::Input(other.to_string()),
        }
    }

    /// The same failure with `prefix` before its message.
    pub fn prefixed(self, prefix: &str) -> Self {
        match self {
            Failure::Input(m) => Failure::Input(format!("{prefix}{m}")),
            Failure::Run(m) => Failure::Run(format!("{prefix}{m}")),
            Failure::Interrupted => Failure::Interrupted,
        }
    }
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> Self {
        match f {
            Failure::Input(m) => value_error(m),
            Failure::Run(m) => PyRuntimeError::new_err(m),
            Failure::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"),
        }
    }
}

/// A failed step or flight as a Python exception (see [`Failure::of`]).
pub fn control_error(e: ControlError) -> PyErr {
    Failure::of(e).into()
}

/// The reference through `positions` (N, 3) at `times` (N,), with optional `yaw` (N,) and
/// `velocities` (N, 3), resampled every `dt` (`Reference::from_samples`); the shapes are
/// checked against `times` first.
pub fn reference_from_arrays(
    times: &Bound<'_, PyAny>,
    positions: &Bound<'_, PyAny>,
    yaw: Option<&Bound<'_, PyAny>>,
    velocities: Option<&Bound<'_, PyAny>>,
    dt: f64,
) -> PyResult<Reference> {
    let t = float_array(times, "times")?;
    if t.ndim() != 1 {
        return Err(value_error(format!(
            "times must have shape (N,) (got {})",
            shape_text(t.shape())
        )));
    }
    let n = t.shape()[0];
    let rows = |obj: &Bound<'_, PyAny>, what: &str, cols: Option<usize>| {
        let a = float_array(obj, what)?;
        let want: Vec<usize> = match cols {
            Some(c) => vec![n, c],
            None => vec![n],
        };
        if a.shape() != want.as_slice() {
            return Err(value_error(format!(
                "{what} must have shape {}, one row per time (got {})",
                shape_text(&want),
                shape_text(a.shape())
            )));
        }
        float_values(&a)
    };
    let times = float_values(&t)?;
    let p = rows(positions, "positions", Some(3))?;
    let yaw = yaw.map(|y| rows(y, "yaw", None)).transpose()?;
    let v = velocities
        .map(|v| rows(v, "velocities", Some(3)))
        .transpose()?;
    let points: Vec<PathPoint> = (0..n)
        .map(|i| PathPoint {
            t_s: times[i],
            position_m: [p[3 * i], p[3 * i + 1], p[3 * i + 2]],
            velocity_m_s: v.as_ref().map(|v| [v[3 * i], v[3 * i + 1], v[3 * i + 2]]),
            yaw_rad: yaw.as_ref().map(|y| y[i]),
        })
        .collect();
    Reference::from_samples(&points, dt).map_err(|e| value_error(e.to_string()))
}

/// Runs `f` on what `lock` guards with the GIL released, so that waiting for another
/// thread's call never blocks Python. A lock poisoned by a panic leaves `this {owner}`
/// unusable, a `RuntimeError`.
pub fn with_lock<I: Send, T: Send>(
    py: Python<'_>,
    lock: &Mutex<I>,
    owner: &str,
    f: impl FnOnce(&mut I) -> PyResult<T> + Send,
) -> PyResult<T> {
    py.detach(|| {
        let mut guard: MutexGuard<'_, I> = lock.lock().map_err(|_| {
            PyRuntimeError::new_err(format!(
                "this {owner} is unusable: an earlier call panicked while holding it"
            ))
        })?;
        f(&mut guard)
    })
}

/// How the last control step went (`Controller.stats`).
#[pyclass(module = "quadmppi", name = "StepStats", frozen, get_all)]
#[derive(Clone, Debug)]
pub struct PyStepStats {
    /// Smallest rollout cost (NaN when no rollout was finite).
    min_cost: f64,
    /// Effective sample size of the weights, 1/Σw² (1 ≤ ESS ≤ K; 0 when none was finite).
    effective_sample_size: f64,
    /// The temperature λ the weights used (cost units).
    temperature: f64,
    /// Rollouts whose cost or state went non-finite without colliding.
    nonfinite_samples: u32,
    /// Rollouts that collided with an obstacle.
    collided_samples: u32,
    /// True when every rollout (or the update) was non-finite and the previous nominal was
    /// kept unchanged.
    kept_previous_nominal: bool,
    /// True when the recovery controller's command was applied (`mppi.recovery`).
    recovered: bool,
    /// True when the control came out non-finite and hover thrust with zero rates was
    /// applied instead.
    safe_action: bool,
    /// The altitude PID's thrust correction (N), before clipping.
    pid_thrust_n: f64,
    /// Optimisation passes the step ran (`mppi.iterations`, or the warm start's).
    passes: u32,
    /// The disturbance observer's estimate across the thrust axis (m/s², world); zeros
    /// without the observer.
    disturbance_m_s2: [f64; 3],
    /// The observer's thrust efficiency (the plant's thrust per newton of the model's); 1
    /// without the observer.
    thrust_efficiency: f64,
    /// Wall time of the Rust step (rollouts, weighting, PID), milliseconds, without the
    /// Python call around it.
    step_ms: f64,
}

impl PyStepStats {
    pub fn of(out: &StepOutput, step_ms: f64) -> Self {
        let s = &out.stats;
        Self {
            min_cost: s.min_cost as f64,
            effective_sample_size: s.effective_sample_size as f64,
            temperature: s.temperature as f64,
            nonfinite_samples: s.nonfinite_samples,
            collided_samples: s.collided_samples,
            kept_previous_nominal: s.kept_previous_nominal,
            recovered: s.recovered,
            safe_action: s.safe_action,
            pid_thrust_n: out.pid_thrust,
            passes: s.passes,
            disturbance_m_s2: s.disturbance_m_s2.map(f64::from),
            thrust_efficiency: s.thrust_efficiency as f64,
            step_ms,
        }
    }
}

#[pymethods]
impl PyStepStats {
    /// The statistics as a dict (the same keys as the attributes).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("min_cost", self.min_cost)?;
        d.set_item("effective_sample_size", self.effective_sample_size)?;
        d.set_item("temperature", self.temperature)?;
        d.set_item("nonfinite_samples", self.nonfinite_samples)?;
        d.set_item("collided_samples", self.collided_samples)?;
        d.set_item("kept_previous_nominal", self.kept_previous_nominal)?;
        d.set_item("recovered", self.recovered)?;
        d.set_item("safe_action", self.safe_action)?;
        d.set_item("pid_thrust_n", self.pid_thrust_n)?;
        d.set_item("passes", self.passes)?;
        d.set_item("disturbance_m_s2", self.disturbance_m_s2)?;
        d.set_item("thrust_efficiency", self.thrust_efficiency)?;
        d.set_item("step_ms", self.step_ms)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let b = |v: bool| if v { "True" } else { "False" };
        format!(
            "StepStats(min_cost={}, effective_sample_size={}, temperature={}, nonfinite_samples={}, \
             collided_samples={}, kept_previous_nominal={}, recovered={}, safe_action={}, pid_thrust_n={}, passes={}, \
             thrust_efficiency={}, step_ms={})",
            crate::convert::float_text(self.min_cost),
            crate::convert::float_text(self.effective_sample_size),
            crate::convert::float_text(self.temperature),
            self.nonfinite_samples,
            self.collided_samples,
            b(self.kept_previous_nominal),
            b(self.recovered),
            b(self.safe_action),
            crate::convert::float_text(self.pid_thrust_n),
            self.passes,
            crate::convert::float_text(self.thrust_efficiency),
            crate::convert::float_text(self.step_ms),
        )
    }
}

/// What the lock guards: the controller and what its last step reported.
struct Inner {
    controller: Controller,
    stats: Option<PyStepStats>,
}

/// MPPI with the altitude PID, stepped by you.
///
/// Built from one of `preset` (a name from `quadmppi.presets()`), `config` (a dict with a
/// scenario file's keys, parsed as a scenario file is; `quadmppi.preset_config(name)` gives
/// a preset as one) or `toml` (a scenario file's path); none is the `circle` preset.
/// `backend` ("auto", "cpu" or "gpu"), `samples` (K), `seed` and `horizon` (N) override the
/// scenario's, as `quadmppi fly`'s flags do. The controller tracks the scenario's reference
/// (for its `duration_s`, 400 s for the presets) until `set_reference` replaces it.
///
/// State (13,): p (m, world, z up), q (w, x, y, z; body to world), v (m/s, world),
/// omega (rad/s, body). Control (4,): thrust (N), body-rate commands (rad/s).
///
/// Thread safety: the controller sits behind a lock. `step` releases the GIL while it runs,
/// so other Python threads go on; a second thread that steps the same controller waits for
/// the first step to finish (the two steps run one after the other, never interleaved).
///
/// Raises ValueError for an unknown preset or backend, a config key or value a scenario
/// file would be refused for (the same message, prefixed `config:`), a K the GPU adapter
/// cannot hold (`samples: ...`) or no GPU for backend="gpu"; TypeError for a wrong type.
#[pyclass(module = "quadmppi", name = "Controller", frozen)]
pub struct PyController {
    inner: Mutex<Inner>,
    /// The scenario's name (a preset's, a config's `name`, or a file's stem).
    #[pyo3(get)]
    scenario: String,
    /// `cpu` or `gpu`.
    #[pyo3(get)]
    backend: String,
    /// The adapter (or CPU) the rollouts run on.
    #[pyo3(get)]
    adapter: String,
    /// The control period (s): call `step` this often.
    #[pyo3(get)]
    dt: f64,
    /// Rollouts per step K.
    #[pyo3(get)]
    samples: usize,
    /// Horizon N (steps of `dt`).
    #[pyo3(get)]
    horizon: usize,
    /// How long the scenario's own reference lasts (s); past it plus a horizon the
    /// reference holds its last sample. `set_reference` replaces it.
    #[pyo3(get)]
    duration: f64,
}

impl PyController {
    /// Runs `f` on the controller with the GIL released (so waiting for another thread's
    /// step never blocks Python).
    fn with_inner<T: Send>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(&mut Inner) -> PyResult<T> + Send,
    ) -> PyResult<T> {
        with_lock(py, &self.inner, "controller", f)
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (preset=None, *, config=None, toml=None, backend=None, samples=None, seed=None, horizon=None, rate=None, vehicle=None))]
    #[allow(clippy::too_many_arguments)] // The Python signature: one keyword per option.
    fn new(
        py: Python<'_>,
        preset: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyAny>>,
        toml: Option<PathBuf>,
        backend: Option<&Bound<'_, PyAny>>,
        samples: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        horizon: Option<&Bound<'_, PyAny>>,
        rate: Option<&Bound<'_, PyAny>>,
        vehicle: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut scenario = scenario_source(preset, config, toml)?;
        overrides(backend, samples, horizon, seed, None, rate, vehicle)?
            .apply(&mut scenario)
            .map_err(|e| value_error(e.to_string()))?;
        let backend = flight_backend(py, &scenario)?;
        let controller = Controller::new(&scenario, backend).map_err(control_error)?;
        let info = controller.backend_info().clone();
        Ok(Self {
            scenario: scenario.name.clone(),
            backend: info.kind.name().to_string(),
            adapter: info.adapter,
            dt: controller.dt_s(),
            samples: scenario.mppi.samples,
            horizon: scenario.horizon_steps(),
            duration: scenario.duration_s,
            inner: Mutex::new(Inner {
                controller,
                stats: None,
            }),
        })
    }

    /// One control step from the measured `state` (13,) at time `t` (s, the reference's
    /// clock); returns the control (4,): thrust (N) and body-rate commands (rad/s).
    ///
    /// Call it once per `dt`. The GIL is released while the rollouts run; `stats` then says
    /// how the step went. Raises ValueError for a state not of shape (13,), a non-finite
    /// component (`state[3] (q.w) must be finite (got nan)`), a quaternion whose norm is not
    /// within 0.1 of 1 (`state[3:7] (q): quaternion norm 0 is not near 1 (allowed 0.9–1.1)`;
    /// a near-unit one is normalised), a non-finite `t`, or a K the GPU adapter cannot hold.
    fn step<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let measured = state_from_py(state)?;
        let control = self.with_inner(py, |inner| {
            let started = Instant::now();
            let out = inner.controller.step(&measured, t).map_err(control_error)?;
            let ms = started.elapsed().as_secs_f64() * 1e3;
            inner.stats = Some(PyStepStats::of(&out, ms));
            Ok(out.control)
        })?;
        Ok(PyArray1::from_slice(py, &control))
    }

    /// How the last step went, or None before the first.
    #[getter]
    fn stats(&self, py: Python<'_>) -> PyResult<Option<PyStepStats>> {
        self.with_inner(py, |inner| Ok(inner.stats.clone()))
    }

    /// Tracks the path through `positions` (N, 3) (m, world) at `times` (N,) (s, the step
    /// clock) from the next step on, with optional `yaw` (N,) (rad) and `velocities` (N, 3)
    /// (m/s), as `Reference::from_samples` builds it.
    ///
    /// Yaw defaults to the direction of travel, velocities to central differences of the
    /// positions; the path is resampled every `dt` by cubic Hermite segments and held past
    /// its last point. Raises ValueError for shapes that do not match `times`, fewer than two
    /// points, a non-finite value, times that do not increase or a gap over 1 s (naming the
    /// point: `point 2, t_s: times must increase (got 0.5 after 0.5)`).
    #[pyo3(signature = (times, positions, yaw=None, velocities=None))]
    fn set_reference(
        &self,
        py: Python<'_>,
        times: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        yaw: Option<&Bound<'_, PyAny>>,
        velocities: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let reference = reference_from_arrays(times, positions, yaw, velocities, self.dt)?;
        self.with_inner(py, |inner| {
            inner.controller.set_reference(reference);
            Ok(())
        })
    }

    /// Replaces the obstacles the rollouts avoid, from the next step on: a list of dicts
    /// with a scenario file's `[[obstacles]]` keys (`kind`, `position_m`, `radius_m`, and
    /// optionally `velocity_m_s` and `height_m`); each `position_m` is where the obstacle was
    /// at `seen_at_s` (s, the step clock). An empty list removes them all.
    ///
    /// At most 64. Raises ValueError for a key or value a scenario file would be refused for
    /// (the same message, prefixed `obstacles:`) or a non-finite `seen_at_s`; on an error the
    /// previous obstacles stay.
    #[pyo3(signature = (obstacles, seen_at_s=0.0))]
    fn set_obstacles(
        &self,
        py: Python<'_>,
        obstacles: &Bound<'_, PyAny>,
        seen_at_s: f64,
    ) -> PyResult<()> {
        let parsed = crate::scenario::obstacles_from_list(obstacles)?;
        self.with_inner(py, |inner| {
            inner
                .controller
                .set_obstacles(&parsed, seen_at_s)
                .map_err(|e| value_error(e.to_string()))
        })
    }

    /// The reference state (13,) at time `t` (s): the plant's start at `t = 0`, and what
    /// the position error is measured against.
    fn reference_state<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = finite_time(t)?;
        let s = self.with_inner(py, |inner| Ok(inner.controller.reference().state_at(t)))?;
        Ok(PyArray1::from_slice(py, &state_to_array(&s)))
    }

    /// The nominal control sequence (N, 4) the next step starts from.
    #[getter]
    fn nominal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let rows = self.with_inner(py, |inner| {
            Ok(inner
                .controller
                .nominal()
                .iter()
                .map(|u| u.iter().map(|&c| c as f64).collect::<Vec<f64>>())
                .collect::<Vec<_>>())
        })?;
        numpy::PyArray2::from_vec2(py, &rows).map_err(|e| type_error(e.to_string()))
    }

    /// Control steps taken so far.
    #[getter]
    fn iteration(&self, py: Python<'_>) -> PyResult<u64> {
        self.with_inner(py, |inner| Ok(inner.controller.iteration()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller(scenario='{}', backend='{}', samples={}, horizon={}, dt={})",
            self.scenario, self.backend, self.samples, self.horizon, self.dt
        )
    }
}
