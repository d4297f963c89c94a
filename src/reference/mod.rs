//! Reference trajectories: circle, figure-8, tilted circle and line, or a user's own path
//! (time-stamped points or a CSV file), sampled on demand through [`ReferenceSource`].
//!
//! Positions and velocities are analytic. The attitude is level with the yaw along the
//! horizontal velocity (held when it is slower than 0.1 m/s), and the body rates come from
//! differencing consecutive attitudes. Two fixes over the paper's code, both invisible on
//! a smooth path but real at the ±π yaw wrap: consecutive quaternions are kept in one
//! hemisphere, and each difference takes the shortest rotation.

mod user_path;

use crate::config::ReferenceConfig;
/// The shapes are configuration (`crate::config::Shape`); re-exported here, where they are drawn.
pub use crate::config::Shape;
use crate::state::{State, StateF32};
use nalgebra::{Quaternion, Vector3};
pub use user_path::*;

/// Vertical amplitude of the tilted circle, as a fraction of its scale.
pub const TILT_RATIO: f64 = 0.3;
/// Below this horizontal speed (m/s) the reference yaw holds its previous value.
pub const YAW_MIN_SPEED: f64 = 0.1;

impl ReferenceConfig {
    /// For a path that does not loop, the seconds from which a flight's "after" errors
    /// count: `settle_s` as given, or [`OPEN_PATH_SETTLE_S`] for the line, which never
    /// comes back to its start. `None` for a path that loops every `period_s`.
    pub fn open_path_settle_s(&self) -> Option<f64> {
        self.settle_s
            .or((self.shape == Shape::Line).then_some(OPEN_PATH_SETTLE_S))
    }
}

/// Where a shape puts the vehicle: the sampling half of [`Shape`], which the configuration
/// names and this module draws.
impl Shape {
    /// Position (m) and velocity (m/s) at time `t` (s).
    pub fn position_velocity(self, cfg: &ReferenceConfig, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (mut p, v) = self.centred(cfg, t + cfg.phase_s);
        // Skipped at zero so a path without an offset keeps its exact floats (−0.0 too).
        if cfg.offset_m != [0.0, 0.0] {
            p.x += cfg.offset_m[0];
            p.y += cfg.offset_m[1];
        }
        (p, v)
    }

    /// The shape around the world's vertical axis at `t`, before `offset_m`.
    fn centred(self, cfg: &ReferenceConfig, t: f64) -> (Vector3<f64>, Vector3<f64>) {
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

/// A reference the controller can sample on demand: the built-in shapes and user paths
/// ([`Reference`]), or any type a user writes (a planner's output, a function of time).
///
/// The controller asks, at each step, for the reference over its horizon (N + 1 states at
/// `t, t + dt, …`) and for the state at `t` (the altitude PID's and recovery's target).
/// States are in the crate's frames and units (see the crate docs): p (m, world), q (body
/// → world), v (m/s, world), ω (rad/s, body).
pub trait ReferenceSource: Send {
    /// The reference state at time `t` (s).
    fn state_at(&self, t: f64) -> State;

    /// Fills `out[j]` with the reference at `t + j·dt`, packed for the kernels. The
    /// default samples [`ReferenceSource::state_at`] once per entry.
    fn horizon_into(&self, t: f64, dt: f64, out: &mut [StateF32]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.state_at(t + j as f64 * dt).to_f32();
        }
    }

    /// A short name for reports (the shape's name, a file's name). Default `custom`.
    fn name(&self) -> String {
        "custom".to_string()
    }
}

/// A reference sampled every `dt` seconds from its start time, packed for the kernels too.
///
/// Built from a shape ([`Reference::generate`], [`Reference::for_flight`]) or from a user's
/// time-stamped positions ([`Reference::from_samples`], [`Reference::load_csv`]). Between
/// samples, [`ReferenceSource::state_at`] interpolates; before the first it holds that
/// sample. Past the last, a shape with `after_end = continue` goes on (evaluated on
/// demand); a shape with `hold` and a user's path hold the last sample.
#[derive(Clone, Debug)]
pub struct Reference {
    dt: f64,
    start_s: f64,
    name: String,
    samples: Vec<State>,
    packed: Vec<StateF32>,
    /// The shape evaluated past the last sample; `None` holds the last sample there.
    continues_as: Option<ReferenceConfig>,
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
    /// Attitudes and body rates for positions and velocities sampled every `dt`: level,
    /// with the yaw given or along the horizontal velocity (held below
    /// [`YAW_MIN_SPEED`]), quaternions kept in one hemisphere, rates by differencing.
    fn from_pv(
        name: String,
        start_s: f64,
        dt: f64,
        pv: impl Iterator<Item = (Vector3<f64>, Vector3<f64>, Option<f64>)>,
    ) -> Self {
        let mut samples = Vec::with_capacity(pv.size_hint().0);
        let mut yaw = 0.0f64;
        let mut previous_q: Option<Quaternion<f64>> = None;
        for (p, v, given_yaw) in pv {
            match given_yaw {
                Some(y) => yaw = y,
                None if v.xy().norm() > YAW_MIN_SPEED => yaw = v.y.atan2(v.x),
                None => {}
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
            start_s,
            name,
            samples,
            packed,
            continues_as: None,
        }
    }

    /// Samples `cfg`'s shape from t = 0 to `duration_s` (inclusive) every `dt` seconds.
    ///
    /// Past `duration_s`, with `cfg.after_end = continue` (the default) the shape goes on,
    /// so a vehicle flown longer keeps following it; with `hold` the last sample holds.
    pub fn generate(cfg: &ReferenceConfig, duration_s: f64, dt: f64) -> Self {
        let steps = (duration_s / dt).round() as usize;
        let mut r = Self::from_pv(
            cfg.shape.name().to_string(),
            0.0,
            dt,
            (0..=steps).map(|i| {
                let (p, v) = cfg.shape.position_velocity(cfg, i as f64 * dt);
                (p, v, None)
            }),
        );
        if cfg.after_end == crate::config::ReferenceEnd::Continue {
            r.continues_as = Some(cfg.clone());
        }
        r
    }

    /// The shape's state at `t`, past the last sample: as [`Reference::from_pv`] derives it
    /// (yaw along the velocity, rates by differencing over `dt`), the quaternion in the
    /// last sample's hemisphere and, below [`YAW_MIN_SPEED`], the last sample's yaw.
    fn continued(&self, cfg: &ReferenceConfig, t: f64) -> State {
        let last = self.samples[self.samples.len() - 1];
        let last_yaw = 2.0 * last.q.k.atan2(last.q.w);
        let at = |t: f64| {
            let (p, v) = cfg.shape.position_velocity(cfg, t);
            let yaw = (v.xy().norm() <= YAW_MIN_SPEED).then_some(last_yaw);
            (p, v, yaw)
        };
        let pair = Self::from_pv(
            String::new(),
            t,
            self.dt,
            [at(t), at(t + self.dt)].into_iter(),
        );
        let mut s = pair.samples[0];
        if last.q.dot(&s.q) < 0.0 {
            s.q = -s.q;
        }
        s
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

    /// Sample spacing (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Time of the first sample (s): 0 for the shapes, the first point's for a user path.
    pub fn start_s(&self) -> f64 {
        self.start_s
    }

    /// Time of the last sample (s).
    pub fn end_s(&self) -> f64 {
        self.start_s + (self.samples.len() - 1) as f64 * self.dt
    }

    /// The samples (p, q, v, ω), the first at [`Reference::start_s`]. Read-only, so they
    /// cannot drift from what the kernels read.
    pub fn samples(&self) -> &[State] {
        &self.samples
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

    /// The sample index of time `t` when `t` falls on the grid (within 1e-6 of a step),
    /// clamped to the samples.
    fn grid_index(&self, t: f64) -> Result<usize, (usize, f64)> {
        let x = ((t - self.start_s) / self.dt).max(0.0);
        let i = x.round();
        if (x - i).abs() < 1e-6 {
            return Ok((i as usize).min(self.samples.len() - 1));
        }
        let i = x.floor() as usize;
        if i + 1 >= self.samples.len() {
            return Ok(self.samples.len() - 1);
        }
        Err((i, x - i as f64))
    }
}

impl ReferenceSource for Reference {
    /// The sample at `t` when `t` is on the grid; between samples, p and v by linear
    /// interpolation, q by normalised linear interpolation (consecutive samples share a
    /// hemisphere), ω of the earlier sample.
    fn state_at(&self, t: f64) -> State {
        if let Some(cfg) = &self.continues_as {
            if t > self.end_s() + 1e-6 * self.dt {
                return self.continued(cfg, t);
            }
        }
        match self.grid_index(t) {
            Ok(i) => self.samples[i],
            Err((i, f)) => {
                let (a, b) = (&self.samples[i], &self.samples[i + 1]);
                let q = a.q * (1.0 - f) + b.q * f;
                State {
                    p: a.p.lerp(&b.p, f),
                    q: q / q.norm(),
                    v: a.v.lerp(&b.v, f),
                    w: a.w,
                }
            }
        }
    }

    fn horizon_into(&self, t: f64, dt: f64, out: &mut [StateF32]) {
        match self.grid_index(t) {
            Ok(i)
                if (dt - self.dt).abs() <= 1e-12 * self.dt
                    && (self.continues_as.is_none() || i + out.len() <= self.len()) =>
            {
                self.slice_into(i, out)
            }
            _ => {
                for (j, o) in out.iter_mut().enumerate() {
                    *o = self.state_at(t + j as f64 * dt).to_f32();
                }
            }
        }
    }

    fn name(&self) -> String {
        self.name.clone()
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
    fn a_generated_reference_goes_on_past_its_duration_as_a_longer_one_does() {
        for shape in [
            Shape::Circle,
            Shape::Figure8,
            Shape::TiltedCircle,
            Shape::Line,
        ] {
            let c = cfg(shape);
            let short = Reference::generate(&c, 3.0, 0.05);
            let long = Reference::generate(&c, 10.0, 0.05);
            for k in 61..200 {
                let (a, b) = (short.state_at(k as f64 * 0.05), long.samples[k]);
                assert!(
                    (a.p - b.p).norm() < 1e-12,
                    "{shape} step {k}: {a:?} vs {b:?}"
                );
                assert!((a.v - b.v).norm() < 1e-12, "{shape} step {k}");
                assert!(
                    (a.q.dot(&b.q).abs() - 1.0).abs() < 1e-12,
                    "{shape} step {k}"
                );
                assert!(
                    (a.w - b.w).norm() < 1e-9,
                    "{shape} step {k}: {a:?} vs {b:?}"
                );
            }
            // A horizon reaching past the end reads the shape too, not the last sample.
            let mut out = [[0.0f32; 13]; 21];
            short.horizon_into(2.5, 0.05, &mut out);
            for (j, o) in out.iter().enumerate() {
                let x = long.state_at(2.5 + 0.05 * j as f64).to_f32();
                for i in [0, 1, 2, 7, 8, 9] {
                    assert!(
                        (o[i] - x[i]).abs() < 1e-5,
                        "{shape} entry {j}: {o:?} vs {x:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn between_samples_the_reference_interpolates_and_any_spacing_can_be_read() {
        let r = Reference::generate(&cfg(Shape::Circle), 2.0, 0.05);
        // On the grid: the sample itself, bit for bit.
        assert_eq!(r.state_at(0.5).p, r.samples[10].p);
        let mid = r.state_at(0.525);
        let half = (r.samples[10].p + r.samples[11].p) * 0.5;
        assert!((mid.p - half).norm() < 1e-12, "{:?} vs {half:?}", mid.p);
        assert!((mid.q.norm() - 1.0).abs() < 1e-12);
        // Before the start it holds the first sample; past the end the shape goes on, or
        // with `hold` the last sample holds.
        assert_eq!(r.state_at(-1.0).p, r.samples[0].p);
        let c = cfg(Shape::Circle);
        assert_eq!(
            r.state_at(99.0).p,
            Shape::Circle.position_velocity(&c, 99.0).0
        );
        let held = ReferenceConfig {
            after_end: crate::config::ReferenceEnd::Hold,
            ..c
        };
        let h = Reference::generate(&held, 2.0, 0.05);
        assert_eq!(h.state_at(99.0).p, h.samples[40].p);
        // A horizon at another spacing reads state_at; at the grid's own, the packed slice.
        let mut fine = [[0.0f32; 13]; 5];
        r.horizon_into(0.5, 0.025, &mut fine);
        for (j, o) in fine.iter().enumerate() {
            assert_eq!(*o, r.state_at(0.5 + 0.025 * j as f64).to_f32(), "entry {j}");
        }
        let mut same = [[0.0f32; 13]; 5];
        r.horizon_into(0.5, 0.05, &mut same);
        let mut slice = [[0.0f32; 13]; 5];
        r.slice_into(10, &mut slice);
        assert_eq!(same, slice);
    }

    #[test]
    fn a_path_spanning_more_samples_than_a_flight_reads_is_refused_before_its_table() {
        // 1002 points a second apart, resampled every millisecond: 1,001,000 samples.
        let points: Vec<PathPoint> = (0..1002)
            .map(|i| PathPoint {
                t_s: i as f64,
                position_m: [0.0, 0.0, 4.0],
                velocity_m_s: None,
                yaw_rad: None,
            })
            .collect();
        assert_eq!(
            Reference::from_samples(&points, 0.001)
                .unwrap_err()
                .to_string(),
            "the path spans 1001 s (0 s to 1001 s), 1001000 samples at dt 0.001 s; at most \
             1000258 samples can be tabled"
        );
        assert_eq!(Reference::from_samples(&points, 0.05).unwrap().len(), 20021);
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
