// Parity probes: single functions of the shared files (noise, one RK4 step, one stage
// cost) run on the device for the parity tests. Concatenated after the shared files like
// the batch modules, with the same bind group; compiled only when a test first asks for a
// probe (`src/backend/gpu/probes.rs`), never by a controller.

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
