//! The recovery controller: what the plant gets when a step's MPPI update is unusable.
//!
//! A cascaded position–attitude PD on the body-rate commands this model takes: the desired
//! acceleration pulls the vehicle back to the reference with bounded tilt, the thrust is
//! its projection on the body z axis, the roll and pitch rates turn the body z axis onto it
//! by the shortest rotation (reduced attitude, so tilt comes before heading), and the yaw
//! rate slowly turns the heading to the reference's. It needs no rollouts
//! and no nominal, so it works from any finite state; the controller then restarts its
//! nominal sequence from this command.

use crate::config::ModelConfig;
use crate::state::State;
use nalgebra::{UnitQuaternion, Vector3};

/// Position gain (1/s²).
pub const POSITION_GAIN: f64 = 4.0;
/// Velocity gain (1/s).
pub const VELOCITY_GAIN: f64 = 4.0;
/// Attitude gain (1/s): body-rate command per radian of attitude error.
pub const ATTITUDE_GAIN: f64 = 5.0;
/// Heading gain (1/s): yaw-rate command per radian of heading error.
pub const YAW_GAIN: f64 = 1.0;
/// Largest tilt the recovery asks for (rad), so it never trades altitude for position.
pub const MAX_TILT_RAD: f64 = 1.0;

/// Position error (m) beyond which the vehicle counts as lost and the recovery controller
/// takes over: 20 times the precise presets' worst error at K = 4096, 3.5 times it at
/// K = 500, so it never acts on a flight that holds.
pub const ENTER_ERROR_M: f64 = 1.5;
/// Tilt (rad) beyond which the vehicle counts as lost: 80°, well past the figure-8's 51°
/// lobes.
pub const ENTER_TILT_RAD: f64 = 80.0 * std::f64::consts::PI / 180.0;
/// Position error (m) under which MPPI takes back over (the recovery alone cuts the
/// figure-8's thrust-limited lobes by about 1 m, so a tighter bound would keep it flying).
pub const EXIT_ERROR_M: f64 = 1.0;
/// Tilt (rad) under which MPPI takes back over: above the figure-8's 51° lobes, which a
/// vehicle flying the path never leaves for long.
pub const EXIT_TILT_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

/// The tilt of `state`: the angle between its body z axis and the world's (rad).
pub fn tilt(state: &State) -> f64 {
    let q = state.q;
    let n = q.norm();
    let (x, y) = (q.i / n, q.j / n);
    // The body z axis's world z component is 1 − 2(x² + y²).
    (1.0 - 2.0 * (x * x + y * y)).clamp(-1.0, 1.0).acos()
}

/// Whether the vehicle is lost, with hysteresis: once `recovering`, it stays lost until
/// both the position error and the tilt are back under the exit bounds.
pub fn is_lost(state: &State, reference: &State, recovering: bool) -> bool {
    let error = (state.p - reference.p).norm();
    let tilt = tilt(state);
    if recovering {
        error > EXIT_ERROR_M || tilt > EXIT_TILT_RAD
    } else {
        error > ENTER_ERROR_M || tilt > ENTER_TILT_RAD
    }
}

/// The recovery command (thrust N, body rates rad/s) from `state` towards the reference
/// sample `reference` (its position, velocity and yaw) moving with acceleration
/// `reference_acceleration` (m/s², the feed-forward that lets it keep up with a path),
/// clipped to the model's limits.
pub fn recovery_control(
    state: &State,
    reference: &State,
    reference_acceleration: &Vector3<f64>,
    model: &ModelConfig,
) -> [f64; 4] {
    let g = model.gravity_m_s2;
    let mut a = (reference.p - state.p) * POSITION_GAIN
        + (reference.v - state.v) * VELOCITY_GAIN
        + reference_acceleration
        + state.v * (model.linear_drag / model.mass_kg);
    // Bound the vertical demand so there is always thrust to spare, then the tilt.
    a.z = a.z.clamp(-0.5 * g, 0.5 * g);
    let up = a.z + g;
    let horizontal = a.xy().norm();
    // Altitude first: what thrust is left after holding `up` goes sideways.
    let thrust_accel = model.thrust_max_n / model.mass_kg;
    let max_horizontal =
        (up * MAX_TILT_RAD.tan()).min((thrust_accel * thrust_accel - up * up).max(0.0).sqrt());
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
    // Tilt first: the shortest rotation taking the body z axis onto the force, at its full
    // angle (robust when upside down, where a sine-based error would vanish).
    let z_body = r.column(2).into_owned();
    let axis_world = z_body.cross(&b3);
    let angle = axis_world.norm().atan2(z_body.dot(&b3));
    let mut rates = if axis_world.norm() > 1e-12 {
        r.transpose() * axis_world.normalize() * (angle * ATTITUDE_GAIN)
    } else if z_body.dot(&b3) < 0.0 {
        // Exactly upside down: any horizontal axis will do.
        Vector3::new(angle * ATTITUDE_GAIN, 0.0, 0.0)
    } else {
        Vector3::zeros()
    };
    // Then the heading, gently, about the body z axis.
    let yaw_of = |q: &nalgebra::Quaternion<f64>| {
        (2.0 * (q.w * q.k + q.i * q.j)).atan2(1.0 - 2.0 * (q.j * q.j + q.k * q.k))
    };
    let yaw_error = (yaw_of(&reference.q) - yaw_of(&state.q) + std::f64::consts::PI)
        .rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    rates.z += YAW_GAIN * yaw_error;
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

    #[test]
    fn lost_has_hysteresis() {
        let r = State::hover_at(Vector3::new(0.0, 0.0, 4.0));
        let mut s = r;
        s.p.x = 1.2;
        assert!(!is_lost(&s, &r, false));
        assert!(is_lost(&s, &r, true));
        s.p.x = 1.6;
        assert!(is_lost(&s, &r, false));
        s.p.x = 0.0;
        s.q = UnitQuaternion::from_euler_angles(1.45, 0.0, 0.3).into_inner();
        assert!((tilt(&s) - 1.45).abs() < 1e-9);
        assert!(is_lost(&s, &r, false));
        s.q = UnitQuaternion::from_euler_angles(1.2, 0.0, 0.3).into_inner();
        assert!(!is_lost(&s, &r, false) && is_lost(&s, &r, true));
        s.q = UnitQuaternion::from_euler_angles(0.9, 0.0, 0.3).into_inner();
        assert!(!is_lost(&s, &r, true));
    }

    #[test]
    fn hovering_on_the_reference_asks_for_hover() {
        let m = ModelConfig::default();
        let s = State::hover_at(Vector3::new(1.0, 2.0, 4.0));
        let u = recovery_control(&s, &s, &Vector3::zeros(), &m);
        assert!((u[0] - m.hover_thrust_n()).abs() < 1e-9, "{u:?}");
        assert!(u[1..].iter().all(|v| v.abs() < 1e-12), "{u:?}");
    }

    #[test]
    #[cfg(feature = "harness")]
    fn it_rights_a_tumbling_vehicle_and_brings_it_back() {
        use crate::harness::sim::Plant;
        // 2 m off, banked 69°, turned 115° from the reference heading, spinning and falling
        // at 3 m/s: the recovery alone loses under 6 m of height while it rights the
        // vehicle (it may ask for only 0.5 g of net climb), and within 8 s holds it within
        // 0.2 m of the point, level.
        let m = ModelConfig::default();
        let target = State::hover_at(Vector3::new(0.0, 0.0, 4.0));
        let mut s = State::hover_at(Vector3::new(2.0, -1.0, 5.0));
        s.q = UnitQuaternion::from_euler_angles(1.2, -0.4, 2.0).into_inner();
        s.v = Vector3::new(1.0, 2.0, -3.0);
        s.w = Vector3::new(3.0, -2.0, 1.0);
        let mut plant = Plant::new(m.clone(), s);
        let mut lowest = f64::INFINITY;
        for _ in 0..160 {
            let u = recovery_control(&plant.state, &target, &Vector3::zeros(), &m);
            plant.step(u);
            lowest = lowest.min(plant.state.p.z);
        }
        let err = (plant.state.p - target.p).norm();
        assert!(err < 0.2, "still {err} m off");
        let tilt = 2.0
            * (plant.state.q.i.powi(2) + plant.state.q.j.powi(2))
                .sqrt()
                .asin();
        assert!(tilt < 0.05, "tilt {tilt} rad");
        assert!(lowest > -1.0, "fell to {lowest} m");
    }
}
