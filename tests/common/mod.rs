//! Shared helpers for the integration tests: the GPU backend when there is one, and float
//! comparisons that report index, actual, expected and difference.

#![allow(dead_code)] // Each test binary uses its own subset.

use quadmppi::backend::gpu::{GpuBackend, GpuOptions};

/// The GPU backend on the best adapter wgpu finds (software included). Without one, says
/// so loudly and returns `None`, or fails when `QUADMPPI_REQUIRE_GPU=1`.
pub fn gpu_backend() -> Option<GpuBackend> {
    match GpuBackend::new_best(GpuOptions::default()) {
        Ok(b) => Some(b),
        Err(e) => {
            if std::env::var("QUADMPPI_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("QUADMPPI_REQUIRE_GPU=1 but the GPU backend is unavailable: {e}");
            }
            eprintln!("!!!!!!!! GPU TEST SKIPPED: no usable wgpu adapter ({e}) !!!!!!!!");
            None
        }
    }
}

/// Asserts `|a − e| ≤ rel·max(|e|, floor)` element by element; the failure names the index.
pub fn assert_all_close(what: &str, actual: &[f32], expected: &[f32], rel: f64, floor: f64) -> f64 {
    assert_eq!(actual.len(), expected.len(), "{what}: lengths differ");
    let mut worst = 0.0f64;
    for (i, (&a, &e)) in actual.iter().zip(expected).enumerate() {
        let (a, e) = (a as f64, e as f64);
        let diff = (a - e).abs();
        let scale = e.abs().max(floor);
        let r = diff / scale;
        worst = worst.max(r);
        assert!(
            r <= rel || (a.is_infinite() && e.is_infinite() && a.signum() == e.signum()),
            "{what}[{i}]: actual {a:e}, expected {e:e}, difference {diff:e} (relative {r:e} > {rel:e})"
        );
    }
    worst
}
