//! The embeddable controller: a `ControllerConfig`, steps by time, a user's own reference
//! (points, CSV, a type of their own) and obstacles replaced between steps. The tests that
//! fly the controller do so on every backend of the test matrix (`backend_tests!`).

#[macro_use]
mod common;

use quadmppi::backend::{create_backend, BackendChoice, RolloutBackend};
use quadmppi::config::ControllerConfig;
use quadmppi::controller::Controller;
use quadmppi::kernels::obstacles::obstacle_distance;
use quadmppi::presets::Preset;
use quadmppi::reference::{PathPoint, Reference, ReferenceSource, Shape};
use quadmppi::sim::{fly, Plant};
use quadmppi::state::State;

fn cpu() -> Box<dyn RolloutBackend> {
    create_backend(BackendChoice::Cpu).unwrap()
}

/// The circle preset's path as a user would give it: positions only, every `spacing` s.
fn circle_points(duration_s: f64, spacing: f64) -> Vec<PathPoint> {
    let cfg = Preset::Circle.scenario().reference;
    let n = (duration_s / spacing).round() as usize;
    (0..=n)
        .map(|i| {
            let t = i as f64 * spacing;
            let (p, _) = Shape::Circle.position_velocity(&cfg, t);
            PathPoint {
                t_s: t,
                position_m: [p.x, p.y, p.z],
                velocity_m_s: None,
                yaw_rad: None,
            }
        })
        .collect()
}

#[test]
fn samples_at_the_control_period_reproduce_the_shape_exactly_at_the_points() {
    let r = Reference::from_samples(&circle_points(5.0, 0.05), 0.05).unwrap();
    let g = Reference::generate(&Preset::Circle.scenario().reference, 5.0, 0.05);
    assert_eq!(r.len(), g.len());
    let last = r.len() - 1;
    for (i, (a, b)) in r.samples().iter().zip(g.samples()).enumerate() {
        assert!(
            (a.p - b.p).norm() < 1e-12,
            "sample {i}: {:?} vs {:?}",
            a.p,
            b.p
        );
        // Central differences of a circle: within 0.1 % of the analytic velocity inside,
        // one-sided ones at the two ends within 5 %.
        let tol = if i == 0 || i == last { 0.05 } else { 0.001 };
        let dv = (a.v - b.v).norm() / b.v.norm();
        assert!(dv < tol, "sample {i}: velocity off by {dv}");
        if i != 0 && i != last {
            assert!(a.q.dot(&b.q).abs() > 1.0 - 1e-6, "sample {i} attitude");
        }
    }
}

#[test]
fn bad_points_are_refused_naming_the_point_and_field() {
    let good = circle_points(2.0, 0.1);
    let err = |pts: &[PathPoint]| Reference::from_samples(pts, 0.05).unwrap_err().to_string();
    assert_eq!(err(&good[..1]), "a path needs at least two points (got 1)");
    let mut p = good.clone();
    p[3].position_m[1] = f64::NAN;
    assert_eq!(err(&p), "point 3, position_m: must be finite (got NaN)");
    let mut p = good.clone();
    (p[3].t_s, p[4].t_s) = (0.5, 0.4);
    assert_eq!(
        err(&p),
        "point 4, t_s: times must increase (got 0.4 after 0.5)"
    );
    let mut p = good.clone();
    p.truncate(3);
    p[2].t_s = 1.5;
    assert_eq!(
        err(&p),
        "point 2, t_s: a gap of 1.4 s after 0.1 s is over the 1 s allowed"
    );
    let mut p = good;
    p[0].velocity_m_s = Some([0.0, f64::INFINITY, 0.0]);
    assert_eq!(err(&p), "point 0, velocity_m_s: must be finite (got inf)");
    assert_eq!(
        Reference::from_samples(&circle_points(1.0, 0.1), 0.0)
            .unwrap_err()
            .to_string(),
        "the sample spacing dt must be a positive finite number (got 0)"
    );
}

#[test]
fn the_csv_loader_names_the_row_and_column_of_each_bad_input() {
    let err = |text: &str| {
        Reference::parse_csv(text, 0.05, "t.csv")
            .unwrap_err()
            .to_string()
    };
    let cases = [
        ("", "the file is empty: expected a header row t,x,y,z"),
        (
            "t,x,y\n0,0,0\n",
            "row 1: missing column z (the header needs t, x, y, z)",
        ),
        (
            "t,x,y,z,speed\n",
            "row 1, column 5: unknown column \"speed\" (expected some of t, x, y, z, vx, vy, vz, yaw)",
        ),
        ("t,x,y,z,x\n", "row 1, column x: appears twice"),
        (
            "t,x,y,z,vx,vz\n",
            "row 1: a velocity needs all of vx, vy, vz (missing vy)",
        ),
        ("t,x,y,z\n0,0,0,4\n", "a path needs at least two points (got 1)"),
        (
            "t,x,y,z\n0,0,0,4\n0.1,abc,0,4\n",
            "row 3, column x: \"abc\" is not a number",
        ),
        (
            "t,x,y,z\n0,0,0,4\n0.1,0,NaN,4\n",
            "row 3, column y: must be finite (got NaN)",
        ),
        ("t,x,y,z\n0,0,0,4\n0.1,0,,4\n", "row 3, column y: is empty"),
        (
            "t,x,y,z\n0,0,0,4\n0.1,0,0\n",
            "row 3: 3 fields, but the header has 4",
        ),
        (
            "t,x,y,z\n0,0,0,4\n0.2,0,0,4\n0.1,0,0,4\n",
            "row 4, column t: times must increase (got 0.1 after 0.2)",
        ),
        (
            "t,x,y,z\n0,0,0,4\n0.2,0,0,4\n\n2.5,0,0,4\n",
            "row 5, column t: a gap of 2.3 s after 0.2 s is over the 1 s allowed",
        ),
        (
            "t,x,y,z,yaw\n0,0,0,4,0\n0.1,0,0,4,inf\n",
            "row 3, column yaw: must be finite (got inf)",
        ),
    ];
    for (text, message) in cases {
        assert_eq!(err(text), message, "{text:?}");
    }
    let file = std::env::temp_dir().join(format!("quadmppi-api-{}.csv", std::process::id()));
    std::fs::write(&file, "t,x,y,z\n0,0,0,4\n0.1,abc,0,4\n").unwrap();
    let in_file = Reference::load_csv(&file, 0.05).unwrap_err().to_string();
    let _ = std::fs::remove_file(&file);
    assert_eq!(
        in_file,
        format!(
            "{}: row 3, column x: \"abc\" is not a number",
            file.display()
        )
    );
    let missing = Reference::load_csv(std::path::Path::new("/nonexistent/path.csv"), 0.05)
        .unwrap_err()
        .to_string();
    assert_eq!(
        missing,
        "/nonexistent/path.csv: No such file or directory (os error 2)"
    );
}

#[test]
fn a_csv_with_velocity_and_yaw_in_any_column_order_is_read() {
    let text = "yaw,t,z,y,x,vz,vy,vx\n0.5,0,4,0,0,0,0,1\n0.5,1,4,0,1,0,0,1\n";
    let r = Reference::parse_csv(text, 0.05, "line.csv").unwrap();
    assert_eq!(r.len(), 21);
    assert_eq!(r.name(), "line.csv");
    let mid = r.state_at(0.5);
    assert!((mid.p.x - 0.5).abs() < 1e-12 && (mid.v.x - 1.0).abs() < 1e-12);
    let yaw = 2.0 * mid.q.k.atan2(mid.q.w);
    assert!((yaw - 0.5).abs() < 1e-12, "yaw {yaw}");
    // Past the end it holds the last point.
    assert!((r.state_at(9.0).p.x - 1.0).abs() < 1e-12);
}

/// A user's own reference: a function of time, no samples at all.
struct Hover {
    at: nalgebra::Vector3<f64>,
}

impl ReferenceSource for Hover {
    fn state_at(&self, _t: f64) -> State {
        State::hover_at(self.at)
    }
}

#[test]
fn set_obstacles_validates_like_a_scenario_file_and_keeps_the_old_set_on_error() {
    let mut c = Controller::new(&Preset::Circle.scenario(), cpu()).unwrap();
    let ball = common::sphere([0.0, 0.0, 9.0], [0.0; 3], 0.5);
    c.set_obstacles(std::slice::from_ref(&ball), 0.0).unwrap();
    assert_eq!(c.obstacles().len(), 1);
    let e = c.set_obstacles(&vec![ball.clone(); 65], 0.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "obstacles holds at most 64 obstacles (got 65)"
    );
    let mut bad = ball.clone();
    bad.radius_m = -1.0;
    let e = c.set_obstacles(&[ball, bad], 0.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "obstacles[1].radius_m must be a positive finite number (got -1)"
    );
    assert_eq!(c.obstacles().len(), 1);
}

/// Flies the circle for 6 s in a user-owned loop; at 2 s a sphere appears on the path
/// 1.5 s ahead. Returns the least clearance (m, vehicle radius included) after that.
fn fly_past_a_sphere_that_appears(
    tell_the_controller: bool,
    backend: Box<dyn RolloutBackend>,
) -> f64 {
    let mut s = Preset::Circle.scenario();
    s.duration_s = 6.0;
    let dt = s.model.dt_s;
    let mut c = Controller::new(&s, backend).unwrap();
    let mut plant = Plant::new(s.model.clone(), c.reference().state_at(0.0));
    let (ahead, _) = Shape::Circle.position_velocity(&s.reference, 3.5);
    let sphere = common::sphere([ahead.x, ahead.y, ahead.z], [0.0; 3], 0.4);
    let mut least = f64::INFINITY;
    for i in 0..s.steps() {
        let t = i as f64 * dt;
        if i == 40 && tell_the_controller {
            c.set_obstacles(std::slice::from_ref(&sphere), t).unwrap();
        }
        let out = c.step(&plant.state, t).unwrap();
        plant.step(out.control);
        if i >= 40 {
            let p = plant.state.p;
            let d = obstacle_distance([p.x as f32, p.y as f32, p.z as f32], 0.0, &sphere.at(0.0))
                as f64
                - s.cost.vehicle_radius_m;
            least = least.min(d);
        }
    }
    least
}

#[test]
fn a_state_whose_quaternion_is_far_from_unit_norm_is_refused_and_a_near_one_normalised() {
    let config = ControllerConfig {
        mppi: quadmppi::config::MppiConfig {
            samples: 64,
            ..Default::default()
        },
        ..Default::default()
    };
    let reference = || Reference::generate(&Default::default(), 3.0, config.model.dt_s);
    let mut c = Controller::from_config(&config, reference(), cpu()).unwrap();
    let start = c.reference().state_at(0.0);
    let mut zero = start;
    zero.q = quadmppi::nalgebra::Quaternion::new(0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        c.step(&zero, 0.0).unwrap_err().to_string(),
        "state.q: quaternion norm 0 is not near 1 (allowed 0.9–1.1)"
    );
    let mut doubled = start;
    doubled.q *= 2.0;
    assert_eq!(
        c.step(&doubled, 0.0).unwrap_err().to_string(),
        "state.q: quaternion norm 2 is not near 1 (allowed 0.9–1.1)"
    );
    assert_eq!(c.iteration(), 0, "no refused state took a step");
    // A quaternion 5 % long flies as the unit one does.
    let mut long = start;
    long.q *= 1.05;
    let mut unit = Controller::from_config(&config, reference(), cpu()).unwrap();
    let (a, b) = (c.step(&long, 0.0).unwrap(), unit.step(&start, 0.0).unwrap());
    for (x, y) in a.control.iter().zip(&b.control) {
        assert!((x - y).abs() < 1e-5, "{:?} vs {:?}", a.control, b.control);
    }
    // A fleet refuses it the same way, naming the vehicle.
    let scenario = quadmppi::config::Scenario {
        mppi: config.mppi.clone(),
        ..Preset::Circle.scenario()
    };
    let mut fleet =
        quadmppi::fleet::Fleet::from_scenarios(&[scenario.clone(), scenario], cpu()).unwrap();
    let states = [fleet.reference(0).state_at(0.0), zero];
    let mut out = [quadmppi::controller::StepOutput {
        control: [0.0; 4],
        pid_thrust: 0.0,
        stats: Default::default(),
    }; 2];
    assert_eq!(
        fleet.step(&states, 0.0, &mut out).unwrap_err().to_string(),
        "vehicle 1: state.q: quaternion norm 0 is not near 1 (allowed 0.9–1.1)"
    );
}

#[test]
fn a_generated_reference_goes_on_past_its_duration_and_nalgebra_comes_with_the_crate() {
    use quadmppi::nalgebra::Vector3;
    let cfg = Preset::Circle.scenario().reference;
    let short = Reference::generate(&cfg, 3.0, 0.05);
    // Past its 3 s the circle goes on: at 4 s it is where the shape is, not parked.
    let (p, v) = Shape::Circle.position_velocity(&cfg, 4.0);
    let s = short.state_at(4.0);
    assert!(
        (s.p - p).norm() < 1e-12 && (s.v - v).norm() < 1e-12,
        "{s:?}"
    );
    let parked: Vector3<f64> = short.state_at(3.0).p;
    assert!((s.p - parked).norm() > 1.0, "{:?} vs {parked:?}", s.p);
    let hover = State::hover_at(Vector3::new(1.0, 2.0, 3.0));
    assert_eq!(hover.p, Vector3::new(1.0, 2.0, 3.0));
}

#[test]
fn csv_headers_may_carry_units_and_other_spellings() {
    // Milliseconds, millimetres, degrees: converted to s, m, rad.
    let text = "Time [ms],x_mm,y (mm),Z_M,psi_deg\n0,0,0,4,90\n1000,1000,0,4,90\n";
    let r = Reference::parse_csv(text, 0.05, "mm.csv").unwrap();
    assert_eq!(r.len(), 21);
    let mid = r.state_at(0.5);
    assert!(
        (mid.p.x - 0.5).abs() < 1e-12 && (mid.p.z - 4.0).abs() < 1e-12,
        "{mid:?}"
    );
    let yaw = 2.0 * mid.q.k.atan2(mid.q.w);
    assert!(
        (yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
        "yaw {yaw}"
    );
    let same = Reference::parse_csv(
        "t_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,yaw_rad\n0,0,0,4,1,0,0,0\n1,1,0,4,1,0,0,0\n",
        0.05,
        "si.csv",
    )
    .unwrap();
    assert!((same.state_at(0.5).p.x - 0.5).abs() < 1e-12);
    let err = |text: &str| {
        Reference::parse_csv(text, 0.05, "u.csv")
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        err("t_min,x,y,z\n"),
        "row 1, column t_min: unknown unit \"min\" for t (expected s, ms)"
    );
    assert_eq!(
        err("t,x,y,z,yaw_grad\n"),
        "row 1, column yaw_grad: unknown unit \"grad\" for yaw (expected rad, deg)"
    );
    assert_eq!(
        err("t,time_s,x,y,z\n"),
        "row 1, column time_s: appears twice (as t too)"
    );
    // A bad value is named by the column as the header spells it.
    assert_eq!(
        err("t_s,x_m,y_m,z_m\n0,0,0,4\n0.1,0,up,4\n"),
        "row 3, column y_m: \"up\" is not a number"
    );
    assert_eq!(
        err("t_ms,x,y,z\n0,0,0,4\n2000,0,0,4\n"),
        "row 3, column t_ms: a gap of 2 s after 0 s is over the 1 s allowed"
    );
}

#[test]
fn a_closed_csv_path_knows_its_loop_and_a_late_one_can_start_at_zero() {
    let mut text = String::from("t,x,y,z\n");
    for i in 0..=150 {
        let t = 10.0 + i as f64 * 0.1;
        let a = std::f64::consts::TAU * (t - 10.0) / 5.0;
        text += &format!("{t},{},{},4\n", 2.0 * a.cos(), 2.0 * a.sin());
    }
    let r = Reference::parse_csv(&text, 0.05, "c.csv").unwrap();
    assert!((r.start_s() - 10.0).abs() < 1e-12);
    // Three loops of 5 s in the file: one loop is 5 s.
    let period = r.loop_period_s().unwrap();
    assert!((period - 5.0).abs() < 1e-9, "{period}");
    let first = r.state_at(10.0).p;
    let moved = r.clone().starting_at(0.0);
    assert_eq!(moved.state_at(0.0).p, first);
    assert!((moved.end_s() - 15.0).abs() < 1e-9);
    let line = Reference::parse_csv("t,x,y,z\n0,0,0,4\n1,1,0,4\n2,2,0,4\n", 0.05, "l.csv").unwrap();
    assert_eq!(line.loop_period_s(), None);
}

backend_tests! {
    fn a_circle_given_as_samples_flies_like_the_built_in_circle(make) {
        let Some(first) = make() else { return };
        let mut s = Preset::Circle.scenario();
        s.duration_s = 20.0;
        let mut builtin = Controller::new(&s, first).unwrap();
        let a = fly(&s, &mut builtin, |_| {}).unwrap();
        // Points every 0.1 s (twice the control period), past the end for the last horizon.
        let r = Reference::from_samples(&circle_points(22.0, 0.1), s.model.dt_s).unwrap();
        let mut user = Controller::new(&s, make().unwrap()).unwrap();
        user.set_reference(r);
        let b = fly(&s, &mut user, |_| {}).unwrap();
        let rel = (b.rms_position_error_m - a.rms_position_error_m).abs() / a.rms_position_error_m;
        println!(
            "built-in circle RMS {:.4} m, from samples {:.4} m ({:.2} %)",
            a.rms_position_error_m,
            b.rms_position_error_m,
            rel * 100.0
        );
        assert_eq!(b.trajectory, "samples");
        assert!(!b.diverged);
        assert!(rel < 0.05, "RMS differs by {:.2} %", rel * 100.0);
    }

    fn a_user_reference_type_and_a_shorter_control_period_fly(make) {
        let Some(b) = make() else { return };
        let mut config = ControllerConfig::default();
        config.model.dt_s = 0.025;
        config.mppi.samples = 128;
        config.mppi.horizon = 40;
        let target = nalgebra::Vector3::new(1.0, -1.0, 3.0);
        let mut c = Controller::from_config(&config, Hover { at: target }, b).unwrap();
        let mut plant = Plant::new(config.model.clone(), State::hover_at(target));
        plant.state.p.z -= 0.5;
        for i in 0..200 {
            let out = c.step(&plant.state, i as f64 * 0.025).unwrap();
            plant.step(out.control);
        }
        let err = (plant.state.p - target).norm();
        assert!(err < 0.15, "5 s after a 0.5 m drop: error {err} m");

        let mut bad = ControllerConfig::default();
        bad.model.dt_s = 0.2;
        let e = Controller::from_config(&bad, Hover { at: target }, cpu())
            .err()
            .unwrap();
        assert_eq!(
            e.to_string(),
            "model.dt_s must be at most model.rate_time_constant_s = 0.1 s, or one RK4 step overshoots the body-rate response (got 0.2; model.rate_response = \"exact\" integrates it at any step)"
        );
        // Integrated exactly, the rates take any step.
        bad.model.rate_response = quadmppi::config::RateResponse::Exact;
        assert!(Controller::from_config(&bad, Hover { at: target }, cpu()).is_ok());
        assert_eq!(
            c.step(&plant.state, f64::NAN).unwrap_err().to_string(),
            "the step time must be finite (got NaN)"
        );
    }

    fn a_sphere_moved_into_the_path_between_steps_is_avoided(make) {
        let (Some(b1), Some(b2)) = (make(), make()) else { return };
        let blind = fly_past_a_sphere_that_appears(false, b1);
        let told = fly_past_a_sphere_that_appears(true, b2);
        println!("least clearance: {blind:.3} m not told, {told:.3} m told");
        assert!(
            blind < 0.0,
            "the sphere must be in the way: clearance {blind}"
        );
        assert!(told > 0.0, "collided after set_obstacles: clearance {told}");
    }
}

#[test]
fn a_snapshot_replays_the_rollouts_under_the_observed_disturbance() {
    let mut scenario = Preset::PreciseCircle.scenario();
    scenario.mppi.samples = 256;
    scenario.observer.enabled = true;
    scenario.disturbance.mass_error = 0.2;
    scenario.disturbance.wind_m_s = 3.0;
    let mut c = Controller::new(&scenario, cpu()).unwrap();
    let truth = quadmppi::disturbance::plant_model(&scenario.model, &scenario.disturbance);
    let mut plant = Plant::new(truth, c.reference().state_at(0.0));
    let wind = quadmppi::nalgebra::Vector3::new(3.0, 0.0, 0.0);
    c.record_batches(true);
    let mut last = None;
    for k in 0..40 {
        let out = c.step(&plant.state, k as f64 * c.dt_s()).unwrap();
        plant.step_in_wind(out.control, &wind);
        last = Some(out.stats);
    }
    let stats = last.unwrap();
    let a = stats.disturbance_m_s2;
    assert!(a.iter().map(|x| x * x).sum::<f32>().sqrt() > 0.05, "{a:?}");
    assert_eq!(c.disturbance_estimate(), a);
    assert!(c.thrust_efficiency() < 0.9, "{}", c.thrust_efficiency());
    // The best replayed rollout is the backend's cheapest: the replay adds the same
    // disturbance as the batch did.
    let snap = c.snapshot(3).unwrap().unwrap();
    let best = snap.best[0].cost;
    assert!(
        (best - stats.min_cost).abs() <= 1e-5 * stats.min_cost.abs(),
        "replayed {best}, backend {}",
        stats.min_cost
    );
}

#[test]
fn a_step_time_that_does_not_advance_is_refused_naming_both_times() {
    let scenario = Preset::PreciseCircle.scenario();
    let mut c = Controller::new(&scenario, cpu()).unwrap();
    let state = c.reference().state_at(0.0);
    c.step(&state, 0.05).unwrap();
    let iteration = c.iteration();
    for (t, message) in [
        (
            0.0,
            "the step time must advance: t = 0 s after the last step's t = 0.05 s",
        ),
        (
            0.05,
            "the step time must advance: t = 0.05 s after the last step's t = 0.05 s",
        ),
    ] {
        let e = c.step(&state, t).unwrap_err();
        assert_eq!(e.to_string(), message);
        assert_eq!(c.iteration(), iteration, "a refused step changes nothing");
    }
    // A refused time is not remembered: the next period steps on.
    c.step(&state, 0.1).unwrap();
    assert_eq!(c.iteration(), iteration + 1);
}
