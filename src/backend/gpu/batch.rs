//! The backend trait on the device: a fleet of batches (a single batch is the fleet of
//! one) and its reduction per call, on the buffers and pipelines built once in
//! [`super::GpuBackend`].

use super::*;
use crate::kernels::reduce::{effective_sample_size, fixed_temperature};

/// One compute pass of a step: its name (for the per-pass timings), pipeline and grid.
type Stage<'a> = (&'static str, &'a wgpu::ComputePipeline, (u32, u32, u32));

impl GpuBackend {
    /// Packs the fleet's inputs: each vehicle's state, disturbance, nominal, reference and
    /// obstacles at its stride, and its sampling parameters.
    fn pack_inputs(&mut self, batches: &[RolloutBatch<'_>]) {
        let first = &batches[0];
        let n = first.rollout.horizon as usize;
        let obstacles = first.cost.obstacle_count as usize;
        let stride = input_len(n, obstacles);
        self.inputs_scratch.clear();
        self.inputs_scratch.resize(batches.len() * stride, 0.0);
        self.rollouts_scratch.clear();
        for (batch, inputs) in batches
            .iter()
            .zip(self.inputs_scratch.chunks_exact_mut(stride))
        {
            inputs[..NX].copy_from_slice(batch.state);
            inputs[INPUT_DISTURBANCE_OFFSET..INPUT_DISTURBANCE_OFFSET + 3]
                .copy_from_slice(&batch.disturbance_m_s2);
            for (j, u) in batch.nominal[..n].iter().enumerate() {
                inputs[INPUT_NOMINAL_OFFSET + 4 * j..INPUT_NOMINAL_OFFSET + 4 * j + 4]
                    .copy_from_slice(u);
            }
            let r0 = input_reference_offset(n);
            for (j, r) in batch.reference[..n + 1].iter().enumerate() {
                inputs[r0 + NX * j..r0 + NX * (j + 1)].copy_from_slice(r);
            }
            let o0 = input_obstacle_offset(n);
            let floats: &[f32] = bytemuck::cast_slice(&batch.obstacles[..obstacles]);
            inputs[o0..o0 + floats.len()].copy_from_slice(floats);
            self.rollouts_scratch.push(batch.rollout);
        }
    }

    /// Runs the fleet `batches` (already checked) as one submission with one readback and
    /// writes each vehicle's update and statistics. Awaited, as a browser needs (its GPU maps
    /// buffers only while its event loop runs); natively the device is waited on inside, so
    /// `pollster::block_on` of it returns at once when the readback is done.
    async fn run_vehicles(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        let step = self.encode_vehicles(batches).await?;
        let mut result = std::mem::take(&mut self.result_scratch);
        let read = self
            .submit_and_read(step.encoder, &step.staging, step.read_len, &mut result)
            .await;
        self.result_scratch = result;
        read?;
        self.absorb_result(&step.layout, batches, updates, stats)
    }

    /// Writes the fleet's inputs and encodes its passes and the copy of its results into
    /// the staging buffer.
    async fn encode_vehicles(
        &mut self,
        batches: &[RolloutBatch<'_>],
    ) -> Result<EncodedStep, BackendError> {
        let first = &batches[0];
        let k = first.rollout.samples as usize;
        let n = first.rollout.horizon as usize;
        let vehicles = batches.len();
        self.take_device_error()?;
        self.ensure_buffers(FleetShape::of(batches)).await?;
        let params = fleet_params(first, self.workgroup_size);
        let max_dim = self.limits.max_compute_workgroups_per_dimension;
        let (gx, gy) = dispatch_grid(params.reduce.groups, max_dim);
        let (nx, ny) = dispatch_grid(params.reduce.noise_groups, max_dim);
        self.pack_inputs(batches);
        let b = self.buffers.as_ref().expect("ensured above");
        self.queue
            .write_buffer(&b.params, 0, bytemuck::bytes_of(&params));
        self.queue
            .write_buffer(&b.inputs, 0, bytemuck::cast_slice(&self.inputs_scratch));
        self.queue
            .write_buffer(&b.rollouts, 0, bytemuck::cast_slice(&self.rollouts_scratch));
        let p = &self.pipelines;
        let z = vehicles as u32;
        let samples = (gx, gy, z);
        let noise = (nx, ny, z);
        let one = (1, 1, z);
        let chunks = (params.reduce.temperature_chunks, 1, z);
        let plan: &[Stage<'_>] = if first.ess_target > 0.0 {
            &[
                ("rollout", &p.rollout, samples),
                ("range", &p.range, one),
                ("temperature_round1", &p.temperature_partial, chunks),
                ("temperature_bracket", &p.temperature_bracket, one),
                ("temperature_round2", &p.temperature_refine, chunks),
                ("temperature_pick", &p.temperature_final, one),
                ("noise", &p.noise, noise),
                ("combine", &p.combine, one),
            ]
        } else if first.weighting == Weighting::Normalized {
            &[
                ("rollout", &p.rollout, samples),
                ("range", &p.range, one),
                ("noise", &p.noise, noise),
                ("combine", &p.combine, one),
            ]
        } else {
            &[
                ("rollout", &p.rollout, samples),
                ("noise", &p.noise, noise),
                ("combine", &p.combine, one),
            ]
        };
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("fleet step"),
            });
        for (i, (name, pipeline, grid)) in plan.iter().enumerate() {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(name),
                timestamp_writes: self.timestamps.as_ref().map(|t| {
                    wgpu::ComputePassTimestampWrites {
                        query_set: &t.set,
                        beginning_of_pass_write_index: Some(2 * i as u32),
                        end_of_pass_write_index: Some(2 * i as u32 + 1),
                    }
                }),
            });
            pass.set_bind_group(0, &b.bind_group, &[]);
            Self::dispatch(&mut pass, pipeline, *grid);
        }
        let passes = plan.len();
        let stride = result_len(n);
        let result_floats = vehicles * stride;
        encoder.copy_buffer_to_buffer(
            &b.result,
            0,
            &b.result_staging,
            0,
            (result_floats * 4) as u64,
        );
        let read_len = match &self.timestamps {
            Some(t) => {
                encoder.resolve_query_set(&t.set, 0..2 * passes as u32, &t.resolve, 0);
                encoder.copy_buffer_to_buffer(
                    &t.resolve,
                    0,
                    &b.result_staging,
                    (result_floats * 4) as u64,
                    (passes * 16) as u64,
                );
                result_floats + 4 * passes
            }
            None => result_floats,
        };
        Ok(EncodedStep {
            encoder,
            staging: b.result_staging.clone(),
            read_len,
            layout: StepLayout {
                samples: k,
                horizon: n,
                // Only timed passes are named; without timestamps nothing is allocated.
                stages: match self.timestamps {
                    Some(_) => plan.iter().map(|(name, _, _)| *name).collect(),
                    None => Vec::new(),
                },
            },
        })
    }

    /// Takes the fleet's results from `self.result_scratch`: each vehicle's update and
    /// statistics, and the passes' timings when the device has timestamps.
    fn absorb_result(
        &mut self,
        layout: &StepLayout,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        let (k, n) = (layout.samples, layout.horizon);
        let vehicles = batches.len();
        let stride = result_len(n);
        let result_floats = vehicles * stride;
        let passes = layout.stages.len();
        self.last_samples = k;
        self.last_vehicles = vehicles;
        self.last_pass_ms.clear();
        self.last_kernel_ms = None;
        if let Some(t) = &self.timestamps {
            // Each u64 tick count arrived as two f32 words, low word first.
            let words = &self.result_scratch[result_floats..result_floats + 4 * passes];
            let tick = |q: usize| {
                words[2 * q].to_bits() as u64 | (words[2 * q + 1].to_bits() as u64) << 32
            };
            let ms =
                |a: usize, b: usize| tick(b).saturating_sub(tick(a)) as f64 * t.period_ns * 1e-6;
            for (i, name) in layout.stages.iter().enumerate() {
                self.last_pass_ms.push((name, ms(2 * i, 2 * i + 1)));
            }
            self.last_kernel_ms = Some(ms(0, 2 * passes - 1));
        }
        for (v, (update, s)) in updates.chunks_mut(n).zip(stats.iter_mut()).enumerate() {
            let r = &self.result_scratch[v * stride..(v + 1) * stride];
            *s = vehicle_stats(r, k, &batches[v]);
            let all_nonfinite = s.all_nonfinite(k);
            for (j, u) in update.iter_mut().enumerate() {
                let o = RESULT_UPDATE_OFFSET + 4 * j;
                *u = if all_nonfinite {
                    [0.0; 4]
                } else {
                    [r[o], r[o + 1], r[o + 2], r[o + 3]]
                };
            }
        }
        Ok(())
    }
}

/// A fleet step encoded and not yet submitted: the commands, the buffer its results are
/// copied into and how many floats to read back.
struct EncodedStep {
    encoder: wgpu::CommandEncoder,
    staging: wgpu::Buffer,
    read_len: usize,
    layout: StepLayout,
}

/// What reading a step's results needs to know of it.
struct StepLayout {
    samples: usize,
    horizon: usize,
    /// The passes' names, in order, when the device has timestamps (they follow the
    /// results); empty without.
    stages: Vec<&'static str>,
}

/// The statistics of one vehicle from its `result` region (see `shaders/shared/batch.wgsl`).
fn vehicle_stats(result: &[f32], samples: usize, batch: &RolloutBatch<'_>) -> WeightStats {
    let nonfinite = result[3].to_bits();
    let collided = result[2].to_bits();
    if nonfinite as usize >= samples {
        return WeightStats::nothing_to_weigh(nonfinite, collided);
    }
    WeightStats {
        min_cost: result[0],
        max_cost: result[1],
        effective_sample_size: effective_sample_size(result[4] as f64, result[5] as f64),
        nonfinite_samples: nonfinite,
        collided_samples: collided,
        temperature: if batch.ess_target > 0.0 {
            result[RESULT_TEMPERATURE_OFFSET]
        } else {
            fixed_temperature(batch.weighting, batch.lambda, result[0], result[1]) as f32
        },
        weight_sum: result[4],
    }
}

impl RolloutBackend for GpuBackend {
    fn info(&self) -> &BackendInfo {
        &self.info
    }

    /// The fleet of one, its readback waited on.
    fn run_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        update: &mut [ControlF32],
    ) -> Result<WeightStats, BackendError> {
        pollster::block_on(self.run_batch_async(batch, update))
    }

    /// The fleet of one, its readback awaited.
    fn run_batch_async<'a>(
        &'a mut self,
        batch: &'a RolloutBatch<'a>,
        update: &'a mut [ControlF32],
    ) -> crate::backend::BatchFuture<'a> {
        Box::pin(async move {
            let update = crate::backend::fleet_of_one_update(batch, update)?;
            let mut stats = [WeightStats::default()];
            self.run_vehicles(std::slice::from_ref(batch), update, &mut stats)
                .await?;
            Ok(stats[0])
        })
    }

    /// Every vehicle in the same passes: one submission and one readback per call.
    fn run_fleet(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        crate::backend::check_fleet(batches, updates.len(), stats.len())?;
        pollster::block_on(self.run_vehicles(batches, updates, stats))
    }

    fn last_kernel_ms(&self) -> Option<f64> {
        self.last_kernel_ms
    }

    fn last_pass_ms(&self) -> Option<Vec<(&'static str, f64)>> {
        self.timestamps
            .as_ref()
            .filter(|_| !self.last_pass_ms.is_empty())
            .map(|_| self.last_pass_ms.clone())
    }

    /// The last call's costs, vehicle after vehicle (B·K for a fleet of B).
    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        pollster::block_on(self.last_costs_async(out))
    }

    /// The costs' readback awaited.
    fn last_costs_async<'a>(&'a mut self, out: &'a mut [f32]) -> crate::backend::CostsFuture<'a> {
        Box::pin(async move {
            crate::backend::check_costs_len(self.last_samples * self.last_vehicles, out.len())?;
            let b = self
                .buffers
                .as_ref()
                .ok_or_else(|| BackendError::Device("no batch has run yet".to_string()))?;
            let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("costs staging"),
                size: (out.len().max(1) * 4) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let mut encoder = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("costs readback"),
                });
            encoder.copy_buffer_to_buffer(&b.costs, 0, &staging, 0, (out.len() * 4) as u64);
            let n = out.len();
            self.submit_and_read(encoder, &staging, n, out).await
        })
    }
}
