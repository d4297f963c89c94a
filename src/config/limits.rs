//! Declared limits: where and how the vehicle may fly, as costs in the rollouts and checks
//! in the harness.

use super::*;
use crate::kernels::limits::{
    LimitParams, LIMIT_BOX, LIMIT_CEILING, LIMIT_FLOOR, LIMIT_SPEED, LIMIT_TILT,
};

/// Declared limits (all off by default): a floor and a ceiling on the altitude, a box to
/// stay inside, a maximum tilt and a maximum speed. Each declared limit costs the rollouts
/// that near or break it (`kernels::limits`), the harness counts the plant's steps past it,
/// and a reference that breaks it is refused before flying.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Least altitude (m, world z up) of the vehicle's centre. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub floor_m: Option<f64>,
    /// Greatest altitude (m). Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ceiling_m: Option<f64>,
    /// The box's least corner (m, world x, y, z); declared with `box_max_m`. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub box_min_m: Option<[f64; 3]>,
    /// The box's greatest corner (m). Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub box_max_m: Option<[f64; 3]>,
    /// Greatest tilt (degrees): the angle between the body z axis (the thrust) and the
    /// vertical. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_tilt_deg: Option<f64>,
    /// Greatest speed (m/s, world). Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_speed_m_s: Option<f64>,
    /// Margin inside the floor, the ceiling and the box's faces (m) where the penalty
    /// grows. Default 0.25.
    pub margin_m: f64,
    /// Margin inside the maximum tilt (degrees). Default 5.
    pub tilt_margin_deg: f64,
    /// Margin inside the maximum speed (m/s). Default 0.5.
    pub speed_margin_m_s: f64,
    /// Weight w of the penalty `w·(1 − slack/margin)²` per horizon step and limit: w on
    /// the limit, capped at 4w from one margin past it on. Default 300: on the obstacle
    /// scenarios with a 45° tilt limit, 1000 kept the limits but tripled the tracking
    /// error (the range-normalised temperature widens with the penalties), 100 let the
    /// figure-8 tilt past 45° (docs/obstacles.md).
    pub weight: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            floor_m: None,
            ceiling_m: None,
            box_min_m: None,
            box_max_m: None,
            max_tilt_deg: None,
            max_speed_m_s: None,
            margin_m: 0.25,
            tilt_margin_deg: 5.0,
            speed_margin_m_s: 0.5,
            weight: 300.0,
        }
    }
}

impl LimitsConfig {
    /// True when any limit is declared.
    pub fn any(&self) -> bool {
        self.floor_m.is_some()
            || self.ceiling_m.is_some()
            || self.box_min_m.is_some()
            || self.max_tilt_deg.is_some()
            || self.max_speed_m_s.is_some()
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(f) = self.floor_m {
            finite("limits.floor_m", f)?;
        }
        if let Some(c) = self.ceiling_m {
            finite("limits.ceiling_m", c)?;
            if let Some(f) = self.floor_m {
                if c <= f {
                    return Err(bad(
                        "limits.ceiling_m",
                        format!("must be above limits.floor_m = {f} m (got {c})"),
                    ));
                }
            }
        }
        match (self.box_min_m, self.box_max_m) {
            (None, None) => {}
            (Some(_), None) => {
                return Err(bad(
                    "limits.box_max_m",
                    "must be given with limits.box_min_m",
                ))
            }
            (None, Some(_)) => {
                return Err(bad(
                    "limits.box_min_m",
                    "must be given with limits.box_max_m",
                ))
            }
            (Some(lo), Some(hi)) => {
                for i in 0..3 {
                    finite(&format!("limits.box_min_m[{i}]"), lo[i])?;
                    finite(&format!("limits.box_max_m[{i}]"), hi[i])?;
                    if hi[i] <= lo[i] {
                        return Err(bad(
                            &format!("limits.box_max_m[{i}]"),
                            format!(
                                "must be above limits.box_min_m[{i}] = {} m (got {})",
                                lo[i], hi[i]
                            ),
                        ));
                    }
                }
            }
        }
        if let Some(t) = self.max_tilt_deg {
            if !(t.is_finite() && t > 0.0 && t < 180.0) {
                return Err(bad(
                    "limits.max_tilt_deg",
                    format!("must be in (0, 180) degrees (got {t})"),
                ));
            }
        }
        if let Some(v) = self.max_speed_m_s {
            positive("limits.max_speed_m_s", v)?;
        }
        positive("limits.margin_m", self.margin_m)?;
        positive("limits.tilt_margin_deg", self.tilt_margin_deg)?;
        positive("limits.speed_margin_m_s", self.speed_margin_m_s)?;
        non_negative("limits.weight", self.weight)?;
        Ok(())
    }

    /// Checks that the reference (`state_at`, its state at a time, e.g.
    /// `|t| r.state_at(t)` of a `crate::reference::ReferenceSource`), sampled every `dt_s`
    /// from 0 to `duration_s`, keeps every
    /// declared position and speed limit (its attitude is not a command, so the tilt is
    /// not checked); the error names the limit, where the reference breaks it and when:
    /// `limits.floor_m = 0.5 m is above the reference, at z = -5 m at t = 0 s`.
    pub fn check_reference(
        &self,
        state_at: impl Fn(f64) -> crate::state::State,
        duration_s: f64,
        dt_s: f64,
    ) -> Result<(), ConfigError> {
        if !self.any() {
            return Ok(());
        }
        let axis = ["x", "y", "z"];
        let steps = (duration_s / dt_s).round() as usize;
        for i in 0..=steps {
            let t = i as f64 * dt_s;
            let r = state_at(t);
            let (p, when) = (r.p, format!("at t = {} s", rounded(t)));
            if let Some(f) = self.floor_m.filter(|f| p.z < *f) {
                return Err(bad(
                    "limits.floor_m",
                    format!(
                        "= {f} m is above the reference, at z = {} m {when}",
                        rounded(p.z)
                    ),
                ));
            }
            if let Some(c) = self.ceiling_m.filter(|c| p.z > *c) {
                return Err(bad(
                    "limits.ceiling_m",
                    format!(
                        "= {c} m is below the reference, at z = {} m {when}",
                        rounded(p.z)
                    ),
                ));
            }
            if let (Some(lo), Some(hi)) = (self.box_min_m, self.box_max_m) {
                for k in 0..3 {
                    if p[k] < lo[k] {
                        return Err(bad(
                            &format!("limits.box_min_m[{k}]"),
                            format!(
                                "= {} m is above the reference, at {} = {} m {when}",
                                lo[k],
                                axis[k],
                                rounded(p[k])
                            ),
                        ));
                    }
                    if p[k] > hi[k] {
                        return Err(bad(
                            &format!("limits.box_max_m[{k}]"),
                            format!(
                                "= {} m is below the reference, at {} = {} m {when}",
                                hi[k],
                                axis[k],
                                rounded(p[k])
                            ),
                        ));
                    }
                }
            }
            let speed = r.v.norm();
            if let Some(m) = self.max_speed_m_s.filter(|m| speed > *m) {
                return Err(bad(
                    "limits.max_speed_m_s",
                    format!(
                        "= {m} m/s is below the reference's speed, {} m/s {when}",
                        rounded(speed)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The limits as the f32 kernels read them; a zero mask when none is declared.
    pub fn to_kernel(&self) -> LimitParams {
        let mut l = LimitParams {
            weight: self.weight as f32,
            cap: 4.0 * self.weight as f32,
            inverse_margins: [(1.0 / self.margin_m) as f32, 0.0, 0.0, 0.0],
            ..LimitParams::default()
        };
        if let Some(f) = self.floor_m {
            l.mask |= LIMIT_FLOOR;
            l.altitude[0] = f as f32;
        }
        if let Some(c) = self.ceiling_m {
            l.mask |= LIMIT_CEILING;
            l.altitude[1] = c as f32;
        }
        if let (Some(lo), Some(hi)) = (self.box_min_m, self.box_max_m) {
            l.mask |= LIMIT_BOX;
            for i in 0..3 {
                l.box_min[i] = lo[i] as f32;
                l.box_max[i] = hi[i] as f32;
            }
        }
        // The tilt's and the speed's slacks are a cosine and a square (kernels::limits);
        // a margin wider than the limit starts the penalty at level flight or rest.
        if let Some(t) = self.max_tilt_deg {
            let (max, edge) = (
                t.to_radians(),
                (t - self.tilt_margin_deg).max(0.0).to_radians(),
            );
            l.mask |= LIMIT_TILT;
            l.altitude[2] = max.cos() as f32;
            l.inverse_margins[1] = (1.0 / (edge.cos() - max.cos())) as f32;
        }
        if let Some(v) = self.max_speed_m_s {
            let edge = (v - self.speed_margin_m_s).max(0.0);
            l.mask |= LIMIT_SPEED;
            l.altitude[3] = (v * v) as f32;
            l.inverse_margins[2] = (1.0 / (v * v - edge * edge)) as f32;
        }
        l
    }
}

/// `v` to three decimals, without trailing zeros (`-5`, `1.25`, `5.027`).
fn rounded(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(l: &LimitsConfig) -> String {
        l.validate().unwrap_err().to_string()
    }

    #[test]
    fn no_limits_are_declared_by_default_and_pack_to_a_zero_mask() {
        let l = LimitsConfig::default();
        l.validate().unwrap();
        assert!(!l.any());
        assert_eq!(l.to_kernel().mask, 0);
    }

    #[test]
    fn declared_limits_pack_their_bits_and_values() {
        let l = LimitsConfig {
            floor_m: Some(0.5),
            ceiling_m: Some(9.0),
            box_min_m: Some([-5.0, -6.0, 0.0]),
            box_max_m: Some([5.0, 6.0, 10.0]),
            max_tilt_deg: Some(45.0),
            max_speed_m_s: Some(6.0),
            ..LimitsConfig::default()
        };
        l.validate().unwrap();
        let k = l.to_kernel();
        assert_eq!(k.mask, 31);
        let cos = |deg: f64| deg.to_radians().cos();
        assert_eq!(
            k.altitude,
            [0.5, 9.0, cos(45.0) as f32, 36.0],
            "the tilt as a cosine, the speed squared"
        );
        assert_eq!(k.box_min, [-5.0, -6.0, 0.0, 0.0]);
        assert_eq!(k.box_max, [5.0, 6.0, 10.0, 0.0]);
        assert_eq!(
            k.inverse_margins,
            [
                4.0,
                (1.0 / (cos(40.0) - cos(45.0))) as f32,
                (1.0 / (36.0 - 5.5 * 5.5)) as f32,
                0.0
            ]
        );
        assert_eq!((k.weight, k.cap), (300.0, 1200.0));
    }

    #[test]
    fn a_reference_that_breaks_a_limit_is_refused_naming_it_and_when() {
        // The default circle: radius 4 m at 4 m, 5 s a loop (5.027 m/s), as its formula
        // gives it (config sits below the reference module, so the test writes it out).
        let w = 2.0 * std::f64::consts::PI / 5.0;
        let circle = |t: f64| {
            let mut s = crate::state::State::hover_at(nalgebra::Vector3::new(
                4.0 * (w * t).cos(),
                4.0 * (w * t).sin(),
                4.0,
            ));
            s.v = nalgebra::Vector3::new(-4.0 * w * (w * t).sin(), 4.0 * w * (w * t).cos(), 0.0);
            s
        };
        let check = |l: LimitsConfig| {
            l.check_reference(circle, 10.0, 0.05)
                .map_err(|e| e.to_string())
        };
        let base = LimitsConfig::default();
        assert_eq!(
            check(LimitsConfig {
                floor_m: Some(3.5),
                ceiling_m: Some(4.5),
                box_min_m: Some([-4.0, -4.0, 3.0]),
                box_max_m: Some([4.0, 4.0, 5.0]),
                max_speed_m_s: Some(5.1),
                ..base.clone()
            }),
            Ok(())
        );
        assert_eq!(
            check(LimitsConfig {
                floor_m: Some(4.5),
                ..base.clone()
            }),
            Err("limits.floor_m = 4.5 m is above the reference, at z = 4 m at t = 0 s".into())
        );
        assert_eq!(
            check(LimitsConfig {
                ceiling_m: Some(3.0),
                ..base.clone()
            }),
            Err("limits.ceiling_m = 3 m is below the reference, at z = 4 m at t = 0 s".into())
        );
        // The circle starts at (4, 0): y = 4·sin(2πt/5) passes 3 m at t = 0.675 s, so the
        // first sample past it is t = 0.7 s (y = 3.082 m).
        assert_eq!(
            check(LimitsConfig {
                box_min_m: Some([-5.0, -5.0, 0.0]),
                box_max_m: Some([5.0, 3.0, 8.0]),
                ..base.clone()
            }),
            Err(
                "limits.box_max_m[1] = 3 m is below the reference, at y = 3.082 m at t = 0.7 s"
                    .into()
            )
        );
        assert_eq!(
            check(LimitsConfig {
                max_speed_m_s: Some(5.0),
                ..base.clone()
            }),
            Err(
                "limits.max_speed_m_s = 5 m/s is below the reference's speed, 5.027 m/s at t = 0 s"
                    .into()
            )
        );
    }

    #[test]
    fn bad_limits_are_refused_naming_the_key() {
        let base = LimitsConfig::default();
        let l = LimitsConfig {
            floor_m: Some(2.0),
            ceiling_m: Some(1.0),
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.ceiling_m must be above limits.floor_m = 2 m (got 1)"
        );
        let l = LimitsConfig {
            floor_m: Some(f64::NAN),
            ..base.clone()
        };
        assert_eq!(refused(&l), "limits.floor_m must be finite (got NaN)");
        let l = LimitsConfig {
            box_min_m: Some([0.0; 3]),
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.box_max_m must be given with limits.box_min_m"
        );
        let l = LimitsConfig {
            box_min_m: Some([0.0, 0.0, 5.0]),
            box_max_m: Some([1.0, 1.0, 3.0]),
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.box_max_m[2] must be above limits.box_min_m[2] = 5 m (got 3)"
        );
        let l = LimitsConfig {
            max_tilt_deg: Some(180.0),
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.max_tilt_deg must be in (0, 180) degrees (got 180)"
        );
        let l = LimitsConfig {
            max_speed_m_s: Some(0.0),
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.max_speed_m_s must be a positive finite number (got 0)"
        );
        let l = LimitsConfig {
            margin_m: -1.0,
            ..base.clone()
        };
        assert_eq!(
            refused(&l),
            "limits.margin_m must be a positive finite number (got -1)"
        );
        let l = LimitsConfig {
            weight: f64::INFINITY,
            ..base
        };
        assert_eq!(
            refused(&l),
            "limits.weight must be a non-negative finite number (got inf)"
        );
    }
}
