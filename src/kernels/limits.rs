//! Declared limits in the cost: a floor and a ceiling (altitude), a box to stay inside, a
//! maximum tilt and a maximum speed.
//!
//! CPU twin of `shaders/shared/limits.wgsl`, written once over a lane type ([`Lanes`]).
//! Each declared limit gives a slack, how far inside it a state is: metres for the floor,
//! the ceiling and the box; for the tilt the cosine of the tilt less the limit's, and for
//! the speed the limit's square less the speed's, so neither needs a square root or an
//! arc tangent (the margins are packed in the same units, so the penalty is 0 and w at
//! the same angles and speeds; in between it bends slightly). Within
//! the limit's margin of it a smooth penalty `w·(1 − slack/margin)²` grows, reaching `w`
//! on the limit and growing on quadratically beyond it, so the weighting leans away from
//! the limit before a rollout reaches it, up to a cap (one margin past the limit, `4w`, as
//! the config packs it) where it stays. Bounded, so a few rollouts far past a limit do not
//! stretch the range-normalised temperature's cost range and flatten every other
//! rollout's weight; continuous, so a state within float noise of a limit costs the same
//! on every backend within float noise; finite, unlike a collision, so when every rollout
//! breaks a limit (a state already past it) the weighting still picks the least bad way
//! back.

use super::lanes::Lanes;
use crate::state::{NX, P, Q, V};
use bytemuck::{Pod, Zeroable};

/// `LimitParams::mask` bit of the floor (`altitude[0]`).
pub const LIMIT_FLOOR: u32 = 1;
/// `LimitParams::mask` bit of the ceiling (`altitude[1]`).
pub const LIMIT_CEILING: u32 = 2;
/// `LimitParams::mask` bit of the box (`box_min`, `box_max`).
pub const LIMIT_BOX: u32 = 4;
/// `LimitParams::mask` bit of the maximum tilt (`altitude[2]`).
pub const LIMIT_TILT: u32 = 8;
/// `LimitParams::mask` bit of the maximum speed (`altitude[3]`).
pub const LIMIT_SPEED: u32 = 16;

/// The declared limits as the kernels read them; a field of
/// [`super::cost::CostParams`]. A zero `mask` declares none and the rollout skips the
/// term, so its costs are those of a cost without limits, bit for bit.
///
/// Keep in sync with `struct LimitParams` in `shaders/shared/limits.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LimitParams {
    /// Which limits are declared: an or of [`LIMIT_FLOOR`], [`LIMIT_CEILING`],
    /// [`LIMIT_BOX`], [`LIMIT_TILT`], [`LIMIT_SPEED`].
    pub mask: u32,
    /// Weight `w` of the penalty `w·(1 − slack/margin)²` per step.
    pub weight: f32,
    /// The most one limit costs per step: the penalty's cap.
    pub cap: f32,
    /// Padding to a 16-byte multiple.
    pub pad0: f32,
    /// Floor (m, z up), ceiling (m), the cosine of the maximum tilt (the body z axis from
    /// the vertical), the square of the maximum speed (m²/s²).
    pub altitude: [f32; 4],
    /// The box's least corner (m, world), then unused.
    pub box_min: [f32; 4],
    /// The box's greatest corner (m, world), then unused.
    pub box_max: [f32; 4],
    /// One over the margins inside the limits where the penalty grows, in the slacks'
    /// units: position (1/m: floor, ceiling and box), tilt (one over the cosine of
    /// (maximum − margin) less the maximum's), speed (one over the square of the maximum
    /// less that of (maximum − margin)), then unused.
    pub inverse_margins: [f32; 4],
}

const _: () = assert!(core::mem::size_of::<LimitParams>() == 80);

/// The penalty of one limit at `slack` (how far inside it) given one over its margin:
/// 0 beyond the margin inside, `w·(1 − slack/margin)²` nearer and past the limit, at most
/// the cap.
#[inline(always)]
pub fn limit_penalty<F: Lanes>(slack: F, inverse_margin: f32, l: &LimitParams) -> F {
    let s = F::splat;
    let x = s(1.0) - slack * s(inverse_margin);
    let penalty = s(l.weight) * x * x;
    let capped = penalty.cmp_lt(s(l.cap)).blend(penalty, s(l.cap));
    x.cmp_gt(F::ZERO).blend(capped, F::ZERO)
}

/// The cosine of the tilt of attitude `q` (w, x, y, z), the angle between the body z axis
/// and the world's: `(qw² + qz² − qx² − qy²) / |q|²`, exact for quaternions of any norm.
#[inline(always)]
pub fn tilt_cosine<F: Lanes>(qw: F, qx: F, qy: F, qz: F) -> F {
    let level = qw * qw + qz * qz;
    let tilted = qx * qx + qy * qy;
    (level - tilted) / (level + tilted)
}

/// The declared limits' cost of state `x` (one per lane).
#[inline(always)]
pub fn limit_cost<F: Lanes>(x: &[F; NX], l: &LimitParams) -> F {
    let s = F::splat;
    let mut cost = F::ZERO;
    let position_inverse = l.inverse_margins[0];
    if l.mask & LIMIT_FLOOR != 0 {
        cost += limit_penalty(x[P + 2] - s(l.altitude[0]), position_inverse, l);
    }
    if l.mask & LIMIT_CEILING != 0 {
        cost += limit_penalty(s(l.altitude[1]) - x[P + 2], position_inverse, l);
    }
    if l.mask & LIMIT_BOX != 0 {
        for i in 0..3 {
            cost += limit_penalty(x[P + i] - s(l.box_min[i]), position_inverse, l);
            cost += limit_penalty(s(l.box_max[i]) - x[P + i], position_inverse, l);
        }
    }
    if l.mask & LIMIT_TILT != 0 {
        let cosine = tilt_cosine(x[Q], x[Q + 1], x[Q + 2], x[Q + 3]);
        cost += limit_penalty(cosine - s(l.altitude[2]), l.inverse_margins[1], l);
    }
    if l.mask & LIMIT_SPEED != 0 {
        let speed2 = x[V] * x[V] + x[V + 1] * x[V + 1] + x[V + 2] * x[V + 2];
        cost += limit_penalty(s(l.altitude[3]) - speed2, l.inverse_margins[2], l);
    }
    cost
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Floor 0.5 m, ceiling 6 m, box ±3 × ±3 × 0–8 m, tilt 45° and speed 4 m/s, with
    /// margins 0.25 m, 5° and 0.5 m/s, w = 1000.
    fn params(mask: u32) -> LimitParams {
        let (tilt, tilt_margin) = (45f32.to_radians(), 5f32.to_radians());
        LimitParams {
            mask,
            weight: 1000.0,
            cap: 4000.0,
            altitude: [0.5, 6.0, tilt.cos(), 16.0],
            box_min: [-3.0, -3.0, 0.0, 0.0],
            box_max: [3.0, 3.0, 8.0, 0.0],
            inverse_margins: [
                4.0,
                1.0 / ((tilt - tilt_margin).cos() - tilt.cos()),
                1.0 / (16.0 - 3.5 * 3.5),
                0.0,
            ],
            ..LimitParams::default()
        }
    }

    fn level(x: f32, y: f32, z: f32) -> [f32; NX] {
        let mut s = [0.0f32; NX];
        s[Q] = 1.0;
        s[P] = x;
        s[P + 1] = y;
        s[P + 2] = z;
        s
    }

    #[test]
    fn the_penalty_is_zero_beyond_the_margin_and_grows_through_the_limit() {
        let l = params(LIMIT_FLOOR);
        assert_eq!(limit_penalty(0.25f32, 4.0, &l), 0.0);
        assert_eq!(limit_penalty(1.0f32, 4.0, &l), 0.0);
        assert!((limit_penalty(0.125f32, 4.0, &l) - 250.0).abs() < 1e-3);
        assert!((limit_penalty(0.0f32, 4.0, &l) - 1000.0).abs() < 1e-3);
        // 0.05 m past the floor: w·1.2²; one margin (0.25 m) past and beyond, the cap 4w.
        assert!((limit_penalty(-0.05f32, 4.0, &l) - 1440.0).abs() < 1e-2);
        assert_eq!(limit_penalty(-0.25f32, 4.0, &l), 4000.0);
        assert_eq!(limit_penalty(-3.0f32, 4.0, &l), 4000.0);
    }

    #[test]
    fn each_declared_limit_costs_its_own_slack() {
        let floor = params(LIMIT_FLOOR);
        assert_eq!(limit_cost(&level(0.0, 0.0, 4.0), &floor), 0.0);
        assert!((limit_cost(&level(0.0, 0.0, 0.625), &floor) - 250.0).abs() < 1e-2);
        assert!((limit_cost(&level(0.0, 0.0, 0.45), &floor) - 1440.0).abs() < 1e-1);
        let ceiling = params(LIMIT_CEILING);
        assert!((limit_cost(&level(0.0, 0.0, 6.0), &ceiling) - 1000.0).abs() < 1e-2);
        // The box: 0.125 m inside x_max and 0.125 m inside z_min, 250 each.
        let boxed = params(LIMIT_BOX);
        assert_eq!(limit_cost(&level(0.0, 0.0, 4.0), &boxed), 0.0);
        assert!((limit_cost(&level(2.875, 0.0, 0.125), &boxed) - 500.0).abs() < 1e-2);
        // Rolls of 40°, 45° and 50°: the margin's edge, the limit and past it (the cap).
        let tilt = params(LIMIT_TILT);
        let rolled = |deg: f32| {
            let h = (deg / 2.0).to_radians();
            let mut x = level(0.0, 0.0, 4.0);
            x[Q] = h.cos();
            x[Q + 1] = h.sin();
            x
        };
        let r50 = rolled(50.0);
        let cosine = tilt_cosine(r50[Q], r50[Q + 1], 0.0, 0.0);
        assert!((cosine - 50f32.to_radians().cos()).abs() < 1e-6);
        assert!(limit_cost(&rolled(39.9), &tilt) == 0.0);
        assert!((limit_cost(&rolled(45.0), &tilt) - 1000.0).abs() < 1.0);
        assert_eq!(limit_cost(&r50, &tilt), 4000.0);
        // A yaw is no tilt.
        let h = 25f32.to_radians();
        let mut yawed = level(0.0, 0.0, 4.0);
        yawed[Q] = h.cos();
        yawed[Q + 3] = h.sin();
        assert_eq!(limit_cost(&yawed, &tilt), 0.0);
        // 3.75 m/s against 4 m/s with a 0.5 m/s margin, in squares: 1 − (16 − 3.75²) /
        // (16 − 3.5²) = 0.48333 of the way, w·0.48333² = 233.61.
        let speed = params(LIMIT_SPEED);
        let mut fast = level(0.0, 0.0, 4.0);
        fast[V] = 2.25;
        fast[V + 1] = 3.0;
        assert!((limit_cost(&fast, &speed) - 233.61).abs() < 1e-2);
        assert_eq!(limit_cost(&fast, &params(0)), 0.0);
    }
}
