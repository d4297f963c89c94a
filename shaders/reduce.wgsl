// From rollout costs to the control update: min-subtracted softmax weights, their
// statistics, and the weighted sum of the (regenerated) noise.
//
// WGSL twin of `src/kernels/reduce.rs`. The host builds the module by concatenating
// shaders/shared/rng.wgsl, shaders/shared/dynamics.wgsl, shaders/shared/cost.wgsl,
// shaders/shared/batch.wgsl and this file, in that order. Bindings and the layouts of
// `partials` and `result`: see batch.wgsl.
//
// The passes, in order, each after the previous one has finished (G = batch.reduce.groups
// = ceil(K / WORKGROUP_SIZE); "G groups" means a dispatch of nwg.x · nwg.y ≥ G workgroups,
// 2-D when G > 65535; workgroups past G write nothing):
//   1. minmax_partial_main   G groups      costs            → partials[0, 4G)
//   2. minmax_final_main     1 workgroup   partials         → result[0, 4)
//   with lambda = "auto" only, the temperature search (T0 = G·(6 + 4N), H = ceil(K / CHUNK)):
//   3a. temperature_partial_main  H groups      costs, result → partials[T0, T0 + 2CH)
//   3b. temperature_bracket_main  1 workgroup   partials      → result[6, 8)
//   3c. temperature_refine_main   H groups      costs, result → partials[T0, T0 + 2CH)
//   3d. temperature_final_main    1 workgroup   partials      → result[6]
//   3. weights_partial_main  G groups      costs, result    → weights, partials[4G, 6G)
//   4. weights_final_main    1 workgroup   partials         → result[4, 6)
//   5. noise_partial_main    G groups      weights          → partials[6G, 6G + 4NG)
//   6. noise_final_main      ceil(4N / WORKGROUP_SIZE) groups  partials, result → result[8, 8 + 4N)
//
// Unlike the CPU twin the weights stay unnormalised (the minimum's weight is 1, so
// Σw ≥ 1 whenever a cost is finite) and the sums are f32 trees; the update is divided by Σw
// at the end, and the host forms the effective sample size (Σw)² / Σw².

// Guards the normalised temperature against a zero spread (Rust: TEMPERATURE_EPSILON).
const TEMPERATURE_EPSILON: f32 = 1e-10;

// Offsets of the partials' regions, in floats.
fn partial_weights_offset() -> u32 {
    return batch.reduce.groups * 4u;
}
fn partial_noise_offset() -> u32 {
    return batch.reduce.groups * 6u;
}

var<workgroup> wg_min: array<f32, MAX_WG>;
var<workgroup> wg_max: array<f32, MAX_WG>;
var<workgroup> wg_count: array<u32, MAX_WG>;
var<workgroup> wg_sum: array<f32, MAX_WG>;
var<workgroup> wg_sum_sq: array<f32, MAX_WG>;
var<workgroup> wg_noise: array<vec4<f32>, MAX_WG>;
var<workgroup> wg_pair: array<vec2<f32>, MAX_WG>;

// Tree reductions over the first WORKGROUP_SIZE entries into entry 0. Every invocation of
// the workgroup must call them (they hold barriers); they start with a barrier, so the
// caller only writes its own entry first.
fn reduce_minmax_count(lid: u32) {
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            wg_min[lid] = min(wg_min[lid], wg_min[lid + stride]);
            wg_max[lid] = max(wg_max[lid], wg_max[lid + stride]);
            wg_count[lid] = wg_count[lid] + wg_count[lid + stride];
        }
        workgroupBarrier();
    }
}

fn reduce_sums(lid: u32) {
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            wg_sum[lid] = wg_sum[lid] + wg_sum[lid + stride];
            wg_sum_sq[lid] = wg_sum_sq[lid] + wg_sum_sq[lid + stride];
        }
        workgroupBarrier();
    }
}

fn reduce_noise(lid: u32) {
    workgroupBarrier();
    for (var stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (lid < stride) {
            wg_noise[lid] = wg_noise[lid] + wg_noise[lid + stride];
        }
        workgroupBarrier();
    }
}

// 1. Per workgroup g: the smallest and largest finite cost of its samples and how many are
// not finite → partials[4g] min, [4g + 1] max, [4g + 2] count (f32), [4g + 3] count (u32 bits).
// A workgroup with no finite cost writes min = +∞, max = −∞.
@compute @workgroup_size(WORKGROUP_SIZE)
fn minmax_partial_main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = sample_index(gid, nwg);
    var lo = f32_infinity();
    var hi = f32_neg_infinity();
    var nonfinite = 0u;
    if (k < batch.rollout.samples) {
        let s = costs[k];
        if (is_finite_f32(s)) {
            lo = s;
            hi = s;
        } else {
            nonfinite = 1u;
        }
    }
    wg_min[lid] = lo;
    wg_max[lid] = hi;
    wg_count[lid] = nonfinite;
    reduce_minmax_count(lid);
    let g = group_index(wg, nwg);
    if (lid == 0u && g < batch.reduce.groups) {
        partials[4u * g] = wg_min[0];
        partials[4u * g + 1u] = wg_max[0];
        partials[4u * g + 2u] = f32(wg_count[0]);
        partials[4u * g + 3u] = bitcast<f32>(wg_count[0]);
    }
}

// 2. One workgroup: result[0] min, [1] max (+∞ and −∞ when no cost is finite),
// [2] nonfinite count (f32, exact up to 2^24), [3] nonfinite count (u32 bits, exact).
@compute @workgroup_size(WORKGROUP_SIZE)
fn minmax_final_main(@builtin(local_invocation_index) lid: u32) {
    let groups = batch.reduce.groups;
    var lo = f32_infinity();
    var hi = f32_neg_infinity();
    var nonfinite = 0u;
    for (var g = lid; g < groups; g += WORKGROUP_SIZE) {
        lo = min(lo, partials[4u * g]);
        hi = max(hi, partials[4u * g + 1u]);
        // Each partial count is at most WORKGROUP_SIZE, so the f32 is exact.
        nonfinite += u32(partials[4u * g + 2u]);
    }
    wg_min[lid] = lo;
    wg_max[lid] = hi;
    wg_count[lid] = nonfinite;
    reduce_minmax_count(lid);
    if (lid == 0u) {
        result[0] = wg_min[0];
        result[1] = wg_max[0];
        result[2] = f32(wg_count[0]);
        result[3] = bitcast<f32>(wg_count[0]);
    }
}

// The adaptive temperature (Rust: `kernels::reduce`, same names): two rounds of C
// candidates, each evenly in log between a range's ends (log10 of T over the cost spread):
// the first over [LO, HI], the second over the pair of first-round candidates that brackets
// the target, its ends kept in result[6] and result[7] in between.
const TEMPERATURE_CANDIDATES: u32 = 16u;
const TEMPERATURE_LOG10_LO: f32 = -6.0;
const TEMPERATURE_LOG10_HI: f32 = 1.0;
// Samples per workgroup of the partial passes (Rust: kernels::batch::TEMPERATURE_CHUNK).
const TEMPERATURE_CHUNK: u32 = 2048u;
const LN_10: f32 = 2.302585093;

fn partial_temperature_offset() -> u32 {
    return batch.reduce.groups * (6u + 4u * batch.rollout.horizon);
}

fn candidate_log10(range: vec2<f32>, c: u32) -> f32 {
    return range.x + (range.y - range.x) * f32(c) / f32(TEMPERATURE_CANDIDATES - 1u);
}

fn candidate_inverse_temperature(spread: f32, range: vec2<f32>, c: u32) -> f32 {
    return 1.0 / (spread * exp(candidate_log10(range, c) * LN_10));
}

fn first_temperature_range() -> vec2<f32> {
    return vec2<f32>(TEMPERATURE_LOG10_LO, TEMPERATURE_LOG10_HI);
}

fn second_temperature_range() -> vec2<f32> {
    return vec2<f32>(result[RESULT_TEMPERATURE_OFFSET], result[RESULT_TEMPERATURE_OFFSET + 1u]);
}

// Per chunk g of TEMPERATURE_CHUNK samples and candidate c of the round over `range`: Σe
// and Σe² with e = exp(−(S − S_min)/T_c) over the chunk's finite costs →
// partials[T0 + 2(gC + c), + 2). Invocation lid sums candidate lid mod C over every
// (WORKGROUP_SIZE / C)-th sample of the chunk: each cost is read once per candidate, and
// one barrier suffices.
fn temperature_partial(lid: u32, g: u32, range: vec2<f32>) {
    let min_cost = result[0];
    let spread = result[1] - result[0];
    let lanes = max(WORKGROUP_SIZE / TEMPERATURE_CANDIDATES, 1u);
    let lane = lid / TEMPERATURE_CANDIDATES;
    let first = g * TEMPERATURE_CHUNK;
    let end = min(first + TEMPERATURE_CHUNK, batch.rollout.samples);
    for (var c = lid % TEMPERATURE_CANDIDATES; c < TEMPERATURE_CANDIDATES; c += WORKGROUP_SIZE) {
        let inv = candidate_inverse_temperature(spread, range, c);
        var acc = vec2<f32>(0.0);
        for (var k = first + lane; k < end; k += lanes) {
            let s = costs[k];
            if (is_finite_f32(s)) {
                let e = exp(-(s - min_cost) * inv);
                acc += vec2<f32>(e, e * e);
            }
        }
        wg_pair[c * lanes + lane] = acc;
    }
    workgroupBarrier();
    for (var c = lid; c < TEMPERATURE_CANDIDATES; c += WORKGROUP_SIZE) {
        var acc = vec2<f32>(0.0);
        for (var l = 0u; l < lanes; l++) {
            acc += wg_pair[c * lanes + l];
        }
        let o = partial_temperature_offset() + 2u * (g * TEMPERATURE_CANDIDATES + c);
        partials[o] = acc.x;
        partials[o + 1u] = acc.y;
    }
}

// Each candidate's sums over the chunks into wg_pair[c]; every invocation must call it.
fn temperature_total(lid: u32) {
    let chunks = (batch.rollout.samples + TEMPERATURE_CHUNK - 1u) / TEMPERATURE_CHUNK;
    let base = partial_temperature_offset();
    for (var c = lid; c < TEMPERATURE_CANDIDATES; c += WORKGROUP_SIZE) {
        var acc = vec2<f32>(0.0);
        for (var g = 0u; g < chunks; g++) {
            let o = base + 2u * (g * TEMPERATURE_CANDIDATES + c);
            acc += vec2<f32>(partials[o], partials[o + 1u]);
        }
        wg_pair[c] = acc;
    }
    workgroupBarrier();
}

// The effective sample size of candidate c from its sums in wg_pair[c].
fn candidate_ess(c: u32) -> f32 {
    let p = wg_pair[c];
    return p.x * p.x / p.y;
}

// The first candidate whose ESS reaches `ess_target`, or C when none does.
fn first_reaching(ess_target: f32) -> u32 {
    for (var c = 0u; c < TEMPERATURE_CANDIDATES; c++) {
        if (candidate_ess(c) >= ess_target) {
            return c;
        }
    }
    return TEMPERATURE_CANDIDATES;
}

// 3a. First round, per chunk.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_partial_main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
) {
    temperature_partial(lid, wg.x, first_temperature_range());
}

// 3b. One workgroup: the range of the first-round pair that brackets the target (Rust:
// `bracket_temperature`) → result[6], result[7].
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_bracket_main(@builtin(local_invocation_index) lid: u32) {
    temperature_total(lid);
    if (lid == 0u) {
        let range = first_temperature_range();
        let c = first_reaching(batch.reduce.ess_target);
        var bracket = vec2<f32>(range.x, range.x);
        if (c == TEMPERATURE_CANDIDATES) {
            bracket = vec2<f32>(range.y, range.y);
        } else if (c > 0u) {
            bracket = vec2<f32>(candidate_log10(range, c - 1u), candidate_log10(range, c));
        }
        result[RESULT_TEMPERATURE_OFFSET] = bracket.x;
        result[RESULT_TEMPERATURE_OFFSET + 1u] = bracket.y;
    }
}

// 3c. Second round, per chunk, over the bracket.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_refine_main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
) {
    temperature_partial(lid, wg.x, second_temperature_range());
}

// 3d. One workgroup: result[6] = the temperature whose ESS is the target, log T
// interpolated against log ESS within the bracket (Rust: `pick_temperature`); 1 when the
// spread is zero.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_final_main(@builtin(local_invocation_index) lid: u32) {
    let range = second_temperature_range();
    temperature_total(lid);
    if (lid == 0u) {
        let spread = result[1] - result[0];
        let ess_target = batch.reduce.ess_target;
        var t = 1.0;
        if (spread > 0.0 && is_finite_f32(spread)) {
            let ln_spread = log(spread);
            let c = first_reaching(ess_target);
            if (c == 0u) {
                t = exp(candidate_log10(range, 0u) * LN_10 + ln_spread);
            } else if (c == TEMPERATURE_CANDIDATES) {
                t = exp(candidate_log10(range, TEMPERATURE_CANDIDATES - 1u) * LN_10 + ln_spread);
            } else {
                let lo = log(candidate_ess(c - 1u));
                let hi = log(candidate_ess(c));
                var f = 1.0;
                if (hi > lo) {
                    f = clamp((log(ess_target) - lo) / (hi - lo), 0.0, 1.0);
                }
                let t_lo = candidate_log10(range, c - 1u) * LN_10 + ln_spread;
                let t_hi = candidate_log10(range, c) * LN_10 + ln_spread;
                t = exp(t_lo + f * (t_hi - t_lo));
            }
        }
        result[RESULT_TEMPERATURE_OFFSET] = t;
    }
}

// 3. Per sample: weights[k] = exp(−(S_k − S_min) / T), 0 for a non-finite cost, with
// T = result[6] under lambda = "auto", else λ·(S_max − S_min) + ε (weighting 0) or λ
// (weighting 1); per workgroup g:
// partials[4G + 2g] = Σw, [4G + 2g + 1] = Σw².
@compute @workgroup_size(WORKGROUP_SIZE)
fn weights_partial_main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = sample_index(gid, nwg);
    let min_cost = result[0];
    let max_cost = result[1];
    let lambda = batch.reduce.lambda;
    var temperature = lambda;
    if (batch.reduce.ess_target > 0.0) {
        temperature = result[RESULT_TEMPERATURE_OFFSET];
    } else if (batch.reduce.weighting == 0u) {
        temperature = lambda * (max_cost - min_cost) + TEMPERATURE_EPSILON;
    }
    let inv_t = 1.0 / temperature;
    var w = 0.0;
    if (k < batch.rollout.samples) {
        let s = costs[k];
        if (is_finite_f32(s)) {
            w = exp(-(s - min_cost) * inv_t);
        }
        weights[k] = w;
    }
    wg_sum[lid] = w;
    wg_sum_sq[lid] = w * w;
    reduce_sums(lid);
    let g = group_index(wg, nwg);
    if (lid == 0u && g < batch.reduce.groups) {
        let o = partial_weights_offset() + 2u * g;
        partials[o] = wg_sum[0];
        partials[o + 1u] = wg_sum_sq[0];
    }
}

// 4. One workgroup: result[4] = Σw, result[5] = Σw².
@compute @workgroup_size(WORKGROUP_SIZE)
fn weights_final_main(@builtin(local_invocation_index) lid: u32) {
    let groups = batch.reduce.groups;
    let base = partial_weights_offset();
    var sum = 0.0;
    var sum_sq = 0.0;
    for (var g = lid; g < groups; g += WORKGROUP_SIZE) {
        sum += partials[base + 2u * g];
        sum_sq += partials[base + 2u * g + 1u];
    }
    wg_sum[lid] = sum;
    wg_sum_sq[lid] = sum_sq;
    reduce_sums(lid);
    if (lid == 0u) {
        result[4] = wg_sum[0];
        result[5] = wg_sum_sq[0];
    }
}

// 5. Per workgroup g and step j: Σ_k w_k δu_{k,j} over its samples, regenerating the noise
// from its counters → partials[6G + (g · N + j) · 4, + 4).
@compute @workgroup_size(WORKGROUP_SIZE)
fn noise_partial_main(
    @builtin(global_invocation_id) gid: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let k = sample_index(gid, nwg);
    let horizon = batch.rollout.horizon;
    let g = group_index(wg, nwg);
    var w = 0.0;
    if (k < batch.rollout.samples) {
        w = weights[k];
    }
    var du = vec4<f32>(0.0);
    for (var j = 0u; j < horizon; j++) {
        var v = vec4<f32>(0.0);
        if (w != 0.0) {
            du = correlated_noise(k, j, du);
            v = w * du;
        }
        // Safe to overwrite: since the last barrier only invocation 0 reads, and only entry 0.
        wg_noise[lid] = v;
        reduce_noise(lid);
        if (lid == 0u && g < batch.reduce.groups) {
            let o = partial_noise_offset() + (g * horizon + j) * 4u;
            let s = wg_noise[0];
            partials[o] = s[0];
            partials[o + 1u] = s[1];
            partials[o + 2u] = s[2];
            partials[o + 3u] = s[3];
        }
    }
}

// 6. One invocation per output o = 4j + channel < 4N: result[8 + o] = Σ_g partial / Σw
// (0 when Σw is 0, i.e. no cost was finite).
@compute @workgroup_size(WORKGROUP_SIZE)
fn noise_final_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let o = sample_index(gid, nwg);
    let outputs = 4u * batch.rollout.horizon;
    if (o >= outputs) {
        return;
    }
    let groups = batch.reduce.groups;
    let base = partial_noise_offset();
    var sum = 0.0;
    for (var g = 0u; g < groups; g++) {
        sum += partials[base + g * outputs + o];
    }
    let sum_w = result[4];
    var update = 0.0;
    if (sum_w > 0.0) {
        update = sum / sum_w;
    }
    result[RESULT_UPDATE_OFFSET + o] = update;
}
