//! The whole controller step (rollouts, weighting, update, PID, shift) at the paper's
//! K = 500, N = 20, per backend.

mod common;

use criterion::{criterion_group, criterion_main, Criterion};
use quadmppi::controller::Controller;
use quadmppi::reference::Reference;

fn control_step(c: &mut Criterion) {
    let scenario = quadmppi::presets::Preset::Circle.scenario();
    let reference = Reference::generate(&scenario.reference, 400.0, scenario.model.dt_s);
    let mut group = c.benchmark_group("control_step_k500_n20");
    for (name, backend) in common::backends() {
        let mut controller = Controller::new(&scenario, backend).unwrap();
        let mut i = 0usize;
        group.bench_function(name.as_str(), |b| {
            b.iter(|| {
                let state = *reference.sample(i % 7000);
                let out = controller
                    // The clock moves on (a controller refuses one that does not), the
                    // state comes round the 350 s reference again.
                    .step(&state, i as f64 * scenario.model.dt_s)
                    .unwrap();
                i += 1;
                out
            })
        });
    }
    group.finish();
}

criterion_group!(benches, control_step);
criterion_main!(benches);
