//! Rollout backends: where one batch of K rollouts is evaluated and reduced to an update.
//!
//! A backend receives the current state, the nominal sequence, the reference slice and the
//! packed parameters, runs every rollout, turns the costs into weights
//! (`kernels::reduce::softmax_weights` or its WGSL twin) and returns the weighted noise
//! sum `Σ_k w_k δu_k` per horizon step together with the weighting's statistics. The
//! controller owns the nominal sequence and applies the update.

pub mod cpu;
#[cfg(feature = "gpu")]
pub mod gpu;
mod plan;

pub use plan::BatchPlan;

/// Which backend to use is configuration (`crate::config::BackendChoice`); re-exported here.
pub use crate::config::BackendChoice;
use crate::kernels::cost::CostParams;
use crate::kernels::dynamics::DynamicsParams;
use crate::kernels::reduce::{WeightStats, Weighting};
use crate::kernels::rollout::RolloutParams;
use crate::state::{ControlF32, StateF32};
use serde::{Deserialize, Serialize};

/// Everything one batch of rollouts reads.
#[derive(Clone, Debug)]
pub struct RolloutBatch<'a> {
    /// The state the rollouts start from.
    pub state: &'a StateF32,
    /// The nominal control sequence, one per horizon step (N).
    pub nominal: &'a [ControlF32],
    /// The reference slice, N + 1 samples: the current time, then each knot's end.
    pub reference: &'a [StateF32],
    /// The horizon's N steps: their lengths, times, weights and noise correlation.
    pub knots: std::sync::Arc<[crate::kernels::schedule::Knot]>,
    /// Obstacles at the current time (`cost.obstacle_count` of them are used).
    pub obstacles: &'a [crate::kernels::obstacles::Obstacle],
    /// Sample count, horizon, seed, iteration, noise σ, previous thrust.
    pub rollout: RolloutParams,
    /// The model.
    pub dynamics: DynamicsParams,
    /// The cost.
    pub cost: CostParams,
    /// How costs become weights.
    pub weighting: Weighting,
    /// Temperature λ (unused when `ess_target` is positive).
    pub lambda: f32,
    /// When positive, `lambda = "auto"`: the temperature is found from this batch's costs
    /// so the weights' effective sample size is this many samples (the weighting is then
    /// plain). 0 uses the fixed `lambda`.
    pub ess_target: f32,
    /// The disturbance acceleration (m/s², world frame) the rollouts add to the model's v̇:
    /// the disturbance observer's estimate (`crate::observer`), zero without one. Each
    /// vehicle of a fleet has its own.
    pub disturbance_m_s2: [f32; 3],
}

impl RolloutBatch<'_> {
    /// This batch with the rollouts' disturbance acceleration `a` (m/s², world frame).
    pub fn with_disturbance(self, a: [f32; 3]) -> Self {
        Self {
            disturbance_m_s2: a,
            ..self
        }
    }

    /// The costs of samples `first .. first + F::WIDTH`, one per lane, with each step's
    /// `knots` ([`crate::kernels::rollout::rollout_samples`] over this batch); `record`
    /// sees each step's noise δu.
    #[inline(always)]
    pub fn rollout_costs<F: crate::kernels::lanes::Lanes>(
        &self,
        first: u32,
        knots: &[crate::kernels::schedule::Knot],
        record: impl FnMut(usize, &[F; 4]),
    ) -> F {
        crate::kernels::rollout::rollout_samples::<F>(
            first,
            self.state,
            self.nominal,
            self.reference,
            self.obstacles,
            &self.disturbance_m_s2,
            &self.rollout,
            &self.dynamics,
            &self.cost,
            knots,
            record,
            |_, _| {},
        )
    }

    /// This batch with the motors' thrust `thrust` (N) at its state, where each rollout's
    /// lagging thrust starts (`model.thrust_time_constant_s`).
    pub fn with_motor_thrust(mut self, thrust: f32) -> Self {
        self.rollout.motor_thrust = thrust;
        self
    }

    /// Checks that the slices hold what the horizon needs and `update` can take it, and
    /// that the disturbance is finite.
    pub fn check_lengths(&self, update_len: usize) -> Result<(), BackendError> {
        let n = self.rollout.horizon as usize;
        if self.disturbance_m_s2.iter().any(|a| !a.is_finite()) {
            return Err(BackendError::InvalidInput {
                field: "disturbance_m_s2",
                reason: format!("must be finite (got {:?})", self.disturbance_m_s2),
            });
        }
        let max_obstacles = crate::kernels::obstacles::MAX_OBSTACLES;
        if self.obstacles.len() > max_obstacles {
            return Err(BackendError::TooLarge {
                what: "obstacles",
                limit: max_obstacles as u64,
                reason: format!(
                    "batch holds {} obstacles, at most {max_obstacles}",
                    self.obstacles.len()
                ),
            });
        }
        if self.obstacles.len() < self.cost.obstacle_count as usize {
            return Err(BackendError::InvalidInput {
                field: "obstacles",
                reason: format!(
                    "batch counts {} obstacles but holds {}",
                    self.cost.obstacle_count,
                    self.obstacles.len()
                ),
            });
        }
        let max_horizon = crate::kernels::MAX_HORIZON;
        if n > max_horizon {
            return Err(BackendError::TooLarge {
                what: "mppi.horizon",
                limit: max_horizon as u64,
                reason: format!("a horizon of {n} steps is more than {max_horizon}"),
            });
        }
        if self.nominal.len() < n
            || self.reference.len() < n + 1
            || self.knots.len() < n
            || update_len < n
        {
            return Err(BackendError::InvalidInput {
                field: "batch",
                reason: format!(
                    "a horizon of {n} needs {n} nominal controls, {} reference samples, {n} knots and an update of {n} (got {}, {}, {} and {update_len})",
                    n + 1,
                    self.nominal.len(),
                    self.reference.len(),
                    self.knots.len()
                ),
            });
        }
        Ok(())
    }
}

/// Checks that a fleet's batches can run as one: at least one vehicle, the same sample
/// count, horizon, model, cost, knots, weighting and temperature settings for every vehicle (each
/// keeps its own state, disturbance, nominal, reference, obstacles, seed stream and previous
/// control),
/// each batch's lengths as [`RolloutBatch::check_lengths`] asks, and outputs of B·N
/// updates and B statistics.
pub fn check_fleet(
    batches: &[RolloutBatch<'_>],
    updates_len: usize,
    stats_len: usize,
) -> Result<(), BackendError> {
    let Some(first) = batches.first() else {
        return Err(BackendError::InvalidInput {
            field: "fleet",
            reason: "a fleet needs at least one vehicle".to_string(),
        });
    };
    let n = first.rollout.horizon as usize;
    let b = batches.len();
    if updates_len != b * n || stats_len != b {
        return Err(BackendError::InvalidInput {
            field: "fleet",
            reason: format!(
                "a fleet of {b} vehicles at horizon {n} needs {} updates and {b} statistics (got {updates_len} and {stats_len})",
                b * n
            ),
        });
    }
    for (v, batch) in batches.iter().enumerate() {
        batch.check_lengths(n)?;
        let same = batch.rollout.samples == first.rollout.samples
            && batch.rollout.horizon == first.rollout.horizon
            && bytemuck::bytes_of(&batch.dynamics) == bytemuck::bytes_of(&first.dynamics)
            && bytemuck::bytes_of(&batch.cost) == bytemuck::bytes_of(&first.cost)
            && bytemuck::cast_slice::<_, u8>(&batch.knots[..n])
                == bytemuck::cast_slice::<_, u8>(&first.knots[..n])
            && batch.weighting == first.weighting
            && batch.lambda.to_bits() == first.lambda.to_bits()
            && batch.ess_target.to_bits() == first.ess_target.to_bits();
        if !same {
            return Err(BackendError::InvalidInput {
                field: "fleet",
                reason: format!(
                    "vehicle {v} of the fleet differs from vehicle 0 in its sample count, horizon, model, cost, step schedule or weighting; a fleet shares them"
                ),
            });
        }
    }
    Ok(())
}

/// A fleet's batches run one after another through [`RolloutBackend::run_batch`], as
/// separate controllers on one backend would run them: the default of
/// [`RolloutBackend::run_fleet`] and the baseline a batched fleet is measured against.
pub fn run_one_by_one<B: RolloutBackend + ?Sized>(
    backend: &mut B,
    batches: &[RolloutBatch<'_>],
    updates: &mut [ControlF32],
    stats: &mut [WeightStats],
) -> Result<(), BackendError> {
    check_fleet(batches, updates.len(), stats.len())?;
    let n = batches[0].rollout.horizon as usize;
    for ((batch, update), s) in batches.iter().zip(updates.chunks_mut(n)).zip(stats) {
        *s = backend.run_batch(batch, update)?;
    }
    Ok(())
}

/// One batch run as the fleet of one by `run_fleet_body` (a backend's own fleet runner,
/// called with checked lengths): the `run_batch` of a backend whose fleet path is its
/// only path.
pub fn run_as_fleet_of_one(
    batch: &RolloutBatch<'_>,
    update: &mut [ControlF32],
    run_fleet_body: impl FnOnce(
        &[RolloutBatch<'_>],
        &mut [ControlF32],
        &mut [WeightStats],
    ) -> Result<(), BackendError>,
) -> Result<WeightStats, BackendError> {
    let update = fleet_of_one_update(batch, update)?;
    let mut stats = [WeightStats::default()];
    run_fleet_body(std::slice::from_ref(batch), update, &mut stats)?;
    Ok(stats[0])
}

/// The part of `update` that `batch`, run as a fleet of one, writes (its N controls), once
/// the lengths are checked; for a backend whose fleet of one cannot go through
/// [`run_as_fleet_of_one`]'s closure (an awaited one).
pub fn fleet_of_one_update<'u>(
    batch: &RolloutBatch<'_>,
    update: &'u mut [ControlF32],
) -> Result<&'u mut [ControlF32], BackendError> {
    batch.check_lengths(update.len())?;
    Ok(&mut update[..batch.rollout.horizon as usize])
}

/// Checks that a costs buffer of `got` matches the last batch's `samples`.
pub fn check_costs_len(samples: usize, got: usize) -> Result<(), BackendError> {
    if samples == got {
        Ok(())
    } else {
        Err(BackendError::InvalidInput {
            field: "costs",
            reason: format!("last batch had {samples} samples, buffer holds {got}"),
        })
    }
}

/// Which kind of backend ran a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The native CPU backend.
    Cpu,
    /// The WGSL backend on a wgpu adapter.
    Gpu,
}

impl BackendKind {
    /// `cpu` or `gpu`.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
        }
    }
}

/// What a backend runs on, for reports.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct BackendInfo {
    /// CPU or GPU.
    pub kind: BackendKind,
    /// The adapter's name (the CPU's model for the CPU backend).
    pub adapter: String,
    /// The adapter's device type (`Cpu` for the native backend).
    pub device_type: String,
}

/// A failure the caller cannot foresee: no adapter, a lost device, a failed map.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BackendError {
    /// The requested backend does not exist in this build or on this machine.
    #[error("{0}")]
    Unavailable(String),
    /// A batch or fleet call whose inputs do not fit together (slice lengths, counts, a
    /// fleet's shared settings): a mistake of the code that built the call.
    #[error("{reason}")]
    InvalidInput {
        /// The input at fault: `batch`, `obstacles`, `fleet`, `states`, `costs`.
        field: &'static str,
        /// What is wrong with it, with the values given.
        reason: String,
    },
    /// The batch does not fit the backend: it asks more than `limit` of what the
    /// configuration key `what` sets (`mppi.samples`, `mppi.horizon`, `obstacles`,
    /// `vehicles`).
    #[error("{reason}")]
    TooLarge {
        /// The configuration key whose value is too large.
        what: &'static str,
        /// The most the backend holds, in the unit `reason` gives (a count or bytes).
        limit: u64,
        /// The whole story: what was asked, of what, and the limit.
        reason: String,
    },
    /// The device reported an error.
    #[error("GPU error: {0}")]
    Device(String),
}

/// What [`RolloutBackend::run_batch_async`] returns: the batch's statistics, once its
/// update is written.
pub type BatchFuture<'a> =
    std::pin::Pin<Box<dyn std::future::Future<Output = Result<WeightStats, BackendError>> + 'a>>;

/// What [`RolloutBackend::last_costs_async`] returns, once the costs are copied.
pub type CostsFuture<'a> =
    std::pin::Pin<Box<dyn std::future::Future<Output = Result<(), BackendError>> + 'a>>;

/// One batch of rollouts, reduced to the control update.
pub trait RolloutBackend: Send {
    /// What this backend runs on.
    fn info(&self) -> &BackendInfo;

    /// Runs `batch`, writes `Σ_k w_k δu_k` for each horizon step into `update`
    /// (length N) and returns the weighting's statistics. When every sample is non-finite,
    /// `update` is zeroed and the statistics say so.
    fn run_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        update: &mut [ControlF32],
    ) -> Result<WeightStats, BackendError>;

    /// [`Self::run_batch`] as a future, for a platform whose GPU cannot be waited on (a
    /// browser: its buffers map only while the page's event loop runs); the same results.
    /// The default runs `run_batch`, which suits a backend that never waits (the CPU's);
    /// the GPU backend awaits its readback.
    fn run_batch_async<'a>(
        &'a mut self,
        batch: &'a RolloutBatch<'a>,
        update: &'a mut [ControlF32],
    ) -> BatchFuture<'a> {
        Box::pin(std::future::ready(self.run_batch(batch, update)))
    }

    /// Runs one batch per vehicle of a fleet (see [`check_fleet`] for what they share),
    /// writing vehicle b's `Σ_k w_k δu_k` into `updates[b·N .. (b+1)·N]` and its statistics
    /// into `stats[b]`. Vehicle b's results equal `run_batch` of its batch alone.
    ///
    /// The default runs the batches one after another; backends override it to run the
    /// whole fleet as one job (one submission on the GPU, one pool job per vehicle on the CPU).
    fn run_fleet(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        run_one_by_one(self, batches, updates, stats)
    }

    /// Copies the costs of the last batch into `out` (length K); for tests and diagnostics.
    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError>;

    /// [`Self::last_costs`] as a future, for a browser (see [`Self::run_batch_async`]).
    fn last_costs_async<'a>(&'a mut self, out: &'a mut [f32]) -> CostsFuture<'a> {
        Box::pin(std::future::ready(self.last_costs(out)))
    }

    /// Device time of the last batch's (or fleet's) compute passes (ms), from timestamp
    /// queries, where the backend and adapter have them.
    fn last_kernel_ms(&self) -> Option<f64> {
        None
    }

    /// Device time of each compute pass of the last batch (or fleet), in order, as
    /// (stage name, ms), where the backend and adapter measure it (timestamp queries on the
    /// GPU); `None` elsewhere. The names are the stages of `shaders/reduce.wgsl`
    /// (`rollout`, `range`, `noise`, `combine`, ...).
    fn last_pass_ms(&self) -> Option<Vec<(&'static str, f64)>> {
        None
    }
}

/// Builds the backend `choice` asks for; `auto` warns on stderr when it falls back.
pub fn create_backend(choice: BackendChoice) -> Result<Box<dyn RolloutBackend>, BackendError> {
    select_backend(choice, |w| eprintln!("warning: {w}"))
}

/// Builds the backend `choice` asks for, passing any fallback warning to `warn`.
///
/// `auto` takes the best hardware GPU and otherwise the CPU backend, which also replaces a
/// GPU that fails to start (with a warning). `gpu` takes the best adapter of any type,
/// software included, and is an error when there is none.
pub fn select_backend(
    choice: BackendChoice,
    mut warn: impl FnMut(&str),
) -> Result<Box<dyn RolloutBackend>, BackendError> {
    match choice {
        BackendChoice::Cpu => Ok(Box::new(cpu::CpuBackend::new())),
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Gpu => Err(BackendError::Unavailable(
            "this build has no GPU backend (built without the `gpu` feature)".to_string(),
        )),
        // Without a GPU backend in the build, `auto` has one choice.
        #[cfg(not(feature = "gpu"))]
        BackendChoice::Auto => {
            let _ = &mut warn;
            Ok(Box::new(cpu::CpuBackend::new()))
        }
        #[cfg(feature = "gpu")]
        BackendChoice::Gpu => Ok(Box::new(gpu::GpuBackend::new_best(
            gpu::GpuOptions::default(),
        )?)),
        #[cfg(feature = "gpu")]
        BackendChoice::Auto => {
            let instance = gpu::adapters::instance();
            let found = gpu::adapters::enumerate(&instance);
            let (index, _) = gpu::adapters::explain_choice(&found, true);
            let Some(i) = index else {
                return Ok(Box::new(cpu::CpuBackend::new()));
            };
            let adapter = found.into_iter().nth(i).expect("index from the list");
            let name = adapter.get_info().name;
            match gpu::GpuBackend::new(adapter, gpu::GpuOptions::default()) {
                Ok(b) => Ok(Box::new(b)),
                Err(e) => {
                    warn(&format!(
                        "GPU {name} failed to start ({}); using the CPU backend",
                        e.to_string().lines().next().unwrap_or("")
                    ));
                    Ok(Box::new(cpu::CpuBackend::new()))
                }
            }
        }
    }
}
