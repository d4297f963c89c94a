// From rollout costs to the control update: min-subtracted softmax weights, their
// statistics, and the weighted sum of the (regenerated) noise, per vehicle of the fleet.
//
// WGSL twin of `src/kernels/reduce.rs`. The host builds the module by concatenating the
// shared files (shaders/shared/*.wgsl, one of the two workgroup_*.wgsl) and this file.
// Bindings and the layouts of `partials` and `result`: see batch.wgsl; block records: see
// block.wgsl. Every pass runs for every vehicle v = workgroup_id.z at once (B vehicles).
//
// The passes of one control step, in order, each after the previous one has finished
// (G = batch.reduce.groups = ceil(K / WORKGROUP_SIZE); "G groups" means a dispatch of
// nwg.x · nwg.y ≥ G workgroups per vehicle, 2-D when G > 65535; workgroups past G do
// nothing):
//
// plain weighting with a fixed λ: no pass waits for the smallest cost; the noise pass
// weights each of its blocks relative to the block's own smallest cost, and the combine
// rescales the blocks to the vehicle's (the online, max-rescaled softmax):
//   1. rollout_main (rollout.wgsl)        G groups    → costs, block records [0, 4)
//   2. noise_main                         H' groups   costs → noise block records
//   3. combine_main                       1 group     block records → result
// normalised weighting (T = λ·(S_max − S_min) + ε), which needs the range first:
//   1. rollout_main (rollout.wgsl)        G groups    → costs, block records [0, 4)
//   2. range_main                         1 group     block records → result[0, 4)
//   3. noise_main                         H' groups   costs, result → noise block records
//   4. combine_main                       1 group     block records → result
// (H' = batch.reduce.noise_groups ≤ G: its workgroups are of NOISE_WORKGROUP_SIZE
// invocations with NOISE_SAMPLES samples each.)
// lambda = "auto": as normalised, with the temperature search between 2. and 3.
// (T0 = G · (8 + 4N), H = ceil(K / TEMPERATURE_CHUNK) within the vehicle's partials):
//   2a. temperature_partial_main  H groups  costs, result → partials[T0, T0 + 2CH)
//   2b. temperature_bracket_main  1 group   partials      → result[6, 8)
//   2c. temperature_refine_main   H groups  costs, result → partials[T0, T0 + 2CH)
//   2d. temperature_final_main    1 group   partials      → result[6]
//
// Unlike the CPU twin the weights stay unnormalised (the minimum's weight is 1, so
// Σw ≥ 1 whenever a cost is finite) and the sums are f32; the update is divided by Σw at
// the end, and the host forms the effective sample size (Σw)² / Σw².

// Guards the normalised temperature against a zero spread (Rust: TEMPERATURE_EPSILON; the
// twin of weight_temperature below is fixed_temperature in src/kernels/reduce.rs).
const TEMPERATURE_EPSILON: f32 = 1e-10;

// The temperature of the weights of the vehicle whose result starts at `r`, given its
// smallest and largest finite cost: the search's under lambda = "auto" (result[r + 6]),
// else λ·(S_max − S_min) + ε (weighting 0) or λ (weighting 1).
fn weight_temperature(min_cost: f32, max_cost: f32, r: u32) -> f32 {
    if (batch.reduce.ess_target > 0.0) {
        return result[r + RESULT_TEMPERATURE_OFFSET];
    }
    if (batch.reduce.weighting == 0u) {
        return batch.reduce.lambda * (max_cost - min_cost) + TEMPERATURE_EPSILON;
    }
    return batch.reduce.lambda;
}

// Two passes, 2. One workgroup per vehicle: the range of its costs from the block records
// → result[0] min, [1] max (+∞ and −∞ when no cost is finite), [2] collided count (u32
// bits), [3] nonfinite count, collided included (u32 bits).
@compute @workgroup_size(WORKGROUP_SIZE)
fn range_main(inv: Invocation, @builtin(workgroup_id) wg: vec3<u32>) {
    let v = wg.z;
    let range = vehicle_range(inv, v, batch.reduce.groups);
    if (inv.lid == 0u) {
        write_range(v * result_stride(), range.costs, range.collided);
    }
}

// Vehicle v's cost range and collided count over its first `groups` block records, to
// every invocation: what range_main writes and combine_main weighs from.
struct VehicleRange {
    costs: BlockRange,
    collided: u32,
}

fn vehicle_range(inv: Invocation, v: u32, groups: u32) -> VehicleRange {
    var lo = f32_infinity();
    var hi = f32_neg_infinity();
    var count = 0u;
    var collided = 0u;
    for (var g = inv.lid; g < groups; g += WORKGROUP_SIZE) {
        let o = block_record(v, g);
        lo = min(lo, partials[o]);
        hi = max(hi, partials[o + 1u]);
        count += u32(partials[o + 2u]);
        collided += bitcast<u32>(partials[o + 3u]);
    }
    let costs = workgroup_range(inv, lo, hi, count);
    let hits = workgroup_range(inv, f32_infinity(), f32_neg_infinity(), collided).count;
    return VehicleRange(costs, hits);
}

// result[r, r + 4): the range and the collided count as range_main describes them.
fn write_range(r: u32, range: BlockRange, collided: u32) {
    result[r] = range.lo;
    result[r + 1u] = range.hi;
    result[r + 2u] = bitcast<f32>(collided);
    result[r + 3u] = bitcast<f32>(range.count);
}

var<workgroup> wg_pair: array<vec2<f32>, MAX_WG>;

// The adaptive temperature (Rust: `kernels::reduce`, same names): two rounds of C
// candidates, each evenly in log between a range's ends (log10 of T over the cost spread):
// the first over [LO, HI], the second over the pair of first-round candidates that brackets
// the target, its ends kept in result[6] and result[7] in between.
const TEMPERATURE_LOG10_LO: f32 = -6.0;
const TEMPERATURE_LOG10_HI: f32 = 1.0;
const LN_10: f32 = 2.302585093;

// Where vehicle v's temperature sums start in `partials`.
fn partial_temperature_offset(v: u32) -> u32 {
    return v * partials_stride() + batch.reduce.groups * result_stride();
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

fn second_temperature_range(r: u32) -> vec2<f32> {
    return vec2<f32>(result[r + RESULT_TEMPERATURE_OFFSET], result[r + RESULT_TEMPERATURE_OFFSET + 1u]);
}

// Per chunk g of TEMPERATURE_CHUNK samples of vehicle v and candidate c of the round over `range`: Σe
// and Σe² with e = exp(−(S − S_min)/T_c) over the chunk's finite costs →
// partials[T0 + 2(gC + c), + 2). Invocation lid sums candidate lid mod C over every
// (WORKGROUP_SIZE / C)-th sample of the chunk: each cost is read once per candidate, and
// one barrier suffices.
fn temperature_partial(lid: u32, g: u32, v: u32, range: vec2<f32>) {
    let r = v * result_stride();
    let min_cost = result[r];
    let spread = result[r + 1u] - result[r];
    let costs_base = v * batch.rollout.samples;
    let lanes = max(WORKGROUP_SIZE / TEMPERATURE_CANDIDATES, 1u);
    let lane = lid / TEMPERATURE_CANDIDATES;
    let first = g * TEMPERATURE_CHUNK;
    for (var c = lid % TEMPERATURE_CANDIDATES; c < TEMPERATURE_CANDIDATES; c += WORKGROUP_SIZE) {
        let inv = candidate_inverse_temperature(spread, range, c);
        var acc = vec2<f32>(0.0);
        // Over the whole chunk (a trip count fixed at pipeline creation; see ReduceParams),
        // samples past K skipped.
        for (var i = lane; i < TEMPERATURE_CHUNK; i += lanes) {
            let k = first + i;
            if (k >= batch.rollout.samples) {
                break;
            }
            let s = costs[costs_base + k];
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
        let o = partial_temperature_offset(v) + 2u * (g * TEMPERATURE_CANDIDATES + c);
        partials[o] = acc.x;
        partials[o + 1u] = acc.y;
    }
}

// Each candidate's sums over vehicle v's chunks into wg_pair[c]; every invocation must
// call it.
fn temperature_total(lid: u32, v: u32) {
    let base = partial_temperature_offset(v);
    for (var c = lid; c < TEMPERATURE_CANDIDATES; c += WORKGROUP_SIZE) {
        var acc = vec2<f32>(0.0);
        for (var g = 0u; g < batch.reduce.temperature_chunks; g++) {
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

// 2a. First round, per chunk.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_partial_main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
) {
    temperature_partial(lid, wg.x, wg.z, first_temperature_range());
}

// 2b. One workgroup per vehicle: the range of the first-round pair that brackets the target (Rust:
// `bracket_temperature`) → result[6], result[7].
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_bracket_main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wg: vec3<u32>) {
    let r = wg.z * result_stride();
    temperature_total(lid, wg.z);
    if (lid == 0u) {
        let range = first_temperature_range();
        let c = first_reaching(batch.reduce.ess_target);
        var bracket = vec2<f32>(range.x, range.x);
        if (c == TEMPERATURE_CANDIDATES) {
            bracket = vec2<f32>(range.y, range.y);
        } else if (c > 0u) {
            bracket = vec2<f32>(candidate_log10(range, c - 1u), candidate_log10(range, c));
        }
        result[r + RESULT_TEMPERATURE_OFFSET] = bracket.x;
        result[r + RESULT_TEMPERATURE_OFFSET + 1u] = bracket.y;
    }
}

// 2c. Second round, per chunk, over the bracket.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_refine_main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wg: vec3<u32>,
) {
    temperature_partial(lid, wg.x, wg.z, second_temperature_range(wg.z * result_stride()));
}

// 2d. One workgroup per vehicle: result[6] = the temperature whose ESS is the target, log T
// interpolated against log ESS within the bracket (Rust: `pick_temperature`); 1 when the
// spread is zero.
@compute @workgroup_size(WORKGROUP_SIZE)
fn temperature_final_main(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wg: vec3<u32>) {
    let r = wg.z * result_stride();
    let range = second_temperature_range(r);
    temperature_total(lid, wg.z);
    if (lid == 0u) {
        let spread = result[r + 1u] - result[r];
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
        result[r + RESULT_TEMPERATURE_OFFSET] = t;
    }
}

// True for the plain weighting with a fixed λ, whose noise pass weights each block
// relative to its own smallest cost.
fn block_relative_weights() -> bool {
    return batch.reduce.ess_target == 0.0 && batch.reduce.weighting == 1u;
}

// The cost of sample k of vehicle v; +∞ for k ≥ K.
fn load_cost(v: u32, k: u32) -> f32 {
    if (k >= batch.rollout.samples) {
        return f32_infinity();
    }
    return costs[v * batch.rollout.samples + k];
}

// The weight exp(−(S − m)/T) of cost `s` (0 for a non-finite cost).
fn cost_weight(s: f32, m: f32, inv_t: f32) -> f32 {
    if (!is_finite_f32(s)) {
        return 0.0;
    }
    return exp(-(s - m) * inv_t);
}

// The noise pass (its pipeline's WORKGROUP_SIZE is NOISE_WORKGROUP_SIZE): batch.reduce.noise_groups
// workgroups per vehicle v, NOISE_SAMPLES samples per invocation (k, k + WORKGROUP_SIZE,
// …): their weights e = exp(−(S_k − m_b) / T) at the vehicle's temperature, relative to
// m_b = the block's own smallest finite cost (plain weighting with a fixed λ) or the
// vehicle's S_min (result[0], after range_main), and per workgroup g the record g: m_b,
// Σe, Σe², Σ e·δu (the noise regenerated from its counters). Its [1, 4) stay the rollout
// block g's.
@compute @workgroup_size(WORKGROUP_SIZE)
fn noise_main(inv: Invocation, @builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = wg.x + wg.y * nwg.x;
    if (g >= batch.reduce.noise_groups) {
        return;
    }
    let v = wg.z;
    let k = g * NOISE_SAMPLES * WORKGROUP_SIZE + inv.lid;
    let samples = vec4<u32>(k, k + WORKGROUP_SIZE, k + 2u * WORKGROUP_SIZE, k + 3u * WORKGROUP_SIZE);
    let s = vec4<f32>(load_cost(v, samples.x), load_cost(v, samples.y), load_cost(v, samples.z), load_cost(v, samples.w));
    var m = 0.0;
    var inv_t = 0.0;
    if (block_relative_weights()) {
        let lo = min(min(finite_or_inf(s.x), finite_or_inf(s.y)), min(finite_or_inf(s.z), finite_or_inf(s.w)));
        m = workgroup_range(inv, lo, f32_neg_infinity(), 0u).lo;
        inv_t = 1.0 / batch.reduce.lambda;
    } else {
        let r = v * result_stride();
        m = result[r];
        inv_t = 1.0 / weight_temperature(m, result[r + 1u], r);
    }
    let e = vec4<f32>(cost_weight(s.x, m, inv_t), cost_weight(s.y, m, inv_t), cost_weight(s.z, m, inv_t), cost_weight(s.w, m, inv_t));
    let o = block_record(v, g);
    if (inv.lid == 0u) {
        partials[o] = m;
    }
    block_weighted_noise(inv, vehicles[v], samples, e, o);
}

// `s` when finite, else +∞ (so a minimum skips it).
fn finite_or_inf(s: f32) -> f32 {
    return select(f32_infinity(), s, is_finite_f32(s));
}

// Last pass (Rust: `combine_blocks`). One workgroup per vehicle: its G block records'
// ranges, and the batch.reduce.noise_groups weighted ones each rescaled by
// f_b = exp(−(m_b − m) / T) to the vehicle's smallest cost m (f_b = 1 when m_b = m) →
// result[0, 4) the range as range_main describes it, [4] Σw = Σ f_b Σe_b,
// [5] Σw² = Σ f_b² Σe²_b, [8 + o] = Σ_b f_b (Σ e·δu)_b[o] / Σw for each output
// o = 4j + channel < 4N (0 when Σw is 0, i.e. no cost was finite). A block without weight
// adds nothing, so a block with no finite cost cannot turn the sums into NaN.
@compute @workgroup_size(WORKGROUP_SIZE)
fn combine_main(inv: Invocation, @builtin(workgroup_id) wg: vec3<u32>) {
    let v = wg.z;
    let groups = batch.reduce.groups;
    let r = v * result_stride();
    let vehicle = vehicle_range(inv, v, groups);
    let range = vehicle.costs;
    let hits = vehicle.collided;
    let inv_t = 1.0 / weight_temperature(range.lo, range.hi, r);
    var sums = vec2<f32>(0.0);
    for (var g = inv.lid; g < batch.reduce.noise_groups; g += WORKGROUP_SIZE) {
        let o = block_record(v, g);
        let sum_e = partials[o + 4u];
        if (sum_e > 0.0) {
            let f = exp(-(partials[o] - range.lo) * inv_t);
            sums += vec2<f32>(f * sum_e, f * f * partials[o + 5u]);
        }
    }
    let total = workgroup_sum(inv, sums);
    if (inv.lid == 0u) {
        write_range(r, range, hits);
        result[r + 4u] = total.x;
        result[r + 5u] = total.y;
    }
    let outputs = 4u * batch.rollout.horizon;
    for (var i = inv.lid; i < outputs; i += WORKGROUP_SIZE) {
        var acc = 0.0;
        for (var g = 0u; g < batch.reduce.noise_groups; g++) {
            let o = block_record(v, g);
            let sum_e = partials[o + 4u];
            if (sum_e > 0.0) {
                acc += exp(-(partials[o] - range.lo) * inv_t) * partials[o + RESULT_UPDATE_OFFSET + i];
            }
        }
        var update = 0.0;
        if (total.x > 0.0) {
            update = acc / total.x;
        }
        result[r + RESULT_UPDATE_OFFSET + i] = update;
    }
}
