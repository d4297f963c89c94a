//! Timing full controller steps per backend and sample count (`quadmppi bench`), and
//! flying one scenario at several sample counts (`quadmppi sweep`).

use crate::backend::{BackendError, RolloutBackend};
use crate::config::Scenario;
use crate::controller::{ControlError, Controller};
use crate::fleet::{Fleet, FleetError};
use crate::harness::sim::{fly, quantile, FlightSummary};
use serde::Serialize;
use std::collections::BTreeMap;

/// One backend at one K.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// `cpu` or `gpu`.
    pub backend: String,
    /// `lanes` or `scalar` for the CPU backend, `wgsl` for the GPU.
    pub path: String,
    /// Adapter (or CPU model).
    pub adapter: String,
    /// Device type.
    pub device_type: String,
    /// Samples K (per vehicle).
    pub samples: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Vehicles stepped together (1 for a single controller).
    pub vehicles: usize,
    /// For a fleet: true when each step ran every vehicle's rollouts as one job, false for
    /// the baseline of one batch per vehicle after another. True for a single controller.
    pub batched: bool,
    /// Timed steps.
    pub iters: u32,
    /// Median wall time of a controller step (ms).
    pub ms_per_iter_median: f64,
    /// 90th percentile (ms).
    pub ms_per_iter_p90: f64,
    /// 99th percentile (ms, nearest rank: the slowest step below 100 timed steps).
    pub ms_per_iter_p99: f64,
    /// Slowest timed step (ms).
    pub ms_per_iter_max: f64,
    /// Steps run before the timed ones ([`Warmup`]).
    pub warmup_steps: u32,
    /// The preset whose controller was stepped (`circle` unless asked otherwise).
    pub trajectory: String,
    /// B·K·N·passes / median step time: every rollout step of the step's passes
    /// (batches of K rollouts; 1 for the paper's presets, 2 for the precise ones).
    pub sample_steps_per_s: f64,
    /// Optimisation passes in the median timed step (`mppi.iterations`).
    pub passes_per_step: u32,
    /// Median device time of the compute pass (ms) from timestamp queries, beside the wall
    /// times above; absent where the backend or adapter cannot measure it.
    pub kernel_ms_median: Option<f64>,
    /// Median device time of each compute pass (ms) by stage name (`rollout`, `noise`,
    /// …), from timestamp queries; absent where the backend or adapter cannot measure it.
    pub pass_ms_median: Option<std::collections::BTreeMap<String, f64>>,
    /// Peak resident memory of this row (MiB): what the process held before any backend
    /// was made, plus what this row's backend holds, plus the most its steps added on top.
    /// Memory that other backends of the same run hold is not counted. Absent where the OS
    /// cannot reset or report the peak (see `quadmppi bench`).
    pub peak_rss_mib: Option<f64>,
}

/// One `/proc/self/status` field in MiB, where the OS reports it.
fn status_mib(field: &str) -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(field))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Peak resident set size of this process (MiB) since it started or since the last
/// [`reset_peak_rss`], where the OS reports it.
pub fn peak_rss_mib() -> Option<f64> {
    status_mib("VmHWM:")
}

/// Resident set size of this process now (MiB), where the OS reports it.
pub fn rss_mib() -> Option<f64> {
    status_mib("VmRSS:")
}

/// Resets the peak resident set size to the current one (Linux ≥ 4.0), so that the next
/// [`peak_rss_mib`] covers only what follows; false where that is not possible.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Attributes a process's resident memory to the backends of one `bench` run, so that
/// each row reports its own peak rather than the process's maximum so far.
///
/// Each backend is charged what the process grew by while it was made and while its rows
/// ran and kept memory (buffers a backend holds for the next K). A row's peak is the
/// memory from before any backend, plus its backend's charge, plus the most its steps
/// added on top.
#[derive(Debug)]
pub struct RssLedger {
    base: f64,
    held: Vec<f64>,
    row_start: f64,
}

impl RssLedger {
    /// Starts the ledger before any backend is made; `None` where the OS cannot report or
    /// reset the peak.
    pub fn start() -> Option<Self> {
        reset_peak_rss().then_some(())?;
        Some(Self {
            base: rss_mib()?,
            held: Vec::new(),
            row_start: 0.0,
        })
    }

    /// Charges a backend being made by `make` (the next backend index) with the memory it
    /// adds.
    pub fn made<T>(&mut self, make: impl FnOnce() -> T) -> T {
        let before = rss_mib().unwrap_or(self.base);
        let made = make();
        let after = rss_mib().unwrap_or(before);
        self.held.push((after - before).max(0.0));
        made
    }

    /// Call just before a row starts.
    pub fn row_starts(&mut self) {
        reset_peak_rss();
        self.row_start = rss_mib().unwrap_or(self.base);
    }

    /// Call just after a row of backend `index` (in the order they were made) ended;
    /// returns the row's peak (MiB).
    pub fn row_ended(&mut self, index: usize) -> f64 {
        let peak = peak_rss_mib().unwrap_or(self.row_start);
        let end = rss_mib().unwrap_or(self.row_start);
        let row = self.base + self.held[index] + (peak - self.row_start).max(0.0);
        self.held[index] = (self.held[index] + end - self.row_start).max(0.0);
        row
    }
}

/// What one bench row timed: the path's name, K, N, B and whether the fleet was batched.
struct RowShape<'a> {
    trajectory: crate::presets::Preset,
    path: &'a str,
    samples: usize,
    horizon: usize,
    vehicles: usize,
    batched: bool,
}

/// The row of a bench's timed steps.
fn bench_row(
    info: &crate::backend::BackendInfo,
    shape: RowShape<'_>,
    timed: TimedSteps,
) -> BenchRow {
    let TimedSteps {
        warmup_steps,
        wall_ms: mut times,
        kernel_ms: mut kernel,
        pass_ms,
        passes,
    } = timed;
    let median = quantile(&mut times, 0.5);
    BenchRow {
        backend: info.kind.name().to_string(),
        path: shape.path.to_string(),
        adapter: info.adapter.clone(),
        device_type: info.device_type.clone(),
        samples: shape.samples,
        horizon: shape.horizon,
        vehicles: shape.vehicles,
        batched: shape.batched,
        iters: times.len() as u32,
        ms_per_iter_median: median,
        ms_per_iter_p90: quantile(&mut times, 0.9),
        ms_per_iter_p99: quantile(&mut times, 0.99),
        ms_per_iter_max: quantile(&mut times, 1.0),
        warmup_steps,
        trajectory: shape.trajectory.name().to_string(),
        sample_steps_per_s: (shape.vehicles * shape.samples * shape.horizon) as f64 * passes as f64
            / (median * 1e-3),
        passes_per_step: passes,
        kernel_ms_median: (!kernel.is_empty()).then(|| quantile(&mut kernel, 0.5)),
        pass_ms_median: median_pass_ms(&pass_ms),
        // Only the caller knows what else the process holds; see `RssLedger`.
        peak_rss_mib: None,
    }
}

/// How long a bench runs steps before it times them: at least [`Warmup::MIN_STEPS`] steps
/// and [`Warmup::MIN_S`] of wall time, at most [`Warmup::MAX_STEPS`]. A controller's first
/// steps are slower than the rest (threads waking, buffers touched for the first time, the
/// clock ramping up), and a median over a few dozen steps would otherwise include them.
#[derive(Clone, Copy, Debug)]
pub struct Warmup {
    started: std::time::Instant,
    steps: u32,
}

impl Warmup {
    /// Fewest warm-up steps.
    pub const MIN_STEPS: u32 = 3;
    /// Least warm-up wall time (s).
    pub const MIN_S: f64 = 0.5;
    /// Most warm-up steps, whatever the time.
    pub const MAX_STEPS: u32 = 500;

    fn start() -> Self {
        Self {
            started: std::time::Instant::now(),
            steps: 0,
        }
    }

    /// True while the step about to run is still a warm-up step; counts it.
    fn warming(&mut self) -> bool {
        let warm = self.steps >= Self::MAX_STEPS
            || (self.steps >= Self::MIN_STEPS
                && self.started.elapsed().as_secs_f64() >= Self::MIN_S);
        if !warm {
            self.steps += 1;
        }
        !warm
    }
}

/// What one bench step measured: its wall time, the most MPPI passes a vehicle ran, and
/// the device's kernel and per-pass times where the backend measures them.
struct StepTiming {
    wall_ms: f64,
    passes: u32,
    kernel_ms: Option<f64>,
    pass_ms: Option<Vec<(&'static str, f64)>>,
}

/// The steps a bench timed, after its [`Warmup`].
struct TimedSteps {
    warmup_steps: u32,
    /// Each step's wall time (ms).
    wall_ms: Vec<f64>,
    /// Each step's device time (ms), where measured.
    kernel_ms: Vec<f64>,
    /// Each step's per-pass device times (stage name, ms), where measured.
    pass_ms: Vec<Vec<(&'static str, f64)>>,
    /// The most MPPI passes a timed step ran (at least 1).
    passes: u32,
}

/// Runs `step(t)` at t = 0, `dt`, 2·`dt`, … until `iters` steps after the [`Warmup`] are
/// timed; Ctrl-C stops it with `interrupted()`'s error.
fn time_steps<E>(
    iters: u32,
    dt: f64,
    interrupted: impl Fn() -> E,
    mut step: impl FnMut(f64) -> Result<StepTiming, E>,
) -> Result<TimedSteps, E> {
    let mut timed = TimedSteps {
        warmup_steps: 0,
        wall_ms: Vec::with_capacity(iters as usize),
        kernel_ms: Vec::with_capacity(iters as usize),
        pass_ms: Vec::with_capacity(iters as usize),
        passes: 1,
    };
    let mut warmup = Warmup::start();
    let mut i = 0usize;
    while timed.wall_ms.len() < iters as usize {
        if crate::harness::sim::interrupted() {
            return Err(interrupted());
        }
        let warming = warmup.warming();
        let t = i as f64 * dt;
        i += 1;
        let measured = step(t)?;
        if !warming {
            timed.wall_ms.push(measured.wall_ms);
            timed.passes = timed.passes.max(measured.passes);
            timed.kernel_ms.extend(measured.kernel_ms);
            timed.pass_ms.extend(measured.pass_ms);
        }
    }
    timed.warmup_steps = warmup.steps;
    Ok(timed)
}

/// Times `iters` controller steps (after the [`Warmup`]) of the circle scenario with
/// K = `samples`, N = `horizon` on `backend`, each from the reference state; hands the
/// backend back so the next K reuses its device.
pub fn time_controller_steps(
    backend: Box<dyn RolloutBackend>,
    path: &str,
    samples: usize,
    horizon: usize,
    iters: u32,
) -> Result<(BenchRow, Box<dyn RolloutBackend>), ControlError> {
    time_preset_steps(
        backend,
        crate::presets::Preset::Circle,
        path,
        samples,
        horizon,
        iters,
    )
}

/// [`time_controller_steps`] of any preset's controller (its cost, noise, λ and passes per
/// step; a precise preset's first, warm-started step falls in the warm-up) at K =
/// `samples`, N = `horizon`.
pub fn time_preset_steps(
    backend: Box<dyn RolloutBackend>,
    preset: crate::presets::Preset,
    path: &str,
    samples: usize,
    horizon: usize,
    iters: u32,
) -> Result<(BenchRow, Box<dyn RolloutBackend>), ControlError> {
    let mut scenario = preset.scenario();
    scenario.mppi.samples = samples;
    scenario.mppi.horizon = horizon;
    scenario.duration_s = (iters + Warmup::MAX_STEPS) as f64 * scenario.model.dt_s;
    let mut controller = Controller::new(&scenario, backend)?;
    // Timed steps run `mppi.iterations` passes (the warm start is in the warm-up).
    let timed = time_steps(
        iters,
        scenario.model.dt_s,
        || ControlError::Interrupted,
        |t| {
            let state = controller.reference().state_at(t);
            let t0 = std::time::Instant::now();
            let out = controller.step(&state, t)?;
            Ok(StepTiming {
                wall_ms: t0.elapsed().as_secs_f64() * 1e3,
                passes: out.stats.passes,
                kernel_ms: controller.last_kernel_ms(),
                pass_ms: controller.last_pass_ms(),
            })
        },
    )?;
    let info = controller.backend_info().clone();
    let backend = controller.into_backend();
    let shape = RowShape {
        trajectory: preset,
        path,
        samples,
        horizon,
        vehicles: 1,
        batched: true,
    };
    Ok((bench_row(&info, shape, timed), backend))
}

/// Times `iters` fleet steps (after the [`Warmup`]) of `vehicles` circle vehicles side
/// by side ([`crate::harness::fleet::fleet_scenarios`], 10 m apart) with K = `samples`
/// each, every vehicle from its reference state: batched into one job per step, or with
/// `batched = false` one batch per vehicle after another. Hands the backend back.
pub fn time_fleet_steps(
    backend: Box<dyn RolloutBackend>,
    path: &str,
    samples: usize,
    horizon: usize,
    iters: u32,
    vehicles: usize,
    batched: bool,
) -> Result<(BenchRow, Box<dyn RolloutBackend>), FleetError> {
    let mut base = crate::presets::Preset::Circle.scenario();
    base.mppi.samples = samples;
    base.mppi.horizon = horizon;
    base.duration_s = (iters + Warmup::MAX_STEPS) as f64 * base.model.dt_s;
    let scenarios = crate::harness::fleet::fleet_scenarios(&base, vehicles, 10.0, &[]);
    let mut fleet = Fleet::from_scenarios(&scenarios, backend)?;
    fleet.set_batched(batched);
    let idle = crate::controller::StepOutput {
        control: [0.0; 4],
        pid_thrust: 0.0,
        stats: Default::default(),
    };
    let mut out = vec![idle; vehicles];
    let mut states = Vec::with_capacity(vehicles);
    let mut timed = time_steps(
        iters,
        base.model.dt_s,
        || FleetError {
            vehicle: None,
            error: Box::new(ControlError::Interrupted),
        },
        |t| {
            states.clear();
            states.extend((0..vehicles).map(|b| fleet.reference(b).state_at(t)));
            let t0 = std::time::Instant::now();
            fleet.step(&states, t, &mut out)?;
            Ok(StepTiming {
                wall_ms: t0.elapsed().as_secs_f64() * 1e3,
                passes: out.iter().map(|o| o.stats.passes).fold(0, u32::max),
                kernel_ms: fleet.last_kernel_ms(),
                pass_ms: fleet.last_pass_ms(),
            })
        },
    )?;
    let info = fleet.backend_info().clone();
    let shape = RowShape {
        trajectory: crate::presets::Preset::Circle,
        path,
        samples,
        horizon,
        vehicles,
        batched,
    };
    // With one batch per vehicle the device times cover only the last vehicle's passes.
    if !batched {
        timed.kernel_ms.clear();
        timed.pass_ms.clear();
    }
    Ok((bench_row(&info, shape, timed), fleet.into_backend()))
}

/// Each stage's median time (ms) over the steps' per-pass times (stage name, ms); `None`
/// when none was measured.
pub fn median_pass_ms(steps: &[Vec<(&'static str, f64)>]) -> Option<BTreeMap<String, f64>> {
    let mut by_stage: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (name, ms) in steps.iter().flatten() {
        by_stage.entry(name.to_string()).or_default().push(*ms);
    }
    (!by_stage.is_empty()).then(|| {
        by_stage
            .into_iter()
            .map(|(name, mut v)| (name, quantile(&mut v, 0.5)))
            .collect()
    })
}

/// One K of a sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    /// Samples K.
    pub samples: usize,
    /// The flight's summary.
    #[serde(flatten)]
    pub flight: FlightSummary,
}

/// Flies `scenario` once per K in `samples` and seed in `seeds` (K-major) on backends from
/// `make_backend`; `progress` sees the flight's index and each step.
pub fn sweep(
    scenario: &Scenario,
    samples: &[usize],
    seeds: &[u64],
    mut make_backend: impl FnMut() -> Result<Box<dyn RolloutBackend>, BackendError>,
    mut progress: impl FnMut(usize, &crate::harness::sim::StepRecord),
) -> Result<Vec<SweepRow>, ControlError> {
    let mut rows = Vec::with_capacity(samples.len() * seeds.len());
    for &k in samples {
        for &seed in seeds {
            let mut s = scenario.clone();
            s.mppi.samples = k;
            s.mppi.seed = seed;
            let mut controller = Controller::new(&s, make_backend()?)?;
            let i = rows.len();
            let flight = fly(&s, &mut controller, |r| progress(i, r))?;
            rows.push(SweepRow { samples: k, flight });
        }
    }
    Ok(rows)
}

/// Median and range of one measure over a sweep's seeds at one K.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    /// Median over the seeds (the mean of the middle two for an even count).
    pub median: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl Spread {
    /// The spread of `values` (NaN entries, from flights under one loop, are ignored; all
    /// NaN gives NaN).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return Self {
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Self {
            median,
            min: v[0],
            max: v[n - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::median_pass_ms;

    #[test]
    fn each_stage_takes_its_median_over_the_steps() {
        let steps = vec![
            vec![("rollout", 1.0), ("combine", 0.5)],
            vec![("rollout", 3.0), ("combine", 0.5)],
            vec![("rollout", 2.0)],
        ];
        let medians = median_pass_ms(&steps).unwrap();
        assert_eq!(medians["rollout"], 2.0);
        assert_eq!(medians["combine"], 0.5);
        assert_eq!(medians.len(), 2);
        assert_eq!(median_pass_ms(&[]), None);
        assert_eq!(median_pass_ms(&[vec![]]), None);
    }
}
