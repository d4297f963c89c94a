// Workgroup-wide reductions in shared memory alone: the path for adapters without subgroup
// operations (and the one `GpuOptions::subgroups = false` forces).
//
// One of the two interchangeable files that define `Invocation`, `workgroup_range`,
// `workgroup_sum`, `chunk_store` and `chunk_flush` (the other is
// shaders/shared/workgroup_subgroups.wgsl); the host puts exactly one of them into each
// module. Every function here except `chunk_store` holds barriers: every invocation of the
// workgroup calls it, in uniform control flow.
//
// Each reduction is two levels with one barrier each: WORKGROUP_SIZE entries are summed
// in segments of SEGMENT_LEN by one invocation each, then the segments' sums by every
// invocation that needs the total. (A tree would need log2(WORKGROUP_SIZE) barriers, and
// barriers are what a software rasteriser like lavapipe pays most for.)

// The invocation's place in its workgroup.
struct Invocation {
    @builtin(local_invocation_index) lid: u32,
}

// Entries one invocation sums in a reduction's first level, and the segments that makes.
const SEGMENT_LEN: u32 = 8u;
fn segment_len() -> u32 {
    return min(SEGMENT_LEN, WORKGROUP_SIZE);
}
fn segments() -> u32 {
    return WORKGROUP_SIZE / segment_len();
}
const MAX_SEGMENTS: u32 = MAX_WG / SEGMENT_LEN;

var<workgroup> wg_lo: array<f32, MAX_WG>;
var<workgroup> wg_hi: array<f32, MAX_WG>;
var<workgroup> wg_count: array<u32, MAX_WG>;
var<workgroup> wg_seg_lo: array<f32, MAX_SEGMENTS>;
var<workgroup> wg_seg_hi: array<f32, MAX_SEGMENTS>;
var<workgroup> wg_seg_count: array<u32, MAX_SEGMENTS>;
var<workgroup> wg_sum: array<vec2<f32>, MAX_WG>;
var<workgroup> wg_seg_sum: array<vec2<f32>, MAX_SEGMENTS>;

// The smallest `lo`, largest `hi` and total `count` over the workgroup, to every invocation.
fn workgroup_range(inv: Invocation, lo: f32, hi: f32, count: u32) -> BlockRange {
    let lid = inv.lid;
    wg_lo[lid] = lo;
    wg_hi[lid] = hi;
    wg_count[lid] = count;
    workgroupBarrier();
    let len = segment_len();
    if (lid < segments()) {
        var a = f32_infinity();
        var b = f32_neg_infinity();
        var c = 0u;
        for (var j = 0u; j < len; j++) {
            let i = lid * len + j;
            a = min(a, wg_lo[i]);
            b = max(b, wg_hi[i]);
            c += wg_count[i];
        }
        wg_seg_lo[lid] = a;
        wg_seg_hi[lid] = b;
        wg_seg_count[lid] = c;
    }
    workgroupBarrier();
    var r = BlockRange(f32_infinity(), f32_neg_infinity(), 0u);
    for (var s = 0u; s < segments(); s++) {
        r.lo = min(r.lo, wg_seg_lo[s]);
        r.hi = max(r.hi, wg_seg_hi[s]);
        r.count += wg_seg_count[s];
    }
    // The next call writes wg_lo only after everyone has passed the barrier above, and
    // wg_seg_* only after its own first barrier: no barrier is needed here.
    return r;
}

// The sum of `x` over the workgroup, to every invocation.
fn workgroup_sum(inv: Invocation, x: vec2<f32>) -> vec2<f32> {
    let lid = inv.lid;
    wg_sum[lid] = x;
    workgroupBarrier();
    let len = segment_len();
    if (lid < segments()) {
        var a = vec2<f32>(0.0);
        for (var j = 0u; j < len; j++) {
            a += wg_sum[lid * len + j];
        }
        wg_seg_sum[lid] = a;
    }
    workgroupBarrier();
    var total = vec2<f32>(0.0);
    for (var s = 0u; s < segments(); s++) {
        total += wg_seg_sum[s];
    }
    return total;
}

// Horizon steps per chunk of the weighted noise sum: CHUNK_ENTRIES vec4 of shared memory
// hold one value per invocation and step.
fn chunk_steps() -> u32 {
    return clamp(CHUNK_ENTRIES / WORKGROUP_SIZE, 1u, MAX_CHUNK_STEPS);
}

var<workgroup> wg_chunk: array<vec4<f32>, CHUNK_ENTRIES>;
// chunk_steps() · segments() ≤ max(CHUNK_ENTRIES / SEGMENT_LEN, MAX_CHUNK_STEPS).
var<workgroup> wg_chunk_seg: array<vec4<f32>, MAX_CHUNK_STEPS>;

// This invocation's `x` for step `slot` of the current chunk. No barrier.
fn chunk_store(inv: Invocation, slot: u32, x: vec4<f32>) {
    wg_chunk[slot * WORKGROUP_SIZE + inv.lid] = x;
}

// For each step `slot < slots` of the chunk, the sum over the workgroup of what
// `chunk_store` put there → partials[out + 4 · slot, + 4).
fn chunk_flush(inv: Invocation, slots: u32, out: u32) {
    let lid = inv.lid;
    workgroupBarrier();
    let len = segment_len();
    let n = segments();
    if (lid < slots * n) {
        let slot = lid / n;
        let first = slot * WORKGROUP_SIZE + (lid % n) * len;
        var a = vec4<f32>(0.0);
        for (var j = 0u; j < len; j++) {
            a += wg_chunk[first + j];
        }
        wg_chunk_seg[lid] = a;
    }
    workgroupBarrier();
    if (lid < slots) {
        var a = vec4<f32>(0.0);
        for (var s = 0u; s < n; s++) {
            a += wg_chunk_seg[lid * n + s];
        }
        let o = out + 4u * lid;
        partials[o] = a[0];
        partials[o + 1u] = a[1];
        partials[o + 2u] = a[2];
        partials[o + 3u] = a[3];
    }
    // chunk_store overwrites wg_chunk, read only before the barrier above; wg_chunk_seg is
    // written again only after the next flush's first barrier.
}
