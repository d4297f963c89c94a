// The batch's parameters and buffers, shared by `shaders/rollout.wgsl` and
// `shaders/reduce.wgsl`.
//
// Concatenated after `shaders/shared/cost.wgsl` (uses DynamicsParams, CostParams,
// normal4, State, Control). Every entry point of both modules uses this one bind group.
// A dispatch covers a fleet of B vehicles (B = 1 for a single batch) with K samples
// each: workgroup_id.z is the vehicle v, and (x, y) span its G = batch.reduce.groups
// workgroups of samples (2-D when G > 65535). Per-vehicle regions lie one after another:
//
//   binding 0  uniform             BatchParams (448 bytes and the knots): what the
//                                  vehicles share
//   binding 1  storage, read       inputs, input_stride() floats per vehicle:
//                                  [0, 13) start state, [13, 16) disturbance,
//                                  [16, 16 + 4N) nominal controls (4 per step),
//                                  [16 + 4N, 16 + 4N + 13(N + 1)) reference samples,
//                                  then 12 floats per obstacle (shared/obstacles.wgsl)
//   binding 2  storage, read_write costs:    K rollout costs per vehicle (v · K + k)
//   binding 3  storage, read_write weights:  the probes' output (unused by the batch)
//   binding 4  storage, read_write partials: partials_stride() floats per vehicle:
//                                  [0, G · R)         block records, R = 8 + 4N floats
//                                                     per workgroup (shared/block.wgsl)
//                                  [G · R, + 2CH)     temperature sums (reduce.wgsl)
//   binding 5  storage, read_write result:   R floats per vehicle: [0] min, [1] max,
//                                  [2] collided (u32 bits), [3] nonfinite, collided
//                                  included (u32 bits), [4] Σw,
//                                  [5] Σw², [6, 8) temperature (lambda = "auto"),
//                                  [8, 8 + 4N) update Σ w·δu / Σw
//   binding 6  storage, read       vehicles: one RolloutParams per vehicle (its seed,
//                                  iteration, previous control; the rest shared)
//
// Keep in sync with the Rust host (`src/kernels/batch.rs`, `src/backend/gpu`).

// Per-batch sampling parameters as the kernels read them (48 bytes).
//
// Keep in sync with `struct RolloutParams` in `src/kernels/rollout.rs`.
struct RolloutParams {
    // Number of samples K.
    samples: u32,
    // Horizon length N.
    horizon: u32,
    // Low and high words of the noise seed.
    seed: vec2<u32>,
    // Low and high words of the iteration counter (one per control step).
    iteration: vec2<u32>,
    // Multiplier of the first step's smoothness cost against previous_control (0: off).
    first_step_smoothness: f32,
    // Padding to a 16-byte multiple.
    // The configured noise correlation (the knots carry each step's α).
    noise_correlation: f32,
    // Noise standard deviation per channel (thrust N, body rates rad/s).
    sigma: vec4<f32>,
    // The control applied at the previous plant step: its thrust bounds the thrust-rate
    // limit, and the first step's smoothness is costed against it.
    previous_control: vec4<f32>,
    // Scale of the noise at the first horizon step (1: σ as at every step).
    first_step_noise: f32,
    // The motors' thrust at the batch's state (N), where a lagging thrust starts.
    motor_thrust: f32,
    // Padding to a 16-byte multiple.
    pad0: f32,
    pad1: f32,
}

// Weighting parameters and the reduction's workgroup counts (32 bytes).
struct ReduceParams {
    // 0: normalised temperature λ·(S_max − S_min) + ε; 1: plain temperature λ.
    weighting: u32,
    // Temperature λ.
    lambda: f32,
    // Workgroups per vehicle G = ceil(K / WORKGROUP_SIZE) of the per-sample passes; the
    // partials' regions are placed by it.
    groups: u32,
    // With lambda = "auto", the effective sample size (samples) the temperature search
    // aims for; 0 for a fixed λ.
    ess_target: f32,
    // Workgroups per vehicle of the weighted noise pass, ceil(K / (NOISE_SAMPLES ·
    // NOISE_WORKGROUP_SIZE)) ≤ groups. Loop bounds come from here, not computed in the
    // shader: on lavapipe a loop whose trip count is computed from K ran up to 50× slower.
    noise_groups: u32,
    // Chunks of TEMPERATURE_CHUNK samples per vehicle of the temperature search,
    // ceil(K / TEMPERATURE_CHUNK).
    temperature_chunks: u32,
    // Padding to a 16-byte multiple.
    pad0: u32,
    pad1: u32,
}

// Everything one batch reads (432 bytes, then 32 per knot).
struct BatchParams {
    rollout: RolloutParams,
    dynamics: DynamicsParams,
    cost: CostParams,
    reduce: ReduceParams,
    // The horizon's steps, the first N in use; shared by every vehicle of a fleet.
    knots: array<Knot, MAX_HORIZON>,
}

@group(0) @binding(0) var<uniform> batch: BatchParams;
@group(0) @binding(1) var<storage, read> inputs: array<f32>;
@group(0) @binding(2) var<storage, read_write> costs: array<f32>;
@group(0) @binding(3) var<storage, read_write> weights: array<f32>;
@group(0) @binding(4) var<storage, read_write> partials: array<f32>;
@group(0) @binding(5) var<storage, read_write> result: array<f32>;
@group(0) @binding(6) var<storage, read> vehicles: array<RolloutParams>;

// Invocations per workgroup; a power of two, at most MAX_WG.
override WORKGROUP_SIZE: u32 = 256u;
// Invocations per workgroup of the weighted noise pass (reduce.wgsl's noise_main, whose
// pipeline has WORKGROUP_SIZE = NOISE_WORKGROUP_SIZE): min(64, the others'), set by the
// host in every pipeline (Rust: backend::gpu::noise_workgroup_size).
override NOISE_WORKGROUP_SIZE: u32 = 64u;
// Size of the workgroup scratch arrays: the largest WORKGROUP_SIZE the shaders support.
const MAX_WG: u32 = 256u;

// Where the start state, nominal controls and reference samples lie in `inputs`.
const INPUT_STATE_OFFSET: u32 = 0u;
// The disturbance acceleration (3 floats, m/s², world frame), after the 13-float state.
const INPUT_DISTURBANCE_OFFSET: u32 = 13u;
const INPUT_NOMINAL_OFFSET: u32 = 16u;
fn input_reference_offset(horizon: u32) -> u32 {
    return INPUT_NOMINAL_OFFSET + 4u * horizon;
}

// Floats per vehicle in `inputs`.
fn input_stride() -> u32 {
    return input_obstacle_offset(batch.rollout.horizon) + OBSTACLE_FLOATS * batch.cost.obstacle_count;
}

// Floats per vehicle in `result`, and per block record in `partials`.
fn result_stride() -> u32 {
    return RESULT_UPDATE_OFFSET + 4u * batch.rollout.horizon;
}

// Floats per vehicle in `partials`: the block records, then the temperature sums.
fn partials_stride() -> u32 {
    return batch.reduce.groups * result_stride() + 2u * TEMPERATURE_CANDIDATES * batch.reduce.temperature_chunks;
}

// Samples per workgroup of the temperature search's partial passes (Rust:
// kernels::batch::TEMPERATURE_CHUNK).
const TEMPERATURE_CHUNK: u32 = 2048u;
// Candidate temperatures per round of the search (Rust: kernels::reduce).
const TEMPERATURE_CANDIDATES: u32 = 16u;

// Where the adaptive temperature's choice lies in `result`.
const RESULT_TEMPERATURE_OFFSET: u32 = 6u;
// Where the update starts in `result`.
const RESULT_UPDATE_OFFSET: u32 = 8u;

// The bits of +∞, −∞ and a quiet NaN, read at run time: WGSL has no literal for them, and
// a constant expression whose value is not finite is a shader-creation error (a browser's
// WGSL compiler refuses `bitcast<f32>(0x7f800000u)`), so they are private variables.
var<private> F32_INFINITY_BITS: u32 = 0x7f800000u;
var<private> F32_NEG_INFINITY_BITS: u32 = 0xff800000u;
var<private> F32_QUIET_NAN_BITS: u32 = 0x7fc00000u;

// IEEE-754 single-precision infinities, built from their bits.
fn f32_infinity() -> f32 {
    return bitcast<f32>(F32_INFINITY_BITS);
}
fn f32_neg_infinity() -> f32 {
    return bitcast<f32>(F32_NEG_INFINITY_BITS);
}

// The cost of a rollout that went non-finite without colliding: a quiet NaN, the bits of
// Rust's f32::NAN (kernels::rollout::NONFINITE_COST). A collision's cost is +∞.
fn f32_nonfinite_cost() -> f32 {
    return bitcast<f32>(F32_QUIET_NAN_BITS);
}

// True when `x` is the mark of a collision, +∞ (kernels::rollout::is_collided_cost).
fn is_collided_cost(x: f32) -> bool {
    return bitcast<u32>(x) == 0x7f800000u;
}

// True when `x` is neither infinite nor NaN (WGSL has no isnan/isinf); tests the bits so
// fast-math compilers cannot assume it away.
fn is_finite_f32(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

// The sample (or output) index of an invocation; the dispatch may be 2-D when K needs more
// than 65535 workgroups in x (the vehicle, gid.z, is not part of it).
fn sample_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WORKGROUP_SIZE;
}

// The noise δu of `sample` at horizon `step`: σ times counter-based standard normals.
// (Rust: `sample_noise` in `src/kernels/rollout.rs`.)
fn sample_noise(rp: RolloutParams, sample: u32, step: u32) -> Control {
    return normal4(rp.seed, rp.iteration, sample, step) * rp.sigma;
}

// One horizon step as the kernels read it (48 bytes; Rust: `Knot` in
// `src/kernels/schedule.rs`): its length, when it ends, its cost weights and noise
// correlation.
struct Knot {
    // The step's length h (s).
    step_s: f32,
    // The time at its end (s from the batch's state).
    end_s: f32,
    // Weight of its tracking and control cost (the time decay).
    time_weight: f32,
    // Multiplier of its stage, obstacle and limit cost.
    stage_scale: f32,
    // α: weight of the previous step's noise.
    noise_carry: f32,
    // √(1 − α²): weight of the fresh normals.
    noise_fresh: f32,
    // Multiplier of the smoothness cost against the previous step's control.
    smoothness_scale: f32,
    // The body rates' decay over half the step when they are integrated exactly
    // (DynamicsParams.rate_decay_half); 0 under RK4.
    rate_decay_half: f32,
    // The thrust lag's decay over half the step (DynamicsParams.thrust_decay_half); 0
    // when the thrust follows at once.
    thrust_decay_half: f32,
    // Padding to a 16-byte multiple.
    pad0: f32,
    pad1: f32,
    pad2: f32,
}

// Most horizon steps, the size of BatchParams.knots (Rust: kernels::MAX_HORIZON).
const MAX_HORIZON: u32 = 256u;


// The noise of `sample` at horizon `step` (whose knot is `knot`) given the step before's
// (ignored at step 0): the white noise scaled by rp.first_step_noise at step 0, after it
// filtered as α·previous + √(1 − α²)·fresh with the knot's α.
// (Rust: `correlated_noise` in `src/kernels/rollout.rs`.)
fn correlated_noise(rp: RolloutParams, knot: Knot, sample: u32, step: u32, previous: Control) -> Control {
    let fresh = sample_noise(rp, sample, step);
    if (step == 0u) {
        if (rp.first_step_noise == 1.0) {
            return fresh;
        }
        return fresh * rp.first_step_noise;
    }
    let a = knot.noise_carry;
    if (a == 0.0) {
        return fresh;
    }
    return a * previous + knot.noise_fresh * fresh;
}

// A state of 13 floats from `inputs[offset ..]`.
fn load_state(offset: u32) -> State {
    // Unrolled: constant indices keep the state in registers.
    return State(
        inputs[offset + 0u],
        inputs[offset + 1u],
        inputs[offset + 2u],
        inputs[offset + 3u],
        inputs[offset + 4u],
        inputs[offset + 5u],
        inputs[offset + 6u],
        inputs[offset + 7u],
        inputs[offset + 8u],
        inputs[offset + 9u],
        inputs[offset + 10u],
        inputs[offset + 11u],
        inputs[offset + 12u],
    );
}

// A control of 4 floats from `inputs[offset ..]`.
fn load_control(offset: u32) -> Control {
    return Control(inputs[offset], inputs[offset + 1u], inputs[offset + 2u], inputs[offset + 3u]);
}
