// Declared limits in the cost: floor, ceiling, box, maximum tilt, maximum speed.
//
// WGSL twin of `src/kernels/limits.rs` (see there for the penalty). Concatenated after
// `shaders/shared/dynamics.wgsl` (uses State, P, Q, V); `CostParams` holds a LimitParams.

const LIMIT_FLOOR: u32 = 1u;
const LIMIT_CEILING: u32 = 2u;
const LIMIT_BOX: u32 = 4u;
const LIMIT_TILT: u32 = 8u;
const LIMIT_SPEED: u32 = 16u;

// The declared limits as the kernels read them (80 bytes).
//
// Keep in sync with `struct LimitParams` in `src/kernels/limits.rs`.
struct LimitParams {
    // Which limits are declared (LIMIT_* bits); 0: none, the term is skipped.
    mask: u32,
    // Weight w of the penalty w·(1 − slack/margin)² per step.
    weight: f32,
    // The most one limit costs per step: the penalty's cap.
    cap: f32,
    // Padding to a 16-byte multiple.
    pad0: f32,
    // Floor (m, z up), ceiling (m), maximum tilt (rad), maximum speed (m/s).
    altitude: vec4<f32>,
    // The box's least corner (m, world), then unused.
    box_min: vec4<f32>,
    // The box's greatest corner (m, world), then unused.
    box_max: vec4<f32>,
    // Margins inside the limits: position (m), tilt (rad), speed (m/s), unused.
    margins: vec4<f32>,
}

// The penalty of one limit at `slack` (how far inside it): 0 beyond `margin` inside,
// w·(1 − slack/margin)² nearer and past it, at most the cap.
fn limit_penalty(slack: f32, margin: f32, l: LimitParams) -> f32 {
    let x = 1.0 - slack / margin;
    let penalty = l.weight * x * x;
    let capped = select(l.cap, penalty, penalty < l.cap);
    return select(0.0, capped, slack < margin);
}

// The tilt (rad) of attitude (w, x, y, z): the angle between the body z axis and the world's.
fn tilt_angle(qw: f32, qx: f32, qy: f32, qz: f32) -> f32 {
    return 2.0 * atan2(sqrt(qx * qx + qy * qy), sqrt(qw * qw + qz * qz));
}

// The declared limits' cost of state `x`.
fn limit_cost(x: State, l: LimitParams) -> f32 {
    var cost = 0.0;
    let position_margin = l.margins[0];
    if ((l.mask & LIMIT_FLOOR) != 0u) {
        cost += limit_penalty(x[P + 2u] - l.altitude[0], position_margin, l);
    }
    if ((l.mask & LIMIT_CEILING) != 0u) {
        cost += limit_penalty(l.altitude[1] - x[P + 2u], position_margin, l);
    }
    if ((l.mask & LIMIT_BOX) != 0u) {
        // Unrolled: constant indices keep the state in registers.
        cost += limit_penalty(x[P] - l.box_min[0], position_margin, l);
        cost += limit_penalty(l.box_max[0] - x[P], position_margin, l);
        cost += limit_penalty(x[P + 1u] - l.box_min[1], position_margin, l);
        cost += limit_penalty(l.box_max[1] - x[P + 1u], position_margin, l);
        cost += limit_penalty(x[P + 2u] - l.box_min[2], position_margin, l);
        cost += limit_penalty(l.box_max[2] - x[P + 2u], position_margin, l);
    }
    if ((l.mask & LIMIT_TILT) != 0u) {
        let tilt = tilt_angle(x[Q], x[Q + 1u], x[Q + 2u], x[Q + 3u]);
        cost += limit_penalty(l.altitude[2] - tilt, l.margins[1], l);
    }
    if ((l.mask & LIMIT_SPEED) != 0u) {
        let speed = sqrt(x[V] * x[V] + x[V + 1u] * x[V + 1u] + x[V + 2u] * x[V + 2u]);
        cost += limit_penalty(l.altitude[3] - speed, l.margins[2], l);
    }
    return cost;
}
