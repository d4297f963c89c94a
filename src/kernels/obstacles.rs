//! Obstacles in the cost: spheres and finite vertical cylinders, static or moving at
//! constant velocity, with the vehicle's radius and a safety margin.
//!
//! CPU twin of `shaders/shared/obstacles.wgsl`, written once over a lane type ([`Lanes`]:
//! `f32` one position, wider lanes several). A state closer than the vehicle radius to an
//! obstacle is a collision: the rollout's cost becomes infinite, so it gets no weight.
//! Inside the safety margin a smooth penalty `w·(1 − d/margin)²` pushes rollouts away.

use super::cost::CostParams;
use super::lanes::Lanes;
use bytemuck::{Pod, Zeroable};

/// Most obstacles a scenario may hold.
pub const MAX_OBSTACLES: usize = 64;
/// `Obstacle::position[3]` of a sphere.
pub const SPHERE: f32 = 0.0;
/// `Obstacle::position[3]` of a vertical cylinder.
pub const CYLINDER: f32 = 1.0;
/// Floats per obstacle in the GPU inputs buffer.
pub const OBSTACLE_FLOATS: usize = 12;

/// One obstacle at the batch's current time, as the kernels read it.
///
/// Keep in sync with `struct Obstacle` and `load_obstacle` in
/// `shaders/shared/obstacles.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Obstacle {
    /// Centre of a sphere or centre of a cylinder's base (m, world), then the kind
    /// ([`SPHERE`] or [`CYLINDER`]).
    pub position: [f32; 4],
    /// Velocity (m/s, world), then the radius (m).
    pub velocity: [f32; 4],
    /// Height of a cylinder (m), then padding.
    pub size: [f32; 4],
}

const _: () = assert!(core::mem::size_of::<Obstacle>() == OBSTACLE_FLOATS * 4);

/// Signed distance (m) from `p` to the obstacle's surface `t` seconds after the batch's
/// time: negative inside.
#[inline(always)]
pub fn obstacle_distance<F: Lanes>(p: [F; 3], t: f32, o: &Obstacle) -> F {
    let s = F::splat;
    let cx = o.position[0] + o.velocity[0] * t;
    let cy = o.position[1] + o.velocity[1] * t;
    let cz = o.position[2] + o.velocity[2] * t;
    let r = s(o.velocity[3]);
    let (dx, dy, dz) = (p[0] - s(cx), p[1] - s(cy), p[2] - s(cz));
    if o.position[3] == SPHERE {
        return (dx * dx + dy * dy + dz * dz).sqrt() - r;
    }
    let radial = (dx * dx + dy * dy).sqrt() - r;
    let vertical = (-dz).max(dz - s(o.size[0]));
    let inside = radial.cmp_le(F::ZERO).and(vertical.cmp_le(F::ZERO));
    let a = radial.max(F::ZERO);
    let b = vertical.max(F::ZERO);
    inside.blend(radial.max(vertical), (a * a + b * b).sqrt())
}

/// The obstacles' cost for position `p` at time `t` after the batch's time, and the lanes
/// that collide with any of them (a mask: all bits set where they do).
#[inline(always)]
pub fn obstacle_cost<F: Lanes>(
    p: [F; 3],
    t: f32,
    obstacles: &[Obstacle],
    c: &CostParams,
) -> (F, F) {
    let s = F::splat;
    let (vehicle_radius, margin, weight) = (s(c.obstacle[0]), s(c.obstacle[1]), s(c.obstacle[2]));
    let mut cost = F::ZERO;
    let mut collided = F::ZERO;
    for o in obstacles.iter().take(c.obstacle_count as usize) {
        let d = obstacle_distance(p, t, o) - vehicle_radius;
        let hit = d.cmp_lt(F::ZERO);
        let near = d.cmp_lt(margin).and_not(hit);
        let x = s(1.0) - d / margin;
        cost += near.blend(weight * x * x, F::ZERO);
        collided = collided.or(hit);
    }
    (cost, collided)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: f32, y: f32, z: f32, r: f32) -> Obstacle {
        Obstacle {
            position: [x, y, z, SPHERE],
            velocity: [0.0, 0.0, 0.0, r],
            size: [0.0; 4],
        }
    }

    fn cylinder(x: f32, y: f32, r: f32, h: f32) -> Obstacle {
        Obstacle {
            position: [x, y, 0.0, CYLINDER],
            velocity: [0.0, 0.0, 0.0, r],
            size: [h, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn distances_to_spheres_and_cylinders() {
        let s = sphere(1.0, 0.0, 4.0, 0.5);
        assert!((obstacle_distance::<f32>([3.0, 0.0, 4.0], 0.0, &s) - 1.5).abs() < 1e-6);
        assert!((obstacle_distance::<f32>([1.0, 0.0, 4.0], 0.0, &s) + 0.5).abs() < 1e-6);
        let c = cylinder(0.0, 0.0, 1.0, 3.0);
        assert!(
            (obstacle_distance::<f32>([2.0, 0.0, 1.0], 0.0, &c) - 1.0).abs() < 1e-6,
            "beside"
        );
        assert!(
            (obstacle_distance::<f32>([0.0, 0.0, 5.0], 0.0, &c) - 2.0).abs() < 1e-6,
            "above the top"
        );
        assert!(
            (obstacle_distance::<f32>([4.0, 0.0, 7.0], 0.0, &c) - 5.0).abs() < 1e-6,
            "off the rim"
        );
        assert!(
            (obstacle_distance::<f32>([0.5, 0.0, 1.0], 0.0, &c) + 0.5).abs() < 1e-6,
            "inside"
        );
    }

    #[test]
    fn moving_obstacles_are_predicted_along_the_horizon() {
        let mut s = sphere(0.0, 0.0, 4.0, 0.5);
        s.velocity[0] = 2.0;
        assert!((obstacle_distance::<f32>([2.0, 0.0, 4.0], 1.0, &s) + 0.5).abs() < 1e-6);
    }
}
