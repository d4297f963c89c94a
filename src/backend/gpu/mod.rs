//! The WGSL backend: rollouts and reduction as wgpu compute passes.
//!
//! Built once per backend: adapter, device, pipelines, bind-group layout. Buffers are
//! sized for the largest fleet (B vehicles of K samples at horizon N) seen and regrown only
//! when a call exceeds them. One control step of a fleet is three small uploads, one
//! submission and one readback of `B·(8 + 4N)` floats, whatever B: every pass covers all
//! vehicles at once (workgroup_id.z is the vehicle), and the reduction is segmented per
//! vehicle on the device. A single batch is the fleet of one.
//!
//! The passes per step (see `shaders/reduce.wgsl`): three for the plain weighting with a
//! fixed λ (rollouts; weighted noise with each block's weights relative to its own smallest
//! cost; combine, rescaling the blocks to the common minimum), four for the normalised
//! weighting (rollouts, range, weighted noise, combine) and eight with the adaptive
//! temperature (its search between range and noise). Device memory is O(B·K): costs, plus
//! per-workgroup block records; the noise is regenerated from its counters instead of
//! stored, four samples per invocation.

pub mod adapters;
mod batch;
mod probes;
mod readback;
pub mod shaders;

use super::{BackendError, BackendInfo, BackendKind, RolloutBackend, RolloutBatch};
use crate::kernels::batch::{
    input_len, input_obstacle_offset, input_reference_offset, partials_len, result_len,
    BatchParams, ReduceParams, INPUT_DISTURBANCE_OFFSET, INPUT_NOMINAL_OFFSET, NOISE_SAMPLES,
    RESULT_TEMPERATURE_OFFSET, RESULT_UPDATE_OFFSET, TEMPERATURE_CHUNK,
};
use crate::kernels::reduce::{WeightStats, Weighting};
use crate::kernels::rollout::RolloutParams;
use crate::state::{ControlF32, NX};
use std::sync::{Arc, Mutex};

/// Largest workgroup the shaders' scratch arrays hold (`MAX_WG` in batch.wgsl).
pub const MAX_WORKGROUP_SIZE: u32 = 256;
/// Default invocations per workgroup.
pub const DEFAULT_WORKGROUP_SIZE: u32 = 256;

/// Settings of the GPU backend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuOptions {
    /// Invocations per workgroup: a power of two, at most 256 and the adapter's limit.
    /// Default 256.
    pub workgroup_size: u32,
    /// Reduce the weighted noise and the combine's sums within subgroups
    /// (`wgpu::Features::SUBGROUP`) where the adapter has them; `false` forces the
    /// shared-memory path everywhere. (The rollout pass's one range reduction always uses
    /// shared memory: on lavapipe a rollout shader with subgroup operations runs slower.)
    /// Default `true`.
    pub subgroups: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        Self {
            workgroup_size: DEFAULT_WORKGROUP_SIZE,
            subgroups: true,
        }
    }
}

struct Pipelines {
    rollout: wgpu::ComputePipeline,
    range: wgpu::ComputePipeline,
    temperature_partial: wgpu::ComputePipeline,
    temperature_bracket: wgpu::ComputePipeline,
    temperature_refine: wgpu::ComputePipeline,
    temperature_final: wgpu::ComputePipeline,
    noise: wgpu::ComputePipeline,
    combine: wgpu::ComputePipeline,
}

/// How much one call asks of the device: B vehicles of K samples each at horizon N, with
/// the same number of obstacles each.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FleetShape {
    /// Vehicles B (1 for a single batch).
    pub vehicles: usize,
    /// Samples K per vehicle.
    pub samples: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Obstacles per vehicle (`cost.obstacle_count`).
    pub obstacles: usize,
}

impl FleetShape {
    /// The shape of the fleet `batches` (vehicle 0's settings, which all share).
    pub fn of(batches: &[RolloutBatch<'_>]) -> Self {
        let first = &batches[0];
        Self {
            vehicles: batches.len(),
            samples: first.rollout.samples as usize,
            horizon: first.rollout.horizon as usize,
            obstacles: first.cost.obstacle_count as usize,
        }
    }

    fn holds(&self, other: &Self) -> bool {
        self.vehicles >= other.vehicles
            && self.samples >= other.samples
            && self.horizon >= other.horizon
            && self.obstacles >= other.obstacles
    }

    fn max(&self, other: &Self) -> Self {
        Self {
            vehicles: self.vehicles.max(other.vehicles),
            samples: self.samples.max(other.samples),
            horizon: self.horizon.max(other.horizon),
            obstacles: self.obstacles.max(other.obstacles),
        }
    }
}

/// Buffers for up to `shape`.
struct Buffers {
    shape: FleetShape,
    params: wgpu::Buffer,
    inputs: wgpu::Buffer,
    rollouts: wgpu::Buffer,
    costs: wgpu::Buffer,
    result: wgpu::Buffer,
    result_staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// Most compute passes of one step (the adaptive temperature's eight).
const MAX_STAGES: usize = 8;

/// Errors the device reports asynchronously, collected instead of panicking.
#[derive(Default)]
struct ErrorSink {
    first: Option<String>,
}

/// The WGSL rollout backend on one wgpu adapter.
pub struct GpuBackend {
    info: BackendInfo,
    report: adapters::AdapterReport,
    device: wgpu::Device,
    queue: wgpu::Queue,
    limits: wgpu::Limits,
    workgroup_size: u32,
    layout: wgpu::BindGroupLayout,
    pipelines: Pipelines,
    /// The parity probes' pipelines, built the first time a test runs a probe.
    probes: Option<probes::ProbePipelines>,
    subgroups: bool,
    buffers: Option<Buffers>,
    errors: Arc<Mutex<ErrorSink>>,
    inputs_scratch: Vec<f32>,
    rollouts_scratch: Vec<RolloutParams>,
    result_scratch: Vec<f32>,
    last_samples: usize,
    last_vehicles: usize,
    timestamps: Option<Timestamps>,
    last_kernel_ms: Option<f64>,
    last_pass_ms: Vec<(&'static str, f64)>,
}

/// Timestamp queries at the start and end of each compute pass, where the adapter has
/// them.
struct Timestamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    /// Nanoseconds per tick.
    period_ns: f64,
}

/// Floats at the end of the result staging buffer that carry the passes' u64 timestamps.
const TIMESTAMP_FLOATS: usize = 4 * MAX_STAGES;

fn device_error(context: &str, e: impl std::fmt::Display) -> BackendError {
    BackendError::Device(format!("{context}: {e}"))
}

/// Invocations per workgroup of the weighted noise pass for a backend of `workgroup_size`:
/// at most 64, so its workgroups (each [`NOISE_SAMPLES`] × this many samples) are never
/// more than the rollouts' and their reductions are short (on lavapipe the noise pass took
/// 19 ms instead of 33 at K = 65 536, best of 25). Keep in sync with `NOISE_WORKGROUP_SIZE` in
/// `shaders/shared/batch.wgsl`, which the host sets to this.
pub fn noise_workgroup_size(workgroup_size: u32) -> u32 {
    workgroup_size.min(64)
}

/// Workgroup grid (x, y) covering `groups` workgroups with at most `max_dim` per dimension.
pub fn dispatch_grid(groups: u32, max_dim: u32) -> (u32, u32) {
    let x = groups.clamp(1, max_dim);
    (x, groups.div_ceil(x).max(1))
}

impl GpuBackend {
    /// A backend on the best adapter of any type (the `gpu` choice).
    pub fn new_best(options: GpuOptions) -> Result<Self, BackendError> {
        pollster::block_on(Self::new_best_async(options))
    }

    /// [`Self::new_best`] as a future, for a browser, where finding the adapter and
    /// requesting its device are promises that only the page's event loop settles.
    pub async fn new_best_async(options: GpuOptions) -> Result<Self, BackendError> {
        let instance = adapters::instance();
        let found = adapters::enumerate_async(&instance).await;
        let (index, why) = adapters::explain_choice(&found, false);
        match index {
            Some(i) => {
                let adapter = found.into_iter().nth(i).expect("index from the list");
                Self::new_async(adapter, options).await
            }
            None => Err(BackendError::Unavailable(format!("no GPU backend: {why}"))),
        }
    }

    /// A backend on `adapter`.
    pub fn new(adapter: wgpu::Adapter, options: GpuOptions) -> Result<Self, BackendError> {
        pollster::block_on(Self::new_async(adapter, options))
    }

    /// [`Self::new`] as a future (see [`Self::new_best_async`]).
    pub async fn new_async(
        adapter: wgpu::Adapter,
        options: GpuOptions,
    ) -> Result<Self, BackendError> {
        Self::build(adapter, options, shaders::ROLLOUT, shaders::REDUCE).await
    }

    /// A backend whose rollout and reduce modules are `rollout` and `reduce` (each still
    /// preceded by the shared files). For fault-injection tests: a broken shader must come
    /// back as an `Err` carrying wgpu's message.
    #[doc(hidden)]
    pub fn with_shader_sources(
        adapter: wgpu::Adapter,
        options: GpuOptions,
        rollout: &str,
        reduce: &str,
    ) -> Result<Self, BackendError> {
        pollster::block_on(Self::build(adapter, options, rollout, reduce))
    }

    /// The device, its pipelines and its first buffers on `adapter`, awaiting the device
    /// and the pipelines' error scope (natively both are ready at once).
    async fn build(
        adapter: wgpu::Adapter,
        options: GpuOptions,
        rollout: &str,
        reduce: &str,
    ) -> Result<Self, BackendError> {
        let report = adapters::AdapterReport::of(&adapter);
        let limits = adapter.limits();
        let wg = options.workgroup_size;
        if !wg.is_power_of_two()
            || wg > MAX_WORKGROUP_SIZE
            || wg > limits.max_compute_invocations_per_workgroup
        {
            return Err(BackendError::Unavailable(format!(
                "workgroup size {wg} must be a power of two no larger than {} (shaders) and {} (adapter)",
                MAX_WORKGROUP_SIZE, limits.max_compute_invocations_per_workgroup
            )));
        }
        let has_timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let subgroups = options.subgroups && adapter.features().contains(wgpu::Features::SUBGROUP);
        let mut required_features = wgpu::Features::empty();
        if has_timestamps {
            required_features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        if subgroups {
            required_features |= wgpu::Features::SUBGROUP;
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("quadmppi"),
                required_features,
                required_limits: limits.clone(),
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| device_error("request_device", e))?;
        let errors = Arc::new(Mutex::new(ErrorSink::default()));
        {
            let sink = errors.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                let mut s = sink.lock().unwrap_or_else(|p| p.into_inner());
                s.first.get_or_insert_with(|| e.to_string());
            }));
            let sink = errors.clone();
            device.set_device_lost_callback(move |reason, message| {
                let mut s = sink.lock().unwrap_or_else(|p| p.into_inner());
                s.first
                    .get_or_insert_with(|| format!("device lost ({reason:?}): {message}"));
            });
        }
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let layout = bind_group_layout(&device);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("quadmppi batch"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = |name: &str, main: &str, subgroups: bool| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(name),
                source: wgpu::ShaderSource::Wgsl(shaders::assemble(main, subgroups).into()),
            })
        };
        // The rollouts reduce one range per workgroup, in shared memory (see
        // `GpuOptions::subgroups`).
        let rollout_module = module("rollout.wgsl", rollout, false);
        let reduce_module = module("reduce.wgsl", reduce, subgroups);
        let noise_wg = noise_workgroup_size(wg);
        let sized = |size: u32| {
            [
                ("WORKGROUP_SIZE", size as f64),
                ("NOISE_WORKGROUP_SIZE", noise_wg as f64),
            ]
        };
        let constants = sized(wg);
        let noise_constants = sized(noise_wg);
        let pipeline_with = |m: &wgpu::ShaderModule, entry: &str, constants: &[(&str, f64)]| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pipeline_layout),
                module: m,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants,
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            })
        };
        let pipeline = |m: &wgpu::ShaderModule, entry: &str| pipeline_with(m, entry, &constants);
        let pipelines = Pipelines {
            rollout: pipeline(&rollout_module, "rollout_main"),
            range: pipeline(&reduce_module, "range_main"),
            temperature_partial: pipeline(&reduce_module, "temperature_partial_main"),
            temperature_bracket: pipeline(&reduce_module, "temperature_bracket_main"),
            temperature_refine: pipeline(&reduce_module, "temperature_refine_main"),
            temperature_final: pipeline(&reduce_module, "temperature_final_main"),
            noise: pipeline_with(&reduce_module, "noise_main", &noise_constants),
            combine: pipeline(&reduce_module, "combine_main"),
        };
        if let Some(e) = scope.pop().await {
            return Err(device_error("building the WGSL pipelines", e));
        }
        let timestamps = has_timestamps.then(|| Timestamps {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("batch passes"),
                ty: wgpu::QueryType::Timestamp,
                count: 2 * MAX_STAGES as u32,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamp resolve"),
                size: (TIMESTAMP_FLOATS * 4) as u64,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            period_ns: queue.get_timestamp_period() as f64,
        });
        let info = BackendInfo {
            kind: BackendKind::Gpu,
            adapter: report.name.clone(),
            device_type: report.device_type.clone(),
        };
        Ok(Self {
            info,
            report,
            device,
            queue,
            limits,
            workgroup_size: wg,
            layout,
            pipelines,
            probes: None,
            subgroups,
            buffers: None,
            errors,
            inputs_scratch: Vec::new(),
            rollouts_scratch: Vec::new(),
            result_scratch: Vec::new(),
            last_samples: 0,
            last_vehicles: 0,
            timestamps,
            last_kernel_ms: None,
            last_pass_ms: Vec::with_capacity(MAX_STAGES),
        })
    }

    /// The adapter this backend runs on.
    pub fn adapter_report(&self) -> &adapters::AdapterReport {
        &self.report
    }

    /// True when the reduce module's reductions use subgroup operations (the adapter has
    /// them and [`GpuOptions::subgroups`] allows them), false on the shared-memory path.
    pub fn uses_subgroups(&self) -> bool {
        self.subgroups
    }

    /// The first error the device reported since the last check, as an `Err`.
    fn take_device_error(&self) -> Result<(), BackendError> {
        let mut s = self.errors.lock().unwrap_or_else(|p| p.into_inner());
        match s.first.take() {
            Some(e) => Err(BackendError::Device(e)),
            None => Ok(()),
        }
    }

    /// Checks that a fleet of `shape.vehicles` batches fits this device (a single batch is
    /// the fleet of one); names the limit when not.
    pub fn check_capacity(&self, shape: FleetShape) -> Result<(), BackendError> {
        let FleetShape {
            vehicles,
            samples,
            horizon,
            obstacles,
        } = shape;
        let max_binding = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size);
        let groups = samples.div_ceil(self.workgroup_size as usize);
        let max_dim = self.limits.max_compute_workgroups_per_dimension as usize;
        let name = &self.report.name;
        let who = if vehicles == 1 {
            format!("K = {samples} samples")
        } else {
            format!("{vehicles} vehicles × K = {samples} samples")
        };
        let b = vehicles as u64;
        let need = [
            ("the cost buffer", b * samples as u64 * 4),
            (
                "the partial-sum buffer",
                b * partials_len(groups.max(1), horizon, samples) as u64 * 4,
            ),
            (
                "the input buffer",
                b * input_len(horizon, obstacles) as u64 * 4,
            ),
        ];
        for (what, bytes) in need {
            if bytes > max_binding {
                return Err(BackendError::TooLarge {
                    what: "mppi.samples",
                    limit: max_binding,
                    reason: format!(
                        "{who} need {bytes} bytes for {what}, more than this adapter's \
                         max_storage_buffer_binding_size of {max_binding} bytes ({name})"
                    ),
                });
            }
        }
        if groups > max_dim * max_dim {
            return Err(BackendError::TooLarge {
                what: "mppi.samples",
                limit: (max_dim * max_dim) as u64,
                reason: format!(
                    "K = {samples} samples need {groups} workgroups, more than {max_dim}² \
                     (max_compute_workgroups_per_dimension) on {name}"
                ),
            });
        }
        let chunks = samples.div_ceil(TEMPERATURE_CHUNK);
        if vehicles > max_dim || chunks > max_dim {
            return Err(BackendError::TooLarge {
                what: if vehicles > max_dim {
                    "vehicles"
                } else {
                    "mppi.samples"
                },
                limit: max_dim as u64,
                reason: format!(
                    "{who} need {vehicles} workgroups in z (one per vehicle) and {chunks} in x \
                     (the temperature search), more than {max_dim} \
                     (max_compute_workgroups_per_dimension) on {name}"
                ),
            });
        }
        Ok(())
    }

    /// Grows the buffers to hold `shape`, awaiting the allocation's error scope (natively
    /// ready at once).
    async fn ensure_buffers(&mut self, shape: FleetShape) -> Result<(), BackendError> {
        if let Some(b) = &self.buffers {
            if b.shape.holds(&shape) {
                return Ok(());
            }
        }
        let shape = match &self.buffers {
            Some(b) => b.shape.max(&shape),
            None => shape,
        };
        self.check_capacity(shape)?;
        let FleetShape {
            vehicles,
            samples,
            horizon,
            obstacles,
        } = shape;
        let groups = samples.div_ceil(self.workgroup_size as usize);
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let storage = wgpu::BufferUsages::STORAGE;
        let buffer = |label: &str, floats: usize, usage: wgpu::BufferUsages| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (floats.max(4) * 4) as u64,
                usage,
                mapped_at_creation: false,
            })
        };
        let copy = wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let params = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("batch params"),
            size: std::mem::size_of::<BatchParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let results = vehicles * result_len(horizon);
        let inputs = buffer(
            "inputs",
            vehicles * input_len(horizon, obstacles),
            storage | copy,
        );
        let rollouts = buffer(
            "vehicles",
            vehicles * std::mem::size_of::<RolloutParams>() / 4,
            storage | copy,
        );
        let costs = buffer("costs", vehicles * samples, storage | copy);
        // The batch itself never reads the weights binding (the probes write there).
        let weights = buffer("weights (probes only)", 4, storage);
        let partials = buffer(
            "partials",
            vehicles * partials_len(groups.max(1), horizon, samples),
            storage,
        );
        let result = buffer("result", results, storage | copy);
        let result_staging = buffer(
            "result staging",
            results + TIMESTAMP_FLOATS,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let bind_group = self.bind_group(
            &params, &inputs, &costs, &weights, &partials, &result, &rollouts,
        );
        if let Some(e) = scope.pop().await {
            return Err(device_error(
                &format!("allocating buffers for {vehicles} × K = {samples}"),
                e,
            ));
        }
        self.buffers = Some(Buffers {
            shape,
            params,
            inputs,
            rollouts,
            costs,
            result,
            result_staging,
            bind_group,
        });
        self.result_scratch.resize(results + TIMESTAMP_FLOATS, 0.0);
        Ok(())
    }

    #[allow(clippy::too_many_arguments)] // One argument per binding, in binding order.
    fn bind_group(
        &self,
        params: &wgpu::Buffer,
        inputs: &wgpu::Buffer,
        costs: &wgpu::Buffer,
        weights: &wgpu::Buffer,
        partials: &wgpu::Buffer,
        result: &wgpu::Buffer,
        vehicles: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> =
            [params, inputs, costs, weights, partials, result, vehicles]
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
        self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("batch"),
            layout: &self.layout,
            entries: &entries,
        })
    }

    fn dispatch(
        pass: &mut wgpu::ComputePass<'_>,
        pipeline: &wgpu::ComputePipeline,
        grid: (u32, u32, u32),
    ) {
        pass.set_pipeline(pipeline);
        pass.dispatch_workgroups(grid.0, grid.1, grid.2);
    }
}

fn bind_group_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let storage = |binding: u32, read_only: bool| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("quadmppi batch"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            storage(1, true),
            storage(2, false),
            storage(3, false),
            storage(4, false),
            storage(5, false),
            storage(6, true),
        ],
    })
}

/// The packed parameters of `batch` (a fleet's vehicle 0: what the vehicles share) for
/// `groups` workgroups per vehicle (and as many of the noise pass; the backend sets its
/// own count, see [`fleet_params`]).
pub fn batch_params(batch: &RolloutBatch<'_>, groups: u32) -> BatchParams {
    let n = batch.rollout.horizon as usize;
    let mut knots = [bytemuck::Zeroable::zeroed(); crate::kernels::MAX_HORIZON];
    knots[..n].copy_from_slice(&batch.knots[..n]);
    BatchParams {
        knots,
        rollout: batch.rollout,
        dynamics: batch.dynamics,
        cost: batch.cost,
        reduce: ReduceParams {
            weighting: ReduceParams::weighting_code(batch.weighting),
            lambda: batch.lambda,
            groups,
            ess_target: batch.ess_target,
            noise_groups: groups,
            temperature_chunks: (batch.rollout.samples as usize).div_ceil(TEMPERATURE_CHUNK) as u32,
            pad0: 0,
            pad1: 0,
        },
    }
}

/// The packed parameters of `batch` (a fleet's vehicle 0) for a backend of
/// `workgroup_size` invocations per workgroup: its workgroup counts per vehicle.
pub fn fleet_params(batch: &RolloutBatch<'_>, workgroup_size: u32) -> BatchParams {
    let k = batch.rollout.samples as usize;
    let mut p = batch_params(batch, k.div_ceil(workgroup_size as usize) as u32);
    p.reduce.noise_groups =
        k.div_ceil(NOISE_SAMPLES * noise_workgroup_size(workgroup_size) as usize) as u32;
    p
}
