//! Obstacles: the shipped ring scenario flies without a collision, and its obstacles are
//! really in the way of the reference.

use quadmppi::backend::{create_backend, BackendChoice};
use quadmppi::controller::Controller;
use quadmppi::kernels::obstacles::obstacle_distance;
use quadmppi::reference::Reference;
use quadmppi::scenario_file::load;
use quadmppi::sim::fly;
use std::path::Path;

fn ring() -> quadmppi::config::Scenario {
    load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/obstacles-circle-ring.toml"))
        .unwrap()
}

#[test]
fn the_ring_is_in_the_way_of_the_reference() {
    let s = ring();
    assert_eq!(s.obstacles.len(), 4);
    let r = Reference::generate(&s.reference, s.duration_s, s.model.dt_s);
    let radius = s.cost.vehicle_radius_m;
    let inside = r
        .samples
        .iter()
        .enumerate()
        .filter(|(i, p)| {
            let t = *i as f64 * s.model.dt_s;
            let q = [p.p.x as f32, p.p.y as f32, p.p.z as f32];
            s.obstacles
                .iter()
                .any(|o| (obstacle_distance(q, 0.0, &o.at(t)) as f64) < radius)
        })
        .count();
    assert!(
        inside > 100,
        "flying the reference would collide on {inside} steps"
    );
}

#[test]
fn the_ring_flies_without_a_collision() {
    let s = ring();
    let mut c = Controller::new(&s, create_backend(BackendChoice::Cpu).unwrap()).unwrap();
    let f = fly(&s, &mut c, |_| {}).unwrap();
    println!(
        "ring: {} collisions, min clearance {:.3} m, RMS {:.3} m after loop 1 ({:.3} m outside obstacle zones), {:.1} km/h",
        f.collisions,
        f.min_clearance_m.unwrap(),
        f.rms_position_error_after_first_loop_m,
        f.rms_position_error_outside_obstacle_zones_m.unwrap(),
        f.mean_speed_kmh
    );
    assert!(!f.diverged);
    assert_eq!(f.collisions, 0);
    assert!(f.min_clearance_m.unwrap() > 0.0);
    assert!(
        f.nonfinite_samples > 0,
        "some rollouts must have hit an obstacle and got no weight"
    );
}
