//! The per-step flight log as CSV: time, state, reference, control, error, statistics and
//! the disturbance observer's estimate.

use super::atomic::AtomicFile;
use crate::harness::sim::StepRecord;
use crate::state::State;
use std::io::Write;
use std::path::Path;

/// The log's header row.
pub const CSV_HEADER: &str = "step,t_s,px,py,pz,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz,\
ref_px,ref_py,ref_pz,ref_qw,ref_qx,ref_qy,ref_qz,ref_vx,ref_vy,ref_vz,ref_wx,ref_wy,ref_wz,\
thrust_n,rate_cmd_x,rate_cmd_y,rate_cmd_z,position_error_m,min_cost,effective_sample_size,\
nonfinite_samples,collided_samples,kept_previous_nominal,safe_action,lambda,recovered,control_ms,\
disturbance_x_m_s2,disturbance_y_m_s2,disturbance_z_m_s2,thrust_efficiency";

/// Streams step records into a CSV file that appears only when committed.
pub struct CsvLog {
    file: AtomicFile,
    error: Option<std::io::Error>,
}

fn write_state(w: &mut impl Write, s: &State) -> std::io::Result<()> {
    write!(
        w,
        ",{},{},{},{},{},{},{},{},{},{},{},{},{}",
        s.p.x, s.p.y, s.p.z, s.q.w, s.q.i, s.q.j, s.q.k, s.v.x, s.v.y, s.v.z, s.w.x, s.w.y, s.w.z
    )
}

impl CsvLog {
    /// Starts a log at `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut file = AtomicFile::create(path)?;
        writeln!(file.writer(), "{CSV_HEADER}")?;
        Ok(Self { file, error: None })
    }

    /// Appends one record; the first I/O error is kept and returned by [`CsvLog::commit`].
    pub fn record(&mut self, r: &StepRecord) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.write_record(r) {
            self.error = Some(e);
        }
    }

    fn write_record(&mut self, r: &StepRecord) -> std::io::Result<()> {
        let w = self.file.writer();
        write!(w, "{},{}", r.step, r.t)?;
        write_state(w, &r.state)?;
        write_state(w, &r.reference)?;
        let s = &r.stats;
        writeln!(
            w,
            ",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.control[0],
            r.control[1],
            r.control[2],
            r.control[3],
            r.position_error_m,
            s.min_cost,
            s.effective_sample_size,
            s.nonfinite_samples,
            s.collided_samples,
            u8::from(s.kept_previous_nominal),
            u8::from(s.safe_action),
            s.temperature,
            u8::from(s.recovered),
            r.control_ms,
            s.disturbance_m_s2[0],
            s.disturbance_m_s2[1],
            s.disturbance_m_s2[2],
            s.thrust_efficiency
        )
    }

    /// Finishes the file, or reports the first error met while writing it.
    pub fn commit(self) -> std::io::Result<()> {
        match self.error {
            Some(e) => Err(e),
            None => self.file.commit(),
        }
    }
}
