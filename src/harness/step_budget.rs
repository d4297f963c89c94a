//! What one control step will cost, estimated before a flight: a batch the machine's
//! memory cannot hold is refused, and a step likely slower than the control period is
//! warned of, before anything is allocated for it.
//!
//! The memory is the CPU backend's own sizing of its buffers
//! ([`crate::backend::cpu::batch_bytes`]) plus what the pictures' snapshots copy; the time
//! comes from a short calibration: a few steps at up to [`CALIBRATION_SAMPLES`] samples on
//! the backend itself, scaled by K. The GPU backend checks its batch against the adapter's
//! limits itself ([`crate::backend::gpu::GpuBackend::check_capacity`]), so only the CPU's
//! steps are estimated here.

use crate::backend::cpu::{batch_bytes, CpuPath};
use crate::backend::{BackendKind, RolloutBackend};
use crate::controller::ControlError;

/// Below this many sample-steps (K·N) per control step no calibration runs: such a step
/// takes milliseconds on any CPU the lanes run on, and the flight starts at once.
pub const CALIBRATE_ABOVE_SAMPLE_STEPS: usize = 1 << 19;

/// The most samples the calibration steps use; K is scaled from there.
pub const CALIBRATION_SAMPLES: usize = 1 << 14;

/// The memory this machine has free for a step, in bytes, and where that was read:
/// `MemAvailable` (else `MemTotal`) of `/proc/meminfo` on Linux; `None` where neither can
/// be read (other systems), and then no batch is refused for memory.
pub fn available_memory() -> Option<(u64, &'static str)> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|rest| rest.trim().strip_suffix("kB"))
            .and_then(|kb| kb.trim().parse::<u64>().ok())
            .map(|kb| kb * 1024)
    };
    field("MemAvailable:")
        .map(|b| (b, "MemAvailable in /proc/meminfo"))
        .or_else(|| field("MemTotal:").map(|b| (b, "MemTotal in /proc/meminfo")))
}

/// The memory (bytes) one CPU control step of `samples` × `horizon` holds: the backend's
/// buffers, and with `pictures` the costs and sort order a snapshot copies (8 bytes a
/// sample).
pub fn cpu_step_bytes(samples: usize, horizon: usize, pictures: bool) -> u64 {
    let snapshot = if pictures { samples * 8 } else { 0 };
    (batch_bytes(samples, horizon, CpuPath::Lanes) + snapshot) as u64
}

/// The memory (bytes) a flight of `steps` plant steps with horizon `horizon` holds in its
/// reference table ([`crate::reference::Reference::for_flight`]: each sample in f64 and
/// packed in f32 for the kernels), the one part of a flight that grows with its length.
pub fn reference_bytes(steps: usize, horizon: usize) -> u64 {
    ((steps + horizon + 2) * REFERENCE_BYTES_PER_SAMPLE) as u64
}

/// One reference sample: the state in f64 and packed in f32.
pub const REFERENCE_BYTES_PER_SAMPLE: usize =
    core::mem::size_of::<crate::state::State>() + core::mem::size_of::<crate::state::StateF32>();

/// Why `vehicles` flights of `steps` steps cannot hold their reference tables in the
/// `available` memory (read from `source`); `None` when they fit.
pub fn fleet_reference_refusal(
    vehicles: usize,
    steps: usize,
    horizon: usize,
    available: Option<(u64, &str)>,
) -> Option<String> {
    let (free, source) = available?;
    let bytes = vehicles as u64 * reference_bytes(steps, horizon);
    (bytes > free).then(|| {
        format!(
            "{vehicles} vehicles of {steps} steps need an estimated {} for their reference \
             tables ({} bytes a step each), over the {} free ({source})",
            gib(bytes),
            REFERENCE_BYTES_PER_SAMPLE,
            gib(free)
        )
    })
}

fn gib(bytes: u64) -> String {
    format!("{:.2} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// Why a step needing `bytes` cannot run with `available` bytes free (read from `source`),
/// worded to follow the sample count's name: `67108864 samples of N = 20 need an estimated
/// …`. `None` when it fits.
pub fn memory_refusal(
    samples: usize,
    horizon: usize,
    bytes: u64,
    available: Option<(u64, &str)>,
) -> Option<String> {
    let (free, source) = available?;
    (bytes > free).then(|| {
        format!(
            "{samples} samples of horizon {horizon} need an estimated {} per control step \
             on the CPU backend (costs, weights, kept noise and per-block sums), over the {} \
             free ({source})",
            gib(bytes),
            gib(free)
        )
    })
}

/// A calibrated estimate of one control step's wall time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTimeEstimate {
    /// Samples the calibration steps ran.
    pub calibration_samples: usize,
    /// Their median wall time (ms).
    pub calibration_ms: f64,
    /// Scaled to the flight's K (ms).
    pub estimated_ms: f64,
}

impl StepTimeEstimate {
    /// The warning for a step estimated over the control period `dt_s`, worded to follow
    /// the sample count's name; `None` when it fits.
    pub fn warning(&self, samples: usize, horizon: usize, dt_s: f64) -> Option<String> {
        let period_ms = dt_s * 1e3;
        (self.estimated_ms > period_ms).then(|| {
            format!(
                "{samples} samples of horizon {horizon}: a control step is estimated at {:.0} ms \
                 on the CPU backend ({:.2} ms measured at K = {}, scaled to K), over the {period_ms} \
                 ms control period; the flight will run about {} real time",
                self.estimated_ms,
                self.calibration_ms,
                self.calibration_samples,
                times_slower(self.estimated_ms / period_ms)
            )
        })
    }
}

/// How a step `ratio` times its period reads: "1.3 times slower than" under 10 (a whole
/// number would round 1.26 to "1x"), "2048 times slower than" above.
fn times_slower(ratio: f64) -> String {
    if ratio < 10.0 {
        format!("{ratio:.1} times slower than")
    } else {
        format!("{ratio:.0} times slower than")
    }
}

/// Times a few control steps on `backend` (a CPU one) at min(K, [`CALIBRATION_SAMPLES`])
/// samples and horizon `horizon` and scales them to `samples`; `None`, and no steps run,
/// for a GPU backend or a batch under [`CALIBRATE_ABOVE_SAMPLE_STEPS`]. Hands the backend
/// back; its buffers are refitted by the flight's first step, so the flight is unchanged.
pub fn calibrate_cpu_step(
    backend: Box<dyn RolloutBackend>,
    samples: usize,
    horizon: usize,
) -> Result<(Option<StepTimeEstimate>, Box<dyn RolloutBackend>), ControlError> {
    if backend.info().kind != BackendKind::Cpu || samples * horizon <= CALIBRATE_ABOVE_SAMPLE_STEPS
    {
        return Ok((None, backend));
    }
    let k = samples.min(CALIBRATION_SAMPLES);
    let (row, backend) =
        crate::harness::bench::time_controller_steps(backend, "lanes", k, horizon, 2)?;
    let estimate = StepTimeEstimate {
        calibration_samples: k,
        calibration_ms: row.ms_per_iter_median,
        estimated_ms: row.ms_per_iter_median * samples as f64 / k as f64,
    };
    Ok((Some(estimate), backend))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_over_the_free_memory_is_refused_with_its_numbers() {
        let bytes = cpu_step_bytes(1 << 26, 256, false);
        // 512 MiB of costs and weights, 2 GiB of block sums, 64 MiB of temperature sums.
        assert_eq!(bytes, (1 << 29) + (1 << 31) + (1 << 26));
        assert_eq!(
            memory_refusal(
                1 << 26,
                256,
                bytes,
                Some((1 << 31, "MemAvailable in /proc/meminfo"))
            ),
            Some(
                "67108864 samples of horizon 256 need an estimated 2.56 GiB per control step on \
                 the CPU backend (costs, weights, kept noise and per-block sums), over the 2.00 \
                 GiB free (MemAvailable in /proc/meminfo)"
                    .to_string()
            )
        );
        assert_eq!(
            memory_refusal(1 << 26, 256, bytes, Some((1 << 32, "x"))),
            None
        );
        assert_eq!(memory_refusal(1 << 26, 256, bytes, None), None);
        // The pictures' snapshot copies 8 bytes a sample more.
        assert_eq!(
            cpu_step_bytes(500, 20, true),
            cpu_step_bytes(500, 20, false) + 4000
        );
    }

    #[test]
    fn a_step_over_the_period_is_warned_of_with_what_was_measured() {
        let e = StepTimeEstimate {
            calibration_samples: 16384,
            calibration_ms: 25.0,
            estimated_ms: 25.0 * 4096.0,
        };
        assert_eq!(
            e.warning(1 << 26, 20, 0.05).as_deref(),
            Some(
                "67108864 samples of horizon 20: a control step is estimated at 102400 ms on the \
                 CPU backend (25.00 ms measured at K = 16384, scaled to K), over the 50 ms \
                 control period; the flight will run about 2048 times slower than real time"
            )
        );
        // Just over the period: a whole number would say "1x".
        let near = StepTimeEstimate {
            estimated_ms: 63.0,
            ..e
        };
        assert!(near
            .warning(1 << 26, 20, 0.05)
            .unwrap()
            .ends_with("the flight will run about 1.3 times slower than real time"));
        let fits = StepTimeEstimate {
            estimated_ms: 49.0,
            ..e
        };
        assert_eq!(fits.warning(1 << 26, 20, 0.05), None);
    }

    #[test]
    fn a_fleet_whose_references_do_not_fit_is_refused() {
        assert_eq!(reference_bytes(8000, 20), 8022 * 156);
        assert_eq!(
            fleet_reference_refusal(4096, 1_000_000, 20, Some((16 << 30, "MemTotal in /proc/meminfo")))
                .as_deref(),
            Some(
                "4096 vehicles of 1000000 steps need an estimated 595.11 GiB for their reference \
                 tables (156 bytes a step each), over the 16.00 GiB free (MemTotal in /proc/meminfo)"
            )
        );
        assert_eq!(
            fleet_reference_refusal(8, 8000, 20, Some((16 << 30, "x"))),
            None
        );
    }

    #[test]
    fn memory_is_read_on_linux() {
        if cfg!(target_os = "linux") {
            let (bytes, source) = available_memory().expect("/proc/meminfo");
            assert!(bytes > 1 << 20 && source.ends_with("in /proc/meminfo"));
        }
    }
}
