//! The GPU backend at scale and under faults: millions of samples on any adapter, a K the
//! device cannot hold refused before any work, broken shaders and bad settings as `Err`.

mod common;

use common::{assert_cost_buffer_refused, gpu_backend};
use quadmppi::backend::gpu::{adapters, shaders, GpuBackend, GpuOptions};
use quadmppi::backend::{BatchPlan, RolloutBackend, RolloutBatch};
use quadmppi::kernels::rng::seed_key;
use quadmppi::presets::Preset;
use quadmppi::reference::Reference;
use quadmppi::state::NX;

fn batch_for<'a>(
    scenario: &quadmppi::config::Scenario,
    state: &'a [f32; NX],
    nominal: &'a [[f32; 4]],
    reference: &'a [[f32; NX]],
    samples: usize,
) -> RolloutBatch<'a> {
    let mut plan = BatchPlan::from_config(&scenario.controller_config());
    plan.rollout.samples = samples as u32;
    plan.rollout.seed = seed_key(1);
    plan.batch(state, nominal, reference, &[], 0, [11.87, 0.0, 0.0, 0.0])
}

#[test]
fn four_million_samples_complete_one_step_with_a_finite_update() {
    let Some(mut gpu) = gpu_backend() else { return };
    let scenario = Preset::Circle.scenario();
    let r = Reference::generate(&scenario.reference, 2.0, 0.05);
    let state = r.sample(0).to_f32();
    let mut reference = vec![[0.0; NX]; 21];
    r.slice_into(0, &mut reference);
    let nominal = vec![[scenario.model.hover_thrust_n() as f32, 0.0, 0.0, 0.0]; 20];
    let k = 4_194_304;
    let batch = batch_for(&scenario, &state, &nominal, &reference, k);
    let mut update = vec![[f32::NAN; 4]; 20];
    let t0 = std::time::Instant::now();
    let stats = gpu.run_batch(&batch, &mut update).unwrap();
    println!(
        "K = {k} on {}: {:.2} s, ESS {:.0}, min cost {}",
        gpu.info().adapter,
        t0.elapsed().as_secs_f64(),
        stats.effective_sample_size,
        stats.min_cost
    );
    assert!(
        update.iter().flatten().all(|v| v.is_finite()),
        "update {update:?}"
    );
    assert_eq!(stats.nonfinite_samples, 0);
    assert!(stats.effective_sample_size > 1.0 && stats.effective_sample_size <= k as f32);
    // The update is an average of noise: well inside a few σ.
    assert!(update.iter().all(|u| u[0].abs() < 3.0 * 2.8), "{update:?}");
}

#[test]
fn a_sample_count_beyond_the_binding_limit_is_refused_before_any_work() {
    let Some(mut gpu) = gpu_backend() else { return };
    let limit = gpu
        .adapter_report()
        .max_storage_buffer_binding_size
        .min(gpu.adapter_report().max_buffer_size);
    let k = (limit / 4 + 1) as usize;
    let scenario = Preset::Circle.scenario();
    let state = [0.0f32; NX];
    let nominal = vec![[11.87f32, 0.0, 0.0, 0.0]; 20];
    let reference = vec![[0.0f32; NX]; 21];
    let batch = batch_for(&scenario, &state, &nominal, &reference, k);
    let mut update = vec![[0.0f32; 4]; 20];
    let err = gpu.run_batch(&batch, &mut update).unwrap_err();
    let samples = format!("K = {k} samples");
    assert_cost_buffer_refused(err, &samples, k * 4, limit, &gpu.info().adapter);
    // The backend is still usable afterwards.
    let small = batch_for(&scenario, &state, &nominal, &reference, 64);
    gpu.run_batch(&small, &mut update).unwrap();
    // Where the adapter has timestamp queries, the pass's device time comes with it.
    if gpu.adapter_report().timestamp_query {
        let ms = gpu
            .last_kernel_ms()
            .expect("timestamp queries are supported");
        assert!(ms > 0.0 && ms < 60_000.0, "kernel time {ms} ms");
    } else {
        assert_eq!(gpu.last_kernel_ms(), None);
    }
}

fn first_adapter() -> Option<wgpu::Adapter> {
    gpu_backend()?;
    let found = adapters::enumerate(&adapters::instance());
    let (i, _) = adapters::explain_choice(&found, false);
    found.into_iter().nth(i?)
}

#[test]
fn a_broken_shader_is_an_error_with_the_wgpu_message() {
    let Some(adapter) = first_adapter() else {
        return;
    };
    let broken = shaders::ROLLOUT.replace("fn rollout_main(", "fn rollout_main(oops ");
    let err = match GpuBackend::with_shader_sources(
        adapter,
        GpuOptions::default(),
        &broken,
        shaders::REDUCE,
    ) {
        Ok(_) => panic!("a broken shader built"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.starts_with("GPU error: building the WGSL pipelines: "),
        "{err}"
    );
    assert!(
        err.contains("rollout.wgsl") || err.contains("oops") || err.contains("expected"),
        "{err}"
    );
}

#[test]
fn a_bad_workgroup_size_is_an_error() {
    let Some(adapter) = first_adapter() else {
        return;
    };
    let err = match GpuBackend::new(
        adapter,
        GpuOptions {
            workgroup_size: 96,
            ..GpuOptions::default()
        },
    ) {
        Ok(_) => panic!("workgroup size 96 accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.starts_with("workgroup size 96 must be a power of two no larger than 256 (shaders)"),
        "{err}"
    );
}

#[test]
fn other_workgroup_sizes_give_the_same_update() {
    let Some(adapter) = first_adapter() else {
        return;
    };
    let scenario = Preset::Figure8.scenario();
    let r = Reference::generate(&scenario.reference, 2.0, 0.05);
    let state = r.sample(3).to_f32();
    let mut reference = vec![[0.0; NX]; 21];
    r.slice_into(3, &mut reference);
    let nominal = vec![[12.5f32, 0.1, -0.1, 0.5]; 20];
    let batch = batch_for(&scenario, &state, &nominal, &reference, 5000);
    let mut a = vec![[0.0f32; 4]; 20];
    let mut b = vec![[0.0f32; 4]; 20];
    gpu_backend().unwrap().run_batch(&batch, &mut a).unwrap();
    GpuBackend::new(
        adapter,
        GpuOptions {
            workgroup_size: 64,
            ..GpuOptions::default()
        },
    )
    .unwrap()
    .run_batch(&batch, &mut b)
    .unwrap();
    let fa: Vec<f32> = a.iter().flatten().copied().collect();
    let fb: Vec<f32> = b.iter().flatten().copied().collect();
    common::assert_all_close(
        "update with 64 vs 256 invocations per workgroup",
        &fb,
        &fa,
        1e-4,
        0.05,
    );
}
