//! Shared helpers for the integration tests: the backends of the test matrix and the
//! `backend_tests!` macro that writes a test once for each, the GPU backend when there is
//! one, the shipped scenario files, float comparisons that report index, actual, expected
//! and difference, and image checks; command lines and runs of the `quadmppi` binary;
//! obstacles, perturbed states and nominals for fixtures; the scalar twin's costs of a
//! batch and the GPU backend's refusal of too many samples.

#![allow(dead_code)] // Each test binary uses its own subset.

use quadmppi::backend::cpu::{CpuBackend, CpuPath};
#[cfg(feature = "gpu")]
use quadmppi::backend::gpu::{GpuBackend, GpuOptions};
use quadmppi::backend::{BackendError, RolloutBackend, RolloutBatch};
use quadmppi::config::{ObstacleConfig, ObstacleKind};
use quadmppi::state::{ControlF32, StateF32};
use rand::Rng;

#[cfg(feature = "gpu")]
/// True when a missing GPU must fail the test: `QUADMPPI_REQUIRE_GPU=1`, or on CI (the
/// `CI` variable set, as every CI service does).
fn gpu_required() -> bool {
    std::env::var("QUADMPPI_REQUIRE_GPU").as_deref() == Ok("1")
        || std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false")
}

#[cfg(feature = "gpu")]
/// The GPU backend on the best adapter wgpu finds (software included). Without one, says
/// so loudly and returns `None`, or fails when a GPU is required (see `gpu_required`).
pub fn gpu_backend() -> Option<GpuBackend> {
    match GpuBackend::new_best(GpuOptions::default()) {
        Ok(b) => Some(b),
        Err(e) => {
            if gpu_required() {
                panic!("a GPU is required (QUADMPPI_REQUIRE_GPU=1 or CI) but the GPU backend is unavailable: {e}");
            }
            eprintln!("!!!!!!!! GPU TEST SKIPPED: no usable wgpu adapter ({e}) !!!!!!!!");
            None
        }
    }
}

/// The arguments of the command line `line`, split at white space.
pub fn argv(line: &str) -> Vec<&str> {
    line.split_whitespace().collect()
}

/// `argv(line)` with each `{}` in it replaced by the next of `paths`, whole: a path with a
/// space in it stays one argument.
pub fn argv_with<'a>(line: &'a str, paths: &[&'a dyn AsRef<std::path::Path>]) -> Vec<&'a str> {
    let mut paths = paths.iter().copied();
    let args = line
        .split_whitespace()
        .map(|word| {
            if word != "{}" {
                return word;
            }
            let path: &'a std::path::Path =
                AsRef::as_ref(paths.next().expect("a path for each {}"));
            path.to_str().expect("a UTF-8 path")
        })
        .collect();
    assert!(paths.next().is_none(), "more paths than {{}} in {line:?}");
    args
}

/// Runs the `quadmppi` binary with `args`.
#[cfg(feature = "cli")]
pub fn quadmppi(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_quadmppi"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// Runs `args` and returns (exit code, stdout, stderr), asserting no panic and a UTF-8
/// stdout.
#[cfg(feature = "cli")]
pub fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = quadmppi(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    let stdout = String::from_utf8(out.stdout)
        .unwrap_or_else(|e| panic!("{args:?}: stdout is not UTF-8: {e}"));
    (out.status.code(), stdout, stderr)
}

/// Runs `args`, asserting exit code 0 (and no panic); returns (stdout, stderr).
#[cfg(feature = "cli")]
pub fn run_ok(args: &[&str]) -> (String, String) {
    let (code, stdout, stderr) = run(args);
    assert_eq!(code, Some(0), "{args:?}: {stderr}");
    (stdout, stderr)
}

/// The scenario file `scenarios/NAME.toml` shipped with the crate.
#[cfg(feature = "harness")]
pub fn shipped_scenario(name: &str) -> quadmppi::config::Scenario {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
    quadmppi::scenario_file::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Flies `scenario` to its end on `backend`; returns the summary and the backend's name.
#[cfg(feature = "harness")]
pub fn fly_on_backend(
    scenario: &quadmppi::config::Scenario,
    backend: Box<dyn RolloutBackend>,
) -> (quadmppi::sim::FlightSummary, &'static str) {
    let kind = backend.info().kind.name();
    let mut controller = quadmppi::controller::Controller::new(scenario, backend).unwrap();
    let summary = quadmppi::sim::fly(scenario, &mut controller, |_| {}).unwrap();
    (summary, kind)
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
            r <= rel
                || (a.is_infinite() && e.is_infinite() && a.signum() == e.signum())
                || (a.is_nan() && e.is_nan()),
            "{what}[{i}]: actual {a:e}, expected {e:e}, difference {diff:e} (relative {r:e} > {rel:e})"
        );
    }
    worst
}

/// Luminance variance of an image: a blank (single-colour) picture has none.
pub fn luminance_variance(img: &image::RgbImage) -> f64 {
    let lum: Vec<f64> = img
        .pixels()
        .map(|p| (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0)
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    lum.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lum.len() as f64
}

/// Asserts `path` decodes as an image of `size` whose luminance variance exceeds `floor`.
pub fn assert_image(path: &std::path::Path, size: (u32, u32), floor: f64) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    assert_eq!(img.dimensions(), size, "{}", path.display());
    let v = luminance_variance(&img);
    assert!(
        v > floor,
        "{} looks blank: luminance variance {v}",
        path.display()
    );
}

/// One backend of the test matrix by name: `cpu_lanes` (f32x8 lanes on every thread),
/// `cpu_scalar` (the scalar twins, one thread) or `gpu` (`None` when it may be skipped;
/// built only with the `gpu` feature).
pub fn matrix_backend(name: &str) -> Option<Box<dyn RolloutBackend>> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    match name {
        "cpu_lanes" => Some(Box::new(CpuBackend::with_path(CpuPath::Lanes, threads))),
        "cpu_scalar" => Some(Box::new(CpuBackend::with_path(CpuPath::Scalar, 1))),
        #[cfg(feature = "gpu")]
        "gpu" => gpu_backend().map(|g| Box::new(g) as Box<dyn RolloutBackend>),
        other => panic!("no backend named {other}"),
    }
}

/// Writes a behaviour test once for every backend: `backend_tests! { fn name(make) { … } }`
/// gives the tests `name::cpu_lanes`, `name::cpu_scalar` and `name::gpu`, where `make` is
/// a `Fn() -> Option<Box<dyn RolloutBackend>>` making a fresh backend of that kind. A
/// missing GPU then shows as one skipped test (or fails, see `gpu_backend`); without the
/// `gpu` feature there is no `name::gpu`. A new backend is one more test here and one more
/// arm in `matrix_backend`.
#[allow(unused_macros)] // Each test binary uses its own subset, as with the functions.
macro_rules! backend_tests {
    ($(fn $name:ident($make:ident) $body:block)*) => {$(
        mod $name {
            #[allow(unused_imports)] // The body uses what it needs of the parent module.
            use super::*;

            fn run(backend: &'static str) {
                let $make = move || crate::common::matrix_backend(backend);
                $body
            }

            #[test]
            fn cpu_lanes() {
                run("cpu_lanes")
            }

            #[test]
            fn cpu_scalar() {
                run("cpu_scalar")
            }

            #[cfg(feature = "gpu")]
            #[test]
            fn gpu() {
                run("gpu")
            }
        }
    )*};
}

/// The Rust twin of the reduction the GPU runs over one batch's `costs` at `temperature`:
/// blocks of `NOISE_SAMPLES` × the noise pass's workgroup (default workgroup size) reduced
/// by `reduce_block`, relative to their own smallest cost for plain weighting with a fixed
/// λ and to the batch's otherwise, then combined by `combine_blocks`. Its statistics and
/// update Δu.
#[cfg(feature = "gpu")]
pub fn gpu_block_reduction(
    costs: &[f32],
    batch: &quadmppi::backend::RolloutBatch<'_>,
    temperature: f64,
) -> (
    quadmppi::kernels::reduce::WeightStats,
    Vec<quadmppi::state::ControlF32>,
) {
    use quadmppi::backend::gpu::{noise_workgroup_size, DEFAULT_WORKGROUP_SIZE};
    use quadmppi::kernels::batch::NOISE_SAMPLES;
    use quadmppi::kernels::reduce::{combine_blocks, cost_range, reduce_block, Weighting};
    let block = NOISE_SAMPLES * noise_workgroup_size(DEFAULT_WORKGROUP_SIZE) as usize;
    let own = batch.weighting == Weighting::Plain && batch.ess_target <= 0.0;
    let (min, _, _) = cost_range(costs);
    let blocks: Vec<_> = costs
        .chunks(block)
        .enumerate()
        .map(|(b, c)| {
            let first = (b * block) as u32;
            reduce_block(
                c,
                first,
                (!own).then_some(min),
                temperature,
                &batch.rollout,
                &batch.knots,
            )
        })
        .collect();
    let mut update = vec![[0.0f32; 4]; batch.rollout.horizon as usize];
    let stats = combine_blocks(&blocks, temperature, &mut update);
    (stats, update)
}

/// The position (m) of reference state `x`, to place an obstacle on the path.
pub fn position_of(x: &StateF32) -> [f64; 3] {
    [x[0] as f64, x[1] as f64, x[2] as f64]
}

/// A sphere of `radius_m` at `position_m`, moving at `velocity_m_s`.
pub fn sphere(position_m: [f64; 3], velocity_m_s: [f64; 3], radius_m: f64) -> ObstacleConfig {
    ObstacleConfig {
        kind: ObstacleKind::Sphere,
        position_m,
        velocity_m_s,
        radius_m,
        height_m: 0.0,
    }
}

/// A standing cylinder of `radius_m` and `height_m` on the ground at `base_m`.
pub fn cylinder(base_m: [f64; 3], radius_m: f64, height_m: f64) -> ObstacleConfig {
    ObstacleConfig {
        kind: ObstacleKind::Cylinder,
        position_m: base_m,
        velocity_m_s: [0.0; 3],
        radius_m,
        height_m,
    }
}

/// The scalar twin's cost of sample `sample` of `batch` under the disturbance acceleration
/// `disturbance` (m/s², world frame): `rollout`, the reference the backends'
/// costs are checked against.
pub fn twin_cost(batch: &RolloutBatch<'_>, sample: u32, disturbance: &[f32; 3]) -> f32 {
    let RolloutBatch {
        state,
        nominal,
        reference,
        obstacles,
        knots,
        rollout,
        dynamics,
        cost,
        ..
    } = batch;
    quadmppi::kernels::rollout::rollout(
        sample,
        state,
        nominal,
        reference,
        obstacles,
        knots,
        disturbance,
        rollout,
        dynamics,
        cost,
        |_, _| {},
    )
}

/// `twin_cost` of every sample of `batch`, under the batch's own disturbance.
pub fn twin_costs(batch: &RolloutBatch<'_>) -> Vec<f32> {
    (0..batch.rollout.samples)
        .map(|s| twin_cost(batch, s, &batch.disturbance_m_s2))
        .collect()
}

/// Asserts `err` refuses `samples` ("K = 5 samples", or "3 vehicles × K = 5 samples")
/// because their cost buffer of `bytes` bytes is over `adapter`'s storage binding size
/// `limit`, with the backend's exact message.
pub fn assert_cost_buffer_refused(
    err: BackendError,
    samples: &str,
    bytes: usize,
    limit: u64,
    adapter: &str,
) {
    let reason = format!(
        "{samples} need {bytes} bytes for the cost buffer, more than this adapter's max_storage_buffer_binding_size of {limit} bytes ({adapter})"
    );
    assert_eq!(
        err,
        BackendError::TooLarge {
            what: "mppi.samples",
            limit,
            reason
        }
    );
}

/// Moves `state` by random offsets of up to ±`position_m` in each position and
/// ±`velocity_m_s` in each velocity, drawn from `rng` axis by axis (x position, x
/// velocity, then y, then z).
pub fn perturb<R: Rng>(state: &mut StateF32, rng: &mut R, position_m: f32, velocity_m_s: f32) {
    for i in 0..3 {
        state[i] += rng.random_range(-position_m..position_m);
        state[7 + i] += rng.random_range(-velocity_m_s..velocity_m_s);
    }
}

/// `n` random controls about the hover thrust `hover` (N): each a thrust within ±1 N of it
/// and roll and pitch rates within ±0.5 rad/s drawn from `rng`, then the yaw rate
/// `yaw_rate(rng)`.
pub fn random_nominal<R: Rng>(
    rng: &mut R,
    n: usize,
    hover: f32,
    mut yaw_rate: impl FnMut(&mut R) -> f32,
) -> Vec<ControlF32> {
    (0..n)
        .map(|_| {
            [
                hover + rng.random_range(-1.0..1.0),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                yaw_rate(rng),
            ]
        })
        .collect()
}
