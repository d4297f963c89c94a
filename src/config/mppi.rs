//! Sampling and weighting, and their packing into the kernels' sampling parameters.

use super::*;

/// The temperature λ of the weighting: fixed, or found each step from that step's costs.
///
/// In TOML and on the command line a number is a fixed λ and `"auto"` the adaptive one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lambda {
    /// A fixed λ (dimensionless for `normalized` weighting, cost units for `plain`).
    Fixed(f64),
    /// Each step, the plain temperature (cost units) whose weights have an effective
    /// sample size of [`MppiConfig::ess_target_samples`]; the weighting mode is then moot.
    Auto,
}

impl Lambda {
    /// Parses `auto` or a positive finite number (the CLI's and the TOML string form).
    pub fn parse(s: &str) -> Result<Self, String> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(Lambda::Auto);
        }
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(Lambda::Fixed(v)),
            Ok(v) => Err(format!(
                "must be a positive finite number or \"auto\" (got {v})"
            )),
            Err(_) => Err(format!(
                "must be a positive number or \"auto\" (got \"{s}\")"
            )),
        }
    }
}

impl std::fmt::Display for Lambda {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lambda::Fixed(v) => write!(f, "{v}"),
            Lambda::Auto => f.write_str("auto"),
        }
    }
}

impl Serialize for Lambda {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Lambda::Fixed(v) => s.serialize_f64(*v),
            Lambda::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Lambda {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Lambda;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a positive number or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Lambda, E> {
                Ok(Lambda::Fixed(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Lambda, E> {
                if v == "auto" {
                    Ok(Lambda::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Sampling and weighting.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MppiConfig {
    /// Number of rollouts K per control step. Default 500.
    pub samples: usize,
    /// Horizon N (steps of `model.dt_s`), when `horizon_s` is 0. Default 20 (1 s).
    pub horizon: usize,
    /// Look-ahead (s); above 0 it replaces `horizon`: the first step is `model.dt_s`, each
    /// next one `step_growth` times longer up to `max_step_s`, until the steps reach this
    /// (the last takes what is left). Default 0 (`horizon` steps of `model.dt_s`).
    pub horizon_s: f64,
    /// With `horizon_s`: each horizon step's length over the one before, at least 1.
    /// Default 1 (equal steps).
    pub step_growth: f64,
    /// With `horizon_s`: the longest step (s), at least `model.dt_s`; 0 leaves the growth
    /// unbounded (each step must still be at most `model.rate_time_constant_s`). Default 0.
    pub max_step_s: f64,
    /// Make the cost weights, the smoothness penalty, the time decay and
    /// `noise_correlation` per [`WEIGHT_PERIOD_S`] (0.05 s) of flight instead of per step,
    /// so they mean the same at any `model.dt_s` and along a schedule of unequal steps: a
    /// step's cost is weighted by its length over 0.05 s, the smoothness penalty acts on
    /// the commands' rate of change, the decay on time, and the noise is a process whose
    /// correlation over 0.05 s is `noise_correlation`. At a uniform 0.05 s both forms are
    /// the same bit for bit. Default false (per step, the paper's).
    pub rate_independent: bool,
    /// Temperature λ: a number (dimensionless for `normalized`, cost units for `plain`) or
    /// `"auto"`. Default 0.05.
    pub lambda: Lambda,
    /// With `lambda = "auto"`: the effective sample size to aim for, as a fraction of K.
    /// Default 0.02.
    pub ess_target: f64,
    /// With `lambda = "auto"`: the least effective sample size aimed for (samples), so a
    /// small K still averages enough rollouts. Default 32.
    pub ess_min_samples: f64,
    /// How costs become weights. Default `normalized` (the paper's code).
    pub weighting: Weighting,
    /// Noise standard deviation per channel: thrust (N), body rates (rad/s). Circle:
    /// 2.8 0.7 0.7 0.5.
    pub noise_sigma: [f64; 4],
    /// Correlation α ∈ [0, 1) of the noise between consecutive horizon steps (over 0.05 s
    /// with `rate_independent`): smooth exploration, `α·previous + √(1 − α²)·fresh` per
    /// step (σ is kept). Default 0 (white, the paper's).
    pub noise_correlation: f64,
    /// Scale of the noise at the first horizon step, in (0, 1]: below 1 the applied control
    /// explores less (less chatter) while later steps explore fully. Default 1 (the paper's).
    pub first_step_noise: f64,
    /// What a step does when its update is unusable (every rollout non-finite or colliding,
    /// or a non-finite update): `false` keeps the previous nominal (the paper's safety net);
    /// `true` hands the plant the recovery controller's command (a level-attitude PD on the
    /// reference) and restarts the nominal from it. With `true` the recovery controller also
    /// flies while the vehicle is lost (over 1 m off the reference or tilted over 80°) until
    /// it is back within 0.5 m and 30° (`crate::recovery`). Default false.
    pub recovery: bool,
    /// Noise seed; the same seed gives a bit-identical run. Default 0.
    pub seed: u64,
    /// Optimisation passes per control step, in 1..=[`MAX_ITERATIONS`]: each pass samples
    /// K rollouts around the nominal the previous pass updated, so the command of one step
    /// reflects several weighted averages. Each pass costs a batch. Default 1 (the paper's).
    pub iterations: usize,
    /// Passes of the first control step, and of the first step after the recovery
    /// controller hands the vehicle back: the nominal, which starts at hover (or at the
    /// recovery command), converges on the first state before any command is applied, so a
    /// flight does not start with a swing. 0 runs `iterations` passes there too; at most
    /// [`MAX_ITERATIONS`]. Default 0 (the paper's).
    pub warm_start_iterations: usize,
    /// Weigh in, beside the K noisy rollouts, the shifted nominal flown without noise: a
    /// pass can then keep the nominal when the random samples are all worse. Default false.
    pub nominal_sample: bool,
    /// Weigh in the recovery controller's policy (`crate::recovery`) rolled out over the
    /// horizon by the model: a safe sequence the weighting can pick when the random samples
    /// are poor (small K, far off the path). Default false.
    pub recovery_sample: bool,
}

/// Longest look-ahead `mppi.horizon_s` accepts (s).
pub const MAX_HORIZON_S: f64 = 60.0;

/// Largest `mppi.step_growth`: beyond it a schedule leaps from fine to coarse in a step or
/// two.
pub const MAX_STEP_GROWTH: f64 = 4.0;

/// Most optimisation passes one control step may run (`mppi.iterations`,
/// `mppi.warm_start_iterations`).
pub const MAX_ITERATIONS: usize = 1000;

/// The paper's circle preset (its Table V and Section IV).
impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            samples: 500,
            horizon: 20,
            horizon_s: 0.0,
            step_growth: 1.0,
            max_step_s: 0.0,
            rate_independent: false,
            lambda: Lambda::Fixed(0.05),
            ess_target: 0.02,
            ess_min_samples: 32.0,
            weighting: Weighting::Normalized,
            noise_sigma: [2.8, 0.7, 0.7, 0.5],
            noise_correlation: 0.0,
            first_step_noise: 1.0,
            recovery: false,
            seed: 0,
            iterations: 1,
            warm_start_iterations: 0,
            nominal_sample: false,
            recovery_sample: false,
        }
    }
}

impl MppiConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return Err(bad(
                "mppi.samples",
                format!("must be in 1..={MAX_SAMPLES} (got {})", self.samples),
            ));
        }
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(bad(
                "mppi.horizon",
                format!("must be in 1..={MAX_HORIZON} (got {})", self.horizon),
            ));
        }
        let h = self.horizon_s;
        if !(h.is_finite() && (0.0..=MAX_HORIZON_S).contains(&h)) {
            return Err(bad(
                "mppi.horizon_s",
                format!("must be in [0, {MAX_HORIZON_S}] s (got {h})"),
            ));
        }
        let g = self.step_growth;
        if !(g.is_finite() && (1.0..=MAX_STEP_GROWTH).contains(&g)) {
            return Err(bad(
                "mppi.step_growth",
                format!("must be in [1, {MAX_STEP_GROWTH}] (got {g})"),
            ));
        }
        non_negative("mppi.max_step_s", self.max_step_s)?;
        if let Lambda::Fixed(lambda) = self.lambda {
            positive("mppi.lambda", lambda)?;
            if lambda > MAX_KERNEL_VALUE {
                return Err(bad(
                    "mppi.lambda",
                    format!("must be at most {MAX_KERNEL_VALUE:e} (got {lambda})"),
                ));
            }
        }
        let t = self.ess_target;
        if !(t.is_finite() && t > 0.0 && t <= 1.0) {
            return Err(bad(
                "mppi.ess_target",
                format!("must be a fraction of K in (0, 1] (got {t})"),
            ));
        }
        let f = self.ess_min_samples;
        if !(f.is_finite() && f >= 1.0) {
            return Err(bad(
                "mppi.ess_min_samples",
                format!("must be a finite number of samples, at least 1 (got {f})"),
            ));
        }
        let f = self.first_step_noise;
        if !(f.is_finite() && f > 0.0 && f <= 1.0) {
            return Err(bad(
                "mppi.first_step_noise",
                format!("must be in (0, 1] (got {f})"),
            ));
        }
        let a = self.noise_correlation;
        if !(a.is_finite() && (0.0..1.0).contains(&a)) {
            return Err(bad(
                "mppi.noise_correlation",
                format!("must be in [0, 1) (got {a})"),
            ));
        }
        if self.iterations == 0 || self.iterations > MAX_ITERATIONS {
            return Err(bad(
                "mppi.iterations",
                format!("must be in 1..={MAX_ITERATIONS} (got {})", self.iterations),
            ));
        }
        if self.warm_start_iterations > MAX_ITERATIONS {
            return Err(bad(
                "mppi.warm_start_iterations",
                format!(
                    "must be in 0..={MAX_ITERATIONS} (got {})",
                    self.warm_start_iterations
                ),
            ));
        }
        for (i, v) in self.noise_sigma.iter().enumerate() {
            let field = format!("mppi.noise_sigma[{i}]");
            non_negative(&field, *v)?;
            if *v > MAX_KERNEL_VALUE {
                return Err(bad(
                    &field,
                    format!("must be at most {MAX_KERNEL_VALUE:e} (got {v})"),
                ));
            }
        }
        Ok(())
    }

    /// Passes of a control step: `warm_start_iterations` (when more than `iterations`) on a
    /// warm-starting step, `iterations` otherwise.
    pub fn passes(&self, warm_start: bool) -> usize {
        if warm_start {
            self.iterations.max(self.warm_start_iterations)
        } else {
            self.iterations
        }
    }

    /// The effective sample size `lambda = "auto"` aims for: `ess_target · K`, at least
    /// `ess_min_samples`, at most K (samples).
    pub fn ess_target_samples(&self) -> f64 {
        (self.ess_target * self.samples as f64)
            .max(self.ess_min_samples)
            .min(self.samples as f64)
    }

    /// The (λ, ESS target) pair the kernels read: a fixed λ with target 0, or λ 0 with the
    /// target in samples under `auto`.
    pub fn kernel_temperature(&self) -> (f32, f32) {
        match self.lambda {
            Lambda::Fixed(l) => (l as f32, 0.0),
            Lambda::Auto => (0.0, self.ess_target_samples() as f32),
        }
    }
}

/// The kernels' sampling parameters are packed from the configuration here, so the kernels
/// import nothing from it.
impl RolloutParams {
    /// The sampling parameters `mppi` and `cost` give at control period `dt_s` for control
    /// step `iteration`, after `previous_control` was applied: the one place they are
    /// packed.
    pub fn from_config(
        mppi: &MppiConfig,
        cost: &CostConfig,
        dt_s: f64,
        iteration: u64,
        previous_control: ControlF32,
    ) -> Self {
        Self {
            samples: mppi.samples as u32,
            horizon: mppi.horizon_steps(dt_s) as u32,
            seed: crate::kernels::rng::seed_key(mppi.seed),
            iteration: [0, 0],
            first_step_smoothness: cost.first_step_smoothness as f32,
            noise_correlation: mppi.noise_correlation as f32,
            sigma: mppi.noise_sigma.map(|s| s as f32),
            previous_control: [0.0; 4],
            first_step_noise: mppi.first_step_noise as f32,
            motor_thrust: 0.0,
            pad0: 0.0,
            pad1: 0.0,
        }
        .at_step(iteration, previous_control)
    }
}
