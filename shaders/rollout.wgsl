// The MPPI rollouts, one invocation per sample and vehicle: sample the noise, integrate
// the horizon, accumulate the cost, and reduce the workgroup's cost range while the costs
// are in hand. Also the parity probes (noise, one RK4 step, one stage cost).
//
// WGSL twin of `src/kernels/rollout.rs`. The host builds the module by concatenating
// the shared files (shaders/shared/*.wgsl, one of the two workgroup_*.wgsl) and this file.
// Bindings: see batch.wgsl; block records: see block.wgsl.

// The total cost of one rollout of vehicle `v` (its inputs at `base`, its sampling
// parameters `rp`); +∞ when it collides with an obstacle, else NaN when any part of it is
// not finite.
//
// Reads the start state, the N nominal controls and the N + 1 reference samples (the
// current one first) from the vehicle's `inputs`.
fn rollout(base: u32, rp: RolloutParams, sample: u32) -> f32 {
    let dp = batch.dynamics;
    let cp = batch.cost;
    let reference_offset = base + input_reference_offset(rp.horizon);
    var x = load_state(base + INPUT_STATE_OFFSET);
    var total = 0.0;
    var collided = false;
    var previous = Control(0.0, 0.0, 0.0, 0.0);
    var applied_thrust = rp.previous_control[0];
    var du = Control(0.0, 0.0, 0.0, 0.0);
    for (var step = 0u; step < rp.horizon; step++) {
        let n = load_control(base + INPUT_NOMINAL_OFFSET + 4u * step);
        du = correlated_noise(rp, sample, step, du);
        let raw = Control(n[0] + du[0], n[1] + du[1], n[2] + du[2], n[3] + du[3]);
        let u = clip_control(raw, applied_thrust, dp);
        applied_thrust = u[0];
        x = rk4_step(x, u, dp);
        let r = load_state(reference_offset + NX * reference_index(step, cp));
        total += stage_cost(x, u, r, step, rp.horizon, cp);
        if (step > 0u) {
            total += smoothness_cost(u, previous, cp);
        } else if (rp.first_step_smoothness > 0.0) {
            total += rp.first_step_smoothness * smoothness_cost(u, rp.previous_control, cp);
        }
        if (cp.obstacle_count > 0u) {
            let oc = obstacle_cost(vec3<f32>(x[P], x[P + 1u], x[P + 2u]), f32(step + 1u) * dp.dt, base, rp.horizon, cp);
            total += oc.x;
            collided = collided || oc.y > 0.0;
        }
        previous = u;
    }
    var finite = is_finite_f32(total);
    for (var i = 0u; i < NX; i++) {
        finite = finite && is_finite_f32(x[i]);
    }
    if (collided) {
        return f32_infinity();
    } else if (finite) {
        return total;
    } else {
        return f32_nonfinite_cost();
    }
}

// The cost of sample k of vehicle v, written to costs[v · K + k]; +∞ (and nothing written)
// for the invocations past K of the last workgroup.
fn sample_cost(v: u32, k: u32) -> f32 {
    if (k >= batch.rollout.samples) {
        return f32_infinity();
    }
    let s = rollout(v * input_stride(), vehicles[v], k);
    costs[v * batch.rollout.samples + k] = s;
    return s;
}

// The block range of one invocation's cost: itself when finite, else nothing and a
// non-finite count of 1 (0 past K), with a collided count of 1 in the count's high half
// when it collided (see BlockRange and write_block_range).
fn cost_range(k: u32, s: f32) -> BlockRange {
    if (is_finite_f32(s)) {
        return BlockRange(s, s, 0u);
    }
    let counted = k < batch.rollout.samples;
    let count = select(0u, 1u, counted) | select(0u, COLLIDED_COUNT_ONE, counted && is_collided_cost(s));
    return BlockRange(f32_infinity(), f32_neg_infinity(), count);
}

// costs[v · K + k] = the total cost of sample k of vehicle v = workgroup_id.z, and each
// workgroup's range → block record [0, 4). The first pass of every weighting.
@compute @workgroup_size(WORKGROUP_SIZE)
fn rollout_main(inv: Invocation, @builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = wg.x + wg.y * nwg.x;
    if (g >= batch.reduce.groups) {
        return;
    }
    let v = wg.z;
    let k = g * WORKGROUP_SIZE + inv.lid;
    let s = sample_cost(v, k);
    let c = cost_range(k, s);
    let r = workgroup_range(inv, c.lo, c.hi, c.count);
    if (inv.lid == 0u) {
        write_block_range(block_record(v, g), r);
    }
}

// Parity probe for clip_control + rk4_step: invocation k < samples reads a state from
// inputs[17k, 17k + 13) and a raw control from inputs[17k + 13, 17k + 17), clips it with
// batch.rollout.previous_control's thrust, steps once and writes the state to weights[13k, 13k + 13).
@compute @workgroup_size(WORKGROUP_SIZE)
fn rk4_probe_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = sample_index(gid, nwg);
    if (k >= batch.rollout.samples) {
        return;
    }
    let x = load_state(17u * k);
    let u = clip_control(load_control(17u * k + 13u), batch.rollout.previous_control[0], batch.dynamics);
    let y = rk4_step(x, u, batch.dynamics);
    for (var i = 0u; i < NX; i++) {
        weights[NX * k + i] = y[i];
    }
}

// Parity probe for normal4: invocation k < samples writes the unscaled normals of
// (sample k, step j) to weights[(k · horizon + j) · 4, + 4) for every j < horizon.
@compute @workgroup_size(WORKGROUP_SIZE)
fn noise_probe_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = sample_index(gid, nwg);
    let horizon = batch.rollout.horizon;
    if (k >= batch.rollout.samples) {
        return;
    }
    for (var j = 0u; j < horizon; j++) {
        let z = normal4(batch.rollout.seed, batch.rollout.iteration, k, j);
        let o = (k * horizon + j) * 4u;
        weights[o] = z[0];
        weights[o + 1u] = z[1];
        weights[o + 2u] = z[2];
        weights[o + 3u] = z[3];
    }
}

// Parity probe for stage_cost: invocation k < samples reads, from inputs[34k ..], a state
// (13 floats at +0), a clipped control (4 at +13), a reference sample (13 at +17), the step
// (as f32 at +30) and the horizon (as f32 at +31), and writes the stage cost to costs[k].
// inputs[34k + 32, 34k + 34) are unused.
@compute @workgroup_size(WORKGROUP_SIZE)
fn stage_cost_probe_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let k = sample_index(gid, nwg);
    if (k >= batch.rollout.samples) {
        return;
    }
    let base = 34u * k;
    let x = load_state(base);
    let u = load_control(base + 13u);
    let r = load_state(base + 17u);
    let step = u32(inputs[base + 30u]);
    let horizon = u32(inputs[base + 31u]);
    costs[k] = stage_cost(x, u, r, step, horizon, batch.cost);
}
