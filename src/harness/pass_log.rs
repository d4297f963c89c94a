//! Per-pass device times of every batch a controller runs, for `quadmppi bench`: a backend
//! wrapper that keeps [`RolloutBackend::last_pass_ms`] after each batch or fleet, and
//! hands the backend back afterwards.

use crate::backend::{BackendError, BackendInfo, RolloutBackend, RolloutBatch};
use crate::kernels::reduce::WeightStats;
use crate::state::ControlF32;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};

/// The per-pass times (stage name, ms) of one batch.
pub type Passes = Vec<(&'static str, f64)>;

type Slot = Arc<Mutex<Option<Box<dyn RolloutBackend>>>>;

/// The log of a wrapped backend: what each batch's passes took.
pub struct PassLog {
    backend: Slot,
    batches: Arc<Mutex<Vec<Passes>>>,
}

/// The wrapper the controller owns; forwards every call.
struct Recorder {
    backend: Slot,
    info: BackendInfo,
    batches: Arc<Mutex<Vec<Passes>>>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Recorder {
    fn with<R>(&self, f: impl FnOnce(&mut dyn RolloutBackend) -> R) -> R {
        let mut slot = lock(&self.backend);
        f(slot
            .as_mut()
            .expect("the backend is taken back only after its controller")
            .as_mut())
    }

    fn record(&self) {
        if let Some(p) = self.with(|b| b.last_pass_ms()) {
            lock(&self.batches).push(p);
        }
    }
}

impl RolloutBackend for Recorder {
    fn info(&self) -> &BackendInfo {
        &self.info
    }

    fn run_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        update: &mut [ControlF32],
    ) -> Result<WeightStats, BackendError> {
        let stats = self.with(|b| b.run_batch(batch, update))?;
        self.record();
        Ok(stats)
    }

    fn run_fleet(
        &mut self,
        batches: &[RolloutBatch<'_>],
        updates: &mut [ControlF32],
        stats: &mut [WeightStats],
    ) -> Result<(), BackendError> {
        self.with(|b| b.run_fleet(batches, updates, stats))?;
        self.record();
        Ok(())
    }

    fn last_costs(&mut self, out: &mut [f32]) -> Result<(), BackendError> {
        self.with(|b| b.last_costs(out))
    }

    fn last_kernel_ms(&self) -> Option<f64> {
        self.with(|b| b.last_kernel_ms())
    }

    fn last_pass_ms(&self) -> Option<Passes> {
        self.with(|b| b.last_pass_ms())
    }
}

impl PassLog {
    /// Wraps `backend`: give the first to the controller, and the log back to
    /// [`PassLog::finish`] with it.
    pub fn wrap(backend: Box<dyn RolloutBackend>) -> (Box<dyn RolloutBackend>, PassLog) {
        let info = backend.info().clone();
        let slot: Slot = Arc::new(Mutex::new(Some(backend)));
        let batches = Arc::new(Mutex::new(Vec::new()));
        let recorder = Recorder {
            backend: slot.clone(),
            info,
            batches: batches.clone(),
        };
        (
            Box::new(recorder),
            PassLog {
                backend: slot,
                batches,
            },
        )
    }

    /// Takes the wrapped backend back from `wrapper` (what the controller hands back) with
    /// every batch's passes, in order.
    pub fn finish(
        self,
        wrapper: Box<dyn RolloutBackend>,
    ) -> (Box<dyn RolloutBackend>, Vec<Passes>) {
        drop(wrapper);
        let backend = lock(&self.backend)
            .take()
            .expect("finish runs once, after the controller");
        let batches = std::mem::take(&mut *lock(&self.batches));
        (backend, batches)
    }
}

/// Each stage's median time (ms) over `batches`; `None` when none was measured.
pub fn median_pass_ms(batches: &[Passes]) -> Option<BTreeMap<String, f64>> {
    let mut by_stage: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for (name, ms) in batches.iter().flatten() {
        by_stage.entry(name.to_string()).or_default().push(*ms);
    }
    (!by_stage.is_empty()).then(|| {
        by_stage
            .into_iter()
            .map(|(name, mut v)| (name, crate::harness::sim::quantile(&mut v, 0.5)))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::cpu::CpuBackend;

    /// A backend that reports fixed pass times and counts its batches.
    struct Fake {
        info: BackendInfo,
        batches: u32,
    }

    impl RolloutBackend for Fake {
        fn info(&self) -> &BackendInfo {
            &self.info
        }
        fn run_batch(
            &mut self,
            _: &RolloutBatch<'_>,
            _: &mut [ControlF32],
        ) -> Result<WeightStats, BackendError> {
            self.batches += 1;
            Ok(WeightStats::default())
        }
        fn last_costs(&mut self, _: &mut [f32]) -> Result<(), BackendError> {
            Ok(())
        }
        fn last_pass_ms(&self) -> Option<Passes> {
            Some(vec![("rollout", self.batches as f64), ("combine", 0.5)])
        }
    }

    #[test]
    fn the_log_keeps_every_batch_and_hands_the_backend_back() {
        let info = CpuBackend::new().info().clone();
        let (mut wrapped, log) = PassLog::wrap(Box::new(Fake { info, batches: 0 }));
        let scenario = crate::presets::Preset::Circle.scenario();
        let x = [0.0f32; crate::state::NX];
        let nominal = vec![[0.0f32; 4]; 20];
        let reference = vec![[0.0f32; crate::state::NX]; 21];
        let batch = RolloutBatch {
            state: &x,
            nominal: &nominal,
            reference: &reference,
            obstacles: &[],
            rollout: crate::kernels::rollout::RolloutParams::from_config(
                &scenario.mppi,
                &scenario.cost,
                0,
                [0.0; 4],
            ),
            dynamics: scenario.model.to_kernel(),
            cost: scenario.cost_params(),
            weighting: scenario.mppi.weighting,
            lambda: 0.05,
            ess_target: 0.0,
        };
        let mut update = vec![[0.0f32; 4]; 20];
        for _ in 0..3 {
            wrapped.run_batch(&batch, &mut update).unwrap();
        }
        let (backend, batches) = log.finish(wrapped);
        assert_eq!(backend.last_pass_ms().unwrap()[0], ("rollout", 3.0));
        assert_eq!(batches.len(), 3);
        let medians = median_pass_ms(&batches).unwrap();
        assert_eq!(medians["rollout"], 2.0);
        assert_eq!(medians["combine"], 0.5);
        assert_eq!(median_pass_ms(&[]), None);
    }
}
