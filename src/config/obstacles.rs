//! Obstacles, static or moving, as configuration.

use super::*;

/// The shape of an obstacle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObstacleKind {
    /// A ball around `position_m`.
    Sphere,
    /// A vertical cylinder standing on `position_m` (its base centre), `height_m` tall.
    Cylinder,
}

/// One obstacle, static or moving at constant velocity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    /// Sphere or cylinder.
    pub kind: ObstacleKind,
    /// Centre (sphere) or base centre (cylinder) at t = 0 (m, world).
    pub position_m: [f64; 3],
    /// Velocity (m/s, world). Default still.
    #[serde(default)]
    pub velocity_m_s: [f64; 3],
    /// Radius (m).
    pub radius_m: f64,
    /// Height of a cylinder (m); ignored for spheres. Default 0.
    #[serde(default)]
    pub height_m: f64,
}

impl ObstacleConfig {
    /// The obstacle at time `t` (s), as the kernels read it.
    pub fn at(&self, t: f64) -> crate::kernels::obstacles::Obstacle {
        use crate::kernels::obstacles::{Obstacle, CYLINDER, SPHERE};
        let p = |i: usize| (self.position_m[i] + self.velocity_m_s[i] * t) as f32;
        let v = |i: usize| self.velocity_m_s[i] as f32;
        let kind = match self.kind {
            ObstacleKind::Sphere => SPHERE,
            ObstacleKind::Cylinder => CYLINDER,
        };
        Obstacle {
            position: [p(0), p(1), p(2), kind],
            velocity: [v(0), v(1), v(2), self.radius_m as f32],
            size: [self.height_m as f32, 0.0, 0.0, 0.0],
        }
    }

    fn validate(&self, i: usize) -> Result<(), ConfigError> {
        for k in 0..3 {
            finite(
                &format!("obstacles[{i}].position_m[{k}]"),
                self.position_m[k],
            )?;
            finite(
                &format!("obstacles[{i}].velocity_m_s[{k}]"),
                self.velocity_m_s[k],
            )?;
        }
        positive(&format!("obstacles[{i}].radius_m"), self.radius_m)?;
        if self.kind == ObstacleKind::Cylinder {
            positive(&format!("obstacles[{i}].height_m"), self.height_m)?;
        }
        Ok(())
    }
}

/// Checks a set of obstacles as a scenario file's are checked: at most
/// [`crate::kernels::obstacles::MAX_OBSTACLES`], each valid; the error names the first bad
/// field (`obstacles[2].radius_m`).
pub fn validate_obstacles(obstacles: &[ObstacleConfig]) -> Result<(), ConfigError> {
    if obstacles.len() > crate::kernels::obstacles::MAX_OBSTACLES {
        return Err(bad(
            "obstacles",
            format!(
                "holds at most {} obstacles (got {})",
                crate::kernels::obstacles::MAX_OBSTACLES,
                obstacles.len()
            ),
        ));
    }
    for (i, o) in obstacles.iter().enumerate() {
        o.validate(i)?;
    }
    Ok(())
}
