//! One batch of rollouts plus the reduction, per backend and K, at N = 20.
//! Throughput is in sample-steps (K·N per batch).

mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;

fn rollout(c: &mut Criterion) {
    let inputs = common::Inputs::new(20);
    let mut backends = common::backends();
    let mut update = vec![[0.0f32; 4]; 20];
    let mut group = c.benchmark_group("rollout");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    for k in [512usize, 4096, 32768, 262_144, 1_048_576] {
        group.throughput(Throughput::Elements((k * 20) as u64));
        for (name, backend) in backends.iter_mut() {
            // The scalar reference above 32k samples only repeats what smaller K show.
            if name == "cpu-scalar" && k > 32768 {
                continue;
            }
            let mut iteration = 0u64;
            group.bench_with_input(BenchmarkId::new(name.as_str(), k), &k, |b, &k| {
                b.iter(|| {
                    iteration += 1;
                    backend
                        .run_batch(&inputs.batch(k, iteration), &mut update)
                        .unwrap()
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, rollout);
criterion_main!(benches);
