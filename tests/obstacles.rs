//! Obstacles: each shipped obstacle scenario flies without a collision, and its obstacles
//! are really in the way of the reference.

#[macro_use]
mod common;

use quadmppi::backend::RolloutBackend;
use quadmppi::kernels::obstacles::obstacle_distance;
use quadmppi::reference::Reference;

const SHIPPED: [&str; 3] = [
    "obstacles-circle-ring",
    "obstacles-figure8-moving",
    "obstacles-forest",
];

#[test]
fn the_obstacles_are_in_the_way_of_the_reference() {
    for name in SHIPPED {
        let s = common::shipped_scenario(name);
        assert!(!s.obstacles.is_empty(), "{name}");
        let r = Reference::generate(&s.reference, s.duration_s, s.model.dt_s);
        let radius = s.cost.vehicle_radius_m;
        let inside = r
            .samples()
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
        println!("{name}: flying the reference would collide on {inside} steps");
        assert!(inside > 0, "{name}: the reference never meets an obstacle");
    }
}

fn fly_all(backend: impl Fn() -> Option<Box<dyn RolloutBackend>>) {
    for name in SHIPPED {
        let s = common::shipped_scenario(name);
        let Some(b) = backend() else { return };
        let (f, kind) = common::fly_on_backend(&s, b);
        println!(
            "{name} on {kind}: {} collisions, min clearance {:.3} m, RMS {:.3} m after loop 1 ({:.3} m outside obstacle zones), {:.1} km/h",
            f.collisions,
            f.min_clearance_m.unwrap(),
            f.rms_position_error_after_first_loop_m,
            f.rms_position_error_outside_obstacle_zones_m.unwrap_or(f64::NAN),
            f.mean_speed_kmh
        );
        assert!(!f.diverged, "{name}");
        assert_eq!(f.steps, s.steps(), "{name}: full length");
        assert_eq!(f.collisions, 0, "{name}");
        assert!(f.min_clearance_m.unwrap() > 0.0, "{name}");
        assert!(
            f.collided_samples > 0,
            "{name}: some rollouts must have hit an obstacle and got no weight"
        );
        assert_eq!(
            f.zero_weight_samples,
            f.collided_samples + f.nonfinite_samples,
            "{name}"
        );
    }
}

backend_tests! {
    fn shipped_obstacle_scenarios_fly_without_a_collision(make) {
        fly_all(make)
    }
}

/// The precise twins on seeds 0 and 1, 30 s at most each, on the CPU: no collision and
/// at least 0.2 m of clearance, with the RMS errors measured on seeds 0–4 (docs/obstacles.md)
/// as bounds: forest 0.506–0.521 m, ring 0.766–0.770 m (its first 30 s), figure-8
/// 0.199–0.205 m; the least clearances were 0.264, 0.267 and 0.403 m.
#[test]
fn the_precise_obstacle_twins_keep_0_2_m_clear() {
    for (name, rms_bound) in [
        ("obstacles-forest-precise", 0.56),
        ("obstacles-circle-ring-precise", 0.80),
        ("obstacles-figure8-moving-precise", 0.23),
    ] {
        for seed in [0, 1] {
            let mut s = common::shipped_scenario(name);
            s.duration_s = s.duration_s.min(30.0);
            s.mppi.seed = seed;
            let backend = Box::new(quadmppi::backend::cpu::CpuBackend::new());
            let (f, _) = common::fly_on_backend(&s, backend);
            let clearance = f.min_clearance_m.unwrap();
            println!(
                "{name} seed {seed}: {} collisions, min clearance {clearance:.3} m, RMS {:.3} m",
                f.collisions, f.rms_position_error_m
            );
            assert_eq!(f.collisions, 0, "{name} seed {seed}");
            assert!(clearance >= 0.2, "{name} seed {seed}: {clearance}");
            assert!(
                f.rms_position_error_m < rms_bound,
                "{name} seed {seed}: RMS {}",
                f.rms_position_error_m
            );
            assert_eq!(f.recovery_steps, 0, "{name} seed {seed}");
        }
    }
}
