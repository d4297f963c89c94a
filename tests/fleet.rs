//! Fleets: B vehicles over one backend. Vehicle b of a fleet flies as it would alone (bit
//! for bit on the CPU), whatever the others do; bad input names the vehicle.

#[macro_use]
mod common;

use quadmppi::backend::cpu::{CpuBackend, CpuPath};
use quadmppi::backend::RolloutBackend;
use quadmppi::config::Scenario;
use quadmppi::controller::Controller;
use quadmppi::fleet::Fleet;
use quadmppi::harness::fleet::{fleet_scenarios, fleet_scenarios_from, fly_fleet};
use quadmppi::harness::sim::{fly, FlightSummary};
use quadmppi::presets::Preset;
use quadmppi::reference::Shape;

/// A summary without its wall times, which are all that may differ between runs.
fn flown(s: &FlightSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).expect("summary serialises");
    for key in ["ms_per_step_median", "ms_per_step_p99", "wall_time_s"] {
        v.as_object_mut().expect("an object").remove(key);
    }
    v
}

/// Three vehicles on three shapes side by side, one of them shorter, at a small K.
fn mixed_fleet(preset: Preset, samples: usize) -> Vec<Scenario> {
    let mut base = preset.scenario();
    base.duration_s = 6.0;
    base.mppi.samples = samples;
    let mut s = fleet_scenarios(
        &base,
        3,
        12.0,
        &[Shape::Circle, Shape::Figure8, Shape::TiltedCircle],
    );
    s[2].duration_s = 4.0;
    s
}

fn lanes() -> Box<dyn RolloutBackend> {
    Box::new(CpuBackend::with_path(CpuPath::Lanes, 2))
}

/// Asserts vehicle b's flight in `flights` is, but for wall times, the flight of
/// `scenarios[b]` flown alone on the CPU lanes; `what` names the case.
fn assert_each_vehicle_flies_as_alone(
    scenarios: &[Scenario],
    flights: &[FlightSummary],
    what: &str,
) {
    for (b, s) in scenarios.iter().enumerate() {
        let mut alone = Controller::new(s, lanes()).expect("controller");
        let solo = fly(s, &mut alone, |_| {}).expect("flies");
        assert_eq!(
            flown(&flights[b]),
            flown(&solo),
            "{what}: vehicle {b} of the fleet differs from its solo flight"
        );
    }
}

#[test]
fn each_vehicle_of_a_cpu_fleet_flies_bit_for_bit_as_it_would_alone() {
    for (preset, samples) in [(Preset::Circle, 500), (Preset::PreciseCircle, 300)] {
        let scenarios = mixed_fleet(preset, samples);
        let mut fleet = Fleet::from_scenarios(&scenarios, lanes()).expect("fleet");
        let together = fly_fleet(&scenarios, &mut fleet, |_, _| {}).expect("fleet flies");
        assert_eq!(together.vehicles, 3);
        assert_eq!(
            together.steps, 120,
            "the longest flight sets the fleet's steps"
        );
        assert_each_vehicle_flies_as_alone(&scenarios, &together.flights, preset.name());
        assert_eq!(together.flights[2].steps, 80);
        // Different references, offsets and phases really are different flights.
        assert_ne!(
            together.flights[0].rms_position_error_m,
            together.flights[1].rms_position_error_m
        );
        assert_eq!(together.flights[1].trajectory, "figure8");
    }
}

#[test]
fn the_scalar_twins_fly_a_fleet_as_they_fly_alone() {
    let scenarios = mixed_fleet(Preset::Circle, 64);
    let scalar = || Box::new(CpuBackend::with_path(CpuPath::Scalar, 1)) as Box<dyn RolloutBackend>;
    let mut fleet = Fleet::from_scenarios(&scenarios, scalar()).expect("fleet");
    let together = fly_fleet(&scenarios, &mut fleet, |_, _| {}).expect("fleet flies");
    for (b, s) in scenarios.iter().enumerate() {
        let solo = fly(s, &mut Controller::new(s, scalar()).unwrap(), |_| {}).unwrap();
        assert_eq!(flown(&together.flights[b]), flown(&solo), "vehicle {b}");
    }
}

#[test]
fn the_one_by_one_baseline_computes_the_same_flights() {
    let scenarios = mixed_fleet(Preset::Circle, 500);
    let mut batched = Fleet::from_scenarios(&scenarios, lanes()).unwrap();
    let a = fly_fleet(&scenarios, &mut batched, |_, _| {}).unwrap();
    let mut separate = Fleet::from_scenarios(&scenarios, lanes()).unwrap();
    separate.set_batched(false);
    let b = fly_fleet(&scenarios, &mut separate, |_, _| {}).unwrap();
    assert!(a.batched && !b.batched);
    for v in 0..3 {
        assert_eq!(flown(&a.flights[v]), flown(&b.flights[v]), "vehicle {v}");
    }
}

backend_tests! {
    fn a_fleet_on_different_references_tracks_each_of_them(make) {
        let Some(backend) = make() else { return };
        // One preset's settings for every vehicle, which suit the circles (a figure-8 needs
        // its own preset's); the references differ in shape, offset and phase.
        let mut base = Preset::Circle.scenario();
        base.duration_s = 6.0;
        let mut scenarios = fleet_scenarios(&base, 3, 12.0, &[Shape::Circle, Shape::TiltedCircle]);
        scenarios[2].duration_s = 4.0;
        let mut fleet = Fleet::from_scenarios(&scenarios, backend).expect("fleet");
        let mut seen = [0usize; 3];
        let s = fly_fleet(&scenarios, &mut fleet, |b, r| {
            seen[b] += 1;
            assert!(r.position_error_m.is_finite());
        })
        .expect("fleet flies");
        assert_eq!(seen, [120, 120, 80], "each vehicle is observed once per plant step");
        assert_eq!(s.diverged, 0);
        // The faithful circle's first seconds, started mid-path: 0.42, 0.43 and 0.42 m
        // RMS measured (max 0.73 m) on every backend, the start transient included.
        for (b, f) in s.flights.iter().enumerate() {
            eprintln!("vehicle {b} ({}): RMS {:.4} m, max {:.4} m", f.trajectory, f.rms_position_error_m, f.max_position_error_m);
        }
        for (b, f) in s.flights.iter().enumerate() {
            assert!(
                f.rms_position_error_m < 0.5 && f.max_position_error_m < 0.9,
                "vehicle {b} ({}): RMS {:.3} m",
                f.trajectory,
                f.rms_position_error_m
            );
        }
        assert!(s.sample_steps_per_s > 0.0 && s.ms_per_step_median > 0.0);
    }
}

#[test]
fn fleet_scenarios_spread_vehicles_on_a_grid_and_along_the_loop() {
    let base = Preset::Circle.scenario();
    let s = fleet_scenarios(&base, 4, 10.0, &[]);
    let offsets: Vec<[f64; 2]> = s.iter().map(|s| s.reference.offset_m).collect();
    assert_eq!(
        offsets,
        vec![[-5.0, -5.0], [5.0, -5.0], [-5.0, 5.0], [5.0, 5.0]]
    );
    let phases: Vec<f64> = s.iter().map(|s| s.reference.phase_s).collect();
    assert_eq!(phases, vec![0.0, 1.25, 2.5, 3.75]);
    let seeds: Vec<u64> = s.iter().map(|s| s.mppi.seed).collect();
    assert_eq!(seeds, vec![0, 1, 2, 3]);
    assert_eq!(s[3].name, "circle#3");
    // The vehicle starts where its shifted path is at its phase.
    let r = quadmppi::reference::Reference::generate(&s[1].reference, 1.0, 0.05);
    use quadmppi::reference::ReferenceSource;
    let p = r.state_at(0.0).p;
    let (q, _) = Shape::Circle.position_velocity(&base.reference, 1.25);
    assert!((p.x - (q.x + 5.0)).abs() < 1e-12 && (p.y - (q.y - 5.0)).abs() < 1e-12);
}

#[test]
fn a_fleet_refuses_vehicles_that_do_not_share_the_model_k_or_n() {
    let mut s = fleet_scenarios(&Preset::Circle.scenario(), 3, 10.0, &[]);
    s[2].mppi.samples = 256;
    let e = Fleet::from_scenarios(&s, lanes()).err().expect("refused");
    assert_eq!(
        e.to_string(),
        "vehicle 2: its model, mppi.samples or mppi.horizon differ from vehicle 0's; a fleet's vehicles step in lockstep and share them"
    );
    let mut s = fleet_scenarios(&Preset::Circle.scenario(), 2, 10.0, &[]);
    s[1].model.dt_s = 0.02;
    let e = Fleet::from_scenarios(&s, lanes()).err().expect("refused");
    assert_eq!(e.vehicle, Some(1));
    let e = Fleet::from_scenarios(&[], lanes()).err().expect("refused");
    assert_eq!(e.to_string(), "a fleet needs at least one vehicle");
}

#[test]
fn a_bad_state_names_its_vehicle_and_no_vehicle_steps() {
    let s = fleet_scenarios(&Preset::Circle.scenario(), 3, 10.0, &[]);
    let mut fleet = Fleet::from_scenarios(&s, lanes()).unwrap();
    let mut states: Vec<_> = (0..3).map(|b| fleet.reference(b).state_at(0.0)).collect();
    states[1].v.x = f64::NAN;
    let idle = quadmppi::controller::StepOutput {
        control: [0.0; 4],
        pid_thrust: 0.0,
        stats: Default::default(),
    };
    let mut out = vec![idle; 3];
    let e = fleet.step(&states, 0.0, &mut out).unwrap_err();
    assert_eq!(e.vehicle, Some(1));
    assert!(
        e.to_string()
            .starts_with("vehicle 1: the measured state is not finite"),
        "{e}"
    );
    assert_eq!(out[0].control, [0.0; 4], "no vehicle stepped");
    let e = fleet.step(&states[..2], 0.0, &mut out).unwrap_err();
    assert_eq!(
        e.to_string(),
        "a fleet of 3 vehicles needs 3 states and 3 outputs (got 2 and 3)"
    );
    // An inactive vehicle's state is not read.
    fleet.set_active(1, false);
    fleet
        .step(&states, 0.0, &mut out)
        .expect("vehicle 1 sits out");
    assert!(out[0].control[0] > 0.0 && out[1].control == [0.0; 4]);
}

#[test]
fn obstacles_must_be_as_many_on_every_vehicle() {
    let s = fleet_scenarios(&Preset::Circle.scenario(), 2, 10.0, &[]);
    let mut fleet = Fleet::from_scenarios(&s, lanes()).unwrap();
    let post: quadmppi::config::ObstacleConfig = toml::from_str(
        "kind = \"cylinder\"\nposition_m = [4.0, 0.0, 0.0]\nradius_m = 0.3\nheight_m = 8.0",
    )
    .unwrap();
    let e = fleet
        .set_obstacles(0, std::slice::from_ref(&post), 0.0)
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "vehicle 0: its 1 obstacles differ in number from the other vehicles' 0; a fleet's vehicles have as many each"
    );
    let mut with = s.clone();
    with[0].obstacles = vec![post];
    let e = Fleet::from_scenarios(&with, lanes()).err().unwrap();
    assert_eq!(
        e.to_string(),
        "vehicle 1: its 0 obstacles differ in number from vehicle 0's 1; a fleet's vehicles have as many each"
    );
}

/// A fleet of the precise circle's and the precise figure-8's vehicles side by side, each
/// shape with its own preset's settings, at a small K.
fn two_preset_fleet(vehicles: usize, duration_s: f64, samples: usize) -> Vec<Scenario> {
    let bases: Vec<Scenario> = [Shape::Circle, Shape::Figure8]
        .map(|shape| {
            let mut s = Preset::PreciseCircle
                .over(shape)
                .expect("a preset flies it")
                .scenario();
            s.duration_s = duration_s;
            s.mppi.samples = samples;
            s
        })
        .to_vec();
    fleet_scenarios_from(&bases, vehicles, 12.0)
}

#[test]
fn presets_over_a_shape_keep_their_kind() {
    assert_eq!(
        Preset::PreciseCircle.over(Shape::Figure8),
        Some(Preset::PreciseFigure8)
    );
    assert_eq!(Preset::Circle.over(Shape::Figure8), Some(Preset::Figure8));
    assert_eq!(
        Preset::PreciseFigure8.over(Shape::TiltedCircle),
        Some(Preset::PreciseTiltedCircle)
    );
    assert_eq!(
        Preset::TiltedCircle.over(Shape::Circle),
        Some(Preset::Circle)
    );
    assert_eq!(Preset::PreciseCircle.over(Shape::Line), None);
}

#[test]
fn vehicles_with_their_own_presets_settings_fly_as_they_would_alone() {
    // Two settings groups, run as two jobs per step; each vehicle still flies bit for bit
    // as it would alone, on its own preset's cost and noise.
    let scenarios = two_preset_fleet(3, 2.0, 128);
    assert_eq!(scenarios[1].name, "precise-figure8#1");
    assert_ne!(scenarios[0].mppi.noise_sigma, scenarios[1].mppi.noise_sigma);
    for batched in [true, false] {
        let mut fleet = Fleet::from_scenarios(&scenarios, lanes()).expect("fleet");
        fleet.set_batched(batched);
        assert_eq!(fleet.group_count(), 2);
        assert_eq!(
            (0..3).map(|b| fleet.group(b)).collect::<Vec<_>>(),
            [0, 1, 0]
        );
        let together = fly_fleet(&scenarios, &mut fleet, |_, _| {}).expect("fleet flies");
        assert_eq!(together.settings_groups, 2);
        assert_each_vehicle_flies_as_alone(
            &scenarios,
            &together.flights,
            &format!("batched {batched}"),
        );
    }
}

backend_tests! {
    fn a_fleet_of_two_presets_tracks_each_with_its_own_settings(make) {
        let Some(backend) = make() else { return };
        // Two jobs per step on every backend (two GPU submissions), each group's settings
        // its own.
        let scenarios = two_preset_fleet(3, 5.0, 512);
        let mut fleet = Fleet::from_scenarios(&scenarios, backend).expect("fleet");
        let s = fly_fleet(&scenarios, &mut fleet, |_, _| {}).expect("fleet flies");
        assert_eq!(s.settings_groups, 2);
        // The first loop, its start transient included: 0.52-0.56 m RMS, 1.21-1.37 m max
        // measured on every backend.
        for (b, f) in s.flights.iter().enumerate() {
            assert!(
                f.rms_position_error_m < 0.7 && f.max_position_error_m < 1.6,
                "vehicle {b} ({}): RMS {:.3} m, max {:.3} m",
                f.scenario,
                f.rms_position_error_m,
                f.max_position_error_m
            );
        }
    }
}

#[test]
fn fleet_scenarios_shift_each_vehicles_obstacles_with_its_path() {
    let base = quadmppi::harness::scenario_file::load(std::path::Path::new(
        "scenarios/obstacles-forest.toml",
    ))
    .expect("the forest loads");
    let s = fleet_scenarios(&base, 4, 10.0, &[]);
    for v in &s {
        assert_eq!(v.obstacles.len(), base.obstacles.len());
        for (o, b) in v.obstacles.iter().zip(&base.obstacles) {
            let shift = v.reference.offset_m;
            assert_eq!(
                o.position_m,
                [
                    b.position_m[0] + shift[0],
                    b.position_m[1] + shift[1],
                    b.position_m[2]
                ]
            );
            assert_eq!((o.radius_m, o.height_m), (b.radius_m, b.height_m));
        }
        // A line is flown once: every vehicle starts at its start, not inside its forest.
        assert_eq!(v.reference.phase_s, 0.0);
    }
    assert_eq!(s[3].reference.offset_m, [5.0, 5.0]);
}

#[test]
fn fleet_scenarios_start_figure8s_at_a_centre_crossing() {
    // Started on a lobe, at speed and level, a precise figure-8 fell into a cycle 2.2 m off
    // its path; from either centre crossing it settles (tests/cli.rs measures the fleet).
    let s = fleet_scenarios(&Preset::PreciseFigure8.scenario(), 8, 10.0, &[]);
    let phases: Vec<f64> = s.iter().map(|s| s.reference.phase_s).collect();
    assert_eq!(phases, [0.0, 0.0, 2.5, 2.5, 2.5, 2.5, 0.0, 0.0]);
    let s = fleet_scenarios(
        &Preset::Circle.scenario(),
        4,
        10.0,
        &[Shape::Circle, Shape::Figure8],
    );
    let phases: Vec<f64> = s.iter().map(|s| s.reference.phase_s).collect();
    assert_eq!(phases, [0.0, 2.5, 2.5, 0.0]);
}
