//! quadmppi in a browser: one flight of a preset, stepped by the page (one control step per
//! call, awaited), on WebGPU, which runs the same WGSL kernels as the native GPU backend, or
//! on the CPU backend compiled to wasm (one thread). The page draws what it reads back: the
//! vehicle, the reference, the best rollouts and the error so far.

use std::cell::RefCell;
use std::rc::Rc;

use quadmppi::backend::cpu::CpuBackend;
use quadmppi::backend::gpu::{adapters, GpuBackend, GpuOptions};
use quadmppi::backend::{BackendError, RolloutBackend};
use quadmppi::config::Scenario;
use quadmppi::controller::Controller;
use quadmppi::presets::Preset;
use quadmppi::reference::{Reference, ReferenceSource};
use quadmppi::sim::Flight;
use wasm_bindgen::prelude::*;

/// The longest flight a page may ask for (s): an hour of steps is plenty to watch.
const MAX_DURATION_S: f64 = 3600.0;

/// One flight in progress, owned by the promise of the step that is running (its borrow is
/// the step's lock: a second step while one runs is refused).
struct Live {
    controller: Controller,
    /// `None` once the flight is finished.
    flight: Option<Flight>,
}

/// What the page reads between steps; written at the end of each step, never borrowed
/// across an await, so the getters work while a step runs.
#[derive(Default)]
struct View {
    /// Steps flown.
    step: usize,
    /// Σ position error² over the steps flown (m²).
    sum_sq_error_m2: f64,
    /// The vehicle and the reference after the last step (m).
    position_m: [f64; 3],
    reference_m: [f64; 3],
    /// The best rollouts of the last step that asked for them: each the vehicle's position
    /// then its position after each horizon step, x, y, z.
    best: Vec<f32>,
    /// The flight's summary (`quadmppi fly --json`'s keys) once it is over.
    summary: Option<String>,
}

/// The spacing of [`Session::path`]'s points (s).
const PATH_SPACING_S: f64 = 0.05;

/// A flight of a preset, on one backend, that the page steps.
#[wasm_bindgen]
pub struct Session {
    live: Rc<RefCell<Live>>,
    view: Rc<RefCell<View>>,
    /// The reference's positions over the flight, every [`PATH_SPACING_S`].
    path: Vec<f64>,
    backend: String,
    adapter: String,
    samples: u32,
    horizon: u32,
    dt_s: f64,
    steps: u32,
    trajectory: String,
}

/// A JavaScript error with `message`.
fn js_error(message: impl std::fmt::Display) -> JsValue {
    JsError::new(&message.to_string()).into()
}

/// Preset `name`; the error lists the presets.
fn preset(name: &str) -> Result<Preset, JsValue> {
    Preset::named(name).ok_or_else(|| {
        let names: Vec<&str> = Preset::EVERY.iter().map(|p| p.name()).collect();
        js_error(format!(
            "preset: no preset named {name:?}; one of {}",
            names.join(", ")
        ))
    })
}

/// `duration_s`, or the error saying why a page may not fly it.
fn duration(duration_s: f64) -> Result<f64, JsValue> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_DURATION_S {
        Ok(duration_s)
    } else {
        Err(js_error(format!(
            "duration: {duration_s} s is not in (0, {MAX_DURATION_S}]"
        )))
    }
}

/// The scenario of preset `name` with the page's choices; the errors name what is wrong.
fn scenario(
    name: &str,
    samples: u32,
    wind_m_s: f64,
    seed: u32,
    duration_s: f64,
) -> Result<Scenario, JsValue> {
    let preset = preset(name)?;
    if !(wind_m_s.is_finite() && (0.0..=30.0).contains(&wind_m_s)) {
        return Err(js_error(format!("wind: {wind_m_s} m/s is not in [0, 30]")));
    }
    let mut s = preset.scenario();
    s.mppi.samples = samples as usize;
    s.mppi.seed = u64::from(seed);
    s.disturbance.wind_m_s = wind_m_s;
    s.duration_s = duration(duration_s)?;
    s.validate().map_err(js_error)?;
    Ok(s)
}

/// `reference`'s positions from 0 to `end_s`, every [`PATH_SPACING_S`] (x, y, z, m).
fn path_of(reference: &dyn ReferenceSource, end_s: f64) -> Vec<f64> {
    (0..=(end_s / PATH_SPACING_S).ceil() as usize)
        .flat_map(|i| {
            let p = reference.state_at((i as f64 * PATH_SPACING_S).min(end_s)).p;
            [p.x, p.y, p.z]
        })
        .collect()
}

/// Tells the page which part of a start it now awaits (see [`Session::start`]). A throwing
/// callback is the page's bug, not the flight's: the start goes on.
fn report_phase(on_phase: &Option<js_sys::Function>, phase: &str) {
    if let Some(f) = on_phase {
        let _ = f.call1(&JsValue::NULL, &JsValue::from_str(phase));
    }
}

/// The best WebGPU backend, reporting `adapter` while the browser finds the adapter and
/// `pipelines` while it opens the device and compiles the kernels: the two waits a slow
/// or absent GPU makes long. (`GpuBackend::new_best_async` in two halves.)
async fn webgpu_backend(on_phase: &Option<js_sys::Function>) -> Result<GpuBackend, BackendError> {
    report_phase(on_phase, "adapter");
    let instance = adapters::instance();
    let mut found = adapters::enumerate_async(&instance).await;
    // Chromium's software WebGPU has answered a request with no adapter while the machine
    // was loaded (a benchmark's first backend, right after the page's own request), and
    // with one the next time: ask once more before calling WebGPU absent.
    if found.is_empty() {
        found = adapters::enumerate_async(&instance).await;
    }
    let (index, why) = adapters::explain_choice(&found, false);
    let adapter = index
        .and_then(|i| found.into_iter().nth(i))
        .ok_or_else(|| BackendError::Unavailable(format!("no GPU backend: {why}")))?;
    report_phase(on_phase, "pipelines");
    GpuBackend::new_async(adapter, GpuOptions::default()).await
}

/// The reference path of a preset, for the page to draw before it flies.
#[wasm_bindgen]
pub struct PresetPath {
    path: Vec<f64>,
    trajectory: String,
}

#[wasm_bindgen]
impl PresetPath {
    /// The path that a flight of preset `preset` for `duration_s` seconds tracks: the
    /// points [`Session::path`] gives, without a backend. Throws on a bad preset or
    /// duration, with the message [`Session::start`] would give.
    #[wasm_bindgen(constructor)]
    pub fn new(preset: String, duration_s: f64) -> Result<PresetPath, JsValue> {
        let mut s = self::preset(&preset)?.scenario();
        s.duration_s = duration(duration_s)?;
        let dt = s.model.dt_s;
        // The reference `Controller::new` builds for the flight.
        let reference = Reference::for_flight(
            &s.reference,
            s.duration_s,
            dt,
            s.mppi.look_ahead_periods(dt),
        );
        Ok(PresetPath {
            path: path_of(&reference, s.steps() as f64 * dt),
            trajectory: reference.name(),
        })
    }

    /// The reference's positions over the flight, every 0.05 s (x, y, z, m).
    pub fn path(&self) -> Vec<f64> {
        self.path.clone()
    }

    /// The trajectory's name, as [`Session::trajectory`] gives it.
    #[wasm_bindgen(getter)]
    pub fn trajectory(&self) -> String {
        self.trajectory.clone()
    }
}

#[wasm_bindgen]
impl Session {
    /// Starts a flight of preset `preset` (`circle`, `precise-circle`, …) with `samples`
    /// rollouts, on `backend` (`webgpu` or `cpu`), in a steady wind of `wind_m_s`, noise
    /// seed `seed`, for `duration_s` seconds. Rejects with a message naming the bad input,
    /// or saying why WebGPU is unavailable. `on_phase`, if given, is called with what the
    /// start awaits next on WebGPU: `"adapter"`, then `"pipelines"` (the device and the
    /// kernels' compilation).
    pub async fn start(
        preset: String,
        samples: u32,
        backend: String,
        wind_m_s: f64,
        seed: u32,
        duration_s: f64,
        on_phase: Option<js_sys::Function>,
    ) -> Result<Session, JsValue> {
        let s = scenario(&preset, samples, wind_m_s, seed, duration_s)?;
        let rollouts: Box<dyn RolloutBackend> = match backend.as_str() {
            "webgpu" => Box::new(
                webgpu_backend(&on_phase)
                    .await
                    .map_err(|e| js_error(format!("webgpu: {e}")))?,
            ),
            "cpu" => Box::new(CpuBackend::new()),
            other => return Err(js_error(format!("backend: {other:?} is not webgpu or cpu"))),
        };
        let controller = Controller::new(&s, rollouts).map_err(js_error)?;
        let start = controller.reference().state_at(0.0);
        let flight = Flight::new(&s, start);
        let info = controller.backend_info();
        let steps = flight.steps;
        let end_s = steps as f64 * s.model.dt_s;
        let reference = controller.reference();
        let path = path_of(reference, end_s);
        let session = Session {
            backend: backend.clone(),
            adapter: if backend == "cpu" {
                // The CPU backend names the CPU; a page can only say what it runs as.
                "WebAssembly (one thread, SIMD128)".to_string()
            } else {
                info.adapter.clone()
            },
            samples,
            horizon: s.mppi.horizon as u32,
            dt_s: s.model.dt_s,
            steps: steps as u32,
            trajectory: reference.name(),
            path,
            view: Rc::new(RefCell::new(View {
                position_m: [start.p.x, start.p.y, start.p.z],
                reference_m: [start.p.x, start.p.y, start.p.z],
                ..View::default()
            })),
            live: Rc::new(RefCell::new(Live {
                controller,
                flight: Some(flight),
            })),
        };
        Ok(session)
    }

    /// Flies one control step, keeping the `best` lowest-cost rollouts for
    /// [`Session::best_rollouts`] (0: none, no extra work). Resolves to true while the
    /// flight goes on, false once it is over (its summary is then ready). `wall_time_s` is
    /// the page's measure of the flight so far, for the summary.
    #[allow(clippy::await_holding_refcell_ref)] // The borrow is the step's lock (see `Live`).
    pub fn step(&self, best: u32, wall_time_s: f64) -> js_sys::Promise {
        let (live, view) = (self.live.clone(), self.view.clone());
        wasm_bindgen_futures::future_to_promise(async move {
            let mut guard = live
                .try_borrow_mut()
                .map_err(|_| js_error("step: the previous step is still running"))?;
            let live = &mut *guard;
            let Some(flight) = live.flight.as_mut() else {
                return Ok(JsValue::FALSE);
            };
            let i = view.borrow().step;
            live.controller.record_batches(best > 0);
            let measured = flight.measure();
            let out = live
                .controller
                .step_async(&measured, i as f64 * flight.dt)
                .await
                .map_err(js_error)?;
            let mut rollouts = Vec::new();
            if best > 0 {
                if let Some(snap) = live
                    .controller
                    .snapshot_async(best as usize)
                    .await
                    .map_err(js_error)?
                {
                    let p = measured.p.cast::<f32>();
                    for trace in &snap.best {
                        rollouts.extend([p.x, p.y, p.z]);
                        rollouts.extend(trace.positions.iter().flatten());
                    }
                }
            }
            // The step's wall time is the page's to measure; 0 here.
            let record = flight.advance(i, &out, 0.0, live.controller.reference());
            let over = flight.diverged || i + 1 >= flight.steps;
            let summary = if over {
                let flight = live.flight.take().expect("the flight is in progress");
                let summary = flight.finish(
                    live.controller.reference().name(),
                    live.controller.backend_info(),
                    wall_time_s,
                );
                Some(serde_json::to_string(&summary).map_err(js_error)?)
            } else {
                None
            };
            let mut v = view.borrow_mut();
            v.step = i + 1;
            v.sum_sq_error_m2 += record.position_error_m * record.position_error_m;
            v.position_m = [record.state.p.x, record.state.p.y, record.state.p.z];
            v.reference_m = [
                record.reference.p.x,
                record.reference.p.y,
                record.reference.p.z,
            ];
            if best > 0 {
                v.best = rollouts;
            }
            v.summary = summary;
            Ok(JsValue::from_bool(!over))
        })
    }

    /// The flight's summary as JSON (the keys of `quadmppi fly --json`), once it is over;
    /// `undefined` before.
    pub fn summary(&self) -> Option<String> {
        self.view.borrow().summary.clone()
    }

    /// Time flown (s).
    #[wasm_bindgen(getter)]
    pub fn t_s(&self) -> f64 {
        self.view.borrow().step as f64 * self.dt_s
    }

    /// Steps flown.
    #[wasm_bindgen(getter)]
    pub fn step_index(&self) -> u32 {
        self.view.borrow().step as u32
    }

    /// Steps the flight has in all.
    #[wasm_bindgen(getter)]
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// RMS position error over the steps flown (m).
    #[wasm_bindgen(getter)]
    pub fn rms_m(&self) -> f64 {
        let v = self.view.borrow();
        (v.sum_sq_error_m2 / v.step.max(1) as f64).sqrt()
    }

    /// The vehicle's position (m): x, y, z.
    pub fn position(&self) -> Vec<f64> {
        self.view.borrow().position_m.to_vec()
    }

    /// The reference's position now (m): x, y, z.
    pub fn reference_position(&self) -> Vec<f64> {
        self.view.borrow().reference_m.to_vec()
    }

    /// The best rollouts of the last step that asked for them, best first: each
    /// `horizon + 1` points of x, y, z (m), the first the vehicle's position.
    pub fn best_rollouts(&self) -> Vec<f32> {
        self.view.borrow().best.clone()
    }

    /// The reference's positions over the flight, every 0.05 s (x, y, z, m).
    pub fn path(&self) -> Vec<f64> {
        self.path.clone()
    }

    /// `webgpu` or `cpu`.
    #[wasm_bindgen(getter)]
    pub fn backend(&self) -> String {
        self.backend.clone()
    }

    /// The adapter (WebGPU's name for the browser's GPU) or the CPU backend's target.
    #[wasm_bindgen(getter)]
    pub fn adapter(&self) -> String {
        self.adapter.clone()
    }

    /// Rollouts per step, K.
    #[wasm_bindgen(getter)]
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// Horizon steps, N.
    #[wasm_bindgen(getter)]
    pub fn horizon(&self) -> u32 {
        self.horizon
    }

    /// The trajectory's name.
    #[wasm_bindgen(getter)]
    pub fn trajectory(&self) -> String {
        self.trajectory.clone()
    }
}
