//! The world around the plant: model mismatch, wind with gusts, sensor noise and control
//! delay, drawn with `rand` from the run's seed so a run repeats exactly.

use crate::config::{DisturbanceConfig, ModelConfig};
use crate::state::State;
use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;

/// Velocity noise per metre of position noise (1/s).
pub const VELOCITY_NOISE_PER_M: f64 = 5.0;
/// Attitude noise (rad) per metre of position noise.
pub const ATTITUDE_NOISE_PER_M: f64 = 0.5;
/// Body-rate noise (rad/s) per metre of position noise.
pub const RATE_NOISE_PER_M: f64 = 2.0;

/// The plant's model: the controller's with the mass and drag errors applied.
pub fn plant_model(model: &ModelConfig, d: &DisturbanceConfig) -> ModelConfig {
    ModelConfig {
        mass_kg: model.mass_kg * (1.0 + d.mass_error),
        linear_drag: model.linear_drag * (1.0 + d.drag_error),
        ..model.clone()
    }
}

/// Wind, sensor noise and delay for one flight.
pub struct World {
    config: DisturbanceConfig,
    dt: f64,
    rng: StdRng,
    gust: Vector3<f64>,
    pending: VecDeque<[f64; 4]>,
}

impl World {
    /// The world of `config`, stepping every `dt` seconds, its draws seeded by `seed`; the
    /// first `delay_steps` applied controls are `hover`.
    pub fn new(config: &DisturbanceConfig, dt: f64, seed: u64, hover: [f64; 4]) -> Self {
        // A stream apart from the rollout noise's, which uses the seed as a Philox key.
        let rng = StdRng::seed_from_u64(seed ^ 0x5eed_d157_0b0a_u64);
        Self {
            config: config.clone(),
            dt,
            rng,
            gust: Vector3::zeros(),
            pending: std::iter::repeat_n(hover, config.delay_steps).collect(),
        }
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    /// The wind velocity for the next step (m/s, world): the mean plus the gusts, whose
    /// Ornstein–Uhlenbeck state advances one step.
    pub fn wind(&mut self) -> Vector3<f64> {
        let (gust_sd, tau) = (self.config.gust_m_s, self.config.gust_time_constant_s);
        if gust_sd > 0.0 {
            let a = (-self.dt / tau).exp();
            let b = gust_sd * (1.0 - a * a).sqrt();
            let (nx, ny) = (self.normal(), self.normal());
            self.gust = Vector3::new(a * self.gust.x + b * nx, a * self.gust.y + b * ny, 0.0);
        }
        let (speed, dir) = (
            self.config.wind_m_s,
            self.config.wind_direction_deg.to_radians(),
        );
        Vector3::new(speed * dir.cos(), speed * dir.sin(), 0.0) + self.gust
    }

    /// What the controller measures of the true state `s`.
    pub fn measure(&mut self, s: &State) -> State {
        let sigma = self.config.sensor_noise_m;
        if sigma == 0.0 {
            return *s;
        }
        let mut n3 = |scale: f64| {
            Vector3::new(self.normal(), self.normal(), self.normal()) * (sigma * scale)
        };
        let dp = n3(1.0);
        let dv = n3(VELOCITY_NOISE_PER_M);
        let dtheta = n3(ATTITUDE_NOISE_PER_M);
        let dw = n3(RATE_NOISE_PER_M);
        let q = UnitQuaternion::from_quaternion(s.q) * UnitQuaternion::from_scaled_axis(dtheta);
        State {
            p: s.p + dp,
            q: q.into_inner(),
            v: s.v + dv,
            w: s.w + dw,
        }
    }

    /// Queues the control just computed and returns the one to apply now (`delay_steps`
    /// older).
    pub fn delay(&mut self, u: [f64; 4]) -> [f64; 4] {
        if self.config.delay_steps == 0 {
            return u;
        }
        self.pending.push_back(u);
        self.pending
            .pop_front()
            .expect("queue holds delay_steps + 1 controls")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gusts_have_the_configured_spread_and_mean_wind_its_direction() {
        let c = DisturbanceConfig {
            wind_m_s: 3.0,
            wind_direction_deg: 90.0,
            gust_m_s: 1.5,
            ..DisturbanceConfig::default()
        };
        let mut w = World::new(&c, 0.05, 1, [0.0; 4]);
        let (mut sum, mut sum_sq, n) = (Vector3::zeros(), 0.0, 200_000);
        for _ in 0..n {
            let v = w.wind();
            sum += v;
            sum_sq += (v.x) * (v.x);
        }
        let mean = sum / n as f64;
        assert!(
            mean.x.abs() < 0.1 && (mean.y - 3.0).abs() < 0.1,
            "mean wind {mean:?}"
        );
        let sd = (sum_sq / n as f64).sqrt();
        assert!((sd - 1.5).abs() < 0.1, "gust sd {sd}");
    }

    #[test]
    fn delay_returns_controls_d_steps_late() {
        let c = DisturbanceConfig {
            delay_steps: 2,
            ..DisturbanceConfig::default()
        };
        let mut w = World::new(&c, 0.05, 1, [9.0; 4]);
        assert_eq!(w.delay([1.0; 4]), [9.0; 4]);
        assert_eq!(w.delay([2.0; 4]), [9.0; 4]);
        assert_eq!(w.delay([3.0; 4]), [1.0; 4]);
        assert_eq!(w.delay([4.0; 4]), [2.0; 4]);
    }

    #[test]
    fn sensor_noise_scales_with_its_setting() {
        let c = DisturbanceConfig {
            sensor_noise_m: 0.02,
            ..DisturbanceConfig::default()
        };
        let mut w = World::new(&c, 0.05, 3, [0.0; 4]);
        let s = State::hover_at(Vector3::new(1.0, 2.0, 3.0));
        let n = 20_000;
        let (mut p2, mut v2) = (0.0, 0.0);
        for _ in 0..n {
            let m = w.measure(&s);
            p2 += (m.p.x - 1.0).powi(2);
            v2 += m.v.y.powi(2);
            assert!((m.q.norm() - 1.0).abs() < 1e-12);
        }
        assert!(((p2 / n as f64).sqrt() - 0.02).abs() < 0.001);
        assert!(((v2 / n as f64).sqrt() - 0.1).abs() < 0.005);
    }

    #[test]
    fn mass_error_makes_the_plant_heavier() {
        let m = plant_model(
            &ModelConfig::default(),
            &DisturbanceConfig {
                mass_error: 0.2,
                ..DisturbanceConfig::default()
            },
        );
        assert!((m.mass_kg - 1.452).abs() < 1e-12);
    }
}
