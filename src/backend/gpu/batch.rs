//! The backend trait on the device: one batch of rollouts and its reduction per call,
//! on the buffers and pipelines built once in [`super::GpuBackend`].

use super::*;

impl RolloutBackend for GpuBackend {
    fn info(&self) -> &BackendInfo {
        &self.info
    }

    fn run_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        update: &mut [ControlF32],
    ) -> Result<WeightStats, BackendError> {
        let k = batch.rollout.samples as usize;
        let n = batch.rollout.horizon as usize;
        batch.check_lengths(update.len())?;
        self.take_device_error()?;
        self.ensure_buffers(k, n)?;
        let groups = k.div_ceil(self.workgroup_size as usize) as u32;
        let grid = dispatch_grid(groups, self.limits.max_compute_workgroups_per_dimension);
        let params = batch_params(batch, grid.0 * grid.1);
        // The inputs: state, nominal, reference at their offsets.
        let len = input_len(n, batch.obstacles.len());
        self.inputs_scratch.clear();
        self.inputs_scratch.resize(len, 0.0);
        self.inputs_scratch[..NX].copy_from_slice(batch.state);
        for (j, u) in batch.nominal[..n].iter().enumerate() {
            self.inputs_scratch[INPUT_NOMINAL_OFFSET + 4 * j..INPUT_NOMINAL_OFFSET + 4 * j + 4]
                .copy_from_slice(u);
        }
        let r0 = input_reference_offset(n);
        for (j, r) in batch.reference[..n + 1].iter().enumerate() {
            self.inputs_scratch[r0 + NX * j..r0 + NX * (j + 1)].copy_from_slice(r);
        }
        let o0 = input_obstacle_offset(n);
        let floats: &[f32] = bytemuck::cast_slice(batch.obstacles);
        self.inputs_scratch[o0..o0 + floats.len()].copy_from_slice(floats);
        let b = self.buffers.as_ref().expect("ensured above");
        self.queue
            .write_buffer(&b.params, 0, bytemuck::bytes_of(&params));
        self.queue
            .write_buffer(&b.inputs, 0, bytemuck::cast_slice(&self.inputs_scratch));
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("batch"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("batch"),
                timestamp_writes: self.timestamps.as_ref().map(|t| {
                    wgpu::ComputePassTimestampWrites {
                        query_set: &t.set,
                        beginning_of_pass_write_index: Some(0),
                        end_of_pass_write_index: Some(1),
                    }
                }),
            });
            pass.set_bind_group(0, &b.bind_group, &[]);
            let p = &self.pipelines;
            let one = (1, 1);
            let outputs = (4 * n).div_ceil(self.workgroup_size as usize) as u32;
            Self::dispatch(&mut pass, &p.rollout, grid);
            Self::dispatch(&mut pass, &p.minmax_partial, grid);
            Self::dispatch(&mut pass, &p.minmax_final, one);
            if batch.ess_target > 0.0 {
                let chunks = k.div_ceil(TEMPERATURE_CHUNK) as u32;
                Self::dispatch(&mut pass, &p.temperature_partial, (chunks, 1));
                Self::dispatch(&mut pass, &p.temperature_bracket, one);
                Self::dispatch(&mut pass, &p.temperature_refine, (chunks, 1));
                Self::dispatch(&mut pass, &p.temperature_final, one);
            }
            Self::dispatch(&mut pass, &p.weights_partial, grid);
            Self::dispatch(&mut pass, &p.weights_final, one);
            Self::dispatch(&mut pass, &p.noise_partial, grid);
            Self::dispatch(&mut pass, &p.noise_final, (outputs, 1));
        }
        let result_len = RESULT_UPDATE_OFFSET + 4 * n;
        encoder.copy_buffer_to_buffer(&b.result, 0, &b.result_staging, 0, (result_len * 4) as u64);
        let read_len = match &self.timestamps {
            Some(t) => {
                encoder.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
                encoder.copy_buffer_to_buffer(
                    &t.resolve,
                    0,
                    &b.result_staging,
                    (result_len * 4) as u64,
                    16,
                );
                result_len + TIMESTAMP_FLOATS
            }
            None => result_len,
        };
        let mut result =
            [0.0f32; RESULT_UPDATE_OFFSET + 4 * crate::config::MAX_HORIZON + TIMESTAMP_FLOATS];
        self.submit_and_read(encoder, &b.result_staging, read_len, &mut result)?;
        self.last_samples = k;
        self.last_kernel_ms = self.timestamps.as_ref().map(|t| {
            let ticks: [u64; 2] = bytemuck::cast(
                <[f32; 4]>::try_from(&result[result_len..result_len + 4]).expect("4 floats"),
            );
            ticks[1].saturating_sub(ticks[0]) as f64 * t.period_ns * 1e-6
        });
        let nonfinite = result[3].to_bits();
        let (sum_w, sum_w2) = (result[4] as f64, result[5] as f64);
        let all_nonfinite = nonfinite as usize >= k;
        for (j, u) in update[..n].iter_mut().enumerate() {
            let o = RESULT_UPDATE_OFFSET + 4 * j;
            *u = if all_nonfinite {
                [0.0; 4]
            } else {
                [result[o], result[o + 1], result[o + 2], result[o + 3]]
            };
        }
        Ok(WeightStats {
            min_cost: if all_nonfinite { f32::NAN } else { result[0] },
            max_cost: if all_nonfinite { f32::NAN } else { result[1] },
            effective_sample_size: if all_nonfinite {
                0.0
            } else {
                crate::kernels::reduce::effective_sample_size(sum_w, sum_w2)
            },
            nonfinite_samples: nonfinite,
            temperature: if all_nonfinite {
                f32::NAN
            } else if batch.ess_target > 0.0 {
                result[RESULT_TEMPERATURE_OFFSET]
            } else {
                match batch.weighting {
                    Weighting::Plain => batch.lambda,
                    Weighting::Normalized => {
                        (batch.lambda as f64 * (result[1] as f64 - result[0] as f64)
                            + TEMPERATURE_EPSILON) as f32
                    }
                }
            },
        })
    }

    fn last_kernel_ms(&self) -> Option<f64> {
        self.last_kernel_ms
    }

    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        crate::backend::check_costs_len(self.last_samples, out.len())?;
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
        self.submit_and_read(encoder, &staging, n, out)
    }
}
