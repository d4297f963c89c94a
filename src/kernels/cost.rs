//! The MPPI stage cost and smoothness term of the paper, in f32.
//!
//! CPU twin of `shaders/shared/cost.wgsl`, written once over a lane type ([`Lanes`]: `f32`
//! one sample, wider lanes the CPU backend's samples side by side). One call costs one
//! state per lane (reached after a horizon step) and the clipped control that produced it
//! against one reference sample, shared by the lanes.

use super::dynamics::raise_to;
use super::lanes::Lanes;
use super::limits::LimitParams;
use crate::state::{StateF32, NX, P, Q, V, W};
use bytemuck::{Pod, Zeroable};

/// Most progressive-reward levels a cost can hold.
pub const MAX_PROGRESS_LEVELS: usize = 8;

/// The cost's weights as the kernels read them.
///
/// Keep in sync with `struct CostParams` in `shaders/shared/cost.wgsl`. Every group is a
/// 4-vector so the layout is identical in uniform and storage buffers.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct CostParams {
    /// Tracking weights: position c_p, attitude c_q, velocity c_v, body rate c_ω.
    pub tracking: [f32; 4],
    /// Diagonal of R, the control-magnitude weight on `u − u_hover`.
    pub control: [f32; 4],
    /// Diagonal of R_Δ, the weight on the change of control between horizon steps.
    pub smoothness: [f32; 4],
    /// The hover control `(m·g, 0, 0, 0)` the control term is measured from.
    pub hover: [f32; 4],
    /// Progressive-reward distance thresholds (m), tightest first.
    pub progress_thresholds: [[f32; 4]; 2],
    /// Progressive-reward bonus of each threshold.
    pub progress_bonuses: [[f32; 4]; 2],
    /// Number of progressive-reward levels in use.
    pub progress_levels: u32,
    /// 1 pairs the state after step j with reference sample j (the paper code's one-step
    /// lag); 0 pairs it with sample j + 1, the reference at the same time.
    pub lagged: u32,
    /// Multiplier on the last step's tracking and control cost.
    pub terminal_multiplier: f32,
    /// Heading-reward weight.
    pub heading_weight: f32,
    /// Time-weight decay: step j is weighted by exp(−decay · j).
    pub time_decay: f32,
    /// Least value of a stage cost.
    pub stage_floor: f32,
    /// Least speed (m/s) of both the state and the reference for the heading reward.
    pub heading_min_speed: f32,
    /// Number of obstacles in use (`kernels::obstacles`).
    pub obstacle_count: u32,
    /// Obstacle terms: vehicle radius (m), safety margin (m), clearance-penalty weight, unused.
    pub obstacle: [f32; 4],
    /// The declared limits (`kernels::limits`); a zero mask declares none.
    pub limits: LimitParams,
}

const _: () = assert!(core::mem::size_of::<CostParams>() == 256);

impl CostParams {
    /// Threshold of progressive level `i`.
    #[inline(always)]
    pub fn threshold(&self, i: usize) -> f32 {
        self.progress_thresholds[i / 4][i % 4]
    }

    /// Bonus of progressive level `i`.
    #[inline(always)]
    pub fn bonus(&self, i: usize) -> f32 {
        self.progress_bonuses[i / 4][i % 4]
    }
}

/// The reference sample that the state reached after horizon step `step` is compared with.
#[inline(always)]
pub fn reference_index(step: u32, c: &CostParams) -> usize {
    if c.lagged != 0 {
        step as usize
    } else {
        step as usize + 1
    }
}

/// The weight exp(−decay · step) of horizon step `step`'s tracking and control cost.
#[inline(always)]
pub fn time_weight(step: u32, c: &CostParams) -> f32 {
    (-c.time_decay * step as f32).exp()
}

/// The bonus of the first (tightest) progressive level in use whose threshold exceeds
/// `dist`, 0 when none does. Subtracting the 0 leaves a cost's bits unchanged.
#[inline(always)]
pub fn progress_bonus<F: Lanes>(dist: F, c: &CostParams) -> F {
    let mut bonus = F::ZERO;
    let mut rewarded = F::ZERO; // all-false mask
    for i in 0..(c.progress_levels as usize).min(MAX_PROGRESS_LEVELS) {
        let under = dist.cmp_lt(F::splat(c.threshold(i))).and_not(rewarded);
        bonus = under.blend(F::splat(c.bonus(i)), bonus);
        rewarded = rewarded.or(under);
    }
    bonus
}

/// Stage cost of the state `x` reached after horizon step `step` (0-based) under the
/// clipped control `u`, against reference sample `r`.
#[inline(always)]
pub fn stage_cost<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    r: &StateF32,
    step: u32,
    horizon: u32,
    c: &CostParams,
) -> F {
    weighted_stage_cost(x, u, r, step, horizon, time_weight(step, c), c)
}

/// [`stage_cost`] with step `step`'s [`time_weight`] given (a rollout over many samples
/// computes the weights once per batch).
#[inline(always)]
pub fn weighted_stage_cost<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    r: &StateF32,
    step: u32,
    horizon: u32,
    time_weight: f32,
    c: &CostParams,
) -> F {
    let s = F::splat;
    let dpx = x[P] - s(r[P]);
    let dpy = x[P + 1] - s(r[P + 1]);
    let dpz = x[P + 2] - s(r[P + 2]);
    let dp2 = dpx * dpx + dpy * dpy + dpz * dpz;
    // Shortest rotation between q and q_ref: θ = 2·atan2(|e_v|, |e_w|) for e = q* ⊗ q_ref,
    // which equals 2·acos(|e_w|) for unit quaternions but stays well-conditioned near θ = 0.
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let (rw, rx, ry, rz) = (s(r[Q]), s(r[Q + 1]), s(r[Q + 2]), s(r[Q + 3]));
    let ew = qw * rw + qx * rx + qy * ry + qz * rz;
    let ex = qw * rx - rw * qx - (qy * rz - qz * ry);
    let ey = qw * ry - rw * qy - (qz * rx - qx * rz);
    let ez = qw * rz - rw * qz - (qx * ry - qy * rx);
    let theta = s(2.0) * (ex * ex + ey * ey + ez * ez).sqrt().atan2(ew.abs());
    let dvx = x[V] - s(r[V]);
    let dvy = x[V + 1] - s(r[V + 1]);
    let dvz = x[V + 2] - s(r[V + 2]);
    let dwx = x[W] - s(r[W]);
    let dwy = x[W + 1] - s(r[W + 1]);
    let dwz = x[W + 2] - s(r[W + 2]);
    let tracking = s(c.tracking[0]) * dp2
        + s(c.tracking[1]) * theta * s(core::f32::consts::FRAC_1_PI)
        + s(c.tracking[2]) * (dvx * dvx + dvy * dvy + dvz * dvz)
        + s(c.tracking[3]) * (dwx * dwx + dwy * dwy + dwz * dwz);
    let mut control = F::ZERO;
    for i in 0..4 {
        let d = u[i] - s(c.hover[i]);
        control += s(c.control[i]) * d * d;
    }
    let mut cost = (tracking + control) * s(time_weight);
    if step + 1 == horizon {
        cost *= s(c.terminal_multiplier);
    }
    cost = cost - progress_bonus(dp2.sqrt(), c);
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2]).sqrt();
    let ref_speed = (r[V] * r[V] + r[V + 1] * r[V + 1] + r[V + 2] * r[V + 2]).sqrt();
    if ref_speed > c.heading_min_speed {
        let moving = speed.cmp_gt(s(c.heading_min_speed));
        let cos = (x[V] * s(r[V]) + x[V + 1] * s(r[V + 1]) + x[V + 2] * s(r[V + 2]))
            / (speed * s(ref_speed));
        cost = moving.blend(cost - s(c.heading_weight) * s(0.5) * (cos + s(1.0)), cost);
    }
    // A comparison, not `max`, so a NaN cost stays NaN and is caught later.
    raise_to(s(c.stage_floor), cost)
}

/// Smoothness cost `(u − u_prev)ᵀ R_Δ (u − u_prev)` between consecutive clipped controls.
#[inline(always)]
pub fn smoothness_cost<F: Lanes>(u: &[F; 4], u_prev: &[F; 4], c: &CostParams) -> F {
    let mut s = F::ZERO;
    for i in 0..4 {
        let d = u[i] - u_prev[i];
        s += F::splat(c.smoothness[i]) * d * d;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::Preset;

    fn params() -> CostParams {
        Preset::Circle.scenario().cost_params()
    }

    fn level_state(vx: f32) -> StateF32 {
        let mut x = [0.0f32; NX];
        x[Q] = 1.0;
        x[P + 2] = 4.0;
        x[V] = vx;
        x
    }

    #[test]
    fn perfect_tracking_at_hover_costs_the_floor() {
        let c = params();
        let x = level_state(0.0);
        // Tracking 0, control 0, bonus 100 for being within 0.2 m, floored to 0.1.
        assert_eq!(stage_cost(&x, &c.hover, &x, 0, 20, &c), 0.1);
    }

    #[test]
    fn position_error_costs_c_p_times_the_square_minus_the_bonus() {
        let c = params();
        let r = level_state(0.0);
        let mut x = r;
        x[P] += 0.6; // Between 0.5 and 1 m: the third bonus (25) applies.
        let expected = 250.0 * 0.36 - 25.0;
        let got = stage_cost(&x, &c.hover, &r, 0, 20, &c);
        assert!((got - expected).abs() < 1e-3, "{got} vs {expected}");
        // Time weight exp(−0.05·3) applies to tracking, not to the bonus.
        let got3 = stage_cost(&x, &c.hover, &r, 3, 20, &c);
        let expected3 = 250.0 * 0.36 * (-0.15f32).exp() - 25.0;
        assert!((got3 - expected3).abs() < 1e-3, "{got3} vs {expected3}");
        // The last step carries the terminal multiplier 2.
        let got_last = stage_cost(&x, &c.hover, &r, 19, 20, &c);
        let expected_last = 250.0 * 0.36 * (-0.95f32).exp() * 2.0 - 25.0;
        assert!(
            (got_last - expected_last).abs() < 1e-3,
            "{got_last} vs {expected_last}"
        );
    }

    #[test]
    fn attitude_term_uses_the_shortest_rotation() {
        let c = params();
        let r = level_state(0.0);
        let mut x = r;
        x[P] += 3.0; // Beyond every threshold, so no bonus.
        let base = stage_cost(&x, &c.hover, &r, 0, 20, &c);
        // −q is the same rotation: same cost.
        let mut neg = x;
        for i in 0..4 {
            neg[Q + i] = -x[Q + i];
        }
        assert_eq!(stage_cost(&neg, &c.hover, &r, 0, 20, &c), base);
        // A 90° yaw adds c_q · (π/2)/π = c_q / 2.
        let mut yawed = x;
        yawed[Q] = core::f32::consts::FRAC_1_SQRT_2;
        yawed[Q + 3] = core::f32::consts::FRAC_1_SQRT_2;
        let got = stage_cost(&yawed, &c.hover, &r, 0, 20, &c) - base;
        assert!((got - 5.0).abs() < 1e-3, "attitude cost {got}");
    }

    #[test]
    fn heading_reward_pays_for_flying_along_the_reference() {
        let c = params();
        let r = level_state(5.0);
        let mut along = r;
        along[P] += 3.0;
        let mut against = along;
        against[V] = -5.0;
        let d = stage_cost(&against, &c.hover, &r, 0, 20, &c)
            - stage_cost(&along, &c.hover, &r, 0, 20, &c);
        // Against: c_v·100 more tracking and the full heading weight 15 less reward.
        assert!((d - (25.0 * 100.0 + 15.0)).abs() < 1e-2, "difference {d}");
    }

    #[test]
    fn nan_state_gives_nan_cost() {
        let c = params();
        let r = level_state(0.0);
        let mut x = r;
        x[P] = f32::NAN;
        assert!(stage_cost(&x, &c.hover, &r, 0, 20, &c).is_nan());
    }

    #[test]
    fn smoothness_is_the_weighted_square_of_the_change() {
        let c = params();
        let a = [10.0, 0.0, 0.0, 0.0];
        let b = [11.0, 1.0, 0.0, -1.0];
        let expected = 0.008 + 0.08 + 0.15;
        assert!((smoothness_cost(&b, &a, &c) - expected).abs() < 1e-6);
    }
}
