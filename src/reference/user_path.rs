//! A user's own path: time-stamped points or a CSV file, checked and tabled on the
//! reference's grid.

use super::*;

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
}
