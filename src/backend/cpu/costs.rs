//! The per-sample passes over a vehicle's blocks: each rollout's cost (scalar, `wide`'s
//! f32x8 as built, AVX2 f32x8 or AVX-512 f32x16 lanes, chosen at run time) and the
//! weighted noise sums of a block.

use super::*;
use crate::kernels::lanes::Lanes;

/// Calls `f` on each `(index, chunk)` of `data` in chunks of `size`, on rayon's pool when
/// `parallel` (the results cannot differ: each chunk's work is its own).
pub(super) fn for_each_chunk<T: Send>(
    parallel: bool,
    data: &mut [T],
    size: usize,
    f: impl Fn((usize, &mut [T])) + Send + Sync,
) {
    if parallel {
        data.par_chunks_mut(size).enumerate().for_each(f);
    } else {
        data.chunks_mut(size).enumerate().for_each(f);
    }
}

/// Costs of samples `first .. first + costs.len()` with the lane kernels (a ragged tail
/// runs full lanes and keeps only the samples that exist); with `noise` (one block's),
/// lane group g's noise at step j goes to `noise[j·GROUPS + g]`.
///
/// `isa` picks the instructions (see [`LaneIsa`]); every choice gives the same bits.
pub(super) fn lane_costs(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
    isa: LaneIsa,
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `LaneIsa::Avx512` is only held where `has_avx512` found the features.
        LaneIsa::Avx512 => unsafe { lane_costs_avx512(first, costs, noise, batch, constants) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `LaneIsa::Avx2Fma` is only held where `has_avx2_fma` found them.
        LaneIsa::Avx2Fma => unsafe { lane_costs_avx2(first, costs, noise, batch, constants) },
        _ => lane_costs_in::<f32x8>(first, costs, noise, batch, constants),
    }
}

/// The instructions the lane kernels run on, chosen at run time from what the CPU has, so
/// a crate that depends on quadmppi gets the fast lanes whatever its build flags.
///
/// Every choice computes the same bits: each lane runs the IEEE operations of the scalar
/// twin in the same order (tests/cpu_paths.rs and the lane types' tests hold them to it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LaneIsa {
    /// `wide`'s `f32x8` as compiled for the build's target: AVX2 on an x86-64-v3 build,
    /// pairs of SSE registers on the x86-64 baseline, NEON or scalar code elsewhere.
    Portable,
    /// Eight lanes per AVX2 register with FMA (x86-64-v3 CPUs: Haswell, Zen and later),
    /// in code compiled for those features whatever the build's target (`simd8`).
    Avx2Fma,
    /// Sixteen lanes per AVX-512 register (F, VL, DQ and BW; `simd16`).
    Avx512,
}

impl LaneIsa {
    /// The widest choice this CPU can run ([`LaneIsa::choose`] of what it has).
    pub fn supported() -> Self {
        Self::choose(has_avx512(), has_avx2_fma())
    }

    /// The choice a lanes backend takes: [`LaneIsa::supported`], in any build. A crate
    /// that depends on quadmppi with default flags (x86-64 baseline) gets the AVX2 or
    /// AVX-512 lanes as the repository's x86-64-v3 build does. This needs every lane
    /// operation of the kernels to inline into the `#[target_feature]` entry points: the
    /// RK4 step's derivative is a plain `#[inline(always)]` function for that reason,
    /// since a closure is compiled for the build's target and its lane operations became
    /// calls (4× slower, docs/measurements/2026-12-17-cpu-dispatch.md).
    pub fn detect() -> Self {
        Self::supported()
    }

    /// AVX-512 where there is AVX-512, else AVX2+FMA where there are both, else the
    /// portable lanes.
    pub fn choose(avx512: bool, avx2_fma: bool) -> Self {
        if avx512 {
            LaneIsa::Avx512
        } else if avx2_fma {
            LaneIsa::Avx2Fma
        } else {
            LaneIsa::Portable
        }
    }

    /// `portable`, `avx2+fma` or `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            LaneIsa::Portable => "portable",
            LaneIsa::Avx2Fma => "avx2+fma",
            LaneIsa::Avx512 => "avx512",
        }
    }

    /// Samples per register.
    pub fn width(self) -> usize {
        match self {
            LaneIsa::Avx512 => 16,
            _ => 8,
        }
    }
}

/// True where the CPU has AVX2 and FMA (x86-64-v3's vector features).
///
/// There the lanes path runs its rollouts on AVX2 registers (`simd8`) even in a build for
/// the x86-64 baseline, which `wide` alone would run on pairs of SSE registers.
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// True where the CPU has AVX-512 F, VL, DQ and BW (x86-64-v4).
///
/// There the lanes path runs its rollouts sixteen samples per 512-bit register (two lane
/// groups at once; `simd16`), in code compiled for these features at run time's choice.
/// Every lane runs the same IEEE operations in the same order as the eight-wide kernels
/// of the build's target, so the results are bit for bit the same (tests/cpu_paths.rs
/// holds the two paths to it).
pub fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512bw")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`lane_costs`] on AVX2 registers ([`simd8::F32x8`]), compiled for AVX2 and FMA
/// whatever the build's target.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) fn lane_costs_avx2(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    lane_costs_in::<simd8::F32x8>(first, costs, noise, batch, constants);
}

/// [`lane_costs`] sixteen samples per AVX-512 register ([`simd16::F32x16`], two lane
/// groups): each lane computes what the eight-wide kernel computes for its sample, and the
/// noise is kept per eight-lane group as there.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
pub(super) fn lane_costs_avx512(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    lane_costs_in::<simd16::F32x16>(first, costs, noise, batch, constants);
}

/// How a lane type keeps its rollouts' noise for the weighted sum: lane group g's noise
/// at step j in `noise[j·GROUPS + g]`, eight lanes (`wide`'s f32x8) a group.
trait KeepNoise: Lanes {
    /// Keeps `du`, the noise of this type's `p`-th vector of samples at step `j`.
    fn keep(noise: &mut [ControlX8], p: usize, j: usize, du: &[Self; 4]);
}

impl KeepNoise for f32x8 {
    #[inline(always)]
    fn keep(noise: &mut [ControlX8], p: usize, j: usize, du: &[Self; 4]) {
        noise[j * GROUPS + p] = *du;
    }
}

#[cfg(target_arch = "x86_64")]
impl KeepNoise for simd8::F32x8 {
    #[inline(always)]
    fn keep(noise: &mut [ControlX8], p: usize, j: usize, du: &[Self; 4]) {
        noise[j * GROUPS + p] = du.map(|c| c.to_wide());
    }
}

#[cfg(target_arch = "x86_64")]
impl KeepNoise for simd16::F32x16 {
    #[inline(always)]
    fn keep(noise: &mut [ControlX8], p: usize, j: usize, du: &[Self; 4]) {
        let [a0, b0] = du[0].halves();
        let [a1, b1] = du[1].halves();
        let [a2, b2] = du[2].halves();
        let [a3, b3] = du[3].halves();
        let g = 2 * p;
        noise[j * GROUPS + g] = [a0, a1, a2, a3];
        noise[j * GROUPS + g + 1] = [b0, b1, b2, b3];
    }
}

/// [`lane_costs`] on the lane type `F`, inlined into the caller so that it compiles with
/// the caller's `#[target_feature]`s.
#[inline(always)]
fn lane_costs_in<F: KeepNoise>(
    first: usize,
    costs: &mut [f32],
    noise: Option<&mut [ControlX8]>,
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    match noise {
        Some(noise) => costs_in_lanes::<F>(first, costs, batch, constants, |p, j, du| {
            F::keep(noise, p, j, du)
        }),
        None => costs_in_lanes::<F>(first, costs, batch, constants, |_, _, _| {}),
    }
}

/// Costs of samples `first .. first + costs.len()` with the scalar twin (the rollout at
/// one lane), each step weighted by the batch's `constants` instead of recomputing them
/// per sample.
pub(super) fn scalar_costs(
    first: usize,
    costs: &mut [f32],
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
) {
    costs_in_lanes::<f32>(first, costs, batch, constants, |_, _, _| {});
}

/// Costs of samples `first .. first + costs.len()`, `F::WIDTH` at a time (a ragged tail
/// runs full lanes and keeps only the samples that exist); `keep(p, j, δu)` sees lane
/// group p's noise at step j.
///
/// Generic rather than `dyn`, and always inlined, so the keeping (or none) inlines into
/// the rollout and everything compiles with the caller's `#[target_feature]`s.
#[inline(always)]
fn costs_in_lanes<F: Lanes>(
    first: usize,
    costs: &mut [f32],
    batch: &RolloutBatch<'_>,
    constants: &StepConstants,
    mut keep: impl FnMut(usize, usize, &[F; 4]),
) {
    for (p, chunk) in costs.chunks_mut(F::WIDTH).enumerate() {
        let c =
            batch.rollout_costs::<F>((first + p * F::WIDTH) as u32, &constants.knots, |j, du| {
                keep(p, j, du)
            });
        chunk.copy_from_slice(&c.to_array().as_ref()[..chunk.len()]);
    }
}

/// `Σ w_k δu_k` per step over one block of samples starting at `first`, with lane noise:
/// f32 lanes within the block (at most 32 terms each), f64 across blocks.
pub(super) fn lane_block_sum(
    first: usize,
    weights: &[f32],
    rp: &RolloutParams,
    knots: &[Knot],
    out: &mut [[f64; 4]],
) {
    let n = rp.horizon as usize;
    let mut acc = [[f32x8::ZERO; 4]; MAX_HORIZON];
    for (g, chunk) in weights.chunks(LANES).enumerate() {
        let mut w = [0.0f32; LANES];
        w[..chunk.len()].copy_from_slice(chunk);
        if w.iter().all(|&v| v == 0.0) {
            continue;
        }
        let w = f32x8::from(w);
        let mut du = [f32x8::ZERO; 4];
        for (j, a) in acc.iter_mut().enumerate().take(n) {
            du = correlated_noise_x8(rp, &knots[j], (first + g * LANES) as u32, j as u32, &du);
            for c in 0..4 {
                a[c] += w * du[c];
            }
        }
    }
    for (o, a) in out.iter_mut().zip(&acc).take(n) {
        *o = core::array::from_fn(|c| a[c].to_array().iter().map(|&v| v as f64).sum());
    }
}

/// [`lane_block_sum`] reading the noise the rollouts kept (`noise[j·GROUPS + g]` for lane
/// group g at step j) instead of regenerating it: the same values summed in the same order
/// (each step's accumulators over the groups in turn), so the same bits. Step by step, the
/// four accumulators stay in registers.
pub(super) fn lane_block_sum_kept(
    weights: &[f32],
    noise: &[ControlX8],
    n: usize,
    out: &mut [[f64; 4]],
) {
    let mut w = [f32x8::ZERO; GROUPS];
    let mut used = [false; GROUPS];
    let groups = weights.len().div_ceil(LANES);
    for (g, chunk) in weights.chunks(LANES).enumerate() {
        let mut lanes = [0.0f32; LANES];
        lanes[..chunk.len()].copy_from_slice(chunk);
        used[g] = lanes.iter().any(|&v| v != 0.0);
        w[g] = f32x8::from(lanes);
    }
    for (j, o) in out.iter_mut().enumerate().take(n) {
        let step = &noise[j * GROUPS..j * GROUPS + groups];
        let mut acc = [f32x8::ZERO; 4];
        for ((du, &w), &used) in step.iter().zip(&w).zip(&used) {
            if used {
                for c in 0..4 {
                    acc[c] += w * du[c];
                }
            }
        }
        *o = core::array::from_fn(|c| acc[c].to_array().iter().map(|&v| v as f64).sum());
    }
}
