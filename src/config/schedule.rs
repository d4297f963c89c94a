//! The horizon's step schedule and its packing into the kernels' knots.
//!
//! A horizon is either `mppi.horizon` steps of the control period (the paper's) or a
//! look-ahead of `mppi.horizon_s` seconds whose first step is the control period and whose
//! later steps grow by `mppi.step_growth` up to `mppi.max_step_s`: at 100 Hz a 1 s
//! look-ahead then costs about as many steps as the paper's 20.
//!
//! With `mppi.rate_independent` the cost weights, the smoothness penalty, the time decay
//! and the noise correlation are per [`WEIGHT_PERIOD_S`] of flight instead of per step, so
//! they mean the same at any control period and along a schedule whose steps differ.

use super::*;
use crate::kernels::cost::time_weight;
use crate::kernels::schedule::Knot;

/// The time unit (s) of the weights of a rate-independent cost: the paper's control step,
/// so the weights keep the values they have at 20 Hz, where both forms agree bit for bit.
pub const WEIGHT_PERIOD_S: f64 = 0.05;

/// Relative slack when a look-ahead is a whole number of steps (`1.0 / 0.01` is 100 steps,
/// not 101).
const WHOLE_STEPS_SLACK: f64 = 1e-9;

impl MppiConfig {
    /// The lengths (s) of the horizon's steps at control period `dt_s`, before any check.
    pub fn step_lengths(&self, dt_s: f64) -> Vec<f64> {
        if self.horizon_s <= 0.0 {
            return vec![dt_s; self.horizon];
        }
        let end = self.horizon_s;
        let cap = if self.max_step_s > 0.0 {
            self.max_step_s.max(dt_s)
        } else {
            f64::INFINITY
        };
        let mut steps = Vec::new();
        let (mut t, mut h) = (0.0f64, dt_s);
        while t < end * (1.0 - WHOLE_STEPS_SLACK) && steps.len() <= MAX_HORIZON {
            let left = end - t;
            // The last step takes what is left: a whole step when the look-ahead is a whole
            // number of them (1 s at 0.01 s is 100 equal steps), else the remainder, or
            // this step and a remainder under half a step together (no sliver at the end).
            let step = if (left - h).abs() <= h * WHOLE_STEPS_SLACK {
                h
            } else if left <= 1.5 * h {
                left
            } else {
                h
            };
            steps.push(step);
            t += step;
            h = (h * self.step_growth).min(cap);
        }
        steps
    }

    /// The look-ahead in control periods `dt_s`, rounded up (N for equal steps): how far
    /// past a flight's end its reference must reach.
    pub fn look_ahead_periods(&self, dt_s: f64) -> usize {
        let steps = self.step_lengths(dt_s);
        if steps.iter().all(|h| *h == dt_s) {
            steps.len()
        } else {
            (steps.iter().sum::<f64>() / dt_s - 1e-9).ceil() as usize
        }
    }

    /// The number of horizon steps N at control period `dt_s`.
    pub fn horizon_steps(&self, dt_s: f64) -> usize {
        self.step_lengths(dt_s).len()
    }

    /// Checks the schedule against the model: at most [`MAX_HORIZON`] steps, and no step
    /// longer than the body-rate time constant (one RK4 step would overshoot it).
    pub fn validate_schedule(&self, model: &ModelConfig) -> Result<(), ConfigError> {
        let field = if self.horizon_s > 0.0 {
            "mppi.horizon_s"
        } else {
            "mppi.horizon"
        };
        let steps = self.step_lengths(model.dt_s);
        if steps.len() > MAX_HORIZON {
            return Err(bad(
                field,
                format!(
                    "= {} s needs more than {MAX_HORIZON} steps from model.dt_s = {} s; \
                     raise mppi.step_growth or mppi.max_step_s",
                    self.horizon_s, model.dt_s
                ),
            ));
        }
        let rk4 = model.rate_response == RateResponse::Rk4;
        if let Some((j, h)) = steps
            .iter()
            .enumerate()
            .find(|(_, h)| rk4 && **h > model.rate_time_constant_s * (1.0 + WHOLE_STEPS_SLACK))
        {
            return Err(bad(
                "mppi.max_step_s",
                format!(
                    "lets horizon step {j} last {h:.4} s, over model.rate_time_constant_s = {} \
                     s, where one RK4 step overshoots the body-rate response; set \
                     mppi.max_step_s at most {} (or model.rate_response = \"exact\")",
                    model.rate_time_constant_s, model.rate_time_constant_s
                ),
            ));
        }
        Ok(())
    }

    /// The horizon's knots as the kernels read them, for control period `model.dt_s` and
    /// the cost's time decay. A uniform horizon of per-step weights packs exactly what the
    /// kernels computed before knots existed (the paper's presets stay bit for bit), and so
    /// does a rate-independent one at the control period [`WEIGHT_PERIOD_S`].
    pub fn knots(&self, model: &ModelConfig, cost: &CostParams) -> Vec<Knot> {
        let dt = model.dt_s;
        let steps = self.step_lengths(dt);
        let uniform = steps.iter().all(|h| *h == dt);
        let dt32 = dt as f32;
        let alpha = self.noise_correlation;
        let mut start = 0.0f64;
        let mut knots = Vec::with_capacity(steps.len());
        for (j, &h) in steps.iter().enumerate() {
            let end = start + h;
            let end_s = if uniform {
                (j + 1) as f32 * dt32
            } else {
                end as f32
            };
            // The spacing between this step's control and the one before it (the control
            // applied over the last period, for the first step).
            let before = if j == 0 { dt } else { steps[j - 1] };
            let spacing = 0.5 * (before + h);
            let knot = if self.rate_independent {
                let carry = if alpha == 0.0 {
                    0.0
                } else {
                    alpha.powf(spacing / WEIGHT_PERIOD_S) as f32
                };
                let decay_steps = (start / WEIGHT_PERIOD_S) as f32;
                Knot {
                    step_s: h as f32,
                    end_s,
                    time_weight: (-cost.time_decay * decay_steps).exp(),
                    stage_scale: (h / WEIGHT_PERIOD_S) as f32,
                    noise_carry: carry,
                    noise_fresh: (1.0 - carry * carry).sqrt(),
                    smoothness_scale: (WEIGHT_PERIOD_S / spacing) as f32,
                    rate_decay_half: model.rate_decay_half(h),
                    thrust_decay_half: model.thrust_decay_half(h),
                    pad0: 0.0,
                    pad1: 0.0,
                    pad2: 0.0,
                }
            } else {
                let knot = Knot::per_step(j, dt32, time_weight(j as u32, cost), alpha as f32);
                Knot {
                    step_s: h as f32,
                    end_s,
                    rate_decay_half: model.rate_decay_half(h),
                    thrust_decay_half: model.thrust_decay_half(h),
                    ..knot
                }
            };
            knots.push(knot);
            start = end;
        }
        knots
    }
}

/// Fastest control rate [`Scenario::set_rate`] accepts (Hz).
pub const MAX_RATE_HZ: f64 = 1000.0;

impl Scenario {
    /// Flies this scenario at `hz` control steps a second, every setting keeping its
    /// meaning: the costs become rate-independent (at the paper's 20 Hz that is the same
    /// bit for bit, so a per-step scenario at 0.05 s is accepted), a horizon of steps keeps
    /// its look-ahead in seconds, the plant's delay its length in seconds, and
    /// `mppi.iterations` its optimisation passes per second, at least one a step (at
    /// 100 Hz the precise presets' two passes at 20 Hz become one: two made the circle's
    /// error 45 % larger there, docs/precise.md). Refused for
    /// a per-step cost at another period, whose weights would change meaning, and for a
    /// plant delay that is not a whole number of the new steps.
    pub fn set_rate(&mut self, hz: f64) -> Result<(), ConfigError> {
        if !(hz.is_finite() && hz > 0.0 && hz <= MAX_RATE_HZ) {
            return Err(bad(
                "rate",
                format!("must be in (0, {MAX_RATE_HZ}] Hz (got {hz})"),
            ));
        }
        let (old, new) = (self.model.dt_s, 1.0 / hz);
        if !self.mppi.rate_independent && old != WEIGHT_PERIOD_S {
            return Err(bad(
                "rate",
                format!(
                    "needs mppi.rate_independent = true: this scenario's cost is per step of \
                     model.dt_s = {old} s, and its weights would change meaning at another rate"
                ),
            ));
        }
        let delay_s = self.disturbance.delay_steps as f64 * old;
        let delay_steps = (delay_s / new).round();
        if (delay_steps * new - delay_s).abs() > 1e-9 * delay_s.max(1.0) {
            return Err(bad(
                "rate",
                format!(
                    "makes disturbance.delay_steps = {} ({delay_s} s) no whole number of \
                     {new} s steps",
                    self.disturbance.delay_steps
                ),
            ));
        }
        if self.mppi.horizon_s <= 0.0 {
            self.mppi.horizon_s = self.mppi.horizon as f64 * old;
        }
        self.mppi.rate_independent = true;
        let passes = (self.mppi.iterations as f64 * new / old).round() as usize;
        self.mppi.iterations = passes.clamp(1, MAX_ITERATIONS);
        self.disturbance.delay_steps = delay_steps as usize;
        self.model.dt_s = new;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mppi(horizon_s: f64, growth: f64, max_step_s: f64) -> MppiConfig {
        MppiConfig {
            horizon_s,
            step_growth: growth,
            max_step_s,
            ..MppiConfig::default()
        }
    }

    #[test]
    fn a_rate_keeps_the_look_ahead_and_the_delay_in_seconds() {
        let mut s = Scenario::default();
        s.disturbance.delay_steps = 2;
        s.set_rate(100.0).unwrap();
        assert_eq!(s.model.dt_s, 0.01);
        assert!(s.mppi.rate_independent);
        assert_eq!((s.mppi.horizon_s, s.horizon_steps()), (1.0, 100));
        assert_eq!(s.disturbance.delay_steps, 10);
        assert_eq!(s.mppi.iterations, 1);
        s.validate().unwrap();
        // Passes per second are kept, at least one a step: 10 at 20 Hz are 4 at 50 Hz.
        let mut p = Scenario::default();
        p.mppi.iterations = 10;
        p.set_rate(50.0).unwrap();
        assert_eq!(p.mppi.iterations, 4);
        // Per-step weights at another period than 0.05 s would change meaning.
        let mut t = Scenario::default();
        t.model.dt_s = 0.02;
        assert_eq!(
            t.set_rate(50.0).unwrap_err().to_string(),
            "rate needs mppi.rate_independent = true: this scenario's cost is per step of \
             model.dt_s = 0.02 s, and its weights would change meaning at another rate"
        );
        let mut u = Scenario::default();
        u.disturbance.delay_steps = 1;
        assert_eq!(
            u.set_rate(30.0).unwrap_err().to_string(),
            "rate makes disturbance.delay_steps = 1 (0.05 s) no whole number of \
             0.03333333333333333 s steps"
        );
        assert_eq!(
            u.set_rate(0.0).unwrap_err().to_string(),
            "rate must be in (0, 1000] Hz (got 0)"
        );
    }

    #[test]
    fn a_look_ahead_of_whole_steps_is_that_many_equal_steps() {
        let m = mppi(1.0, 1.0, 0.0);
        assert_eq!(m.step_lengths(0.01), vec![0.01; 100]);
        assert_eq!(m.step_lengths(0.05), vec![0.05; 20]);
        assert_eq!(m.step_lengths(0.02).len(), 50);
        // Without a look-ahead the paper's N steps of the period.
        assert_eq!(MppiConfig::default().step_lengths(0.05), vec![0.05; 20]);
    }

    #[test]
    fn a_growing_schedule_starts_at_the_period_and_ends_at_the_look_ahead() {
        let m = mppi(1.0, 1.25, 0.05);
        let steps = m.step_lengths(0.01);
        assert_eq!(steps[0], 0.01);
        assert!((steps[1] - 0.0125).abs() < 1e-12);
        assert!(steps[..23].iter().all(|h| *h <= 0.05 + 1e-12));
        assert!((steps.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // 0.01 … 0.048 in 8 growing steps (0.198 s), then 0.05 s steps, the last taking
        // the 0.0016 s left over: 24 in all, against 100 at the control period.
        assert_eq!(steps.len(), 24, "{steps:?}");
        assert!((steps[23] - 0.0516).abs() < 1e-3, "{steps:?}");
        // At 20 Hz the same schedule is the paper's 20 steps.
        assert_eq!(m.step_lengths(0.05), vec![0.05; 20]);
    }

    #[test]
    fn a_schedule_too_long_or_too_coarse_is_refused_naming_the_key() {
        let model = ModelConfig {
            dt_s: 0.01,
            ..ModelConfig::default()
        };
        let e = mppi(3.0, 1.0, 0.0).validate_schedule(&model).unwrap_err();
        assert_eq!(
            e.to_string(),
            "mppi.horizon_s = 3 s needs more than 256 steps from model.dt_s = 0.01 s; raise \
             mppi.step_growth or mppi.max_step_s"
        );
        let e = mppi(2.0, 1.5, 0.0).validate_schedule(&model).unwrap_err();
        assert!(
            e.to_string().starts_with("mppi.max_step_s lets horizon step 6 last 0.1139 s, over model.rate_time_constant_s = 0.1 s"),
            "{e}"
        );
        mppi(2.0, 1.5, 0.1).validate_schedule(&model).unwrap();
    }

    #[test]
    fn rate_independent_knots_at_the_weight_period_are_the_per_step_ones() {
        let model = ModelConfig::default();
        let cost = CostConfig::default().to_kernel(model.hover_thrust_n());
        let paper = MppiConfig {
            noise_correlation: 0.6,
            ..MppiConfig::default()
        };
        let rate = MppiConfig {
            rate_independent: true,
            horizon_s: 1.0,
            step_growth: 1.25,
            max_step_s: 0.05,
            ..paper.clone()
        };
        let a = paper.knots(&model, &cost);
        let b = rate.knots(&model, &cost);
        assert_eq!(
            bytemuck::cast_slice::<Knot, u32>(&a),
            bytemuck::cast_slice::<Knot, u32>(&b)
        );
        assert_eq!(a[3].time_weight, time_weight(3, &cost));
        assert_eq!(a[19].end_s, 20.0 * 0.05f32);
    }

    #[test]
    fn rate_independent_knots_scale_with_their_step() {
        let model = ModelConfig {
            dt_s: 0.01,
            ..ModelConfig::default()
        };
        let cost = CostConfig::default().to_kernel(model.hover_thrust_n());
        let m = MppiConfig {
            rate_independent: true,
            noise_correlation: 0.6,
            ..mppi(1.0, 1.25, 0.05)
        };
        let k = m.knots(&model, &cost);
        // A 0.01 s step costs a fifth of a 0.05 s one, its control change five times more
        // (per unit of rate), and its noise carries 0.6^(1/5) of the last step's.
        assert!((k[0].stage_scale - 0.2).abs() < 1e-6);
        assert!((k[0].smoothness_scale - 5.0).abs() < 1e-5);
        assert!((k[0].noise_carry - 0.6f32.powf(0.2)).abs() < 1e-6);
        let last = k.last().unwrap();
        assert!((last.stage_scale - last.step_s / 0.05).abs() < 1e-6);
        assert!((last.end_s - 1.0).abs() < 1e-6);
        // The time decay is per 0.05 s: 0.05 per period, at the knot's start time.
        let t = k[10].end_s - k[10].step_s;
        assert!((k[10].time_weight - (-0.05 * t / 0.05).exp()).abs() < 1e-5);
        for w in k.windows(2) {
            assert!((w[0].end_s + w[1].step_s - w[1].end_s).abs() < 1e-6);
        }
    }
}
