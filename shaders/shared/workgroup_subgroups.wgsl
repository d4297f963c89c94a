// Workgroup-wide reductions with subgroup operations (wgpu::Features::SUBGROUP): each
// subgroup reduces in registers, and shared memory carries one value per subgroup.
//
// One of the two interchangeable files that define `Invocation`, `workgroup_range`,
// `workgroup_sum`, `chunk_store` and `chunk_flush` (the other, for adapters without
// subgroups, is shaders/shared/workgroup_plain.wgsl); the host puts exactly one of them
// into each module. Every function here holds barriers or subgroup operations: every
// invocation of the workgroup calls it, in uniform control flow.

// The invocation's place in its workgroup and subgroup.
struct Invocation {
    @builtin(local_invocation_index) lid: u32,
    @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_id) subgroup: u32,
    @builtin(num_subgroups) subgroups: u32,
}

// Most subgroups a workgroup can have: wgpu promises subgroups of at least 4 invocations.
const MAX_SUBGROUPS: u32 = MAX_WG / 4u;

var<workgroup> sg_lo: array<f32, MAX_SUBGROUPS>;
var<workgroup> sg_hi: array<f32, MAX_SUBGROUPS>;
var<workgroup> sg_count: array<u32, MAX_SUBGROUPS>;
var<workgroup> sg_sum: array<vec2<f32>, MAX_SUBGROUPS>;

// The smallest `lo`, largest `hi` and total `count` over the workgroup, to every invocation.
fn workgroup_range(inv: Invocation, lo: f32, hi: f32, count: u32) -> BlockRange {
    let a = subgroupMin(lo);
    let b = subgroupMax(hi);
    let c = subgroupAdd(count);
    if (inv.lane == 0u) {
        sg_lo[inv.subgroup] = a;
        sg_hi[inv.subgroup] = b;
        sg_count[inv.subgroup] = c;
    }
    workgroupBarrier();
    var r = BlockRange(f32_infinity(), f32_neg_infinity(), 0u);
    for (var s = 0u; s < inv.subgroups; s++) {
        r.lo = min(r.lo, sg_lo[s]);
        r.hi = max(r.hi, sg_hi[s]);
        r.count += sg_count[s];
    }
    // Everyone has read before the next call writes.
    workgroupBarrier();
    return r;
}

// The sum of `x` over the workgroup, to every invocation.
fn workgroup_sum(inv: Invocation, x: vec2<f32>) -> vec2<f32> {
    let a = subgroupAdd(x);
    if (inv.lane == 0u) {
        sg_sum[inv.subgroup] = a;
    }
    workgroupBarrier();
    var total = vec2<f32>(0.0);
    for (var s = 0u; s < inv.subgroups; s++) {
        total += sg_sum[s];
    }
    workgroupBarrier();
    return total;
}

// Horizon steps per chunk of the weighted noise sum: CHUNK_ENTRIES vec4 of shared memory
// hold one value per subgroup and step, for as many subgroups as the workgroup can have.
fn chunk_steps() -> u32 {
    return clamp(CHUNK_ENTRIES / max(WORKGROUP_SIZE / 4u, 1u), 1u, MAX_CHUNK_STEPS);
}

var<workgroup> wg_chunk: array<vec4<f32>, CHUNK_ENTRIES>;

// This invocation's `x` for step `slot` of the current chunk, summed over its subgroup.
fn chunk_store(inv: Invocation, slot: u32, x: vec4<f32>) {
    let a = subgroupAdd(x);
    if (inv.lane == 0u) {
        wg_chunk[inv.subgroup * chunk_steps() + slot] = a;
    }
}

// For each step `slot < slots` of the chunk, the sum over the workgroup of what
// `chunk_store` put there → partials[out + 4 · slot, + 4).
fn chunk_flush(inv: Invocation, slots: u32, out: u32) {
    workgroupBarrier();
    let lid = inv.lid;
    if (lid < slots) {
        let stride = chunk_steps();
        var a = vec4<f32>(0.0);
        for (var s = 0u; s < inv.subgroups; s++) {
            a += wg_chunk[s * stride + lid];
        }
        let o = out + 4u * lid;
        partials[o] = a[0];
        partials[o + 1u] = a[1];
        partials[o + 2u] = a[2];
        partials[o + 3u] = a[3];
    }
    // The next chunk_store overwrites wg_chunk.
    workgroupBarrier();
}
