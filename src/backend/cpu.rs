//! The native CPU backend: the kernels' CPU twins over every sample.

use super::{BackendError, BackendInfo, BackendKind, RolloutBackend, RolloutBatch};
use crate::kernels::reduce::{softmax_weights, weighted_noise_sum, WeightStats};
use crate::kernels::rollout::rollout;
use crate::state::ControlF32;

/// Runs rollouts on the CPU; buffers grow with K and are reused across steps.
pub struct CpuBackend {
    info: BackendInfo,
    costs: Vec<f32>,
    weights: Vec<f32>,
}

impl Default for CpuBackend {
    fn default() -> Self {
        Self::new()
    }
}

impl CpuBackend {
    /// A backend with empty buffers (they grow on the first batch).
    pub fn new() -> Self {
        Self {
            info: BackendInfo {
                kind: BackendKind::Cpu,
                adapter: cpu_model_name(),
                device_type: "Cpu".to_string(),
            },
            costs: Vec::new(),
            weights: Vec::new(),
        }
    }
}

/// The CPU's model name from /proc/cpuinfo, or the architecture where that is unavailable.
fn cpu_model_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

impl RolloutBackend for CpuBackend {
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
        if batch.nominal.len() < n || batch.reference.len() < n + 1 || update.len() < n {
            return Err(BackendError::TooLarge(format!(
                "batch needs {n} nominal controls and {} reference samples (got {} and {})",
                n + 1,
                batch.nominal.len(),
                batch.reference.len()
            )));
        }
        if self.costs.len() != k {
            self.costs.resize(k, 0.0);
            self.weights.resize(k, 0.0);
        }
        for (sample, cost) in self.costs.iter_mut().enumerate() {
            *cost = rollout(
                sample as u32,
                batch.state,
                batch.nominal,
                batch.reference,
                &batch.rollout,
                &batch.dynamics,
                &batch.cost,
                |_, _| {},
            );
        }
        let stats = softmax_weights(
            &self.costs,
            batch.weighting,
            batch.lambda,
            &mut self.weights,
        );
        if stats.all_nonfinite(k) {
            update[..n].fill([0.0; 4]);
        } else {
            weighted_noise_sum(&self.weights, &batch.rollout, &mut update[..n]);
        }
        Ok(stats)
    }

    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        if out.len() != self.costs.len() {
            return Err(BackendError::TooLarge(format!(
                "last batch had {} samples, buffer holds {}",
                self.costs.len(),
                out.len()
            )));
        }
        out.copy_from_slice(&self.costs);
        Ok(())
    }
}
