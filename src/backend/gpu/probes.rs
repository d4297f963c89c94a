//! Probes: single WGSL functions (noise, one RK4 step, one stage cost) run on the device
//! for the parity tests. Not part of the backend's API (hidden from the docs); each call
//! allocates its own buffers, so none belongs in a control step.

use super::*;

/// The probes' pipelines, over the batch's bind group layout.
pub(super) struct ProbePipelines {
    rk4: wgpu::ComputePipeline,
    noise: wgpu::ComputePipeline,
    stage_cost: wgpu::ComputePipeline,
}

impl ProbePipelines {
    /// Compiles `shaders/probes.wgsl` (after the shared files) for `backend`'s device,
    /// workgroup size and bind group layout.
    fn build(backend: &GpuBackend) -> Result<Self, BackendError> {
        let device = &backend.device;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("quadmppi probes"),
            bind_group_layouts: &[Some(&backend.layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("probes.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::assemble(shaders::PROBES, false).into()),
        });
        let constants = [
            ("WORKGROUP_SIZE", backend.workgroup_size as f64),
            (
                "NOISE_WORKGROUP_SIZE",
                noise_workgroup_size(backend.workgroup_size) as f64,
            ),
        ];
        let pipeline = |entry: &str| {
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&layout),
                module: &module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            })
        };
        let pipelines = Self {
            rk4: pipeline("rk4_probe_main"),
            noise: pipeline("noise_probe_main"),
            stage_cost: pipeline("stage_cost_probe_main"),
        };
        match pollster::block_on(scope.pop()) {
            Some(e) => Err(device_error("building the WGSL probes", e)),
            None => Ok(pipelines),
        }
    }
}

impl GpuBackend {
    /// Runs one probe entry point over `count` invocations on freshly made buffers and
    /// returns `out_len` floats of binding `out_binding` (2 = costs, 3 = weights). For the
    /// parity tests; allocates, so never call it inside a control step.
    fn run_probe(
        &mut self,
        pipeline: fn(&ProbePipelines) -> &wgpu::ComputePipeline,
        params: &BatchParams,
        inputs: &[f32],
        count: usize,
        out_binding: u32,
        out_len: usize,
    ) -> Result<Vec<f32>, BackendError> {
        if self.probes.is_none() {
            self.probes = Some(ProbePipelines::build(self)?);
        }
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let make = |label: &str, floats: usize, usage| {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (floats.max(4) * 4) as u64,
                usage,
                mapped_at_creation: false,
            })
        };
        let p = make(
            "probe params",
            std::mem::size_of::<BatchParams>() / 4,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let input = make("probe inputs", inputs.len(), storage);
        let costs = make(
            "probe costs",
            if out_binding == 2 { out_len } else { 4 },
            storage,
        );
        let weights = make(
            "probe weights",
            if out_binding == 3 { out_len } else { 4 },
            storage,
        );
        let partials = make("probe partials", 4, storage);
        let result = make("probe result", 4, storage);
        let staging = make(
            "probe staging",
            out_len,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        self.queue.write_buffer(&p, 0, bytemuck::bytes_of(params));
        self.queue
            .write_buffer(&input, 0, bytemuck::cast_slice(inputs));
        let vehicles = make(
            "probe vehicles",
            std::mem::size_of::<crate::kernels::rollout::RolloutParams>() / 4,
            storage,
        );
        self.queue
            .write_buffer(&vehicles, 0, bytemuck::bytes_of(&params.rollout));
        let bg = self.bind_group(&p, &input, &costs, &weights, &partials, &result, &vehicles);
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("probe"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("probe"),
                timestamp_writes: None,
            });
            pass.set_bind_group(0, &bg, &[]);
            let groups = count.div_ceil(self.workgroup_size as usize) as u32;
            let (x, y) = dispatch_grid(groups, self.limits.max_compute_workgroups_per_dimension);
            let probes = self.probes.as_ref().expect("built above");
            Self::dispatch(&mut pass, pipeline(probes), (x, y, 1));
        }
        let src = if out_binding == 2 { &costs } else { &weights };
        encoder.copy_buffer_to_buffer(src, 0, &staging, 0, (out_len * 4) as u64);
        let mut out = vec![0.0f32; out_len];
        pollster::block_on(self.submit_and_read(encoder, &staging, out_len, &mut out))?;
        Ok(out)
    }

    /// The raw standard normals `normal4` for every (sample, step) of `params.rollout`,
    /// flattened as `(sample · N + step) · 4 + channel`. For parity tests.
    #[doc(hidden)]
    pub fn probe_noise(&mut self, params: &BatchParams) -> Result<Vec<f32>, BackendError> {
        let (k, n) = (
            params.rollout.samples as usize,
            params.rollout.horizon as usize,
        );
        self.run_probe(|p| &p.noise, params, &[0.0; 4], k, 3, k * n * 4)
    }

    /// `rk4_step(x_k, clip_control(u_k, previous_thrust))` for each (state, control) pair,
    /// flattened 13 floats per pair. For parity tests.
    #[doc(hidden)]
    pub fn probe_rk4(
        &mut self,
        params: &BatchParams,
        pairs: &[(crate::state::StateF32, ControlF32)],
    ) -> Result<Vec<f32>, BackendError> {
        let mut inputs = Vec::with_capacity(pairs.len() * 17);
        for (x, u) in pairs {
            inputs.extend_from_slice(x);
            inputs.extend_from_slice(u);
        }
        let mut p = *params;
        p.rollout.samples = pairs.len() as u32;
        self.run_probe(|p| &p.rk4, &p, &inputs, pairs.len(), 3, pairs.len() * NX)
    }

    /// `stage_cost(x, u, r, step, horizon)` for each case. For parity tests.
    #[doc(hidden)]
    pub fn probe_stage_cost(
        &mut self,
        params: &BatchParams,
        cases: &[(
            crate::state::StateF32,
            ControlF32,
            crate::state::StateF32,
            u32,
            u32,
        )],
    ) -> Result<Vec<f32>, BackendError> {
        let mut inputs = Vec::with_capacity(cases.len() * 34);
        for (x, u, r, step, horizon) in cases {
            inputs.extend_from_slice(x);
            inputs.extend_from_slice(u);
            inputs.extend_from_slice(r);
            inputs.extend_from_slice(&[*step as f32, *horizon as f32, 0.0, 0.0]);
        }
        let mut p = *params;
        p.rollout.samples = cases.len() as u32;
        self.run_probe(|p| &p.stage_cost, &p, &inputs, cases.len(), 2, cases.len())
    }
}
