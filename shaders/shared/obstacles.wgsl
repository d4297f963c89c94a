// Obstacles in the cost: spheres and finite vertical cylinders, static or moving.
//
// WGSL twin of `src/kernels/obstacles.rs`. Concatenated after `shaders/shared/batch.wgsl`:
// the obstacles lie in each vehicle's `inputs` after the reference samples, 12 floats each, in the layout
// of the Rust `Obstacle`: position (x, y, z, kind), velocity (x, y, z, radius), size
// (height, 0, 0, 0). Keep in sync with `struct Obstacle` in src/kernels/obstacles.rs.

const OBSTACLE_SPHERE: f32 = 0.0;
const OBSTACLE_FLOATS: u32 = 12u;

struct Obstacle {
    position: vec4<f32>,
    velocity: vec4<f32>,
    size: vec4<f32>,
}

// Where the obstacles start in a vehicle's inputs.
fn input_obstacle_offset(horizon: u32) -> u32 {
    return input_reference_offset(horizon) + NX * (horizon + 1u);
}

// Obstacle `i` of the vehicle whose inputs start at `base`.
fn load_obstacle(base: u32, horizon: u32, i: u32) -> Obstacle {
    let o = base + input_obstacle_offset(horizon) + OBSTACLE_FLOATS * i;
    return Obstacle(
        vec4<f32>(inputs[o], inputs[o + 1u], inputs[o + 2u], inputs[o + 3u]),
        vec4<f32>(inputs[o + 4u], inputs[o + 5u], inputs[o + 6u], inputs[o + 7u]),
        vec4<f32>(inputs[o + 8u], inputs[o + 9u], inputs[o + 10u], inputs[o + 11u]),
    );
}

// Signed distance (m) from `p` to the obstacle's surface `t` seconds after the batch's
// time: negative inside.
fn obstacle_distance(p: vec3<f32>, t: f32, o: Obstacle) -> f32 {
    let cx = o.position[0] + o.velocity[0] * t;
    let cy = o.position[1] + o.velocity[1] * t;
    let cz = o.position[2] + o.velocity[2] * t;
    let r = o.velocity[3];
    let dx = p[0] - cx;
    let dy = p[1] - cy;
    let dz = p[2] - cz;
    if (o.position[3] == OBSTACLE_SPHERE) {
        return sqrt(dx * dx + dy * dy + dz * dz) - r;
    }
    let radial = sqrt(dx * dx + dy * dy) - r;
    let vertical = max(-dz, dz - o.size[0]);
    if (radial <= 0.0 && vertical <= 0.0) {
        return max(radial, vertical);
    }
    let a = max(radial, 0.0);
    let b = max(vertical, 0.0);
    return sqrt(a * a + b * b);
}

// The obstacles' cost for position `p` at time `t`, and 1.0 in .y when it collides, for
// the vehicle whose inputs start at `base`.
fn obstacle_cost(p: vec3<f32>, t: f32, base: u32, horizon: u32, c: CostParams) -> vec2<f32> {
    let vehicle_radius = c.obstacle[0];
    let margin = c.obstacle[1];
    let weight = c.obstacle[2];
    var cost = 0.0;
    var collided = 0.0;
    for (var i = 0u; i < c.obstacle_count; i++) {
        let d = obstacle_distance(p, t, load_obstacle(base, horizon, i)) - vehicle_radius;
        if (d < 0.0) {
            collided = 1.0;
        } else if (d < margin) {
            let x = 1.0 - d / margin;
            cost += weight * x * x;
        }
    }
    return vec2<f32>(cost, collided);
}
