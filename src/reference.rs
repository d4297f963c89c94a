//! Reference trajectories: circle, figure-8 and tilted circle, sampled every control step.
//!
//! Positions and velocities are analytic. The attitude is level with the yaw along the
//! horizontal velocity (held when it is slower than 0.1 m/s), and the body rates come from
//! differencing consecutive attitudes. Two fixes over the paper's code, both invisible on
//! a smooth path but real at the ±π yaw wrap: consecutive quaternions are kept in one
//! hemisphere, and each difference takes the shortest rotation.

use crate::config::ReferenceConfig;
use crate::state::{State, StateF32};
use nalgebra::{Quaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Vertical amplitude of the tilted circle, as a fraction of its scale.
pub const TILT_RATIO: f64 = 0.3;
/// Below this horizontal speed (m/s) the reference yaw holds its previous value.
pub const YAW_MIN_SPEED: f64 = 0.1;

/// The shape of a reference path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    /// (s cos ω₀t, s sin ω₀t, h).
    Circle,
    /// (s sin ω₀t, ½ s sin 2ω₀t, h).
    #[value(name = "figure8")]
    Figure8,
    /// (s cos ω₀t, s sin ω₀t, h + 0.3 s sin ω₀t).
    TiltedCircle,
    /// A straight line from (−s, 0, h) to (s, 0, h) flown once in one period, then held at
    /// its end (for obstacle courses between two waypoints).
    Line,
}

impl Shape {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Circle => "circle",
            Shape::Figure8 => "figure8",
            Shape::TiltedCircle => "tilted-circle",
            Shape::Line => "line",
        }
    }

    /// Position (m) and velocity (m/s) at time `t` (s).
    pub fn position_velocity(self, cfg: &ReferenceConfig, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let s = cfg.scale_m;
        let h = cfg.altitude_m;
        let w = std::f64::consts::TAU / cfg.period_s;
        let (sn, cs) = (w * t).sin_cos();
        match self {
            Shape::Circle => (
                Vector3::new(s * cs, s * sn, h),
                Vector3::new(-s * w * sn, s * w * cs, 0.0),
            ),
            Shape::Figure8 => {
                let (sn2, cs2) = (2.0 * w * t).sin_cos();
                (
                    Vector3::new(s * sn, 0.5 * s * sn2, h),
                    Vector3::new(s * w * cs, s * w * cs2, 0.0),
                )
            }
            Shape::TiltedCircle => (
                Vector3::new(s * cs, s * sn, h + TILT_RATIO * s * sn),
                Vector3::new(-s * w * sn, s * w * cs, TILT_RATIO * s * w * cs),
            ),
            Shape::Line => {
                let f = (t / cfg.period_s).clamp(0.0, 1.0);
                let speed = if t < cfg.period_s {
                    2.0 * s / cfg.period_s
                } else {
                    0.0
                };
                (
                    Vector3::new(-s + 2.0 * s * f, 0.0, h),
                    Vector3::new(speed, 0.0, 0.0),
                )
            }
        }
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A reference sampled at `t_i = i·dt`, i = 0..=steps, packed for the kernels too.
#[derive(Clone, Debug)]
pub struct Reference {
    /// Sample spacing (s).
    pub dt: f64,
    /// The samples (p, q, v, ω), the first at t = 0.
    pub samples: Vec<State>,
    packed: Vec<StateF32>,
}

/// ω such that integrating it for `dt` turns `a` into `b` (body frame), by the shortest way.
fn rate_between(a: &Quaternion<f64>, b: &Quaternion<f64>, dt: f64) -> Vector3<f64> {
    let mut dq = a.conjugate() * b;
    if dq.w < 0.0 {
        dq = -dq;
    }
    if dq.w >= 1.0 - 1e-12 {
        return Vector3::zeros();
    }
    let angle = 2.0 * dq.w.acos();
    let axis = dq.imag() / (0.5 * angle).sin();
    axis * (angle / dt)
}

impl Reference {
    /// Samples `cfg`'s shape from t = 0 to `duration_s` (inclusive) every `dt` seconds.
    pub fn generate(cfg: &ReferenceConfig, duration_s: f64, dt: f64) -> Self {
        let steps = (duration_s / dt).round() as usize;
        let mut samples = Vec::with_capacity(steps + 1);
        let mut yaw = 0.0f64;
        let mut previous_q: Option<Quaternion<f64>> = None;
        for i in 0..=steps {
            let (p, v) = cfg.shape.position_velocity(cfg, i as f64 * dt);
            if v.xy().norm() > YAW_MIN_SPEED {
                yaw = v.y.atan2(v.x);
            }
            // ZYX Euler → quaternion with roll = pitch = 0.
            let mut q = Quaternion::new((0.5 * yaw).cos(), 0.0, 0.0, (0.5 * yaw).sin());
            if let Some(prev) = previous_q {
                if prev.dot(&q) < 0.0 {
                    q = -q;
                }
            }
            previous_q = Some(q);
            samples.push(State {
                p,
                q,
                v,
                w: Vector3::zeros(),
            });
        }
        for i in 0..samples.len().saturating_sub(1) {
            samples[i].w = rate_between(&samples[i].q, &samples[i + 1].q, dt);
        }
        if samples.len() > 1 {
            let n = samples.len();
            samples[n - 1].w = samples[n - 2].w;
        }
        let packed = samples.iter().map(State::to_f32).collect();
        Self {
            dt,
            samples,
            packed,
        }
    }

    /// The reference a flight of `duration_s` with horizon `horizon` reads: with
    /// `after_end = continue`, sampled `horizon + 1` steps past the end so every slice is
    /// the shape itself; with `hold`, to the end only, so slices are padded with the final
    /// sample (the paper code's behaviour).
    pub fn for_flight(cfg: &ReferenceConfig, duration_s: f64, dt: f64, horizon: usize) -> Self {
        let steps = (duration_s / dt).round();
        let extra = match cfg.after_end {
            crate::config::ReferenceEnd::Continue => horizon as f64 + 1.0,
            crate::config::ReferenceEnd::Hold => 0.0,
        };
        Self::generate(cfg, (steps + extra) * dt, dt)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Sample `i`, or the last one past the end.
    pub fn sample(&self, i: usize) -> &State {
        &self.samples[i.min(self.samples.len() - 1)]
    }

    /// Fills `out` with samples `i, i+1, …`, padded with the last sample past the end.
    pub fn slice_into(&self, i: usize, out: &mut [StateF32]) {
        let last = self.packed.len() - 1;
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.packed[(i + j).min(last)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(shape: Shape) -> ReferenceConfig {
        ReferenceConfig {
            shape,
            ..ReferenceConfig::default()
        }
    }

    #[test]
    fn velocity_matches_the_finite_difference_of_position() {
        for shape in [Shape::Circle, Shape::Figure8, Shape::TiltedCircle] {
            let c = cfg(shape);
            for k in 0..50 {
                let t = 0.137 * k as f64;
                let h = 1e-5;
                let (p1, _) = shape.position_velocity(&c, t - h);
                let (p2, _) = shape.position_velocity(&c, t + h);
                let (_, v) = shape.position_velocity(&c, t);
                let fd = (p2 - p1) / (2.0 * h);
                assert!((fd - v).norm() < 1e-6, "{shape} t={t}: {fd:?} vs {v:?}");
            }
        }
    }

    #[test]
    fn circle_yaw_rate_is_two_pi_over_the_period() {
        let r = Reference::generate(&cfg(Shape::Circle), 20.0, 0.05);
        let expected = std::f64::consts::TAU / 5.0;
        for (i, s) in r.samples.iter().enumerate() {
            assert!(
                (s.w.z - expected).abs() < 1e-9,
                "sample {i}: yaw rate {}",
                s.w.z
            );
            assert!(s.w.x.abs() < 1e-12 && s.w.y.abs() < 1e-12);
        }
    }

    #[test]
    fn yaw_follows_the_velocity_and_quaternions_stay_continuous() {
        let r = Reference::generate(&cfg(Shape::Figure8), 10.0, 0.05);
        for pair in r.samples.windows(2) {
            assert!(pair[0].q.dot(&pair[1].q) > 0.0, "hemisphere flip");
        }
        for s in &r.samples {
            let yaw = 2.0 * s.q.k.atan2(s.q.w);
            let heading = nalgebra::Vector2::new(yaw.cos(), yaw.sin());
            let along = heading.dot(&s.v.xy()) / s.v.xy().norm();
            assert!(
                (along - 1.0).abs() < 1e-9,
                "heading off the velocity: {along}"
            );
        }
    }

    #[test]
    fn starts_on_the_path_and_has_one_sample_per_step() {
        let r = Reference::generate(&cfg(Shape::TiltedCircle), 400.0, 0.05);
        assert_eq!(r.len(), 8001);
        assert!((r.samples[0].p - Vector3::new(4.0, 0.0, 4.0)).norm() < 1e-12);
        // 80 whole loops: back where it started.
        assert!((r.samples[8000].p - r.samples[0].p).norm() < 1e-9);
    }

    #[test]
    fn the_line_runs_between_its_waypoints_once_then_holds() {
        let c = ReferenceConfig {
            shape: Shape::Line,
            scale_m: 12.0,
            altitude_m: 4.0,
            period_s: 12.0,
            ..ReferenceConfig::default()
        };
        let r = Reference::generate(&c, 15.0, 0.05);
        assert!((r.samples[0].p - Vector3::new(-12.0, 0.0, 4.0)).norm() < 1e-12);
        assert!((r.samples[120].p - Vector3::new(0.0, 0.0, 4.0)).norm() < 1e-9);
        assert!((r.samples[240].p - Vector3::new(12.0, 0.0, 4.0)).norm() < 1e-9);
        assert!((r.samples[300].p - Vector3::new(12.0, 0.0, 4.0)).norm() < 1e-9);
        assert!((r.samples[100].v.x - 2.0).abs() < 1e-12 && r.samples[280].v.norm() == 0.0);
        assert!(
            r.samples.iter().all(|s| s.w.norm() < 1e-12),
            "no turning on a line"
        );
    }

    #[test]
    fn past_the_end_a_flights_reference_continues_the_shape() {
        for shape in [Shape::Circle, Shape::Figure8, Shape::TiltedCircle] {
            let c = cfg(shape);
            let r = Reference::for_flight(&c, 10.0, 0.05, 20);
            let mut out = [[0.0f32; 13]; 21];
            // The last control step of a 10 s flight reads samples 199 ..= 219.
            r.slice_into(199, &mut out);
            for (j, o) in out.iter().enumerate() {
                let t = (199 + j) as f64 * 0.05;
                let (p, v) = shape.position_velocity(&c, t);
                let got = Vector3::new(o[0] as f64, o[1] as f64, o[2] as f64);
                let vel = Vector3::new(o[7] as f64, o[8] as f64, o[9] as f64);
                assert!((got - p).norm() < 1e-5, "{shape} t={t}: {got:?} vs {p:?}");
                assert!((vel - v).norm() < 1e-5, "{shape} t={t}: {vel:?} vs {v:?}");
            }
            // The same slice of the periodic shape one loop earlier: the end is not special
            // (the attitude may have changed sign over a loop's full turn, so p, v, ω only).
            let mut earlier = [[0.0f32; 13]; 21];
            r.slice_into(99, &mut earlier);
            for (a, b) in out.iter().zip(&earlier) {
                for i in (0..3).chain(7..13) {
                    assert!((a[i] - b[i]).abs() < 1e-4, "{shape}: {a:?} vs {b:?}");
                }
            }
        }
        // A line ends at rest on its last waypoint.
        let line = ReferenceConfig {
            shape: Shape::Line,
            period_s: 5.0,
            ..ReferenceConfig::default()
        };
        let r = Reference::for_flight(&line, 5.0, 0.05, 20);
        let mut out = [[0.0f32; 13]; 21];
        r.slice_into(100, &mut out);
        for o in &out {
            assert_eq!([o[0], o[1], o[7]], [4.0, 0.0, 0.0]);
        }
        let held = ReferenceConfig {
            after_end: crate::config::ReferenceEnd::Hold,
            ..cfg(Shape::Circle)
        };
        assert_eq!(Reference::for_flight(&held, 10.0, 0.05, 20).len(), 201);
    }

    #[test]
    fn slices_are_padded_with_the_last_sample() {
        let r = Reference::generate(&cfg(Shape::Circle), 1.0, 0.05);
        let mut out = [[0.0f32; 13]; 5];
        r.slice_into(18, &mut out);
        assert_eq!(out[0], r.samples[18].to_f32());
        assert_eq!(out[2], r.samples[20].to_f32());
        assert_eq!(out[4], r.samples[20].to_f32());
    }
}
