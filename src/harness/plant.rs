//! The simulated vehicle: the model the rollouts use, integrated in f64 with RK4, in the
//! wind a disturbance gives.

use crate::config::{ModelConfig, RateResponse};
use crate::state::State;
use nalgebra::{Quaternion, Vector3};

/// The simulated vehicle, integrated in f64 with the same model the rollouts use.
#[derive(Clone, Debug)]
pub struct Plant {
    model: ModelConfig,
    /// The true state.
    pub state: State,
    /// The thrust commanded at the last step (N), for the optional thrust-rate limit.
    pub applied_thrust: f64,
    /// The thrust the motors give now (N): the command itself without a thrust lag
    /// (`model.thrust_time_constant_s`), else its first-order response.
    pub motor_thrust: f64,
    /// Steps whose result was not finite, where the previous state was kept.
    pub nonfinite_steps: u64,
}

/// The time derivative of `s` under the clipped control `u` in the wind `wind` (m/s), in
/// f64 (the plant's twin of `kernels::dynamics::dynamics`, which is this with no wind).
/// Drag acts on the velocity relative to the air.
pub fn plant_derivative(s: &State, u: &[f64; 4], m: &ModelConfig, wind: &Vector3<f64>) -> State {
    let q = s.q;
    let dq = q * Quaternion::new(0.0, s.w.x, s.w.y, s.w.z) * 0.5;
    let z_body = Vector3::new(
        2.0 * (q.i * q.k + q.w * q.j),
        2.0 * (q.j * q.k - q.w * q.i),
        1.0 - 2.0 * (q.i * q.i + q.j * q.j),
    );
    let air = s.v - wind;
    let mut dv = z_body * (u[0] / m.mass_kg)
        - Vector3::new(0.0, 0.0, m.gravity_m_s2)
        - air * (m.linear_drag / m.mass_kg);
    if m.body_drag != [0.0; 3] {
        let r = nalgebra::UnitQuaternion::new_normalize(q).to_rotation_matrix();
        let d = nalgebra::Matrix3::from_diagonal(&Vector3::from(m.body_drag));
        dv -= r.matrix() * d * r.matrix().transpose() * air / m.mass_kg;
    }
    let wd = Vector3::new(u[1], u[2], u[3]);
    let dw = (wd - s.w) / m.rate_time_constant_s - s.w * m.rate_damping;
    State {
        p: s.v,
        q: dq,
        v: dv,
        w: dw,
    }
}

fn add_scaled(s: &State, d: &State, h: f64) -> State {
    State {
        p: s.p + d.p * h,
        q: s.q + d.q * h,
        v: s.v + d.v * h,
        w: s.w + d.w * h,
    }
}

impl Plant {
    /// A plant at `state`, its last thrust at hover.
    pub fn new(model: ModelConfig, state: State) -> Self {
        let applied_thrust = model.hover_thrust_n();
        Self {
            model,
            state,
            applied_thrust,
            motor_thrust: applied_thrust,
            nonfinite_steps: 0,
        }
    }

    /// [`Plant::step_in_wind`] in still air.
    pub fn step(&mut self, u: [f64; 4]) -> [f64; 4] {
        self.step_in_wind(u, &Vector3::zeros())
    }

    /// Clips `u` to the limits, integrates one RK4 step in the wind `wind` (held over the
    /// step), normalises and norm-clips; returns the control applied. A non-finite result
    /// keeps the previous state and is counted.
    pub fn step_in_wind(&mut self, u: [f64; 4], wind: &Vector3<f64>) -> [f64; 4] {
        let m = &self.model;
        let mut thrust = u[0];
        if m.max_thrust_rate_n_s > 0.0 {
            let d = m.max_thrust_rate_n_s * m.dt_s;
            thrust = thrust.clamp(self.applied_thrust - d, self.applied_thrust + d);
        }
        let r = m.rate_command_limit_rad_s;
        let u = [
            thrust.clamp(m.thrust_min_n, m.thrust_max_n),
            u[1].clamp(-r, r),
            u[2].clamp(-r, r),
            u[3].clamp(-r, r),
        ];
        let h = m.dt_s;
        let s = &self.state;
        // With exactly integrated rates (the rollouts' `rk4_exact_rates`), the stages take
        // ω from the held command's exponential response at RK4's nodes.
        let exact = (m.rate_response == RateResponse::Exact).then(|| {
            let a = 1.0 / m.rate_time_constant_s + m.rate_damping;
            let steady =
                Vector3::new(u[1], u[2], u[3]) / (1.0 + m.rate_damping * m.rate_time_constant_s);
            let at = |t: f64| steady + (s.w - steady) * (-a * t).exp();
            (at(0.5 * h), at(h))
        });
        let rates = |mut x: State, w: Option<Vector3<f64>>| {
            if let Some(w) = w {
                x.w = w;
            }
            x
        };
        let (w_half, w_end) = (exact.map(|e| e.0), exact.map(|e| e.1));
        // With a thrust lag, the stages take the motors' thrust at RK4's nodes from the
        // held command's exponential response (the rollouts' `lagged_controls`).
        let (u0, u_half, u_end) = if m.thrust_time_constant_s > 0.0 {
            let at = |t: f64| {
                let thrust =
                    u[0] + (self.motor_thrust - u[0]) * (-t / m.thrust_time_constant_s).exp();
                [thrust, u[1], u[2], u[3]]
            };
            (at(0.0), at(0.5 * h), at(h))
        } else {
            (u, u, u)
        };
        let k1 = plant_derivative(s, &u0, m, wind);
        let k2 = plant_derivative(
            &rates(add_scaled(s, &k1, 0.5 * h), w_half),
            &u_half,
            m,
            wind,
        );
        let k3 = plant_derivative(
            &rates(add_scaled(s, &k2, 0.5 * h), w_half),
            &u_half,
            m,
            wind,
        );
        let k4 = plant_derivative(&rates(add_scaled(s, &k3, h), w_end), &u_end, m, wind);
        let mut next = State {
            p: s.p + (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * (h / 6.0),
            q: s.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (h / 6.0),
            v: s.v + (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * (h / 6.0),
            w: w_end.unwrap_or(s.w + (k1.w + k2.w * 2.0 + k3.w * 2.0 + k4.w) * (h / 6.0)),
        };
        next.q = next.q / next.q.norm();
        let speed = next.v.norm();
        if speed > m.max_speed_m_s {
            next.v *= m.max_speed_m_s / speed;
        }
        let rate = next.w.norm();
        if rate > m.max_rate_rad_s {
            next.w *= m.max_rate_rad_s / rate;
        }
        if next.is_finite() {
            self.state = next;
            self.motor_thrust = u_end[0];
        } else {
            self.nonfinite_steps += 1;
        }
        self.applied_thrust = u[0];
        u
    }
}
