//! Quadrotor dynamics and the RK4 step, in f32, as the rollouts compute them.
//!
//! CPU twin of `shaders/shared/dynamics.wgsl`: same function names, same argument order,
//! same index constants (`crate::state`), written once over a lane type ([`Lanes`]): at
//! `f32` one sample (the scalar twin), at `f32x8` or sixteen lanes the CPU backend's
//! samples side by side, the same operations in the same order. The plant integrates the same model in f64 in
//! `crate::harness::sim::plant`; a test checks the two agree over one step.

use super::lanes::Lanes;
use crate::state::{NX, Q, V, W};
use bytemuck::{Pod, Zeroable};

/// The model's constants as the kernels read them.
///
/// Keep in sync with `struct DynamicsParams` in `shaders/shared/dynamics.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct DynamicsParams {
    /// Vehicle mass (kg).
    pub mass: f32,
    /// Linear drag coefficient c_v (N·s/m); the acceleration is −(c_v/m)·v.
    pub linear_drag: f32,
    /// Time constant τ_ω of the body-rate response (s).
    pub rate_time_constant: f32,
    /// Rate damping c_ω (1/s).
    pub rate_damping: f32,
    /// Least thrust (N).
    pub thrust_min: f32,
    /// Most thrust (N).
    pub thrust_max: f32,
    /// Limit on each commanded body rate (rad/s).
    pub rate_command_limit: f32,
    /// Largest speed |v| (m/s); faster states are scaled down to it.
    pub max_speed: f32,
    /// Largest body-rate norm |ω| (rad/s); faster states are scaled down to it.
    pub max_rate: f32,
    /// Largest thrust change per second (N/s); 0 turns the limit off.
    pub max_thrust_rate: f32,
    /// Integration step (s).
    pub dt: f32,
    /// Gravity's magnitude (m/s²).
    pub gravity: f32,
    /// How the body rates are integrated: 0 by RK4 with the rest of the state; otherwise
    /// exactly, this being e^(−a·dt/2) for a = 1/τ_ω + c_ω ([`rate_decay_half`]), so a step
    /// may exceed τ_ω. Recomputed with each step length ([`DynamicsParams::with_step`]).
    pub rate_decay_half: f32,
    /// How the thrust follows its command: 0 at once (the paper's); otherwise through the
    /// motors' first-order lag of time constant τ_T, this being e^(−dt/(2·τ_T)), its decay
    /// over half a step ([`thrust_decay_half`], [`lagged_controls`]).
    pub thrust_decay_half: f32,
    /// The thrust lag's time constant τ_T (s), from which `thrust_decay_half` is
    /// recomputed for each step length; 0 without a lag.
    pub thrust_time_constant: f32,
    /// Linear drag along the body x axis (N·s/m), beside `linear_drag`: the acceleration
    /// adds −(1/m)·R·diag(d)·Rᵀ·v (rotor drag, which differs across and along the rotors).
    pub body_drag_x: f32,
    /// Linear drag along the body y axis (N·s/m).
    pub body_drag_y: f32,
    /// Linear drag along the body z axis, the thrust axis (N·s/m).
    pub body_drag_z: f32,
    /// Padding to a 16-byte multiple.
    pub pad0: f32,
    /// Padding.
    pub pad1: f32,
}

const _: () = assert!(core::mem::size_of::<DynamicsParams>() == 80);

/// e^(−h/(2·τ_T)) for a step of `h` s under a thrust lag of time constant `tau` s: the
/// factor by which the thrust's distance from its command shrinks over half the step.
pub fn thrust_decay_half(tau: f64, h: f64) -> f32 {
    (-0.5 * h / tau).exp() as f32
}

/// e^(−a·h/2) for a step of `h` s under a body-rate response of time constant `tau` s and
/// damping `damping` (1/s), a = 1/τ + c: the factor by which the rates' distance from their
/// steady state shrinks over half the step.
pub fn rate_decay_half(tau: f64, damping: f64, h: f64) -> f32 {
    (-(1.0 / tau + damping) * 0.5 * h).exp() as f32
}

impl DynamicsParams {
    /// These parameters for a step of `dt` s: the step's length, and with exactly
    /// integrated rates or a thrust lag their decays over it.
    pub fn with_step(&self, dt: f32) -> Self {
        let rate_decay_half = if self.rate_decay_half > 0.0 {
            rate_decay_half(
                self.rate_time_constant as f64,
                self.rate_damping as f64,
                dt as f64,
            )
        } else {
            0.0
        };
        let thrust_decay_half = if self.thrust_decay_half > 0.0 {
            thrust_decay_half(self.thrust_time_constant as f64, dt as f64)
        } else {
            0.0
        };
        Self {
            dt,
            rate_decay_half,
            thrust_decay_half,
            ..*self
        }
    }

    /// True when the model has drag along body axes (`body_drag_*`).
    #[inline(always)]
    pub fn has_body_drag(&self) -> bool {
        self.body_drag_x != 0.0 || self.body_drag_y != 0.0 || self.body_drag_z != 0.0
    }
}

/// The controls a step's RK4 stages take when the thrust lags its command `u[0]`: the
/// motors' thrust at the step's start (`motor`), middle and end, from the held command's
/// exponential response `u₀ + (motor − u₀)·e^(−s/τ_T)`; the body-rate commands as given.
/// The last one's thrust is the motors' at the next step.
#[inline(always)]
pub fn lagged_controls<F: Lanes>(u: &[F; 4], motor: F, decay_half: f32) -> [[F; 4]; 3] {
    let half = F::splat(decay_half);
    let full = F::splat(decay_half * decay_half);
    let at = |thrust: F| [thrust, u[1], u[2], u[3]];
    [
        at(motor),
        at(lagged_thrust(motor, u[0], half)),
        at(lagged_thrust(motor, u[0], full)),
    ]
}

/// The motors' thrust after a time over which the lag's decay is `decay`, from `motor`
/// under the held command `commanded`: `commanded + (motor − commanded)·decay`.
#[inline(always)]
pub fn lagged_thrust<F: Lanes>(motor: F, commanded: F, decay: F) -> F {
    commanded + (motor - commanded) * decay
}

/// `if x < lo { lo } else { x }` per lane: NaN stays NaN, as the scalar comparison.
///
/// On x86 this is one `vmaxps lo, x`, which returns its first operand exactly where
/// `lo > x` and its second otherwise (NaN and signed zeros included), the same bits as the
/// compare-and-blend it replaces. Elsewhere the blend itself.
#[inline(always)]
pub(crate) fn raise_to<F: Lanes>(lo: F, x: F) -> F {
    #[cfg(target_arch = "x86_64")]
    {
        lo.fast_max(x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.cmp_lt(lo).blend(lo, x)
    }
}

/// `if x > hi { hi } else { x }` per lane (one `vminps hi, x` on x86; see [`raise_to`]).
#[inline(always)]
fn lower_to<F: Lanes>(hi: F, x: F) -> F {
    #[cfg(target_arch = "x86_64")]
    {
        hi.fast_min(x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        x.cmp_gt(hi).blend(hi, x)
    }
}

/// A NaN-preserving clamp, as `f32::clamp` (without its panic when `lo > hi`).
#[inline(always)]
pub fn clamp_f32<F: Lanes>(x: F, lo: F, hi: F) -> F {
    lower_to(hi, raise_to(lo, x))
}

/// Clamps a control to the actuator limits; with a thrust-rate limit, the thrust also stays
/// within `max_thrust_rate · dt` of `previous_thrust`.
#[inline(always)]
pub fn clip_control<F: Lanes>(u: &[F; 4], previous_thrust: F, p: &DynamicsParams) -> [F; 4] {
    let mut thrust = u[0];
    if p.max_thrust_rate > 0.0 {
        let step = F::splat(p.max_thrust_rate * p.dt);
        thrust = clamp_f32(thrust, previous_thrust - step, previous_thrust + step);
    }
    let r = F::splat(p.rate_command_limit);
    [
        clamp_f32(thrust, F::splat(p.thrust_min), F::splat(p.thrust_max)),
        clamp_f32(u[1], -r, r),
        clamp_f32(u[2], -r, r),
        clamp_f32(u[3], -r, r),
    ]
}

/// The state's time derivative under control `u` (already clipped).
#[inline(always)]
pub fn dynamics<F: Lanes>(x: &[F; NX], u: &[F; 4], p: &DynamicsParams) -> [F; NX] {
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let (wx, wy, wz) = (x[W], x[W + 1], x[W + 2]);
    let half = F::splat(0.5);
    let two = F::splat(2.0);
    // v̇ = (F/m) R(q) e₃ + g − (c_v/m) v
    let thrust_acc = u[0] / F::splat(p.mass);
    let drag = F::splat(p.linear_drag / p.mass);
    // ω̇ = (ω_d − ω)/τ − c_ω ω
    let inv_tau = F::splat(1.0 / p.rate_time_constant);
    let damping = F::splat(p.rate_damping);
    let mut dx = [
        // ṗ = v
        x[V],
        x[V + 1],
        x[V + 2],
        // q̇ = ½ q ⊗ (0, ω)
        half * (-qx * wx - qy * wy - qz * wz),
        half * (qw * wx + qy * wz - qz * wy),
        half * (qw * wy + qz * wx - qx * wz),
        half * (qw * wz + qx * wy - qy * wx),
        thrust_acc * two * (qx * qz + qw * qy) - drag * x[V],
        thrust_acc * two * (qy * qz - qw * qx) - drag * x[V + 1],
        thrust_acc * (F::splat(1.0) - two * (qx * qx + qy * qy))
            - F::splat(p.gravity)
            - drag * x[V + 2],
        (u[1] - wx) * inv_tau - damping * wx,
        (u[2] - wy) * inv_tau - damping * wy,
        (u[3] - wz) * inv_tau - damping * wz,
    ];
    // A uniform branch: the paper's model has no body-axis drag, and its bits stay.
    if p.has_body_drag() {
        let b = body_drag(x, p);
        for i in 0..3 {
            dx[V + i] = dx[V + i] - b[i];
        }
    }
    dx
}

/// The body-axis drag's deceleration (1/m)·R·diag(d)·Rᵀ·v (m/s², world frame) of `x`.
#[inline(always)]
pub fn body_drag<F: Lanes>(x: &[F; NX], p: &DynamicsParams) -> [F; 3] {
    let (qw, qx, qy, qz) = (x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
    let one = F::splat(1.0);
    let two = F::splat(2.0);
    // R(q), row by row.
    let r = [
        [
            one - two * (qy * qy + qz * qz),
            two * (qx * qy - qw * qz),
            two * (qx * qz + qw * qy),
        ],
        [
            two * (qx * qy + qw * qz),
            one - two * (qx * qx + qz * qz),
            two * (qy * qz - qw * qx),
        ],
        [
            two * (qx * qz - qw * qy),
            two * (qy * qz + qw * qx),
            one - two * (qx * qx + qy * qy),
        ],
    ];
    let inv_m = 1.0 / p.mass;
    let d = [
        F::splat(p.body_drag_x * inv_m),
        F::splat(p.body_drag_y * inv_m),
        F::splat(p.body_drag_z * inv_m),
    ];
    let (vx, vy, vz) = (x[V], x[V + 1], x[V + 2]);
    // The body-frame velocity Rᵀ·v, scaled per axis.
    let f: [F; 3] = core::array::from_fn(|j| (r[0][j] * vx + r[1][j] * vy + r[2][j] * vz) * d[j]);
    core::array::from_fn(|i| r[i][0] * f[0] + r[i][1] * f[1] + r[i][2] * f[2])
}

#[inline(always)]
fn add_scaled<F: Lanes>(x: &[F; NX], k: &[F; NX], h: F) -> [F; NX] {
    let mut y = [F::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + h * k[i];
    }
    y
}

/// Normalises the quaternion and scales the speed and body-rate norms down to their limits.
#[inline(always)]
pub fn project_state<F: Lanes>(x: &mut [F; NX], p: &DynamicsParams) {
    let qn = (x[Q] * x[Q] + x[Q + 1] * x[Q + 1] + x[Q + 2] * x[Q + 2] + x[Q + 3] * x[Q + 3]).sqrt();
    for i in 0..4 {
        x[Q + i] /= qn;
    }
    let max_speed = F::splat(p.max_speed);
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2]).sqrt();
    let fast = speed.cmp_gt(max_speed);
    if fast.any() {
        let s = fast.blend(max_speed / speed, F::splat(1.0));
        for i in 0..3 {
            x[V + i] = fast.blend(x[V + i] * s, x[V + i]);
        }
    }
    let max_rate = F::splat(p.max_rate);
    let rate = (x[W] * x[W] + x[W + 1] * x[W + 1] + x[W + 2] * x[W + 2]).sqrt();
    let spinning = rate.cmp_gt(max_rate);
    if spinning.any() {
        let s = spinning.blend(max_rate / rate, F::splat(1.0));
        for i in 0..3 {
            x[W + i] = spinning.blend(x[W + i] * s, x[W + i]);
        }
    }
}

/// [`dynamics`] with a disturbance acceleration `a` (m/s², world frame) added to v̇: what
/// the disturbance observer (`crate::observer`) estimates the model misses (wind, mass and
/// drag error). Added after the model's terms, so a zero `a` would only change the signs
/// of zeros; the rollouts call it only for a nonzero disturbance.
#[inline(always)]
pub fn disturbed_dynamics<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    a: &[F; 3],
    p: &DynamicsParams,
) -> [F; NX] {
    let mut dx = dynamics(x, u, p);
    for i in 0..3 {
        dx[V + i] += a[i];
    }
    dx
}

/// One classic RK4 step of `dt` with the (clipped) control held, then [`project_state`];
/// with `p.rate_decay_half` > 0 the body rates are integrated exactly (`rk4_exact_rates`).
#[inline(always)]
pub fn rk4_step<F: Lanes>(x: &[F; NX], u: &[F; 4], p: &DynamicsParams) -> [F; NX] {
    rk4_staged(x, [u, u, u], None, p)
}

/// [`rk4_step`] of [`disturbed_dynamics`]: the disturbance acceleration `a` (m/s², world
/// frame) held over the step with the control.
#[inline(always)]
pub fn rk4_step_disturbed<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    a: &[F; 3],
    p: &DynamicsParams,
) -> [F; NX] {
    rk4_staged(x, [u, u, u], Some(a), p)
}

/// The RK4 step whose stages take `stages[0]` at the step's start, `stages[1]` at its
/// middle and `stages[2]` at its end (a lagging thrust, [`lagged_controls`]; the same
/// control three times is [`rk4_step`]), under the disturbance `a` when there is one;
/// with `p.rate_decay_half` > 0 the body rates are integrated exactly under the
/// first stage's rate command.
#[inline(always)]
pub fn rk4_staged<F: Lanes>(
    x: &[F; NX],
    stages: [&[F; 4]; 3],
    a: Option<&[F; 3]>,
    p: &DynamicsParams,
) -> [F; NX] {
    if p.rate_decay_half > 0.0 {
        rk4_exact_rates(x, stages, a, p)
    } else {
        rk4_with(x, stages, a, p)
    }
}

/// The RK4 step of the held command `u` from the motors' thrust `motor`, which it carries
/// to the step's end: under a thrust lag (`p.thrust_decay_half` > 0) the stages take the
/// lagging thrust ([`lagged_controls`]); without one they take `u` itself ([`rk4_step`],
/// or [`rk4_step_disturbed`] under `a`) and `motor` is left as it is.
#[inline(always)]
pub fn rk4_step_lagged<F: Lanes>(
    x: &[F; NX],
    u: &[F; 4],
    motor: &mut F,
    a: Option<&[F; 3]>,
    p: &DynamicsParams,
) -> [F; NX] {
    if p.thrust_decay_half > 0.0 {
        let [u0, u_half, u_end] = lagged_controls(u, *motor, p.thrust_decay_half);
        *motor = u_end[0];
        rk4_staged(x, [&u0, &u_half, &u_end], a, p)
    } else {
        rk4_staged(x, [u, u, u], a, p)
    }
}

/// The state's time derivative under `u`, with the disturbance `a` when there is one: what
/// both RK4 steps take at each stage.
#[inline(always)]
fn derivative<F: Lanes>(
    s: &[F; NX],
    u: &[F; 4],
    a: Option<&[F; 3]>,
    p: &DynamicsParams,
) -> [F; NX] {
    match a {
        Some(a) => disturbed_dynamics(s, u, a, p),
        None => dynamics(s, u, p),
    }
}

/// The RK4 step of [`derivative`], then [`project_state`].
///
/// A function, not a closure: a closure is compiled as its own function for the build's
/// target and need not inline, so inside the CPU backend's `#[target_feature]` entry
/// points (run-time AVX2/AVX-512 dispatch) its lane operations would be calls.
#[inline(always)]
fn rk4_with<F: Lanes>(
    x: &[F; NX],
    [u0, u_half, u_end]: [&[F; 4]; 3],
    a: Option<&[F; 3]>,
    p: &DynamicsParams,
) -> [F; NX] {
    let h = F::splat(p.dt);
    let half_h = F::splat(0.5 * p.dt);
    let sixth = F::splat(p.dt / 6.0);
    let two = F::splat(2.0);
    // `k1 + 2·k2 + 2·k3 + k4` adds left to right, so it is summed as each slope comes: the
    // same operations in the same order, with one slope less held at a time.
    let k1 = derivative(x, u0, a, p);
    let k2 = derivative(&add_scaled(x, &k1, half_h), u_half, a, p);
    let mut sum = [F::ZERO; NX];
    for i in 0..NX {
        sum[i] = k1[i] + two * k2[i];
    }
    let k3 = derivative(&add_scaled(x, &k2, half_h), u_half, a, p);
    for i in 0..NX {
        sum[i] += two * k3[i];
    }
    let k4 = derivative(&add_scaled(x, &k3, h), u_end, a, p);
    let mut y = [F::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + sixth * (sum[i] + k4[i]);
    }
    project_state(&mut y, p);
    y
}

/// The RK4 step with the body rates integrated exactly: ω̇ = (ω_d − ω)/τ − c·ω is linear
/// in ω under a held command, so ω(s) = ω_ss + (ω₀ − ω_ss)·e^(−a·s) with a = 1/τ + c and
/// ω_ss = ω_d/(τ·a). The stages take ω at 0, h/2 and h from it (RK4's nodes), the rest of
/// the state is RK4's, and the step ends on the exact ω: stable for any h against τ.
#[inline(always)]
fn rk4_exact_rates<F: Lanes>(
    x: &[F; NX],
    [u0, u_half, u_end]: [&[F; 4]; 3],
    a: Option<&[F; 3]>,
    p: &DynamicsParams,
) -> [F; NX] {
    #[inline(always)]
    fn with_rates<F: Lanes>(mut s: [F; NX], w: &[F; 3]) -> [F; NX] {
        s[W] = w[0];
        s[W + 1] = w[1];
        s[W + 2] = w[2];
        s
    }
    let h = F::splat(p.dt);
    let half_h = F::splat(0.5 * p.dt);
    let sixth = F::splat(p.dt / 6.0);
    let two = F::splat(2.0);
    let half_decay = F::splat(p.rate_decay_half);
    let full_decay = F::splat(p.rate_decay_half * p.rate_decay_half);
    let gain = F::splat(1.0 / (1.0 + p.rate_damping * p.rate_time_constant));
    let steady: [F; 3] = core::array::from_fn(|i| u0[1 + i] * gain);
    let w_half: [F; 3] = core::array::from_fn(|i| steady[i] + (x[W + i] - steady[i]) * half_decay);
    let w_end: [F; 3] = core::array::from_fn(|i| steady[i] + (x[W + i] - steady[i]) * full_decay);
    let k1 = derivative(x, u0, a, p);
    let k2 = derivative(
        &with_rates(add_scaled(x, &k1, half_h), &w_half),
        u_half,
        a,
        p,
    );
    let mut sum = [F::ZERO; NX];
    for i in 0..NX {
        sum[i] = k1[i] + two * k2[i];
    }
    let k3 = derivative(
        &with_rates(add_scaled(x, &k2, half_h), &w_half),
        u_half,
        a,
        p,
    );
    for i in 0..NX {
        sum[i] += two * k3[i];
    }
    let k4 = derivative(&with_rates(add_scaled(x, &k3, h), &w_end), u_end, a, p);
    let mut y = [F::ZERO; NX];
    for i in 0..NX {
        y[i] = x[i] + sixth * (sum[i] + k4[i]);
    }
    let mut y = with_rates(y, &w_end);
    project_state(&mut y, p);
    y
}

#[cfg(test)]
mod tests;
