//! Delay compensation: the commands a controller has sent that the vehicle has not yet
//! applied, and the state they will carry the vehicle to.
//!
//! A command sent at time t takes effect at t + D (`model.delay_s`). With D = (n + f)·dt,
//! n whole steps and a fraction f ∈ [0, 1), the vehicle measured at t still flies, in order:
//! the command sent n + 1 steps ago for f·dt (when f > 0), then the n commands sent since,
//! one step each. The controller predicts the measured state over them with its own model
//! ([`CommandDelay::predict`]) and plans the next command from the state at t + D, which is
//! when that command will act.

use crate::kernels::dynamics::{rk4_step_lagged, DynamicsParams};
use crate::state::{ControlF32, StateF32};
use std::collections::VecDeque;

/// The commands in flight for a delay of `delay_s`, oldest first.
#[derive(Clone, Debug)]
pub struct CommandDelay {
    delay_s: f64,
    /// The part of a step the oldest command still acts for, when the delay is not a
    /// whole number of steps (0 otherwise).
    fraction: f32,
    in_flight: VecDeque<ControlF32>,
    /// The command the vehicle applied over the step that just ended.
    applied: ControlF32,
}

/// Relative tolerance under which a delay counts as a whole number of steps, so that
/// `0.1 / 0.05` is two steps and not 1.999… of them.
const WHOLE_STEP_TOLERANCE: f64 = 1e-9;

impl CommandDelay {
    /// The commands in flight at the start of a flight with control period `dt_s` and a
    /// delay of `delay_s` (both validated): as many as the delay holds, each `initial`
    /// (the command the vehicle is assumed to have flown before the first one arrives).
    pub fn new(delay_s: f64, dt_s: f64, initial: ControlF32) -> Self {
        let steps = delay_s / dt_s;
        let mut whole = steps.floor();
        let mut fraction = steps - whole;
        if fraction > 1.0 - WHOLE_STEP_TOLERANCE {
            whole += 1.0;
            fraction = 0.0;
        } else if fraction < WHOLE_STEP_TOLERANCE {
            fraction = 0.0;
        }
        let held = whole as usize + usize::from(fraction > 0.0);
        Self {
            delay_s,
            fraction: fraction as f32,
            in_flight: std::iter::repeat_n(initial, held).collect(),
            applied: initial,
        }
    }

    /// The delay (s).
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// True when there is no delay: the state is planned from as measured.
    pub fn is_none(&self) -> bool {
        self.in_flight.is_empty()
    }

    /// The commands in flight, oldest first.
    pub fn in_flight(&self) -> impl Iterator<Item = &ControlF32> {
        self.in_flight.iter()
    }

    /// The command the vehicle applied over the step that just ended (with a fractional
    /// delay, the one it applied for most of it): what a model of the last step should be
    /// driven with.
    pub fn applied_last_step(&self) -> ControlF32 {
        self.applied
    }

    /// Records a command just sent to the vehicle; the oldest in flight has now been
    /// applied and leaves the queue.
    pub fn send(&mut self, command: ControlF32) {
        if self.in_flight.is_empty() {
            self.applied = command;
            return;
        }
        self.in_flight.push_back(command);
        let oldest = self
            .in_flight
            .pop_front()
            .expect("holds the delay's commands");
        // With a fractional delay the command that just left acted for f·dt of the last
        // step and its successor (now the oldest) for the rest.
        self.applied = match self.in_flight.front() {
            Some(next) if self.fraction > 0.0 && self.fraction < 0.5 => *next,
            _ => oldest,
        };
    }

    /// The state `measured` leads to when the vehicle flies the commands in flight, by the
    /// model `p` (its RK4 step) with the observed `disturbance` acceleration (m/s², world)
    /// and `thrust_efficiency` (the plant's thrust per newton commanded; 1 and zero without
    /// an observer, `crate::observer`): the state at the measurement time plus the delay.
    /// The measured state itself when there is no delay. With a thrust lag
    /// (`p.thrust_decay_half` > 0) the motors' thrust starts at `motor_thrust` (N, the
    /// model's) and is returned as the commands leave it; without one it is returned as
    /// given.
    pub fn predict(
        &self,
        measured: &StateF32,
        p: &DynamicsParams,
        disturbance: &[f32; 3],
        thrust_efficiency: f32,
        motor_thrust: f32,
    ) -> (StateF32, f32) {
        let a = (*disturbance != [0.0; 3]).then_some(disturbance);
        let mut motor = motor_thrust;
        let mut step = |x: &StateF32, u: &ControlF32, p: &DynamicsParams| {
            let u = [u[0] * thrust_efficiency, u[1], u[2], u[3]];
            rk4_step_lagged(x, &u, &mut motor, a, p)
        };
        let mut x = *measured;
        let mut commands = self.in_flight.iter();
        if self.fraction > 0.0 {
            if let Some(u) = commands.next() {
                let part = p.with_step(self.fraction * p.dt);
                x = step(&x, u, &part);
            }
        }
        for u in commands {
            x = step(&x, u, p);
        }
        (x, motor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ModelConfig;
    use crate::kernels::dynamics::{lagged_controls, rk4_staged, rk4_step};

    const HOVER: ControlF32 = [11.87, 0.0, 0.0, 0.0];

    #[test]
    fn a_delay_holds_its_whole_and_fractional_steps() {
        let count = |d: f64| CommandDelay::new(d, 0.05, HOVER).in_flight().count();
        assert_eq!(count(0.0), 0);
        assert_eq!(count(0.05), 1);
        assert_eq!(count(0.1), 2);
        assert_eq!(count(0.15), 3);
        assert_eq!(count(0.07), 2);
        assert_eq!(count(0.02), 1);
        assert!(CommandDelay::new(0.0, 0.05, HOVER).is_none());
    }

    #[test]
    fn commands_leave_the_queue_after_the_delay() {
        let mut d = CommandDelay::new(0.1, 0.05, HOVER);
        let u = |v: f32| [v, 0.0, 0.0, 0.0];
        d.send(u(1.0));
        assert_eq!(d.applied_last_step(), HOVER);
        d.send(u(2.0));
        assert_eq!(d.applied_last_step(), HOVER);
        d.send(u(3.0));
        assert_eq!(d.applied_last_step(), u(1.0));
        assert_eq!(d.in_flight().copied().collect::<Vec<_>>(), [u(2.0), u(3.0)]);
        let mut none = CommandDelay::new(0.0, 0.05, HOVER);
        none.send(u(4.0));
        assert_eq!(none.applied_last_step(), u(4.0));
    }

    #[test]
    fn the_prediction_carries_a_lagging_thrust_over_the_commands() {
        let model = ModelConfig {
            thrust_time_constant_s: 0.05,
            ..ModelConfig::default()
        };
        let p = model.to_kernel();
        let x0 = crate::state::State::hover_at(nalgebra::Vector3::new(0.0, 0.0, 4.0)).to_f32();
        let (a, b) = ([14.0, 0.5, 0.0, 0.0], [9.0, 0.0, -0.3, 0.1]);
        let mut d = CommandDelay::new(0.1, 0.05, HOVER);
        d.send(a);
        d.send(b);
        let (x, motor) = d.predict(&x0, &p, &[0.0; 3], 1.0, 11.0);
        // Over a whole step the motors close e^(−dt/τ) = e^(−1) of the gap to the command.
        let decay = (-1.0f32).exp();
        let after_a = 14.0 + (11.0 - 14.0) * decay;
        let after_b = 9.0 + (after_a - 9.0) * decay;
        assert!((motor - after_b).abs() < 1e-5, "{motor} vs {after_b}");
        let step = |x: &StateF32, u: &ControlF32, motor: f32| {
            let [u0, uh, ue] = lagged_controls(u, motor, p.thrust_decay_half);
            rk4_staged(x, [&u0, &uh, &ue], None, &p)
        };
        let s = lagged_controls(&a, 11.0, p.thrust_decay_half);
        assert_eq!(x, step(&step(&x0, &a, 11.0), &b, s[2][0]));
        // Without a lag the thrust given is returned untouched.
        let plain = ModelConfig::default().to_kernel();
        assert_eq!(d.predict(&x0, &plain, &[0.0; 3], 1.0, 11.0).1, 11.0);
    }

    #[test]
    fn the_prediction_flies_the_commands_in_order() {
        let p = ModelConfig::default().to_kernel();
        let x0 = crate::state::State::hover_at(nalgebra::Vector3::new(0.0, 0.0, 4.0)).to_f32();
        let (a, b) = ([14.0, 0.5, 0.0, 0.0], [9.0, 0.0, -0.3, 0.1]);
        let mut d = CommandDelay::new(0.1, 0.05, HOVER);
        d.send(a);
        d.send(b);
        assert_eq!(
            d.predict(&x0, &p, &[0.0; 3], 1.0, 0.0).0,
            rk4_step(&rk4_step(&x0, &a, &p), &b, &p)
        );
        // 0.07 s: the older command for 0.02 s, then the newer for a whole step.
        let mut f = CommandDelay::new(0.07, 0.05, HOVER);
        f.send(a);
        f.send(b);
        let part = DynamicsParams {
            dt: 0.4 * p.dt,
            ..p
        };
        let expected = rk4_step(&rk4_step(&x0, &a, &part), &b, &p);
        let got = f.predict(&x0, &p, &[0.0; 3], 1.0, 0.0).0;
        for i in 0..crate::state::NX {
            assert!(
                (got[i] - expected[i]).abs() <= 1e-6,
                "{i}: {got:?} {expected:?}"
            );
        }
        assert_eq!(
            CommandDelay::new(0.0, 0.05, HOVER)
                .predict(&x0, &p, &[0.0; 3], 1.0, 0.0)
                .0,
            x0
        );
    }
}
