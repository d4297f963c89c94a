// Quadrotor dynamics and the RK4 step, in f32, as the rollouts compute them.
//
// WGSL twin of `src/kernels/dynamics.rs`: same function names, same argument order,
// same index constants (`src/state.rs`).
//
// State x (13): position p (m, world frame, z up), unit quaternion q (w, x, y, z,
// body → world), linear velocity v (m/s, world frame), body rates ω (rad/s, body frame).
// Control u (4): total thrust F_t (N, along body +z) and the desired body rates ω_d (rad/s).
//
// Concatenated after `shaders/shared/rng.wgsl`; `shaders/shared/cost.wgsl` follows.

// Index of the first position component (x; y and z follow).
const P: u32 = 0u;
// Index of the quaternion's scalar part w (x, y, z follow).
const Q: u32 = 3u;
// Index of the first linear-velocity component.
const V: u32 = 7u;
// Index of the first body-rate component.
const W: u32 = 10u;
// Number of state components.
const NX: u32 = 13u;
// Number of control components: thrust and three body rates.
const NU: u32 = 4u;

// A rollout state, laid out as described above (Rust: `StateF32`).
alias State = array<f32, 13>;
// A control: thrust (N) and desired body rates (rad/s) (Rust: `ControlF32`).
alias Control = vec4<f32>;

// The model's constants as the kernels read them (80 bytes).
//
// Keep in sync with `struct DynamicsParams` in `src/kernels/dynamics.rs`.
struct DynamicsParams {
    // Vehicle mass (kg).
    mass: f32,
    // Linear drag coefficient c_v (N·s/m); the acceleration is −(c_v/m)·v.
    linear_drag: f32,
    // Time constant τ_ω of the body-rate response (s).
    rate_time_constant: f32,
    // Rate damping c_ω (1/s).
    rate_damping: f32,
    // Least thrust (N).
    thrust_min: f32,
    // Most thrust (N).
    thrust_max: f32,
    // Limit on each commanded body rate (rad/s).
    rate_command_limit: f32,
    // Largest speed |v| (m/s); faster states are scaled down to it.
    max_speed: f32,
    // Largest body-rate norm |ω| (rad/s); faster states are scaled down to it.
    max_rate: f32,
    // Largest thrust change per second (N/s); 0 turns the limit off.
    max_thrust_rate: f32,
    // Integration step (s).
    dt: f32,
    // Gravity's magnitude (m/s²).
    gravity: f32,
    // How the body rates are integrated: 0 by RK4 with the rest of the state; otherwise
    // exactly, this being e^(−a·dt/2) for a = 1/τ_ω + c_ω (the knots carry each step's).
    rate_decay_half: f32,
    // How the thrust follows its command: 0 at once; otherwise e^(−dt/(2·τ_T)), the
    // motors' lag's decay over half a step (the knots carry each step's).
    thrust_decay_half: f32,
    // The thrust lag's time constant τ_T (s), for the host.
    thrust_time_constant: f32,
    // Linear drag per body axis (N·s/m), beside linear_drag: −(1/m)·R·diag(d)·Rᵀ·v.
    body_drag_x: f32,
    body_drag_y: f32,
    body_drag_z: f32,
    // Padding to a 16-byte multiple.
    pad0: f32,
    pad1: f32,
}

// True when the model has drag along body axes (Rust: `DynamicsParams::has_body_drag`).
fn has_body_drag(p: DynamicsParams) -> bool {
    return p.body_drag_x != 0.0 || p.body_drag_y != 0.0 || p.body_drag_z != 0.0;
}

// The controls a step's RK4 stages take when the thrust lags its command u[0]: the motors'
// thrust at the step's start (`motor`), middle and end, u₀ + (motor − u₀)·e^(−s/τ_T).
struct LaggedControls {
    start: Control,
    half: Control,
    end: Control,
}

fn lagged_controls(u: Control, motor: f32, decay_half: f32) -> LaggedControls {
    let full = decay_half * decay_half;
    return LaggedControls(
        Control(motor, u[1], u[2], u[3]),
        Control(lagged_thrust(motor, u[0], decay_half), u[1], u[2], u[3]),
        Control(lagged_thrust(motor, u[0], full), u[1], u[2], u[3]),
    );
}

// The motors' thrust after a time over which the lag's decay is `decay`, from `motor` under
// the held command `commanded` (Rust: `lagged_thrust`).
fn lagged_thrust(motor: f32, commanded: f32, decay: f32) -> f32 {
    return commanded + (motor - commanded) * decay;
}

// The body-axis drag's deceleration (1/m)·R·diag(d)·Rᵀ·v (m/s², world frame) of `x`.
fn body_drag(x: State, p: DynamicsParams) -> vec3<f32> {
    let qw = x[Q];
    let qx = x[Q + 1u];
    let qy = x[Q + 2u];
    let qz = x[Q + 3u];
    // R(q)'s columns are the body axes in the world frame.
    let c0 = vec3<f32>(1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy + qw * qz), 2.0 * (qx * qz - qw * qy));
    let c1 = vec3<f32>(2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz + qw * qx));
    let c2 = vec3<f32>(2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy));
    let inv_m = 1.0 / p.mass;
    let v = vec3<f32>(x[V], x[V + 1u], x[V + 2u]);
    let f0 = (c0.x * v.x + c0.y * v.y + c0.z * v.z) * (p.body_drag_x * inv_m);
    let f1 = (c1.x * v.x + c1.y * v.y + c1.z * v.z) * (p.body_drag_y * inv_m);
    let f2 = (c2.x * v.x + c2.y * v.y + c2.z * v.z) * (p.body_drag_z * inv_m);
    return vec3<f32>(
        c0.x * f0 + c1.x * f1 + c2.x * f2,
        c0.y * f0 + c1.y * f1 + c2.y * f2,
        c0.z * f0 + c1.z * f1 + c2.z * f2,
    );
}

// Rust's `f32::clamp`: written as comparisons so a NaN stays NaN (WGSL's `clamp` does not
// promise that).
fn clamp_f32(x: f32, lo: f32, hi: f32) -> f32 {
    var y = x;
    if (y < lo) {
        y = lo;
    }
    if (y > hi) {
        y = hi;
    }
    return y;
}

// Clamps a control to the actuator limits; with a thrust-rate limit, the thrust also stays
// within `max_thrust_rate · dt` of `previous_thrust`.
fn clip_control(u: Control, previous_thrust: f32, p: DynamicsParams) -> Control {
    var thrust = u[0];
    if (p.max_thrust_rate > 0.0) {
        let step = p.max_thrust_rate * p.dt;
        thrust = clamp_f32(thrust, previous_thrust - step, previous_thrust + step);
    }
    let r = p.rate_command_limit;
    return Control(
        clamp_f32(thrust, p.thrust_min, p.thrust_max),
        clamp_f32(u[1], -r, r),
        clamp_f32(u[2], -r, r),
        clamp_f32(u[3], -r, r),
    );
}

// The state's time derivative under control `u` (already clipped).
fn dynamics(x: State, u: Control, p: DynamicsParams) -> State {
    let qw = x[Q];
    let qx = x[Q + 1u];
    let qy = x[Q + 2u];
    let qz = x[Q + 3u];
    let wx = x[W];
    let wy = x[W + 1u];
    let wz = x[W + 2u];
    var dx: State;
    // ṗ = v
    dx[P] = x[V];
    dx[P + 1u] = x[V + 1u];
    dx[P + 2u] = x[V + 2u];
    // q̇ = ½ q ⊗ (0, ω)
    dx[Q] = 0.5 * (-qx * wx - qy * wy - qz * wz);
    dx[Q + 1u] = 0.5 * (qw * wx + qy * wz - qz * wy);
    dx[Q + 2u] = 0.5 * (qw * wy + qz * wx - qx * wz);
    dx[Q + 3u] = 0.5 * (qw * wz + qx * wy - qy * wx);
    // v̇ = (F/m) R(q) e₃ + g − (c_v/m) v
    let thrust_acc = u[0] / p.mass;
    let drag = p.linear_drag / p.mass;
    dx[V] = thrust_acc * 2.0 * (qx * qz + qw * qy) - drag * x[V];
    dx[V + 1u] = thrust_acc * 2.0 * (qy * qz - qw * qx) - drag * x[V + 1u];
    dx[V + 2u] = thrust_acc * (1.0 - 2.0 * (qx * qx + qy * qy)) - p.gravity - drag * x[V + 2u];
    // ω̇ = (ω_d − ω)/τ − c_ω ω
    let inv_tau = 1.0 / p.rate_time_constant;
    dx[W] = (u[1] - wx) * inv_tau - p.rate_damping * wx;
    dx[W + 1u] = (u[2] - wy) * inv_tau - p.rate_damping * wy;
    dx[W + 2u] = (u[3] - wz) * inv_tau - p.rate_damping * wz;
    if (has_body_drag(p)) {
        let b = body_drag(x, p);
        dx[V] -= b.x;
        dx[V + 1u] -= b.y;
        dx[V + 2u] -= b.z;
    }
    return dx;
}

// `dynamics` with a disturbance acceleration `a` (m/s², world frame) added to v̇ after the
// model's terms; the rollouts call it only for a nonzero disturbance.
fn disturbed_dynamics(x: State, u: Control, a: vec3<f32>, p: DynamicsParams) -> State {
    var dx = dynamics(x, u, p);
    dx[V] += a.x;
    dx[V + 1u] += a.y;
    dx[V + 2u] += a.z;
    return dx;
}

fn add_scaled(x: State, k: State, h: f32) -> State {
    // Unrolled with constant indices so the state stays in registers (an indexed loop
    // sends the array to scratch memory on some drivers, lavapipe among them).
    return State(
        x[0] + h * k[0],
        x[1] + h * k[1],
        x[2] + h * k[2],
        x[3] + h * k[3],
        x[4] + h * k[4],
        x[5] + h * k[5],
        x[6] + h * k[6],
        x[7] + h * k[7],
        x[8] + h * k[8],
        x[9] + h * k[9],
        x[10] + h * k[10],
        x[11] + h * k[11],
        x[12] + h * k[12],
    );
}

// Normalises the quaternion and scales the speed and body-rate norms down to their limits.
fn project_state(x: ptr<function, State>, p: DynamicsParams) {
    let qn = sqrt((*x)[Q] * (*x)[Q] + (*x)[Q + 1u] * (*x)[Q + 1u] + (*x)[Q + 2u] * (*x)[Q + 2u]
        + (*x)[Q + 3u] * (*x)[Q + 3u]);
    (*x)[Q] /= qn;
    (*x)[Q + 1u] /= qn;
    (*x)[Q + 2u] /= qn;
    (*x)[Q + 3u] /= qn;
    let speed = sqrt((*x)[V] * (*x)[V] + (*x)[V + 1u] * (*x)[V + 1u] + (*x)[V + 2u] * (*x)[V + 2u]);
    if (speed > p.max_speed) {
        let s = p.max_speed / speed;
        (*x)[V] *= s;
        (*x)[V + 1u] *= s;
        (*x)[V + 2u] *= s;
    }
    let rate = sqrt((*x)[W] * (*x)[W] + (*x)[W + 1u] * (*x)[W + 1u] + (*x)[W + 2u] * (*x)[W + 2u]);
    if (rate > p.max_rate) {
        let s = p.max_rate / rate;
        (*x)[W] *= s;
        (*x)[W + 1u] *= s;
        (*x)[W + 2u] *= s;
    }
}

// The RK4 sum from `x` with slopes `k1 … k4` over `h`, before `project_state`.
fn rk4_sum(x: State, k1: State, k2: State, k3: State, k4: State, h: f32) -> State {
    return State(
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + h / 6.0 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + h / 6.0 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + h / 6.0 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        x[6] + h / 6.0 * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        x[7] + h / 6.0 * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
        x[8] + h / 6.0 * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
        x[9] + h / 6.0 * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
        x[10] + h / 6.0 * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
        x[11] + h / 6.0 * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
        x[12] + h / 6.0 * (k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]),
    );
}

// The RK4 step from `x` with slopes `k1 … k4` over `h`, then `project_state`.
fn rk4_combine(x: State, k1: State, k2: State, k3: State, k4: State, h: f32, p: DynamicsParams) -> State {
    var y = rk4_sum(x, k1, k2, k3, k4, h);
    project_state(&y, p);
    return y;
}

// The body rates after a part of the step whose decay is `decay`, integrated exactly:
// ω(s) = ω_ss + (ω₀ − ω_ss)·e^(−a·s), ω_ss = ω_d/(1 + c_ω·τ_ω).
fn exact_rates(x: State, u: Control, decay: f32, p: DynamicsParams) -> vec3<f32> {
    let gain = 1.0 / (1.0 + p.rate_damping * p.rate_time_constant);
    let steady = vec3<f32>(u[1] * gain, u[2] * gain, u[3] * gain);
    return vec3<f32>(
        steady.x + (x[W] - steady.x) * decay,
        steady.y + (x[W + 1u] - steady.y) * decay,
        steady.z + (x[W + 2u] - steady.z) * decay,
    );
}

fn with_rates(s: State, w: vec3<f32>) -> State {
    var y = s;
    y[W] = w.x;
    y[W + 1u] = w.y;
    y[W + 2u] = w.z;
    return y;
}

// The state's time derivative under `u`, with the disturbance `a` when `disturbed` (a
// uniform branch): what every RK4 stage takes (Rust: `derivative`).
fn derivative(x: State, u: Control, disturbed: bool, a: vec3<f32>, p: DynamicsParams) -> State {
    if (disturbed) {
        return disturbed_dynamics(x, u, a, p);
    }
    return dynamics(x, u, p);
}

// The RK4 step with the body rates integrated exactly (Rust: `rk4_exact_rates`): the
// stages take ω at 0, h/2 and h from the exact response under u0's rate command, the step
// ends on the exact ω.
fn rk4_exact_rates(x: State, u0: Control, uh: Control, ue: Control, disturbed: bool, a: vec3<f32>, p: DynamicsParams) -> State {
    let h = p.dt;
    let w_half = exact_rates(x, u0, p.rate_decay_half, p);
    let w_end = exact_rates(x, u0, p.rate_decay_half * p.rate_decay_half, p);
    let k1 = derivative(x, u0, disturbed, a, p);
    let k2 = derivative(with_rates(add_scaled(x, k1, 0.5 * h), w_half), uh, disturbed, a, p);
    let k3 = derivative(with_rates(add_scaled(x, k2, 0.5 * h), w_half), uh, disturbed, a, p);
    let k4 = derivative(with_rates(add_scaled(x, k3, h), w_end), ue, disturbed, a, p);
    var y = with_rates(rk4_sum(x, k1, k2, k3, k4, h), w_end);
    project_state(&y, p);
    return y;
}

// The RK4 step whose stages take u0 at the step's start, uh at its middle and ue at its
// end (a lagging thrust, `lagged_controls`), under `a` when `disturbed`; with
// p.rate_decay_half > 0 the body rates are integrated exactly (Rust: `rk4_staged`).
fn rk4_staged(x: State, u0: Control, uh: Control, ue: Control, disturbed: bool, a: vec3<f32>, p: DynamicsParams) -> State {
    if (p.rate_decay_half > 0.0) {
        return rk4_exact_rates(x, u0, uh, ue, disturbed, a, p);
    }
    let h = p.dt;
    let k1 = derivative(x, u0, disturbed, a, p);
    let k2 = derivative(add_scaled(x, k1, 0.5 * h), uh, disturbed, a, p);
    let k3 = derivative(add_scaled(x, k2, 0.5 * h), uh, disturbed, a, p);
    let k4 = derivative(add_scaled(x, k3, h), ue, disturbed, a, p);
    return rk4_combine(x, k1, k2, k3, k4, h, p);
}

// The RK4 step of the held command `u` from the motors' thrust `*motor`, which it carries
// to the step's end under a thrust lag; without one the stages take `u` itself and
// `*motor` is left as it is (Rust: `rk4_step_lagged`).
fn rk4_step_lagged(x: State, u: Control, motor: ptr<function, f32>, disturbed: bool, a: vec3<f32>, p: DynamicsParams) -> State {
    if (p.thrust_decay_half > 0.0) {
        let lagged = lagged_controls(u, *motor, p.thrust_decay_half);
        *motor = lagged.end[0];
        return rk4_staged(x, lagged.start, lagged.half, lagged.end, disturbed, a, p);
    }
    return rk4_staged(x, u, u, u, disturbed, a, p);
}

// One classic RK4 step of `dt` with the (clipped) control held, then `project_state`;
// with `p.rate_decay_half` > 0 the body rates are integrated exactly (`rk4_exact_rates`).
fn rk4_step(x: State, u: Control, p: DynamicsParams) -> State {
    return rk4_staged(x, u, u, u, false, vec3<f32>(0.0), p);
}
