//! The flight log `identify` reads: its columns, one row, the CSV parser (which reads
//! `fly --out`'s flight.csv too) and the writer the tests and examples use.

use super::{fail, IdentifyError};
use crate::state::State;
use nalgebra::{Quaternion, Vector3};

/// The columns a log must have, in the model's order.
pub const LOG_COLUMNS: [&str; 18] = [
    "t_s",
    "px",
    "py",
    "pz",
    "qw",
    "qx",
    "qy",
    "qz",
    "vx",
    "vy",
    "vz",
    "wx",
    "wy",
    "wz",
    "thrust_n",
    "rate_cmd_x",
    "rate_cmd_y",
    "rate_cmd_z",
];

/// One logged control step: the state measured at `t` and the command sent then.
#[derive(Clone, Debug, PartialEq)]
pub struct LogRow {
    /// Time (s).
    pub t: f64,
    /// The measured state.
    pub state: State,
    /// The command sent: thrust (N), body rates (rad/s).
    pub command: [f64; 4],
}

/// Parses a log's CSV `text`; errors name the row (1 is the first after the header) and
/// the column.
pub fn parse_log(text: &str) -> Result<Vec<LogRow>, IdentifyError> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let Some(header) = lines.next() else {
        return fail("the log is empty: it needs a header row and one row per control step");
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [0usize; 18];
    for (i, wanted) in LOG_COLUMNS.iter().enumerate() {
        index[i] = names.iter().position(|n| n == wanted).ok_or_else(|| {
            IdentifyError(format!(
                "no column `{wanted}` (a log needs {})",
                LOG_COLUMNS.join(", ")
            ))
        })?;
    }
    // `fly --out`'s flight.csv: each row the state after its step and the command applied
    // over it, so the command belongs to the state of the row before.
    let flown = ["step", "ref_px"].iter().all(|c| names.contains(c));
    let mut rows = Vec::new();
    for (r, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut v = [0.0f64; 18];
        for (i, &c) in index.iter().enumerate() {
            let cell = cells.get(c).copied().unwrap_or("");
            v[i] = match cell.parse::<f64>() {
                Ok(x) if x.is_finite() => x,
                _ => {
                    return fail(format!(
                        "row {}, column {}: not a finite number ({cell:?})",
                        r + 1,
                        LOG_COLUMNS[i]
                    ))
                }
            };
        }
        let q = Quaternion::new(v[4], v[5], v[6], v[7]);
        if (q.norm() - 1.0).abs() > 0.1 {
            return fail(format!(
                "row {}, columns qw..qz: quaternion norm {} is not near 1",
                r + 1,
                q.norm()
            ));
        }
        rows.push(LogRow {
            t: v[0],
            state: State {
                p: Vector3::new(v[1], v[2], v[3]),
                q: q / q.norm(),
                v: Vector3::new(v[8], v[9], v[10]),
                w: Vector3::new(v[11], v[12], v[13]),
            },
            command: [v[14], v[15], v[16], v[17]],
        });
    }
    if flown {
        rows = after_each_step_to_before(rows);
    }
    Ok(rows)
}

/// Rows of the state after each step and the command applied over it (`fly --out`'s
/// flight.csv) as a log's rows: the state at each step's start with the command sent from
/// it. The first step's start is not logged, so its command goes.
fn after_each_step_to_before(rows: Vec<LogRow>) -> Vec<LogRow> {
    rows.windows(2)
        .map(|w| LogRow {
            t: w[0].t,
            state: w[0].state,
            command: w[1].command,
        })
        .collect()
}

/// `rows` as a log's CSV text, the columns of [`LOG_COLUMNS`].
pub fn log_to_csv(rows: &[LogRow]) -> String {
    let mut out = LOG_COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let s = &r.state;
        let values = [
            r.t,
            s.p.x,
            s.p.y,
            s.p.z,
            s.q.w,
            s.q.i,
            s.q.j,
            s.q.k,
            s.v.x,
            s.v.y,
            s.v.z,
            s.w.x,
            s.w.y,
            s.w.z,
            r.command[0],
            r.command[1],
            r.command[2],
            r.command[3],
        ];
        let cells: Vec<String> = values.iter().map(|v| v.to_string()).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}
