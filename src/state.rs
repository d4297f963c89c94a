//! State and control layout, shared by every kernel, the plant and the shaders.
//!
//! State `x` (13): position `p` (m, world frame, z up), unit quaternion `q` (w, x, y, z,
//! body → world), linear velocity `v` (m/s, world frame), body rates `ω` (rad/s, body
//! frame), in that order. Control `u` (4): total thrust `F_t` (N, along body +z) and the
//! desired body rates `ω_d` (rad/s).
//!
//! Keep in sync with `shaders/shared/dynamics.wgsl` (the same index constants).

/// Index of the first position component (x; y and z follow).
pub const P: usize = 0;
/// Index of the quaternion's scalar part w (x, y, z follow).
pub const Q: usize = 3;
/// Index of the first linear-velocity component.
pub const V: usize = 7;
/// Index of the first body-rate component.
pub const W: usize = 10;
/// Number of state components.
pub const NX: usize = 13;
/// Number of control components: thrust and three body rates.
pub const NU: usize = 4;

/// Gravity's magnitude (m/s²); the world's gravity vector is (0, 0, −G).
pub const G: f64 = 9.81;

/// A rollout state in the kernels' precision (f32), laid out as described above.
pub type StateF32 = [f32; NX];
/// A control in the kernels' precision: thrust (N) and desired body rates (rad/s).
pub type ControlF32 = [f32; NU];

/// How far from 1 a measured attitude quaternion's norm may be: within it the controller
/// normalises the quaternion, beyond it the state is refused (a zero or garbage quaternion
/// has no attitude to control).
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.1;

/// Within this of 1 a quaternion's norm is taken as unit and used unchanged, so a state the
/// plant normalised itself reaches the kernels bit for bit as it was.
const UNIT_NORM_SLACK: f64 = 1e-9;

/// A measured quaternion whose norm is too far from 1 to be an attitude.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "quaternion norm {} is not near 1 (allowed {}–{})",
    round4(*norm),
    1.0 - QUATERNION_NORM_TOLERANCE,
    1.0 + QUATERNION_NORM_TOLERANCE
)]
pub struct QuaternionNormError {
    /// The norm found.
    pub norm: f64,
}

/// `v` to four decimals, printed without trailing zeros (`0`, `0.5`, `1.2346`).
fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

/// The plant's state in double precision, with named parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Position (m, world).
    pub p: nalgebra::Vector3<f64>,
    /// Attitude, body → world, as a (not necessarily normalised) quaternion.
    pub q: nalgebra::Quaternion<f64>,
    /// Linear velocity (m/s, world).
    pub v: nalgebra::Vector3<f64>,
    /// Body rates (rad/s, body).
    pub w: nalgebra::Vector3<f64>,
}

impl State {
    /// Level hover at `position` with zero velocity and rates.
    pub fn hover_at(position: nalgebra::Vector3<f64>) -> Self {
        Self {
            p: position,
            q: nalgebra::Quaternion::identity(),
            v: nalgebra::Vector3::zeros(),
            w: nalgebra::Vector3::zeros(),
        }
    }

    /// The state packed in the kernels' f32 layout.
    pub fn to_f32(&self) -> StateF32 {
        let mut x = [0.0f32; NX];
        for i in 0..3 {
            x[P + i] = self.p[i] as f32;
            x[V + i] = self.v[i] as f32;
            x[W + i] = self.w[i] as f32;
        }
        x[Q] = self.q.w as f32;
        x[Q + 1] = self.q.i as f32;
        x[Q + 2] = self.q.j as f32;
        x[Q + 3] = self.q.k as f32;
        x
    }

    /// The state a kernel's f32 layout holds (the inverse of [`State::to_f32`]).
    pub fn from_f32(x: &StateF32) -> Self {
        let v3 = |i: usize| nalgebra::Vector3::new(x[i] as f64, x[i + 1] as f64, x[i + 2] as f64);
        Self {
            p: v3(P),
            q: nalgebra::Quaternion::new(
                x[Q] as f64,
                x[Q + 1] as f64,
                x[Q + 2] as f64,
                x[Q + 3] as f64,
            ),
            v: v3(V),
            w: v3(W),
        }
    }

    /// The state with its quaternion normalised, when its norm is within
    /// [`QUATERNION_NORM_TOLERANCE`] of 1; a norm within 1e-9 of 1 is left as it is.
    pub fn with_unit_quaternion(&self) -> Result<Self, QuaternionNormError> {
        let norm = self.q.norm();
        if norm.is_nan() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(QuaternionNormError { norm });
        }
        let mut s = *self;
        if (norm - 1.0).abs() > UNIT_NORM_SLACK {
            s.q = self.q / norm;
        }
        Ok(s)
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.p.iter().all(|c| c.is_finite())
            && self.q.coords.iter().all(|c| c.is_finite())
            && self.v.iter().all(|c| c.is_finite())
            && self.w.iter().all(|c| c.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_unit_quaternions_are_normalised_and_far_ones_refused() {
        let mut s = State::hover_at(nalgebra::Vector3::zeros());
        s.q = nalgebra::Quaternion::new(1.05, 0.0, 0.0, 0.0);
        assert_eq!(s.with_unit_quaternion().unwrap().q.w, 1.0);
        let plant_normalised = nalgebra::Quaternion::new(0.9, 0.1, -0.2, 0.3).normalize();
        s.q = plant_normalised;
        assert_eq!(s.with_unit_quaternion().unwrap().q, plant_normalised);
        s.q = nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0);
        let e = s.with_unit_quaternion().unwrap_err();
        assert_eq!(
            e.to_string(),
            "quaternion norm 0 is not near 1 (allowed 0.9–1.1)"
        );
        s.q = nalgebra::Quaternion::new(1.0, 1.0, 0.0, 0.0);
        assert_eq!(
            s.with_unit_quaternion().unwrap_err().to_string(),
            "quaternion norm 1.4142 is not near 1 (allowed 0.9–1.1)"
        );
    }
}
