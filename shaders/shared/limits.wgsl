// Declared limits in the cost: floor, ceiling, box, maximum tilt, maximum speed.
//
// WGSL twin of `src/kernels/limits.rs` (see there for the penalty and the slacks' units:
// the tilt's is a cosine, the speed's a square). Concatenated after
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
    // Floor (m, z up), ceiling (m), cosine of the maximum tilt, square of the maximum speed.
    altitude: vec4<f32>,
    // The box's least corner (m, world), then unused.
    box_min: vec4<f32>,
    // The box's greatest corner (m, world), then unused.
    box_max: vec4<f32>,
    // One over the margins inside the limits, in the slacks' units: position, tilt, speed,
    // unused.
    inverse_margins: vec4<f32>,
}

// The penalty of one limit at `slack` (how far inside it) given one over its margin: 0
// beyond the margin inside, w·(1 − slack/margin)² nearer and past the limit, at most the cap.
fn limit_penalty(slack: f32, inverse_margin: f32, l: LimitParams) -> f32 {
    let x = 1.0 - slack * inverse_margin;
    let penalty = l.weight * x * x;
    let capped = select(l.cap, penalty, penalty < l.cap);
    return select(0.0, capped, x > 0.0);
}

// The cosine of the tilt of attitude (w, x, y, z), exact for quaternions of any norm.
fn tilt_cosine(qw: f32, qx: f32, qy: f32, qz: f32) -> f32 {
    let level = qw * qw + qz * qz;
    let tilted = qx * qx + qy * qy;
    return (level - tilted) / (level + tilted);
}

// The declared limits' cost of state `x`.
fn limit_cost(x: State, l: LimitParams) -> f32 {
    var cost = 0.0;
    let position_inverse = l.inverse_margins[0];
    if ((l.mask & LIMIT_FLOOR) != 0u) {
        cost += limit_penalty(x[P + 2u] - l.altitude[0], position_inverse, l);
    }
    if ((l.mask & LIMIT_CEILING) != 0u) {
        cost += limit_penalty(l.altitude[1] - x[P + 2u], position_inverse, l);
    }
    if ((l.mask & LIMIT_BOX) != 0u) {
        // Unrolled: constant indices keep the state in registers.
        cost += limit_penalty(x[P] - l.box_min[0], position_inverse, l);
        cost += limit_penalty(l.box_max[0] - x[P], position_inverse, l);
        cost += limit_penalty(x[P + 1u] - l.box_min[1], position_inverse, l);
        cost += limit_penalty(l.box_max[1] - x[P + 1u], position_inverse, l);
        cost += limit_penalty(x[P + 2u] - l.box_min[2], position_inverse, l);
        cost += limit_penalty(l.box_max[2] - x[P + 2u], position_inverse, l);
    }
    if ((l.mask & LIMIT_TILT) != 0u) {
        let cosine = tilt_cosine(x[Q], x[Q + 1u], x[Q + 2u], x[Q + 3u]);
        cost += limit_penalty(cosine - l.altitude[2], l.inverse_margins[1], l);
    }
    if ((l.mask & LIMIT_SPEED) != 0u) {
        let speed2 = x[V] * x[V] + x[V + 1u] * x[V + 1u] + x[V + 2u] * x[V + 2u];
        cost += limit_penalty(l.altitude[3] - speed2, l.inverse_margins[2], l);
    }
    return cost;
}
