//! What a control step gives back: its control, how it went, and why it failed.

use crate::backend::BackendError;
use crate::config::ConfigError;
use crate::state::State;
use serde::Serialize;

/// Why a control step produced no control.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// The measured state has a NaN or infinite component.
    #[error("the measured state is not finite: {0:?}")]
    NonFiniteState(State),
    /// The measured attitude quaternion's norm is too far from 1 to be an attitude (see
    /// [`crate::state::QUATERNION_NORM_TOLERANCE`]); a near-unit one is normalised instead.
    #[error("state.q: {0}")]
    QuaternionNorm(#[from] crate::state::QuaternionNormError),
    /// The time given to [`Controller::step`](super::Controller::step) is NaN or infinite.
    #[error("the step time must be finite (got {0})")]
    NonFiniteTime(f64),
    /// The time given to a step is not later than the last step's (see `StepClock`).
    #[error("the step time must advance: t = {t_s} s after the last step's t = {last_s} s")]
    TimeNotAdvancing {
        /// The last accepted step's time (s).
        last_s: f64,
        /// The refused step's time (s).
        t_s: f64,
    },
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The backend failed.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The flight was stopped by [`crate::harness::sim::interrupt`] (e.g. on Ctrl-C).
    #[error("interrupted")]
    Interrupted,
}

/// A controller's clock, which only moves forward: its delay line, observer and warm
/// start assume one period between steps. A step's time is checked when it starts and
/// kept once it finishes, so a step refused on the way (a fleet's other vehicle's bad
/// state) leaves the last time as it was.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct StepClock {
    started: f64,
    last: Option<f64>,
}

impl StepClock {
    /// Starts a step at `t_s`: refused at or before the last finished one's.
    pub(crate) fn start(&mut self, t_s: f64) -> Result<(), ControlError> {
        if let Some(last_s) = self.last.filter(|&last| t_s <= last) {
            return Err(ControlError::TimeNotAdvancing { last_s, t_s });
        }
        self.started = t_s;
        Ok(())
    }

    /// The step started last has finished.
    pub(crate) fn finish(&mut self) {
        self.last = Some(self.started);
    }
}

/// How one control step went.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StepStats {
    /// Smallest rollout cost (NaN when no rollout was finite).
    pub min_cost: f32,
    /// Effective sample size of the weights, 1/Σw² (1 ≤ ESS ≤ K; 0 when none was finite).
    pub effective_sample_size: f32,
    /// Rollouts whose cost or state went non-finite (NaN or infinite) without colliding.
    /// Until `collided_samples` existed this counted collided rollouts too.
    pub nonfinite_samples: u32,
    /// Rollouts that collided with an obstacle (grown by the vehicle radius). Both kinds get
    /// zero weight.
    pub collided_samples: u32,
    /// True when every rollout was non-finite, or the update was, and the previous
    /// nominal was kept unchanged.
    pub kept_previous_nominal: bool,
    /// True when, with `mppi.recovery` on, the recovery controller's command was applied
    /// and the nominal restarted from it: the update was unusable (every rollout
    /// non-finite or colliding, or a non-finite update), or the vehicle was lost (see
    /// `crate::recovery::is_lost`).
    pub recovered: bool,
    /// The temperature the weights used (cost units; see `WeightStats::temperature`).
    pub temperature: f32,
    /// True when the control came out non-finite and the documented safe action (hover
    /// thrust m·g, zero body rates) was applied instead. Never true for a valid scenario
    /// in practice; it guards the plant against any NaN.
    pub safe_action: bool,
    /// Optimisation passes (batches of K rollouts) this step ran: `mppi.iterations`, or
    /// `mppi.warm_start_iterations` on a warm-starting step.
    pub passes: u32,
    /// The disturbance observer's estimate of the unmodelled acceleration across the
    /// thrust axis (m/s², world frame) this step's rollouts added to their dynamics; zero
    /// with `observer.enabled` off.
    pub disturbance_m_s2: [f32; 3],
    /// The observer's estimate of the thrust the plant gives per newton the model expects
    /// (below 1 for a plant heavier than the model), by which this step's thrust command
    /// was divided; 1 with `observer.enabled` off (0 in a default `StepStats`).
    pub thrust_efficiency: f32,
}

/// The result of one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// The control to apply: thrust (N) and body-rate commands (rad/s), clipped.
    pub control: [f64; 4],
    /// The altitude PID's thrust correction (N), before clipping.
    pub pid_thrust: f64,
    /// How the step went.
    pub stats: StepStats,
}
