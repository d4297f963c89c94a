//! Replaying a step's rollouts for pictures: the batch's inputs kept while recording is
//! on, and the best rollouts and the nominal's prediction traced from them.

use super::{ControlError, Controller, VehicleControl};
use crate::kernels::cost::CostParams;
use crate::kernels::rollout::RolloutParams;
use crate::state::{ControlF32, StateF32};

/// The inputs of one batch, enough to replay any of its rollouts.
#[derive(Clone, Debug)]
pub(super) struct SavedBatch {
    state: StateF32,
    nominal: Vec<ControlF32>,
    reference: Vec<StateF32>,
    obstacles: Vec<crate::kernels::obstacles::Obstacle>,
    rollout: RolloutParams,
    disturbance_m_s2: [f32; 3],
}

/// One rollout of a batch, replayed: its cost and the positions it passed through.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutTrace {
    /// Sample index k.
    pub sample: u32,
    /// Total cost (`f32::INFINITY` when not finite).
    pub cost: f32,
    /// Position after each horizon step (m, world).
    pub positions: Vec<[f32; 3]>,
}

/// The best rollouts of one step, the nominal's prediction and the reference slice.
#[derive(Clone, Debug)]
pub struct BatchSnapshot {
    /// Lowest-cost rollouts, best first.
    pub best: Vec<RolloutTrace>,
    /// The nominal sequence flown without noise, before this step's update.
    pub nominal: Vec<[f32; 3]>,
    /// Reference positions of the slice (N + 1, the current one first).
    pub reference: Vec<[f32; 3]>,
    /// When each horizon step ends (s after the step's state): the times of the positions
    /// above (after the reference's first). Equal steps of the control period unless
    /// `mppi.horizon_s` asks for a growing schedule.
    pub knot_times_s: Vec<f32>,
}

impl VehicleControl {
    /// Keeps the prepared batch's inputs while recording is on.
    pub(super) fn save_batch(&mut self) {
        if !self.record {
            return;
        }
        let rollout = self.rollout_params();
        let disturbance_m_s2 = self.disturbance_estimate();
        let saved = self.last_batch.get_or_insert_with(|| SavedBatch {
            state: self.measured_f32,
            nominal: Vec::new(),
            reference: Vec::new(),
            obstacles: Vec::new(),
            rollout,
            disturbance_m_s2,
        });
        saved.state = self.measured_f32;
        saved.rollout = rollout;
        saved.disturbance_m_s2 = disturbance_m_s2;
        saved.nominal.clone_from(&self.nominal);
        saved.reference.clone_from(&self.reference_slice);
        saved.obstacles.clone_from(&self.obstacles);
    }
}

impl Controller {
    /// Keeps each batch's inputs (a copy of N controls and N + 1 reference samples per
    /// step) so [`Controller::snapshot`] can replay its rollouts. Off by default, so a
    /// control step does no extra work unless pictures are asked for.
    pub fn record_batches(&mut self, on: bool) {
        self.vehicle.record = on;
        if !on {
            self.vehicle.last_batch = None;
        }
    }

    /// The `n` lowest-cost rollouts of the last step, replayed with the scalar kernel (the
    /// same counters give the same noise), plus the nominal's prediction. `None` unless
    /// [`Controller::record_batches`] was on for that step.
    pub fn snapshot(&mut self, n: usize) -> Result<Option<BatchSnapshot>, ControlError> {
        if self.vehicle.last_batch.is_none() {
            return Ok(None);
        }
        let mut costs = vec![0.0f32; self.vehicle.samples];
        self.backend.last_costs(&mut costs)?;
        Ok(self.replay_best(n, &costs))
    }

    /// [`Self::snapshot`] awaiting the costs' readback, as a browser needs.
    pub async fn snapshot_async(
        &mut self,
        n: usize,
    ) -> Result<Option<BatchSnapshot>, ControlError> {
        if self.vehicle.last_batch.is_none() {
            return Ok(None);
        }
        let mut costs = vec![0.0f32; self.vehicle.samples];
        self.backend.last_costs_async(&mut costs).await?;
        Ok(self.replay_best(n, &costs))
    }

    /// The `n` lowest of the last batch's `costs`, replayed (see [`Self::snapshot`]).
    fn replay_best(&self, n: usize, costs: &[f32]) -> Option<BatchSnapshot> {
        let v = &self.vehicle;
        let b = v.last_batch.as_ref()?;
        let mut order: Vec<u32> = (0..v.samples as u32).collect();
        order.sort_by(|&a, &c| costs[a as usize].total_cmp(&costs[c as usize]));
        let cost = CostParams {
            obstacle_count: b.obstacles.len() as u32,
            ..v.plan.cost
        };
        let replay = |sample: u32, rp: &RolloutParams| {
            let mut positions = Vec::with_capacity(v.horizon);
            let cost = crate::kernels::rollout::rollout(
                sample,
                &b.state,
                &b.nominal,
                &b.reference,
                &b.obstacles,
                &v.plan.knots,
                &b.disturbance_m_s2,
                rp,
                &v.plan.dynamics,
                &cost,
                |_, x: &StateF32| positions.push([x[0], x[1], x[2]]),
            );
            RolloutTrace {
                sample,
                cost,
                positions,
            }
        };
        let best = order
            .iter()
            .take(n)
            .map(|&k| replay(k, &b.rollout))
            .collect();
        let noiseless = RolloutParams {
            sigma: [0.0; 4],
            ..b.rollout
        };
        let nominal = replay(0, &noiseless).positions;
        let reference = b.reference.iter().map(|r| [r[0], r[1], r[2]]).collect();
        Some(BatchSnapshot {
            best,
            nominal,
            reference,
            knot_times_s: v.plan.knots.iter().map(|k| k.end_s).collect(),
        })
    }
}
