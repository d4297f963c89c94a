//! The eight-lane entry points (`*_x8`) of the rollout kernels for the backend and tests:
//! the kernels themselves are written once over the lane type in `crate::kernels` (one
//! sample per lane, structure of arrays), so a lane computes the same bits as the scalar
//! twin (the kernels at `f32`) and as a lane of any other width.

use crate::kernels::reduce::{
    candidate_inverse_temperature, TemperatureRange, TemperatureSums, TEMPERATURE_CANDIDATES,
};
use crate::kernels::rng::normal4;
use crate::kernels::rollout::{correlated_noise, RolloutParams};
use crate::kernels::schedule::Knot;
use crate::state::NX;
use wide::f32x8;

pub use super::simd::{LaneInts, LaneWords, Lanes};

/// Samples per lane group.
pub const LANES: usize = 8;

/// Eight states, one per lane, component-major.
pub type StateX8 = [f32x8; NX];
/// Eight controls, one per lane.
pub type ControlX8 = [f32x8; 4];

/// Eight lanes of four normals: channel-major, `[channel][lane]`.
#[inline(always)]
pub fn normal4_x8(key: [u32; 2], iteration: u64, first_sample: u32, step: u32) -> [f32x8; 4] {
    normal4(key, iteration, first_sample, step)
}

/// `kernels::rollout::correlated_noise` for samples `first .. first + 8`.
#[inline(always)]
pub fn correlated_noise_x8(
    rp: &RolloutParams,
    knot: &Knot,
    first: u32,
    step: u32,
    previous: &ControlX8,
) -> ControlX8 {
    correlated_noise(rp, knot, first, step, previous)
}

/// Per-step constants of a batch, copied once per batch for the lane groups.
pub struct StepConstants {
    /// The batch's knots (`kernels::schedule`), one per horizon step.
    pub knots: Vec<Knot>,
}

impl StepConstants {
    /// Takes the first `horizon` of the batch's `knots`.
    pub fn fill(&mut self, horizon: usize, knots: &[Knot]) {
        self.knots.clear();
        self.knots.extend_from_slice(&knots[..horizon]);
    }
}

/// `kernels::reduce::temperature_sums` eight costs at a time: each candidate's
/// `[Σe, Σe²]` over `costs` (f32 lanes within the call, added to `sums` in f64).
pub fn temperature_sums_x8(
    costs: &[f32],
    min: f32,
    spread: f32,
    range: TemperatureRange,
    sums: &mut TemperatureSums,
) {
    let inv: [f32x8; TEMPERATURE_CANDIDATES] =
        core::array::from_fn(|c| f32x8::splat(candidate_inverse_temperature(spread, range, c)));
    let mut acc = [[f32x8::ZERO; 2]; TEMPERATURE_CANDIDATES];
    let min = f32x8::splat(min);
    for chunk in costs.chunks(LANES) {
        let mut s = [f32::INFINITY; LANES];
        s[..chunk.len()].copy_from_slice(chunk);
        let s = f32x8::from(s);
        let finite = s.is_finite();
        // Non-finite lanes get d = +∞, so e = exp(−∞) = 0.
        let d = finite.blend(s - min, f32x8::splat(f32::INFINITY));
        for (a, &i) in acc.iter_mut().zip(&inv) {
            let e = (-d * i).exp();
            a[0] += e;
            a[1] += e * e;
        }
    }
    for (sum, a) in sums.iter_mut().zip(&acc) {
        for k in 0..2 {
            sum[k] += a[k].to_array().iter().map(|&v| v as f64).sum::<f64>();
        }
    }
}
