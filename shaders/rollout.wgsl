// The MPPI rollouts, one invocation per sample and vehicle: sample the noise, integrate
// the horizon, accumulate the cost, and reduce the workgroup's cost range while the costs
// are in hand. (The parity probes are shaders/probes.wgsl.)
//
// WGSL twin of `src/kernels/rollout.rs`. The host builds the module by concatenating
// the shared files (shaders/shared/*.wgsl, one of the two workgroup_*.wgsl) and this file.
// Bindings: see batch.wgsl; block records: see block.wgsl.

// The total cost of one rollout of vehicle `v` (its inputs at `base`, its sampling
// parameters `rp`); +∞ when it collides with an obstacle, else NaN when any part of it is
// not finite.
//
// Reads the start state, the disturbance acceleration added to the model's v̇, the N
// nominal controls and the N + 1 reference samples (the current one first) from the
// vehicle's `inputs`; the knots from the batch's parameters.
fn rollout(base: u32, rp: RolloutParams, sample: u32) -> f32 {
    let cp = batch.cost;
    let reference_offset = base + input_reference_offset(rp.horizon);
    var x = load_state(base + INPUT_STATE_OFFSET);
    var total = 0.0;
    var collided = false;
    var previous = Control(0.0, 0.0, 0.0, 0.0);
    var applied_thrust = rp.previous_control[0];
    var motor = rp.motor_thrust;
    var du = Control(0.0, 0.0, 0.0, 0.0);
    let a = vec3<f32>(
        inputs[base + INPUT_DISTURBANCE_OFFSET],
        inputs[base + INPUT_DISTURBANCE_OFFSET + 1u],
        inputs[base + INPUT_DISTURBANCE_OFFSET + 2u],
    );
    // The same for every sample of the vehicle: a uniform branch, and exactly the
    // undisturbed step when there is no disturbance.
    let disturbed = any(a != vec3<f32>(0.0));
    for (var step = 0u; step < rp.horizon; step++) {
        let knot = batch.knots[step];
        // The step's own length; a uniform horizon's is `dp.dt` itself, bit for bit.
        var dp = batch.dynamics;
        dp.dt = knot.step_s;
        dp.rate_decay_half = knot.rate_decay_half;
        dp.thrust_decay_half = knot.thrust_decay_half;
        let n = load_control(base + INPUT_NOMINAL_OFFSET + 4u * step);
        du = correlated_noise(rp, knot, sample, step, du);
        let raw = Control(n[0] + du[0], n[1] + du[1], n[2] + du[2], n[3] + du[3]);
        let u = clip_control(raw, applied_thrust, dp);
        applied_thrust = u[0];
        // Uniform branches: the same model and disturbance for every sample.
        x = rk4_step_lagged(x, u, &motor, disturbed, a, dp);
        let r = load_state(reference_offset + NX * reference_index(step, cp));
        total += weighted_stage_cost(x, u, r, step, rp.horizon, knot.time_weight, cp) * knot.stage_scale;
        if (step > 0u) {
            total += smoothness_cost(u, previous, cp) * knot.smoothness_scale;
        } else if (rp.first_step_smoothness > 0.0) {
            total += rp.first_step_smoothness * smoothness_cost(u, rp.previous_control, cp) * knot.smoothness_scale;
        }
        if (cp.obstacle_count > 0u) {
            let oc = obstacle_cost(vec3<f32>(x[P], x[P + 1u], x[P + 2u]), knot.end_s, base, rp.horizon, cp);
            total += oc.x * knot.stage_scale;
            collided = collided || oc.y > 0.0;
        }
        if (cp.limits.mask != 0u) {
            total += limit_cost(x, cp.limits) * knot.stage_scale;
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
