//! Reference trajectories: circle, figure-8, tilted circle and line, or a user's own path
//! (time-stamped points or a CSV file), sampled on demand through [`ReferenceSource`].
//!
//! Positions and velocities are analytic. The attitude is level with the yaw along the
//! horizontal velocity (held when it is slower than 0.1 m/s), and the body rates come from
//! differencing consecutive attitudes. Two fixes over the paper's code, both invisible on
//! a smooth path but real at the ±π yaw wrap: consecutive quaternions are kept in one
//! hemisphere, and each difference takes the shortest rotation.

use crate::config::ReferenceConfig;
/// The shapes are configuration (`crate::config::Shape`); re-exported here, where they are drawn.
pub use crate::config::Shape;
use crate::state::{State, StateF32};
use nalgebra::{Quaternion, Vector3};

/// Vertical amplitude of the tilted circle, as a fraction of its scale.
pub const TILT_RATIO: f64 = 0.3;
/// Below this horizontal speed (m/s) the reference yaw holds its previous value.
pub const YAW_MIN_SPEED: f64 = 0.1;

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

/// One time-stamped point of a user's path, the input of [`Reference::from_samples`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    /// Time (s); strictly increasing from one point to the next.
    pub t_s: f64,
    /// Position (m, world).
    pub position_m: [f64; 3],
    /// Velocity (m/s, world); `None` derives it from the positions (central differences).
    pub velocity_m_s: Option<[f64; 3]>,
    /// Yaw (rad, about world z from +x); `None` points the nose along the horizontal
    /// velocity as the built-in shapes do.
    pub yaw_rad: Option<f64>,
}

/// Longest time between two consecutive points of a user's path (s). Across a longer gap
/// the interpolated reference would be a guess, not the user's path.
pub const MAX_SAMPLE_GAP_S: f64 = 1.0;

/// Most samples a user's path is resampled into: what the longest flight
/// ([`crate::config::MAX_FLIGHT_STEPS`]) reads over the longest horizon. A path spanning
/// more is refused before its table is allocated.
pub const MAX_REFERENCE_SAMPLES: usize =
    crate::config::MAX_FLIGHT_STEPS + crate::config::MAX_HORIZON + 2;

/// Why a user's path was refused: where (a CSV row and column, or a point's index and
/// field) and what.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{location}{reason}")]
pub struct ReferenceError {
    /// `row R, column C: `, `point I, field: ` or empty, with the separator.
    pub location: String,
    /// What is wrong, with the value found.
    pub reason: String,
}

/// Where in the input a bad value is: CSV rows are counted from 1 (the header), points of
/// [`Reference::from_samples`] from 0.
#[derive(Clone, Copy)]
enum Origin {
    Csv,
    Points,
}

impl Origin {
    fn at(self, index: usize, column: &str, reason: impl Into<String>) -> ReferenceError {
        let location = match self {
            Origin::Csv => format!("row {}, column {column}: ", index + 2),
            Origin::Points => format!("point {index}, {column}: "),
        };
        ReferenceError {
            location,
            reason: reason.into(),
        }
    }

    fn column(self, c: &'static str) -> &'static str {
        match (self, c) {
            (Origin::Csv, c) => c,
            (Origin::Points, "t") => "t_s",
            (Origin::Points, "x" | "y" | "z") => "position_m",
            (Origin::Points, "vx" | "vy" | "vz") => "velocity_m_s",
            (Origin::Points, _) => "yaw_rad",
        }
    }
}

/// The columns a reference CSV may have: `t,x,y,z` required, `vx,vy,vz` (all three) and
/// `yaw` optional. A header may also spell them `time`, `psi`, in any case, and with a unit
/// ([`csv_column`]).
pub const CSV_COLUMNS: [&str; 8] = ["t", "x", "y", "z", "vx", "vy", "vz", "yaw"];

/// The units a CSV column may be given in, each with its factor to the crate's unit: time
/// (s), position (m), velocity (m/s), yaw (rad).
const CSV_UNITS: [&[(&str, f64)]; 4] = [
    &[("s", 1.0), ("ms", 1e-3)],
    &[("m", 1.0), ("cm", 1e-2), ("mm", 1e-3)],
    &[
        ("m_s", 1.0),
        ("m/s", 1.0),
        ("mps", 1.0),
        ("mm_s", 1e-3),
        ("mm/s", 1e-3),
    ],
    &[("rad", 1.0), ("deg", std::f64::consts::PI / 180.0)],
];

/// A CSV header cell as a column of [`CSV_COLUMNS`] and the factor that turns its values
/// into the crate's units: a name (`t` or `time`, `x`, `y`, `z`, `vx`, `vy`, `vz`, `yaw` or
/// `psi`; any case), optionally with a unit as `t_s`, `t [s]` or `t (s)`. Units: s or ms
/// for time, m, cm or mm for positions, m_s (m/s, mps) or mm_s (mm/s) for velocities, rad
/// or deg for yaw; values in ms, cm, mm or deg are converted. `Ok(None)` for an unknown
/// name; `Err` (the reason) for a known name with a unit it cannot have.
pub fn csv_column(header: &str) -> Result<Option<(usize, f64)>, String> {
    let h = header.trim().to_ascii_lowercase();
    let (name, unit) = if let Some((n, u)) = h
        .strip_suffix(']')
        .and_then(|r| r.split_once('['))
        .or_else(|| h.strip_suffix(')').and_then(|r| r.split_once('(')))
    {
        (
            n.trim().trim_end_matches('_').to_string(),
            Some(u.trim().to_string()),
        )
    } else if let Some((n, u)) = h.split_once('_') {
        (n.to_string(), Some(u.to_string()))
    } else {
        (h.clone(), None)
    };
    let column = match name.as_str() {
        "time" => 0,
        "psi" => 7,
        n => match CSV_COLUMNS.iter().position(|c| *c == n) {
            Some(c) => c,
            None => return Ok(None),
        },
    };
    let kind = match column {
        0 => 0,
        1..=3 => 1,
        4..=6 => 2,
        _ => 3,
    };
    let Some(unit) = unit else {
        return Ok(Some((column, 1.0)));
    };
    match CSV_UNITS[kind].iter().find(|(u, _)| *u == unit) {
        Some(&(_, factor)) => Ok(Some((column, factor))),
        None => Err(format!(
            "unknown unit \"{unit}\" for {} (expected {})",
            CSV_COLUMNS[column],
            CSV_UNITS[kind]
                .iter()
                .map(|(u, _)| *u)
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

/// How close (m) a path must come back to its first point to count as a loop
/// ([`Reference::loop_period_s`]).
pub const LOOP_CLOSE_M: f64 = 0.1;

/// For a path that does not loop: the seconds after its start from which a flight's
/// "after" errors count ([`crate::config::ReferenceConfig::settle_s`]).
pub const OPEN_PATH_SETTLE_S: f64 = 2.0;

/// The cubic Hermite interpolant on [0, 1] between (p0, v0·h) and (p1, v1·h) at `s`.
fn hermite(p0: f64, v0: f64, p1: f64, v1: f64, h: f64, s: f64) -> (f64, f64) {
    let (s2, s3) = (s * s, s * s * s);
    let p = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
        + (s3 - 2.0 * s2 + s) * h * v0
        + (-2.0 * s3 + 3.0 * s2) * p1
        + (s3 - s2) * h * v1;
    let v = ((6.0 * s2 - 6.0 * s) * p0
        + (3.0 * s2 - 4.0 * s + 1.0) * h * v0
        + (-6.0 * s2 + 6.0 * s) * p1
        + (3.0 * s2 - 2.0 * s) * h * v1)
        / h;
    (p, v)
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

    /// A reference through the user's time-stamped `points`, resampled every `dt` seconds
    /// from the first point's time to the last's.
    ///
    /// Positions are interpolated by cubic Hermite segments on the velocities (given, or
    /// central differences of the positions), so a path sampled at the controller's own
    /// `dt` is reproduced exactly at its points. Attitude and body rates are derived as for
    /// the built-in shapes. Past the last point the reference holds it. The error names
    /// the first bad point and field: fewer than two points, a non-finite value, times
    /// that do not increase, or a gap over [`MAX_SAMPLE_GAP_S`].
    pub fn from_samples(points: &[PathPoint], dt: f64) -> Result<Self, ReferenceError> {
        Self::from_points(points, dt, Origin::Points, "samples".to_string())
    }

    fn from_points(
        points: &[PathPoint],
        dt: f64,
        origin: Origin,
        name: String,
    ) -> Result<Self, ReferenceError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ReferenceError {
                location: String::new(),
                reason: format!(
                    "the sample spacing dt must be a positive finite number (got {dt})"
                ),
            });
        }
        if points.len() < 2 {
            return Err(ReferenceError {
                location: String::new(),
                reason: format!("a path needs at least two points (got {})", points.len()),
            });
        }
        for (i, p) in points.iter().enumerate() {
            let mut values = vec![("t", p.t_s), ("x", p.position_m[0]), ("y", p.position_m[1])];
            values.push(("z", p.position_m[2]));
            if let Some(v) = p.velocity_m_s {
                values.extend([("vx", v[0]), ("vy", v[1]), ("vz", v[2])]);
            }
            if let Some(y) = p.yaw_rad {
                values.push(("yaw", y));
            }
            for (c, v) in values {
                if !v.is_finite() {
                    return Err(origin.at(
                        i,
                        origin.column(c),
                        format!("must be finite (got {v})"),
                    ));
                }
            }
            if i > 0 {
                let (a, b) = (points[i - 1].t_s, p.t_s);
                if b <= a {
                    return Err(origin.at(
                        i,
                        origin.column("t"),
                        format!("times must increase (got {b} after {a})"),
                    ));
                }
                if b - a > MAX_SAMPLE_GAP_S {
                    return Err(origin.at(
                        i,
                        origin.column("t"),
                        format!(
                            "a gap of {} s after {a} s is over the {MAX_SAMPLE_GAP_S} s allowed",
                            b - a
                        ),
                    ));
                }
            }
        }
        let pos = |i: usize| Vector3::from(points[i].position_m);
        let n = points.len();
        let velocity = |i: usize| match points[i].velocity_m_s {
            Some(v) => Vector3::from(v),
            None => {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                (pos(b) - pos(a)) / (points[b].t_s - points[a].t_s)
            }
        };
        let velocities: Vec<Vector3<f64>> = (0..n).map(velocity).collect();
        // Yaw unwrapped so interpolation never goes the long way round ±π.
        let mut yaws: Vec<Option<f64>> = points.iter().map(|p| p.yaw_rad).collect();
        for i in 1..n {
            if let (Some(a), Some(b)) = (yaws[i - 1], yaws[i]) {
                let d = (b - a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                yaws[i] = Some(a + d);
            }
        }
        let (t0, t1) = (points[0].t_s, points[n - 1].t_s);
        let span = ((t1 - t0) / dt).round();
        if span >= MAX_REFERENCE_SAMPLES as f64 {
            return Err(ReferenceError {
                location: String::new(),
                reason: format!(
                    "the path spans {} s ({t0} s to {t1} s), {span:.0} samples at dt {dt} s; \
                     at most {MAX_REFERENCE_SAMPLES} samples can be tabled",
                    t1 - t0
                ),
            });
        }
        let steps = span as usize;
        let mut seg = 0usize;
        let pv = (0..=steps).map(|k| {
            let t = (t0 + k as f64 * dt).min(t1);
            while seg + 2 < n && points[seg + 1].t_s < t {
                seg += 1;
            }
            let (a, b) = (seg, seg + 1);
            let h = points[b].t_s - points[a].t_s;
            let s = ((t - points[a].t_s) / h).clamp(0.0, 1.0);
            let (pa, pb, va, vb) = (pos(a), pos(b), velocities[a], velocities[b]);
            let mut p = Vector3::zeros();
            let mut v = Vector3::zeros();
            for c in 0..3 {
                (p[c], v[c]) = hermite(pa[c], va[c], pb[c], vb[c], h, s);
            }
            let yaw = match (yaws[a], yaws[b]) {
                (Some(ya), Some(yb)) => Some(ya + (yb - ya) * s),
                (Some(y), None) | (None, Some(y)) => Some(y),
                (None, None) => None,
            };
            (p, v, yaw)
        });
        Ok(Self::from_pv(name, t0, dt, pv))
    }

    /// Parses a reference CSV (see [`Reference::load_csv`]); `name` goes in reports.
    pub fn parse_csv(text: &str, dt: f64, name: &str) -> Result<Self, ReferenceError> {
        let whole = |reason: String| ReferenceError {
            location: String::new(),
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(whole(
                "the file is empty: expected a header row t,x,y,z".into(),
            ));
        };
        // Per column of the file: which of CSV_COLUMNS, its factor to our units, its header.
        let mut columns = Vec::new();
        let mut factors = Vec::new();
        let mut headers: Vec<String> = Vec::new();
        for (j, h) in header.split(',').enumerate() {
            let h = h.trim();
            let c = match csv_column(h) {
                Ok(Some((c, factor))) => {
                    factors.push(factor);
                    c
                }
                Ok(None) => {
                    return Err(ReferenceError {
                        location: format!("row 1, column {}: ", j + 1),
                        reason: format!(
                            "unknown column \"{h}\" (expected some of {})",
                            CSV_COLUMNS.join(", ")
                        ),
                    })
                }
                Err(reason) => {
                    return Err(ReferenceError {
                        location: format!("row 1, column {h}: "),
                        reason,
                    })
                }
            };
            if let Some(first) = columns.iter().position(|&d| d == c) {
                return Err(ReferenceError {
                    location: format!("row 1, column {h}: "),
                    reason: if headers[first] == h {
                        "appears twice".to_string()
                    } else {
                        format!("appears twice (as {} too)", headers[first])
                    },
                });
            }
            columns.push(c);
            headers.push(h.to_string());
        }
        for (c, name) in CSV_COLUMNS.iter().enumerate().take(4) {
            if !columns.contains(&c) {
                return Err(ReferenceError {
                    location: "row 1: ".to_string(),
                    reason: format!("missing column {name} (the header needs t, x, y, z)"),
                });
            }
        }
        let time_header = headers[columns.iter().position(|&c| c == 0).expect("checked")].as_str();
        let has = |c: usize| columns.contains(&c);
        let velocity_columns = (4..7).filter(|&c| has(c)).count();
        if velocity_columns != 0 && velocity_columns != 3 {
            let missing: Vec<_> = (4..7)
                .filter(|&c| !has(c))
                .map(|c| CSV_COLUMNS[c])
                .collect();
            return Err(ReferenceError {
                location: "row 1: ".to_string(),
                reason: format!(
                    "a velocity needs all of vx, vy, vz (missing {})",
                    missing.join(", ")
                ),
            });
        }
        let mut points = Vec::new();
        for (line, row) in lines {
            let r = line + 1;
            let at = |c: &str, reason: String| ReferenceError {
                location: format!("row {r}, column {c}: "),
                reason,
            };
            let fields: Vec<&str> = row.split(',').collect();
            if fields.len() != columns.len() {
                return Err(ReferenceError {
                    location: format!("row {r}: "),
                    reason: format!(
                        "{} fields, but the header has {}",
                        fields.len(),
                        columns.len()
                    ),
                });
            }
            let mut v = [f64::NAN; 8];
            for (j, (f, &c)) in fields.iter().zip(&columns).enumerate() {
                let f = f.trim();
                let name = headers[j].as_str();
                if f.is_empty() {
                    return Err(at(name, "is empty".to_string()));
                }
                let value: f64 = f
                    .parse()
                    .map_err(|_| at(name, format!("\"{f}\" is not a number")))?;
                if !value.is_finite() {
                    return Err(at(name, format!("must be finite (got {f})")));
                }
                v[c] = value * factors[j];
            }
            if let Some(prev) = points.last().map(|p: &PathPoint| p.t_s) {
                if v[0] <= prev {
                    return Err(at(
                        time_header,
                        format!("times must increase (got {} after {prev})", v[0]),
                    ));
                }
                if v[0] - prev > MAX_SAMPLE_GAP_S {
                    return Err(at(
                        time_header,
                        format!(
                            "a gap of {} s after {prev} s is over the {MAX_SAMPLE_GAP_S} s allowed",
                            v[0] - prev
                        ),
                    ));
                }
            }
            points.push(PathPoint {
                t_s: v[0],
                position_m: [v[1], v[2], v[3]],
                velocity_m_s: (velocity_columns == 3).then_some([v[4], v[5], v[6]]),
                yaw_rad: has(7).then_some(v[7]),
            });
        }
        Self::from_points(&points, dt, Origin::Csv, name.to_string())
    }

    /// Loads a reference from a CSV file: a header row naming the columns (`t,x,y,z`, and
    /// optionally `vx,vy,vz` and `yaw`, in any order; other spellings and units as
    /// [`csv_column`] reads them, `t_s`, `x_m`, `time`, `yaw_deg`, …), then one row per
    /// point: time (s), position (m, world), velocity (m/s, world), yaw (rad), or the
    /// header's units, converted. Resampled every `dt` seconds as
    /// [`Reference::from_samples`] does, on the file's own clock (see
    /// [`Reference::starting_at`]). The error names the file, the row (the header is row 1)
    /// and the column as the header spells it.
    pub fn load_csv(path: &std::path::Path, dt: f64) -> Result<Self, ReferenceError> {
        let in_file = |e: ReferenceError| ReferenceError {
            location: format!("{}: {}", path.display(), e.location),
            reason: e.reason,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            in_file(ReferenceError {
                location: String::new(),
                reason: e.to_string(),
            })
        })?;
        let name = path
            .file_name()
            .map_or_else(|| "csv".to_string(), |n| n.to_string_lossy().into_owned());
        Self::parse_csv(&text, dt, &name).map_err(in_file)
    }

    /// The same path on a clock moved so that it starts at `start_s` (s): a CSV whose
    /// times start at 10 s, moved to 0, is flown from a flight's first step.
    pub fn starting_at(mut self, start_s: f64) -> Self {
        self.start_s = start_s;
        self
    }

    /// The time (s) from the first sample to the path's first return to within
    /// [`LOOP_CLOSE_M`] of its start (the closest sample of that return), once it has been
    /// more than four times that far away: one loop of a closed path. `None` for a path
    /// that never comes back.
    pub fn loop_period_s(&self) -> Option<f64> {
        let p0 = self.samples.first()?.p;
        let distance = |k: usize| (self.samples[k].p - p0).norm();
        let mut left = false;
        for k in 1..self.samples.len() {
            if !left {
                left = distance(k) > 4.0 * LOOP_CLOSE_M;
                continue;
            }
            if distance(k) <= LOOP_CLOSE_M {
                let mut closest = k;
                while closest + 1 < self.samples.len() && distance(closest + 1) < distance(closest)
                {
                    closest += 1;
                }
                return Some(closest as f64 * self.dt);
            }
        }
        None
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
