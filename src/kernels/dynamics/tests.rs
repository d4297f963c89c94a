//! The dynamics' tests: hover and free fall, the state and control limits, the exact body
//! rates, the motor lag and the body drag.

use super::*;
use crate::config::ModelConfig;
use crate::state::{StateF32, P};

fn params() -> DynamicsParams {
    ModelConfig::default().to_kernel()
}

fn hover_state() -> StateF32 {
    let mut x = [0.0f32; NX];
    x[P + 2] = 4.0;
    x[Q] = 1.0;
    x
}

#[test]
fn hover_is_an_equilibrium() {
    let p = params();
    let u = [p.mass * p.gravity, 0.0, 0.0, 0.0];
    let mut x = hover_state();
    for _ in 0..200 {
        x = rk4_step(&x, &clip_control(&u, 0.0, &p), &p);
    }
    let d = dynamics(&x, &u, &p);
    assert!(
        d.iter().all(|v| v.abs() < 1e-5),
        "derivative at hover: {d:?}"
    );
    assert!(
        (x[P + 2] - 4.0).abs() < 1e-4,
        "altitude drifted to {}",
        x[P + 2]
    );
}

#[test]
fn free_fall_matches_gravity() {
    // Least thrust and zero drag: the drop over 1 s is (g − F_min/m)/2 exactly for RK4.
    let mut p = params();
    p.linear_drag = 0.0;
    let u = clip_control(&[0.0, 0.0, 0.0, 0.0], 0.0, &p);
    assert_eq!(u[0], p.thrust_min);
    let mut x = hover_state();
    for _ in 0..20 {
        x = rk4_step(&x, &u, &p);
    }
    let a = p.gravity - p.thrust_min / p.mass;
    let expected_z = 4.0 - 0.5 * a * 1.0;
    assert!(
        (x[P + 2] - expected_z).abs() < 1e-4,
        "z = {}, expected {expected_z}",
        x[P + 2]
    );
    assert!(
        (x[V + 2] + a).abs() < 1e-4,
        "vz = {}, expected {}",
        x[V + 2],
        -a
    );
}

#[test]
fn quaternion_stays_unit() {
    let p = params();
    let mut x = hover_state();
    for i in 0..400 {
        let t = i as f32 * 0.05;
        let u = [12.0, 4.0 * t.sin(), -3.0 * (1.3 * t).cos(), 5.0];
        x = rk4_step(&x, &clip_control(&u, 0.0, &p), &p);
        let n =
            (x[Q] * x[Q] + x[Q + 1] * x[Q + 1] + x[Q + 2] * x[Q + 2] + x[Q + 3] * x[Q + 3]).sqrt();
        assert!((n - 1.0).abs() < 1e-6, "step {i}: |q| = {n}");
    }
}

#[test]
fn speed_and_rate_norms_are_clipped() {
    let p = params();
    let mut x = hover_state();
    x[V] = 40.0;
    x[V + 1] = 30.0;
    x[W] = 9.0;
    x[W + 2] = 9.0;
    project_state(&mut x, &p);
    let speed = (x[V] * x[V] + x[V + 1] * x[V + 1]).sqrt();
    let rate = (x[W] * x[W] + x[W + 2] * x[W + 2]).sqrt();
    assert!((speed - 30.0).abs() < 1e-4, "speed {speed}");
    assert!((rate - 8.0).abs() < 1e-5, "rate {rate}");
    assert!((x[V] / x[V + 1] - 4.0 / 3.0).abs() < 1e-6, "direction kept");
}

#[test]
fn controls_are_clipped_to_the_limits() {
    let p = params();
    assert_eq!(
        clip_control(&[25.0, 7.0, -9.0, 1.0], 0.0, &p),
        [19.0, 5.0, -5.0, 1.0]
    );
    assert_eq!(clip_control(&[0.0, 0.0, 0.0, 0.0], 0.0, &p)[0], 0.3);
}

#[test]
fn exact_rates_follow_the_first_order_response_at_any_step() {
    // τ = 5 ms stepped at 20 ms: RK4 overshoots and grows, the exact step lands on
    // ω_d + (ω₀ − ω_d)·e^(−h/τ).
    let mut p = params();
    p.rate_time_constant = 0.005;
    p.rate_damping = 0.0;
    let exact = p.with_step(0.02);
    assert_eq!(exact.rate_decay_half, 0.0, "RK4 parameters stay RK4");
    let exact = DynamicsParams {
        rate_decay_half: 1.0,
        ..p
    }
    .with_step(0.02);
    assert!((exact.rate_decay_half - (-2.0f32).exp()).abs() < 1e-7);
    let mut x = hover_state();
    x[W] = 2.0;
    let u = [p.mass * p.gravity, -1.0, 0.5, 0.0];
    let y = rk4_step(&x, &u, &exact);
    let expected = -1.0 + 3.0 * (-4.0f32).exp();
    assert!((y[W] - expected).abs() < 1e-6, "{} vs {expected}", y[W]);
    assert!((y[W + 1] - 0.5 * (1.0 - (-4.0f32).exp())).abs() < 1e-6);
    let rk4 = rk4_step(&x, &u, &DynamicsParams { dt: 0.02, ..p });
    assert!(rk4[W].abs() > 2.0, "RK4 at 4τ overshoots: {}", rk4[W]);
    // Well inside τ the two integrate the same flight to RK4's accuracy.
    let mut slow = params();
    slow.dt = 0.005;
    let fine = DynamicsParams {
        rate_decay_half: 1.0,
        ..slow
    }
    .with_step(0.005);
    let (mut a, mut b) = (hover_state(), hover_state());
    for i in 0..200 {
        let t = i as f32 * 0.005;
        let u = [12.0, 2.0 * t.sin(), -1.5 * (1.3 * t).cos(), 1.0];
        a = rk4_step(&a, &u, &slow);
        b = rk4_step(&b, &u, &fine);
    }
    for i in 0..NX {
        assert!(
            (a[i] - b[i]).abs() < 2e-4,
            "component {i}: {} vs {}",
            a[i],
            b[i]
        );
    }
}

#[test]
fn a_lagging_thrust_climbs_as_its_first_order_response() {
    // From hover at half the hover thrust, commanded m·g: the climb rate after one
    // step is ∫ (F(s)/m − g) ds with F(s) = mg + (F₀ − mg)·e^(−s/τ), exactly
    // −(mg − F₀)/m · τ·(1 − e^(−h/τ)); RK4 on the staged thrusts is Simpson's rule on
    // that exponential, 0.25 % off at h = 1.7 τ.
    let mut p = params();
    p.linear_drag = 0.0;
    let tau = 0.03;
    p.thrust_time_constant = tau as f32;
    p.thrust_decay_half = thrust_decay_half(tau, p.dt as f64);
    let hover = p.mass * p.gravity;
    let u = [hover, 0.0, 0.0, 0.0];
    let stages = lagged_controls(&u, 0.5 * hover, p.thrust_decay_half);
    let decay = (-(p.dt as f64) / tau).exp() as f32;
    assert_eq!(stages[0][0], 0.5 * hover);
    assert!((stages[2][0] - (hover - 0.5 * hover * decay)).abs() < 1e-5);
    let y = rk4_staged(
        &hover_state(),
        [&stages[0], &stages[1], &stages[2]],
        None,
        &p,
    );
    let expected = -(0.5 * p.gravity as f64) * tau * (1.0 - decay as f64);
    assert!(
        (y[V + 2] as f64 - expected).abs() < 4e-3 * expected.abs(),
        "vz {} vs {expected}",
        y[V + 2]
    );
    // Without the lag the thrust balances gravity at once and nothing moves.
    assert_eq!(rk4_step(&hover_state(), &u, &p)[V + 2], 0.0);
    // The same control three times is `rk4_step` bit for bit.
    let mut x = hover_state();
    x[V] = 1.0;
    x[W + 1] = 0.4;
    let v = [13.0, 0.3, -0.2, 0.1];
    assert_eq!(
        rk4_staged(&x, [&v, &v, &v], None, &params()),
        rk4_step(&x, &v, &params())
    );
}

#[test]
fn body_drag_acts_along_the_body_axes() {
    let mut p = params();
    p.linear_drag = 0.0;
    p.body_drag_z = 0.4;
    // Rolled 90° about x: the body z axis points along world −y, body x along world x.
    let mut x = hover_state();
    let c = core::f32::consts::FRAC_1_SQRT_2;
    (x[Q], x[Q + 1]) = (c, c);
    let u = [0.0, 0.0, 0.0, 0.0];
    let free = |x: &[f32; NX]| {
        dynamics(
            x,
            &u,
            &DynamicsParams {
                body_drag_z: 0.0,
                ..p
            },
        )
    };
    x[V + 1] = -1.5;
    let d = dynamics(&x, &u, &p);
    let f = free(&x);
    assert!((d[V + 1] - f[V + 1] - 0.4 / p.mass * 1.5).abs() < 1e-6);
    assert!((d[V] - f[V]).abs() < 1e-6 && (d[V + 2] - f[V + 2]).abs() < 1e-6);
    // Moving along body x, which has no drag of its own: no drag at all.
    x[V + 1] = 0.0;
    x[V] = 2.0;
    let d = dynamics(&x, &u, &p);
    assert!((0..NX).all(|i| (d[i] - free(&x)[i]).abs() < 1e-6), "{d:?}");
}

#[test]
fn thrust_rate_limit_bounds_the_change_per_step() {
    let mut p = params();
    p.max_thrust_rate = 50.0;
    // 50 N/s over 0.05 s allows 2.5 N per step.
    assert_eq!(clip_control(&[19.0, 0.0, 0.0, 0.0], 10.0, &p)[0], 12.5);
    assert_eq!(clip_control(&[1.0, 0.0, 0.0, 0.0], 10.0, &p)[0], 7.5);
    assert_eq!(clip_control(&[11.0, 0.0, 0.0, 0.0], 10.0, &p)[0], 11.0);
}
