//! The recovery controller: what the plant gets when a step's MPPI update is unusable.
//!
//! A geometric position–attitude PD (after Lee, Leok and McClamroch, 2010, reduced to the
//! body-rate commands this model takes): the desired acceleration pulls the vehicle back to
//! the reference with bounded tilt, the thrust is its projection on the body z axis, and
//! the body-rate command turns the body towards the desired attitude. It needs no rollouts
//! and no nominal, so it works from any finite state; the controller then restarts its
//! nominal sequence from this command.

use crate::config::ModelConfig;
use crate::state::State;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Position gain (1/s²).
pub const POSITION_GAIN: f64 = 2.0;
/// Velocity gain (1/s).
pub const VELOCITY_GAIN: f64 = 2.5;
/// Attitude gain (1/s): body-rate command per radian of attitude error.
pub const ATTITUDE_GAIN: f64 = 5.0;
/// Largest tilt the recovery asks for (rad), so it never trades altitude for position.
pub const MAX_TILT_RAD: f64 = 0.5;

/// The recovery command (thrust N, body rates rad/s) from `state` towards the reference
/// sample `reference` (its position, velocity and yaw), clipped to the model's limits.
pub fn recovery_control(state: &State, reference: &State, model: &ModelConfig) -> [f64; 4] {
    let g = model.gravity_m_s2;
    let mut a = (reference.p - state.p) * POSITION_GAIN + (reference.v - state.v) * VELOCITY_GAIN;
    // Bound the vertical demand so there is always thrust to spare, then the tilt.
    a.z = a.z.clamp(-0.5 * g, 0.5 * g);
    let up = a.z + g;
    let horizontal = a.xy().norm();
    let max_horizontal = up * MAX_TILT_RAD.tan();
    if horizontal > max_horizontal {
        let s = max_horizontal / horizontal;
        a.x *= s;
        a.y *= s;
    }
    let force = Vector3::new(a.x, a.y, up) * model.mass_kg;
    let b3 = force.normalize();
    let attitude = UnitQuaternion::from_quaternion(state.q);
    let r = attitude.to_rotation_matrix().into_inner();
    let thrust = force.dot(&r.column(2));
    // Desired attitude: body z along the force, heading towards the reference's yaw.
    let yaw = {
        let q = reference.q;
        (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
    };
    let c1 = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let b2 = b3.cross(&c1).normalize();
    let b1 = b2.cross(&b3);
    let rd = Matrix3::from_columns(&[b1, b2, b3]);
    let e = rd.transpose() * r - r.transpose() * rd;
    // vee(½(R_dᵀR − RᵀR_d)): the attitude error in the body frame.
    let e_r = Vector3::new(e[(2, 1)], e[(0, 2)], e[(1, 0)]) * 0.5;
    let rates = -e_r * ATTITUDE_GAIN;
    let lim = model.rate_command_limit_rad_s;
    [
        thrust.clamp(model.thrust_min_n, model.thrust_max_n),
        rates.x.clamp(-lim, lim),
        rates.y.clamp(-lim, lim),
        rates.z.clamp(-lim, lim),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Plant;

    #[test]
    fn hovering_on_the_reference_asks_for_hover() {
        let m = ModelConfig::default();
        let s = State::hover_at(Vector3::new(1.0, 2.0, 4.0));
        let u = recovery_control(&s, &s, &m);
        assert!((u[0] - m.hover_thrust_n()).abs() < 1e-9, "{u:?}");
        assert!(u[1..].iter().all(|v| v.abs() < 1e-12), "{u:?}");
    }

    #[test]
    fn it_rights_a_tumbling_vehicle_and_brings_it_back() {
        // 2 m off, banked 70° and spinning, falling at 3 m/s: within 8 s the recovery alone
        // holds it within 0.2 m of the point, level.
        let m = ModelConfig::default();
        let target = State::hover_at(Vector3::new(0.0, 0.0, 4.0));
        let mut s = State::hover_at(Vector3::new(2.0, -1.0, 5.0));
        s.q = UnitQuaternion::from_euler_angles(1.2, -0.4, 2.0).into_inner();
        s.v = Vector3::new(1.0, 2.0, -3.0);
        s.w = Vector3::new(3.0, -2.0, 1.0);
        let mut plant = Plant::new(m.clone(), s);
        let mut lowest = f64::INFINITY;
        for _ in 0..160 {
            let u = recovery_control(&plant.state, &target, &m);
            plant.step(u);
            lowest = lowest.min(plant.state.p.z);
        }
        let err = (plant.state.p - target.p).norm();
        assert!(err < 0.2, "still {err} m off");
        let tilt = 2.0 * (plant.state.q.i.powi(2) + plant.state.q.j.powi(2)).sqrt().asin();
        assert!(tilt < 0.05, "tilt {tilt} rad");
        assert!(lowest > 1.0, "fell to {lowest} m");
    }
}
